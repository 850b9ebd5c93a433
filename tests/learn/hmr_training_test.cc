// Tests of posewatch-hmr's training: labels that follow the augmentation, a tiny run whose loss falls, exact
// resume, options.
#include <gtest/gtest.h>

#include <torch/torch.h>

#include <filesystem>
#include <optional>
#include <vector>
#include <unistd.h>

#include "learn/hmr/hmr_data.h"
#include "learn/nn/torch_body.h"
#include "learn/tiny_hmr_options.h"
#include "posewatch/body/body_model.h"
#include "posewatch/learn/hmr_training.h"
#include "posewatch/learn/torch_runtime.h"
#include "scoped_dir.h"

namespace posewatch::learn {
namespace {

namespace fs = std::filesystem;

using testing::ScopedDir;

const internal::HmrSampleSet& RenderedSamples() {
  static const internal::HmrSampleSet set = [] {
    auto s = internal::RenderHmrSamples(body::BodyModel::Builtin(), 12, 3, 21, 64, 1.35, 10, true, {});
    if (!s.ok()) throw std::runtime_error(s.status().ToString());
    return std::move(s).value();
  }();
  return set;
}

// u = s (X + t) of the GT mesh's H36M joints, for batch item k.
torch::Tensor ProjectGt(const internal::HmrBatch& b) {
  internal::TorchBody tb(body::BodyModel::Builtin());
  const torch::Tensor j17 = tb.RegressH36m(tb.Forward(b.rotmat, b.betas).vertices);
  return b.camera.narrow(1, 0, 1).unsqueeze(-1) * (j17.narrow(2, 0, 2) + b.camera.narrow(1, 1, 2).unsqueeze(1));
}

TEST(HmrData, RenderedLabelsAreConsistentWithTheCamera) {
  const internal::HmrSampleSet& set = RenderedSamples();
  ASSERT_EQ(set.samples.size(), 12u);
  EXPECT_EQ(set.context_px, 86);
  std::vector<int64_t> idx = {0, 4, 8};
  const internal::HmrBatch b = internal::MakeBatch(set, idx, 64, nullptr, 0, 0);
  const torch::Tensor proj = ProjectGt(b);
  const torch::Tensor gt = b.joints2d.narrow(2, 0, 2);
  const torch::Tensor conf = b.joints2d.narrow(2, 2, 1);
  // The weak-perspective fit of a perspective view: a few percent of the box.
  EXPECT_LT(((proj - gt).abs() * conf).max().item<double>(), 0.06);
}

TEST(HmrData, AugmentedLabelsFollowTheCropTransform) {
  const internal::HmrSampleSet& set = RenderedSamples();
  HmrAugmentOptions aug;
  aug.rotation_probability = 1.0;
  aug.rotation_deg = 40.0;
  aug.scale_jitter = 0.3;
  aug.translation_jitter = 0.15;
  std::vector<int64_t> idx = {0, 1, 2, 3, 4, 5};
  const internal::HmrBatch plain = internal::MakeBatch(set, idx, 64, nullptr, 0, 0);
  const internal::HmrBatch b = internal::MakeBatch(set, idx, 64, &aug, 99, 1);
  // The labels moved ...
  EXPECT_GT((b.joints2d - plain.joints2d).abs().max().item<double>(), 0.05);
  // ... and stay consistent: the augmented camera projects the augmented mesh onto the augmented 2D joints as
  // closely as the plain camera projects the plain mesh onto the plain joints (up to the scale change).
  const torch::Tensor e_plain = ((ProjectGt(plain) - plain.joints2d.narrow(2, 0, 2)).abs() *
                                 plain.joints2d.narrow(2, 2, 1)).max();
  const torch::Tensor e_aug = ((ProjectGt(b) - b.joints2d.narrow(2, 0, 2)).abs() * b.joints2d.narrow(2, 2, 1)).max();
  EXPECT_LT(e_aug.item<double>(), 1.5 * e_plain.item<double>() + 1e-3);
  // Pelvis-centred 3D joints keep their lengths (a rotation about the optical axis).
  EXPECT_NEAR(b.joints3d.norm().item<double>(), plain.joints3d.norm().item<double>(), 1e-3);
  // The same seed and epoch give the same batch; another epoch another one.
  const internal::HmrBatch again = internal::MakeBatch(set, idx, 64, &aug, 99, 1);
  EXPECT_TRUE(torch::equal(again.images, b.images));
  const internal::HmrBatch other = internal::MakeBatch(set, idx, 64, &aug, 99, 2);
  EXPECT_FALSE(torch::equal(other.images, b.images));
}

// bf16 training asks for channels-last images: the same pixels as the planar batch, already in that layout (so
// no reordering copy follows), labels untouched.
TEST(HmrData, AChannelsLastBatchHoldsThePlanarBatchsPixels) {
  const internal::HmrSampleSet& set = RenderedSamples();
  const HmrAugmentOptions aug;
  const std::vector<int64_t> idx = {0, 3, 7};
  const internal::HmrBatch planar = internal::MakeBatch(set, idx, 64, &aug, 5, 2);
  const internal::HmrBatch cl =
      internal::MakeBatch(set, idx, 64, &aug, 5, 2, torch::MemoryFormat::ChannelsLast);
  ASSERT_EQ(cl.images.sizes(), planar.images.sizes());
  EXPECT_TRUE(planar.images.is_contiguous());
  EXPECT_TRUE(cl.images.is_contiguous(torch::MemoryFormat::ChannelsLast));
  EXPECT_FALSE(cl.images.is_contiguous());
  EXPECT_TRUE(torch::equal(cl.images, planar.images));
  EXPECT_TRUE(torch::equal(cl.joints2d, planar.joints2d));
  EXPECT_TRUE(torch::equal(cl.camera, planar.camera));
  // A real image, not a blank one: the channels differ somewhere.
  EXPECT_GT((planar.images.select(1, 0).to(torch::kInt32) - planar.images.select(1, 2).to(torch::kInt32))
                .abs()
                .max()
                .item<int>(),
            0);
}

TEST(HmrData, TheImageMovesWithTheTwoDimensionalLabels) {
  // A bright dot at the first joint's crop position must end up where the augmented label says.
  internal::HmrSampleSet set;
  set.context_px = 86;
  set.context = 86.0 / 64.0;
  set.num_betas = 10;
  internal::HmrSample s = RenderedSamples().samples[0];
  s.crop.assign(86 * 86 * 3, 0);
  const double u = 0.3, v = -0.2;  // box-normalised position of the dot
  s.joints2d[0] = static_cast<float>(u);
  s.joints2d[1] = static_cast<float>(v);
  s.joints2d[2] = 1.f;
  const double px = (u / set.context + 1.0) * 86 / 2.0, py = (v / set.context + 1.0) * 86 / 2.0;
  for (int r = 0; r < 86; ++r)
    for (int c = 0; c < 86; ++c) {
      const double d2 = (c + 0.5 - px) * (c + 0.5 - px) + (r + 0.5 - py) * (r + 0.5 - py);
      const uint8_t g = static_cast<uint8_t>(std::lround(255.0 * std::exp(-d2 / (2.0 * 1.5 * 1.5))));
      for (int ch = 0; ch < 3; ++ch) s.crop[static_cast<size_t>(3 * (r * 86 + c) + ch)] = g;
    }
  set.samples.push_back(s);
  HmrAugmentOptions aug;
  aug.rotation_probability = 1.0;
  aug.rotation_deg = 40.0;
  aug.scale_jitter = 0.2;
  aug.translation_jitter = 0.1;
  aug.colour_jitter = 0.0;
  aug.blur_probability = 0.0;
  aug.downsample_probability = 0.0;
  aug.max_noise = 0.0;
  for (int epoch = 0; epoch < 4; ++epoch) {
    const internal::HmrBatch b = internal::MakeBatch(set, {0}, 64, &aug, 5, epoch);
    const float* lab = b.joints2d.data_ptr<float>();
    const double qx = (lab[0] + 1.0) * 64 / 2.0, qy = (lab[1] + 1.0) * 64 / 2.0;  // continuous pixel coordinates
    const uint8_t* img = b.images.data_ptr<uint8_t>();
    double sx = 0, sy = 0, sw = 0;
    for (int r = 0; r < 64; ++r)
      for (int c = 0; c < 64; ++c) {
        const double w = img[r * 64 + c];
        sx += w * (c + 0.5);
        sy += w * (r + 0.5);
        sw += w;
      }
    ASSERT_GT(sw, 0.0);
    EXPECT_NEAR(sx / sw, qx, 0.6) << "epoch " << epoch;
    EXPECT_NEAR(sy / sw, qy, 0.6) << "epoch " << epoch;
  }
}

HmrTrainOptions TinyOptions() { return testing::TinyHmrOptions(); }

TEST(TrainHmr, TinyRunLossFallsAndRecordsTheCurve) {
  ConfigureTorchThreads(1);
  HmrTrainOptions o = TinyOptions();
  o.augment.enabled = false;  // a fixed set of 48 crops: the network must fit it
  auto r = TrainHmr(o, {});
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_EQ(r->summary.epochs.size(), 8u);
  EXPECT_LT(r->summary.epochs.back().train_loss, 0.75 * r->summary.epochs.front().train_loss);
  EXPECT_TRUE(std::isfinite(r->summary.epochs.back().val_mpjpe_median_mm));
  EXPECT_EQ(r->summary.epochs.back().samples_seen, 8 * 48);
  EXPECT_EQ(r->summary.stop_reason, StopReason::kCompleted);
  EXPECT_NE(r->summary.FullReport().find("val MPJPE"), std::string::npos);
}

TEST(TrainHmr, ResumeAfterCancelGivesTheSameWeights) {
  ConfigureTorchThreads(1);
  ScopedDir dir("hmrtrain");
  HmrTrainOptions o = TinyOptions();
  o.epochs = 3;
  o.gradient_clip_norm = 0.5;  // below the tiny network's gradient norms: the clipping resumes exactly too
  auto full = TrainHmr(o, {});
  ASSERT_TRUE(full.ok()) << full.status().ToString();

  o.checkpoint_path = dir.file("est.ckpt");
  int calls = 0;
  o.progress = [&](const base::ProgressUpdate& u) {
    if (u.stage.rfind("train-estimator", 0) != 0) return true;
    return ++calls < 8;  // stop in the middle of the second epoch (6 steps per epoch)
  };
  auto cut = TrainHmr(o, {});
  ASSERT_FALSE(cut.ok());
  EXPECT_EQ(cut.status().code(), base::StatusCode::kCancelled);
  ASSERT_TRUE(fs::exists(o.checkpoint_path));
  o.progress = nullptr;
  o.resume = true;
  auto resumed = TrainHmr(o, {});
  ASSERT_TRUE(resumed.ok()) << resumed.status().ToString();
  ASSERT_EQ(resumed->summary.epochs.size(), 3u);
  EXPECT_EQ(resumed->summary.epochs.back().train_loss, full->summary.epochs.back().train_loss);
  for (size_t e = 0; e < 3; ++e) {  // the epoch cut in the middle included
    EXPECT_EQ(resumed->summary.epochs[e].grad_norm_median, full->summary.epochs[e].grad_norm_median) << e;
    EXPECT_EQ(resumed->summary.epochs[e].grad_norm_max, full->summary.epochs[e].grad_norm_max) << e;
    EXPECT_EQ(resumed->summary.epochs[e].clipped_fraction, full->summary.epochs[e].clipped_fraction) << e;
  }
  cv::Mat img(120, 160, CV_8UC3, cv::Scalar(90, 120, 150));
  estimator::EstimateRequest req{img, {}};
  req.box.center_px = Eigen::Vector2d(80, 60);
  req.box.scale = 0.5;
  const auto a = full->model->EstimateOne(req);
  const auto b = resumed->model->EstimateOne(req);
  ASSERT_TRUE(a.valid && b.valid);
  EXPECT_EQ((a.vertices - b.vertices).cwiseAbs().maxCoeff(), 0.0f);

  // A checkpoint of another run is refused.
  o.learning_rate = 1e-3;
  auto other = TrainHmr(o, {});
  EXPECT_EQ(other.status().code(), base::StatusCode::kFailedPrecondition);
}

TEST(TrainHmr, GradientClippingBoundsTheStepsAndTheCurveRecordsTheNorms) {
  ConfigureTorchThreads(1);
  HmrTrainOptions o = TinyOptions();
  o.epochs = 2;
  o.gradient_clip_norm = 0;
  auto unclipped = TrainHmr(o, {});
  ASSERT_TRUE(unclipped.ok()) << unclipped.status().ToString();
  for (const HmrEpochRecord& e : unclipped->summary.epochs) {
    EXPECT_GT(e.grad_norm_median, 0.0);
    EXPECT_GE(e.grad_norm_max, e.grad_norm_median);
    EXPECT_EQ(e.clipped_fraction, 0.0);  // no limit: nothing clipped
  }
  // A limit far below every step's norm clips them all, and the weights take another path.
  o.gradient_clip_norm = 1e-3 * unclipped->summary.epochs.back().grad_norm_median;
  ASSERT_GT(o.gradient_clip_norm, 0.0);
  auto clipped = TrainHmr(o, {});
  ASSERT_TRUE(clipped.ok()) << clipped.status().ToString();
  for (const HmrEpochRecord& e : clipped->summary.epochs) EXPECT_EQ(e.clipped_fraction, 1.0);
  EXPECT_NE(clipped->summary.epochs.back().train_loss, unclipped->summary.epochs.back().train_loss);
  const std::string json = clipped->summary.ToJson();
  EXPECT_NE(json.find("\"grad_norm_median\""), std::string::npos);
  EXPECT_NE(json.find("\"clipped_fraction\": 1.0"), std::string::npos);
}

// The held-out renders follow validation_seed where it is set: the run's own seed set explicitly changes nothing;
// another one leaves the training trajectory bit for bit alone and changes only the held-out curve.
TEST(TrainHmr, TheHeldOutRendersFollowTheValidationSeedAndTrainingDoesNot) {
  ConfigureTorchThreads(1);
  HmrTrainOptions o = TinyOptions();
  o.epochs = 1;
  o.samples = 32;
  // Three runs that differ only in the validation seed: unset, the run's own seed, another one.
  const std::vector<std::optional<uint64_t>> validation_seeds = {std::nullopt, o.seed, o.seed + 100};
  std::vector<HmrTrainSummary> runs;
  for (const std::optional<uint64_t>& v : validation_seeds) {
    o.validation_seed = v;
    auto r = TrainHmr(o, {});
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    runs.push_back(r->summary);
  }
  const HmrEpochRecord &a = runs[0].epochs.back(), &b = runs[1].epochs.back(), &c = runs[2].epochs.back();
  EXPECT_EQ(b.train_loss, a.train_loss);
  EXPECT_EQ(b.val_mpjpe_median_mm, a.val_mpjpe_median_mm);
  EXPECT_EQ(b.val_mpjpe_mean_mm, a.val_mpjpe_mean_mm);
  EXPECT_EQ(c.train_loss, a.train_loss);  // training is untouched
  EXPECT_EQ(c.grad_norm_median, a.grad_norm_median);
  EXPECT_NE(c.val_mpjpe_mean_mm, a.val_mpjpe_mean_mm);  // other renders held out
  // Recorded in the options, and only when set.
  EXPECT_NE(runs[2].ToJson().find("\"validation_seed\": 103"), std::string::npos);
  EXPECT_EQ(runs[0].ToJson().find("validation_seed"), std::string::npos);
}

TEST(HmrTrainOptions, DefaultsAreValidAndEachConstraintIsChecked) {
  EXPECT_TRUE(HmrTrainOptions{}.Validate().ok());
  EXPECT_TRUE(HmrLossWeights{}.Validate().ok());
  EXPECT_TRUE(HmrAugmentOptions{}.Validate().ok());
  auto bad = [](auto mutate) {
    HmrTrainOptions o;
    mutate(o);
    return o.Validate().code();
  };
  EXPECT_EQ(bad([](HmrTrainOptions& o) { o.samples = 10; }), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](HmrTrainOptions& o) { o.epochs = 0; }), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](HmrTrainOptions& o) { o.batch_size = 1; }), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](HmrTrainOptions& o) { o.learning_rate = 0; }), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](HmrTrainOptions& o) { o.context = 0.9; }), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](HmrTrainOptions& o) { o.time_budget_s = -1; }), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](HmrTrainOptions& o) { o.gradient_clip_norm = -1; }), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](HmrTrainOptions& o) { o.resume = true; }), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](HmrTrainOptions& o) { o.loss = {0, 0, 0, 0, 0, 0}; }), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](HmrTrainOptions& o) { o.augment.rotation_probability = 2; }), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](HmrTrainOptions& o) { o.augment.min_downsample = 0; }), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](HmrTrainOptions& o) { o.architecture.input_size = 33; }), base::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace posewatch::learn
