// Tests of eval/conformal.h: known answers by construction (uniform scores, perfect monitors, ties), the
// (n+1) correction at small n, empty bins, invalid outputs, and the guarantees checked by simulation.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cfloat>
#include <cmath>
#include <vector>

#include "posewatch/base/rng.h"
#include "posewatch/eval/conformal.h"
#include "posewatch/eval/guarantee.h"
#include "posewatch/eval/results.h"

namespace posewatch::eval {
namespace {

using base::StatusCode;

ConformalOptions Recall(double epsilon, SamplingUnit unit = SamplingUnit::kFrame) {
  ConformalOptions o;
  o.guarantee = GuaranteeKind::kFailureRecall;
  o.epsilon = epsilon;
  o.unit = unit;
  return o;
}

ConformalOptions Risk(double alpha, double delta, std::vector<double> grid, SamplingUnit unit = SamplingUnit::kFrame) {
  ConformalOptions o;
  o.guarantee = GuaranteeKind::kSelectiveRisk;
  o.alpha = alpha;
  o.delta = delta;
  o.grid = std::move(grid);
  o.unit = unit;
  return o;
}

std::vector<double> Grid(int points) {  // 1/points, 2/points, ..., 1
  std::vector<double> g;
  for (int j = 1; j <= points; ++j) g.push_back(static_cast<double>(j) / points);
  return g;
}

// ------------------------------------------------------------------------------------------ failure recall

TEST(ConformalRecall, UniformFailureScoresGiveTheExactQuantile) {
  // 99 failures with scores 1..99, epsilon 0.1: k = floor(0.1 * 100) = 10, accept iff score < 10.
  std::vector<double> s;
  for (int i = 1; i <= 99; ++i) s.push_back(i);
  const std::vector<uint8_t> f(s.size(), 1);
  auto t = CalibrateConformal(s, f, {}, Recall(0.1));
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  EXPECT_FALSE(t->fallback);
  EXPECT_EQ(t->max_score, std::nextafter(10.0, -INFINITY));
  EXPECT_EQ(t->num_units, 99);
  EXPECT_DOUBLE_EQ(t->failure_miss_rate, 9.0 / 99.0);
  EXPECT_NE(t->guarantee.find("99 calibration failures"), std::string::npos) << t->guarantee;
}

TEST(ConformalRecall, SmallNAppliesTheNPlusOneCorrection) {
  // epsilon 0.1 needs n >= 9 failures: with 8, floor(0.1 * 9) = 0 and nothing finite is justified.
  std::vector<double> s = {1, 2, 3, 4, 5, 6, 7, 8};
  std::vector<uint8_t> f(s.size(), 1);
  auto t8 = CalibrateConformal(s, f, {}, Recall(0.1));
  ASSERT_TRUE(t8.ok());
  EXPECT_TRUE(t8->fallback);
  EXPECT_EQ(t8->max_score, -INFINITY);
  EXPECT_NE(t8->fallback_reason.find("needs at least 9"), std::string::npos) << t8->fallback_reason;
  EXPECT_DOUBLE_EQ(t8->coverage, 0.0);
  // With 9, k = floor(0.1 * 10) = 1: accept below the smallest failure score.
  s.push_back(9);
  f.push_back(1);
  auto t9 = CalibrateConformal(s, f, {}, Recall(0.1));
  ASSERT_TRUE(t9.ok());
  EXPECT_FALSE(t9->fallback);
  EXPECT_EQ(t9->max_score, std::nextafter(1.0, -INFINITY));
  std::vector<double> s19;
  for (int i = 1; i <= 19; ++i) s19.push_back(i);
  auto t19 = CalibrateConformal(s19, std::vector<uint8_t>(19, 1), {}, Recall(0.1));
  ASSERT_TRUE(t19.ok());
  EXPECT_EQ(t19->max_score, std::nextafter(2.0, -INFINITY));  // k = floor(0.1 * 20) = 2: 1 of 19 accepted
  // 18 failures: floor(0.1 * 19) = 1 only.
  s19.pop_back();
  auto t18 = CalibrateConformal(s19, std::vector<uint8_t>(18, 1), {}, Recall(0.1));
  ASSERT_TRUE(t18.ok());
  EXPECT_EQ(t18->max_score, std::nextafter(1.0, -INFINITY));
}

TEST(ConformalRecall, PerfectMonitorKeepsEveryGoodOutput) {
  // Good outputs score in [0, 1), failures in [2, 3): every good output is below every failure.
  base::Rng rng(7);
  std::vector<double> s;
  std::vector<uint8_t> f;
  for (int i = 0; i < 300; ++i) {
    s.push_back(rng.Uniform());
    f.push_back(0);
  }
  for (int i = 0; i < 50; ++i) {
    s.push_back(2.0 + rng.Uniform());
    f.push_back(1);
  }
  auto t = CalibrateConformal(s, f, {}, Recall(0.1));
  ASSERT_TRUE(t.ok());
  EXPECT_DOUBLE_EQ(t->good_coverage, 1.0);
  EXPECT_LE(t->failure_miss_rate, 0.1);
}

TEST(ConformalRecall, TiedScoresAreRejectedTogether) {
  // 20 failures all at score 5 and good outputs at 5 too: k = floor(0.1 * 21) = 2, accept iff score < 5.
  std::vector<double> s(20, 5.0);
  std::vector<uint8_t> f(20, 1);
  s.insert(s.end(), {5.0, 5.0, 4.0});
  f.insert(f.end(), {0, 0, 0});
  auto t = CalibrateConformal(s, f, {}, Recall(0.1));
  ASSERT_TRUE(t.ok());
  EXPECT_LT(t->max_score, 5.0);
  EXPECT_GE(t->max_score, 4.0);
  EXPECT_DOUBLE_EQ(t->failure_miss_rate, 0.0);
  EXPECT_DOUBLE_EQ(t->good_coverage, 1.0 / 3.0);
}

TEST(ConformalRecall, InvalidOutputsAreRejectedAndNeverAccepted) {
  // Failures 1..19 plus 10 failures the monitor could not judge (NaN): those count as caught.
  std::vector<double> s;
  for (int i = 1; i <= 19; ++i) s.push_back(i);
  for (int i = 0; i < 10; ++i) s.push_back(NAN);
  std::vector<uint8_t> f(s.size(), 1);
  s.push_back(NAN);  // an unjudged good output
  f.push_back(0);
  auto t = CalibrateConformal(s, f, {}, Recall(0.1));
  ASSERT_TRUE(t.ok());
  // n = 29, k = 3: accept iff score < 3.
  EXPECT_EQ(t->max_score, std::nextafter(3.0, -INFINITY));
  EXPECT_DOUBLE_EQ(t->good_coverage, 0.0);
  EXPECT_DOUBLE_EQ(t->failure_miss_rate, 2.0 / 29.0);
}

TEST(ConformalRecall, FailuresNoFiniteThresholdAcceptsLeaveEveryJudgedOutputAccepted) {
  // All 3 failures score +inf (rejected by every rule): the most permissive finite rule is safe.
  std::vector<double> s = {INFINITY, INFINITY, INFINITY, 1.0, 2.0};
  std::vector<uint8_t> f = {1, 1, 1, 0, 0};
  auto t = CalibrateConformal(s, f, {}, Recall(0.5));
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->max_score, DBL_MAX);
  EXPECT_DOUBLE_EQ(t->good_coverage, 1.0);
}

TEST(ConformalRecall, MissRateAveragesToEpsilonOverCalibrationDraws) {
  // Uniform failure scores, n = 49, epsilon 0.1: k = 5, so the expected miss rate of a new failure is exactly
  // k/(n+1) = 0.1 (the miss probability given the draw is U_(5), whose mean is 5/50).
  base::Rng rng(20200920);
  const int trials = 4000;
  double sum = 0.0;
  for (int trial = 0; trial < trials; ++trial) {
    std::vector<double> s(49);
    for (double& v : s) v = rng.Uniform();
    auto t = CalibrateConformal(s, std::vector<uint8_t>(49, 1), {}, Recall(0.1));
    ASSERT_TRUE(t.ok());
    sum += std::clamp(t->max_score, 0.0, 1.0);  // P(U <= max_score) for a new uniform failure
  }
  const double mean = sum / trials;
  // Standard error of the mean of U_(5) of 49: sqrt(0.1 * 0.9 / 51) / sqrt(4000) = 6.6e-4; 5 sigma.
  EXPECT_NEAR(mean, 0.1, 0.0035);
}

TEST(ConformalRecall, SingletonSequencesGiveTheFrameRule) {
  base::Rng rng(3);
  std::vector<double> s;
  std::vector<uint8_t> f;
  std::vector<int64_t> seq;
  for (int i = 0; i < 200; ++i) {
    s.push_back(rng.Uniform());
    f.push_back(rng.Bernoulli(0.3));
    seq.push_back(1000 + i);
  }
  auto frame = CalibrateConformal(s, f, seq, Recall(0.1, SamplingUnit::kFrame));
  auto sequence = CalibrateConformal(s, f, seq, Recall(0.1, SamplingUnit::kSequence));
  ASSERT_TRUE(frame.ok() && sequence.ok());
  EXPECT_EQ(frame->max_score, sequence->max_score);
  EXPECT_EQ(frame->num_units, sequence->num_units);
}

TEST(ConformalRecall, SequenceUnitWeighsEachSequenceEqually) {
  // Sequence A: 10 failures scored 1..10; sequences B..J (9 of them): one failure each scored 100.
  // n = 10 failing sequences, epsilon 0.2: feasible iff Σ_s L_s(c) + 1 <= 0.2 * 11 = 2.2, i.e. Σ L <= 1.2.
  // Accepting all of A's failures costs L_A = 1; the next candidate (100) would add B..J: infeasible.
  std::vector<double> s;
  std::vector<uint8_t> f;
  std::vector<int64_t> seq;
  for (int i = 1; i <= 10; ++i) {
    s.push_back(i);
    f.push_back(1);
    seq.push_back(0);
  }
  for (int k = 1; k <= 9; ++k) {
    s.push_back(100);
    f.push_back(1);
    seq.push_back(k);
  }
  auto t = CalibrateConformal(s, f, seq, Recall(0.2, SamplingUnit::kSequence));
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->num_units, 10);
  EXPECT_EQ(t->max_score, std::nextafter(100.0, -INFINITY));
  // The frame rule with 19 failures and k = floor(0.2 * 20) = 4 accepts only scores below 4.
  auto fr = CalibrateConformal(s, f, seq, Recall(0.2, SamplingUnit::kFrame));
  ASSERT_TRUE(fr.ok());
  EXPECT_EQ(fr->max_score, std::nextafter(4.0, -INFINITY));
}

