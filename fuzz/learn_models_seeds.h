// fuzz/learn_models_seeds.h — what the learn_models harness and its seed writer share: the checkpoint
// layout the harness loads with internal::LoadCheckpoint, and the selector bytes of its inputs.
//
//   fuzz::CheckpointParts parts;   // a fresh tiny network + optimizer + extra tensors for each load
//   learn::internal::LoadCheckpoint(path, fuzz::kSeedCheckpointFormat, "a fuzz checkpoint",
//                                   fuzz::SeedCheckpointFingerprint(), parts.parts());
//
// The checkpoint loader is the trainers' one; its network is a 4 -> 2 linear layer instead of a trainer's, so a
// whole checkpoint is a few KiB and the fuzzer's mutations reach the state JSON and the archive's records.
#pragma once

#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include <cstdint>
#include <vector>

#include "learn/training/checkpoint.h"
#include "posewatch/learn/probe_model.h"

namespace posewatch::fuzz {

/// First byte of a learn_models / learn_metadata input: which loader reads the rest (taken modulo kNumLoaders).
enum LearnLoader : uint8_t {
  kAtomLoader = 0,
  kHmrLoader = 1,
  kSegmenterLoader = 2,
  kCheckpointLoader = 3,
  kProbeLoader = 4,
  kNumLoaders = 5
};

/// The smallest probe the seeds write: black-box, one hidden layer of 4, unit statistics.
inline learn::ProbeModelInfo TinyProbeInfo() {
  learn::ProbeModelInfo info;
  info.architecture.inputs = learn::ProbeInputs::kOutputs;
  info.architecture.hidden = {4};
  info.input_mean.assign(static_cast<size_t>(info.architecture.input_size()), 0.f);
  info.input_std.assign(static_cast<size_t>(info.architecture.input_size()), 1.f);
  return info;
}

inline constexpr const char* kSeedCheckpointFormat = "posewatch-fuzz-checkpoint";

/// The fingerprint the seeds are written with and the harness checks for.
inline nlohmann::json SeedCheckpointFingerprint() { return {{"epochs", 2}, {"seed", 5}, {"head_hidden", {16}}}; }

/// One checkpoint's parts: a Linear(4, 2), an Adam optimizer over it and the extra tensors.
struct CheckpointParts {
  torch::nn::Linear net{4, 2};
  torch::optim::Adam optimizer{net->parameters(), torch::optim::AdamOptions(1e-3)};
  std::vector<torch::Tensor> extra;
  learn::internal::CheckpointParts parts() { return {&*net, &optimizer, &extra}; }
};

}  // namespace posewatch::fuzz
