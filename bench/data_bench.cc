// bench_data: opening a Human3.6M-protocol-1-sized dataset file (110 000 samples), reading predictions from a
// folder of per-batch files, and the four true losses of one sample.
//
//   build/bin/bench_data --benchmark_filter=Open
#include <benchmark/benchmark.h>

#include <filesystem>
#include <string>
#include <vector>

#include "posewatch/base/rng.h"
#include "posewatch/body/body_model.h"
#include "posewatch/data/dataset.h"
#include "posewatch/data/true_losses.h"
#include "posewatch/io/npy.h"

namespace posewatch {
namespace {
namespace fs = std::filesystem;

std::string BenchDir() {
  const fs::path p = fs::temp_directory_path() / "posewatch_bench_data";
  fs::create_directories(p);
  return p.string();
}

// A file with the keys and dtypes of h36m_valid_protocol1.npz: imgname <U41, center, scale, S (N,24,4) float64.
std::string MakeH36mLike(int64_t n) {
  const std::string path = BenchDir() + "/h36m_p1_" + std::to_string(n) + ".npz";
  if (fs::exists(path)) return path;
  std::vector<std::string> names(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) {
    names[static_cast<size_t>(i)] = "images/S9_Walking_1.54138969_" + std::to_string(100000 + i) + ".jpg";
  }
  std::vector<double> center(static_cast<size_t>(2 * n), 500.0), scale(static_cast<size_t>(n), 2.5),
      S(static_cast<size_t>(n * 96), 0.1);
  io::NpzWriter w;
  w.Add("imgname", io::NpyArray::FromStrings(names, true));
  w.Add("center", io::NpyArray::FromFloat64({n, 2}, center.data()));
  w.Add("scale", io::NpyArray::FromFloat64({n}, scale.data()));
  w.Add("S", io::NpyArray::FromFloat64({n, 24, 4}, S.data()));
  if (!w.Write(path).ok()) std::abort();
  return path;
}

void BM_OpenH36mProtocol1Sized(benchmark::State& state) {
  const std::string path = MakeH36mLike(state.range(0));
  for (auto _ : state) {
    auto ds = data::Dataset::Open(path);
    if (!ds.ok()) state.SkipWithError(ds.status().ToString().c_str());
    benchmark::DoNotOptimize(ds);
  }
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_OpenH36mProtocol1Sized)->Arg(110000)->Unit(benchmark::kMillisecond)->UseRealTime();

// 2000 samples of the built-in model's meshes in 20 batch files of 100.
std::string MakeBatchFolder(const body::BodyModel& model) {
  const std::string dir = BenchDir() + "/batches";
  const int64_t n = 2000, per = 100, v = model.num_vertices();
  if (!fs::exists(dir + "/dataset.npz")) {
    fs::create_directories(dir + "/preds");
    std::vector<std::string> names(static_cast<size_t>(n), "x.png");
    std::vector<double> center(static_cast<size_t>(2 * n), 100.0), scale(static_cast<size_t>(n), 1.0);
    io::NpzWriter d;
    d.Add("imgname", io::NpyArray::FromStrings(names));
    d.Add("center", io::NpyArray::FromFloat64({n, 2}, center.data()));
    d.Add("scale", io::NpyArray::FromFloat64({n}, scale.data()));
    if (!d.Write(dir + "/dataset.npz").ok()) std::abort();
    std::vector<float> verts(static_cast<size_t>(per * v * 3), 0.01f), cams(static_cast<size_t>(per * 3), 0.9f);
    for (int64_t b = 0; b < n / per; ++b) {
      io::NpzWriter w;
      w.Add("pred_vertices", io::NpyArray::FromFloat32({per, v, 3}, verts.data()));
      w.Add("pred_camera", io::NpyArray::FromFloat32({per, 3}, cams.data()));
      if (!w.Write(dir + "/preds/batch_" + std::to_string(b) + ".npz").ok()) std::abort();
    }
  }
  return dir;
}

void BM_PredictionsFromBatchFolderInOrder(benchmark::State& state) {
  const std::string dir = MakeBatchFolder(body::BodyModel::Builtin());
  data::DatasetOverrides o;
  o.predictions = dir + "/preds";
  int64_t items = 0;
  for (auto _ : state) {
    auto ds = data::Dataset::Open(dir + "/dataset.npz", o);
    if (!ds.ok()) {
      state.SkipWithError(ds.status().ToString().c_str());
      break;
    }
    for (int64_t i = 0; i < ds->size(); ++i) {
      auto p = ds->prediction(i);
      benchmark::DoNotOptimize(p);
    }
    items += ds->size();
  }
  state.SetItemsProcessed(items);
}
BENCHMARK(BM_PredictionsFromBatchFolderInOrder)->Unit(benchmark::kMillisecond)->UseRealTime();

// The four losses of one sample at the built-in model's size, a 640 x 480 GT mask.
void BM_TrueLossesOneSample(benchmark::State& state) {
  const body::BodyModel& model = body::BodyModel::Builtin();
  auto computer = data::LossComputer::Create(model);
  if (!computer.ok()) {
    state.SkipWithError(computer.status().ToString().c_str());
    return;
  }
  base::Rng rng(7);
  std::vector<float> pose(72, 0.0f), betas(10, 0.0f);
  pose[0] = 3.14159f;
  for (int k = 3; k < 72; ++k) pose[static_cast<size_t>(k)] = 0.2f * static_cast<float>(rng.Normal());
  auto gt = model.ForwardAxisAngle(pose, betas);
  pose[5] += 0.2f;
  auto pred = model.ForwardAxisAngle(pose, betas);
  if (!gt.ok() || !pred.ok()) {
    state.SkipWithError("forward pass failed");
    return;
  }
  data::Sample s;
  s.crop.center_px = Eigen::Vector2d(320, 240);
  s.crop.scale = 2.0;
  s.has_joints3d = true;
  s.joints3d.setConstant(0.1f);
  s.has_smpl = true;
  std::copy(pose.begin(), pose.end(), s.pose.begin());
  s.betas = betas;
  cv::Mat mask = cv::Mat::zeros(480, 640, CV_8UC1);
  mask(cv::Rect(260, 60, 120, 360)).setTo(255);
  for (auto _ : state) {
    auto l = computer->Compute(s, pred->vertices, {0.9, 0.0, 0.1}, mask, &gt->vertices);
    benchmark::DoNotOptimize(l);
  }
}
BENCHMARK(BM_TrueLossesOneSample)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace posewatch

BENCHMARK_MAIN();
