// src/learn/nn/autocast.h — private: a scope in which LibTorch's CPU autocast runs eligible operations in bfloat16.
//
// Autocast is thread-local state: the guard sets it for the calling thread only and restores what was there.
// Inside, oneDNN runs convolutions and matrix products in bfloat16 (their float32 weights are cast on the way
// in; gradients flow back to the float32 weights), BatchNorm keeps float32 statistics, and other operations
// follow their inputs. Callers convert what leaves the scope back to float32.
#pragma once

#include <ATen/autocast_mode.h>

namespace posewatch::learn::internal {

class ScopedAutocast {
 public:
  /// `bf16` false: a no-op guard (float32 as before), so call sites need no branch.
  explicit ScopedAutocast(bool bf16) : active_(bf16) {
    if (!active_) return;
    was_enabled_ = at::autocast::is_cpu_enabled();
    was_dtype_ = at::autocast::get_autocast_cpu_dtype();
    at::autocast::set_autocast_cpu_dtype(at::kBFloat16);
    at::autocast::set_cpu_enabled(true);
  }
  ~ScopedAutocast() {
    if (!active_) return;
    at::autocast::set_cpu_enabled(was_enabled_);
    at::autocast::set_autocast_cpu_dtype(was_dtype_);
    // The cast weights are cached per scope; outside every scope, release them (and never reuse stale copies
    // after an optimiser step).
    if (!was_enabled_) at::autocast::clear_cache();
  }
  ScopedAutocast(const ScopedAutocast&) = delete;
  ScopedAutocast& operator=(const ScopedAutocast&) = delete;

 private:
  bool active_ = false;
  bool was_enabled_ = false;
  at::ScalarType was_dtype_ = at::kBFloat16;
};

}  // namespace posewatch::learn::internal
