// posewatch/learn/precision.h — the arithmetic the networks run in on CPU: float32 or bfloat16 mixed precision.
//
//   POSEWATCH_ASSIGN_OR_RETURN(learn::Precision p, learn::PrecisionFromString(flags.precision));  // "auto"
//   options.precision = p;                       // HmrTrainOptions, AtomTrainOptions, LoadOptions, ...
//   learn::Precision used = learn::ResolvePrecision(p);   // kBf16 or kFp32, never kAuto
//
// bf16 is mixed precision: the convolutional encoders (and the whole U-Net segmenter) run under LibTorch's CPU
// autocast, which computes convolutions and matrix products in bfloat16 through oneDNN, and posewatch-hmr's
// regressor runs its two hidden layers in bfloat16 too; the weights stay float32 (the optimiser's master copy),
// and that regressor's decoder, ATOM's head, the losses and everything the library returns stay float32. It pays
// only on CPUs with AVX-512 BF16 instructions; elsewhere oneDNN emulates bfloat16 and is slower than float32, so
// kAuto and kBf16 both fall back to kFp32 there. The environment variable
// POSEWATCH_DISABLE_BF16=1 forces that fallback (tests, or a machine where bf16 misbehaves).
//
// Thread-safety: all functions are safe to call from any thread.
#pragma once

#include <string>
#include <string_view>

#include "posewatch/base/status.h"

namespace posewatch::learn {

enum class Precision {
  kFp32,  ///< float32 everywhere (bit-identical to builds without this option)
  kBf16,  ///< bfloat16 autocast for the encoders, float32 weights, heads and losses
  kAuto,  ///< kBf16 where Bf16Available(), else kFp32
};

/// "fp32", "bf16", "auto".
std::string_view ToString(Precision precision);
/// Parses the names above (case-insensitive). Errors: kInvalidArgument naming the value and the accepted ones.
base::StatusOr<Precision> PrecisionFromString(std::string_view name);

/// An Options struct's Validate() step: kInvalidArgument "<owner>.precision: expected fp32, bf16 or auto, found N"
/// for a value outside the enum (a cast integer, a corrupt record).
base::Status CheckPrecision(std::string_view owner, Precision precision);

/// True when this CPU has AVX-512 BF16 (CPUID leaf 7 subleaf 1, EAX bit 5, with AVX-512 enabled by the OS),
/// LibTorch has oneDNN, and POSEWATCH_DISABLE_BF16 is unset, empty or "0". The environment is read on every call.
bool Bf16Available();
/// Why Bf16Available() is false ("" when it is true), for the fallback's info line and error messages.
std::string Bf16UnavailableReason();

/// kFp32 -> kFp32; kAuto -> kBf16 when Bf16Available(), else kFp32; kBf16 -> kBf16, or kFp32 where bf16 is
/// unavailable, logging one info line (once per process) that says why.
Precision ResolvePrecision(Precision requested);

}  // namespace posewatch::learn
