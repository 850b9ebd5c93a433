// Tests of the eval module: EvaluateMonitor / EvaluateDataset.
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
#include "posewatch/eval/correlation.h"
#include "posewatch/eval/evaluate.h"
#include "posewatch/eval/failure_detection.h"
#include "posewatch/eval/loss_kind.h"
#include "posewatch/eval/results.h"
#include "posewatch/eval/selective.h"
#include "posewatch/eval/table.h"
#include "posewatch/eval/thresholds.h"

namespace posewatch::eval {
namespace {

using base::StatusCode;
using testing::Iota;
using testing::MakeTruth;
using testing::FastOptions;

// A dataset of n samples with MPJPE and Mask IoU; IoU falls as MPJPE grows.
TEST(EvaluateOptions, DefaultsAreValidAndEachConstraintIsChecked) {
  EXPECT_TRUE(EvaluateOptions{}.Validate().ok());
  auto bad = [](auto mutate) {
    EvaluateOptions o;
    mutate(o);
    return o.Validate().code();
  };
  EXPECT_EQ(bad([](EvaluateOptions& o) { o.reject_fraction = 1.0; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](EvaluateOptions& o) { o.failure_thresholds[LossKind::kMaskIoU] = 1.5; }),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](EvaluateOptions& o) { o.failure_thresholds[LossKind::kMpjpe] = kInf; }),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](EvaluateOptions& o) { o.failure_tpr = 0.0; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](EvaluateOptions& o) { o.bootstrap_replicates = -1; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](EvaluateOptions& o) { o.confidence = 0.0; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](EvaluateOptions& o) { o.curve_points = 1; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](EvaluateOptions& o) { o.sparsification_steps = 1; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](EvaluateOptions& o) { o.threshold_rules = {{ThresholdTarget::kFailureTpr, 2.0}}; }),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](EvaluateOptions& o) { o.threads = -2; }), StatusCode::kInvalidArgument);
  EXPECT_TRUE(bad([](EvaluateOptions& o) { o.failure_thresholds[LossKind::kRec] = kNaN; }) == StatusCode::kOk);
}

TEST(EvaluateMonitor, PerfectPredictorScoresLikeTheOracle) {
  const LossArrays truth = MakeTruth(200, 1);
  MonitorArrays m;
  m.name = "atom";
  m.badness.assign(200, 0.0);
  m.predicted = truth.values;
  auto e = EvaluateMonitor(truth, m, FastOptions());
  ASSERT_TRUE(e.ok()) << e.status().ToString();
  auto oracle = EvaluateOracle(truth, FastOptions());
  ASSERT_TRUE(oracle.ok());
  ASSERT_EQ(e->losses.size(), 2u);
  for (const LossEvaluation& l : e->losses) {
    SCOPED_TRACE(std::string(ToString(l.kind)));
    EXPECT_NEAR(l.pearson.estimate, 1.0, 1e-12);
    EXPECT_NEAR(l.spearman.estimate, 1.0, 1e-12);
    EXPECT_NEAR(l.kendall.estimate, 1.0, 1e-12);
    EXPECT_DOUBLE_EQ(l.auroc, 1.0);
    EXPECT_DOUBLE_EQ(l.aupr, 1.0);
    EXPECT_DOUBLE_EQ(l.fpr_at_tpr, 0.0);
    EXPECT_NEAR(l.eaurc, 0.0, 1e-12);
    EXPECT_NEAR(l.ause, 0.0, 1e-12);
    const LossEvaluation* o = oracle->Find(l.kind);
    ASSERT_NE(o, nullptr);
    EXPECT_DOUBLE_EQ(l.rejection.avg_improvement_pct, o->rejection.avg_improvement_pct);
    EXPECT_DOUBLE_EQ(l.rejection.worst_improvement_pct, o->rejection.worst_improvement_pct);
    EXPECT_GT(l.rejection.avg_improvement_pct, 0.0);
  }
  EXPECT_EQ(oracle->name, "oracle");
  EXPECT_NEAR(oracle->Find(LossKind::kMpjpe)->eaurc, 0.0, 1e-12);
}

