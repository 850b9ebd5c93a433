// posewatch/base/threads.h — one place that decides how many threads posewatch uses.
//
// Order of precedence: an explicit request (the CLI's --threads) > the POSEWATCH_THREADS environment
// variable > the number of cores the OS reports. Every command calls ConfigureThreads once at start;
// modules that own thread pools (LibTorch, OpenCV) read NumThreads().
//
//   int n = base::ConfigureThreads(flags.threads);   // 0 = automatic
//   base::ParallelFor(num_samples, [&](int64_t i) { Generate(i); });
//
// Thread-safety: ConfigureThreads is meant for start-up; NumThreads and ParallelFor are thread-safe.
#pragma once

#include <cstdint>
#include <functional>

#include "posewatch/base/status.h"

namespace posewatch::base {

/// Resolves and stores the thread count. `requested` > 0 wins; 0 means POSEWATCH_THREADS or the core count.
/// Returns the count in force (>= 1). A malformed POSEWATCH_THREADS is ignored with a warning.
int ConfigureThreads(int requested = 0);
/// The count set by ConfigureThreads (or the automatic value if it was never called).
int NumThreads();
/// Cores reported by the OS (>= 1).
int HardwareThreads();

/// Runs fn(i) for i in [0, n) on up to `threads` threads (0 = NumThreads()). Indices are handed out in
/// increasing order; fn must be safe to call concurrently for distinct i. If fn throws, the first exception
/// is rethrown after all threads stop.
void ParallelFor(int64_t n, const std::function<void(int64_t)>& fn, int threads = 0);

/// Sets glibc malloc tuning that avoids the 2–3x slowdown of mmap/trim churn in training loops
/// (mallopt M_MMAP_MAX=0, M_TRIM_THRESHOLD=1 GiB). Idempotent; a no-op under tcmalloc.
void TuneMalloc();

}  // namespace posewatch::base
