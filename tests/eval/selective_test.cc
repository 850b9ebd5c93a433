// Tests of the eval module: risk-coverage curves, AURC / E-AURC and sparsification.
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
#include "posewatch/eval/selective.h"
#include "posewatch/eval/table.h"

namespace posewatch::eval {
namespace {

using testing::Iota;
using testing::kTol;
using testing::Negated;

TEST(RiskCoverage, HandExampleAndAurc) {
  const std::vector<double> risk = {1, 2, 3};
  const Curve good = RiskCoverageCurve({0.1, 0.2, 0.3}, risk);
  ASSERT_EQ(good.y.size(), 3u);
  EXPECT_DOUBLE_EQ(good.x[0], 1.0 / 3);
  EXPECT_DOUBLE_EQ(good.y[0], 1.0);
  EXPECT_DOUBLE_EQ(good.y[1], 1.5);
  EXPECT_DOUBLE_EQ(good.y[2], 2.0);
  EXPECT_DOUBLE_EQ(Aurc({0.1, 0.2, 0.3}, risk), 1.5);
  EXPECT_DOUBLE_EQ(Aurc({0.3, 0.2, 0.1}, risk), 2.5);  // inverted: (3 + 2.5 + 2) / 3
  EXPECT_DOUBLE_EQ(Eaurc({0.3, 0.2, 0.1}, risk), 1.0);
}

TEST(RiskCoverage, OracleHasZeroExcessAndConstantMonitorGetsTheMeanRisk) {
  base::Rng rng(8);
  std::vector<double> risk(500), badness(500);
  for (size_t i = 0; i < risk.size(); ++i) {
    risk[i] = std::abs(rng.Normal(50, 20));
    badness[i] = risk[i] + rng.Normal(0, 15);
  }
  EXPECT_NEAR(Eaurc(risk, risk), 0.0, 1e-12);
  EXPECT_GT(Eaurc(badness, risk), 0.0);
  const double mean = std::accumulate(risk.begin(), risk.end(), 0.0) / risk.size();
  EXPECT_NEAR(Aurc(std::vector<double>(500, 3.0), risk), mean, 1e-9);
}

TEST(RiskCoverage, DownsampledCurveEndsAtFullCoverage) {
  const Curve c = RiskCoverageCurve(Iota(1000), Iota(1000), 11);
  ASSERT_EQ(c.x.size(), 11u);
  EXPECT_DOUBLE_EQ(c.x.front(), 0.001);
  EXPECT_DOUBLE_EQ(c.x.back(), 1.0);
  EXPECT_DOUBLE_EQ(c.y.back(), 500.5);
  EXPECT_TRUE(RiskCoverageCurve({}, {}).x.empty());
}

TEST(Sparsification, HandExampleOracleAndInvertedAuse) {
  const std::vector<double> risk = {1, 2, 3, 4};
  const Curve oracle = SparsificationCurve(risk, risk, 2);
  ASSERT_EQ(oracle.y.size(), 2u);
  EXPECT_DOUBLE_EQ(oracle.y[0], 1.0);
  EXPECT_DOUBLE_EQ(oracle.y[1], 0.6);  // 1.5 / 2.5
  const Curve inverted = SparsificationCurve(Negated(risk), risk, 2);
  EXPECT_DOUBLE_EQ(inverted.y[1], 1.4);  // 3.5 / 2.5
  EXPECT_DOUBLE_EQ(Ause(risk, risk, 2), 0.0);
  EXPECT_NEAR(Ause(Negated(risk), risk, 2), 0.2, kTol);  // trapezoid 0.5 * (0 + 0.8) * 0.5
}

TEST(Sparsification, OracleAuseIsZeroOnRandomData) {
  base::Rng rng(9);
  std::vector<double> risk(300);
  for (double& r : risk) r = rng.Uniform(0, 100);
  EXPECT_NEAR(Ause(risk, risk), 0.0, 1e-12);
  EXPECT_TRUE(std::isnan(Ause({1, 2}, {0, 0})));  // mean risk 0: cannot normalise
}

TEST(Rejection, OracleOnTenErrorsRejectingTwoMatchesHandValues) {
  const std::vector<double> mpjpe = Iota(10, 10, 10);  // 10 .. 100 mm
  const RejectionResult r = RejectionImprovement(mpjpe, LossKind::kMpjpe, mpjpe, 0.2);
  EXPECT_EQ(r.num_samples, 10);
  EXPECT_EQ(r.num_rejected, 2);
  EXPECT_DOUBLE_EQ(r.mean_before, 55.0);
  EXPECT_DOUBLE_EQ(r.mean_after, 45.0);
  EXPECT_DOUBLE_EQ(r.worst_before, 100.0);
  EXPECT_DOUBLE_EQ(r.worst_after, 80.0);
  EXPECT_NEAR(r.avg_improvement_pct, 10.0 / 55.0 * 100.0, 1e-12);
  EXPECT_NEAR(r.worst_improvement_pct, 20.0, 1e-12);
}

TEST(Rejection, OracleOnTenIousRejectingTwoMatchesHandValues) {
  const std::vector<double> iou = Iota(10, 0.1, 0.1);  // 0.1 .. 1.0
  const RejectionResult r = RejectionImprovement(iou, LossKind::kMaskIoU, Negated(iou), 0.2);
  EXPECT_NEAR(r.mean_before, 0.55, 1e-12);
  EXPECT_NEAR(r.mean_after, 0.65, 1e-12);
  EXPECT_NEAR(r.worst_before, 0.1, 1e-12);
  EXPECT_NEAR(r.worst_after, 0.3, 1e-12);
  EXPECT_NEAR(r.avg_improvement_pct, 0.10 / 0.55 * 100.0, 1e-9);
  EXPECT_NEAR(r.worst_improvement_pct, 200.0, 1e-9);
}

TEST(Rejection, ConstantMonitorGetsTheExpectationOfRandomRejection) {
  // Keep 8 of 10 uniformly: mean unchanged; E[max] = 0.8*100 + (8/45)*90 + (1/45)*80.
  const std::vector<double> mpjpe = Iota(10, 10, 10);
  const RejectionResult r = RejectionImprovement(mpjpe, LossKind::kMpjpe, std::vector<double>(10, 1.0), 0.2);
  EXPECT_NEAR(r.avg_improvement_pct, 0.0, 1e-12);
  const double e_max = 80.0 + 8.0 / 45.0 * 90.0 + 1.0 / 45.0 * 80.0;
  EXPECT_NEAR(r.worst_after, e_max, 1e-9);
  EXPECT_NEAR(r.worst_improvement_pct, (100.0 - e_max), 1e-9);
}

TEST(Rejection, MinimumIouOfZeroImprovesToInfinityNotNaN) {
  // An empty silhouette (IoU 0) is the minimum: the relative change of the minimum is unbounded.
  const std::vector<double> iou = {0.0, 0.5, 0.6, 0.7, 0.8};
  const RejectionResult r = RejectionImprovement(iou, LossKind::kMaskIoU, Negated(iou), 0.2);
  EXPECT_DOUBLE_EQ(r.worst_after, 0.5);
  EXPECT_EQ(r.worst_improvement_pct, kInf);
  const RejectionResult none = RejectionImprovement({0.0, 0.0, 0.5}, LossKind::kMaskIoU, {1, 2, 3}, 0.2);
  EXPECT_DOUBLE_EQ(none.worst_improvement_pct, 0.0);  // the minimum stays 0
  EXPECT_EQ(NumberCell(kInf, 1, "%").text, "∞%");
  EXPECT_EQ(NumberCell(kInf, 1).value, kInf);
}

TEST(Rejection, ZeroFractionChangesNothingAndBadFractionThrows) {
  const std::vector<double> l = {5, 1, 3};
  const RejectionResult r = RejectionImprovement(l, LossKind::kRec, {1, 2, 3}, 0.0);
  EXPECT_EQ(r.num_rejected, 0);
  EXPECT_DOUBLE_EQ(r.avg_improvement_pct, 0.0);
  EXPECT_DOUBLE_EQ(r.worst_improvement_pct, 0.0);
  EXPECT_THROW(RejectionImprovement(l, LossKind::kRec, {1, 2, 3}, 1.0), std::invalid_argument);
  EXPECT_EQ(RejectionImprovement({}, LossKind::kRec, {}, 0.2).num_samples, 0);
}

TEST(Rejection, KeptMaskBreaksTiesByIndexAndWorstIndicesSortsWorstFirst) {
  const std::vector<uint8_t> kept = KeptMask({1, 5, 5, 5, 0, kNaN, 2, 3, 4, 0}, 0.2);
  // Reject 2: the NaN (counted +inf) at 5, then the first of the tied 5s (index 1).
  const std::vector<uint8_t> expected = {1, 0, 1, 1, 1, 0, 1, 1, 1, 1};
  EXPECT_EQ(kept, expected);
  const std::vector<double> iou = {0.9, 0.2, kNaN, 0.5, 0.2};
  EXPECT_EQ(WorstIndices(iou, LossKind::kMaskIoU, 2), (std::vector<int64_t>{1, 4}));
  EXPECT_EQ(WorstIndices(iou, LossKind::kMaskIoU, 5, {1, 0, 1, 1, 1}), (std::vector<int64_t>{4, 3, 0}));
}

}  // namespace
}  // namespace posewatch::eval
