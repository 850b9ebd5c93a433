// GenerateSplit with an image estimator (SynthOptions::image_estimator): who writes predictions.npz, what it
// reads, NaN rows, post-hoc classes in the split, in synth --stats and on the contact sheet.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <filesystem>

#include "body/tiny_model.h"
#include "data/fake_estimator.h"
#include "posewatch/base/file.h"
#include "posewatch/io/npy.h"
#include "posewatch/synth/generate.h"
#include "posewatch/synth/statistics.h"
#include "synth_test_util.h"

namespace posewatch::synth {
namespace {
namespace fs = std::filesystem;
using data::testing::FakeImageEstimator;
using testing::FreshTempDir;

SynthOptions Small(uint64_t seed = 21) {
  SynthOptions o = testing::SmallSplit(Domain::kStudio, 2, 3, seed);
  o.image_width = 160;
  o.image_height = 120;
  return o;
}

nlohmann::json Meta(const std::string& dir) {
  return nlohmann::json::parse(base::ReadFileToString(dir + "/meta.json").value());
}

// Fails the second request of every batch (= the second frame of every sequence).
class SecondFrameFails : public FakeImageEstimator {
 public:
  std::vector<estimator::Estimate> EstimateBatch(const std::vector<estimator::EstimateRequest>& r) const override {
    std::vector<estimator::Estimate> out = FakeImageEstimator::EstimateBatch(r);
    if (out.size() > 1) {
      out[1] = estimator::Estimate{};
      out[1].reason = "failed on purpose";
    }
    return out;
  }
};

TEST(LearnedSplit, TheEstimatorPredictsFromTheWrittenImageAndBoxAndIsNamedInMeta) {
  FakeImageEstimator fake(/*max_batch=*/32);
  SynthOptions o = Small();
  o.image_estimator = &fake;
  const std::string dir = FreshTempDir("learned");
  auto summary = GenerateSplit(o, dir);
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_EQ(summary->estimator, "fake-estimator");
  EXPECT_TRUE(summary->posthoc_failures);
  EXPECT_NE(summary->FullReport().find("post-hoc"), std::string::npos);
  EXPECT_EQ(fake.batch_sizes(), (std::vector<int>{3, 3})) << "one batch per sequence";

  const nlohmann::json meta = Meta(dir);
  EXPECT_EQ(meta["estimator"], "fake-estimator");
  EXPECT_EQ(meta["failure_labels"], "post-hoc");
  EXPECT_TRUE(meta["estimator_options"].is_null());
  EXPECT_EQ(meta["failure_class_options"]["turned_min_yaw_deg"], 120.0);

  auto ds = io::NpzReader::Open(dir + "/dataset.npz").value();
  auto pr = io::NpzReader::Open(dir + "/predictions.npz").value();
  const int64_t n = 6, V = body::BodyModel::Builtin().num_vertices();
  const auto imgname = ds.GetStrings("imgname", {n}).value();
  const auto center = ds.GetFloat64("center", {n, 2}).value();
  const auto scale = ds.GetFloat64("scale", {n}).value();
  const auto verts = pr.GetFloat32("pred_vertices", {n, V, 3}).value();
  const auto cams = pr.GetFloat32("pred_camera", {n, 3}).value();
  const auto betas = pr.GetFloat32("pred_betas", {n, 10}).value();
  for (int64_t i = 0; i < n; ++i) {
    estimator::EstimateRequest req;
    req.image = cv::imread(dir + "/" + imgname[static_cast<size_t>(i)], cv::IMREAD_COLOR);
    req.box.center_px = {center.data[static_cast<size_t>(2 * i)], center.data[static_cast<size_t>(2 * i + 1)]};
    req.box.scale = scale.data[static_cast<size_t>(i)];
    const estimator::Estimate e = fake.EstimateOne(req);
    ASSERT_TRUE(e.valid);
    EXPECT_EQ(0, std::memcmp(e.vertices.data(), verts.data.data() + i * V * 3, sizeof(float) * V * 3)) << "row " << i;
    EXPECT_EQ(static_cast<float>(e.camera.s), cams.data[static_cast<size_t>(3 * i)]) << "row " << i;
    EXPECT_EQ(e.betas[0], betas.data[static_cast<size_t>(10 * i)]) << "row " << i;
  }
  const auto failure = ds.GetStrings("failure_mode", {n}).value();
  int64_t counted = 0;
  for (const std::string& f : failure) EXPECT_TRUE(FailureClassFromString(f).ok()) << f;
  for (const auto& [name, c] : summary->failure_counts) {
    EXPECT_TRUE(FailureClassFromString(name).ok()) << name;
    counted += c;
  }
  EXPECT_EQ(counted, n);
}

TEST(LearnedSplit, ScenesAreThoseOfTheSimSplitOfTheSameSeed) {
  const std::string sim_dir = FreshTempDir("sim_same_seed");
  ASSERT_TRUE(GenerateSplit(Small(5), sim_dir).ok());
  FakeImageEstimator fake;
  SynthOptions o = Small(5);
  o.image_estimator = &fake;
  const std::string dir = FreshTempDir("learned_same_seed");
  ASSERT_TRUE(GenerateSplit(o, dir).ok());
  for (const char* f : {"images/s00000_f000.png", "images/s00001_f002.png", "masks/s00001_f001.png"}) {
    EXPECT_EQ(base::ReadFileToString(sim_dir + "/" + f).value(), base::ReadFileToString(dir + "/" + f).value()) << f;
  }
  EXPECT_NE(base::ReadFileToString(sim_dir + "/predictions.npz").value(),
            base::ReadFileToString(dir + "/predictions.npz").value());
}

TEST(LearnedSplit, SameBytesWhateverTheThreadCount) {
  FakeImageEstimator fake;
  SynthOptions o = Small(8);
  o.image_estimator = &fake;
  o.threads = 1;
  const std::string a = FreshTempDir("threads1"), b = FreshTempDir("threads2");
  ASSERT_TRUE(GenerateSplit(o, a).ok());
  o.threads = 2;
  ASSERT_TRUE(GenerateSplit(o, b).ok());
  for (const char* f : {"predictions.npz", "dataset.npz", "meta.json"}) {
    EXPECT_EQ(base::ReadFileToString(a + "/" + f).value(), base::ReadFileToString(b + "/" + f).value()) << f;
  }
}

TEST(LearnedSplit, OutputsTheEstimatorCouldNotProduceAreNaNRowsClassifiedNone) {
  SecondFrameFails fake;
  SynthOptions o = Small(3);
  o.image_estimator = &fake;
  const std::string dir = FreshTempDir("nan_rows");
  auto summary = GenerateSplit(o, dir);
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_EQ(summary->invalid_estimates, 2);
  EXPECT_EQ(Meta(dir)["invalid_estimates"], 2);
  auto pr = io::NpzReader::Open(dir + "/predictions.npz").value();
  const auto cams = pr.GetFloat32("pred_camera", {6, 3}).value();
  const auto rot = pr.GetFloat32("pred_rotmat", {6, 24, 3, 3}).value();
  for (int64_t i = 0; i < 6; ++i) {
    const bool failed = i % 3 == 1;
    EXPECT_EQ(std::isnan(cams.data[static_cast<size_t>(3 * i)]), failed) << "row " << i;
    EXPECT_EQ(std::isnan(rot.data[static_cast<size_t>(216 * i + 100)]), failed) << "row " << i;
  }
  auto ds = io::NpzReader::Open(dir + "/dataset.npz").value();
  const auto failure = ds.GetStrings("failure_mode", {6}).value();
  EXPECT_EQ(failure[1], "none");
  EXPECT_EQ(failure[4], "none");
}

class TinyModelEstimator : public FakeImageEstimator {
 public:
  TinyModelEstimator() : model_(body::testing::TinyModel()) {}
  const body::BodyModel& body_model() const override { return model_; }

