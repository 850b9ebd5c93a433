// Tests of the ATOM network and its model file (learn/atom_model.h).
#include "posewatch/learn/atom_model.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <filesystem>
#include <fstream>

#include "learn/nn/atom_net.h"
#include "learn/nn/autocast.h"
#include "learn/nn/channels_last.h"
#include "learn/nn/fast_encoder.h"
#include "posewatch/base/rng.h"
#include "posewatch/learn/torch_runtime.h"

namespace posewatch::learn {
namespace {

namespace fs = std::filesystem;
using base::StatusCode;

// The learn tests run LibTorch on one intra-op thread: `ctest -j N` runs N test processes at once, and OpenMP's
// spinning workers slow everything down several-fold when the cores are oversubscribed. Tests that check threading
// behaviour set their thread counts explicitly.
class SingleThreadedTorch : public ::testing::Environment {
 public:
  void SetUp() override { ConfigureTorchThreads(1); }
};
const ::testing::Environment* const kSingleThreaded = ::testing::AddGlobalTestEnvironment(new SingleThreadedTorch);

std::string TempPath(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("posewatch_learn_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return (dir / name).string();
}

PackedInput RandomPacked(int size, int channels, uint64_t seed) {
  base::Rng rng(seed);
  PackedInput p;
  p.size = size;
  p.channels = channels;
  p.pixels.resize(static_cast<size_t>(channels) * size * size);
  for (auto& v : p.pixels) v = static_cast<uint8_t>(rng.UniformInt(256));
  for (auto& v : p.vector) v = static_cast<float>(rng.Normal(0.0, 0.3));
  return p;
}

std::vector<TargetVector> PredictRandom(const AtomModel& model, int n, uint64_t seed) {
  const AtomArchitecture& a = model.info().architecture;
  std::vector<PackedInput> in;
  for (int i = 0; i < n; ++i) in.push_back(RandomPacked(a.input_size, a.image_channels(), seed + i));
  std::vector<const PackedInput*> ptrs;
  for (const auto& p : in) ptrs.push_back(&p);
  auto out = model.PredictPacked(ptrs);
  EXPECT_TRUE(out.ok()) << out.status().ToString();
  return out.ok() ? *out : std::vector<TargetVector>{};
}

TEST(AtomArchitecture, DefaultsAreValidAndTheCpuDefault) {
  AtomArchitecture a;
  EXPECT_TRUE(a.Validate().ok());
  EXPECT_EQ(a.backbone, Backbone::kResNet18);
  EXPECT_EQ(a.input_size, 128);
  EXPECT_EQ(a.image_channels(), 2);
}

TEST(AtomArchitecture, RejectsInputSizeNotAMultipleOf32) {
  AtomArchitecture a;
  a.input_size = 100;
  EXPECT_EQ(a.Validate().code(), StatusCode::kInvalidArgument);
  a.input_size = 16;
  EXPECT_EQ(a.Validate().code(), StatusCode::kInvalidArgument);
  a.input_size = 544;
  EXPECT_EQ(a.Validate().code(), StatusCode::kInvalidArgument);
}

TEST(AtomArchitecture, RejectsBaseWidthNotAMultipleOf8) {
  AtomArchitecture a;
  a.base_width = 12;
  EXPECT_EQ(a.Validate().code(), StatusCode::kInvalidArgument);
  a.base_width = 264;
  EXPECT_EQ(a.Validate().code(), StatusCode::kInvalidArgument);
  a.base_width = 16;
  EXPECT_TRUE(a.Validate().ok());
}

TEST(AtomArchitecture, RejectsZeroWidthHiddenLayer) {
  AtomArchitecture a;
  a.head_hidden = {64, 0};
  base::Status s = a.Validate();
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("head_hidden[1]"), std::string::npos) << s.message();
}

TEST(TargetStats, RejectsNonPositiveStddev) {
  TargetStats st;
  EXPECT_TRUE(st.Validate().ok());
  st.stddev[2] = 0.0;
  EXPECT_EQ(st.Validate().code(), StatusCode::kInvalidArgument);
  st.stddev[2] = 1.0;
  st.mean[0] = std::nan("");
  EXPECT_EQ(st.Validate().code(), StatusCode::kInvalidArgument);
}

TEST(Backbone, NamesRoundTripAndUnknownIsInvalidArgument) {
  for (Backbone b : {Backbone::kResNet18, Backbone::kResNet34, Backbone::kResNet50}) {
    auto parsed = BackboneFromString(ToString(b));
    ASSERT_TRUE(parsed.ok());
    EXPECT_EQ(*parsed, b);
  }
  EXPECT_EQ(*BackboneFromString("ResNet50"), Backbone::kResNet50);
  EXPECT_EQ(BackboneFromString("vgg16").status().code(), StatusCode::kInvalidArgument);
}

TEST(Target, NamesRoundTripAndShortNamesParse) {
  for (int t = 0; t < kNumTargets; ++t) {
    auto parsed = TargetFromString(ToString(static_cast<Target>(t)));
    ASSERT_TRUE(parsed.ok());
    EXPECT_EQ(static_cast<int>(*parsed), t);
  }
  EXPECT_EQ(*TargetFromString("mpjpe"), Target::kMpjpe);
  EXPECT_EQ(TargetFromString("pck").status().code(), StatusCode::kInvalidArgument);
}

TEST(PackInput, ResizesCropAndSilhouetteAndFlattensJointsInOrder) {
  AtomInput in;
  in.crop_grey = cv::Mat(224, 224, CV_8UC1, cv::Scalar(100));
  in.silhouette = cv::Mat::zeros(224, 224, CV_8UC1);
  in.silhouette(cv::Rect(0, 0, 112, 224)).setTo(255);  // left half covered
  in.joints_h36m = geometry::Points3f(17, 3);
  for (int j = 0; j < 17; ++j) in.joints_h36m.row(j) << 0.01f * j, -0.02f * j, 0.5f;
  in.camera = {0.9f, 0.05f, -0.1f};
  PackedInput p;
  ASSERT_TRUE(PackInput(in, 64, /*use_mask=*/true, &p).ok());
  ASSERT_EQ(p.size, 64);
  ASSERT_EQ(p.channels, 2);
  ASSERT_EQ(p.pixels.size(), 2u * 64 * 64);
  for (int k = 0; k < 64 * 64; ++k) ASSERT_EQ(p.pixels[k], 100) << k;
  const uint8_t* sil = p.pixels.data() + 64 * 64;
  for (int r = 0; r < 64; ++r) {
    EXPECT_EQ(sil[r * 64 + 0], 255);
    EXPECT_EQ(sil[r * 64 + 31], 255);
    EXPECT_EQ(sil[r * 64 + 32], 0);
    EXPECT_EQ(sil[r * 64 + 63], 0);
  }
  EXPECT_FLOAT_EQ(p.vector[5 * 3 + 0], 0.05f);
  EXPECT_FLOAT_EQ(p.vector[5 * 3 + 1], -0.10f);
  EXPECT_FLOAT_EQ(p.vector[kNumJointValues + 0], 0.9f);
  EXPECT_FLOAT_EQ(p.vector[kNumJointValues + 2], -0.1f);
}

TEST(PackInput, WithoutMaskHasOneChannelAndIgnoresAnEmptySilhouette) {
  AtomInput in;
  in.crop_grey = cv::Mat(64, 64, CV_8UC1, cv::Scalar(7));
  in.joints_h36m = geometry::Points3f::Zero(17, 3);
  PackedInput p;
  ASSERT_TRUE(PackInput(in, 32, /*use_mask=*/false, &p).ok());
  EXPECT_EQ(p.channels, 1);
  EXPECT_EQ(p.pixels.size(), 32u * 32);
}

TEST(PackInput, RejectsWrongJointCountAndColourCropAndNonFiniteCamera) {
  AtomInput in;
  in.crop_grey = cv::Mat(64, 64, CV_8UC1, cv::Scalar(7));
  in.silhouette = cv::Mat::zeros(64, 64, CV_8UC1);
  in.joints_h36m = geometry::Points3f::Zero(14, 3);
  PackedInput p;
  base::Status s = PackInput(in, 32, true, &p);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("[17,3]"), std::string::npos) << s.message();
  in.joints_h36m = geometry::Points3f::Zero(17, 3);
  in.camera[0] = std::nanf("");
  EXPECT_EQ(PackInput(in, 32, true, &p).code(), StatusCode::kInvalidArgument);
  in.camera[0] = 1.0f;
  in.crop_grey = cv::Mat(64, 64, CV_8UC3);
  EXPECT_EQ(PackInput(in, 32, true, &p).code(), StatusCode::kInvalidArgument);
}

struct ForwardCase {
  Backbone backbone;
  int input_size;
  int64_t feature_dim;
};

class AtomNetForward : public ::testing::TestWithParam<ForwardCase> {};

TEST_P(AtomNetForward, GivesFourOutputsPerSample) {
  const ForwardCase c = GetParam();
  AtomArchitecture a;
  a.backbone = c.backbone;
  a.input_size = c.input_size;
  auto model = AtomModel::Create(a, 1);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  auto& impl = internal::AtomModelAccess::impl(*model);
  EXPECT_EQ(impl.net->encoder->feature_dim, c.feature_dim);
  c10::InferenceMode guard;
  torch::Tensor images = torch::rand({2, 2, c.input_size, c.input_size});
  torch::Tensor vec = torch::randn({2, kNumVectorInputs});
  torch::Tensor out = impl.net->forward(images, vec);
  ASSERT_EQ(out.dim(), 2);
  EXPECT_EQ(out.size(0), 2);
  EXPECT_EQ(out.size(1), 4);
  EXPECT_TRUE(torch::isfinite(out).all().item<bool>());
}

INSTANTIATE_TEST_SUITE_P(Backbones, AtomNetForward,
                         ::testing::Values(ForwardCase{Backbone::kResNet18, 64, 512},
                                           ForwardCase{Backbone::kResNet18, 128, 512},
                                           ForwardCase{Backbone::kResNet34, 64, 512},
                                           ForwardCase{Backbone::kResNet50, 64, 2048},
                                           ForwardCase{Backbone::kResNet18, 224, 512}),
                         [](const auto& info) {
                           return std::string(ToString(info.param.backbone)) + "_" +
                                  std::to_string(info.param.input_size);
                         });

// Random BatchNorm statistics and affine parameters, so that folding them into the convolutions matters.
void RandomiseBatchNorms(torch::nn::Module& net) {
  torch::NoGradGuard no_grad;
  for (const auto& m : net.modules(/*include_self=*/false)) {
    if (auto* bn = dynamic_cast<torch::nn::BatchNorm2dImpl*>(m.get())) {
      bn->running_mean.copy_(torch::randn_like(bn->running_mean) * 0.2);
      bn->running_var.copy_(torch::rand_like(bn->running_var) + 0.5);
      bn->weight.copy_(torch::rand_like(bn->weight) + 0.5);
      bn->bias.copy_(torch::randn_like(bn->bias) * 0.1);
    }
  }
}

// The stem max-pools before its ReLU (a quarter of the elements); max commutes with ReLU, so the outputs and
// every gradient must be bit for bit those of ReLU-then-pool, the usual ResNet order.
// In bf16 (autocast, channels-last, as the trainers run it) too: nothing is rounded differently.
class ResNetStem : public ::testing::TestWithParam<bool> {};

TEST_P(ResNetStem, PoolingBeforeTheReluGivesTheValuesAndGradientsOfReluThenPool) {
  const bool bf16 = GetParam();
  torch::manual_seed(11);
  internal::ResNet net(Backbone::kResNet18, 2, 16);
  RandomiseBatchNorms(*net);
  net->train();
  torch::Tensor x = torch::randn({3, 2, 64, 64});
  if (bf16) {
    internal::SetConvolutionLayout(*net, torch::MemoryFormat::ChannelsLast);
    x = x.contiguous(torch::MemoryFormat::ChannelsLast);
  }
  internal::ScopedAutocast autocast(bf16);
  const torch::Tensor w = torch::randn({3, net->feature_dim});
  auto grads = [&] {
    std::vector<torch::Tensor> g;
    for (const torch::Tensor& p : net->parameters()) g.push_back(p.grad().clone());
    return g;
  };
  net->zero_grad();
  const torch::Tensor got = net->forward(x);
  (got * w).sum().backward();
  const std::vector<torch::Tensor> got_grads = grads();

  net->zero_grad();
  torch::Tensor y = torch::relu(net->stem_bn->forward(net->stem->forward(x)));
  y = torch::max_pool2d(y, /*kernel_size=*/3, /*stride=*/2, /*padding=*/1);
  y = net->layer3->forward(net->layer2->forward(net->layer1->forward(y)));
  if (net->last_stage_nchw) y = y.contiguous();
  y = net->layer4->forward(y);
  const torch::Tensor ref = torch::adaptive_avg_pool2d(y, {1, 1}).flatten(1);
  (ref * w).sum().backward();
  const std::vector<torch::Tensor> ref_grads = grads();

  EXPECT_TRUE(torch::equal(got, ref));
  ASSERT_EQ(got_grads.size(), ref_grads.size());
  int nonzero = 0;
  for (size_t k = 0; k < got_grads.size(); ++k) {
    EXPECT_TRUE(torch::equal(got_grads[k], ref_grads[k])) << "parameter " << k;
    nonzero += ref_grads[k].abs().sum().item<double>() > 0 ? 1 : 0;
  }
  EXPECT_GT(nonzero, static_cast<int>(ref_grads.size()) / 2);  // the comparison covers real gradients
}

INSTANTIATE_TEST_SUITE_P(Precisions, ResNetStem, ::testing::Values(false, true),
                         [](const auto& info) { return std::string(info.param ? "bf16" : "fp32"); });

// Channels-last for bf16 training leaves a ResNet's last stage in NCHW (learn/nn/channels_last.h: faster there);
// every other convolution weight goes channels-last, the values do not change, the forward gives the NCHW
// network's outputs, and the default layout comes back whole.
TEST(ChannelsLastLayout, LeavesTheLastStageNchwAndComesBackToTheDefault) {
  torch::manual_seed(12);
  internal::ResNet net(Backbone::kResNet18, 3, 16);
  RandomiseBatchNorms(*net);
  net->eval();
  const torch::Tensor x = torch::randn({2, 3, 64, 64});
  torch::NoGradGuard no_grad;
  const torch::Tensor ref = net->forward(x);
  std::vector<torch::Tensor> before;
  for (const torch::Tensor& p : net->parameters()) before.push_back(p.clone());

  internal::SetConvolutionLayout(*net, torch::MemoryFormat::ChannelsLast);
  EXPECT_TRUE(net->last_stage_nchw);
  int channels_last = 0, nchw = 0;
  for (const auto& named : net->named_parameters()) {
    const torch::Tensor& p = named.value();
    if (p.dim() != 4 || p.size(2) == 1) continue;  // 1 x 1 kernels are both layouts at once
    const bool last_stage = named.key().rfind("layer4.", 0) == 0;
    if (last_stage) {
      EXPECT_TRUE(p.is_contiguous()) << named.key();
      ++nchw;
    } else {
      EXPECT_TRUE(p.is_contiguous(torch::MemoryFormat::ChannelsLast) && !p.is_contiguous()) << named.key();
      ++channels_last;
    }
  }
  EXPECT_EQ(nchw, 4);             // layer4's two blocks, two 3 x 3 convolutions each
  EXPECT_EQ(channels_last, 1 + 12);  // the stem and layers 1-3
  const torch::Tensor got = net->forward(x.contiguous(torch::MemoryFormat::ChannelsLast));
  EXPECT_LT((got - ref).abs().max().item<double>(), 1e-4 * ref.abs().max().item<double>());

  internal::SetConvolutionLayout(*net, torch::MemoryFormat::Contiguous);
  EXPECT_FALSE(net->last_stage_nchw);
  size_t k = 0;
  for (const torch::Tensor& p : net->parameters()) {
    EXPECT_TRUE(p.is_contiguous());
    EXPECT_TRUE(torch::equal(p, before[k++]));
  }
}

class FastEncoderCase : public ::testing::TestWithParam<Backbone> {};

TEST_P(FastEncoderCase, MatchesTheRegularEvalForward) {
  AtomArchitecture a;
  a.backbone = GetParam();
  a.input_size = 64;
  a.base_width = 16;
  auto model = AtomModel::Create(a, 5);
  ASSERT_TRUE(model.ok());
  auto& impl = internal::AtomModelAccess::impl(*model);
  torch::manual_seed(3);
  RandomiseBatchNorms(*impl.net);
  impl.net->eval();
  auto fast = internal::FastEncoder::Build(*impl.net->encoder);
  if (fast == nullptr) GTEST_SKIP() << "this LibTorch has no oneDNN";
  c10::InferenceMode guard;
  const torch::Tensor x = torch::rand({3, 2, 64, 64});
  const torch::Tensor ref = impl.net->encoder->forward(x);
  const torch::Tensor got = fast->forward(x);
  ASSERT_EQ(got.sizes(), ref.sizes());
  const double scale = ref.abs().max().item<double>();
  EXPECT_GT(scale, 0.0);
  EXPECT_LT((got - ref).abs().max().item<double>(), 1e-4 * scale);
}

INSTANTIATE_TEST_SUITE_P(Backbones, FastEncoderCase,
                         ::testing::Values(Backbone::kResNet18, Backbone::kResNet50),
                         [](const auto& info) { return std::string(ToString(info.param)); });

TEST(FastEncoderCache, KeepsOneCopyUntilTheWeightsOrThePrecisionChange) {
  AtomArchitecture a;
  a.input_size = 32;
  a.base_width = 8;
  auto model = AtomModel::Create(a, 5);
  ASSERT_TRUE(model.ok());
  auto& impl = internal::AtomModelAccess::impl(*model);
  impl.net->eval();
  internal::ResNetImpl& encoder = *impl.net->encoder;
  internal::FastEncoderCache cache;
  const torch::Device cpu(torch::kCPU);
  const auto first = cache.ForInference(encoder, /*bf16=*/false, /*training=*/false, cpu);
  if (first == nullptr) GTEST_SKIP() << "this LibTorch has no oneDNN";
  EXPECT_EQ(cache.ForInference(encoder, false, false, cpu), first) << "unchanged weights: the same copy";

  {
    torch::NoGradGuard no_grad;
    encoder.stem->weight.mul_(2.0);  // in place, as an optimiser step changes them
  }
  const auto changed = cache.ForInference(encoder, false, false, cpu);
  ASSERT_NE(changed, nullptr);
  EXPECT_NE(changed, first) << "changed weights: a new copy";
  {
    c10::InferenceMode guard;
    const torch::Tensor x = torch::rand({2, a.image_channels(), 32, 32});
    const torch::Tensor ref = encoder.forward(x);
    const double scale = ref.abs().max().item<double>();
    EXPECT_LT((changed->forward(x) - ref).abs().max().item<double>(), 1e-4 * scale) << "the copy has the new weights";
    EXPECT_GT((first->forward(x) - ref).abs().max().item<double>(), 1e-4 * scale) << "the old copy, still held, not";
  }

  const auto bf16 = cache.ForInference(encoder, /*bf16=*/true, false, cpu);
  ASSERT_NE(bf16, nullptr);
  EXPECT_TRUE(bf16->bf16());
  EXPECT_FALSE(cache.ForInference(encoder, false, false, cpu)->bf16()) << "back to float32: rebuilt again";

  EXPECT_EQ(cache.ForInference(encoder, false, /*training=*/true, cpu), nullptr) << "training: the regular path";
  EXPECT_EQ(cache.ForInference(encoder, false, false, torch::Device(torch::kCUDA, 0)), nullptr)
      << "not the CPU: the regular path";
}

TEST(AtomModel, PredictSeesWeightsChangedAfterAnEarlierPrediction) {
  // PredictPacked caches the fast encoder; changing the weights in place (as a training step does) must not leave
  // it stale.
  AtomArchitecture a;
  a.input_size = 64;
  a.base_width = 16;
  auto model = AtomModel::Create(a, 5);
  ASSERT_TRUE(model.ok());
  auto& impl = internal::AtomModelAccess::impl(*model);
  impl.net->eval();
  const auto before = PredictRandom(*model, 2, 7);
  {
    torch::NoGradGuard no_grad;
    impl.net->encoder->stem->weight.mul_(3.0);
  }
  const auto after = PredictRandom(*model, 2, 7);
  EXPECT_NE(before[0], after[0]);
  // And it equals the regular forward of the changed network.
  PackedInput p;
  AtomInput in;
  in.crop_grey = cv::Mat(224, 224, CV_8UC1, cv::Scalar(90));
  in.silhouette = cv::Mat::zeros(224, 224, CV_8UC1);
  cv::circle(in.silhouette, {112, 112}, 50, cv::Scalar(255), -1);
  in.joints_h36m = geometry::Points3f::Constant(17, 3, 0.1f);
  in.camera = {0.9f, 0.0f, 0.0f};
  ASSERT_TRUE(PackInput(in, 64, true, &p).ok());
  auto fast_pred = model->PredictPacked({&p});
  ASSERT_TRUE(fast_pred.ok());
  c10::InferenceMode guard;
  auto [images, vec] = internal::CollateInputs({&p}, 64, 2, torch::kCPU);
  const torch::Tensor out = impl.net->forward(images, vec).to(torch::kFloat64);
  const TargetStats& st = model->info().target_stats;
  for (int t = 0; t < kNumTargets; ++t) {
    const double regular = st.mean[t] + st.stddev[t] * out[0][t].item<double>();
    EXPECT_NEAR((*fast_pred)[0][t], regular, 1e-4 * (1.0 + std::abs(regular))) << t;
  }
}

TEST(AtomModel, SameSeedGivesSameWeightsAndDifferentSeedDifferent) {
  AtomArchitecture a;
  a.input_size = 32;
  a.base_width = 16;
  auto m1 = AtomModel::Create(a, 5);
  auto m2 = AtomModel::Create(a, 5);
  auto m3 = AtomModel::Create(a, 6);
  ASSERT_TRUE(m1.ok() && m2.ok() && m3.ok());
  // The zero-initialised residual branches make fresh outputs depend on the head's initialisation; compare weights.
  auto p1 = internal::AtomModelAccess::impl(*m1).net->parameters();
  auto p2 = internal::AtomModelAccess::impl(*m2).net->parameters();
  auto p3 = internal::AtomModelAccess::impl(*m3).net->parameters();
  ASSERT_EQ(p1.size(), p2.size());
  bool all_equal_12 = true, all_equal_13 = true;
  for (size_t i = 0; i < p1.size(); ++i) {
    all_equal_12 = all_equal_12 && torch::equal(p1[i], p2[i]);
    all_equal_13 = all_equal_13 && torch::equal(p1[i], p3[i]);
  }
  EXPECT_TRUE(all_equal_12);
  EXPECT_FALSE(all_equal_13);
}

TEST(AtomModel, NoJointModelIgnoresJointsAndFullModelDoesNot) {
  AtomArchitecture full;
  full.input_size = 32;
  full.base_width = 16;
  AtomArchitecture nojoint = full;
  nojoint.use_joints = false;
  for (const auto& arch : {full, nojoint}) {
    auto model = AtomModel::Create(arch, 3);
    ASSERT_TRUE(model.ok());
    PackedInput a = RandomPacked(32, 2, 9);
    PackedInput b = a;
    for (int k = 0; k < kNumJointValues; ++k) b.vector[k] += 0.5f;
    auto out = model->PredictPacked({&a, &b});
    ASSERT_TRUE(out.ok());
    const bool same = (*out)[0] == (*out)[1];
    EXPECT_EQ(same, !arch.use_joints);
  }
}

TEST(AtomModel, NoMaskModelTakesOneChannelAndRejectsTwo) {
  AtomArchitecture a;
  a.input_size = 32;
  a.base_width = 16;
  a.use_mask = false;
  auto model = AtomModel::Create(a, 3);
  ASSERT_TRUE(model.ok());
  PackedInput one = RandomPacked(32, 1, 1);
  PackedInput two = RandomPacked(32, 2, 1);
  EXPECT_TRUE(model->PredictPacked({&one}).ok());
  auto bad = model->PredictPacked({&two});
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument);
}