TEST(ConformalRecall, OneFramePerSequenceUsesOneSamplePerSequence) {
  std::vector<double> s;
  std::vector<uint8_t> f;
  std::vector<int64_t> seq;
  for (int q = 0; q < 30; ++q) {
    for (int j = 0; j < 5; ++j) {
      s.push_back(q + 0.1 * j);
      f.push_back(1);
      seq.push_back(q);
    }
  }
  auto t = CalibrateConformal(s, f, seq, Recall(0.1, SamplingUnit::kOneFramePerSequence));
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->num_samples, 30);
  EXPECT_EQ(t->num_units, 30);
  // k = floor(0.1 * 31) = 3: accept below the 3rd smallest picked score, which lies in sequence 2.
  EXPECT_GT(t->max_score, 1.9);
  EXPECT_LT(t->max_score, 2.5);
  EXPECT_NE(t->guarantee.find("one random frame per sequence"), std::string::npos);
}

// ------------------------------------------------------------------------------------------ selective risk

TEST(ConformalRisk, PerfectMonitorKeepsEveryGoodOutput) {
  // Good in [0, 0.5), failures in [0.6, 1): the grid point 0.6 accepts every good output and no failure.
  base::Rng rng(11);
  std::vector<double> s;
  std::vector<uint8_t> f;
  for (int i = 0; i < 400; ++i) {
    s.push_back(0.5 * rng.Uniform());
    f.push_back(0);
  }
  for (int i = 0; i < 100; ++i) {
    s.push_back(0.6 + 0.4 * rng.Uniform());
    f.push_back(1);
  }
  auto t = CalibrateConformal(s, f, {}, Risk(0.05, 0.1, {0.25, 0.5, 0.55, 0.6, 0.8, 1.0}));
  ASSERT_TRUE(t.ok());
  EXPECT_FALSE(t->fallback);
  EXPECT_EQ(t->max_score, 0.6);
  EXPECT_DOUBLE_EQ(t->good_coverage, 1.0);
  EXPECT_LE(t->selective_risk, 0.05);
  EXPECT_LE(t->p_value, 0.1);
}

