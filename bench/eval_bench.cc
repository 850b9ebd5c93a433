// eval: cost of the evaluation statistics at test-set sizes (a few thousand samples per dataset).
//   build-*/bin/bench_eval
// The goal: evaluating one monitor on one loss with the default 1000 bootstrap replicates stays well under a
// second for 2000 samples, so `evaluate` on 2 datasets x ~8 monitors x 4 losses takes seconds, not minutes.
#include <benchmark/benchmark.h>

#include <cmath>
#include <vector>

#include "posewatch/base/rng.h"
#include "posewatch/eval/correlation.h"
#include "posewatch/eval/evaluate.h"
#include "posewatch/eval/guarantee.h"
#include "posewatch/eval/selective.h"

namespace {

using namespace posewatch;

void MakePair(int64_t n, std::vector<double>* x, std::vector<double>* y) {
  base::Rng rng(1);
  x->resize(static_cast<size_t>(n));
  y->resize(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) {
    (*x)[i] = std::round(rng.Normal() * 100) / 100;  // some ties
    (*y)[i] = 0.6 * (*x)[i] + 0.8 * rng.Normal();
  }
}

void BM_KendallTauB(benchmark::State& state) {
  std::vector<double> x, y;
  MakePair(state.range(0), &x, &y);
  for (auto _ : state) benchmark::DoNotOptimize(eval::KendallTauB(x, y));
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_KendallTauB)->Arg(2000)->Arg(100000);

void BM_Spearman(benchmark::State& state) {
  std::vector<double> x, y;
  MakePair(state.range(0), &x, &y);
  for (auto _ : state) benchmark::DoNotOptimize(eval::Spearman(x, y));
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_Spearman)->Arg(2000)->Arg(100000);

void BM_Aurc(benchmark::State& state) {
  std::vector<double> x, y;
  MakePair(state.range(0), &x, &y);
  for (auto _ : state) benchmark::DoNotOptimize(eval::Aurc(x, y));
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_Aurc)->Arg(2000)->Arg(100000);

// One monitor, one loss (MPJPE), 2000 samples, default options (B = 1000) on one thread.
void BM_EvaluateMonitorOneLoss(benchmark::State& state) {
  std::vector<double> x, y;
  MakePair(2000, &x, &y);
  eval::LossArrays truth;
  truth.values[eval::LossKind::kMpjpe] = y;
  eval::MonitorArrays m;
  m.name = "atom";
  m.badness = x;
  eval::EvaluateOptions o;
  o.bootstrap_replicates = static_cast<int>(state.range(0));
  o.threads = 1;
  for (auto _ : state) {
    auto e = eval::EvaluateMonitor(truth, m, o);
    benchmark::DoNotOptimize(e);
  }
}
BENCHMARK(BM_EvaluateMonitorOneLoss)->Arg(0)->Arg(1000)->Unit(benchmark::kMillisecond);

// Calibrating 200 random partitions by sequence x 5 monitors on a 2000-sample validation + test pool
// (100 sequences of 20 frames; 400 validation, 1600 test; a 2000-sample train reference), sequence unit, per
// method (0 = failure recall, 1 = selective risk with its 100-point grid). Goal: <= 1 s.
eval::CalibrationPool MakePool(int monitor, int first_seq, int sequences, uint64_t seed) {
  base::Rng rng(seed + static_cast<uint64_t>(monitor));
  eval::CalibrationPool p;
  p.monitors = {"m" + std::to_string(monitor)};
  p.badness.resize(1);
  for (int s = 0; s < sequences; ++s) {
    const double seq_difficulty = rng.Normal();
    for (int f = 0; f < 20; ++f) {
      const double d = seq_difficulty + 0.5 * rng.Normal();
      p.failure.push_back(d > 1.0 ? 1 : 0);
      p.badness[0].push_back(d + (1.0 + monitor) * 0.5 * rng.Normal());
      p.sequence.push_back(first_seq + s);
    }
  }
  return p;
}

void BM_CalibratePartitions(benchmark::State& state) {
  std::vector<eval::CalibrationPool> val, test, ref;
  for (int m = 0; m < 5; ++m) {
    val.push_back(MakePool(m, 0, 20, 1));
    test.push_back(MakePool(m, 20, 80, 2));
    ref.push_back(MakePool(m, 100, 100, 3));
  }
  eval::RuleOptions ro;
  ro.mondrian.conformal.guarantee =
      state.range(0) == 0 ? eval::GuaranteeKind::kFailureRecall : eval::GuaranteeKind::kSelectiveRisk;
  ro.mondrian.conformal.alpha = 0.1;
  eval::GuaranteeOptions go;  // 200 partitions
  for (auto _ : state) {
    for (int m = 0; m < 5; ++m) {
      auto g = eval::EvaluateGuarantee(val[m], test[m], ref[m], ro, go);
      if (!g.ok()) state.SkipWithError(g.status().ToString().c_str());
      benchmark::DoNotOptimize(g);
    }
  }
}
BENCHMARK(BM_CalibratePartitions)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
