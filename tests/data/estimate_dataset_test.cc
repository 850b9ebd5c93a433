// EstimateDataset: row order, batching, invalid samples, errors, cancellation, and that only the image and the
// box reach the estimator.
#include "posewatch/data/estimate_dataset.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "body/tiny_model.h"
#include "data/fake_estimator.h"
#include "data/ground_truth_util.h"
#include "posewatch/data/dataset.h"

namespace posewatch::data {
namespace {

using estimator::Estimate;

using testing::FakeImageEstimator;
using testing::TinySplit;

data::Dataset OpenSplit(const std::string& dir) {
  auto ds = data::Dataset::Open(dir);
  EXPECT_TRUE(ds.ok()) << ds.status().ToString();
  return std::move(*ds);
}

void ExpectSameEstimate(const Estimate& a, const Estimate& b, int64_t row) {
  ASSERT_EQ(a.valid, b.valid) << "row " << row;
  if (!a.valid) return;
  ASSERT_EQ(a.vertices.rows(), b.vertices.rows());
  EXPECT_EQ(0, std::memcmp(a.vertices.data(), b.vertices.data(), sizeof(float) * a.vertices.size())) << "row " << row;
  EXPECT_EQ(a.camera.s, b.camera.s) << "row " << row;
  EXPECT_EQ(a.camera.tx, b.camera.tx);
  EXPECT_EQ(a.camera.ty, b.camera.ty);
  EXPECT_EQ(a.betas, b.betas);
  EXPECT_EQ(a.pose, b.pose);
}

TEST(EstimateDatasetOptions, DefaultsAreValid) { EXPECT_TRUE(EstimateDatasetOptions{}.Validate().ok()); }

TEST(EstimateDatasetOptions, RejectsNegativeBatchAndThreads) {
  EstimateDatasetOptions o;
  o.batch = -1;
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(o.Validate().message().find("batch"), std::string::npos);
  o = {};
  o.threads = -2;
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(o.Validate().message().find("threads"), std::string::npos);
}

TEST(EstimateDataset, ReturnsOneEstimatePerSampleInRowOrder) {
  const data::Dataset ds = OpenSplit(TinySplit("row_order", 2, 3));
  FakeImageEstimator fake(/*max_batch=*/4);
  auto r = EstimateDataset(ds, fake);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_EQ(static_cast<int64_t>(r->estimates.size()), ds.size());
  EXPECT_EQ(r->estimator_name, "fake-estimator");
  EXPECT_EQ(r->invalid, 0);
  // Row i is the estimate of sample i's own image and box.
  for (int64_t i = 0; i < ds.size(); ++i) {
    auto image = ds.LoadImage(i);
    ASSERT_TRUE(image.ok());
    const Estimate direct = fake.EstimateOne({*image, ds.sample(i).crop});
    ExpectSameEstimate(r->estimates[static_cast<size_t>(i)], direct, i);
  }
  // max_batch 4 over 6 samples: 4 + 2.
  const std::vector<int> sizes = fake.batch_sizes();
  ASSERT_GE(sizes.size(), 2u);
  EXPECT_EQ(sizes[0], 4);
  EXPECT_EQ(sizes[1], 2);
}

TEST(EstimateDataset, ResultsDoNotDependOnBatchSizeOrThreads) {
  const data::Dataset ds = OpenSplit(TinySplit("batch", 2, 3));
  FakeImageEstimator fake;
  EstimateDatasetOptions one;
  one.batch = 1;
  one.threads = 1;
  EstimateDatasetOptions five;
  five.batch = 5;
  five.threads = 2;
  auto a = EstimateDataset(ds, fake, one);
  auto b = EstimateDataset(ds, fake, five);
  ASSERT_TRUE(a.ok() && b.ok());
  for (int64_t i = 0; i < ds.size(); ++i) ExpectSameEstimate(a->estimates[i], b->estimates[i], i);
}

TEST(EstimateDataset, UndecodableImageGivesAnInvalidEstimateAndTheOthersAreUnaffected) {
  const std::string dir = TinySplit("corrupt", 1, 3);
  const data::Dataset before = OpenSplit(dir);
  FakeImageEstimator fake;
  auto good = EstimateDataset(before, fake);
  ASSERT_TRUE(good.ok());
  {
    std::ofstream f(dir + "/" + before.sample(1).imgname, std::ios::binary | std::ios::trunc);
    f << "not a png";
  }
  const data::Dataset ds = OpenSplit(dir);
  auto r = EstimateDataset(ds, fake);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->invalid, 1);
  EXPECT_FALSE(r->estimates[1].valid);
  EXPECT_NE(r->estimates[1].reason.find(before.sample(1).imgname), std::string::npos) << r->estimates[1].reason;
  EXPECT_NE(r->first_invalid_reason.find("sample 1"), std::string::npos);
  EXPECT_NE(r->BriefReport().find("1 invalid"), std::string::npos);
  ExpectSameEstimate(r->estimates[0], good->estimates[0], 0);
  ExpectSameEstimate(r->estimates[2], good->estimates[2], 2);
}

TEST(EstimateDataset, MissingImageIsNotFoundBeforeAnyWork) {
  const std::string dir = TinySplit("missing", 1, 2);
  const data::Dataset ds = OpenSplit(dir);
  std::filesystem::remove(dir + "/" + ds.sample(1).imgname);
  FakeImageEstimator fake;
  auto r = EstimateDataset(ds, fake);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), base::StatusCode::kNotFound);
  EXPECT_TRUE(fake.batch_sizes().empty());
}