TEST(ConformalRisk, ViolationRateStaysBelowDeltaOverCalibrationDraws) {
  // Score U ~ uniform, P(failure | U = u) = u: the risk of "accept iff U <= λ" is λ/2, so λ* = 2·alpha.
  const double alpha = 0.2, delta = 0.1;
  base::Rng rng(5);
  const int trials = 1000;
  int violations = 0;
  double mean_lambda = 0.0;
  for (int trial = 0; trial < trials; ++trial) {
    std::vector<double> s(300);
    std::vector<uint8_t> f(300);
    for (size_t i = 0; i < s.size(); ++i) {
      s[i] = rng.Uniform();
      f[i] = rng.Bernoulli(s[i]);
    }
    // Grid 0.10, 0.11, ..., 1: starts where ~30 accepted samples give the test power.
    std::vector<double> grid;
    for (int j = 10; j <= 100; ++j) grid.push_back(j / 100.0);
    auto t = CalibrateConformal(s, f, {}, Risk(alpha, delta, grid));
    ASSERT_TRUE(t.ok());
    const double lambda = std::max(0.0, std::min(1.0, t->max_score));
    mean_lambda += lambda / trials;
    if (lambda / 2.0 > alpha + 1e-12) ++violations;
  }
  // Binomial(1000, <= 0.1): 3 sigma above 0.1 is 0.128.
  EXPECT_LE(violations / double(trials), delta + 0.028);
  EXPECT_GT(mean_lambda, 0.15);  // not vacuous
  EXPECT_LE(mean_lambda, 0.4);
}

