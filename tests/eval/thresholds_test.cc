// Tests of the eval module: calibrated thresholds.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <string>
#include <vector>

#include "eval/eval_test_util.h"
#include "posewatch/base/file.h"
#include "posewatch/base/rng.h"
#include "posewatch/eval/thresholds.h"

namespace posewatch::eval {
namespace {

using base::StatusCode;
using testing::Iota;

TEST(Thresholds, RatesAtThresholdHandExample) {
  const std::vector<double> b = {1, 2, 3, 4, 5};
  const std::vector<uint8_t> f = {0, 0, 1, 0, 1};
  const ThresholdRates r = RatesAtThreshold(b, f, 2.5);  // rejects 3, 4, 5
  EXPECT_EQ(r.num_rejected, 3);
  EXPECT_DOUBLE_EQ(r.rejected_fraction, 0.6);
  EXPECT_DOUBLE_EQ(r.tpr, 1.0);
  EXPECT_DOUBLE_EQ(r.fpr, 1.0 / 3);
  EXPECT_DOUBLE_EQ(r.kept_failure_rate, 0.0);
  EXPECT_DOUBLE_EQ(r.precision, 2.0 / 3);
}

TEST(Thresholds, CalibrationMeetsEachTargetWithTheFewestRejections) {
  const std::vector<double> b = Iota(10);
  const std::vector<uint8_t> f = {0, 0, 0, 0, 0, 0, 0, 1, 1, 1};
  auto tpr = CalibrateThreshold(b, f, {ThresholdTarget::kFailureTpr, 0.95});
  ASSERT_TRUE(tpr.ok());
  EXPECT_TRUE(tpr->achievable);
  EXPECT_DOUBLE_EQ(tpr->threshold, 7.0);
  EXPECT_DOUBLE_EQ(tpr->validation.tpr, 1.0);
  EXPECT_DOUBLE_EQ(tpr->validation.fpr, 0.0);
  auto kept = CalibrateThreshold(b, f, {ThresholdTarget::kKeptFailureRate, 0.15});
  ASSERT_TRUE(kept.ok());
  EXPECT_DOUBLE_EQ(kept->threshold, 8.0);  // keeps 1..8: 1 failure in 8 = 12.5 %
  auto frac = CalibrateThreshold(b, f, {ThresholdTarget::kRejectFraction, 0.2});
  ASSERT_TRUE(frac.ok());
  EXPECT_DOUBLE_EQ(frac->threshold, 8.0);
  EXPECT_EQ(frac->validation.num_rejected, 2);
}

TEST(Thresholds, UnreachableTargetsAreReportedNotHidden) {
  const std::vector<double> b = {1, 2, 3};
  auto none = CalibrateThreshold(b, {0, 0, 0}, {ThresholdTarget::kFailureTpr, 0.95});
  ASSERT_TRUE(none.ok());
  EXPECT_FALSE(none->achievable);
  EXPECT_EQ(none->threshold, kInf);
  auto all_fail = CalibrateThreshold(b, {1, 1, 1}, {ThresholdTarget::kKeptFailureRate, 0.1});
  ASSERT_TRUE(all_fail.ok());
  EXPECT_FALSE(all_fail->achievable);
  EXPECT_EQ(all_fail->threshold, -kInf);
}

TEST(Thresholds, InfiniteBadnessIsRejectedByEveryFiniteThreshold) {
  const std::vector<double> b = {1, 2, kInf, kInf};
  const std::vector<uint8_t> f = {0, 0, 1, 1};
  auto c = CalibrateThreshold(b, f, {ThresholdTarget::kFailureTpr, 1.0});
  ASSERT_TRUE(c.ok());
  EXPECT_DOUBLE_EQ(c->threshold, 2.0);
  EXPECT_EQ(c->validation.num_rejected, 2);
}

TEST(Thresholds, InvalidRulesAndInputsAreInvalidArgument) {
  EXPECT_TRUE(ThresholdRule{}.Validate().ok());
  EXPECT_EQ((ThresholdRule{ThresholdTarget::kFailureTpr, 0.0}).Validate().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ((ThresholdRule{ThresholdTarget::kKeptFailureRate, 1.0}).Validate().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ((ThresholdRule{ThresholdTarget::kRejectFraction, -0.1}).Validate().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(CalibrateThreshold({1, 2}, {0}, {}).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(CalibrateThreshold({kNaN}, {0}, {}).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(*ThresholdTargetFromString("kept-failure-rate"), ThresholdTarget::kKeptFailureRate);
  EXPECT_EQ(ThresholdTargetFromString("x").status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace posewatch::eval
