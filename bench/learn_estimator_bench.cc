// bench_learn, estimator part: posewatch-hmr's training throughput (one optimisation step with the full loss, augmentation
// included), batch-1 inference latency (crop, network, body model) and batched inference throughput.
//
//   build/bin/bench_learn --benchmark_filter=Hmr        # LibTorch threads = POSEWATCH_THREADS or all cores
//   build/bin/bench_learn --benchmark_filter=HmrEstimateOne
//   build/bin/bench_learn --benchmark_filter='Hmr(TrainStep|Estimate)'   # fp32 and bf16 rows side by side
//
// The last argument of each benchmark is the precision: 0 = fp32, 1 = bf16 (learn/precision.h; a CPU without
// AVX-512 BF16 runs the bf16 rows in fp32 and says so in the label).
//
// Goals (README "Performance", issue: the learned estimator): training >= 50 images/s for ResNet-18 at 128 px on
// the 2-core development machine; batch-1 inference <= 8 ms through the folded/prepacked encoder.
#include <benchmark/benchmark.h>

#include <memory>

#include "learn/hmr/hmr_data.h"
#include "learn/hmr/hmr_loss.h"
#include "learn/hmr/hmr_net.h"
#include "learn/training/fused_adamw.h"
#include "posewatch/base/threads.h"
#include "posewatch/body/body_model.h"
#include "posewatch/learn/hmr_estimator.h"
#include "posewatch/learn/precision.h"
#include "posewatch/learn/torch_runtime.h"

