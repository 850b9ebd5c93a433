// Tests of mixed precision (learn/precision.h): names and validation, the fp32 fallback where bf16 is unavailable
// (forced with POSEWATCH_DISABLE_BF16), agreement of bf16 and fp32 predictions of each network, and exact resume of
// bf16 training. The agreement tests and the bf16 training tests skip on CPUs without AVX-512 BF16.
//
// Tolerances (what the README's "Mixed precision" section quotes). bfloat16 keeps 8 significant bits (relative
// rounding 2^-9 = 0.2 %) per convolution input; through a ResNet-18 the rounding of ~20 layers adds up to the
// per-network bounds below, measured on these random-statistics networks with a margin of about 2x:
//   - encoder features (FastEncoder bf16 and autocast bf16 against the fp32 eval forward): relative L2 error
//     kFeatureTolerance;
//   - ATOM's four standardised outputs: max |bf16 - fp32| <= kAtomTolerance x max |fp32|;
//   - posewatch-hmr: vertices within kVertexToleranceM, pooled features as the encoder's;
//   - the segmenter's person probability: max |bf16 - fp32| <= kSegmenterTolerance.
#include "posewatch/learn/precision.h"

#include <gtest/gtest.h>

#include <torch/torch.h>

#include <cstdlib>
#include <filesystem>
#include <optional>

#include "learn/hmr/hmr_net.h"
#include "learn/nn/atom_net.h"
#include "learn/nn/autocast.h"
#include "learn/segmenter/segmenter_net.h"
#include "learn/tiny_hmr_options.h"
#include "learn/toy_examples.h"
#include "posewatch/base/rng.h"
#include "posewatch/body/body_model.h"
#include "posewatch/body/rotation.h"
#include "posewatch/learn/atom_monitor.h"
#include "posewatch/learn/atom_train_loop.h"
#include "posewatch/learn/hmr_training.h"
#include "posewatch/learn/segmenter_training.h"
#include "posewatch/learn/torch_runtime.h"
#include "scoped_dir.h"

namespace posewatch::learn {
namespace {

namespace fs = std::filesystem;
using base::StatusCode;
using testing::ScopedDir;

constexpr double kFeatureTolerance = 0.03;
constexpr double kAtomTolerance = 0.05;
constexpr double kVertexToleranceM = 0.005;
constexpr double kSegmenterTolerance = 0.05;

// Sets an environment variable for the scope and restores what was there.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const char* value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = std::string(old);
    ::setenv(name, value, 1);
  }
  ~ScopedEnv() {
    if (old_) {
      ::setenv(name_, old_->c_str(), 1);
    } else {
      ::unsetenv(name_);
    }
  }

 private:
  const char* name_;
  std::optional<std::string> old_;
};

#define SKIP_WITHOUT_BF16() \
  if (!Bf16Available()) GTEST_SKIP() << "bf16 unavailable here: " << Bf16UnavailableReason()

std::shared_ptr<const body::BodyModel> Builtin() {
  return std::shared_ptr<const body::BodyModel>(&body::BodyModel::Builtin(), [](const body::BodyModel*) {});
}

// Random BatchNorm statistics and affine parameters (a fresh ResNet's zero-initialised residual branches would
// leave most convolutions out of the comparison).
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

double RelativeL2(const torch::Tensor& got, const torch::Tensor& ref) {
  return (got - ref).norm().item<double>() / ref.norm().item<double>();
}

TEST(Precision, NamesRoundTripAndUnknownIsInvalidArgument) {
  for (Precision p : {Precision::kFp32, Precision::kBf16, Precision::kAuto}) {
    auto back = PrecisionFromString(ToString(p));
    ASSERT_TRUE(back.ok());
    EXPECT_EQ(*back, p);
  }
  EXPECT_EQ(*PrecisionFromString("BF16"), Precision::kBf16);
  auto bad = PrecisionFromString("fp16");
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("fp32, bf16 or auto"), std::string::npos) << bad.status().message();
}

