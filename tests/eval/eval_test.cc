// Tests of the eval module: known answers by construction, hand-computed small cases, and a scipy fixture
// (tests/data/eval/rank_fixture.json, made by tests/data/eval/make_rank_fixture.py).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <string>
#include <vector>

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
#include "eval/weighted_correlations.h"

namespace posewatch::eval {
namespace {

using base::StatusCode;
constexpr double kTol = 1e-12;

std::vector<double> Iota(int n, double start = 1.0, double step = 1.0) {
  std::vector<double> v(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) v[static_cast<size_t>(i)] = start + step * i;
  return v;
}

std::vector<double> Negated(std::vector<double> v) {
  for (double& x : v) x = -x;
  return v;
}

// ------------------------------------------------------------------------------------------------ LossKind

TEST(LossKind, NamesRoundTripAndDisplayNamesParse) {
  for (LossKind k : kAllLossKinds) {
    auto parsed = LossKindFromString(ToString(k));
    ASSERT_TRUE(parsed.ok());
    EXPECT_EQ(*parsed, k);
    auto display = LossKindFromString(DisplayName(k));
    ASSERT_TRUE(display.ok()) << DisplayName(k);
    EXPECT_EQ(*display, k);
  }
  EXPECT_EQ(*LossKindFromString("mask-iou"), LossKind::kMaskIoU);
}

TEST(LossKind, FromStringRejectsUnknownNamesWithInvalidArgument) {
  auto bad = LossKindFromString("pck");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("pck"), std::string::npos);
}

TEST(LossKind, DirectionRiskAndFailureFollowTheLossSemantics) {
  EXPECT_FALSE(HigherIsWorse(LossKind::kMaskIoU));
  EXPECT_TRUE(HigherIsWorse(LossKind::kMpjpe));
  EXPECT_DOUBLE_EQ(ToRisk(LossKind::kMaskIoU, 0.8), 0.2);
  EXPECT_DOUBLE_EQ(ToRisk(LossKind::kRec, 42.0), 42.0);
  EXPECT_DOUBLE_EQ(Oriented(LossKind::kMaskIoU, 0.8), -0.8);
  EXPECT_TRUE(IsFailure(LossKind::kMpjpe, 151.0, 150.0));
  EXPECT_FALSE(IsFailure(LossKind::kMpjpe, 150.0, 150.0));
  EXPECT_TRUE(IsFailure(LossKind::kMaskIoU, 0.4, 0.5));
  EXPECT_FALSE(IsFailure(LossKind::kMaskIoU, kNaN, 0.5));
  EXPECT_FALSE(IsFailure(LossKind::kMpjpe, 200.0, kNaN));
}

// ------------------------------------------------------------------------------------------------ correlations

TEST(Correlation, PerfectPredictorGivesOneForAllThree) {
  const std::vector<double> x = {3, 1, 4, 1.5, 9, 2.6, 5};
  std::vector<double> y;
  for (double v : x) y.push_back(2 * v + 7);
  EXPECT_NEAR(Pearson(x, y), 1.0, kTol);
  EXPECT_NEAR(Spearman(x, y), 1.0, kTol);
  EXPECT_NEAR(KendallTauB(x, y), 1.0, kTol);
}

TEST(Correlation, InvertedPredictorGivesMinusOneForAllThree) {
  const std::vector<double> x = Iota(8);
  const std::vector<double> y = Negated(x);
  EXPECT_NEAR(Pearson(x, y), -1.0, kTol);
  EXPECT_NEAR(Spearman(x, y), -1.0, kTol);
  EXPECT_NEAR(KendallTauB(x, y), -1.0, kTol);
}

TEST(Correlation, ConstantSideOrFewerThanThreePairsIsNaN) {
  const std::vector<double> c(6, 2.0), y = Iota(6);
  EXPECT_TRUE(std::isnan(Pearson(c, y)));
  EXPECT_TRUE(std::isnan(Spearman(c, y)));
  EXPECT_TRUE(std::isnan(KendallTauB(y, c)));
  EXPECT_TRUE(std::isnan(Pearson({1, 2}, {1, 2})));
  EXPECT_TRUE(std::isnan(Spearman({1, 2}, {1, 2})));
  EXPECT_TRUE(std::isnan(KendallTauB({1, 2}, {2, 1})));
  EXPECT_TRUE(std::isnan(Pearson({}, {})));
}

TEST(Correlation, PairsWithNaNAreSkipped) {
  // Without skipping, the NaN rows would break the perfect relation.
  const std::vector<double> x = {1, 2, kNaN, 3, 4, 100};
  const std::vector<double> y = {10, 20, 5, 30, 40, kNaN};
  EXPECT_NEAR(Pearson(x, y), 1.0, kTol);
  EXPECT_NEAR(Spearman(x, y), 1.0, kTol);
  EXPECT_NEAR(KendallTauB(x, y), 1.0, kTol);
  // Two pairs left: n/a.
  EXPECT_TRUE(std::isnan(Pearson({1, kNaN, 2}, {1, 2, kNaN})));
}

TEST(Correlation, LengthMismatchThrowsInvalidArgument) {
  EXPECT_THROW(Pearson({1, 2, 3}, {1, 2}), std::invalid_argument);
  EXPECT_THROW(Spearman({1, 2, 3}, {1, 2}), std::invalid_argument);
  EXPECT_THROW(KendallTauB({1}, {}), std::invalid_argument);
}

TEST(Correlation, SmallListWithTiesMatchesHandValues) {
  // x ranks (1, 2.5, 2.5, 4), y ranks (1, 4, 2.5, 2.5): centred sums give rho = 2.25 / 4.5 = 0.5.
  // Kendall: 3 concordant, 1 discordant, 1 pair tied in x, 1 in y: tau-b = 2 / sqrt(5 * 5) = 0.4.
  const std::vector<double> x = {1, 2, 2, 3}, y = {1, 3, 2, 2};
  EXPECT_NEAR(Spearman(x, y), 0.5, kTol);
  EXPECT_NEAR(KendallTauB(x, y), 0.4, kTol);
}

TEST(Correlation, AverageRanksShareTiesAndKeepNaN) {
  const std::vector<double> r = AverageRanks({10, 20, 20, 5, kNaN});
  EXPECT_DOUBLE_EQ(r[0], 2.0);
  EXPECT_DOUBLE_EQ(r[1], 3.5);
  EXPECT_DOUBLE_EQ(r[2], 3.5);
  EXPECT_DOUBLE_EQ(r[3], 1.0);
  EXPECT_TRUE(std::isnan(r[4]));
}

TEST(Correlation, InfiniteScoresRankAtTheEndForRankStatistics) {
  // An unjudged sample at +inf with the worst true loss keeps the ranking perfect; Pearson skips it.
  const std::vector<double> s = {1, 2, 3, kInf}, t = {10, 20, 30, 1000};
  EXPECT_NEAR(Spearman(s, t), 1.0, kTol);
  EXPECT_NEAR(KendallTauB(s, t), 1.0, kTol);
  EXPECT_NEAR(Pearson(s, t), 1.0, kTol);
}

TEST(Correlation, KendallMatchesBruteForceOnTiedRandomData) {
  base::Rng rng(11);
  std::vector<double> x(400), y(400);
  for (size_t i = 0; i < x.size(); ++i) {
    x[i] = static_cast<double>(rng.UniformInt(12));
    y[i] = std::floor(x[i] / 2 + rng.Uniform(0, 4));
  }
  int64_t nc = 0, nd = 0, tx = 0, ty = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    for (size_t j = i + 1; j < x.size(); ++j) {
      const double a = x[i] - x[j], b = y[i] - y[j];
      if (a == 0) ++tx;
      if (b == 0) ++ty;
      if (a * b > 0) ++nc;
      if (a * b < 0) ++nd;
    }
  }
  const double n0 = 400.0 * 399.0 / 2;
  const double expected = (nc - nd) / std::sqrt((n0 - tx) * (n0 - ty));
  EXPECT_NEAR(KendallTauB(x, y), expected, 1e-12);
}

