// Tests of the eval module: failure detection: AUROC, AUPR, FPR at 95 % TPR.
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
#include "posewatch/eval/failure_detection.h"

namespace posewatch::eval {
namespace {

using testing::FixtureCase;
using testing::LoadFixture;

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

}  // namespace
}  // namespace posewatch::eval
