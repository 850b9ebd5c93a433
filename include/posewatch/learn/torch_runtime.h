// posewatch/learn/torch_runtime.h — how posewatch drives LibTorch on this machine: threads and devices.
//
// LibTorch starts with one intra-op thread here; every learn entry point calls ConfigureTorchThreads() so that
// training and inference use base::NumThreads() cores (the CLI's --threads / POSEWATCH_THREADS).
//
//   base::ConfigureThreads(flags.threads);
//   learn::ConfigureTorchThreads();
//   POSEWATCH_RETURN_IF_ERROR(learn::CheckDevice("cuda"));   // kUnavailable on a CPU-only build
//
// Thread-safety: all functions are safe to call from any thread; ConfigureTorchThreads sets process-wide state.
#pragma once

#include <string>

#include "posewatch/base/status.h"

namespace posewatch::learn {

/// Sets LibTorch's intra-op thread count to `threads` (> 0) or base::NumThreads() (0), and — once per process,
/// as LibTorch allows it only once — the inter-op thread count to the same value. Returns the intra-op count.
int ConfigureTorchThreads(int threads = 0);

/// What every learn entry point (model creation and loading, training, monitors, segmenters) calls: the first call in
/// a process runs ConfigureTorchThreads(0) unless ConfigureTorchThreads was already called explicitly; later calls do
/// nothing, so an explicit choice (a test's, a host application's) is never overridden.
void EnsureTorchThreadsConfigured();

/// True when this LibTorch build has CUDA and a device is present.
bool CudaAvailable();

/// Checks a device name: "cpu", "cuda" or "cuda:N". Errors: kInvalidArgument (malformed name, naming it and the
/// accepted forms), kUnavailable ("cuda" requested where CudaAvailable() is false, or N beyond the device count).
base::Status CheckDevice(const std::string& device);

/// The LibTorch version this module was built against, e.g. "1.13.1".
std::string TorchVersion();

}  // namespace posewatch::learn
