// fuzz_learn_models_seeds OUT_DIR — writes the learn_models harness's seed corpus. Seeds are made here
// rather than committed: even a tiny ATOM or posewatch-hmr network is hundreds of KiB of weights. scripts/run-fuzz.sh
// runs this before fuzz_learn_models when OUT_DIR is missing. Each seed is a selector byte (learn_models_seeds.h)
// followed by a file the loader accepts:
//   {atom,hmr,seg}_tiny.bin        a whole model of the smallest valid architecture (Save of a fresh network)
//   {atom,hmr,seg}_meta_only.bin   an archive holding only the metadata string: small, so mutations hit the JSON
//   ckpt.bin                       a whole checkpoint (SaveCheckpoint of CheckpointParts, 2 extra tensors)
//   ckpt_state_only.bin            an archive holding only the checkpoint's state JSON
// Exit 0 with the seeds written, 1 naming the failure.
#include <torch/torch.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <string>

#include "learn_models_seeds.h"
#include "posewatch/body/body_model.h"
#include "posewatch/learn/atom_model.h"
#include "posewatch/learn/hmr_estimator.h"
#include "posewatch/learn/probe_model.h"
#include "posewatch/learn/segmenter_model.h"

using namespace posewatch;

namespace {

bool Fail(const std::string& what) {
  std::fprintf(stderr, "fuzz_learn_models_seeds: %s\n", what.c_str());
  return false;
}

// Prefixes the file at `from` with `selector` into out/name and removes `from`.
bool Prefix(const std::string& from, uint8_t selector, const std::string& out, const std::string& name) {
  std::ifstream in(from, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (bytes.empty()) return Fail(from + ": empty or unreadable");
  std::ofstream o(out + "/" + name, std::ios::binary | std::ios::trunc);
  o.put(static_cast<char>(selector));
  o.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  std::filesystem::remove(from);
  return static_cast<bool>(o) || Fail(out + "/" + name + ": write failed");
}

bool MetaOnly(const char* key, const std::string& json, uint8_t selector, const std::string& out,
              const std::string& name) {
  const std::string tmp = out + "/" + name + ".tmp";
  torch::serialize::OutputArchive ar;
  ar.write(key, c10::IValue(json));
  ar.save_to(tmp);
  return Prefix(tmp, selector, out, name);
}

bool Write(const std::string& out) {
  std::filesystem::create_directories(out);
  const std::string tmp = out + "/model.tmp";

  learn::AtomArchitecture atom;
  atom.input_size = 32;
  atom.base_width = 8;
  atom.head_hidden = {8};
  auto a = learn::AtomModel::Create(atom, 3);
  if (!a.ok()) return Fail(a.status().ToString());
  base::Status s = a->Save(tmp);
  if (!s.ok()) return Fail(s.ToString());
  if (!Prefix(tmp, fuzz::kAtomLoader, out, "atom_tiny.bin")) return false;
  if (!MetaOnly("posewatch_metadata", a->info().ToJson(), fuzz::kAtomLoader, out, "atom_meta_only.bin")) return false;

  learn::HmrModelInfo hinfo;
  hinfo.architecture.base_width = 8;
  hinfo.architecture.input_size = 32;
  hinfo.architecture.regressor_hidden = 8;
  hinfo.architecture.iterations = 1;
  auto builtin = std::shared_ptr<const body::BodyModel>(&body::BodyModel::Builtin(), [](const body::BodyModel*) {});
  auto h = learn::HmrEstimator::Create(hinfo, builtin, 4);
  if (!h.ok()) return Fail(h.status().ToString());
  s = (*h)->Save(tmp);
  if (!s.ok()) return Fail(s.ToString());
  if (!Prefix(tmp, fuzz::kHmrLoader, out, "hmr_tiny.bin")) return false;
  if (!MetaOnly("posewatch_hmr_metadata", (*h)->info().ToJson(), fuzz::kHmrLoader, out, "hmr_meta_only.bin")) {
    return false;
  }

  learn::SegmenterArchitecture sarch;
  sarch.input_size = 32;
  sarch.base_width = 4;
  auto g = learn::SegmenterModel::Create(sarch, 2);
  if (!g.ok()) return Fail(g.status().ToString());
  s = g->Save(tmp);
  if (!s.ok()) return Fail(s.ToString());
  if (!Prefix(tmp, fuzz::kSegmenterLoader, out, "seg_tiny.bin")) return false;
  if (!MetaOnly("posewatch_segmenter_metadata", g->info().ToJson(), fuzz::kSegmenterLoader, out,
                "seg_meta_only.bin")) {
    return false;
  }

  auto p = learn::ProbeModel::Create(fuzz::TinyProbeInfo(), 5);
  if (!p.ok()) return Fail(p.status().ToString());
  s = p->Save(tmp);
  if (!s.ok()) return Fail(s.ToString());
  if (!Prefix(tmp, fuzz::kProbeLoader, out, "probe_tiny.bin")) return false;
  if (!MetaOnly("posewatch_probe_metadata", p->info().ToJson(), fuzz::kProbeLoader, out, "probe_meta_only.bin")) {
    return false;
  }

  fuzz::CheckpointParts parts;
  parts.extra = {torch::ones({2, 2}), torch::zeros({3})};
  nlohmann::json state = {{"fingerprint", fuzz::SeedCheckpointFingerprint()}, {"step", 7}, {"epoch", 1}};
  s = learn::internal::SaveCheckpoint(tmp, fuzz::kSeedCheckpointFormat, state, parts.parts());
  if (!s.ok()) return Fail(s.ToString());
  if (!Prefix(tmp, fuzz::kCheckpointLoader, out, "ckpt.bin")) return false;
  state["format"] = fuzz::kSeedCheckpointFormat;
  state["best_tensors"] = 2;
  return MetaOnly("state", state.dump(), fuzz::kCheckpointLoader, out, "ckpt_state_only.bin");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_learn_models_seeds OUT_DIR\n");
    return 2;
  }
  try {
    return Write(argv[1]) ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz_learn_models_seeds: %s\n", e.what());
    return 1;
  }
}