TEST(AtomModel, PredictDestandardisesWithTheTargetStats) {
  AtomArchitecture a;
  a.input_size = 32;
  a.base_width = 16;
  auto model = AtomModel::Create(a, 3);
  ASSERT_TRUE(model.ok());
  const auto raw = PredictRandom(*model, 2, 100);
  model->mutable_info().target_stats.mean = {0.5, 100.0, 60.0, 40.0};
  model->mutable_info().target_stats.stddev = {0.1, 20.0, 10.0, 5.0};
  const auto scaled = PredictRandom(*model, 2, 100);
  for (int i = 0; i < 2; ++i) {
    EXPECT_NEAR(scaled[i][1], 100.0 + 20.0 * raw[i][1], 1e-4);
    EXPECT_NEAR(scaled[i][0], 0.5 + 0.1 * raw[i][0], 1e-6);
  }
}

TEST(AtomModel, PredictFromAtomInputMatchesPredictPacked) {
  AtomArchitecture a;
  a.input_size = 64;
  a.base_width = 16;
  auto model = AtomModel::Create(a, 3);
  ASSERT_TRUE(model.ok());
  AtomInput in;
  in.crop_grey = cv::Mat(224, 224, CV_8UC1);
  cv::randu(in.crop_grey, 0, 255);
  in.silhouette = cv::Mat::zeros(224, 224, CV_8UC1);
  cv::circle(in.silhouette, {112, 112}, 60, cv::Scalar(255), -1);
  in.joints_h36m = geometry::Points3f::Random(17, 3);
  in.camera = {0.8f, 0.0f, 0.1f};
  PackedInput p;
  ASSERT_TRUE(PackInput(in, 64, true, &p).ok());
  auto a1 = model->Predict({in});
  auto a2 = model->PredictPacked({&p});
  ASSERT_TRUE(a1.ok() && a2.ok());
  EXPECT_EQ((*a1)[0], (*a2)[0]);
}