struct FixtureCase {
  std::string name;
  std::vector<double> x, y;
  nlohmann::json j;
};

std::vector<FixtureCase> LoadFixture() {
  std::ifstream f(std::string(POSEWATCH_TEST_DATA) + "/eval/rank_fixture.json");
  EXPECT_TRUE(f.good()) << "missing tests/data/eval/rank_fixture.json";
  nlohmann::json j;
  f >> j;
  std::vector<FixtureCase> cases;
  for (const auto& c : j.at("cases")) {
    FixtureCase fc;
    fc.name = c.at("name").get<std::string>();
    for (const auto& v : c.at("x")) fc.x.push_back(v.is_null() ? kNaN : v.get<double>());
    for (const auto& v : c.at("y")) fc.y.push_back(v.is_null() ? kNaN : v.get<double>());
    fc.j = c;
    cases.push_back(std::move(fc));
  }
  return cases;
}

TEST(Correlation, MatchesScipyFixtureWithTiesAndNaN) {
  const auto cases = LoadFixture();
  ASSERT_EQ(cases.size(), 4u);
  for (const FixtureCase& c : cases) {
    SCOPED_TRACE(c.name);
    EXPECT_NEAR(Pearson(c.x, c.y), c.j.at("pearson").get<double>(), 1e-12);
    EXPECT_NEAR(Spearman(c.x, c.y), c.j.at("spearman").get<double>(), 1e-12);
    EXPECT_NEAR(KendallTauB(c.x, c.y), c.j.at("kendall_tau_b").get<double>(), 1e-12);
  }
}