TEST(ConformalRisk, NoCertifiedThresholdFallsBackToRejectAll) {
  // Every output is a failure: no grid point can be certified.
  std::vector<double> s = {0.1, 0.2, 0.3, 0.4};
  auto t = CalibrateConformal(s, std::vector<uint8_t>(4, 1), {}, Risk(0.05, 0.1, Grid(10)));
  ASSERT_TRUE(t.ok());
  EXPECT_TRUE(t->fallback);
  EXPECT_EQ(t->max_score, -INFINITY);
  EXPECT_DOUBLE_EQ(t->coverage, 0.0);
  EXPECT_NE(t->guarantee.find("fallback: reject all"), std::string::npos);
}

TEST(ConformalRisk, FixedSequenceStopsAtTheFirstUncertifiedPoint) {
  // 200 good outputs at 0.1, 200 failures at 0.5, 1000 good at 0.9: λ = 0.3 is certified, λ = 0.7 is not
  // (risk 1/2), so λ = 1.0 is never tested although its risk, 1/7 < 0.2, could be certified.
  std::vector<double> s;
  std::vector<uint8_t> f;
  for (int i = 0; i < 200; ++i) s.push_back(0.1), f.push_back(0);
  for (int i = 0; i < 200; ++i) s.push_back(0.5), f.push_back(1);
  for (int i = 0; i < 1000; ++i) s.push_back(0.9), f.push_back(0);
  auto t = CalibrateConformal(s, f, {}, Risk(0.2, 0.1, {0.3, 0.7, 1.0}));
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->max_score, 0.3);
}

TEST(ConformalRisk, SequenceUnitUsesOneValuePerSequence) {
  // 60 sequences of 10 frames; in each, frames scored 0..0.9, the two worst are failures.
  std::vector<double> s;
  std::vector<uint8_t> f;
  std::vector<int64_t> seq;
  for (int q = 0; q < 60; ++q) {
    for (int j = 0; j < 10; ++j) {
      s.push_back(0.1 * j);
      f.push_back(j >= 8);
      seq.push_back(q);
    }
  }
  auto t = CalibrateConformal(s, f, seq, Risk(0.1, 0.1, {0.75, 0.85, 0.95}, SamplingUnit::kSequence));
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->num_units, 60);
  // λ = 0.75 keeps 8 good frames per sequence: Y_s = 0.02 < alpha, the betting capital grows to well over 1/δ
  // (Hoeffding–Bentkus: p = exp(−60·kl(0.02, 0.1)) = 0.046, also <= 0.1); λ = 0.85 has risk 1/9 > 0.1
  // (Y_s = 0.11 > alpha): the capital only shrinks, p = 1, stop.
  EXPECT_EQ(t->max_score, 0.75);
  EXPECT_NE(t->guarantee.find("60 calibration sequences"), std::string::npos);
  ConformalOptions hb = Risk(0.1, 0.1, {0.75, 0.85, 0.95}, SamplingUnit::kSequence);
  hb.sequence_p_value = SequencePValue::kHoeffdingBentkus;
  auto th = CalibrateConformal(s, f, seq, hb);
  ASSERT_TRUE(th.ok());
  EXPECT_EQ(th->max_score, 0.75);
  EXPECT_NEAR(th->p_value, std::exp(-60 * (0.02 * std::log(0.2) + 0.98 * std::log(0.98 / 0.9))), 1e-9);
}

TEST(ConformalRisk, BettingPValueRejectsOnlyBelowAlpha) {
  EXPECT_LT(BettingPValue(std::vector<double>(100, 0.02), 0.1, 0.1), 0.01);
  EXPECT_EQ(BettingPValue(std::vector<double>(100, 0.2), 0.1, 0.1), 1.0);
  EXPECT_EQ(BettingPValue({}, 0.1, 0.1), 1.0);
  // Validity by simulation: Y ~ Bernoulli(alpha) (the null's boundary): P(p <= 0.1) <= 0.1.
  base::Rng rng(17);
  int rejections = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    std::vector<double> y(50);
    for (double& v : y) v = rng.Bernoulli(0.1) ? 1.0 : 0.0;
    rejections += BettingPValue(y, 0.1, 0.1) <= 0.1;
  }
  EXPECT_LE(rejections / 2000.0, 0.1 + 0.02);  // 3 sd of the share
}