TEST(Precision, OptionsRejectAValueOutsideTheEnumNamingTheField) {
  const auto outside = static_cast<Precision>(7);
  const base::Status s = CheckPrecision("HmrTrainOptions", outside);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("HmrTrainOptions.precision"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("found 7"), std::string::npos) << s.message();

  HmrTrainOptions h;
  EXPECT_TRUE(h.Validate().ok());
  h.precision = outside;
  EXPECT_EQ(h.Validate().code(), StatusCode::kInvalidArgument);
  AtomTrainOptions a;
  EXPECT_TRUE(a.Validate().ok());
  a.precision = outside;
  EXPECT_EQ(a.Validate().code(), StatusCode::kInvalidArgument);
  SegmenterTrainOptions g;
  EXPECT_TRUE(g.Validate().ok());
  g.precision = outside;
  EXPECT_EQ(g.Validate().code(), StatusCode::kInvalidArgument);
  AtomMonitor::Options m;
  EXPECT_TRUE(m.Validate().ok());
  m.precision = outside;
  EXPECT_EQ(m.Validate().code(), StatusCode::kInvalidArgument);
  // Every precision is valid, and the library's defaults are fp32.
  for (Precision p : {Precision::kFp32, Precision::kBf16, Precision::kAuto}) {
    h.precision = a.precision = g.precision = p;
    EXPECT_TRUE(h.Validate().ok() && a.Validate().ok() && g.Validate().ok());
  }
  EXPECT_EQ(HmrTrainOptions{}.precision, Precision::kFp32);
  EXPECT_EQ(AtomTrainOptions{}.precision, Precision::kFp32);
  EXPECT_EQ(SegmenterTrainOptions{}.precision, Precision::kFp32);
  EXPECT_EQ(AtomModel::LoadOptions{}.precision, Precision::kFp32);
  EXPECT_EQ(HmrEstimator::LoadOptions{}.precision, Precision::kFp32);
}

TEST(Precision, Fp32IsAlwaysFp32AndAutoFollowsTheCpu) {
  EXPECT_EQ(ResolvePrecision(Precision::kFp32), Precision::kFp32);
  const Precision expected = Bf16Available() ? Precision::kBf16 : Precision::kFp32;
  EXPECT_EQ(ResolvePrecision(Precision::kAuto), expected);
  EXPECT_EQ(ResolvePrecision(Precision::kBf16), expected);
  EXPECT_EQ(Bf16UnavailableReason().empty(), Bf16Available());
}

TEST(Precision, DisablingBf16ForcesTheFp32FallbackWithItsReason) {
  ScopedEnv env("POSEWATCH_DISABLE_BF16", "1");
  EXPECT_FALSE(Bf16Available());
  EXPECT_NE(Bf16UnavailableReason().find("POSEWATCH_DISABLE_BF16"), std::string::npos) << Bf16UnavailableReason();
  EXPECT_EQ(ResolvePrecision(Precision::kBf16), Precision::kFp32);
  EXPECT_EQ(ResolvePrecision(Precision::kAuto), Precision::kFp32);
  {
    ScopedEnv zero("POSEWATCH_DISABLE_BF16", "0");  // "0" does not disable
    EXPECT_EQ(Bf16UnavailableReason().find("POSEWATCH_DISABLE_BF16"), std::string::npos);
  }
  // A model asked for bf16 runs in fp32: the same predictions, bit for bit.
  AtomArchitecture arch;
  arch.input_size = 32;
  arch.base_width = 8;
  auto model = AtomModel::Create(arch, 3);
  ASSERT_TRUE(model.ok());
  torch::manual_seed(4);
  RandomiseBatchNorms(*internal::AtomModelAccess::impl(*model).net);
  PackedInput in;
  in.size = 32;
  in.channels = 2;
  in.pixels.resize(2 * 32 * 32);
  for (size_t i = 0; i < in.pixels.size(); ++i) in.pixels[i] = static_cast<uint8_t>((i * 37) % 256);
  auto fp32 = model->PredictPacked({&in});
  ASSERT_TRUE(fp32.ok());
  model->set_precision(Precision::kBf16);
  EXPECT_EQ(model->precision(), Precision::kFp32);
  auto fallback = model->PredictPacked({&in});
  ASSERT_TRUE(fallback.ok());
  EXPECT_EQ(*fallback, *fp32);
}