// ------------------------------------------------------------------------------------------------ bootstrap

TEST(Bootstrap, IntervalContainsEstimateAndIsDeterministicForASeed) {
  base::Rng rng(3);
  std::vector<double> x(200), y(200);
  for (size_t i = 0; i < x.size(); ++i) {
    x[i] = rng.Normal();
    y[i] = 0.6 * x[i] + 0.8 * rng.Normal();
  }
  BootstrapOptions o;
  o.replicates = 400;
  o.seed = 99;
  auto stat = [&](const std::vector<int64_t>& idx) { return Spearman(Take(x, idx), Take(y, idx)); };
  auto a = BootstrapCI(200, stat, o);
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  EXPECT_NEAR(a->estimate, Spearman(x, y), kTol);
  EXPECT_LT(a->lo, a->estimate);
  EXPECT_GT(a->hi, a->estimate);
  EXPECT_EQ(a->finite_replicates, 400);
  auto b = BootstrapCI(200, stat, o);
  EXPECT_EQ(a->lo, b->lo);
  EXPECT_EQ(a->hi, b->hi);
  o.threads = 3;  // replicate b always draws from Fork(b): same numbers on any thread count
  auto c = BootstrapCI(200, stat, o);
  EXPECT_EQ(a->lo, c->lo);
  EXPECT_EQ(a->hi, c->hi);
  o.seed = 100;
  auto d = BootstrapCI(200, stat, o);
  EXPECT_NE(a->lo, d->lo);
}