TEST(ConformalRisk, BinomialAndHoeffdingBentkusKnownValues) {
  EXPECT_NEAR(BinomialCdf(5, 10, 0.5), 638.0 / 1024.0, 1e-12);
  EXPECT_NEAR(BinomialCdf(0, 45, 0.05), std::pow(0.95, 45), 1e-12);
  EXPECT_EQ(BinomialCdf(-1, 10, 0.5), 0.0);
  EXPECT_EQ(BinomialCdf(10, 10, 0.5), 1.0);
  // Mean 0: Hoeffding gives (1 − alpha)^n, Bentkus e·(1 − alpha)^n.
  EXPECT_NEAR(HoeffdingBentkusPValue(0.0, 50, 0.1), std::pow(0.9, 50), 1e-12);
  EXPECT_EQ(HoeffdingBentkusPValue(0.2, 50, 0.1), 1.0);  // mean above alpha: no evidence
}

TEST(ConformalRisk, QuantileGridStartsWhereZeroFailuresCouldBeSignificant) {
  std::vector<double> ref;
  for (int i = 1; i <= 1000; ++i) ref.push_back(i);
  ref.push_back(NAN);
  // alpha 0.05, delta 0.1: m_min = ceil(ln 0.1 / ln 0.95) = 45; with n = 900 frames, 2 · 45/900 = 0.1.
  ConformalOptions o = Risk(0.05, 0.1, {1.0}, SamplingUnit::kFrame);
  EXPECT_DOUBLE_EQ(GridStart(o, 900, 30), 0.1);
  o.unit = SamplingUnit::kOneFramePerSequence;
  EXPECT_DOUBLE_EQ(GridStart(o, 900, 180), 0.5);
  EXPECT_DOUBLE_EQ(GridStart(o, 900, 60), 1.0);  // capped
  o.unit = SamplingUnit::kSequence;
  o.alpha = 0.2;
  EXPECT_NEAR(GridStart(o, 450, 100), 2 * (std::pow(10.0, 0.01) - 1.0) / (0.75 / 0.8 * 0.2), 1e-12);
  const std::vector<double> g = QuantileGrid(ref, 10, 0.1);
  ASSERT_GE(g.size(), 3u);
  EXPECT_EQ(g.front(), 100.0);
  EXPECT_EQ(g[g.size() - 2], 1000.0);
  EXPECT_EQ(g.back(), DBL_MAX);
  for (size_t i = 1; i < g.size(); ++i) EXPECT_GT(g[i], g[i - 1]);
  EXPECT_TRUE(QuantileGrid({NAN}, 10, 0.1).empty());
}

// ------------------------------------------------------------------------------------------ Mondrian

TEST(ConformalMondrian, EachBinGetsItsOwnThresholdAndEmptyBinsRejectAll) {
  // Bin 0: failures scored 1..99; bin 1: failures scored 101..199; bin 2: no sample.
  std::vector<double> s;
  std::vector<uint8_t> f;
  std::vector<int> bin;
  for (int i = 1; i <= 99; ++i) s.push_back(i), f.push_back(1), bin.push_back(0);
  for (int i = 1; i <= 99; ++i) s.push_back(100 + i), f.push_back(1), bin.push_back(1);
  s.push_back(5), f.push_back(0), bin.push_back(-1);  // in no bin: left out
  MondrianOptions o;
  o.conformal = Recall(0.1);
  auto t = CalibrateMondrian(s, f, {}, bin, 3, o);
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  ASSERT_EQ(t->size(), 3u);
  EXPECT_EQ((*t)[0].max_score, std::nextafter(10.0, -INFINITY));
  EXPECT_EQ((*t)[1].max_score, std::nextafter(110.0, -INFINITY));
  EXPECT_TRUE((*t)[2].fallback);
  EXPECT_EQ((*t)[2].max_score, -INFINITY);
  EXPECT_EQ((*t)[2].fallback_reason, "no calibration sample in this bin");
  EXPECT_EQ((*t)[0].num_samples, 99);
}

