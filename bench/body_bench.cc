// body: forward pass of the built-in model and of a random SMPL-sized model (6890 vertices, 10 betas, with and
// without 207 pose blend shapes); regression; generating the built-in model. Goal: <= 0.5 ms per SMPL-sized
// forward on one core (run with `taskset -c 0`).
#include <benchmark/benchmark.h>

#include "posewatch/base/rng.h"
#include "posewatch/body/body_model.h"
#include "posewatch/body/builtin_model.h"
#include "posewatch/body/poses.h"

namespace {

using namespace posewatch;

body::BodyModel RandomSmplSizedModel(bool dense_posedirs) {
  constexpr int V = 6890, B = 10;
  base::Rng rng(5);
  body::BodyModelData d;
  d.name = "random-smpl-sized";
  d.parents = {-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21};
  d.v_template.resize(V, 3);
  for (int64_t i = 0; i < d.v_template.size(); ++i) d.v_template.data()[i] = static_cast<float>(rng.Uniform(-0.5, 0.5));
  d.shapedirs.resize(3 * V, B);
  for (int64_t i = 0; i < d.shapedirs.size(); ++i) d.shapedirs.data()[i] = static_cast<float>(rng.Normal(0.0, 0.01));
  if (dense_posedirs) {
    d.posedirs.resize(3 * V, body::kNumPoseFeatures);
    for (int64_t i = 0; i < d.posedirs.size(); ++i) d.posedirs.data()[i] = static_cast<float>(rng.Normal(0.0, 0.001));
  }
  d.j_regressor = geometry::MatrixXfR::Zero(24, V);
  for (int j = 0; j < 24; ++j) {
    for (int k = 0; k < 20; ++k) d.j_regressor(j, static_cast<int64_t>(rng.UniformInt(uint64_t{V}))) += 0.05f;
  }
  // Like SMPL: up to 4 influences per vertex.
  d.weights = geometry::MatrixXfR::Zero(V, 24);
  for (int v = 0; v < V; ++v) {
    float sum = 0.f;
    for (int k = 0; k < 4; ++k) {
      const float w = static_cast<float>(rng.Uniform(0.1, 1.0));
      d.weights(v, static_cast<int64_t>(rng.UniformInt(uint64_t{24}))) += w;
      sum += w;
    }
    d.weights.row(v) /= sum;
  }
  d.faces.resize(V - 2, 3);
  for (int f = 0; f < V - 2; ++f) d.faces.row(f) << f, f + 1, f + 2;
  return body::BodyModel::FromData(std::move(d)).value();
}

void RunForward(benchmark::State& state, const body::BodyModel& model) {
  const std::vector<float> pose = body::NamedPose("walk").value();
  const body::RotationSet R = body::PoseToRotations(pose.data());
  std::vector<float> betas(static_cast<size_t>(model.num_betas()), 0.3f);
  body::BodyOutput out;
  for (auto _ : state) {
    benchmark::DoNotOptimize(model.Forward(R, betas.data(), model.num_betas(), &out));
    benchmark::ClobberMemory();
  }
  state.counters["vertices"] = static_cast<double>(model.num_vertices());
}

void BM_ForwardBuiltin(benchmark::State& state) { RunForward(state, body::BodyModel::Builtin()); }
BENCHMARK(BM_ForwardBuiltin)->Unit(benchmark::kMicrosecond);

void BM_ForwardSmplSizedZeroPosedirs(benchmark::State& state) {
  static const body::BodyModel model = RandomSmplSizedModel(false);
  RunForward(state, model);
}
BENCHMARK(BM_ForwardSmplSizedZeroPosedirs)->Unit(benchmark::kMicrosecond);

void BM_ForwardSmplSizedDensePosedirs(benchmark::State& state) {
  static const body::BodyModel model = RandomSmplSizedModel(true);
  RunForward(state, model);
}
BENCHMARK(BM_ForwardSmplSizedDensePosedirs)->Unit(benchmark::kMicrosecond);

// Per-sample time of ForwardBatch over 64 samples (pose blend shapes as one matrix product per 16 samples).
void BM_ForwardBatchSmplSizedDensePosedirs(benchmark::State& state) {
  static const body::BodyModel model = RandomSmplSizedModel(true);
  const std::vector<float> pose = body::NamedPose("walk").value();
  const int n = 64;
  const std::vector<body::RotationSet> R(n, body::PoseToRotations(pose.data()));
  const std::vector<float> betas(static_cast<size_t>(n * model.num_betas()), 0.3f);
  std::vector<body::BodyOutput> outs(n);
  for (auto _ : state) {
    benchmark::DoNotOptimize(model.ForwardBatch(R.data(), n, betas.data(), model.num_betas(), outs.data()));
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * n);
}
BENCHMARK(BM_ForwardBatchSmplSizedDensePosedirs)->Unit(benchmark::kMillisecond);

void BM_PoseToRotations(benchmark::State& state) {
  const std::vector<float> pose = body::NamedPose("run").value();
  for (auto _ : state) benchmark::DoNotOptimize(body::PoseToRotations(pose.data()));
}
BENCHMARK(BM_PoseToRotations)->Unit(benchmark::kMicrosecond);

void BM_RegressH36mBuiltin(benchmark::State& state) {
  const body::BodyModel& m = body::BodyModel::Builtin();
  for (auto _ : state) benchmark::DoNotOptimize(m.Regress("h36m", m.data().v_template));
}
BENCHMARK(BM_RegressH36mBuiltin)->Unit(benchmark::kMicrosecond);

void BM_GenerateBuiltin(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(body::GenerateBuiltinModelData());
}
BENCHMARK(BM_GenerateBuiltin)->Unit(benchmark::kMillisecond)->Iterations(3);

}  // namespace

BENCHMARK_MAIN();