class TinyModelEstimator : public FakeImageEstimator {
 public:
  TinyModelEstimator() : model_(body::testing::TinyModel()) {}
  const body::BodyModel& body_model() const override { return model_; }

 private:
  body::BodyModel model_;
};

TEST(EstimateDataset, BodyModelOfAnotherVertexCountIsInvalidArgument) {
  const data::Dataset ds = OpenSplit(TinySplit("vertices", 1, 1));
  TinyModelEstimator tiny;
  auto r = EstimateDataset(ds, tiny);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("--body-model"), std::string::npos);
}

TEST(EstimateDataset, ProgressReturningFalseCancels) {
  const data::Dataset ds = OpenSplit(TinySplit("cancel", 2, 3));
  FakeImageEstimator fake(2);
  EstimateDatasetOptions o;
  int calls = 0;
  o.progress = [&](const base::ProgressUpdate& u) {
    EXPECT_EQ(u.stage, "estimate");
    EXPECT_EQ(u.total, ds.size());
    return ++calls < 2;
  };
  auto r = EstimateDataset(ds, fake, o);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), base::StatusCode::kCancelled);
  EXPECT_EQ(calls, 2);
  EXPECT_EQ(fake.batch_sizes().size(), 2u);  // stopped after the second batch of three
}

TEST(EstimateDataset, OutputsAreBitIdenticalWhenEveryGroundTruthArrayIsZeroed) {
  const std::string dir = TinySplit("no_gt", 2, 3);
  FakeImageEstimator fake;
  auto before = EstimateDataset(OpenSplit(dir), fake);
  ASSERT_TRUE(before.ok());
  ASSERT_EQ(testing::ZeroGroundTruth(dir), 4);
  const data::Dataset zeroed = OpenSplit(dir);
  ASSERT_EQ(zeroed.sample(0).joints3d.cwiseAbs().sum(), 0.f);  // the zeroing took
  auto after = EstimateDataset(zeroed, fake);
  ASSERT_TRUE(after.ok());
  for (int64_t i = 0; i < zeroed.size(); ++i) ExpectSameEstimate(before->estimates[i], after->estimates[i], i);
}

}  // namespace
}  // namespace posewatch::data
