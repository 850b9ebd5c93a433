#include "posewatch/learn/torch_runtime.h"

#include <torch/torch.h>

#include <mutex>
#include <regex>

#include "posewatch/base/logging.h"
#include "posewatch/base/threads.h"

namespace posewatch::learn {

namespace {
std::mutex g_mutex;
bool g_configured = false;
}  // namespace

int ConfigureTorchThreads(int threads) {
  const int n = threads > 0 ? threads : base::NumThreads();
  static bool interop_set = false;
  std::lock_guard<std::mutex> lock(g_mutex);
  g_configured = true;
  if (at::get_num_threads() != n) at::set_num_threads(n);
  if (!interop_set) {
    interop_set = true;
    try {
      at::set_num_interop_threads(n);
    } catch (const std::exception& e) {
      // Another component started LibTorch's inter-op pool first; that is harmless, the pool keeps its size.
      POSEWATCH_LOG(kDebug) << "LibTorch inter-op threads already fixed: " << e.what();
    }
  }
  return n;
}

void EnsureTorchThreadsConfigured() {
  {
    std::lock_guard<std::mutex> lock(g_mutex);
    if (g_configured) return;
  }
  ConfigureTorchThreads(0);
}

bool CudaAvailable() { return torch::cuda::is_available(); }

base::Status CheckDevice(const std::string& device) {
  static const std::regex kPattern("^(cpu|cuda(:[0-9]+)?)$");
  if (!std::regex_match(device, kPattern)) {
    return base::InvalidArgumentError("device '" + device + "': expected cpu, cuda or cuda:N");
  }
  if (device == "cpu") return base::Status::Ok();
  if (!CudaAvailable()) {
    return base::UnavailableError("device '" + device +
                                  "': this LibTorch build or machine has no CUDA device; use --device cpu");
  }
  if (device.size() > 5) {
    const int index = std::stoi(device.substr(5));
    const int count = static_cast<int>(torch::cuda::device_count());
    if (index >= count) {
      return base::UnavailableError("device '" + device + "': only " + std::to_string(count) +
                                    " CUDA device(s) present");
    }
  }
  return base::Status::Ok();
}

std::string TorchVersion() {
  return std::to_string(TORCH_VERSION_MAJOR) + "." + std::to_string(TORCH_VERSION_MINOR) + "." +
         std::to_string(TORCH_VERSION_PATCH);
}

}  // namespace posewatch::learn