TEST(AtomModel, SaveThenLoadGivesIdenticalPredictionsAndMetadata) {
  AtomArchitecture a;
  a.input_size = 32;
  a.base_width = 16;
  a.backbone = Backbone::kResNet18;
  a.head_hidden = {32};
  auto model = AtomModel::Create(a, 11);
  ASSERT_TRUE(model.ok());
  AtomModelInfo& info = model->mutable_info();
  info.target_stats.mean = {0.6, 120.0, 70.0, 50.0};
  info.target_stats.stddev = {0.2, 30.0, 15.0, 10.0};
  info.ablation = "noAug";
  info.dataset_name = "studio";
  info.dataset_path = "/tmp/studio";
  info.dataset_size = 6;
  info.split = {0, 0, 0, 1, 2, 2};
  info.body_model_vertices = 5000;
  info.training_options_json = R"({"epochs":3})";
  const std::string path = TempPath("save_load.pt");
  ASSERT_TRUE(model->Save(path).ok());
  auto loaded = AtomModel::Load(path);
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  EXPECT_EQ(loaded->info().ToJson(), model->info().ToJson());
  EXPECT_EQ(loaded->info().split, info.split);
  EXPECT_EQ(loaded->info().architecture.head_hidden, std::vector<int>{32});
  EXPECT_EQ(loaded->NumParameters(), model->NumParameters());
  EXPECT_EQ(PredictRandom(*loaded, 3, 7), PredictRandom(*model, 3, 7));
  EXPECT_EQ(loaded->device(), "cpu");
}