TEST(EvaluateMonitor, SignConventionMakesHigherBetterForBadnessAndPredictedIoU) {
  const LossArrays truth = MakeTruth(100, 2);
  const std::vector<double>& iou = truth.values.at(LossKind::kMaskIoU);
  EvaluateOptions o = FastOptions();
  o.bootstrap_replicates = 0;
  MonitorArrays bad_is_low_iou;  // a good classical monitor: badness = 1 - IoU
  bad_is_low_iou.name = "good";
  for (double v : iou) bad_is_low_iou.badness.push_back(1.0 - v);
  auto good = EvaluateMonitor(truth, bad_is_low_iou, o);
  ASSERT_TRUE(good.ok());
  EXPECT_NEAR(good->Find(LossKind::kMaskIoU)->pearson.estimate, 1.0, 1e-12);  // -r with r = -1
  MonitorArrays wrong_way;  // badness = IoU: rates the best outputs worst
  wrong_way.name = "wrong";
  wrong_way.badness = iou;
  auto wrong = EvaluateMonitor(truth, wrong_way, o);
  EXPECT_NEAR(wrong->Find(LossKind::kMaskIoU)->pearson.estimate, -1.0, 1e-12);
  EXPECT_DOUBLE_EQ(wrong->Find(LossKind::kMaskIoU)->auroc, 0.0);
  MonitorArrays predicts_iou;  // predicted IoU vs true IoU: plain r
  predicts_iou.name = "atom";
  predicts_iou.badness.assign(100, 0.0);
  predicts_iou.predicted[LossKind::kMaskIoU] = iou;
  auto pred = EvaluateMonitor(truth, predicts_iou, o);
  EXPECT_NEAR(pred->Find(LossKind::kMaskIoU)->pearson.estimate, 1.0, 1e-12);
  EXPECT_GT(pred->Find(LossKind::kMaskIoU)->rejection.avg_improvement_pct, 0.0);
}

TEST(EvaluateMonitor, MonitorThatJudgesNothingIsNotApplicableEverywhere) {
  const LossArrays truth = MakeTruth(50, 3);
  MonitorArrays m;
  m.name = "time";
  m.badness.assign(50, kNaN);
  m.valid.assign(50, 0);
  auto e = EvaluateMonitor(truth, m, FastOptions());
  ASSERT_TRUE(e.ok());
  EXPECT_EQ(e->num_valid, 0);
  for (const LossEvaluation& l : e->losses) {
    EXPECT_EQ(l.num_judged, 0);
    EXPECT_TRUE(std::isnan(l.pearson.estimate));
    EXPECT_TRUE(std::isnan(l.spearman.estimate));
    EXPECT_TRUE(std::isnan(l.auroc));
    EXPECT_TRUE(std::isnan(l.aurc));
    EXPECT_TRUE(std::isnan(l.rejection.avg_improvement_pct));
    EXPECT_TRUE(l.risk_coverage.x.empty());
  }
}

TEST(EvaluateMonitor, WorstPolicyRejectsUnjudgedSamplesFirst) {
  // 10 samples, the monitor cannot judge samples 0 and 1 (which have the two smallest errors). Rejecting 20 %
  // rejects exactly those, so the average error gets worse.
  LossArrays truth;
  truth.values[LossKind::kMpjpe] = Iota(10, 10, 10);
  MonitorArrays m;
  m.name = "seg";
  m.badness = Iota(10);
  m.valid = {0, 0, 1, 1, 1, 1, 1, 1, 1, 1};
  EvaluateOptions o = FastOptions();
  o.bootstrap_replicates = 0;
  auto worst = EvaluateMonitor(truth, m, o);
  ASSERT_TRUE(worst.ok());
  const LossEvaluation& w = *worst->Find(LossKind::kMpjpe);
  EXPECT_EQ(w.num_judged, 8);
  EXPECT_EQ(w.num_used, 10);
  EXPECT_DOUBLE_EQ(w.rejection.mean_after, 65.0);  // mean of 30..100
  o.invalid_policy = InvalidPolicy::kBest;  // never rejected: the judged worst two go
  auto best = EvaluateMonitor(truth, m, o);
  EXPECT_DOUBLE_EQ(best->Find(LossKind::kMpjpe)->rejection.mean_after, 45.0);
  o.invalid_policy = InvalidPolicy::kExclude;  // 8 judged samples, reject round(1.6) = 2 of them
  auto excl = EvaluateMonitor(truth, m, o);
  const LossEvaluation& x = *excl->Find(LossKind::kMpjpe);
  EXPECT_EQ(x.num_used, 8);
  EXPECT_DOUBLE_EQ(x.rejection.mean_before, 65.0);
  EXPECT_DOUBLE_EQ(x.rejection.mean_after, 55.0);  // mean of 30..80
  // Under kWorst the unjudged samples take the top rank; Pearson uses the largest judged badness instead.
  EXPECT_LT(w.spearman.estimate, 1.0);
  EXPECT_TRUE(std::isfinite(w.pearson.estimate));
}

TEST(EvaluateMonitor, MissingTrueLossesAreSkippedAndAllMissingDropsTheLoss) {
  LossArrays truth;
  truth.values[LossKind::kMpjpe] = {10, kNaN, 30, 40, kNaN};
  truth.values[LossKind::kShape] = std::vector<double>(5, kNaN);
  MonitorArrays m;
  m.name = "canny";
  m.badness = {1, 100, 3, 4, -100};
  auto e = EvaluateMonitor(truth, m, FastOptions());
  ASSERT_TRUE(e.ok());
  ASSERT_EQ(e->losses.size(), 1u);
  EXPECT_EQ(e->losses[0].num_samples, 3);
  EXPECT_NEAR(e->losses[0].pearson.estimate, 1.0, 1e-12);
  EXPECT_EQ(e->Find(LossKind::kShape), nullptr);
}