TEST(Precision, Bf16FallbackInTrainingGivesTheFp32Weights) {
  ScopedEnv env("POSEWATCH_DISABLE_BF16", "1");
  ConfigureTorchThreads(1);
  HmrTrainOptions o = testing::TinyHmrOptions();
  o.epochs = 1;
  auto fp32 = TrainHmr(o, {});
  ASSERT_TRUE(fp32.ok()) << fp32.status().ToString();
  o.precision = Precision::kBf16;
  auto fallback = TrainHmr(o, {});
  ASSERT_TRUE(fallback.ok()) << fallback.status().ToString();
  EXPECT_EQ(fallback->model->precision(), Precision::kFp32);
  EXPECT_EQ(fallback->model->fingerprint(), fp32->model->fingerprint());
}

// Encoders: the bf16 FastEncoder and the bf16 autocast forward against the fp32 eval forward.
class Bf16Encoder : public ::testing::TestWithParam<Backbone> {};

TEST_P(Bf16Encoder, FastAndAutocastFeaturesAgreeWithFp32) {
  SKIP_WITHOUT_BF16();
  ConfigureTorchThreads(1);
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
  auto fast = internal::FastEncoder::Build(*impl.net->encoder, /*bf16=*/true);
  ASSERT_NE(fast, nullptr);
  EXPECT_TRUE(fast->bf16());
  c10::InferenceMode guard;
  const torch::Tensor x = torch::rand({3, 2, 64, 64});
  const torch::Tensor ref = impl.net->encoder->forward(x);
  const torch::Tensor got = fast->forward(x);
  ASSERT_EQ(got.sizes(), ref.sizes());
  EXPECT_EQ(got.scalar_type(), torch::kFloat32);
  const double fast_err = RelativeL2(got, ref);
  torch::Tensor autocast;
  {
    internal::ScopedAutocast scope(true);
    EXPECT_TRUE(at::autocast::is_cpu_enabled());
    autocast = impl.net->encoder->forward(x).to(torch::kFloat32);
  }
  EXPECT_FALSE(at::autocast::is_cpu_enabled()) << "the guard restores the thread's state";
  const double autocast_err = RelativeL2(autocast, ref);
  RecordProperty("fast_relative_l2", std::to_string(fast_err));
  RecordProperty("autocast_relative_l2", std::to_string(autocast_err));
  EXPECT_GT(fast_err, 0.0) << "bf16 must change the numbers (else the test compares fp32 with itself)";
  EXPECT_LT(fast_err, kFeatureTolerance);
  EXPECT_LT(autocast_err, kFeatureTolerance);
}

INSTANTIATE_TEST_SUITE_P(Backbones, Bf16Encoder, ::testing::Values(Backbone::kResNet18, Backbone::kResNet50),
                         [](const auto& info) { return std::string(ToString(info.param)); });

TEST(Bf16Atom, PredictionsAgreeWithFp32AndTheFastPathIsRebuilt) {
  SKIP_WITHOUT_BF16();
  ConfigureTorchThreads(1);
  AtomArchitecture arch;
  arch.input_size = 64;
  arch.base_width = 16;
  auto model = AtomModel::Create(arch, 6);
  ASSERT_TRUE(model.ok());
  torch::manual_seed(7);
  RandomiseBatchNorms(*internal::AtomModelAccess::impl(*model).net);
  std::vector<PackedInput> inputs(4);
  std::vector<const PackedInput*> ptrs;
  base::Rng rng(8);
  for (PackedInput& in : inputs) {
    in.size = 64;
    in.channels = 2;
    in.pixels.resize(2 * 64 * 64);
    for (auto& p : in.pixels) p = static_cast<uint8_t>(rng.UniformInt(256));
    for (auto& v : in.vector) v = static_cast<float>(rng.Normal(0, 0.3));
    ptrs.push_back(&in);
  }
  auto fp32 = model->PredictPacked(ptrs);
  ASSERT_TRUE(fp32.ok());
  model->set_precision(Precision::kBf16);
  EXPECT_EQ(model->precision(), Precision::kBf16);
  auto bf16 = model->PredictPacked(ptrs);
  ASSERT_TRUE(bf16.ok());
  double worst = 0.0, scale = 0.0;
  for (size_t i = 0; i < ptrs.size(); ++i) {
    for (int t = 0; t < kNumTargets; ++t) {
      worst = std::max(worst, std::abs((*bf16)[i][t] - (*fp32)[i][t]));
      scale = std::max(scale, std::abs((*fp32)[i][t]));
    }
  }
  RecordProperty("atom_relative_max", std::to_string(worst / scale));
  EXPECT_GT(worst, 0.0);
  EXPECT_LT(worst, kAtomTolerance * scale);
  // Back to fp32: the prepacked encoder is rebuilt, the predictions are the fp32 ones again exactly.
  model->set_precision(Precision::kFp32);
  auto again = model->PredictPacked(ptrs);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(*again, *fp32);
}

