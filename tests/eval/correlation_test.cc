// Tests of the eval module: Pearson / Spearman / Kendall (known answers and the scipy fixture tests/fixtures/eval/rank_fixture.json, made by tests/fixtures/eval/make_rank_fixture.py) and the paired bootstrap.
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
#include "eval/weighted_correlations.h"

namespace posewatch::eval {
namespace {

using base::StatusCode;
using testing::Iota;
using testing::FixtureCase;
using testing::LoadFixture;
using testing::kTol;
using testing::Negated;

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

}  // namespace
}  // namespace posewatch::eval
