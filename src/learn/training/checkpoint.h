// src/learn/training/checkpoint.h — trainer checkpoints and the run fingerprint that guards `--resume`. Internal.
//
// A checkpoint is one LibTorch archive: "model" (the network), "optimizer" (its state), optionally "extra" (more
// tensors: ATOM's best-epoch weights) and "state", a JSON object text with "format", "fingerprint" and whatever
// the trainer records (step, epoch, sums, history). It is written atomically (temporary file, then rename).
//
// The fingerprint is an allow-list: each trainer names the options fields that shape its trajectory
// (`trajectory`) and the ones that do not (`bookkeeping`: paths, thread counts, budgets that only cut a run short).
// Fingerprint() refuses an options JSON with a key in neither list, so a new field cannot silently break resume:
// the trainers' tests build a fingerprint of the default options, and fail until the field is classified.
//
//   const nlohmann::json fp = internal::Fingerprint(json::parse(options.ToJson()), kAtomFingerprintFields);
//   POSEWATCH_RETURN_IF_ERROR(internal::SaveCheckpoint(path, kFormat, state, {&net, &optimizer, &best}));
//   POSEWATCH_ASSIGN_OR_RETURN(nlohmann::json state, internal::LoadCheckpoint(path, kFormat, "an ATOM checkpoint",
//                                                                               fp, {&net, &optimizer, &best}));
#pragma once

#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include <string>
#include <vector>

#include "posewatch/base/status.h"

namespace posewatch::learn::internal {

/// How a trainer's options fields take part in the resume check.
struct FingerprintFields {
  std::vector<std::string> trajectory;   ///< fields whose values must match for a run to resume
  std::vector<std::string> bookkeeping;  ///< fields that may change between the run and its resume
};

/// The `trajectory` fields of `options` (a JSON object: the trainer's ToJson). Throws std::logic_error (a broken
/// invariant of the code, not of the input) naming a key of `options` that is in neither list.
nlohmann::json Fingerprint(const nlohmann::json& options, const FingerprintFields& fields);

/// "" when equal, else the first difference: "epochs: this run has 8, the checkpoint 6", "x (missing in the
/// checkpoint)", "x (only in the checkpoint)"; nested objects give dotted keys.
std::string FirstDifference(const nlohmann::json& mine, const nlohmann::json& theirs, const std::string& prefix = "");

/// What a checkpoint holds besides its state JSON. `extra` may be null (nothing written / read).
struct CheckpointParts {
  torch::nn::Module* net = nullptr;
  torch::optim::Optimizer* optimizer = nullptr;
  std::vector<torch::Tensor>* extra = nullptr;
};

/// Writes the checkpoint atomically; `state` gets "format" set. Errors: those of base::AtomicFile, kInternal
/// naming the path when LibTorch fails.
base::Status SaveCheckpoint(const std::string& path, const char* format, nlohmann::json state,
                            const CheckpointParts& parts);

/// Opens a checkpoint of `format`, checks its fingerprint against `fingerprint` and loads the network, the
/// optimizer and the extra tensors. Returns the state JSON (the trainer reads its own fields from it; a missing
/// field throws nlohmann::json::exception, which the trainer reports as kDataLoss). Errors: kDataLoss naming the
/// file (not a readable archive, another format, missing or corrupt entries), kFailedPrecondition naming the
/// first differing field (the checkpoint of another run).
base::StatusOr<nlohmann::json> LoadCheckpoint(const std::string& path, const char* format, const std::string& kind,
                                              const nlohmann::json& fingerprint, const CheckpointParts& parts);

}  // namespace posewatch::learn::internal