TEST(Bootstrap, MultiplicityFormMatchesTheExpandedResample) {
  // The bootstrap path computes the three correlations from multiplicities; it must equal the plain functions
  // on the expanded resample, ties and +inf ("unjudged = worst") included.
  base::Rng rng(21);
  const int n = 300;
  std::vector<double> px(n), rx(n), y(n);
  for (int i = 0; i < n; ++i) {
    rx[i] = std::floor(rng.Uniform(0, 30));
    y[i] = std::floor(rx[i] / 3 + rng.Uniform(0, 6));
    px[i] = rx[i];
  }
  rx[5] = rx[17] = kInf;
  px[5] = px[17] = 29.0;  // the Pearson stand-in for +inf
  const internal::WeightedCorrelations wc(px, rx, y);
  for (int rep = 0; rep < 20; ++rep) {
    base::Rng r = rng.Fork(static_cast<uint64_t>(rep));
    std::vector<int64_t> idx(n);
    std::vector<int32_t> counts(n, 0);
    for (auto& i : idx) {
      i = static_cast<int64_t>(r.UniformInt(uint64_t{n}));
      ++counts[static_cast<size_t>(i)];
    }
    double out[3];
    wc.Compute(counts, out);
    const std::vector<double> ty = Take(y, idx);
    EXPECT_NEAR(out[0], Pearson(Take(px, idx), ty), 1e-12);
    EXPECT_NEAR(out[1], Spearman(Take(rx, idx), ty), 1e-12);
    EXPECT_NEAR(out[2], KendallTauB(Take(rx, idx), ty), 1e-12);
  }
  std::vector<int32_t> two(n, 0);
  two[0] = 2;
  double out[3];
  wc.Compute(two, out);
  EXPECT_TRUE(std::isnan(out[0]) && std::isnan(out[1]) && std::isnan(out[2]));
}

TEST(Bootstrap, NaNEstimateGivesNaNInterval) {
  const std::vector<double> c(10, 1.0), y = Iota(10);
  BootstrapOptions o;
  o.replicates = 50;
  auto r = BootstrapCI(10, [&](const std::vector<int64_t>& idx) { return Pearson(Take(c, idx), Take(y, idx)); }, o);
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(std::isnan(r->estimate));
  EXPECT_TRUE(std::isnan(r->lo));
  EXPECT_TRUE(std::isnan(r->hi));
  EXPECT_EQ(r->finite_replicates, 0);
}

TEST(Bootstrap, OptionsDefaultsAreValidAndEachConstraintIsChecked) {
  EXPECT_TRUE(BootstrapOptions{}.Validate().ok());
  BootstrapOptions o;
  o.replicates = 0;
  EXPECT_EQ(o.Validate().code(), StatusCode::kInvalidArgument);
  o = {};
  o.confidence = 1.0;
  EXPECT_EQ(o.Validate().code(), StatusCode::kInvalidArgument);
  o = {};
  o.threads = -1;
  EXPECT_EQ(o.Validate().code(), StatusCode::kInvalidArgument);
  o = {};
  o.min_finite_fraction = 0.0;
  EXPECT_EQ(o.Validate().code(), StatusCode::kInvalidArgument);
  auto r = BootstrapCI(0, [](const std::vector<int64_t>&) { return 0.0; }, BootstrapOptions{});
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
}

TEST(Bootstrap, SortedQuantileInterpolatesLikeNumpy) {
  const std::vector<double> v = {1, 2, 3, 4, 5};
  EXPECT_DOUBLE_EQ(SortedQuantile(v, 0.0), 1.0);
  EXPECT_DOUBLE_EQ(SortedQuantile(v, 0.5), 3.0);
  EXPECT_DOUBLE_EQ(SortedQuantile(v, 0.1), 1.4);  // numpy.quantile([1..5], 0.1) = 1.4
  EXPECT_DOUBLE_EQ(SortedQuantile(v, 1.0), 5.0);
}

// ------------------------------------------------------------------------------------------------ failure detection

TEST(FailureDetection, PerfectRankingGivesAurocOneAuprOneAndFprZero) {
  const std::vector<double> s = {0.1, 0.2, 0.3, 0.4, 0.9, 0.95};
  const std::vector<uint8_t> f = {0, 0, 0, 0, 1, 1};
  EXPECT_DOUBLE_EQ(Auroc(s, f), 1.0);
  EXPECT_DOUBLE_EQ(Aupr(s, f), 1.0);
  EXPECT_DOUBLE_EQ(FprAtTpr(s, f, 0.95), 0.0);
}

