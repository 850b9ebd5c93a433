// Fuzzes the JSON records inside learn's model and checkpoint files with every checksum valid: the input is the
// metadata (or checkpoint state) text itself, which the harness stores in a fresh LibTorch archive — so each
// mutation reaches the loaders' JSON code instead of stopping at io::VerifyZipArchive, as most mutations of a
// whole file do (the learn_models harness).
//
//   input = one selector byte (0 ATOM, 1 posewatch-hmr, 2 segmenter, 3 checkpoint state, 4 probe; modulo 5) + the
//   JSON text
//   make fuzz FUZZERS=learn_metadata        # seeds: fuzz_learn_metadata_seeds (learn_metadata_seeds.cc)
//
// Properties: no crash (deep nesting included), no exception out of a loader; an error is kDataLoss
// (kInvalidArgument too for posewatch-hmr, kFailedPrecondition too for a checkpoint of another run), names the file
// and is under 4 KiB whatever the JSON quotes. The archive holds no weights, so a record that parses still ends in
// kDataLoss at the weights: the properties are about the JSON path.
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

constexpr const char* kKeys[fuzz::kNumLoaders] = {"posewatch_metadata", "posewatch_hmr_metadata",
                                                  "posewatch_segmenter_metadata", "state",
                                                  "posewatch_probe_metadata"};

void CheckError(const base::Status& s, const std::string& path, const char* loader, bool invalid_argument_ok,
                bool failed_precondition_ok) {
  const bool code_ok = s.code() == StatusCode::kDataLoss ||
                       (invalid_argument_ok && s.code() == StatusCode::kInvalidArgument) ||
                       (failed_precondition_ok && s.code() == StatusCode::kFailedPrecondition);
  FUZZ_CHECK(code_ok, std::string(loader) + ": unexpected code: " + s.ToString().substr(0, 300));
  FUZZ_CHECK(s.message().find(path) != std::string::npos,
             std::string(loader) + ": error does not name the file: " + s.ToString().substr(0, 300));
  FUZZ_CHECK(s.message().size() < fuzz::kMaxMessageBytes,
             std::string(loader) + ": message of " + std::to_string(s.message().size()) + " bytes");
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  (void)body::BodyModel::Builtin();  // generated once here, not in the first input's time budget
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const int loader = data[0] % fuzz::kNumLoaders;
  const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
  const std::string path = fuzz::ScratchDir() + "/record.pt";
  {
    torch::serialize::OutputArchive ar;
    ar.write(kKeys[loader], c10::IValue(text));
    ar.save_to(path);
  }
  switch (loader) {
    case 0: {
      auto m = learn::AtomModel::Load(path);
      if (!m.ok()) CheckError(m.status(), path, "AtomModel::Load", false, false);
      break;
    }
    case 1: {
      learn::HmrEstimator::LoadOptions options;
      options.body_model = "builtin";  // the record's own body-model path would send the fuzzer reading files
      auto m = learn::HmrEstimator::Load(path, options);
      if (!m.ok()) CheckError(m.status(), path, "HmrEstimator::Load", true, false);
      break;
    }
    case 2: {
      auto m = learn::SegmenterModel::Load(path);
      if (!m.ok()) CheckError(m.status(), path, "SegmenterModel::Load", false, false);
      break;
    }
    case fuzz::kProbeLoader: {
      auto m = learn::ProbeModel::Load(path);
      if (!m.ok()) CheckError(m.status(), path, "ProbeModel::Load", false, false);
      break;
    }
    default: {
      fuzz::CheckpointParts parts;
      auto state = learn::internal::LoadCheckpoint(path, fuzz::kSeedCheckpointFormat, "a fuzz checkpoint",
                                                   fuzz::SeedCheckpointFingerprint(), parts.parts());
      if (!state.ok()) CheckError(state.status(), path, "LoadCheckpoint", false, true);
      break;
    }
  }
  return 0;
}