 private:
  body::BodyModel model_;
};

TEST(LearnedSplit, EstimatorOfAnotherBodyModelIsInvalidArgumentAndTouchesNothing) {
  TinyModelEstimator tiny;
  SynthOptions o = Small();
  o.image_estimator = &tiny;
  const std::string dir = FreshTempDir("wrong_model");
  auto s = GenerateSplit(o, dir);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(s.status().message().find("--body-model"), std::string::npos);
  EXPECT_TRUE(fs::is_empty(dir));
  o.image_estimator = nullptr;
  o.failure_classes.swap_min_gain = 0.5;
  EXPECT_EQ(GenerateSplit(o, dir).status().code(), base::StatusCode::kInvalidArgument);
}

TEST(LearnedSplit, StatisticsUseTheSameClassificationAsTheSplit) {
  FakeImageEstimator fake;
  SynthOptions o = Small(13);
  o.image_estimator = &fake;
  const std::string dir = FreshTempDir("stats_learned");
  ASSERT_TRUE(GenerateSplit(o, dir).ok());
  auto st = ComputeSplitStatistics(dir);
  ASSERT_TRUE(st.ok()) << st.status().ToString();
  EXPECT_EQ(st->estimator, "fake-estimator");
  EXPECT_TRUE(st->posthoc());
  auto ds = io::NpzReader::Open(dir + "/dataset.npz").value();
  EXPECT_EQ(st->failure_class, ds.GetStrings("failure_mode", {6}).value());
  EXPECT_EQ(st->failure, st->failure_class);
  const std::string table = StatisticsTableMarkdown({*st});
  EXPECT_NE(table.find("left_right_swap"), std::string::npos) << table;
  EXPECT_NE(table.find("(fake-estimator)"), std::string::npos) << table;
  EXPECT_EQ(table.find("flip_yaw"), std::string::npos) << "no sim split listed";

  const std::string sim_dir = FreshTempDir("stats_sim");
  ASSERT_TRUE(GenerateSplit(Small(13), sim_dir).ok());
  auto sim = ComputeSplitStatistics(sim_dir);
  ASSERT_TRUE(sim.ok());
  EXPECT_FALSE(sim->posthoc());
  EXPECT_EQ(sim->failure_class.size(), 6u);
  for (const std::string& f : sim->failure) EXPECT_TRUE(FailureModeFromString(f).ok()) << f;
  const std::string both = StatisticsTableMarkdown({*sim, *st});
  EXPECT_NE(both.find("flip_yaw"), std::string::npos);
  EXPECT_NE(both.find("collapsed_pose"), std::string::npos);
}

TEST(ContactSheet, WorstShowsTheRequestedNumberOfSamples) {
  FakeImageEstimator fake;
  SynthOptions o = Small(17);
  o.image_estimator = &fake;
  const std::string dir = FreshTempDir("worst");
  ASSERT_TRUE(GenerateSplit(o, dir).ok());
  ContactSheetOptions c;
  c.worst = true;
  c.max_samples = 3;
  c.samples_per_row = 3;
  c.panel_height = 60;
  auto sheet = DrawContactSheet(dir, c);
  ASSERT_TRUE(sheet.ok()) << sheet.status().ToString();
  const int panel_w = static_cast<int>(std::lround(160.0 * 60 / 120));
  EXPECT_EQ(sheet->cols, 3 * (panel_w + 2 * 60 + 4 + 6));
  EXPECT_EQ(sheet->rows, 24 + (60 + 22 + 4));
}

}  // namespace
}  // namespace posewatch::synth