HmrModelInfo TinyHmrInfo() {
  HmrModelInfo info;
  info.architecture.input_size = 64;
  info.architecture.base_width = 16;
  info.architecture.regressor_hidden = 64;
  const Eigen::Matrix<float, 6, 1> flip =
      body::MatrixToSixD((Eigen::Matrix3f() << 1, 0, 0, 0, -1, 0, 0, 0, -1).finished());
  const Eigen::Matrix<float, 6, 1> eye = body::MatrixToSixD(Eigen::Matrix3f::Identity().eval());
  for (int j = 0; j < 24; ++j)
    for (int q = 0; q < 6; ++q) info.mean.rot6d[static_cast<size_t>(6 * j + q)] = j == 0 ? flip(q) : eye(q);
  return info;
}

TEST(Bf16Hmr, EstimatesAndFeaturesAgreeWithFp32) {
  SKIP_WITHOUT_BF16();
  ConfigureTorchThreads(1);
  auto est = HmrEstimator::Create(TinyHmrInfo(), Builtin(), 9);
  ASSERT_TRUE(est.ok()) << est.status().ToString();
  auto& impl = internal::HmrAccess::impl(**est);
  torch::manual_seed(10);
  RandomiseBatchNorms(*impl.net);
  {
    // A regressor that reacts to the features as a trained one does (the fresh decoder is near zero).
    torch::NoGradGuard no_grad;
    impl.net->decoder->weight.normal_(0.0, 0.02);
  }
  cv::Mat img(120, 160, CV_8UC3);
  cv::theRNG().state = 11;
  cv::randu(img, 0, 255);
  std::vector<estimator::EstimateRequest> reqs(3);
  for (int k = 0; k < 3; ++k) {
    reqs[static_cast<size_t>(k)].image = img;
    reqs[static_cast<size_t>(k)].box.center_px = Eigen::Vector2d(60 + 20 * k, 60);
    reqs[static_cast<size_t>(k)].box.scale = 0.5;
  }
  const auto fp32 = (*est)->EstimateBatch(reqs);
  (*est)->set_precision(Precision::kBf16);
  ASSERT_EQ((*est)->precision(), Precision::kBf16);
  const auto bf16 = (*est)->EstimateBatch(reqs);
  const int D = 8 * 16;  // ResNet-18 pooled features at base width 16
  double worst_vertex = 0.0;
  for (size_t k = 0; k < reqs.size(); ++k) {
    ASSERT_TRUE(fp32[k].valid && bf16[k].valid);
    worst_vertex =
        std::max(worst_vertex, static_cast<double>((fp32[k].vertices - bf16[k].vertices).cwiseAbs().maxCoeff()));
    ASSERT_EQ(fp32[k].features.size(), bf16[k].features.size());
    const torch::Tensor a = torch::from_blob(const_cast<float*>(fp32[k].features.data()), {D}).clone();
    const torch::Tensor b = torch::from_blob(const_cast<float*>(bf16[k].features.data()), {D}).clone();
    const double err = RelativeL2(b, a);
    RecordProperty("pooled_relative_l2_" + std::to_string(k), std::to_string(err));
    EXPECT_GT(err, 0.0);
    EXPECT_LT(err, kFeatureTolerance);
  }
  RecordProperty("vertex_max_m", std::to_string(worst_vertex));
  EXPECT_LT(worst_vertex, kVertexToleranceM);
  // fp32 again: the outputs and features of the fp32 path, exactly.
  (*est)->set_precision(Precision::kFp32);
  const auto again = (*est)->EstimateBatch(reqs);
  for (size_t k = 0; k < reqs.size(); ++k) {
    EXPECT_EQ(again[k].features, fp32[k].features);
    EXPECT_EQ((again[k].vertices - fp32[k].vertices).cwiseAbs().maxCoeff(), 0.0f);
  }
}

