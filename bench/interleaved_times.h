// bench/interleaved_times.h — two variants of one workload timed in turn inside one benchmark, for ratios that
// the machine's drift does not bias.
//
//   InterleavedTimes t;
//   t.Run(state, "fp32", [&] { return fp32.Step(); }, "bf16", [&] { return bf16.Step(); });
//   // counters fp32_ms, bf16_ms (mean time of one call each) and ratio = fp32_ms / bf16_ms
//
// Why: on the 2-core development machine separate benchmark runs of the same code drift by several per cent over
// half an hour, which is as large as the differences the precision ratios are judged by. Each benchmark iteration
// calls both variants once, in swapped order every other iteration (the variant that runs second finds the
// caches the first one left), so whatever slows the machine falls on both alike. One warm-up call of each
// precedes the timing. The benchmark's own time is that of the pair.
#pragma once

#include <benchmark/benchmark.h>

#include <chrono>
#include <string>

namespace posewatch::bench {

class InterleavedTimes {
 public:
  template <class A, class B>
  void Run(benchmark::State& state, const std::string& name_a, A&& a, const std::string& name_b, B&& b) {
    benchmark::DoNotOptimize(a());
    benchmark::DoNotOptimize(b());
    double seconds_a = 0.0, seconds_b = 0.0;
    int64_t n = 0;
    for (auto _ : state) {
      if (n % 2 == 0) {
        seconds_a += Time(a);
        seconds_b += Time(b);
      } else {
        seconds_b += Time(b);
        seconds_a += Time(a);
      }
      ++n;
    }
    if (n == 0) return;
    state.counters[name_a + "_ms"] = 1000.0 * seconds_a / static_cast<double>(n);
    state.counters[name_b + "_ms"] = 1000.0 * seconds_b / static_cast<double>(n);
    state.counters["ratio"] = seconds_b > 0.0 ? seconds_a / seconds_b : 0.0;
  }

 private:
  template <class F>
  static double Time(F& f) {
    const auto t0 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(f());
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
};

}  // namespace posewatch::bench
