// Fuzzes the model and checkpoint loaders of `learn`: AtomModel::Load, HmrEstimator::Load, SegmenterModel::Load,
// ProbeModel::Load and the trainers' checkpoint loader internal::LoadCheckpoint, on whole files.
//
//   input = one selector byte (0 ATOM, 1 posewatch-hmr, 2 segmenter, 3 checkpoint, 4 probe; modulo 5) + the file
//   make fuzz FUZZERS=learn_models          # seeds: fuzz_learn_models_seeds (learn_models_seeds.cc) at run time
//
// Properties: nothing throws out of a loader (its contract is Status) and nothing crashes; an error is kDataLoss
// (kInvalidArgument too for posewatch-hmr, whose betas may exceed the body model's; kFailedPrecondition too for a
// checkpoint of another run) and its message names the file; a model that loads saves and loads back with the
// same architecture, and a checkpoint that loads returns a state object with the fingerprint it was checked for.
// LibTorch itself is not instrumented (Debian's build): ASan and UBSan watch posewatch code and libFuzzer's
// coverage is posewatch code's edges, so a memory error inside LibTorch shows only when it crashes.
// HmrEstimator::Load gets body_model = "builtin": the file's own body-model path would send the fuzzer reading
// whatever files the mutated path names.
#include <torch/torch.h>

#include <cstdint>
#include <string>

#include "fuzz_util.h"
#include "learn/training/checkpoint.h"
#include "learn_models_seeds.h"
#include "posewatch/body/body_model.h"
#include "posewatch/learn/atom_model.h"
#include "posewatch/learn/hmr_estimator.h"
#include "posewatch/learn/probe_model.h"
#include "posewatch/learn/segmenter_model.h"

using namespace posewatch;
using base::StatusCode;

namespace {

bool NamesFile(const base::Status& s, const std::string& path) {
  return s.message().find(path) != std::string::npos;
}

void CheckError(const base::Status& s, const std::string& path, const char* loader, bool invalid_argument_ok,
                bool failed_precondition_ok) {
  const bool code_ok = s.code() == StatusCode::kDataLoss ||
                       (invalid_argument_ok && s.code() == StatusCode::kInvalidArgument) ||
                       (failed_precondition_ok && s.code() == StatusCode::kFailedPrecondition);
  FUZZ_CHECK(code_ok, std::string(loader) + ": unexpected code: " + s.ToString());
  FUZZ_CHECK(NamesFile(s, path), std::string(loader) + ": error does not name the file: " + s.ToString());
}

// A model that loads saves and loads back with the same architecture (`same` compares the two loaded infos).
template <typename Model, typename Same>
void LoadSaveLoad(const std::string& path, const char* loader, const char* what, const char* saved_name, Same same) {
  base::StatusOr<Model> m = Model::Load(path);
  if (!m.ok()) return CheckError(m.status(), path, loader, false, false);
  const std::string saved = fuzz::ScratchDir() + "/" + saved_name;
  const base::Status s = m->Save(saved);
  FUZZ_CHECK(s.ok(), s.ToString());
  base::StatusOr<Model> back = Model::Load(saved);
  FUZZ_CHECK(back.ok(), std::string("a saved ") + what + " does not load back: " + back.status().ToString());
  FUZZ_CHECK(same(back->info(), m->info()), std::string(what) + " architecture changed in save -> load");
}

void FuzzAtom(const std::string& path) {
  LoadSaveLoad<learn::AtomModel>(path, "AtomModel::Load", "ATOM model", "saved_atom.pt",
                                 [](const auto& a, const auto& b) { return a.architecture == b.architecture; });
}

void FuzzHmr(const std::string& path) {
  learn::HmrEstimator::LoadOptions options;
  options.body_model = "builtin";
  auto m = learn::HmrEstimator::Load(path, options);
  if (!m.ok()) return CheckError(m.status(), path, "HmrEstimator::Load", true, false);
  const std::string saved = fuzz::ScratchDir() + "/saved_hmr.pt";
  const base::Status s = (*m)->Save(saved);
  FUZZ_CHECK(s.ok(), s.ToString());
  auto back = learn::HmrEstimator::Load(saved, options);
  FUZZ_CHECK(back.ok(), "a saved posewatch-hmr model does not load back: " + back.status().ToString());
  FUZZ_CHECK((*back)->info().architecture == (*m)->info().architecture,
             "posewatch-hmr architecture changed in save -> load");
}

void FuzzSegmenter(const std::string& path) {
  LoadSaveLoad<learn::SegmenterModel>(path, "SegmenterModel::Load", "segmenter", "saved_seg.pt",
                                      [](const auto& a, const auto& b) { return a.architecture == b.architecture; });
}

void FuzzProbe(const std::string& path) {
  LoadSaveLoad<learn::ProbeModel>(path, "ProbeModel::Load", "probe", "saved_probe.pt", [](const auto& a, const auto& b) {
    return a.architecture.input_size() == b.architecture.input_size() && a.architecture.hidden == b.architecture.hidden;
  });
}

void FuzzCheckpoint(const std::string& path) {
  fuzz::CheckpointParts parts;
  base::StatusOr<nlohmann::json> state =
      learn::internal::LoadCheckpoint(path, fuzz::kSeedCheckpointFormat, "a fuzz checkpoint",
                                      fuzz::SeedCheckpointFingerprint(), parts.parts());
  if (!state.ok()) return CheckError(state.status(), path, "LoadCheckpoint", false, true);
  FUZZ_CHECK(state->is_object() && state->contains("fingerprint") &&
                 state->at("fingerprint") == fuzz::SeedCheckpointFingerprint(),
             "a checkpoint that loads has another fingerprint than the one checked");
}

}  // namespace

// The built-in body model is generated on first use (seconds under ASan): once here, not in the first input's
// time budget (-timeout).
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  (void)body::BodyModel::Builtin();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::string path = fuzz::WriteScratch(
      "model.pt", std::string_view(reinterpret_cast<const char*>(data) + 1, size - 1));
  switch (data[0] % fuzz::kNumLoaders) {
    case fuzz::kAtomLoader: FuzzAtom(path); break;
    case fuzz::kHmrLoader: FuzzHmr(path); break;
    case fuzz::kSegmenterLoader: FuzzSegmenter(path); break;
    case fuzz::kProbeLoader: FuzzProbe(path); break;
    default: FuzzCheckpoint(path); break;
  }
  return 0;
}
