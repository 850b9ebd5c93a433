// src/learn/distributed/process_group.h — the trainers' view of c10d (internal): one ProcessGroupGloo over a TCPStore
// rendezvous, the collectives the training loops need, the distributed sampler's slice of a global batch, and
// gradient averaging in buckets overlapped with backward.
//
//   POSEWATCH_ASSIGN_OR_RETURN(std::unique_ptr<internal::Communicator> comm,
//                              internal::Communicator::Connect(options.distributed));   // null when world_size 1
//   POSEWATCH_RETURN_IF_ERROR(internal::BroadcastModule(comm.get(), net));               // rank 0's weights
//   internal::GradientAverager averager(comm.get(), net.parameters());                   // hooks on every parameter
//   ...  loss.backward();  POSEWATCH_RETURN_IF_ERROR(averager.Finish());  optimizer.step();
//
// Every function here takes a possibly null Communicator* and is then the single-process identity, so the
// trainers have one code path. Errors: kUnavailable "distributed rank R of W: <operation>: <what Gloo said>"
// when a peer closed its connection or a collective waited longer than the timeout (never a throw: what c10d
// throws is caught here). Collectives must be called by every rank in the same order (the trainers' loops make
// the same decisions on every rank for that reason).
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/learn/distributed.h"

namespace posewatch::learn::internal {

/// What a collective inside forward or backward (synchronised BatchNorm) throws when a peer is gone; the
/// trainers' catch (TorchError) turns it into kUnavailable with this message.
class DistributedError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Communicator {
 public:
  /// Null for a single-process run (options.world_size == 1); otherwise the rendezvous (rank 0 serves it and
  /// waits for every rank) and a Gloo process group, ended by a barrier: it returns only once every rank holds
  /// every connection, so a rank may close its communicator at once without failing a slower peer's rendezvous.
  /// Errors: Validate()'s; kUnavailable naming the address when the rendezvous fails or times out (rank 0's port
  /// in use, an unreachable master, a missing rank).
  static base::StatusOr<std::unique_ptr<Communicator>> Connect(const DistributedOptions& options);
  ~Communicator();

  int rank() const { return options_.rank; }
  int world_size() const { return options_.world_size; }

  /// Sums each tensor (contiguous float/double/int64 CPU) across ranks, in place, all in one c10d call.
  base::Status AllReduceSum(std::vector<torch::Tensor>& tensors, const std::string& what);
  /// The maximum of each across ranks, in place.
  base::Status AllReduceMax(std::vector<torch::Tensor>& tensors, const std::string& what);
  /// Rank `root`'s values to every rank, in place.
  base::Status Broadcast(std::vector<torch::Tensor>& tensors, int root, const std::string& what);
  /// Waits for every rank.
  base::Status Barrier(const std::string& what);

  /// Starts an asynchronous sum of `flat` (one contiguous tensor); Wait() on the handle finishes it.
  class Pending {
   public:
    base::Status Wait();
    bool valid() const { return work_ != nullptr; }
   private:
    friend class Communicator;
    std::shared_ptr<void> work_;  // c10d::Work, opaque: c10d's headers stay out of the trainers
    std::string what_;
    const Communicator* owner_ = nullptr;
  };
  base::StatusOr<Pending> StartAllReduceSum(torch::Tensor flat, const std::string& what);

  /// "distributed rank R of W: what: message" as kUnavailable.
  base::Status Failure(const std::string& what, const std::string& message) const;

 private:
  struct Groups;  // the c10d store and process group
  Communicator(const DistributedOptions& options, std::unique_ptr<Groups> groups);
  DistributedOptions options_;
  std::unique_ptr<Groups> groups_;
};

/// This rank's part of a global batch [begin, begin + count) of a shuffled order: contiguous slices, the first
/// count % W ranks one example more. A single process (null comm) gets all of it.
struct Slice {
  int64_t begin = 0;
  int64_t count = 0;
};
Slice RankSlice(const Communicator* comm, int64_t begin, int64_t count);

/// Rank 0's parameters and buffers into every rank's `module` (no-op for null comm).
base::Status BroadcastModule(Communicator* comm, torch::nn::Module& module);
/// Rank 0's buffers only (BatchNorm running statistics): before validation when BatchNorm is not synchronised,
/// so that every rank validates the model rank 0 saves (no-op for null comm).
base::Status BroadcastBuffers(Communicator* comm, torch::nn::Module& module);

/// The start of a distributed run: checks that every rank holds the same `position` (the trainer's epoch and step
/// after --resume; `position_text` says this rank's in words), then broadcasts rank 0's weights. Errors:
/// kFailedPrecondition naming the checkpoint every rank must read when the ranks start at different points. Null
/// comm: Ok.
base::Status StartTogether(Communicator* comm, torch::nn::Module& module, const std::vector<double>& position,
                           const std::string& position_text, const std::string& checkpoint_path);

/// Sums `values` (one double per entry) across ranks (identity for null comm).
base::StatusOr<std::vector<double>> SumAcrossRanks(Communicator* comm, const std::vector<double>& values,
                                                   const std::string& what);

/// Averages the gradients of `parameters` across ranks after each backward. Buckets of about `bucket_bytes`
/// (in reverse parameter order, the order backward produces them) are copied out by a hook on each parameter and
/// all-reduced asynchronously as soon as the bucket is complete; Finish() launches what backward did not reach
/// (a parameter without a gradient counts as zero), waits, and writes the averages into every .grad. A null
/// comm installs nothing and Finish() returns Ok.
class GradientAverager {
 public:
  GradientAverager(Communicator* comm, std::vector<torch::Tensor> parameters, int64_t bucket_bytes = 25 << 20);
  ~GradientAverager();
  GradientAverager(const GradientAverager&) = delete;
  GradientAverager& operator=(const GradientAverager&) = delete;
  /// Call after backward, before the optimizer's step.
  base::Status Finish();
  int64_t num_buckets() const { return static_cast<int64_t>(buckets_.size()); }

 private:
  struct Bucket {
    std::vector<size_t> params;  // indices into parameters_
    std::vector<int64_t> offsets;
    torch::Tensor flat;
    int64_t ready = 0;
    Communicator::Pending pending;
    base::Status launch_status;
  };
  void OnGradient(size_t param, const torch::Tensor& grad);
  void Launch(Bucket& bucket);

  Communicator* comm_;
  std::vector<torch::Tensor> parameters_;
  std::vector<Bucket> buckets_;
  std::vector<size_t> bucket_of_;   // parameter -> bucket
  std::vector<size_t> slot_of_;     // parameter -> index within its bucket
  std::vector<bool> arrived_;
  std::vector<unsigned> hook_ids_;
  size_t next_launch_ = 0;          // the first bucket not yet launched this step
};

}  // namespace posewatch::learn::internal
