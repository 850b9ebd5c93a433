// src/learn/training/training_loop.h — the machinery every trainer of `learn` shares (ATOM, the segmenter,
// posewatch-hmr): the learning-rate schedules, the steps of an epoch, the optimizer's learning rate, wall-clock
// timing, the progress-or-cancel check with its message, and why a run stopped. Internal: no public header
// includes it.
//
//   const internal::EpochPlan plan = internal::PlanEpoch(n_train, options.batch_size);
//   for (int e = 0; e < options.epochs; ++e) {
//     internal::SetLearningRate(optimizer, internal::CosineLearningRate(lr, final_fraction, e, options.epochs));
//     for (int64_t s = 0; s < plan.steps; ++s) {
//       ...
//       if (!internal::ContinueTraining(options.progress, {stage, seen, plan.examples, detail})) {
//         return base::CancelledError("... interrupted" + internal::CheckpointHint(options.checkpoint_path));
//       }
//     }
//   }
//
// Determinism: every function here is a pure function of its arguments (apart from the clock and the process-wide
// cancellation flag), so the trainers' trajectories depend only on their options and seeds.
#pragma once

#include <torch/torch.h>

#include <chrono>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "posewatch/base/progress.h"
#include "posewatch/learn/stop_reason.h"

namespace posewatch::learn {

namespace internal {

using Clock = std::chrono::steady_clock;

/// Seconds from a to b.
inline double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

/// BatchNorm's training statistics need at least two examples per batch: a final partial batch smaller than
/// this is dropped from the epoch.
inline constexpr int64_t kMinBatchForBatchNorm = 2;

/// The optimisation steps of one epoch over n examples in batches of `batch_size`: the full batches plus the
/// final partial one when it holds at least `min_remainder` examples (kMinBatchForBatchNorm; a distributed run
/// asks for at least one per rank as well, the batch being split between the ranks).
struct EpochPlan {
  int64_t steps = 0;     ///< optimisation steps per epoch
  int64_t examples = 0;  ///< examples trained per epoch (n minus a dropped remainder)
};
EpochPlan PlanEpoch(int64_t n, int64_t batch_size, int64_t min_remainder = kMinBatchForBatchNorm);

/// Cosine decay from `peak` at t = 0 to peak · final_fraction at t = 1 (t clamped to [0, 1]).
double CosineDecay(double peak, double final_fraction, double t);

/// The per-epoch cosine schedule of ATOM and the segmenter: CosineDecay at t = epoch / (epochs - 1); `peak`
/// throughout when epochs <= 1.
double CosineLearningRate(double peak, double final_fraction, int epoch, int epochs);

/// posewatch-hmr's per-step schedule: a linear warm-up over the first round(warmup_fraction · total) steps
/// (step + 1) / warm · peak, then CosineDecay over the remaining steps.
double WarmupCosineLearningRate(double peak, double final_fraction, double warmup_fraction, int64_t step,
                                int64_t total);

/// Sets the learning rate of every parameter group of an AdamW optimizer (the optimizer of every trainer here).
void SetLearningRate(torch::optim::Optimizer& optimizer, double learning_rate);

/// The global L2 norm of the parameters' gradients (those without a gradient count as zero); when max_norm > 0
/// and the norm is larger, every gradient is scaled by max_norm / norm so that the global norm becomes max_norm.
/// Returns the norm before scaling (each parameter's norm by LibTorch, combined in double).
double ClipGradientNorm(const std::vector<torch::Tensor>& parameters, double max_norm);

/// At most max_count of `indices`, evenly spaced (index floor(k · size / max_count) for k < max_count); all of
/// them when max_count <= 0 or there are no more than max_count.
std::vector<int64_t> EvenlySpaced(const std::vector<int64_t>& indices, int64_t max_count);

/// Reports progress and checks Ctrl-C: false when the callback returned false or base::CancellationRequested().
inline bool ContinueTraining(const base::ProgressCallback& progress, const base::ProgressUpdate& update) {
  return base::ReportProgress(progress, update) && !base::CancellationRequested();
}

/// The end of a cancellation message: "; checkpoint saved to P, rerun with --resume", or, without a checkpoint
/// path, " (no checkpoint path: progress is lost)".
std::string CheckpointHint(const std::string& checkpoint_path);

}  // namespace internal
}  // namespace posewatch::learn
