// bench_learn, estimator part: posewatch-hmr's training throughput (one optimisation step with the full loss, augmentation
// included), batch-1 inference latency (crop, network, body model) and batched inference throughput.
//
//   build/bin/bench_learn --benchmark_filter=Hmr        # LibTorch threads = POSEWATCH_THREADS or all cores
//   build/bin/bench_learn --benchmark_filter=HmrEstimateOne
//   build/bin/bench_learn --benchmark_filter='Hmr(TrainStep|Estimate)'   # fp32 and bf16 rows side by side
//   build/bin/bench_learn --benchmark_filter=HmrTrainStepFp32VsBf16   # both steps in turn in one run: their ratio
//
// The last argument of each benchmark is the precision: 0 = fp32, 1 = bf16 (learn/precision.h; a CPU without
// AVX-512 BF16 runs the bf16 rows in fp32 and says so in the label).
//
// Goals (README "Performance", issue: the learned estimator): training >= 50 images/s for ResNet-18 at 128 px on
// the 2-core development machine; batch-1 inference <= 8 ms through the folded/prepacked encoder.
#include <benchmark/benchmark.h>

#include <memory>

#include "interleaved_times.h"
#include "learn/hmr/hmr_data.h"
#include "learn/hmr/hmr_loss.h"
#include "learn/hmr/hmr_net.h"
#include "learn/nn/channels_last.h"
#include "learn/nn/torch_body.h"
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

// One posewatch-hmr training step as the trainer runs it: augmented batch, forward, loss (body model included),
// backward, AdamW (the trainers' single-pass one, learn/training/fused_adamw.h). `channels_last`: convolution
// weights and images channels-last, what train-estimator does in bf16 in one process.
class HmrStepper {
 public:
  static base::StatusOr<std::unique_ptr<HmrStepper>> Create(int backbone, int input_size, int64_t batch,
                                                            Precision precision, bool channels_last) {
    POSEWATCH_ASSIGN_OR_RETURN(std::unique_ptr<HmrEstimator> est,
                               HmrEstimator::Create(InfoFor(backbone, input_size), Builtin(), 1));
    est->set_precision(precision);
    HmrEstimator::Impl& impl = internal::HmrAccess::impl(*est);
    impl.net->train();
    if (channels_last) internal::SetConvolutionLayout(*impl.net, torch::MemoryFormat::ChannelsLast);
    return std::unique_ptr<HmrStepper>(new HmrStepper(std::move(est), input_size, batch, channels_last));
  }

  double Step() {
    std::vector<int64_t> idx;
    for (int64_t k = 0; k < batch_; ++k) idx.push_back(k % static_cast<int64_t>(set_.samples.size()));
    internal::HmrBatch b =
        internal::MakeBatch(set_, idx, input_size_, &aug_, 7, epoch_++,
                            channels_last_ ? torch::MemoryFormat::ChannelsLast : torch::MemoryFormat::Contiguous);
    const internal::HmrLoss l = internal::ComputeHmrLoss(weights_, *impl_.net, *impl_.body, b);
    opt_.zero_grad();
    l.total.backward();
    opt_.step();
    return l.mpjpe_mm;
  }

  std::string Label() const {
    return std::string(ToString(est_->precision())) + (channels_last_ ? ", channels-last" : "");
  }

 private:
  HmrStepper(std::unique_ptr<HmrEstimator> est, int input_size, int64_t batch, bool channels_last)
      : est_(std::move(est)),
        impl_(internal::HmrAccess::impl(*est_)),
        input_size_(input_size),
        batch_(batch),
        channels_last_(channels_last),
        set_(Samples(input_size)),
        opt_(impl_.net->parameters(), torch::optim::AdamWOptions(6e-4).weight_decay(1e-4)) {}

  std::unique_ptr<HmrEstimator> est_;
  HmrEstimator::Impl& impl_;
  const int input_size_;
  const int64_t batch_;
  const bool channels_last_;
  const internal::HmrSampleSet& set_;
  internal::FusedAdamW opt_;
  const HmrAugmentOptions aug_;
  const HmrLossWeights weights_;
  int epoch_ = 0;
};