TEST(ConformalMondrian, RejectsOutOfRangeBinsAndLengthMismatch) {
  MondrianOptions o;
  o.conformal = Recall(0.1);
  auto bad_bin = CalibrateMondrian({1, 2}, {1, 1}, {}, {0, 3}, 2, o);
  ASSERT_FALSE(bad_bin.ok());
  EXPECT_EQ(bad_bin.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(bad_bin.status().message().find("bin[1] = 3"), std::string::npos);
  auto bad_len = CalibrateMondrian({1, 2}, {1, 1}, {}, {0}, 2, o);
  EXPECT_EQ(bad_len.status().code(), StatusCode::kInvalidArgument);
  auto no_bins = CalibrateMondrian({1}, {1}, {}, {0}, 0, o);
  EXPECT_EQ(no_bins.status().code(), StatusCode::kInvalidArgument);
}

// ------------------------------------------------------------------------------------------ options, joint

TEST(ConformalOptions, DefaultsAreValidAndEachConstraintIsChecked) {
  EXPECT_TRUE(ConformalOptions{}.Validate().ok());
  auto code = [](auto edit) {
    ConformalOptions o;
    edit(o);
    return o.Validate().code();
  };
  EXPECT_EQ(code([](auto& o) { o.epsilon = 0.0; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.epsilon = 1.0; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.guarantee = GuaranteeKind::kSelectiveRisk; }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o = Risk(0.0, 0.1, {1.0}); }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o = Risk(0.1, 1.0, {1.0}); }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o = Risk(0.1, 0.1, {1.0, NAN}); }), StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o = Risk(0.1, 0.1, {1.0}); }), StatusCode::kOk);
  auto mismatch = CalibrateConformal({1, 2}, {1}, {}, Recall(0.1));
  EXPECT_EQ(mismatch.status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(*GuaranteeKindFromString("selective-risk"), GuaranteeKind::kSelectiveRisk);
  EXPECT_EQ(*SamplingUnitFromString("one_per_sequence"), SamplingUnit::kOneFramePerSequence);
  EXPECT_EQ(SamplingUnitFromString("clip").status().code(), StatusCode::kInvalidArgument);
}