namespace posewatch::learn {
namespace {

std::shared_ptr<const body::BodyModel> Builtin() {
  return std::shared_ptr<const body::BodyModel>(&body::BodyModel::Builtin(), [](const body::BodyModel*) {});
}

HmrModelInfo InfoFor(int backbone, int input_size) {
  HmrModelInfo info;
  info.architecture.backbone = static_cast<Backbone>(backbone);
  info.architecture.input_size = input_size;
  const Eigen::Matrix<float, 6, 1> flip =
      body::MatrixToSixD((Eigen::Matrix3f() << 1, 0, 0, 0, -1, 0, 0, 0, -1).finished());
  const Eigen::Matrix<float, 6, 1> eye = body::MatrixToSixD(Eigen::Matrix3f::Identity().eval());
  for (int j = 0; j < 24; ++j)
    for (int q = 0; q < 6; ++q) info.mean.rot6d[static_cast<size_t>(6 * j + q)] = j == 0 ? flip(q) : eye(q);
  return info;
}

Precision PrecisionArg(int64_t arg) { return arg != 0 ? Precision::kBf16 : Precision::kFp32; }

const internal::HmrSampleSet& Samples(int input_size) {
  static std::unique_ptr<internal::HmrSampleSet> set;
  if (!set || set->context_px != static_cast<int>(std::lround(input_size * 1.35))) {
    auto s = internal::RenderHmrSamples(body::BodyModel::Builtin(), 64, 4, 1, input_size, 1.35, 10, false, {});
    if (!s.ok()) throw std::runtime_error(s.status().ToString());
    set = std::make_unique<internal::HmrSampleSet>(std::move(s).value());
  }
  return *set;
}

// One training step: augmented batch, forward, loss (body model included), backward, AdamW (the trainers' single-pass
// one, learn/training/fused_adamw.h).
// Args: backbone, input size, batch, precision, layout (1 = channels-last weights and images, what
// train-estimator does in bf16 in one process; 0 = NCHW).
void BM_HmrTrainStep(benchmark::State& state) {
  ConfigureTorchThreads();
  const int S = static_cast<int>(state.range(1));
  const int64_t B = state.range(2);
  auto est = HmrEstimator::Create(InfoFor(static_cast<int>(state.range(0)), S), Builtin(), 1);
  if (!est.ok()) return state.SkipWithError(est.status().ToString().c_str());
  (*est)->set_precision(PrecisionArg(state.range(3)));
  HmrEstimator::Impl& impl = internal::HmrAccess::impl(**est);
  impl.net->train();
  const bool channels_last = state.range(4) != 0;
  // Arg 4 = 1: what train-estimator does in bf16 (one process): convolution weights and images channels-last.
  if (channels_last) {
    torch::NoGradGuard ng;
    for (torch::Tensor& p : impl.net->parameters()) {
      if (p.dim() == 4) p.set_data(p.contiguous(torch::MemoryFormat::ChannelsLast));
    }
  }
  internal::FusedAdamW opt(impl.net->parameters(), torch::optim::AdamWOptions(6e-4).weight_decay(1e-4));
  const internal::HmrSampleSet& set = Samples(S);
  const HmrAugmentOptions aug;
  const HmrLossWeights weights;
  int epoch = 0;
  auto step = [&] {
    std::vector<int64_t> idx;
    for (int64_t k = 0; k < B; ++k) idx.push_back(k % static_cast<int64_t>(set.samples.size()));
    internal::HmrBatch b = internal::MakeBatch(set, idx, S, &aug, 7, epoch++);
    if (channels_last) b.images = b.images.contiguous(torch::MemoryFormat::ChannelsLast);
    const internal::HmrLoss l = internal::ComputeHmrLoss(weights, *impl.net, *impl.body, b);
    opt.zero_grad();
    l.total.backward();
    opt.step();
    return l.mpjpe_mm;
  };
  step();
  for (auto _ : state) benchmark::DoNotOptimize(step());
  state.SetItemsProcessed(state.iterations() * B);  // items/s = training images per second
  state.SetLabel(std::string(ToString(static_cast<Backbone>(state.range(0)))) + " @" + std::to_string(S) +
                 " px, batch " + std::to_string(B) + ", " + std::to_string(at::get_num_threads()) + " threads, " +
                 std::string(ToString((*est)->precision())) + (channels_last ? ", channels-last" : ""));
}
BENCHMARK(BM_HmrTrainStep)
    ->Args({0, 128, 32, 0, 0})
    ->Args({0, 128, 32, 1, 0})
    ->Args({0, 128, 32, 1, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(20.0);

// The augmented batch alone (warp, colour, blur, down-sampling, noise, labels) for 32 samples.
void BM_HmrMakeBatch(benchmark::State& state) {
  const internal::HmrSampleSet& set = Samples(128);
  const HmrAugmentOptions aug;
  std::vector<int64_t> idx;
  for (int64_t k = 0; k < 32; ++k) idx.push_back(k);
  int epoch = 0;
  for (auto _ : state) benchmark::DoNotOptimize(internal::MakeBatch(set, idx, 128, &aug, 7, epoch++).images);
  state.SetItemsProcessed(state.iterations() * 32);
}
BENCHMARK(BM_HmrMakeBatch)->Unit(benchmark::kMillisecond)->UseRealTime();

cv::Mat SceneImage() {
  cv::Mat img(480, 640, CV_8UC3);
  cv::RNG r(3);
  r.fill(img, cv::RNG::UNIFORM, 0, 255);
  return img;
}

// Batch-1 inference on a 640 x 480 image, a 300 px box: crop, resize, network (folded, prepacked encoder), 6-D
// to rotations, body model. Args: backbone, input size, precision, features (1 = Estimate::features on, the
// default: the mirrored crop runs in the same batch; 0 = off).
void BM_HmrEstimateOne(benchmark::State& state) {
  ConfigureTorchThreads();
  auto est = HmrEstimator::Create(InfoFor(static_cast<int>(state.range(0)), static_cast<int>(state.range(1))),
                                  Builtin(), 1);
  if (!est.ok()) return state.SkipWithError(est.status().ToString().c_str());
  internal::HmrAccess::impl(**est).net->eval();
  (*est)->set_precision(PrecisionArg(state.range(2)));
  (*est)->set_features(state.range(3) != 0);
  estimator::EstimateRequest req{SceneImage(), {}};
  req.box.center_px = Eigen::Vector2d(320, 240);
  req.box.scale = 1.5;
  (*est)->EstimateOne(req);
  for (auto _ : state) benchmark::DoNotOptimize((*est)->EstimateOne(req).camera.s);
  state.SetLabel(std::string(ToString(static_cast<Backbone>(state.range(0)))) + " @" +
                 std::to_string(state.range(1)) + " px, " + std::to_string(at::get_num_threads()) + " threads, " +
                 std::string(ToString((*est)->precision())) + (state.range(3) != 0 ? ", features" : ", no features"));
}
BENCHMARK(BM_HmrEstimateOne)
    ->Args({0, 128, 0, 1})
    ->Args({0, 128, 1, 1})
    ->Args({0, 128, 0, 0})
    ->Args({0, 128, 1, 0})
    ->Args({0, 224, 0, 1})
    ->Args({0, 224, 1, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// Batched inference throughput: requests of one image per call. Args: requests, precision, features (as above).
void BM_HmrEstimateBatch(benchmark::State& state) {
  ConfigureTorchThreads();
  auto est = HmrEstimator::Create(InfoFor(0, 128), Builtin(), 1);
  if (!est.ok()) return state.SkipWithError(est.status().ToString().c_str());
  internal::HmrAccess::impl(**est).net->eval();
  (*est)->set_precision(PrecisionArg(state.range(1)));
  (*est)->set_features(state.range(2) != 0);
  const cv::Mat img = SceneImage();
  std::vector<estimator::EstimateRequest> reqs;
  for (int k = 0; k < state.range(0); ++k) {
    estimator::EstimateRequest r{img, {}};
    r.box.center_px = Eigen::Vector2d(200 + 8 * k, 240);
    r.box.scale = 1.5;
    reqs.push_back(r);
  }
  for (auto _ : state) benchmark::DoNotOptimize((*est)->EstimateBatch(reqs).size());
  state.SetItemsProcessed(state.iterations() * state.range(0));
  state.SetLabel(std::string(ToString((*est)->precision())) + (state.range(2) != 0 ? ", features" : ", no features"));
}
BENCHMARK(BM_HmrEstimateBatch)
    ->Args({8, 0, 1})
    ->Args({8, 1, 1})
    ->Args({32, 0, 1})
    ->Args({32, 1, 1})
    ->Args({32, 0, 0})
    ->Args({32, 1, 0})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace posewatch::learn
