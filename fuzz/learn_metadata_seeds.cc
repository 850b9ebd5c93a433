// fuzz_learn_metadata_seeds OUT_DIR — writes the learn_metadata harness's seeds: a selector byte
// (learn_models_seeds.h) followed by the JSON record each loader reads, as the library writes it for the smallest
// valid ATOM, posewatch-hmr, segmenter and probe networks and for a checkpoint state. scripts/run-fuzz.sh runs it before
// fuzz_learn_metadata. Exit 0 with the seeds written, 1 naming the failure.
#include <cstdio>
#include <filesystem>
#include <fstream>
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

bool Seed(const std::string& out, const std::string& name, uint8_t selector, const std::string& json) {
  std::ofstream o(out + "/" + name, std::ios::binary | std::ios::trunc);
  o.put(static_cast<char>(selector));
  o << json;
  return static_cast<bool>(o);
}

int Write(const std::string& out) {
  std::filesystem::create_directories(out);
  learn::AtomArchitecture atom;
  atom.input_size = 32;
  atom.base_width = 8;
  atom.head_hidden = {8};
  auto a = learn::AtomModel::Create(atom, 3);
  if (!a.ok()) return std::fprintf(stderr, "%s\n", a.status().ToString().c_str()), 1;
  learn::HmrModelInfo hinfo;
  hinfo.architecture.base_width = 8;
  hinfo.architecture.input_size = 32;
  hinfo.architecture.regressor_hidden = 8;
  hinfo.architecture.iterations = 1;
  auto builtin = std::shared_ptr<const body::BodyModel>(&body::BodyModel::Builtin(), [](const body::BodyModel*) {});
  auto h = learn::HmrEstimator::Create(hinfo, builtin, 4);
  if (!h.ok()) return std::fprintf(stderr, "%s\n", h.status().ToString().c_str()), 1;
  learn::SegmenterArchitecture sarch;
  sarch.input_size = 32;
  sarch.base_width = 4;
  auto g = learn::SegmenterModel::Create(sarch, 2);
  if (!g.ok()) return std::fprintf(stderr, "%s\n", g.status().ToString().c_str()), 1;
  g->mutable_info().heldout_iou = {{"studio", 0.5}};
  nlohmann::json state = {{"fingerprint", fuzz::SeedCheckpointFingerprint()}, {"step", 7}, {"epoch", 1},
                          {"format", fuzz::kSeedCheckpointFormat}, {"best_tensors", 2}};
  auto p = learn::ProbeModel::Create(fuzz::TinyProbeInfo(), 5);
  if (!p.ok()) return std::fprintf(stderr, "%s\n", p.status().ToString().c_str()), 1;
  const bool ok = Seed(out, "probe_meta.json", fuzz::kProbeLoader, p->info().ToJson()) &&
                  Seed(out, "atom_meta.json", fuzz::kAtomLoader, a->info().ToJson()) &&
                  Seed(out, "hmr_meta.json", fuzz::kHmrLoader, (*h)->info().ToJson()) &&
                  Seed(out, "seg_meta.json", fuzz::kSegmenterLoader, g->info().ToJson()) &&
                  Seed(out, "ckpt_state.json", fuzz::kCheckpointLoader, state.dump());
  return ok ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_learn_metadata_seeds OUT_DIR\n");
    return 2;
  }
  try {
    return Write(argv[1]);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz_learn_metadata_seeds: %s\n", e.what());
    return 1;
  }
}
