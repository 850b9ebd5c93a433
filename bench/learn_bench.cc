// bench_learn: ATOM inference latency (batch 1, input preparation included), ATOM training throughput, the cost of
// one mesh-augmented training example, the built-in segmenter, and the trainers' AdamW update.
//
//   build/bin/bench_learn                                  # all; LibTorch threads = POSEWATCH_THREADS or all cores
//   build/bin/bench_learn --benchmark_filter=AtomInference
//   build/bin/bench_learn --benchmark_filter='Atom(Inference|TrainStep)|Segmenter'   # fp32 and bf16 side by side
//   build/bin/bench_learn --benchmark_filter=AtomTrainStepFp32VsBf16   # both steps in turn in one run: their ratio
//   build/bin/bench_learn --benchmark_filter=ConvolutionLayout         # NCHW against channels-last per stage
//
// The last argument of the network benchmarks is the precision: 0 = fp32, 1 = bf16 (learn/precision.h; without
// AVX-512 BF16 the bf16 rows run in fp32 and the label says so).
//
// Goals (README "Performance"): ResNet-18 at 128 px <= 6 ms per frame including input preparation on the 2-core
// development machine; augmentation well below the network's cost per training example.
#include <benchmark/benchmark.h>
#include <opencv2/imgproc.hpp>

#include <filesystem>
#include <memory>
#include <unistd.h>

#include "interleaved_times.h"
#include "learn/nn/atom_net.h"
#include "learn/nn/autocast.h"
#include "learn/nn/channels_last.h"
#include "learn/segmenter/segmenter_net.h"
#include "learn/training/fused_adamw.h"
#include "posewatch/base/rng.h"
#include "posewatch/base/threads.h"
#include "posewatch/data/dataset.h"
#include "posewatch/learn/atom_dataset_source.h"
#include "posewatch/learn/atom_model.h"
#include "posewatch/learn/atom_train_dataset.h"
#include "posewatch/learn/precision.h"
#include "posewatch/learn/segmentation_sources.h"
#include "posewatch/learn/segmenter_model.h"
#include "posewatch/learn/segmenter_training.h"
#include "posewatch/learn/torch_runtime.h"
#include "posewatch/synth/generate.h"