TEST(Bf16Hmr, TheBf16RegressorAgreesWithFp32AndFollowsTheWeights) {
  SKIP_WITHOUT_BF16();
  ConfigureTorchThreads(1);
  auto est = HmrEstimator::Create(TinyHmrInfo(), Builtin(), 12);
  ASSERT_TRUE(est.ok()) << est.status().ToString();
  internal::HmrNetImpl& net = *internal::HmrAccess::impl(**est).net;
  net.eval();
  torch::manual_seed(13);
  const torch::Tensor features = torch::randn({4, 8 * 16});
  const torch::Tensor params = net.mean_params.expand({4, net.mean_params.size(1)});
  torch::NoGradGuard no_grad;
  const torch::Tensor fp32 =
      torch::relu(net.fc2->forward(torch::relu(net.fc1->forward(torch::cat({features, params}, 1)))));
  const auto regressor = internal::Bf16Regressor::Build(net);
  const torch::Tensor bf16 = regressor->Hidden(features, params);
  ASSERT_EQ(bf16.scalar_type(), torch::kFloat32);
  const double err = RelativeL2(bf16, fp32);
  RecordProperty("hidden_relative_l2", std::to_string(err));
  EXPECT_GT(err, 0.0);
  EXPECT_LT(err, kFeatureTolerance);
  // A weight changed in place after a bf16 estimate (a training step, a restored snapshot) reaches the next one.
  (*est)->set_precision(Precision::kBf16);
  cv::Mat img(120, 160, CV_8UC3, cv::Scalar(90, 120, 150));
  std::vector<estimator::EstimateRequest> reqs(1);
  reqs[0].image = img;
  reqs[0].box.center_px = Eigen::Vector2d(80, 60);
  reqs[0].box.scale = 0.5;
  net.decoder->weight.normal_(0.0, 0.02);
  const auto before = (*est)->EstimateBatch(reqs);
  net.fc2->weight.mul_(-1.0);
  const auto after = (*est)->EstimateBatch(reqs);
  ASSERT_TRUE(before[0].valid && after[0].valid);
  EXPECT_GT((before[0].vertices - after[0].vertices).cwiseAbs().maxCoeff(), 0.0f);
}