TEST(JointScore, MonitorThresholdsReproduceTheJointRule) {
  base::Rng rng(9);
  std::vector<std::vector<double>> ref(3), bad(3);
  for (int j = 0; j < 3; ++j) {
    for (int i = 0; i < 97 + j; ++i) ref[static_cast<size_t>(j)].push_back(rng.Normal() * (j + 1));
    for (int i = 0; i < 500; ++i) bad[static_cast<size_t>(j)].push_back(rng.Normal() * (j + 1) * 1.3);
  }
  bad[1][7] = NAN;  // one invalid output of monitor 1: rejected by both forms
  auto joint = JointScore::Create(ref);
  ASSERT_TRUE(joint.ok());
  const std::vector<double> score = joint->Scores(bad);
  EXPECT_EQ(score[7], INFINITY);
  for (double t : {-0.1, 0.0, 0.013, 0.25, 0.5, 0.77, 0.999, 1.0}) {
    const std::vector<double> thr = joint->MonitorThresholds(t);
    for (size_t i = 0; i < score.size(); ++i) {
      bool all = true;
      for (int j = 0; j < 3; ++j) all = all && bad[static_cast<size_t>(j)][i] <= thr[static_cast<size_t>(j)];
      EXPECT_EQ(score[i] <= t, all) << "t " << t << " sample " << i;
    }
  }
  EXPECT_EQ(JointScore::Create({{NAN}}).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(JointScore::Create({}).status().code(), StatusCode::kInvalidArgument);
}

// ------------------------------------------------------------------------------------------ rules, evaluation

// `sequences` sequences of 10 frames: a per-sequence difficulty shared by its frames (so frames are not
// independent), failure when the frame's difficulty > 1; monitor j sees the difficulty with noise sd 0.5·(j+1).
CalibrationPool MakePool(int monitors, int first_seq, int sequences, uint64_t seed) {
  base::Rng rng(seed);
  CalibrationPool p;
  p.badness.resize(static_cast<size_t>(monitors));
  for (int j = 0; j < monitors; ++j) p.monitors.push_back("m" + std::to_string(j));
  for (int s = 0; s < sequences; ++s) {
    const double seq_difficulty = rng.Normal();
    for (int f = 0; f < 10; ++f) {
      const double d = seq_difficulty + 0.5 * rng.Normal();
      p.failure.push_back(d > 1.0 ? 1 : 0);
      for (int j = 0; j < monitors; ++j) p.badness[static_cast<size_t>(j)].push_back(d + 0.5 * (j + 1) * rng.Normal());
      p.sequence.push_back(first_seq + s);
      p.bin.push_back(f < 5 ? 0 : 1);
    }
  }
  return p;
}

TEST(CalibrateRule, SingleMonitorEqualsCalibrateConformalOnItsBadness) {
  const CalibrationPool cal = MakePool(1, 0, 80, 1), ref = MakePool(1, 1000, 80, 2);
  RuleOptions ro;
  ro.mondrian.conformal = Recall(0.1, SamplingUnit::kSequence);
  auto rule = CalibrateRule(cal, ref, ro);
  ASSERT_TRUE(rule.ok()) << rule.status().ToString();
  std::vector<int> all_zero(cal.failure.size(), 0);
  CalibrationPool one_bin = cal;
  one_bin.bin = all_zero;
  rule = CalibrateRule(one_bin, ref, ro);
  ASSERT_TRUE(rule.ok());
  auto direct = CalibrateConformal(cal.badness[0], cal.failure, cal.sequence, ro.mondrian.conformal);
  ASSERT_TRUE(direct.ok());
  EXPECT_EQ(rule->max_badness[0][0], direct->max_score);
  EXPECT_FALSE(rule->joint);
}

TEST(CalibrateRule, JointRuleAcceptsExactlyWhereTheJointScoreDoesAndPerBin) {
  const CalibrationPool cal = MakePool(3, 0, 100, 3), ref = MakePool(3, 1000, 100, 4), test = MakePool(3, 2000, 100, 5);
  RuleOptions ro;
  ro.mondrian.conformal = Risk(0.1, 0.1, {});
  ro.num_bins = 2;
  auto rule = CalibrateRule(cal, ref, ro);
  ASSERT_TRUE(rule.ok()) << rule.status().ToString();
  EXPECT_TRUE(rule->joint);
  ASSERT_EQ(rule->max_badness.size(), 2u);
  auto joint = JointScore::Create(ref.badness);
  ASSERT_TRUE(joint.ok());
  const std::vector<double> s = joint->Scores(test.badness);
  const std::vector<uint8_t> acc = rule->Accepts(test.badness, test.bin);
  for (size_t i = 0; i < s.size(); ++i) {
    EXPECT_EQ(acc[i] != 0, s[i] <= rule->bins[static_cast<size_t>(test.bin[i])].max_score) << i;
  }
  EXPECT_EQ(RuleOptions{}.Validate().code(), StatusCode::kOk);
  RuleOptions bad = ro;
  bad.num_bins = 0;
  EXPECT_EQ(CalibrateRule(cal, ref, bad).status().code(), StatusCode::kInvalidArgument);
  CalibrationPool other = ref;
  other.monitors[0] = "x";
  EXPECT_EQ(CalibrateRule(cal, other, ro).status().code(), StatusCode::kInvalidArgument);
}

TEST(EvaluateGuarantee, FailureRecallHoldsOnAverageOverPartitionsAndTheOracleKeepsMore) {
  const CalibrationPool val = MakePool(1, 0, 60, 6), test = MakePool(1, 60, 240, 7), ref = MakePool(1, 1000, 300, 8);
  // The oracle: badness = the failure itself plus a little order (a monitor that knows the truth).
  CalibrationPool oval = val, otest = test;
  for (size_t i = 0; i < oval.failure.size(); ++i) oval.badness[0][i] = oval.failure[i] + 0.001 * (i % 7);
  for (size_t i = 0; i < otest.failure.size(); ++i) otest.badness[0][i] = otest.failure[i] + 0.001 * (i % 7);
  RuleOptions ro;
  ro.mondrian.conformal = Recall(0.1, SamplingUnit::kSequence);
  ro.num_bins = 2;
  GuaranteeOptions go;
  go.bin_labels = {"early", "late"};
  auto g = EvaluateGuarantee(val, test, ref, ro, go, &oval, &otest);
  ASSERT_TRUE(g.ok()) << g.status().ToString();
  EXPECT_EQ(g->rule, "m0");
  EXPECT_EQ(g->overall.partitions, 200);
  ASSERT_EQ(g->bins.size(), 2u);
  EXPECT_EQ(g->bins[1].label, "late");
  // E[share of a failing sequence's failures accepted] <= 0.1 per bin; the frame-pooled share tracks it.
  for (const GuaranteeStats& s : g->bins) {
    EXPECT_LE(s.mean_achieved, 0.1 + 0.03) << s.label;
    EXPECT_GT(s.mean_coverage, 0.2) << s.label;  // not the vacuous reject-all
    EXPECT_GE(s.oracle_mean_coverage, s.mean_coverage) << s.label;
  }
  EXPECT_FALSE(std::isnan(g->overall.test.achieved));
  EXPECT_NE(g->guarantee.find("sequences"), std::string::npos);
}

TEST(EvaluateGuarantee, SelectiveRiskViolatesInAtMostDeltaOfThePartitions) {
  const CalibrationPool val = MakePool(1, 0, 100, 9), test = MakePool(1, 100, 400, 10), ref = MakePool(1, 1000, 300, 11);
  RuleOptions ro;
  ro.mondrian.conformal = Risk(0.1, 0.1, {}, SamplingUnit::kSequence);
  GuaranteeOptions go;
  auto g = EvaluateGuarantee(val, test, ref, ro, go);
  ASSERT_TRUE(g.ok()) << g.status().ToString();
  EXPECT_TRUE(g->bins.empty());
  EXPECT_EQ(g->overall.partitions, 200);
  // P(risk > alpha) <= delta is about the population; a partition measures the risk on its 400 test sequences,
  // whose noise can only add violations, so the share is checked against delta + 3 sd of a binomial share
  // over 200 partitions (sqrt(0.1 · 0.9 / 200) = 0.021): 0.164. The bound itself, on a population, is
  // ConformalRisk.SequenceUnitBoundHoldsWithProbabilityOneMinusDeltaOnThePopulation (measured here: 0.5-4.5 %
  // of the partitions violate over 10 seeds).
  EXPECT_LE(g->overall.share_violating, 0.1 + 0.064);
  EXPECT_GT(g->overall.mean_coverage, 0.3);
  EXPECT_LE(g->overall.mean_achieved, 0.1);
  GuaranteeOptions bad;
  bad.calibration_fraction = 1.0;
  EXPECT_EQ(EvaluateGuarantee(val, test, ref, ro, bad).status().code(), StatusCode::kInvalidArgument);
}

TEST(ConformalRisk, SequenceUnitBoundHoldsWithProbabilityOneMinusDeltaOnThePopulation) {
  // The guarantee itself, without the finite test set of EvaluateGuarantee's partitions: independent
  // calibration draws of 100 sequences, each rule's risk measured on a 5 000-sequence population (sd of that
  // estimate ~0.004), and P(risk > alpha) over the draws must be <= delta.
  const double alpha = 0.1, delta = 0.1;
  const CalibrationPool ref = MakePool(1, 1000, 300, 11), population = MakePool(1, 0, 5000, 777);
  RuleOptions ro;
  ro.mondrian.conformal = Risk(alpha, delta, {}, SamplingUnit::kSequence);
  const int trials = 200;
  int violations = 0;
  double mean_coverage = 0.0;
  for (int trial = 0; trial < trials; ++trial) {
    auto rule = CalibrateRule(MakePool(1, 0, 100, 5000 + static_cast<uint64_t>(trial)), ref, ro);
    ASSERT_TRUE(rule.ok()) << rule.status().ToString();
    const GuaranteeOutcome o = MeasureOutcome(rule->Accepts(population.badness, population.bin), population.failure,
                                              population.bin, -1, GuaranteeKind::kSelectiveRisk);
    violations += o.achieved > alpha;
    mean_coverage += o.coverage / trials;
  }
  // Binomial(200, <= 0.1): 3 sd above 0.1 is 0.164 (P(exceed) < 0.2 % when the true rate is exactly delta).
  EXPECT_LE(violations / double(trials), delta + 3.0 * std::sqrt(delta * (1.0 - delta) / trials));
  EXPECT_GT(mean_coverage, 0.3);  // not vacuous (the best threshold on the population keeps 89 % at risk alpha)
}

TEST(EvaluationResults, GuaranteesRoundTripThroughJson) {
  EvaluationResults r;
  DatasetEvaluation d;
  d.name = "studio";
  GuaranteeEvaluation g;
  g.rule = "canny+time";
  g.kind = GuaranteeKind::kSelectiveRisk;
  g.unit = SamplingUnit::kOneFramePerSequence;
  g.target = 0.05;
  g.delta = 0.1;
  g.guarantee = "words";
  g.overall.label = "all";
  g.overall.test.achieved = 0.04;
  g.overall.partitions = 200;
  g.overall.share_violating = 0.07;
  GuaranteeStats b;
  b.label = "box height [0, 80) px";
  b.fallback = true;
  g.bins.push_back(b);
  d.guarantees.push_back(g);
  r.datasets.push_back(d);
  auto back = EvaluationResults::FromJson(r.ToJson());
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ASSERT_EQ(back->datasets[0].guarantees.size(), 1u);
  const GuaranteeEvaluation& h = back->datasets[0].guarantees[0];
  EXPECT_EQ(h.rule, "canny+time");
  EXPECT_EQ(h.kind, GuaranteeKind::kSelectiveRisk);
  EXPECT_EQ(h.unit, SamplingUnit::kOneFramePerSequence);
  EXPECT_DOUBLE_EQ(h.overall.test.achieved, 0.04);
  EXPECT_DOUBLE_EQ(h.overall.share_violating, 0.07);
  ASSERT_EQ(h.bins.size(), 1u);
  EXPECT_TRUE(h.bins[0].fallback);
  EXPECT_TRUE(std::isnan(h.bins[0].mean_achieved));
  // The guarantee table lists the rule and its bin.
  const std::string md = r.TablesMarkdown();
  EXPECT_NE(md.find("calibrated rejection with a guarantee"), std::string::npos);
  EXPECT_NE(md.find("canny+time · box height [0, 80) px"), std::string::npos);
}

}  // namespace
}  // namespace posewatch::eval
