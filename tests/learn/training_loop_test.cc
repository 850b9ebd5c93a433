// Tests of the machinery every trainer shares (src/learn/training/training_loop.h), the checkpoint fingerprint
// (src/learn/training/checkpoint.h) and StopReason's names (learn/stop_reason.h).
#include "learn/training/training_loop.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <stdexcept>

#include "learn/training/checkpoint.h"
#include "posewatch/learn/stop_reason.h"

namespace posewatch::learn {
namespace {

using nlohmann::json;

TEST(PlanEpoch, KeepsAFinalPartialBatchOnlyWhenBatchNormCanUseIt) {
  EXPECT_EQ(internal::PlanEpoch(64, 32).steps, 2);
  EXPECT_EQ(internal::PlanEpoch(64, 32).examples, 64);
  EXPECT_EQ(internal::PlanEpoch(65, 32).steps, 2) << "a last batch of one example is dropped";
  EXPECT_EQ(internal::PlanEpoch(65, 32).examples, 64);
  EXPECT_EQ(internal::PlanEpoch(66, 32).steps, 3) << "a last batch of kMinBatchForBatchNorm examples is kept";
  EXPECT_EQ(internal::PlanEpoch(66, 32).examples, 66);
  EXPECT_EQ(internal::PlanEpoch(1, 32).steps, 0);
  EXPECT_EQ(internal::PlanEpoch(0, 32).steps, 0);
}

TEST(CosineLearningRate, RunsFromThePeakToTheFloorOverTheEpochs) {
  EXPECT_DOUBLE_EQ(internal::CosineLearningRate(1e-3, 0.05, 0, 8), 1e-3);
  EXPECT_DOUBLE_EQ(internal::CosineLearningRate(1e-3, 0.05, 7, 8), 5e-5);
  EXPECT_NEAR(internal::CosineLearningRate(1.0, 0.0, 2, 5), 0.5, 1e-15) << "half-way is the mean of peak and floor";
  EXPECT_DOUBLE_EQ(internal::CosineLearningRate(1e-3, 0.05, 0, 1), 1e-3) << "a single epoch keeps the peak";
  for (int e = 1; e < 8; ++e) {
    EXPECT_LT(internal::CosineLearningRate(1e-3, 0.05, e, 8), internal::CosineLearningRate(1e-3, 0.05, e - 1, 8));
  }
}

TEST(WarmupCosineLearningRate, WarmsUpLinearlyThenDecays) {
  // 100 steps, 10 % warm-up: steps 0..9 rise to the peak, then the cosine runs over the other 90.
  EXPECT_DOUBLE_EQ(internal::WarmupCosineLearningRate(1.0, 0.0, 0.1, 0, 100), 0.1);
  EXPECT_DOUBLE_EQ(internal::WarmupCosineLearningRate(1.0, 0.0, 0.1, 9, 100), 1.0);
  EXPECT_DOUBLE_EQ(internal::WarmupCosineLearningRate(1.0, 0.0, 0.1, 10, 100), 1.0);
  EXPECT_NEAR(internal::WarmupCosineLearningRate(1.0, 0.0, 0.1, 55, 100), 0.5, 1e-12);
  EXPECT_NEAR(internal::WarmupCosineLearningRate(1.0, 0.02, 0.1, 100, 100), 0.02, 1e-15);
  EXPECT_DOUBLE_EQ(internal::WarmupCosineLearningRate(1.0, 0.02, 0.0, 0, 100), 1.0) << "no warm-up";
}

TEST(EvenlySpaced, PicksEvenlyAndKeepsShortLists) {
  const std::vector<int64_t> v = {10, 11, 12, 13, 14, 15, 16, 17, 18, 19};
  EXPECT_EQ(internal::EvenlySpaced(v, 5), (std::vector<int64_t>{10, 12, 14, 16, 18}));
  EXPECT_EQ(internal::EvenlySpaced(v, 0), v);
  EXPECT_EQ(internal::EvenlySpaced(v, 20), v);
}

TEST(ClipGradientNorm, ScalesALongGradientToTheLimitAndLeavesAShortOneAlone) {
  torch::Tensor a = torch::zeros({2}, torch::requires_grad()), b = torch::zeros({1}, torch::requires_grad());
  torch::Tensor unused = torch::zeros({3}, torch::requires_grad());  // no gradient: counts as zero
  a.mutable_grad() = torch::tensor({3.0f, 0.0f});
  b.mutable_grad() = torch::tensor({4.0f});
  const std::vector<torch::Tensor> params = {a, b, unused};
  EXPECT_NEAR(internal::ClipGradientNorm(params, 10.0), 5.0, 1e-6);  // shorter than the limit: unchanged
  EXPECT_FLOAT_EQ(a.grad()[0].item<float>(), 3.0f);
  EXPECT_NEAR(internal::ClipGradientNorm(params, 0.0), 5.0, 1e-6);  // 0: measured, never clipped
  EXPECT_FLOAT_EQ(b.grad()[0].item<float>(), 4.0f);
  EXPECT_NEAR(internal::ClipGradientNorm(params, 2.5), 5.0, 1e-6);  // returns the norm before clipping
  EXPECT_FLOAT_EQ(a.grad()[0].item<float>(), 1.5f);
  EXPECT_FLOAT_EQ(b.grad()[0].item<float>(), 2.0f);
  EXPECT_NEAR(internal::ClipGradientNorm(params, 0.0), 2.5, 1e-6);
  EXPECT_FALSE(unused.grad().defined());
}

TEST(CheckpointHint, SaysWhereTheCheckpointIsOrThatProgressIsLost) {
  EXPECT_EQ(internal::CheckpointHint("a.ckpt"), "; checkpoint saved to a.ckpt, rerun with --resume");
  EXPECT_EQ(internal::CheckpointHint(""), " (no checkpoint path: progress is lost)");
}

TEST(StopReason, NamesRoundTripAndUnknownNamesAreInvalidArgument) {
  for (StopReason r : {StopReason::kCompleted, StopReason::kEarlyStopping, StopReason::kTimeBudget,
                       StopReason::kCancelled}) {
    ASSERT_TRUE(StopReasonFromString(ToString(r)).ok());
    EXPECT_EQ(*StopReasonFromString(ToString(r)), r);
  }
  EXPECT_EQ(ToString(StopReason::kTimeBudget), "time_budget");
  EXPECT_EQ(StopReasonFromString("time budget").status().code(), base::StatusCode::kInvalidArgument);
}

TEST(Fingerprint, KeepsTrajectoryFieldsAndRefusesUnclassifiedOnes) {
  const internal::FingerprintFields fields = {{"epochs", "seed"}, {"checkpoint_path"}};
  const json fp = internal::Fingerprint(json{{"epochs", 8}, {"seed", 1}, {"checkpoint_path", "x"}}, fields);
  EXPECT_EQ(fp, (json{{"epochs", 8}, {"seed", 1}}));
  EXPECT_THROW(internal::Fingerprint(json{{"epochs", 8}, {"new_field", 1}}, fields), std::logic_error);
}

TEST(FirstDifference, NamesTheFirstDifferingDottedKey) {
  EXPECT_EQ(internal::FirstDifference(json{{"a", 1}}, json{{"a", 1}}), "");
  EXPECT_EQ(internal::FirstDifference(json{{"a", {{"b", 1}}}}, json{{"a", {{"b", 2}}}}),
            "a.b: this run has 1, the checkpoint 2");
  EXPECT_EQ(internal::FirstDifference(json{{"a", 1}}, json::object()), "a (missing in the checkpoint)");
  EXPECT_EQ(internal::FirstDifference(json::object(), json{{"a", 1}}), "a (only in the checkpoint)");
}

}  // namespace
}  // namespace posewatch::learn
