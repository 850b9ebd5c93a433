// src/learn/distributed/sync_batch_norm.h — BatchNorm synchronised across distributed ranks (internal).
//
// The networks call Normalize(bn, x) where they would call bn->forward(x). Without a synchroniser installed on
// the calling thread, or in eval mode, that is exactly bn->forward(x). While a ScopedSyncBatchNorm is alive on
// the thread (the trainers install one for a distributed run), a training-mode forward normalises with the mean
// and variance of the *global* batch (every rank's examples), updates the running statistics with them as one
// BatchNorm over the global batch would, and its backward reduces the two per-channel gradient sums across ranks:
// with gradients averaged afterwards (GradientAverager), W ranks train exactly as one process with the W-times
// larger batch, up to float summation order.
//
//   internal::ScopedSyncBatchNorm sync(comm.get());        // null comm: nothing changes
//   torch::Tensor y = internal::Normalize(*bn1, x);
//
// Failures: a collective that fails inside forward or backward throws internal::DistributedError (process_group.h),
// which the trainers report as kUnavailable.
#pragma once

#include <torch/torch.h>

namespace posewatch::learn::internal {

class Communicator;

/// Installs `comm` as the calling thread's BatchNorm synchroniser for the scope (the previous one is restored).
class ScopedSyncBatchNorm {
 public:
  explicit ScopedSyncBatchNorm(Communicator* comm);
  ~ScopedSyncBatchNorm();
  ScopedSyncBatchNorm(const ScopedSyncBatchNorm&) = delete;
  ScopedSyncBatchNorm& operator=(const ScopedSyncBatchNorm&) = delete;

 private:
  Communicator* previous_;
};

torch::Tensor Normalize(torch::nn::BatchNorm1dImpl& bn, const torch::Tensor& x);
torch::Tensor Normalize(torch::nn::BatchNorm2dImpl& bn, const torch::Tensor& x);

}  // namespace posewatch::learn::internal
