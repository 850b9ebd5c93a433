// fuzz/learn_models_seeds.h — what the learn_models harness and its seed writer share (issue 15): the checkpoint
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

#include "learn/checkpoint.h"

namespace posewatch::fuzz {

/// First byte of a learn_models input: which loader reads the rest (taken modulo 4).
enum LearnLoader : uint8_t { kAtomLoader = 0, kHmrLoader = 1, kSegmenterLoader = 2, kCheckpointLoader = 3 };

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