TEST(FailureDetection, InvertedRankingGivesAurocZeroAndFprOne) {
  const std::vector<double> s = {0.9, 0.8, 0.7, 0.1};
  const std::vector<uint8_t> f = {0, 0, 0, 1};
  EXPECT_DOUBLE_EQ(Auroc(s, f), 0.0);
  EXPECT_DOUBLE_EQ(FprAtTpr(s, f, 0.95), 1.0);
  EXPECT_DOUBLE_EQ(Aupr(s, f), 0.25);  // the failure comes last: precision 1/4 at recall 1
}

TEST(FailureDetection, RandomScoresGiveAurocNearHalf) {
  base::Rng rng(5);
  std::vector<double> s(20000);
  std::vector<uint8_t> f(20000);
  for (size_t i = 0; i < s.size(); ++i) {
    s[i] = rng.Uniform();
    f[i] = rng.Bernoulli(0.3) ? 1 : 0;
  }
  EXPECT_NEAR(Auroc(s, f), 0.5, 0.02);
}

TEST(FailureDetection, ConstantScoreIsHalfAndPositiveRate) {
  const std::vector<double> s(8, 1.0);
  const std::vector<uint8_t> f = {1, 0, 0, 1, 0, 0, 0, 0};
  EXPECT_DOUBLE_EQ(Auroc(s, f), 0.5);
  EXPECT_DOUBLE_EQ(Aupr(s, f), 0.25);
  EXPECT_DOUBLE_EQ(FprAtTpr(s, f, 0.95), 1.0);
}

TEST(FailureDetection, OneClassOnlyIsNaN) {
  EXPECT_TRUE(std::isnan(Auroc({1, 2, 3}, {0, 0, 0})));
  EXPECT_TRUE(std::isnan(Aupr({1, 2, 3}, {1, 1, 1})));
  EXPECT_TRUE(std::isnan(FprAtTpr({1, 2, 3}, {1, 1, 1})));
}

TEST(FailureDetection, FprAtTprHandExample) {
  // Failures at scores 9, 7, 4 (TPR 95 % needs all three); good samples at 8, 6, 5, 1:
  // threshold 4 predicts 9, 8, 7, 6, 5, 4 positive -> FP = 3 of 4.
  const std::vector<double> s = {9, 8, 7, 6, 5, 4, 1};
  const std::vector<uint8_t> f = {1, 0, 1, 0, 0, 1, 0};
  EXPECT_DOUBLE_EQ(FprAtTpr(s, f, 0.95), 0.75);
  EXPECT_DOUBLE_EQ(FprAtTpr(s, f, 0.6), 0.25);  // 2 of 3 failures at threshold 7
  EXPECT_THROW(FprAtTpr(s, f, 0.0), std::invalid_argument);
}

TEST(FailureDetection, MatchesFixtureAurocAndAveragePrecision) {
  for (const FixtureCase& c : LoadFixture()) {
    SCOPED_TRACE(c.name);
    const double thr = c.j.at("failure_threshold").get<double>();
    std::vector<double> s;
    std::vector<uint8_t> f;
    for (size_t i = 0; i < c.x.size(); ++i) {
      if (std::isnan(c.x[i]) || std::isnan(c.y[i])) continue;
      s.push_back(c.x[i]);
      f.push_back(c.y[i] > thr ? 1 : 0);
    }
    EXPECT_NEAR(Auroc(s, f), c.j.at("auroc").get<double>(), 1e-12);
    EXPECT_NEAR(Aupr(s, f), c.j.at("aupr").get<double>(), 1e-12);
  }
}

// ------------------------------------------------------------------------------------------------ selective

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

// ------------------------------------------------------------------------------------------------ thresholds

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

