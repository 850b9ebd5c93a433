// bench_synth: generation speed of the synthetic benchmark — whole splits (the goal: >= 100 samples/s on the
// development machine's 2 cores at the default resolutions), one rendered frame, one sim-graphcmr prediction,
// and the scene-image PNG encoder against OpenCV's.
//
//   build/bin/bench_synth                                  # real opencv-doc backgrounds when installed
//   build/bin/bench_synth --benchmark_filter=Split         # the headline numbers only
#include <benchmark/benchmark.h>
#include <unistd.h>
#include <opencv2/imgcodecs.hpp>

#include <filesystem>
#include <string>
#include <vector>

#include "posewatch/base/logging.h"
#include "posewatch/base/threads.h"
#include "posewatch/body/body_model.h"
#include "posewatch/synth/estimator.h"
#include "posewatch/synth/generate.h"
#include "posewatch/synth/scene.h"
#include "synth/fast_png.h"

namespace posewatch::synth {
namespace {
namespace fs = std::filesystem;

bool RealBackgrounds() {
  return fs::exists(std::string(kOpenCvDocDataDir) + "/" + kStreetVideoName);
}

const BackgroundLibrary& Backgrounds() {
  static const BackgroundLibrary lib = [] {
    base::SetLogLevel(base::LogLevel::kWarning);
    base::TuneMalloc();  // as the CLI does: no mmap/munmap churn for image-sized buffers
    return BackgroundLibrary::Create({}, BackgroundPool::kEval).value();
  }();
  return lib;
}

// A whole split: 20 sequences x 10 frames, written to a temporary directory (images, masks, npz, meta).
// Arg 0: domain (0 studio, 1 street); arg 1: threads.
void BM_GenerateSplit(benchmark::State& state) {
  base::SetLogLevel(base::LogLevel::kWarning);
  base::TuneMalloc();
  (void)body::BodyModel::Builtin();  // generated once, outside the timing
  SynthOptions o;
  o.domain = state.range(0) == 0 ? Domain::kStudio : Domain::kStreet;
  o.sequences = 20;
  o.frames = 10;
  o.threads = static_cast<int>(state.range(1));
  o.force = true;
  const std::string dir = (fs::temp_directory_path() / ("posewatch_bench_synth_" + std::to_string(::getpid()))).string();
  int64_t samples = 0;
  for (auto _ : state) {
    o.seed = static_cast<uint64_t>(samples);
    auto summary = GenerateSplit(o, dir);
    if (!summary.ok()) {
      state.SkipWithError(summary.status().ToString().c_str());
      break;
    }
    samples += summary->samples;
  }
  fs::remove_all(dir);
  state.SetItemsProcessed(samples);
  state.SetLabel(std::string(ToString(o.domain)) + (RealBackgrounds() ? ", opencv-doc backgrounds" : ", procedural backgrounds"));
}
BENCHMARK(BM_GenerateSplit)
    ->ArgNames({"street", "threads"})
    ->Args({0, 1})
    ->Args({0, 2})
    ->Args({1, 1})
    ->Args({1, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(2);

// One frame of an existing sequence: pose, forward pass, shading, compositing, occluders, factors, GT joints.
void BM_RenderFrame(benchmark::State& state) {
  const SceneOptions opt = SceneOptions::ForDomain(state.range(0) == 0 ? Domain::kStudio : Domain::kStreet);
  std::vector<SequenceScene> scenes;
  for (uint64_t s = 0; s < 8; ++s) {
    scenes.push_back(SequenceScene::Create(body::BodyModel::Builtin(), Backgrounds(), opt, 10, base::Rng(s)).value());
  }
  int64_t i = 0;
  for (auto _ : state) {
    auto fr = scenes[static_cast<size_t>(i % 8)].Render(static_cast<int>((i / 8) % 10));
    benchmark::DoNotOptimize(fr);
    ++i;
  }
  state.SetItemsProcessed(i);
}
BENCHMARK(BM_RenderFrame)->ArgName("street")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

// One sim-graphcmr prediction (noise, failures, forward pass, camera fit).
void BM_Predict(benchmark::State& state) {
  const auto scene = SequenceScene::Create(body::BodyModel::Builtin(), Backgrounds(), SceneOptions::Studio(), 1,
                                           base::Rng(3)).value();
  const RenderedFrame fr = scene.Render(0).value();
  auto est = SimGraphCmr::Create(body::BodyModel::Builtin(), {}).value();
  base::Rng rng(1);
  auto seq = est->NewSequence(rng);
  for (auto _ : state) {
    auto out = est->Predict(fr.truth, fr.factors, seq.get(), rng);
    benchmark::DoNotOptimize(out);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_Predict)->Unit(benchmark::kMicrosecond);

const cv::Mat& SceneImage(int street) {
  static const std::vector<cv::Mat> images = [] {
    std::vector<cv::Mat> out;
    for (Domain d : {Domain::kStudio, Domain::kStreet}) {
      const auto scene = SequenceScene::Create(body::BodyModel::Builtin(), Backgrounds(), SceneOptions::ForDomain(d),
                                               1, base::Rng(5)).value();
      out.push_back(scene.Render(0).value().image);
    }
    return out;
  }();
  return images[static_cast<size_t>(street)];
}

void BM_EncodeImageFastPng(benchmark::State& state) {
  const cv::Mat& img = SceneImage(static_cast<int>(state.range(0)));
  size_t bytes = 0;
  for (auto _ : state) {
    auto png = internal::EncodePngFast(img);
    bytes = png->size();
    benchmark::DoNotOptimize(png);
  }
  state.counters["KB"] = static_cast<double>(bytes) / 1024.0;
}
BENCHMARK(BM_EncodeImageFastPng)->ArgName("street")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

void BM_EncodeImageOpenCvPngLevel1(benchmark::State& state) {
  const cv::Mat& img = SceneImage(static_cast<int>(state.range(0)));
  std::vector<uchar> buf;
  for (auto _ : state) {
    cv::imencode(".png", img, buf, {cv::IMWRITE_PNG_COMPRESSION, 1});
    benchmark::DoNotOptimize(buf.data());
  }
  state.counters["KB"] = static_cast<double>(buf.size()) / 1024.0;
}
BENCHMARK(BM_EncodeImageOpenCvPngLevel1)->ArgName("street")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace posewatch::synth

BENCHMARK_MAIN();
