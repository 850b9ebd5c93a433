// posewatch/learn/distributed.h — data-parallel training across processes and machines (LibTorch's c10d with
// Gloo): which process this is, where the others meet, and how long a collective may wait.
//
//   learn::AtomTrainOptions options;
//   POSEWATCH_ASSIGN_OR_RETURN(options.distributed, learn::DistributedFromEnvironment());  // torchrun's variables
//   // WORLD_SIZE=2 RANK=1 LOCAL_RANK=1 MASTER_ADDR=10.0.0.1 MASTER_PORT=29500 -> rank 1 of 2
//   POSEWATCH_ASSIGN_OR_RETURN(learn::AtomTrainSummary s, learn::TrainOnExamples(train, val, options, &model));
//
// Contract (the trainers that take a DistributedOptions: ATOM's TrainOnExamples and posewatch-hmr's TrainHmr):
// - world_size == 1 is the ordinary single-process run, bit for bit; nothing is opened.
// - Rendezvous through c10d's TCPStore on master_addr:master_port (rank 0 serves it); then rank 0's parameters
//   and buffers are broadcast to every rank.
// - `batch_size` is per rank: a step trains world_size · batch_size examples. Each epoch's shuffled order is the
//   same on every rank (the seed and the epoch); rank r takes its own slice of every global batch, so the ranks
//   see distinct examples and together exactly the examples a single process with the global batch sees.
// - Gradients are averaged across ranks in buckets, each bucket's all-reduce starting during backward as soon as
//   its gradients are ready. BatchNorm is synchronised (unless sync_batch_norm is false): its mean and variance are
//   those of the global batch (forward and backward), so 2 ranks × batch 16 follow 1 process × batch 32 up to
//   float summation order.
// - Validation is split across ranks and its predictions gathered, so every rank computes the same score and
//   makes the same best-epoch, early-stopping and time-budget decisions (rank 0's clock decides the budget).
// - Only rank 0 writes checkpoints and the model file (atomically). `--resume`: every rank reads the checkpoint,
//   so its path must be visible to every rank (the same machine or a shared file system); the ranks check that
//   they all resumed from the same step.
// - A rank that dies or hangs makes every other rank fail with kUnavailable naming the operation, within
//   timeout_seconds (a closed connection is reported at once).
#pragma once

#include <string>

#include "posewatch/base/status.h"

namespace posewatch::learn {

struct DistributedOptions {
  /// Number of processes taking part (WORLD_SIZE). Range [1, 4096]. Default 1: not distributed.
  int world_size = 1;
  /// This process's index (RANK). Range [0, world_size). Default 0. Rank 0 serves the rendezvous, writes the
  /// checkpoints and the model, and reports progress.
  int rank = 0;
  /// This process's index on its machine (LOCAL_RANK). Range [0, world_size). Default 0. Informational on CPU
  /// (it would pick the GPU on a CUDA build).
  int local_rank = 0;
  /// Host of rank 0 (MASTER_ADDR): a name or an address every rank can reach. Default "127.0.0.1".
  std::string master_addr = "127.0.0.1";
  /// Port of the rendezvous on master_addr (MASTER_PORT). Range [1, 65535]. Default 29500 (torchrun's).
  int master_port = 29500;
  /// Longest wait, in seconds, for the rendezvous and for any one collective before the run fails with
  /// kUnavailable. Range [1, 86400]. Default 60.
  double timeout_seconds = 60.0;
  /// Synchronise BatchNorm across ranks (the global batch's statistics; see the contract above). false = each
  /// rank normalises with its own batch's statistics, as DistributedDataParallel does by default: two
  /// latency-bound all-reduces per BatchNorm layer and step fewer (42 for a ResNet-18; about 1.7 ms each on this
  /// 2-core machine's loopback), but the run no longer follows the single process with the global batch.
  /// Default true.
  bool sync_batch_norm = true;

  bool enabled() const { return world_size > 1; }
  /// kInvalidArgument naming the field, the range and the value.
  base::Status Validate() const;
  /// {"world_size", "rank", "local_rank", "master", "timeout_seconds"} as a JSON object text.
  std::string ToJson() const;
};

/// `defaults` with every one of WORLD_SIZE, RANK, LOCAL_RANK, MASTER_ADDR and MASTER_PORT that is set in the
/// environment taken from it (torchrun's contract), then validated. Errors: kInvalidArgument naming the variable
/// and its value (not an integer, out of range).
base::StatusOr<DistributedOptions> DistributedFromEnvironment(const DistributedOptions& defaults = {});

/// Parses "HOST:PORT" (the CLI's --master) into options->master_addr / master_port. Errors: kInvalidArgument
/// naming `what` and the value.
base::Status ParseMasterAddress(const std::string& value, const std::string& what, DistributedOptions* options);

}  // namespace posewatch::learn