// ------------------------------------------------------------------------------------------------ EvaluateMonitor

// A dataset of n samples with MPJPE and Mask IoU; IoU falls as MPJPE grows.
LossArrays MakeTruth(int n, uint64_t seed) {
  base::Rng rng(seed);
  LossArrays t;
  auto& mpjpe = t.values[LossKind::kMpjpe];
  auto& iou = t.values[LossKind::kMaskIoU];
  for (int i = 0; i < n; ++i) {
    const double e = 40.0 + 200.0 * rng.Uniform();
    mpjpe.push_back(e);
    iou.push_back(std::clamp(1.0 - e / 300.0 + rng.Normal(0, 0.05), 0.0, 1.0));
  }
  return t;
}

EvaluateOptions FastOptions() {
  EvaluateOptions o;
  o.bootstrap_replicates = 100;
  o.threads = 1;
  return o;
}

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

// ------------------------------------------------------------------------------------------------ results

EvaluationResults MakeResults(bool with_validation) {
  EvaluationResults r;
  r.options = FastOptions();
  r.options.bootstrap_replicates = 50;
  for (const char* name : {"studio", "street"}) {
    const LossArrays truth = MakeTruth(120, name[1]);
    const LossArrays val = MakeTruth(120, name[1] + 100);
    base::Rng rng(name[1]);
    auto build = [&](const LossArrays& t) {
      std::vector<MonitorArrays> ms(3);
      ms[0].name = "atom";
      ms[0].badness.assign(120, 0.0);
      ms[0].predicted = t.values;  // perfect
      ms[0].time_ms.assign(120, 8.6);
      ms[1].name = "canny";
      for (double v : t.values.at(LossKind::kMpjpe)) ms[1].badness.push_back(v + rng.Normal(0, 60));
      ms[1].time_ms.assign(120, 430.0);
      ms[2].name = "time";
      ms[2].badness.assign(120, kNaN);
      ms[2].valid.assign(120, 0);
      return ms;
    };
    const std::vector<MonitorArrays> test_ms = build(truth), val_ms = build(val);
    auto d = with_validation ? EvaluateDataset(name, truth, test_ms, r.options, &val, &val_ms)
                             : EvaluateDataset(name, truth, test_ms, r.options);
    EXPECT_TRUE(d.ok()) << d.status().ToString();
    r.datasets.push_back(std::move(d).value());
  }
  return r;
}

TEST(Results, JsonRoundTripKeepsEveryKeyAndValue) {
  const EvaluationResults r = MakeResults(true);
  const nlohmann::json j = r.ToJson();
  EXPECT_EQ(j.at("schema"), kResultsSchema);
  const nlohmann::json& loss = j.at("datasets").at(0).at("monitors").at(0).at("losses").at("mpjpe");
  for (const char* key : {"pearson", "spearman", "kendall", "auroc", "aupr", "fpr_at_tpr", "aurc", "eaurc", "ause",
                          "risk_coverage", "sparsification", "rejection", "thresholds"}) {
    EXPECT_TRUE(loss.contains(key)) << key;
  }
  // The all-invalid monitor's NaNs are nulls.
  EXPECT_TRUE(j.at("datasets").at(0).at("monitors").at(2).at("losses").at("mpjpe").at("auroc").is_null());
  auto back = EvaluationResults::FromJson(j);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->ToJson().dump(), j.dump());
  EXPECT_TRUE(std::isnan(back->datasets[0].monitors[2].losses[0].auroc));
}