TEST(EvaluateMonitor, LengthMismatchIsInvalidArgumentNamingTheField) {
  const LossArrays truth = MakeTruth(10, 4);
  MonitorArrays m;
  m.name = "feature";
  m.badness.assign(10, 1.0);
  m.time_ms.assign(9, 1.0);
  auto e = EvaluateMonitor(truth, m, FastOptions());
  ASSERT_FALSE(e.ok());
  EXPECT_EQ(e.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(e.status().message().find("time_ms"), std::string::npos);
  EXPECT_NE(e.status().message().find("feature"), std::string::npos);
  LossArrays uneven = truth;
  uneven.values[LossKind::kRec] = {1, 2};
  EXPECT_EQ(EvaluateMonitor(uneven, m, FastOptions()).status().code(), StatusCode::kInvalidArgument);
}

TEST(EvaluateMonitor, BootstrapIntervalsAreDeterministicAndThreadIndependent) {
  const LossArrays truth = MakeTruth(150, 5);
  base::Rng rng(6);
  MonitorArrays m;
  m.name = "seg";
  for (double v : truth.values.at(LossKind::kMpjpe)) m.badness.push_back(v + rng.Normal(0, 40));
  EvaluateOptions o = FastOptions();
  auto a = EvaluateMonitor(truth, m, o);
  o.threads = 2;
  auto b = EvaluateMonitor(truth, m, o);
  ASSERT_TRUE(a.ok() && b.ok());
  const LossEvaluation& la = *a->Find(LossKind::kMpjpe);
  const LossEvaluation& lb = *b->Find(LossKind::kMpjpe);
  EXPECT_EQ(la.kendall.lo, lb.kendall.lo);
  EXPECT_EQ(la.pearson.hi, lb.pearson.hi);
  EXPECT_LE(la.spearman.lo, la.spearman.estimate);
  EXPECT_GE(la.spearman.hi, la.spearman.estimate);
}

TEST(EvaluateMonitor, TimeIsTheMeanOfFiniteEntries) {
  const LossArrays truth = MakeTruth(4, 7);
  MonitorArrays m;
  m.name = "atom";
  m.badness = {1, 2, 3, 4};
  m.time_ms = {1.0, 3.0, kNaN, 5.0};
  auto e = EvaluateMonitor(truth, m, FastOptions());
  ASSERT_TRUE(e.ok());
  EXPECT_DOUBLE_EQ(e->mean_time_ms, 3.0);
}

TEST(EvaluateMonitor, ValidationCalibratedThresholdsReportTestRates) {
  const LossArrays val = MakeTruth(300, 10), test = MakeTruth(300, 11);
  auto monitor = [](const LossArrays& t) {
    MonitorArrays m;
    m.name = "atom";
    m.badness = t.values.at(LossKind::kMpjpe);  // a perfect MPJPE ranker
    return m;
  };
  EvaluateOptions o = FastOptions();
  o.bootstrap_replicates = 0;
  auto e = EvaluateMonitor(test, monitor(test), val, monitor(val), o);
  ASSERT_TRUE(e.ok()) << e.status().ToString();
  const LossEvaluation& l = *e->Find(LossKind::kMpjpe);
  ASSERT_EQ(l.thresholds.size(), 3u);
  const ThresholdReport& tpr = l.thresholds[0];
  EXPECT_EQ(tpr.calibration.rule.target, ThresholdTarget::kFailureTpr);
  EXPECT_TRUE(tpr.calibration.achievable);
  EXPECT_GE(tpr.calibration.validation.tpr, 0.95);
  // A perfect ranker's threshold sits just below the validation failures, near 150 mm: on test data nearly all
  // failures are caught and few good samples are rejected.
  EXPECT_GT(tpr.test.tpr, 0.9);
  EXPECT_LT(tpr.test.fpr, 0.1);
  EXPECT_NEAR(l.thresholds[2].calibration.validation.rejected_fraction, 0.2, 1e-12);
}

TEST(EvaluateDataset, RejectsDuplicateAndReservedNamesAndHonoursCancellation) {
  const LossArrays truth = MakeTruth(20, 12);
  MonitorArrays m;
  m.name = "canny";
  m.badness.assign(20, 1.0);
  EvaluateOptions o = FastOptions();
  EXPECT_EQ(EvaluateDataset("studio", truth, {m, m}, o).status().code(), StatusCode::kInvalidArgument);
  MonitorArrays oracle = m;
  oracle.name = "oracle";
  EXPECT_EQ(EvaluateDataset("studio", truth, {oracle}, o).status().code(), StatusCode::kInvalidArgument);
  o.progress = [](const base::ProgressUpdate&) { return false; };
  EXPECT_EQ(EvaluateDataset("studio", truth, {m}, o).status().code(), StatusCode::kCancelled);
}

}  // namespace
}  // namespace posewatch::eval
