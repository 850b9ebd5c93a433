#include <gtest/gtest.h>

#include "posewatch/video/assignment.h"
#include "posewatch/video/box.h"

#include <algorithm>
#include <numeric>
#include <random>

namespace posewatch::video {
namespace {

TEST(BoxIoU, KnownAnswerForHalfOverlappingSquares) {
  // [0,10)x[0,10) and [5,15)x[0,10): intersection 50, union 150.
  EXPECT_DOUBLE_EQ(BoxIoU({0, 0, 10, 10}, {5, 0, 10, 10}), 50.0 / 150.0);
  EXPECT_DOUBLE_EQ(BoxIoU({0, 0, 10, 10}, {0, 0, 10, 10}), 1.0);
  EXPECT_EQ(BoxIoU({0, 0, 10, 10}, {20, 0, 10, 10}), 0.0);
  EXPECT_EQ(BoxIoU({0, 0, 0, 10}, {0, 0, 10, 10}), 0.0);
}

TEST(BoxCoverage, IsTheFractionOfTheInnerBoxCovered) {
  EXPECT_DOUBLE_EQ(BoxCoverage({0, 0, 10, 10}, {5, 0, 100, 100}), 0.5);
  EXPECT_EQ(BoxCoverage({0, 0, 0, 0}, {0, 0, 10, 10}), 0.0);
}

TEST(NonMaxSuppression, KeepsTheHighestScoringOfOverlappingBoxes) {
  const std::vector<Box> boxes = {{0, 0, 10, 10, 0.5}, {1, 0, 10, 10, 0.9}, {50, 50, 10, 10, 0.1}};
  const std::vector<Box> kept = NonMaxSuppression(boxes, 0.45);
  ASSERT_EQ(kept.size(), 2u);
  EXPECT_EQ(kept[0].score, 0.9);
  EXPECT_EQ(kept[1].score, 0.1);
  EXPECT_EQ(NonMaxSuppression(boxes, 1.0).size(), 3u);
}

TEST(CropWindowForBox, CentresOnTheBoxWithTheLongerSideTimesExpandOver200) {
  const geometry::CropWindow w = CropWindowForBox({100, 40, 50, 120});
  EXPECT_DOUBLE_EQ(w.center_px.x(), 125.0);
  EXPECT_DOUBLE_EQ(w.center_px.y(), 100.0);
  EXPECT_DOUBLE_EQ(w.scale, 1.2 * 120.0 / 200.0);
  EXPECT_DOUBLE_EQ(CropWindowForBox({0, 0, 300, 100}, 1.0).scale, 1.5);
  EXPECT_FALSE(CropWindowForBox({0, 0, 0, 10}).IsValid());
}

double Total(const std::vector<std::vector<double>>& c, const std::vector<int>& a) {
  double s = 0;
  for (size_t r = 0; r < a.size(); ++r) {
    if (a[r] >= 0) s += c[r][static_cast<size_t>(a[r])];
  }
  return s;
}

TEST(SolveAssignment, FindsTheUniqueOptimumOfTheHeaderExample) {
  EXPECT_EQ(SolveAssignment({{4, 1, 3}, {2, 0, 5}, {3, 2, 2}}), (std::vector<int>{1, 0, 2}));
}

TEST(SolveAssignment, MatchesBruteForceOnRandomRectangularMatrices) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.0, 10.0);
  for (int trial = 0; trial < 200; ++trial) {
    const int rows = 1 + trial % 5, cols = 1 + (trial / 5) % 5;
    std::vector<std::vector<double>> c(rows, std::vector<double>(cols));
    for (auto& r : c) for (double& x : r) x = u(rng);
    const std::vector<int> a = SolveAssignment(c);
    ASSERT_EQ(static_cast<int>(a.size()), rows);
    // Distinct columns, min(rows, cols) of them assigned.
    std::vector<int> used;
    for (int x : a) if (x >= 0) used.push_back(x);
    std::sort(used.begin(), used.end());
    EXPECT_EQ(std::adjacent_find(used.begin(), used.end()), used.end());
    EXPECT_EQ(static_cast<int>(used.size()), std::min(rows, cols));
    // Brute force over permutations of the larger side.
    double best = 1e18;
    if (rows <= cols) {
      std::vector<int> p(cols);
      std::iota(p.begin(), p.end(), 0);
      do {
        double s = 0;
        for (int r = 0; r < rows; ++r) s += c[r][p[r]];
        best = std::min(best, s);
      } while (std::next_permutation(p.begin(), p.end()));
    } else {
      std::vector<int> p(rows);
      std::iota(p.begin(), p.end(), 0);
      do {
        double s = 0;
        for (int k = 0; k < cols; ++k) s += c[p[k]][k];
        best = std::min(best, s);
      } while (std::next_permutation(p.begin(), p.end()));
    }
    EXPECT_NEAR(Total(c, a), best, 1e-9) << "trial " << trial;
  }
}

TEST(SolveAssignment, HandlesEmptyInputsAndRejectsRaggedOnes) {
  EXPECT_TRUE(SolveAssignment({}).empty());
  EXPECT_EQ(SolveAssignment({{}, {}}), (std::vector<int>{-1, -1}));
  EXPECT_THROW(SolveAssignment({{1, 2}, {3}}), std::invalid_argument);
  EXPECT_THROW(SolveAssignment({{1, NAN}}), std::invalid_argument);
}

}  // namespace
}  // namespace posewatch::video