// Training in bf16 (no inference copies, train mode) runs the regressor's hidden layers in bf16 as inference
// does, on casts of the float32 weights that stay on the tape. Against the same bf16 encoder followed by the
// float32 regressor, the outputs and the float32 gradients of fc1, fc2 and the decoder agree to the encoder's
// tolerance: the bf16 regressor adds little to what the bf16 encoder already rounds.
TEST(Bf16Hmr, TrainingRunsTheHiddenLayersInBf16AndTheirGradientsReachTheFloat32Weights) {
  SKIP_WITHOUT_BF16();
  ConfigureTorchThreads(1);
  auto est = HmrEstimator::Create(TinyHmrInfo(), Builtin(), 14);
  ASSERT_TRUE(est.ok()) << est.status().ToString();
  internal::HmrNetImpl& net = *internal::HmrAccess::impl(**est).net;
  RandomiseBatchNorms(*net.encoder);
  net.train();
  net.bf16 = true;
  torch::manual_seed(15);
  {
    torch::NoGradGuard no_grad;
    net.decoder->weight.normal_(0.0, 0.05);  // a decoder near zero would hide the later iterations
  }
  const torch::Tensor images = torch::rand({4, 3, 64, 64});
  const torch::Tensor w = torch::randn({4, net.mean_params.size(1)});
  struct Pass {
    torch::Tensor out, g1, g2, gd;
  };
  auto finish = [&](const torch::Tensor& out) {
    (out * w).sum().backward();
    Pass p{out.detach(), net.fc1->weight.grad().clone(), net.fc2->weight.grad().clone(),
           net.decoder->weight.grad().clone()};
    net.zero_grad();
    return p;
  };
  net.zero_grad();
  const Pass got = finish(net.forward(images).back());
  // The reference: the same bf16 encoder, then HMR's regressor in float32.
  const torch::Tensor mean = torch::tensor({0.485f, 0.456f, 0.406f}).reshape({1, 3, 1, 1});
  const torch::Tensor sd = torch::tensor({0.229f, 0.224f, 0.225f}).reshape({1, 3, 1, 1});
  torch::Tensor features;
  {
    internal::ScopedAutocast autocast(true);
    features = net.encoder->forward((images - mean) / sd);
  }
  features = features.to(torch::kFloat32);
  torch::Tensor params = net.mean_params.expand({4, net.mean_params.size(1)});
  for (int it = 0; it < net.arch.iterations; ++it) {
    const torch::Tensor h =
        torch::relu(net.fc2->forward(torch::relu(net.fc1->forward(torch::cat({features, params}, 1)))));
    params = params + net.decoder->forward(h);
  }
  const Pass ref = finish(params);
  net.bf16 = false;

  ASSERT_EQ(got.out.scalar_type(), torch::kFloat32);
  ASSERT_EQ(got.g1.scalar_type(), torch::kFloat32);
  ASSERT_EQ(got.g2.scalar_type(), torch::kFloat32);
  const double e_out = RelativeL2(got.out - net.mean_params, ref.out - net.mean_params);
  const double e_g1 = RelativeL2(got.g1, ref.g1), e_g2 = RelativeL2(got.g2, ref.g2);
  const double e_gd = RelativeL2(got.gd, ref.gd);
  RecordProperty("update_relative_l2", std::to_string(e_out));
  RecordProperty("fc1_grad_relative_l2", std::to_string(e_g1));
  RecordProperty("fc2_grad_relative_l2", std::to_string(e_g2));
  RecordProperty("decoder_grad_relative_l2", std::to_string(e_gd));
  EXPECT_GT(e_g1, 0.0);  // the hidden layers did run in bf16
  EXPECT_LT(e_out, kFeatureTolerance);
  EXPECT_LT(e_g1, kFeatureTolerance);
  EXPECT_LT(e_g2, kFeatureTolerance);
  EXPECT_LT(e_gd, kFeatureTolerance);
}

// The small built-in segmenter these tests use (base width 8) at `size` px, in `precision`.
base::StatusOr<SegmenterModel> TinySegmenter(int size, uint64_t seed, Precision precision) {
  SegmenterArchitecture arch;
  arch.input_size = size;
  arch.base_width = 8;
  POSEWATCH_ASSIGN_OR_RETURN(SegmenterModel model, SegmenterModel::Create(arch, seed));
  model.set_precision(precision);
  return model;
}

TEST(Bf16Segmenter, ProbabilitiesAgreeWithFp32) {
  SKIP_WITHOUT_BF16();
  ConfigureTorchThreads(1);
  auto model = TinySegmenter(64, 12, Precision::kFp32);
  ASSERT_TRUE(model.ok());
  torch::manual_seed(13);
  RandomiseBatchNorms(*SegmenterAccess::impl(*model).net);
  cv::Mat crop(64, 64, CV_8UC3);
  cv::theRNG().state = 14;
  cv::randu(crop, 0, 255);
  auto fp32 = model->PersonProbability({crop});
  ASSERT_TRUE(fp32.ok());
  model->set_precision(Precision::kBf16);
  auto bf16 = model->PersonProbability({crop});
  ASSERT_TRUE(bf16.ok());
  const double worst = cv::norm((*fp32)[0], (*bf16)[0], cv::NORM_INF);
  RecordProperty("segmenter_max", std::to_string(worst));
  EXPECT_GT(worst, 0.0);
  EXPECT_LT(worst, kSegmenterTolerance);
}

TEST(Bf16Segmenter, AutoIsBf16WhereTheCpuHasItAndFp32WhereNot) {
  auto model = TinySegmenter(32, 19, Precision::kAuto);
  ASSERT_TRUE(model.ok());
  EXPECT_EQ(model->precision(), Bf16Available() ? Precision::kBf16 : Precision::kFp32);
  ScopedEnv env("POSEWATCH_DISABLE_BF16", "1");
  model->set_precision(Precision::kAuto);
  EXPECT_EQ(model->precision(), Precision::kFp32);
  model->set_precision(Precision::kBf16);
  EXPECT_EQ(model->precision(), Precision::kFp32);
}