TEST(Results, JsonKeepsInfinitiesAndNaNApart) {
  EvaluationResults r;
  DatasetEvaluation d;
  d.name = "street";
  MonitorEvaluation m;
  m.name = "seg";
  LossEvaluation l;
  l.kind = LossKind::kMaskIoU;
  l.rejection.worst_improvement_pct = kInf;
  ThresholdReport t;
  t.calibration.threshold = -kInf;
  l.thresholds.push_back(t);
  m.losses.push_back(l);
  d.monitors.push_back(m);
  r.datasets.push_back(d);
  const nlohmann::json j = r.ToJson();
  const nlohmann::json& jl = j["datasets"][0]["monitors"][0]["losses"]["mask_iou"];
  EXPECT_EQ(jl["rejection"]["worst_improvement_pct"], "inf");
  EXPECT_EQ(jl["thresholds"][0]["threshold"], "-inf");
  EXPECT_TRUE(jl["auroc"].is_null());
  auto back = EvaluationResults::FromJson(j);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  const LossEvaluation& bl = back->datasets[0].monitors[0].losses[0];
  EXPECT_EQ(bl.rejection.worst_improvement_pct, kInf);
  EXPECT_EQ(bl.thresholds[0].calibration.threshold, -kInf);
  EXPECT_TRUE(std::isnan(bl.auroc));
}

TEST(Results, FromJsonNamesThePathOfAMissingOrMistypedKey) {
  nlohmann::json j = MakeResults(false).ToJson();
  j["datasets"][1]["monitors"][0]["losses"]["mpjpe"].erase("aupr");
  auto r = EvaluationResults::FromJson(j);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("$.datasets[1].monitors[0].losses.mpjpe"), std::string::npos)
      << r.status().message();
  EXPECT_NE(r.status().message().find("aupr"), std::string::npos);
  nlohmann::json k = MakeResults(false).ToJson();
  k["datasets"][0]["num_samples"] = "many";
  EXPECT_NE(EvaluationResults::FromJson(k).status().message().find("expected an integer, found string"),
            std::string::npos);
  nlohmann::json s = k;
  s["schema"] = "other/2";
  EXPECT_EQ(EvaluationResults::FromJson(s).status().code(), StatusCode::kInvalidArgument);
}

TEST(Results, WriteAndReadJsonFileRoundTrip) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("posewatch_eval_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const EvaluationResults r = MakeResults(false);
  const std::string path = (dir / "results.json").string();
  ASSERT_TRUE(r.WriteJson(path).ok());
  auto back = EvaluationResults::ReadJson(path);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->ToJson().dump(), r.ToJson().dump());
  ASSERT_TRUE(base::WriteFileAtomically((dir / "bad.json").string(), "{not json").ok());
  EXPECT_EQ(EvaluationResults::ReadJson((dir / "bad.json").string()).status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(EvaluationResults::ReadJson((dir / "none.json").string()).status().code(), StatusCode::kNotFound);
  fs::remove_all(dir);
}

TEST(Results, MarkdownMarksTheBestMonitorAndLaysOutThePaperTables) {
  const EvaluationResults r = MakeResults(true);
  TableOptions layout;
  layout.display_names = {{"atom", "ATOM"}, {"canny", "CannyM"}, {"time", "TimeM"}};
  layout.ablation_monitors = {"atom", "canny"};
  const std::vector<Table> tables = r.Tables(layout);
  ASSERT_GE(tables.size(), 4u);
  EXPECT_EQ(tables[0].id, "table1");
  EXPECT_EQ(tables[1].id, "table2");
  EXPECT_EQ(tables[2].id, "table3");
  // Table I: studio MPJPE, Mask IoU, street MPJPE, Mask IoU (the losses the data has, in loss_order).
  ASSERT_EQ(tables[0].columns.size(), 4u);
  EXPECT_EQ(tables[0].columns[0].FullName(), "studio: MPJPE");
  EXPECT_EQ(tables[0].columns[1].FullName(), "studio: Mask IoU");
  const std::string md = r.TablesMarkdown(layout);
  EXPECT_NE(md.find("| ATOM | **1.00** | **1.00** | **1.00** | **1.00** |"), std::string::npos) << md;
  EXPECT_NE(md.find("| TimeM | n/a | n/a | n/a | n/a |"), std::string::npos);
  // Table III has two cells per loss plus time; the oracle row never wins.
  EXPECT_EQ(tables[2].columns.size(), 9u);
  EXPECT_EQ(tables[2].columns[0].FullName(), "studio: MPJPE avg ↓");
  EXPECT_EQ(tables[2].columns[3].FullName(), "studio: Mask IoU min ↑");
  EXPECT_NE(md.find("oracle (reject by true loss)"), std::string::npos);
  EXPECT_EQ(md.find("| oracle (reject by true loss) | **"), std::string::npos);
  EXPECT_NE(md.find("**8.60**"), std::string::npos);  // fastest monitor
  EXPECT_NE(md.find("calibrated rejection thresholds"), std::string::npos);
  EXPECT_NE(md.find("Spearman"), std::string::npos);
  TableOptions no_ablation;
  no_ablation.extended = false;
  EXPECT_EQ(r.Tables(no_ablation).size(), 2u);  // Tables I and III only
}