// Args: backbone, input size, batch, precision, layout (1 = channels-last, 0 = NCHW).
void BM_HmrTrainStep(benchmark::State& state) {
  ConfigureTorchThreads();
  const int S = static_cast<int>(state.range(1));
  const int64_t B = state.range(2);
  auto stepper = HmrStepper::Create(static_cast<int>(state.range(0)), S, B, PrecisionArg(state.range(3)),
                                    state.range(4) != 0);
  if (!stepper.ok()) return state.SkipWithError(stepper.status().ToString().c_str());
  (*stepper)->Step();
  for (auto _ : state) benchmark::DoNotOptimize((*stepper)->Step());
  state.SetItemsProcessed(state.iterations() * B);  // items/s = training images per second
  state.SetLabel(std::string(ToString(static_cast<Backbone>(state.range(0)))) + " @" + std::to_string(S) +
                 " px, batch " + std::to_string(B) + ", " + std::to_string(at::get_num_threads()) + " threads, " +
                 (*stepper)->Label());
}
BENCHMARK(BM_HmrTrainStep)
    ->Args({0, 128, 32, 0, 0})
    ->Args({0, 128, 32, 1, 0})
    ->Args({0, 128, 32, 1, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(20.0);

// The fp32 step (NCHW, as train-estimator runs it in fp32) and the bf16 step (channels-last) in turn in one
// process, each iteration one of each, the order swapped every iteration: the machine's drift over a run (several
// per cent here between separate runs of BM_HmrTrainStep) falls on both alike, so `ratio` (fp32 time / bf16 time
// = bf16's images/s over fp32's) is the side-by-side measurement. The reported time is the pair's.
// Args: backbone, input size, batch.
void BM_HmrTrainStepFp32VsBf16(benchmark::State& state) {
  ConfigureTorchThreads();
  const int S = static_cast<int>(state.range(1));
  const int64_t B = state.range(2);
  const int backbone = static_cast<int>(state.range(0));
  auto fp32 = HmrStepper::Create(backbone, S, B, Precision::kFp32, false);
  auto bf16 = HmrStepper::Create(backbone, S, B, Precision::kBf16, true);
  if (!fp32.ok()) return state.SkipWithError(fp32.status().ToString().c_str());
  if (!bf16.ok()) return state.SkipWithError(bf16.status().ToString().c_str());
  bench::InterleavedTimes times;
  times.Run(state, "fp32", [&] { return (*fp32)->Step(); }, "bf16", [&] { return (*bf16)->Step(); });
  state.SetItemsProcessed(state.iterations() * B);  // items/s = pairs of images per second
  state.SetLabel(std::string(ToString(static_cast<Backbone>(backbone))) + " @" + std::to_string(S) + " px, batch " +
                 std::to_string(B) + ", " + std::to_string(at::get_num_threads()) + " threads, " +
                 (*fp32)->Label() + " vs " + (*bf16)->Label());
}
BENCHMARK(BM_HmrTrainStepFp32VsBf16)->Args({0, 128, 32})->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(40.0);

// The body model's part of a training step on a batch of 32: forward from rotations and betas, H36M regression,
// a loss on joints and vertices, backward to rotations and betas; and the ground truth's forward without
// gradients, as the vertex loss needs it. Precision-independent (the body model runs in float32 either way).
void BM_TorchBodyTrainingPass(benchmark::State& state) {
  ConfigureTorchThreads();
  const internal::TorchBody body(body::BodyModel::Builtin());
  torch::manual_seed(3);
  const int64_t n = 32;
  const torch::Tensor six0 = torch::randn({n, 24, 6});
  const torch::Tensor betas0 = torch::randn({n, 10});
  const torch::Tensor gt_rot = internal::SixDToRotmat(torch::randn({n, 24, 6}));
  auto pass = [&] {
    torch::Tensor six = six0.clone().requires_grad_(true), betas = betas0.clone().requires_grad_(true);
    const internal::TorchBodyOutput out = body.Forward(internal::SixDToRotmat(six), betas);
    torch::Tensor gt;
    {
      torch::NoGradGuard no_grad;
      gt = body.Forward(gt_rot, betas0).vertices;
    }
    const torch::Tensor loss = body.RegressH36m(out.vertices).pow(2).mean() + (out.vertices - gt).abs().mean();
    loss.backward();
    return loss.item<double>();
  };
  pass();
  for (auto _ : state) benchmark::DoNotOptimize(pass());
  state.SetItemsProcessed(state.iterations() * n);
  state.SetLabel(std::to_string(body.num_vertices()) + " vertices, batch 32, " + std::to_string(at::get_num_threads()) +
                 " threads");
}
BENCHMARK(BM_TorchBodyTrainingPass)->Unit(benchmark::kMillisecond)->UseRealTime();

// Skinning alone, forward and backward to transforms and rest vertices, batch 32 on the built-in model's weights:
// arg 0 = the dense product, 1 = over the weights' non-zeros (learn/nn/torch_body.h).
void BM_Skinning(benchmark::State& state) {
  ConfigureTorchThreads();
  const body::BodyModel& model = body::BodyModel::Builtin();
  const torch::Tensor weights =
      torch::from_blob(const_cast<float*>(model.data().weights.data()), {model.num_vertices(), 24}, torch::kFloat32)
          .clone();
  const internal::SkinningRows rows = internal::CompressSkinningWeights(weights);
  torch::manual_seed(4);
  const torch::Tensor A0 = torch::randn({32, 24, 12});
  const torch::Tensor x0 = torch::randn({32, model.num_vertices(), 3});
  const bool sparse = state.range(0) != 0;
  auto pass = [&] {
    torch::Tensor A = A0.clone().requires_grad_(true), x = x0.clone().requires_grad_(true);
    const torch::Tensor posed = sparse ? internal::SparseSkinning(rows, A, x) : internal::DenseSkinning(weights, A, x);
    const torch::Tensor loss = posed.abs().mean();
    loss.backward();
    return loss.item<double>();
  };
  pass();
  for (auto _ : state) benchmark::DoNotOptimize(pass());
  state.SetLabel(std::string(sparse ? "sparse, " : "dense, ") + std::to_string(rows.joints.numel()) +
                 " non-zero weights of " + std::to_string(weights.numel()));
}
BENCHMARK(BM_Skinning)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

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