namespace posewatch::learn {
namespace {

AtomInput MakeInput(uint64_t seed) {
  base::Rng rng(seed);
  AtomInput in;
  in.crop_grey = cv::Mat(224, 224, CV_8UC1);
  for (int r = 0; r < 224; ++r) {
    for (int c = 0; c < 224; ++c) in.crop_grey.at<uint8_t>(r, c) = static_cast<uint8_t>(rng.UniformInt(256));
  }
  in.silhouette = cv::Mat::zeros(224, 224, CV_8UC1);
  cv::ellipse(in.silhouette, {112, 112}, {40, 95}, 0, 0, 360, cv::Scalar(255), -1);
  in.joints_h36m = geometry::Points3f::Random(17, 3) * 0.5f;
  in.camera = {0.9f, 0.01f, 0.2f};
  return in;
}

Precision PrecisionArg(int64_t arg) { return arg != 0 ? Precision::kBf16 : Precision::kFp32; }

// Args: backbone (0 = 18, 1 = 34, 2 = 50), input size, precision.
void BM_AtomInference(benchmark::State& state) {
  ConfigureTorchThreads();
  AtomArchitecture a;
  a.backbone = static_cast<Backbone>(state.range(0));
  a.input_size = static_cast<int>(state.range(1));
  auto model = AtomModel::Create(a, 1);
  if (!model.ok()) {
    state.SkipWithError(model.status().ToString().c_str());
    return;
  }
  model->set_precision(PrecisionArg(state.range(2)));
  const std::vector<AtomInput> in = {MakeInput(1)};
  for (int i = 0; i < 3; ++i) benchmark::DoNotOptimize(model->Predict(in));  // warm-up (allocator, primitives)
  for (auto _ : state) {
    auto out = model->Predict(in);
    benchmark::DoNotOptimize(out);
  }
  state.SetLabel(std::string(ToString(a.backbone)) + " @" + std::to_string(a.input_size) + " px, " +
                 std::to_string(at::get_num_threads()) + " threads, " + std::string(ToString(model->precision())));
}
BENCHMARK(BM_AtomInference)
    ->Args({0, 128, 0})
    ->Args({0, 128, 1})
    ->Args({0, 224, 0})
    ->Args({0, 224, 1})
    ->Args({2, 224, 0})
    ->Args({2, 224, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// One ATOM optimisation step (forward, MSE, backward, the trainers' AdamW) on a fixed batch. `channels_last`:
// convolution weights and images channels-last, what `train` does in bf16 in one process.
class AtomStepper {
 public:
  AtomStepper(const AtomArchitecture& a, int64_t batch, Precision precision, bool channels_last)
      : net_(MakeNet(a, precision, channels_last)),
        opt_(net_->parameters(), torch::optim::AdamWOptions(1e-3).weight_decay(1e-4)),
        channels_last_(channels_last) {
    images_ = torch::rand({batch, 2, a.input_size, a.input_size});
    if (channels_last) images_ = images_.contiguous(torch::MemoryFormat::ChannelsLast);
    vec_ = torch::randn({batch, kNumVectorInputs});
    target_ = torch::randn({batch, kNumTargets});
  }

  float Step() {
    opt_.zero_grad();
    torch::Tensor loss = (net_->forward(images_, vec_) - target_).pow(2).mean();
    loss.backward();
    opt_.step();
    return loss.item<float>();
  }

  std::string Label() const {
    return std::string(net_->bf16 ? "bf16" : "fp32") + (channels_last_ ? ", channels-last" : "");
  }

 private:
  static internal::AtomNet MakeNet(const AtomArchitecture& a, Precision precision, bool channels_last) {
    torch::manual_seed(1);
    internal::AtomNet net(a);
    net->bf16 = ResolvePrecision(precision) == Precision::kBf16;
    net->train();
    if (channels_last) internal::SetConvolutionLayout(*net, torch::MemoryFormat::ChannelsLast);
    return net;
  }

  internal::AtomNet net_;
  internal::FusedAdamW opt_;
  const bool channels_last_;
  torch::Tensor images_, vec_, target_;
};

AtomArchitecture ArchitectureArgs(const benchmark::State& state) {
  AtomArchitecture a;
  a.backbone = static_cast<Backbone>(state.range(0));
  a.input_size = static_cast<int>(state.range(1));
  return a;
}

std::string StepLabel(const AtomArchitecture& a, int64_t batch) {
  return std::string(ToString(a.backbone)) + " @" + std::to_string(a.input_size) + " px, batch " +
         std::to_string(batch) + ", " + std::to_string(at::get_num_threads()) + " threads, ";
}

// Args: backbone, input size, batch, precision, layout (1 = channels-last, 0 = NCHW).
void BM_AtomTrainStep(benchmark::State& state) {
  ConfigureTorchThreads();
  const AtomArchitecture a = ArchitectureArgs(state);
  const int64_t b = state.range(2);
  AtomStepper stepper(a, b, PrecisionArg(state.range(3)), state.range(4) != 0);
  stepper.Step();
  for (auto _ : state) benchmark::DoNotOptimize(stepper.Step());
  state.SetItemsProcessed(state.iterations() * b);  // items/s = training images per second
  state.SetLabel(StepLabel(a, b) + stepper.Label());
}
BENCHMARK(BM_AtomTrainStep)
    ->Args({0, 128, 32, 0, 0})
    ->Args({0, 128, 32, 1, 0})
    ->Args({0, 128, 32, 1, 1})
    ->Args({2, 224, 8, 0, 0})
    ->Args({2, 224, 8, 1, 0})
    ->Args({2, 224, 8, 1, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// The fp32 step (NCHW, as `train` runs it in fp32) and the bf16 step (channels-last) in turn in one process
// (bench/interleaved_times.h): `ratio` = fp32 time / bf16 time, bf16's images/s over fp32's, free of the
// machine's drift between runs. The reported time is the pair's. Args: backbone, input size, batch.
void BM_AtomTrainStepFp32VsBf16(benchmark::State& state) {
  ConfigureTorchThreads();
  const AtomArchitecture a = ArchitectureArgs(state);
  const int64_t b = state.range(2);
  AtomStepper fp32(a, b, Precision::kFp32, false);
  AtomStepper bf16(a, b, Precision::kBf16, true);
  bench::InterleavedTimes times;
  times.Run(state, "fp32", [&] { return fp32.Step(); }, "bf16", [&] { return bf16.Step(); });
  state.SetItemsProcessed(state.iterations() * b);  // items/s = pairs of images per second
  state.SetLabel(StepLabel(a, b) + fp32.Label() + " vs " + bf16.Label());
}
BENCHMARK(BM_AtomTrainStepFp32VsBf16)->Args({0, 128, 32})->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(20.0);

// One 3 x 3 convolution (stride 1, padding 1, C -> C channels, batch 32, S x S maps) forward and backward (input
// and weight gradients) under bf16 autocast, in NCHW (layout 0) or channels-last (1): the measurement behind
// SetConvolutionLayout's choice (learn/nn/channels_last.h) of NCHW for a ResNet's last stage. The rows are the
// stages of ResNet-18 at 128 px (64 ch 32 x 32 ... 512 ch 4 x 4) and the last stage at 96, 160 and 224 px.
// Args: channels, side, layout, precision (0 = fp32, 1 = bf16).
void BM_ConvolutionLayout(benchmark::State& state) {
  ConfigureTorchThreads();
  const int64_t C = state.range(0), S = state.range(1);
  const torch::MemoryFormat format =
      state.range(2) != 0 ? torch::MemoryFormat::ChannelsLast : torch::MemoryFormat::Contiguous;
  const Precision precision = ResolvePrecision(state.range(3) != 0 ? Precision::kBf16 : Precision::kFp32);
  torch::manual_seed(5);
  const torch::Tensor weight = (torch::randn({C, C, 3, 3}) * 0.02).contiguous(format).requires_grad_(true);
  const torch::Tensor input = torch::randn({32, C, S, S}).contiguous(format);
  auto pass = [&] {
    const torch::Tensor x = input.clone().requires_grad_(true);
    torch::Tensor y;
    {
      internal::ScopedAutocast autocast(precision == Precision::kBf16);
      y = torch::conv2d(x, weight, {}, 1, 1);
    }
    y.to(torch::kFloat32).sum().backward();
    return weight.grad().sum().item<float>();
  };
  pass();
  for (auto _ : state) benchmark::DoNotOptimize(pass());
  state.SetLabel(std::to_string(C) + " ch " + std::to_string(S) + " x " + std::to_string(S) + ", " +
                 (state.range(2) != 0 ? "channels-last, " : "NCHW, ") + std::string(ToString(precision)));
}
BENCHMARK(BM_ConvolutionLayout)
    ->ArgsProduct({{64}, {32}, {0, 1}, {1}})
    ->ArgsProduct({{128}, {16}, {0, 1}, {1}})
    ->ArgsProduct({{256}, {8}, {0, 1}, {1}})
    ->ArgsProduct({{512}, {3, 4, 5, 7}, {0, 1}, {1}})
    ->ArgsProduct({{512}, {4}, {0, 1}, {0}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// AdamW's update of a ResNet-18 encoder's parameters (11.2 M, their gradients set once): LibTorch's
// torch::optim::AdamW (arg 0) against the trainers' single pass (arg 1, learn/training/fused_adamw.h). The update
// is the same in fp32 and bf16 training (float32 master weights), so it is a fixed part of every step.
void BM_AdamWStep(benchmark::State& state) {
  ConfigureTorchThreads();
  torch::manual_seed(2);
  internal::ResNet encoder(Backbone::kResNet18, 3, 64);
  std::vector<torch::Tensor> params = encoder->parameters();
  int64_t count = 0;
  for (torch::Tensor& p : params) {
    p.mutable_grad() = torch::randn_like(p) * 1e-3;
    count += p.numel();
  }
  const auto options = torch::optim::AdamWOptions(1e-3).weight_decay(1e-4);
  std::unique_ptr<torch::optim::Optimizer> opt;
  if (state.range(0) == 0) {
    opt = std::make_unique<torch::optim::AdamW>(params, options);
  } else {
    opt = std::make_unique<internal::FusedAdamW>(params, options);
  }
  opt->step();
  for (auto _ : state) opt->step();
  state.SetItemsProcessed(state.iterations() * count);  // items/s = parameters updated per second
  state.SetLabel(std::string(state.range(0) == 0 ? "torch::optim::AdamW" : "FusedAdamW") + ", " +
                 std::to_string(count) + " parameters, " + std::to_string(at::get_num_threads()) + " threads");
}
BENCHMARK(BM_AdamWStep)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

// A small studio split at the default image size (generated once, procedural backgrounds).
const data::Dataset& BenchSplit() {
  static std::unique_ptr<data::Dataset> ds = [] {
    namespace fs = std::filesystem;
    const fs::path dir = fs::temp_directory_path() / ("posewatch_bench_learn_" + std::to_string(::getpid()));
    fs::remove_all(dir);
    synth::SynthOptions o;
    o.sequences = 2;
    o.frames = 8;
    o.seed = 9;
    o.backgrounds.force_procedural = true;
    auto s = synth::GenerateSplit(o, dir.string());
    if (!s.ok()) throw std::runtime_error(s.status().ToString());
    auto opened = data::Dataset::Open(dir.string());
    if (!opened.ok()) throw std::runtime_error(opened.status().ToString());
    return std::make_unique<data::Dataset>(std::move(opened).value());
  }();
  return *ds;
}

// One perturbed training example: noise on pose and shape, body model, residual, silhouette, joints, four labels,
// repacking at 128 px. Single-threaded; compare with the per-image cost of BM_AtomTrainStep.
void BM_AugmentExample(benchmark::State& state) {
  const data::Dataset& ds = BenchSplit();
  std::vector<int64_t> idx;
  for (int64_t i = 0; i < ds.size(); ++i) idx.push_back(i);
  auto src = DatasetExampleSource::Create(ds, idx, AtomArchitecture{}, MeshAugmentOptions{}, 1);
  if (!src.ok() || (*src)->size() == 0) {
    state.SkipWithError("could not build the example source");
    return;
  }
  int64_t k = 0;
  AtomExample ex;
  for (auto _ : state) {
    base::Rng rng = ExampleRng(1, 0, k);
    benchmark::DoNotOptimize((*src)->Get(k % (*src)->size(), /*augment=*/true, rng, &ex));
    ++k;
  }
  state.SetItemsProcessed(state.iterations());
  state.SetLabel(std::to_string(ds.body_model().num_vertices()) + " vertices");
}
BENCHMARK(BM_AugmentExample)->Unit(benchmark::kMillisecond)->UseRealTime();

// The built-in segmenter on one 224 RGB crop (resize in and out included). Args: input size, precision, layout
// (1 = the model's own: in bf16 its activations channels-last; 0 = NCHW).
void BM_SegmenterInference(benchmark::State& state) {
  ConfigureTorchThreads();
  SegmenterArchitecture a;
  a.input_size = static_cast<int>(state.range(0));
  auto model = SegmenterModel::Create(a, 1);
  if (!model.ok()) {
    state.SkipWithError(model.status().ToString().c_str());
    return;
  }
  model->set_precision(PrecisionArg(state.range(1)));
  SegmenterAccess::impl(*model).net->bf16_channels_last = state.range(2) != 0;
  cv::Mat crop(224, 224, CV_8UC3);
  cv::randu(crop, 0, 255);
  const std::vector<cv::Mat> in = {crop};
  for (int i = 0; i < 3; ++i) benchmark::DoNotOptimize(model->PersonProbability(in));
  for (auto _ : state) benchmark::DoNotOptimize(model->PersonProbability(in));
  state.SetLabel(std::to_string(a.input_size) + " px, " + std::to_string(model->NumParameters()) + " parameters, " +
                 std::string(ToString(model->precision())) + (state.range(2) != 0 ? "" : ", NCHW"));
}
BENCHMARK(BM_SegmenterInference)
    ->Args({96, 0, 1})
    ->Args({96, 1, 0})
    ->Args({96, 1, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// One segmenter optimisation step (forward, binary cross-entropy, backward, AdamW) on a batch of 16 at the
// default input size. Args: precision, layout (0 = NCHW throughout; 1 = the model's own: in bf16 its activations
// channels-last; 2 = its weights channels-last too, as the ResNet trainers do).
void BM_SegmenterTrainStep(benchmark::State& state) {
  ConfigureTorchThreads();
  const SegmenterArchitecture a;
  auto model = SegmenterModel::Create(a, 1);
  if (!model.ok()) return state.SkipWithError(model.status().ToString().c_str());
  model->set_precision(PrecisionArg(state.range(0)));
  internal::SegNetImpl& net = *SegmenterAccess::impl(*model).net;
  net.train();
  const int64_t layout = state.range(1);
  net.bf16_channels_last = layout != 0;
  if (layout == 2) internal::SetConvolutionLayout(net, torch::MemoryFormat::ChannelsLast);
  torch::optim::AdamW opt(net.parameters(), torch::optim::AdamWOptions(4e-3).weight_decay(1e-4));
  const int64_t b = 16;
  torch::manual_seed(2);
  const torch::Tensor x = torch::rand({b, 3, a.input_size, a.input_size});
  const torch::Tensor y = (torch::rand({b, 1, a.input_size, a.input_size}) > 0.5).to(torch::kFloat32);
  auto step = [&] {
    opt.zero_grad();
    torch::Tensor loss = torch::binary_cross_entropy_with_logits(net.forward(x), y);
    loss.backward();
    opt.step();
    return loss.item<float>();
  };
  step();
  for (auto _ : state) benchmark::DoNotOptimize(step());
  state.SetItemsProcessed(state.iterations() * b);
  state.SetLabel(std::to_string(a.input_size) + " px, batch 16, " + std::string(ToString(model->precision())) +
                 (layout == 0 ? ", NCHW" : layout == 1 ? ", bf16 activations channels-last" : ", weights channels-last"));
}
BENCHMARK(BM_SegmenterTrainStep)
    ->Args({0, 0})
    ->Args({1, 0})
    ->Args({1, 1})
    ->Args({1, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace posewatch::learn

int main(int argc, char** argv) {
  // As the CLI does: glibc malloc's trimming churn slows LibTorch training 2-3x.
  posewatch::base::TuneMalloc();
  ::benchmark::Initialize(&argc, argv);
  if (::benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  ::benchmark::RunSpecifiedBenchmarks();
  ::benchmark::Shutdown();
  return 0;
}