TEST(Bf16Segmenter, ChannelsLastActivationsGiveTheNchwLogits) {
  SKIP_WITHOUT_BF16();
  ConfigureTorchThreads(1);
  auto model = TinySegmenter(64, 17, Precision::kBf16);
  ASSERT_TRUE(model.ok());
  internal::SegNetImpl& net = *SegmenterAccess::impl(*model).net;
  torch::manual_seed(18);
  RandomiseBatchNorms(net);
  net.eval();
  const torch::Tensor x = torch::rand({2, 3, 64, 64});
  torch::NoGradGuard no_grad;
  net.bf16_channels_last = false;
  const torch::Tensor nchw = net.forward(x);
  net.bf16_channels_last = true;
  const torch::Tensor nhwc = net.forward(x);
  // The caller reads the logits as a dense [B,1,S,S] buffer, whatever layout ran inside.
  EXPECT_TRUE(nhwc.is_contiguous());
  EXPECT_EQ(nhwc.sizes(), nchw.sizes());
  const double worst = (torch::sigmoid(nhwc) - torch::sigmoid(nchw)).abs().max().item<double>();
  RecordProperty("segmenter_layout_max", std::to_string(worst));
  EXPECT_LT(worst, kSegmenterTolerance);
}

TEST(Bf16Segmenter, TrainingStepRunsAndKeepsFloat32Weights) {
  SKIP_WITHOUT_BF16();
  ConfigureTorchThreads(1);
  auto model = TinySegmenter(32, 15, Precision::kBf16);
  ASSERT_TRUE(model.ok());
  internal::SegNetImpl& net = *SegmenterAccess::impl(*model).net;
  net.train();
  torch::optim::AdamW opt(net.parameters(), torch::optim::AdamWOptions(1e-2));
  torch::manual_seed(16);
  const torch::Tensor x = torch::rand({4, 3, 32, 32});
  const torch::Tensor y = (x.narrow(1, 0, 1) > 0.5).to(torch::kFloat32);
  double first = 0.0, last = 0.0;
  for (int step = 0; step < 20; ++step) {
    opt.zero_grad();
    torch::Tensor logits = net.forward(x);
    ASSERT_EQ(logits.scalar_type(), torch::kFloat32);
    torch::Tensor loss = torch::binary_cross_entropy_with_logits(logits, y);
    loss.backward();
    opt.step();
    (step == 0 ? first : last) = loss.item<double>();
  }
  EXPECT_LT(last, first);
  for (const auto& p : net.parameters()) EXPECT_EQ(p.scalar_type(), torch::kFloat32);
}

TEST(Bf16Training, HmrResumeAfterCancelGivesTheSameWeights) {
  SKIP_WITHOUT_BF16();
  ConfigureTorchThreads(1);
  ScopedDir dir("bf16hmr");
  HmrTrainOptions o = testing::TinyHmrOptions();
  o.epochs = 3;
  o.precision = Precision::kFp32;
  auto fp32 = TrainHmr(o, {});
  ASSERT_TRUE(fp32.ok()) << fp32.status().ToString();
  o.precision = Precision::kBf16;
  auto full = TrainHmr(o, {});
  ASSERT_TRUE(full.ok()) << full.status().ToString();
  EXPECT_EQ(full->model->precision(), Precision::kBf16);
  EXPECT_NE(full->model->fingerprint(), fp32->model->fingerprint()) << "the bf16 run must compute in bf16";
  // bf16 training runs its convolutions channels-last; the model it returns is back in the default layout.
  for (const auto& p : internal::HmrAccess::impl(*full->model).net->parameters()) {
    EXPECT_TRUE(p.is_contiguous()) << "a weight of shape " << p.sizes() << " left training channels-last";
  }

  o.checkpoint_path = dir.file("est.ckpt");
  int calls = 0;
  o.progress = [&](const base::ProgressUpdate& u) {
    if (u.stage.rfind("train-estimator", 0) != 0) return true;
    return ++calls < 8;  // the middle of the second epoch (6 steps per epoch)
  };
  auto cut = TrainHmr(o, {});
  ASSERT_EQ(cut.status().code(), StatusCode::kCancelled) << cut.status().ToString();
  ASSERT_TRUE(fs::exists(o.checkpoint_path));
  o.progress = nullptr;
  o.resume = true;
  auto resumed = TrainHmr(o, {});
  ASSERT_TRUE(resumed.ok()) << resumed.status().ToString();
  ASSERT_EQ(resumed->summary.epochs.size(), 3u);
  for (size_t e = 0; e < 3; ++e) {
    EXPECT_EQ(resumed->summary.epochs[e].train_loss, full->summary.epochs[e].train_loss) << "epoch " << e + 1;
  }
  EXPECT_EQ(resumed->model->fingerprint(), full->model->fingerprint());

  // The checkpoint computes in bf16: an fp32 run does not continue it.
  o.precision = Precision::kFp32;
  auto other = TrainHmr(o, {});
  EXPECT_EQ(other.status().code(), StatusCode::kFailedPrecondition) << other.status().ToString();
}

