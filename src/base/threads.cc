#include "posewatch/base/threads.h"

#include <malloc.h>

#include <atomic>
#include <cstdlib>
#include <exception>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "posewatch/base/logging.h"

namespace posewatch::base {
namespace {
std::atomic<int> g_threads{0};

int AutomaticThreads() {
  if (const char* env = std::getenv("POSEWATCH_THREADS"); env != nullptr && *env != '\0') {
    char* end = nullptr;
    const long v = std::strtol(env, &end, 10);
    if (end != nullptr && *end == '\0' && v >= 1 && v <= 4096) return static_cast<int>(v);
    POSEWATCH_LOG(kWarning) << "POSEWATCH_THREADS='" << env << "' is not an integer in [1, 4096]; ignored";
  }
  return HardwareThreads();
}
}  // namespace

int HardwareThreads() {
  const unsigned n = std::thread::hardware_concurrency();
  return n == 0 ? 1 : static_cast<int>(n);
}

int ConfigureThreads(int requested) {
  const int n = requested > 0 ? requested : AutomaticThreads();
  g_threads.store(n);
  return n;
}

int NumThreads() {
  int n = g_threads.load();
  if (n <= 0) {
    n = AutomaticThreads();
    g_threads.store(n);
  }
  return n;
}

void ParallelFor(int64_t n, const std::function<void(int64_t)>& fn, int threads) {
  if (n <= 0) return;
  int t = threads > 0 ? threads : NumThreads();
  if (t > n) t = static_cast<int>(n);
  if (t <= 1) {
    for (int64_t i = 0; i < n; ++i) fn(i);
    return;
  }
  std::atomic<int64_t> next{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  auto worker = [&]() {
    for (;;) {
      const int64_t i = next.fetch_add(1);
      if (i >= n) return;
      try {
        fn(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
        next.store(n);
        return;
      }
    }
  };
  std::vector<std::thread> pool;
  pool.reserve(static_cast<size_t>(t - 1));
  for (int k = 0; k < t - 1; ++k) pool.emplace_back(worker);
  worker();
  for (auto& th : pool) th.join();
  if (error) std::rethrow_exception(error);
}

void TuneMalloc() {
  static std::once_flag once;
  std::call_once(once, [] {
    mallopt(M_MMAP_MAX, 0);
    mallopt(M_TRIM_THRESHOLD, 1 << 30);
  });
}

}  // namespace posewatch::base