// ------------------------------------------------------------------------------------------------ tables

TEST(Table, BestCellsHonourDirectionTiesNaNAndReferenceRows) {
  Table t;
  t.columns = {{"", "", "r", Better::kHigher}, {"", "", "time", Better::kLower}, {"", "", "note", Better::kNone}};
  t.rows = {{"a", {NumberCell(0.461, 2), NumberCell(5, 1), TextCell("x")}, true},
            {"b", {NumberCell(0.459, 2), NumberCell(kNaN, 1), TextCell("y")}, true},
            {"c", {NumberCell(0.30, 2), NumberCell(2, 1), TextCell("z")}, true},
            {"oracle", {NumberCell(1.0, 2), NumberCell(0.1, 1), TextCell("")}, false}};
  ASSERT_TRUE(t.Validate().ok());
  const auto best = t.BestCells();
  EXPECT_TRUE(best[0][0]);   // 0.46
  EXPECT_TRUE(best[1][0]);   // 0.46 at display precision: a tie, both bold
  EXPECT_FALSE(best[2][0]);
  EXPECT_FALSE(best[3][0]);  // the oracle never competes
  EXPECT_TRUE(best[2][1]);   // lower time is better; NaN never best
  EXPECT_FALSE(best[1][1]);
  EXPECT_FALSE(best[0][2]);
}

TEST(Table, ValidateRejectsRaggedRowsAndMarkdownEscapesPipes) {
  Table t;
  t.title = "T";
  t.columns = {{"g", "", "a|b", Better::kHigher}};
  t.rows = {{"x|y", {NumberCell(1.0, 1)}, true}};
  ASSERT_TRUE(t.Validate().ok());
  const std::string md = t.ToMarkdown();
  EXPECT_NE(md.find("| x\\|y | **1.0** |"), std::string::npos) << md;
  EXPECT_NE(md.find("g: a\\|b"), std::string::npos);
  t.rows.push_back({"short", {}, true});
  EXPECT_EQ(t.Validate().code(), StatusCode::kInvalidArgument);
  EXPECT_THROW(t.ToMarkdown(), std::invalid_argument);
}

TEST(Table, FormattingPrintsNaAndNoNegativeZero) {
  EXPECT_EQ(FormatNumber(kNaN, 2), "n/a");
  EXPECT_EQ(FormatNumber(-0.001, 2), "0.00");
  EXPECT_EQ(FormatNumber(-0.5, 1), "-0.5");
  EXPECT_EQ(NumberCell(12.345, 1, "%").text, "12.3%");
  EXPECT_DOUBLE_EQ(NumberCell(12.345, 1).value, 12.3);
  EXPECT_EQ(IntervalCell(0.612, 0.55, 0.661, 2).text, "0.61 [0.55, 0.66]");
  EXPECT_EQ(IntervalCell(0.612, kNaN, kNaN, 2).text, "0.61");
}

}  // namespace
}  // namespace posewatch::eval