TEST(Bf16Training, AtomResumeAfterCancelGivesTheSameWeights) {
  SKIP_WITHOUT_BF16();
  ConfigureTorchThreads(1);
  ScopedDir dir("bf16atom");
  AtomTrainOptions o;
  o.architecture.input_size = 32;
  o.architecture.base_width = 16;
  o.architecture.head_hidden = {32};
  o.epochs = 3;
  o.batch_size = 8;
  o.learning_rate = 2e-3;
  o.early_stopping_patience = 0;
  o.selection_start_fraction = 0.0;
  o.seed = 17;
  o.augmentation.probability = 0.5;
  o.image_augmentation.probability = 0.0;
  o.precision = Precision::kBf16;
  testing::ToyExampleSource train(24, 32, 2, 0), val(8, 32, 2, 1000);

  auto reference = AtomModel::Create(o.architecture, o.seed);
  ASSERT_TRUE(reference.ok());
  auto ref_summary = TrainOnExamples(train, val, o, &*reference);
  ASSERT_TRUE(ref_summary.ok()) << ref_summary.status().ToString();
  EXPECT_EQ(reference->precision(), Precision::kBf16);
  auto ref_pred = PredictExamples(*reference, val);
  ASSERT_TRUE(ref_pred.ok());

  AtomTrainOptions interrupted = o;
  interrupted.checkpoint_path = dir.file("atom.ckpt");
  int steps = 0;
  interrupted.progress = [&](const base::ProgressUpdate& u) {
    if (u.stage.find("validated") != std::string::npos) return true;
    return ++steps < 5;  // step 2 of epoch 2
  };
  auto first = AtomModel::Create(o.architecture, o.seed);
  ASSERT_TRUE(first.ok());
  ASSERT_EQ(TrainOnExamples(train, val, interrupted, &*first).status().code(), StatusCode::kCancelled);
  ASSERT_TRUE(fs::exists(interrupted.checkpoint_path));

  AtomTrainOptions resumed = o;
  resumed.checkpoint_path = interrupted.checkpoint_path;
  resumed.resume = true;
  auto second = AtomModel::Create(o.architecture, /*seed=*/999);
  ASSERT_TRUE(second.ok());
  auto summary = TrainOnExamples(train, val, resumed, &*second);
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_TRUE(summary->resumed);
  ASSERT_EQ(summary->epochs.size(), ref_summary->epochs.size());
  for (size_t e = 0; e < summary->epochs.size(); ++e) {
    EXPECT_EQ(summary->epochs[e].train_loss, ref_summary->epochs[e].train_loss) << "epoch " << e + 1;
  }
  auto pred = PredictExamples(*second, val);
  ASSERT_TRUE(pred.ok());
  EXPECT_EQ(*pred, *ref_pred);

  // The same run in fp32 ends elsewhere: the bf16 run did compute in bf16.
  AtomTrainOptions fp32 = o;
  fp32.precision = Precision::kFp32;
  auto third = AtomModel::Create(o.architecture, o.seed);
  ASSERT_TRUE(third.ok());
  ASSERT_TRUE(TrainOnExamples(train, val, fp32, &*third).ok());
  auto fp32_pred = PredictExamples(*third, val);
  ASSERT_TRUE(fp32_pred.ok());
  EXPECT_NE(*fp32_pred, *ref_pred);
}

}  // namespace
}  // namespace posewatch::learn