TEST(AtomModel, CloneIsDeepAndPredictsIdentically) {
  AtomArchitecture a;
  a.input_size = 32;
  a.base_width = 16;
  auto model = AtomModel::Create(a, 2);
  ASSERT_TRUE(model.ok());
  auto copy = model->Clone();
  ASSERT_TRUE(copy.ok());
  EXPECT_EQ(PredictRandom(*copy, 2, 1), PredictRandom(*model, 2, 1));
  {
    torch::NoGradGuard g;
    for (auto& p : internal::AtomModelAccess::impl(*copy).net->parameters()) p.add_(0.1);
  }
  EXPECT_NE(PredictRandom(*copy, 2, 1), PredictRandom(*model, 2, 1));
}

TEST(AtomModel, LoadMissingFileIsNotFound) {
  auto m = AtomModel::Load(TempPath("does_not_exist.pt"));
  EXPECT_EQ(m.status().code(), StatusCode::kNotFound);
}

TEST(AtomModel, LoadGarbageIsDataLoss) {
  const std::string path = TempPath("garbage.pt");
  std::ofstream(path) << "this is not a model";
  auto m = AtomModel::Load(path);
  EXPECT_EQ(m.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(m.status().message().find(path), std::string::npos);
}

TEST(AtomModel, LoadArchiveWithoutMetadataIsDataLoss) {
  const std::string path = TempPath("plain_archive.pt");
  torch::serialize::OutputArchive ar;
  ar.write("x", torch::ones({2}));
  ar.save_to(path);
  auto m = AtomModel::Load(path);
  EXPECT_EQ(m.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(m.status().message().find("posewatch_metadata"), std::string::npos) << m.status().message();
}

TEST(AtomModel, LoadWithMismatchedWeightsIsDataLoss) {
  AtomArchitecture a;
  a.input_size = 32;
  a.base_width = 16;
  auto model = AtomModel::Create(a, 2);
  ASSERT_TRUE(model.ok());
  const std::string path = TempPath("mismatch.pt");
  // Weights of a ResNet-18 under metadata claiming a ResNet-34.
  torch::serialize::OutputArchive ar;
  internal::AtomModelAccess::impl(*model).net->save(ar);
  AtomModelInfo info = model->info();
  info.architecture.backbone = Backbone::kResNet34;
  ar.write("posewatch_metadata", c10::IValue(info.ToJson()));
  ar.save_to(path);
  auto m = AtomModel::Load(path);
  EXPECT_EQ(m.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(m.status().message().find("resnet34"), std::string::npos) << m.status().message();
}

TEST(AtomModel, LoadOnCudaWithoutCudaIsUnavailable) {
  if (CudaAvailable()) GTEST_SKIP() << "this machine has CUDA";
  AtomArchitecture a;
  a.input_size = 32;
  a.base_width = 16;
  auto model = AtomModel::Create(a, 2);
  ASSERT_TRUE(model.ok());
  const std::string path = TempPath("cuda.pt");
  ASSERT_TRUE(model->Save(path).ok());
  auto m = AtomModel::Load(path, {"cuda"});
  EXPECT_EQ(m.status().code(), StatusCode::kUnavailable);
}

TEST(CheckDevice, MalformedNameIsInvalidArgument) {
  EXPECT_TRUE(CheckDevice("cpu").ok());
  EXPECT_EQ(CheckDevice("gpu").code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(CheckDevice("cuda:x").code(), StatusCode::kInvalidArgument);
}

TEST(AtomModelInfo, FromJsonRejectsOtherFormatsAndBadSplitCodes) {
  AtomModelInfo info;
  info.split = {0, 1, 2};
  auto ok = AtomModelInfo::FromJson(info.ToJson());
  ASSERT_TRUE(ok.ok()) << ok.status().ToString();
  EXPECT_EQ(ok->split, info.split);
  EXPECT_EQ(AtomModelInfo::FromJson("{\"format\":\"other\"}").status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(AtomModelInfo::FromJson("not json").status().code(), StatusCode::kDataLoss);
  std::string text = info.ToJson();
  text.replace(text.find("\"tve\""), 5, "\"txe\"");
  EXPECT_EQ(AtomModelInfo::FromJson(text).status().code(), StatusCode::kDataLoss);
}

TEST(ConfigureTorchThreads, SetsTheRequestedIntraOpCount) {
  EXPECT_EQ(ConfigureTorchThreads(1), 1);
  EXPECT_EQ(at::get_num_threads(), 1);
  EXPECT_EQ(ConfigureTorchThreads(2), 2);
  EXPECT_EQ(at::get_num_threads(), 2);
  // Library entry points do not override an explicit choice.
  EnsureTorchThreadsConfigured();
  EXPECT_EQ(at::get_num_threads(), 2);
  ConfigureTorchThreads(1);
}

}  // namespace
}  // namespace posewatch::learn
