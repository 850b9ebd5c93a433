// bench_metrics: per-sample loss computation cost (what scoring a dataset spends per prediction).
//
//   taskset -c 0 build/bin/bench_metrics
#include <benchmark/benchmark.h>

#include <vector>

#include "posewatch/base/rng.h"
#include "posewatch/metrics/losses.h"

namespace posewatch::metrics {
namespace {

void BM_ComputeJointLosses(benchmark::State& state) {
  base::Rng rng(1);
  geometry::Points3f pred(17, 3);
  GtJoints24 gt = GtJoints24::Zero();
  for (int i = 0; i < 17; ++i) {
    for (int k = 0; k < 3; ++k) pred(i, k) = static_cast<float>(rng.Normal(0.0, 0.3));
  }
  for (int i = 0; i < 24; ++i) gt.row(i) << float(rng.Normal()), float(rng.Normal()), float(rng.Normal()), 1.0f;
  for (auto _ : state) {
    JointLosses l = ComputeJointLosses(pred, gt);
    benchmark::DoNotOptimize(l);
  }
}
BENCHMARK(BM_ComputeJointLosses);

void BM_ShapeErrorMm(benchmark::State& state) {
  geometry::Points3f a = geometry::Points3f::Random(6890, 3), b = geometry::Points3f::Random(6890, 3);
  for (auto _ : state) benchmark::DoNotOptimize(ShapeErrorMm(a, b));
}
BENCHMARK(BM_ShapeErrorMm)->Unit(benchmark::kMicrosecond);

void BM_MaskIoU(benchmark::State& state) {
  const int64_t n = state.range(0);
  base::Rng rng(2);
  std::vector<uint8_t> a(n), b(n);
  for (int64_t i = 0; i < n; ++i) {
    a[i] = rng.Bernoulli(0.3) ? 255 : 0;
    b[i] = rng.Bernoulli(0.3) ? 255 : 0;
  }
  for (auto _ : state) benchmark::DoNotOptimize(MaskIoU(a.data(), b.data(), n));
  state.SetBytesProcessed(state.iterations() * 2 * n);
}
BENCHMARK(BM_MaskIoU)->Arg(224 * 224)->Arg(640 * 480)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace posewatch::metrics

BENCHMARK_MAIN();
