// Tests of the ATOM training loop on synthetic examples (learn/atom_train_loop.h, atom_train_options.h, atom_image_augment.h).
#include "posewatch/learn/atom_image_augment.h"
#include "posewatch/learn/atom_train_loop.h"
#include "posewatch/learn/atom_train_options.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "learn/toy_examples.h"
#include "posewatch/base/file.h"

namespace posewatch::learn {
namespace {

namespace fs = std::filesystem;
using base::StatusCode;
using testing::ToyExampleSource;

std::string TempPath(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("posewatch_trainer_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return (dir / name).string();
}

// A small, fast configuration: a narrow ResNet-18 (base width 16) at 32 px, batch 8.
AtomTrainOptions SmallOptions() {
  AtomTrainOptions o;
  o.architecture.input_size = 32;
  o.architecture.base_width = 16;
  o.architecture.head_hidden = {32};
  o.epochs = 3;
  o.batch_size = 8;
  o.learning_rate = 2e-3;
  o.early_stopping_patience = 0;
  o.selection_start_fraction = 0.0;  // every epoch is a candidate (tests below set it where it matters)
  o.seed = 17;
  o.augmentation.probability = 0.5;
  o.image_augmentation.probability = 0.0;  // the toy's labels depend on the grey level
  return o;
}

double MseOnSource(const AtomModel& model, const AtomExampleSource& source) {
  auto pred = PredictExamples(model, source, 16);
  EXPECT_TRUE(pred.ok());
  double sq = 0.0;
  int n = 0;
  base::Rng rng(0);
  for (int64_t i = 0; i < source.size(); ++i) {
    AtomExample ex;
    EXPECT_TRUE(source.Get(i, false, rng, &ex).ok());
    for (int t = 0; t < kNumTargets; ++t) {
      if (!std::isfinite(ex.targets[t])) continue;
      const double d = ((*pred)[i][t] - ex.targets[t]) / model.info().target_stats.stddev[t];
      sq += d * d;
      ++n;
    }
  }
  return sq / n;
}


TEST(AtomTrainOptions, DefaultsAreValid) { EXPECT_TRUE(AtomTrainOptions{}.Validate().ok()); }

TEST(AtomTrainOptions, EachRangeIsChecked) {
  auto code = [](auto mutate) {
    AtomTrainOptions o;
    mutate(o);
    return o.Validate().code();
  };
  EXPECT_EQ(code([](AtomTrainOptions& o) { o.epochs = 0; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](AtomTrainOptions& o) { o.batch_size = 1; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](AtomTrainOptions& o) { o.learning_rate = 0.0; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](AtomTrainOptions& o) { o.weight_decay = -1e-3; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](AtomTrainOptions& o) { o.final_lr_fraction = 1.5; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](AtomTrainOptions& o) { o.early_stopping_patience = -1; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](AtomTrainOptions& o) { o.max_train_seconds = -1.0; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](AtomTrainOptions& o) { o.selection_start_fraction = 1.5; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](AtomTrainOptions& o) { o.selection_start_fraction = -0.1; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](AtomTrainOptions& o) { o.prepare_threads = -1; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](AtomTrainOptions& o) { o.eval_batch_size = 0; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](AtomTrainOptions& o) { o.resume = true; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](AtomTrainOptions& o) { o.augmentation.probability = 1.1; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](AtomTrainOptions& o) { o.augmentation.pose_sigma_rad = -0.1; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](AtomTrainOptions& o) { o.augmentation.betas_sigma = 4.0; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](AtomTrainOptions& o) { o.augmentation.camera_scale_sigma = -0.1; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](AtomTrainOptions& o) { o.augmentation.camera_translation_sigma = 2.0; }),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](AtomTrainOptions& o) { o.augmentation.turn_probability = 1.5; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](AtomTrainOptions& o) { o.augmentation.turn_jitter_rad = 2.0; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](AtomTrainOptions& o) { o.image_augmentation.probability = -0.5; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](AtomTrainOptions& o) { o.image_augmentation.min_scale = 0.0; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](AtomTrainOptions& o) { o.image_augmentation.contrast = 1.0; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](AtomTrainOptions& o) { o.image_augmentation.noise_max = 100.0; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](AtomTrainOptions& o) { o.architecture.input_size = 33; }), StatusCode::kInvalidArgument);
  // An ablation name without its effect is inconsistent.
  EXPECT_EQ(code([](AtomTrainOptions& o) { o.ablation = Ablation::kNoMask; }), StatusCode::kInvalidArgument);
}

TEST(ApplyAblation, SetsThePapersSwitches) {
  AtomTrainOptions o;
  ApplyAblation(Ablation::kNoAug, &o);
  EXPECT_EQ(o.augmentation.probability, 0.0);
  EXPECT_TRUE(o.Validate().ok());
  AtomTrainOptions m;
  ApplyAblation(Ablation::kNoMask, &m);
  EXPECT_FALSE(m.architecture.use_mask);
  EXPECT_TRUE(m.Validate().ok());
  AtomTrainOptions j;
  ApplyAblation(Ablation::kNoJoint, &j);
  EXPECT_FALSE(j.architecture.use_joints);
  EXPECT_TRUE(j.Validate().ok());
  EXPECT_EQ(*AblationFromString("noaug"), Ablation::kNoAug);
  EXPECT_EQ(ToString(Ablation::kNoJoint), "noJoint");
  EXPECT_EQ(AblationFromString("dropout").status().code(), StatusCode::kInvalidArgument);
}

PackedInput Ramp(int s) {
  PackedInput p;
  p.size = s;
  p.channels = 2;
  p.pixels.resize(2u * s * s);
  for (int k = 0; k < s * s; ++k) {
    p.pixels[k] = static_cast<uint8_t>(40 + (k % s) * 4);
    p.pixels[s * s + k] = 255;
  }
  return p;
}

TEST(AugmentImage, IdentitySettingsLeaveTheCropUnchanged) {
  ImageAugmentOptions o;
  o.min_scale = 1.0;
  o.contrast = 0.0;
  o.brightness = 0.0;
  o.noise_max = 0.0;
  PackedInput p = Ramp(32);
  const PackedInput before = p;
  base::Rng rng(1);
  AugmentImage(o, rng, &p);
  EXPECT_EQ(p.pixels, before.pixels);
}

TEST(AugmentImage, BrightnessShiftsTheGreyChannelOnlyAndIsDeterministic) {
  ImageAugmentOptions o;
  o.min_scale = 1.0;
  o.contrast = 0.0;
  o.noise_max = 0.0;
  o.brightness = 0.1;
  PackedInput a = Ramp(32), b = Ramp(32);
  base::Rng ra(7), rb(7);
  AugmentImage(o, ra, &a);
  AugmentImage(o, rb, &b);
  EXPECT_EQ(a.pixels, b.pixels);
  const PackedInput before = Ramp(32);
  // A constant offset: every grey pixel moved by the same amount (the ramp stays inside [0, 255]).
  const int d = int(a.pixels[0]) - int(before.pixels[0]);
  EXPECT_NE(d, 0);
  for (int k = 0; k < 32 * 32; ++k) EXPECT_EQ(int(a.pixels[k]) - int(before.pixels[k]), d) << k;
  for (int k = 32 * 32; k < 2 * 32 * 32; ++k) EXPECT_EQ(a.pixels[k], 255) << "the silhouette is untouched";
}

TEST(ExampleRng, StreamsDependOnSeedEpochAndIndexOnly) {
  EXPECT_EQ(ExampleRng(1, 2, 3).NextU64(), ExampleRng(1, 2, 3).NextU64());
  EXPECT_NE(ExampleRng(1, 2, 3).NextU64(), ExampleRng(1, 2, 4).NextU64());
  EXPECT_NE(ExampleRng(1, 2, 3).NextU64(), ExampleRng(1, 3, 3).NextU64());
  EXPECT_NE(ExampleRng(1, 2, 3).NextU64(), ExampleRng(2, 2, 3).NextU64());
}

TEST(TrainOnExamples, ShortRunLowersTrainingLoss) {
  AtomTrainOptions o = SmallOptions();
  o.epochs = 4;
  ToyExampleSource train(48, 32, 2, 0), val(16, 32, 2, 1000);
  auto model = AtomModel::Create(o.architecture, o.seed);
  ASSERT_TRUE(model.ok());
  // Target statistics are set by training; measure the untrained error with the same statistics afterwards.
  auto untrained = model->Clone();
  ASSERT_TRUE(untrained.ok());
  auto summary = TrainOnExamples(train, val, o, &*model);
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  ASSERT_EQ(summary->epochs.size(), 4u);
  untrained->mutable_info().target_stats = model->info().target_stats;
  const double before = MseOnSource(*untrained, train);
  const double after = MseOnSource(*model, train);
  EXPECT_LT(after, 0.8 * before) << "before " << before << " after " << after;
  EXPECT_LT(summary->epochs.back().train_loss, summary->epochs.front().train_loss);
  EXPECT_EQ(summary->stop_reason, StopReason::kCompleted);
  EXPECT_GE(summary->best_epoch, 1);
  EXPECT_TRUE(summary->epochs[summary->best_epoch - 1].best);
  // The stored statistics are those of the unaugmented training targets: IoU = level/255 with levels in [20, 235].
  EXPECT_GT(model->info().target_stats.mean[0], 0.2);
  EXPECT_LT(model->info().target_stats.mean[0], 0.8);
  EXPECT_FALSE(model->info().training_summary_json.empty());
  EXPECT_FALSE(model->info().training_options_json.empty());
}

TEST(TrainOnExamples, SameSeedGivesIdenticalWeightsWhateverThePrepareThreads) {
  AtomTrainOptions o = SmallOptions();
  o.epochs = 2;
  o.image_augmentation.probability = 0.5;  // both augmentations draw from per-example streams
  ToyExampleSource train(24, 32, 2, 0), val(8, 32, 2, 1000);
  std::vector<std::vector<TargetVector>> results;
  for (int threads : {0, 1, 3}) {  // 0: just before each step, with every thread; else during the previous one
    o.prepare_threads = threads;
    auto model = AtomModel::Create(o.architecture, o.seed);
    ASSERT_TRUE(model.ok());
    ASSERT_TRUE(TrainOnExamples(train, val, o, &*model).ok());
    auto pred = PredictExamples(*model, val);
    ASSERT_TRUE(pred.ok());
    results.push_back(*pred);
  }
  EXPECT_EQ(results[0], results[1]);
  EXPECT_EQ(results[0], results[2]);
}

TEST(TrainOnExamples, AugmentsAboutTheRequestedFraction) {
  AtomTrainOptions o = SmallOptions();
  o.epochs = 2;
  o.augmentation.probability = 0.6;
  ToyExampleSource train(80, 32, 2, 0), val(8, 32, 2, 1000);
  auto model = AtomModel::Create(o.architecture, o.seed);
  ASSERT_TRUE(model.ok());
  auto summary = TrainOnExamples(train, val, o, &*model);
  ASSERT_TRUE(summary.ok());
  for (const AtomEpochRecord& r : summary->epochs) {
    EXPECT_GT(r.augmented_fraction, 0.4);
    EXPECT_LT(r.augmented_fraction, 0.8);
  }
  EXPECT_EQ(train.augment_calls(), static_cast<int64_t>(std::lround(
                                       (summary->epochs[0].augmented_fraction + summary->epochs[1].augmented_fraction) *
                                       80)));
}

TEST(TrainOnExamples, NoAugNeverAsksForAugmentation) {
  AtomTrainOptions o = SmallOptions();
  o.epochs = 1;
  ApplyAblation(Ablation::kNoAug, &o);
  ToyExampleSource train(24, 32, 2, 0), val(8, 32, 2, 1000);
  auto model = AtomModel::Create(o.architecture, o.seed);
  ASSERT_TRUE(model.ok());
  auto summary = TrainOnExamples(train, val, o, &*model);
  ASSERT_TRUE(summary.ok());
  EXPECT_EQ(train.augment_calls(), 0);
  EXPECT_EQ(summary->epochs[0].augmented_fraction, 0.0);
}

TEST(TrainOnExamples, MissingTargetIsLeftOutAndGetsUnitStats) {
  AtomTrainOptions o = SmallOptions();
  o.epochs = 1;
  ToyExampleSource train(24, 32, 2, 0, /*with_shape=*/false), val(8, 32, 2, 1000, false);
  auto model = AtomModel::Create(o.architecture, o.seed);
  ASSERT_TRUE(model.ok());
  auto summary = TrainOnExamples(train, val, o, &*model);
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_TRUE(std::isfinite(summary->epochs[0].train_loss));
  EXPECT_EQ(model->info().target_stats.mean[3], 0.0);
  EXPECT_EQ(model->info().target_stats.stddev[3], 1.0);
  EXPECT_TRUE(std::isnan(summary->epochs[0].validation_pearson[3]));
  EXPECT_TRUE(std::isfinite(summary->epochs[0].validation_pearson[1]));
}

TEST(TrainOnExamples, ArchitectureMismatchIsInvalidArgument) {
  AtomTrainOptions o = SmallOptions();
  ToyExampleSource train(24, 32, 2, 0), val(8, 32, 2, 1000);
  AtomArchitecture other = o.architecture;
  other.input_size = 64;
  auto model = AtomModel::Create(other, 1);
  ASSERT_TRUE(model.ok());
  EXPECT_EQ(TrainOnExamples(train, val, o, &*model).status().code(), StatusCode::kInvalidArgument);
}

TEST(TrainOnExamples, WrongExampleSizeIsInvalidArgument) {
  AtomTrainOptions o = SmallOptions();
  o.epochs = 1;
  ToyExampleSource train(24, 64, 2, 0), val(8, 64, 2, 1000);  // 64 px examples for a 32 px model
  auto model = AtomModel::Create(o.architecture, 1);
  ASSERT_TRUE(model.ok());
  EXPECT_EQ(TrainOnExamples(train, val, o, &*model).status().code(), StatusCode::kInvalidArgument);
}

TEST(TrainOnExamples, TimeBudgetStopsAfterTheFirstEpoch) {
  AtomTrainOptions o = SmallOptions();
  o.max_train_seconds = 1e-9;
  ToyExampleSource train(16, 32, 2, 0), val(8, 32, 2, 1000);
  auto model = AtomModel::Create(o.architecture, 1);
  ASSERT_TRUE(model.ok());
  auto summary = TrainOnExamples(train, val, o, &*model);
  ASSERT_TRUE(summary.ok());
  EXPECT_EQ(summary->epochs.size(), 1u);
  EXPECT_EQ(summary->stop_reason, StopReason::kTimeBudget);
}

// A validation source whose targets are all missing: the validation score is constant (it never improves).
class NoTargets : public ToyExampleSource {
 public:
  using ToyExampleSource::ToyExampleSource;
  base::Status Get(int64_t i, bool augment, base::Rng& rng, AtomExample* out) const override {
    POSEWATCH_RETURN_IF_ERROR(ToyExampleSource::Get(i, augment, rng, out));
    out->targets = NaNTargets();
    return base::Status::Ok();
  }
};

// Ten epochs with patience 2 against NoTargets validation, selection from `selection_start` of the schedule.
base::StatusOr<AtomTrainSummary> TrainAgainstAConstantValidationScore(double selection_start) {
  AtomTrainOptions o = SmallOptions();
  o.epochs = 10;
  o.early_stopping_patience = 2;
  o.selection_start_fraction = selection_start;
  ToyExampleSource train(16, 32, 2, 0);
  NoTargets val(8, 32, 2, 1000);
  auto model = AtomModel::Create(o.architecture, 1);
  if (!model.ok()) return model.status();
  return TrainOnExamples(train, val, o, &*model);
}

TEST(TrainOnExamples, EarlyStoppingWhenTheValidationScoreNeverImproves) {
  // The score is constant, so it improves only in epoch 1; patience 2 stops the run after epoch 3.
  auto summary = TrainAgainstAConstantValidationScore(0.0);
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_EQ(summary->stop_reason, StopReason::kEarlyStopping);
  EXPECT_EQ(summary->epochs.size(), 3u);
  EXPECT_EQ(summary->best_epoch, 1);
}

TEST(TrainOnExamples, EpochsBeforeTheSelectionStartAreNeitherSelectedNorCountedForEarlyStopping) {
  // With selection from half of 10 epochs, epoch 5 is the first candidate (so it is the best), and patience 2
  // stops the run after epoch 7.
  auto summary = TrainAgainstAConstantValidationScore(0.5);
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_EQ(summary->stop_reason, StopReason::kEarlyStopping);
  EXPECT_EQ(summary->epochs.size(), 7u);
  EXPECT_EQ(summary->best_epoch, 5);
  for (int e = 0; e < 4; ++e) EXPECT_FALSE(summary->epochs[static_cast<size_t>(e)].best) << e + 1;
}

class TrainResume : public ::testing::TestWithParam<int> {};

// Cancels after `cancel_after` training steps (the run has 3 epochs of 3 steps), resumes, and compares with an
// uninterrupted run: the weights must be bit-identical.
TEST_P(TrainResume, ResumedRunEndsWhereTheUninterruptedRunEnds) {
  const int cancel_after = GetParam();
  AtomTrainOptions o = SmallOptions();
  o.epochs = 3;
  ToyExampleSource train(24, 32, 2, 0), val(8, 32, 2, 1000);

  auto reference = AtomModel::Create(o.architecture, o.seed);
  ASSERT_TRUE(reference.ok());
  auto ref_summary = TrainOnExamples(train, val, o, &*reference);
  ASSERT_TRUE(ref_summary.ok());
  auto ref_pred = PredictExamples(*reference, val);
  ASSERT_TRUE(ref_pred.ok());

  AtomTrainOptions interrupted = o;
  interrupted.checkpoint_path = TempPath("resume_" + std::to_string(cancel_after) + ".ckpt");
  fs::remove(interrupted.checkpoint_path);
  int steps = 0;
  interrupted.progress = [&](const base::ProgressUpdate& u) {
    if (u.stage.find("validated") != std::string::npos) return true;
    return ++steps < cancel_after;
  };
  auto first = AtomModel::Create(o.architecture, o.seed);
  ASSERT_TRUE(first.ok());
  auto cancelled = TrainOnExamples(train, val, interrupted, &*first);
  ASSERT_EQ(cancelled.status().code(), StatusCode::kCancelled) << cancelled.status().ToString();
  ASSERT_TRUE(fs::exists(interrupted.checkpoint_path));

  AtomTrainOptions resumed = o;
  resumed.checkpoint_path = interrupted.checkpoint_path;
  resumed.resume = true;
  auto second = AtomModel::Create(o.architecture, /*seed=*/999);  // different init: the checkpoint must win
  ASSERT_TRUE(second.ok());
  auto summary = TrainOnExamples(train, val, resumed, &*second);
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_TRUE(summary->resumed);
  ASSERT_EQ(summary->epochs.size(), ref_summary->epochs.size());
  for (size_t e = 0; e < summary->epochs.size(); ++e) {
    EXPECT_EQ(summary->epochs[e].train_loss, ref_summary->epochs[e].train_loss) << "epoch " << e + 1;
    EXPECT_EQ(summary->epochs[e].validation_score, ref_summary->epochs[e].validation_score) << "epoch " << e + 1;
  }
  auto pred = PredictExamples(*second, val);
  ASSERT_TRUE(pred.ok());
  EXPECT_EQ(*pred, *ref_pred);
  EXPECT_FALSE(fs::exists(resumed.checkpoint_path)) << "a finished run removes its checkpoint";
}

// Mid-epoch (step 2 of epoch 2) and right at an epoch's end (step 3).
INSTANTIATE_TEST_SUITE_P(CancelPoints, TrainResume, ::testing::Values(5, 3));

TEST(TrainOnExamples, ResumeWithDifferentOptionsIsFailedPrecondition) {
  AtomTrainOptions o = SmallOptions();
  o.epochs = 2;
  o.checkpoint_path = TempPath("mismatch.ckpt");
  fs::remove(o.checkpoint_path);
  int steps = 0;
  o.progress = [&](const base::ProgressUpdate&) { return ++steps < 2; };
  ToyExampleSource train(24, 32, 2, 0), val(8, 32, 2, 1000);
  auto model = AtomModel::Create(o.architecture, o.seed);
  ASSERT_TRUE(model.ok());
  ASSERT_EQ(TrainOnExamples(train, val, o, &*model).status().code(), StatusCode::kCancelled);
  AtomTrainOptions other = o;
  other.progress = nullptr;
  other.resume = true;
  other.learning_rate = 5e-3;
  auto status = TrainOnExamples(train, val, other, &*model).status();
  EXPECT_EQ(status.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(status.message().find("learning_rate"), std::string::npos) << status.message();
}

TEST(TrainOnExamples, ResumeFromGarbageCheckpointIsDataLoss) {
  AtomTrainOptions o = SmallOptions();
  o.checkpoint_path = TempPath("garbage.ckpt");
  ASSERT_TRUE(base::WriteFileAtomically(o.checkpoint_path, "garbage").ok());
  o.resume = true;
  ToyExampleSource train(24, 32, 2, 0), val(8, 32, 2, 1000);
  auto model = AtomModel::Create(o.architecture, o.seed);
  ASSERT_TRUE(model.ok());
  EXPECT_EQ(TrainOnExamples(train, val, o, &*model).status().code(), StatusCode::kDataLoss);
}

TEST(AtomTrainSummary, JsonRoundTripsAndReportsListEveryEpoch) {
  AtomTrainSummary s;
  AtomEpochRecord r;
  r.epoch = 1;
  r.train_loss = 0.5;
  r.validation_pearson = {0.1, 0.2, std::nan(""), 0.4};
  r.best = true;
  s.epochs = {r, r};
  s.epochs[1].epoch = 2;
  s.epochs[1].best = false;
  s.best_epoch = 1;
  s.best_validation_score = 0.3;
  s.stop_reason = StopReason::kCompleted;
  auto back = AtomTrainSummary::FromJson(s.ToJson());
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->ToJson(), s.ToJson());
  EXPECT_TRUE(std::isnan(back->epochs[0].validation_pearson[2]));
  const std::string report = s.FullReport();
  EXPECT_NE(report.find("    1  "), std::string::npos) << report;
  EXPECT_NE(report.find("    2  "), std::string::npos) << report;
  EXPECT_NE(report.find("best epoch 1"), std::string::npos) << report;
}

// A corrupt summary (a model file's or a hand-edited one) with a number beyond the integer's range: kDataLoss,
// not the undefined float-to-int cast of nlohmann's get<int>().
TEST(AtomTrainSummary, IntegerFieldOutOfRangeIsDataLossNotUndefinedBehaviour) {
  AtomTrainSummary s;
  s.best_epoch = 1;
  std::string text = s.ToJson();
  const std::string key = "\"best_epoch\":1";
  const size_t at = text.find(key);
  ASSERT_NE(at, std::string::npos) << text;
  text.replace(at, key.size(), "\"best_epoch\":1e300");
  auto back = AtomTrainSummary::FromJson(text);
  ASSERT_FALSE(back.ok());
  EXPECT_EQ(back.status().code(), base::StatusCode::kDataLoss) << back.status().message();
  EXPECT_NE(back.status().message().find("1e+300"), std::string::npos) << back.status().message();
}

}  // namespace
}  // namespace posewatch::learn
