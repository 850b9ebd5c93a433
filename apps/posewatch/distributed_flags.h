// apps/posewatch/distributed_flags.h — the distributed-training flags that `train` and `train-estimator` share.
//
//   DistributedFlags dist;
//   dist.Add(app);                                              // --world-size --rank --local-rank --master --dist-timeout
//   POSEWATCH_ASSIGN_OR_RETURN(options.distributed, dist.Resolve());
//
// Precedence: a flag given on the command line, else torchrun's environment (WORLD_SIZE, RANK, LOCAL_RANK,
// MASTER_ADDR, MASTER_PORT; `posewatch launch` sets them), else one process. Only rank 0 writes files and shows
// progress; the other ranks log warnings and errors only.
#pragma once

#include <CLI/CLI.hpp>

#include <string>

#include "command.h"
#include "posewatch/base/logging.h"
#include "posewatch/base/status.h"
#include "posewatch/learn/distributed.h"

namespace posewatch::cli {

class DistributedFlags {
 public:
  void Add(CLI::App& app) {
    world_opt_ = app.add_option("--world-size", world_size_,
                                "Distributed training: number of processes (default: $WORLD_SIZE, else 1); see "
                                "`posewatch launch`")
                     ->check(CLI::Range(1, 4096))
                     ->group("Distributed");
    rank_opt_ = app.add_option("--rank", rank_, "This process's rank, 0-based (default: $RANK, else 0)")
                    ->check(CLI::Range(0, 4095))
                    ->group("Distributed");
    local_opt_ = app.add_option("--local-rank", local_rank_, "Rank on this machine (default: $LOCAL_RANK, else 0)")
                     ->check(CLI::Range(0, 4095))
                     ->group("Distributed");
    master_opt_ = app.add_option("--master", master_,
                                 "HOST:PORT of rank 0's rendezvous (default: $MASTER_ADDR:$MASTER_PORT, else "
                                 "127.0.0.1:29500)")
                      ->group("Distributed");
    app.add_option("--dist-timeout", timeout_s_,
                   "Seconds a rendezvous or a collective may wait for the other ranks before failing")
        ->check(CLI::Range(1.0, 86400.0))
        ->capture_default_str()
        ->group("Distributed");
    app.add_flag("--no-sync-bn", no_sync_bn_,
                 "BatchNorm statistics per rank (DDP's default) instead of the global batch's: fewer all-reduces, "
                 "but no longer the single process's trajectory")
        ->group("Distributed");
  }

  base::StatusOr<learn::DistributedOptions> Resolve() const {
    POSEWATCH_ASSIGN_OR_RETURN(learn::DistributedOptions o, learn::DistributedFromEnvironment());
    if (world_opt_ != nullptr && world_opt_->count() > 0) o.world_size = world_size_;
    if (rank_opt_ != nullptr && rank_opt_->count() > 0) o.rank = rank_;
    if (local_opt_ != nullptr && local_opt_->count() > 0) o.local_rank = local_rank_;
    if (master_opt_ != nullptr && master_opt_->count() > 0) {
      POSEWATCH_RETURN_IF_ERROR(learn::ParseMasterAddress(master_, "--master", &o));
    }
    o.timeout_seconds = timeout_s_;
    o.sync_batch_norm = !no_sync_bn_;
    if (o.rank >= o.world_size) {
      return base::InvalidArgumentError("--rank " + std::to_string(o.rank) + ": expected a rank below the world size " +
                                        std::to_string(o.world_size) + " (--world-size or $WORLD_SIZE)");
    }
    POSEWATCH_RETURN_IF_ERROR(o.Validate());
    return o;
  }

  /// For a rank other than 0: progress bars off and warnings and errors only (rank 0 speaks for the run).
  static GlobalFlags ForRank(const GlobalFlags& global, const learn::DistributedOptions& o) {
    GlobalFlags g = global;
    if (o.rank != 0) {
      g.quiet = true;
      base::SetLogLevel(base::LogLevel::kWarning);
    }
    return g;
  }

 private:
  int world_size_ = 1;
  int rank_ = 0;
  int local_rank_ = 0;
  std::string master_;
  double timeout_s_ = learn::DistributedOptions{}.timeout_seconds;
  bool no_sync_bn_ = false;
  CLI::Option* world_opt_ = nullptr;
  CLI::Option* rank_opt_ = nullptr;
  CLI::Option* local_opt_ = nullptr;
  CLI::Option* master_opt_ = nullptr;
};

}  // namespace posewatch::cli
