#include "posewatch/learn/precision.h"

#include <torch/torch.h>

#if defined(__x86_64__) || defined(__i386__)
#include <cpuid.h>
#endif

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cstdlib>

#include "posewatch/base/logging.h"

namespace posewatch::learn {
namespace {

// The instruction set, checked once: it does not change while the process runs.
bool CpuHasAvx512Bf16() {
#if defined(__x86_64__) || defined(__i386__)
  static const bool has = [] {
    // __builtin_cpu_supports("avx512f") also checks that the OS saves the AVX-512 registers (XGETBV).
    if (!__builtin_cpu_supports("avx512f")) return false;
    unsigned a = 0, b = 0, c = 0, d = 0;
    if (__get_cpuid_count(7, 1, &a, &b, &c, &d) == 0) return false;
    return ((a >> 5) & 1u) != 0;  // AVX512_BF16
  }();
  return has;
#else
  return false;
#endif
}

bool DisabledByEnvironment() {
  const char* v = std::getenv("POSEWATCH_DISABLE_BF16");
  return v != nullptr && v[0] != '\0' && std::string(v) != "0";
}

}  // namespace

std::string_view ToString(Precision precision) {
  switch (precision) {
    case Precision::kFp32: return "fp32";
    case Precision::kBf16: return "bf16";
    case Precision::kAuto: return "auto";
  }
  return "unknown";
}

base::StatusOr<Precision> PrecisionFromString(std::string_view name) {
  std::string n(name);
  std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return std::tolower(c); });
  if (n == "fp32" || n == "float32") return Precision::kFp32;
  if (n == "bf16" || n == "bfloat16") return Precision::kBf16;
  if (n == "auto") return Precision::kAuto;
  return base::InvalidArgumentError("precision '" + std::string(name) + "': expected fp32, bf16 or auto");
}

base::Status CheckPrecision(std::string_view owner, Precision precision) {
  if (precision == Precision::kFp32 || precision == Precision::kBf16 || precision == Precision::kAuto) {
    return base::Status::Ok();
  }
  return base::InvalidArgumentError(std::string(owner) + ".precision: expected fp32, bf16 or auto, found " +
                                    std::to_string(static_cast<int>(precision)));
}

std::string Bf16UnavailableReason() {
  if (DisabledByEnvironment()) return "POSEWATCH_DISABLE_BF16 is set";
  if (!CpuHasAvx512Bf16()) return "this CPU has no AVX-512 BF16 instructions";
  if (!at::hasMKLDNN()) return "this LibTorch has no oneDNN";
  return "";
}

bool Bf16Available() { return Bf16UnavailableReason().empty(); }

Precision ResolvePrecision(Precision requested) {
  if (requested == Precision::kFp32) return Precision::kFp32;
  const std::string why = Bf16UnavailableReason();
  if (why.empty()) return Precision::kBf16;
  // One line per process: every model and trainer of a run resolves its own precision.
  static std::atomic<bool> said{false};
  if (!said.exchange(true)) {
    POSEWATCH_LOG(kInfo) << "precision " << ToString(requested) << ": running in fp32 (" << why << ")";
  }
  return Precision::kFp32;
}

}  // namespace posewatch::learn
