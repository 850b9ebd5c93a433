// CannyM and FeatureM: known answers on constructed images and keypoints.
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include <cmath>

#include "monitors/monitors_test_util.h"
#include "posewatch/monitors/canny_monitor.h"
#include "posewatch/monitors/feature_monitor.h"

namespace posewatch::monitors {
namespace {

using testing::DrawFigure;

/// A clean-background grey image with the figure in grey 190, and the figure's silhouette shifted by (dx, dy).
struct Scene {
  cv::Mat grey = cv::Mat(224, 224, CV_8UC1, cv::Scalar(30));
  cv::Mat silhouette = cv::Mat::zeros(224, 224, CV_8UC1);
  Scene(int dx, int dy) {
    DrawFigure(grey, 0, 0, cv::Scalar(190));
    DrawFigure(silhouette, dx, dy, cv::Scalar(255));
  }
};

TEST(CannyMonitor, ScoresOneForSilhouetteOnThePersonsEdges) {
  CannyMonitor canny({});
  Scene s(0, 0);
  EXPECT_GT(canny.OverlapScore(s.grey, s.silhouette), 0.99);
}

TEST(CannyMonitor, ScoreFallsAsTheSilhouetteShifts) {
  CannyMonitor canny({});
  double previous = 1.1;
  for (int shift : {0, 3, 6, 9, 12, 15}) {
    cv::Mat grey(224, 224, CV_8UC1, cv::Scalar(30)), sil = cv::Mat::zeros(224, 224, CV_8UC1);
    testing::DrawBlob(grey, 0, 0, cv::Scalar(190));
    testing::DrawBlob(sil, shift, shift, cv::Scalar(255));
    const double score = canny.OverlapScore(grey, sil);
    if (shift == 0) EXPECT_GT(score, 0.99);
    EXPECT_LT(score, previous) << "shift " << shift;
    previous = score;
  }
  EXPECT_LT(previous, 0.1);
}

TEST(CannyMonitor, ShiftWithinTheDilationIsStillAnOverlap) {
  // A 5x5 dilation tolerates 2 px; a plain (1x1) comparison does not.
  Scene s(2, 0);
  EXPECT_GT(CannyMonitor({}).OverlapScore(s.grey, s.silhouette), 0.99);
  CannyMonitor::Options exact;
  exact.dilation_px = 1;
  EXPECT_LT(CannyMonitor(exact).OverlapScore(s.grey, s.silhouette), 0.7);
}

TEST(CannyMonitor, EdgeOverlapFractionCountsSilhouettePixelsOnImageEdges) {
  cv::Mat sil = cv::Mat::zeros(10, 10, CV_8UC1), img = cv::Mat::zeros(10, 10, CV_8UC1);
  for (int c = 0; c < 8; ++c) sil.at<uint8_t>(2, c) = 255;  // 8 contour pixels
  for (int c = 0; c < 6; ++c) img.at<uint8_t>(2, c) = 255;  // 6 of them on an image edge
  img.at<uint8_t>(5, 5) = 255;                               // an image edge elsewhere does not count
  EXPECT_DOUBLE_EQ(CannyMonitor::EdgeOverlapFraction(sil, img), 6.0 / 8.0);
  EXPECT_TRUE(std::isnan(CannyMonitor::EdgeOverlapFraction(cv::Mat::zeros(10, 10, CV_8UC1), img)));
}

TEST(CannyMonitor, AcceptsZeroOneMasks) {
  Scene s(0, 0);
  cv::Mat ones;
  cv::threshold(s.silhouette, ones, 0, 1, cv::THRESH_BINARY);
  CannyMonitor canny({});
  EXPECT_DOUBLE_EQ(canny.OverlapScore(s.grey, ones), canny.OverlapScore(s.grey, s.silhouette));
}

TEST(CannyMonitor, MismatchedInputsThrowFromTheRawApi) {
  CannyMonitor canny({});
  EXPECT_THROW(canny.OverlapScore(cv::Mat::zeros(10, 10, CV_8UC1), cv::Mat::zeros(11, 10, CV_8UC1)),
               std::invalid_argument);
}

TEST(CannyMonitorOptions, DefaultsAreValidAndEachConstraintIsChecked) {
  EXPECT_TRUE(CannyMonitor::Options{}.Validate().ok());
  auto code = [](auto mutate) {
    CannyMonitor::Options o;
    mutate(o);
    return o.Validate().code();
  };
  using C = base::StatusCode;
  EXPECT_EQ(code([](auto& o) { o.dilation_px = 4; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.dilation_px = 0; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.dilation_px = 33; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.canny.low = 300; }), C::kInvalidArgument);  // low > high
  EXPECT_EQ(code([](auto& o) { o.canny.low = -1; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.canny.high = NAN; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.canny.aperture = 4; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.name = ""; }), C::kInvalidArgument);
}

// ---------------------------------------------------------------------------------------------------------
// FeatureM's matching rule on constructed keypoints and descriptors.

/// A 32-byte descriptor whose first `ones` bits are set (so Hamming distances are differences of counts).
cv::Mat Descriptors(std::initializer_list<int> ones_per_row) {
  cv::Mat d = cv::Mat::zeros(static_cast<int>(ones_per_row.size()), 32, CV_8UC1);
  int r = 0;
  for (int ones : ones_per_row) {
    for (int b = 0; b < ones; ++b) d.at<uint8_t>(r, b / 8) |= static_cast<uint8_t>(1u << (b % 8));
    ++r;
  }
  return d;
}

std::vector<cv::KeyPoint> Points(std::initializer_list<cv::Point2f> pts) {
  std::vector<cv::KeyPoint> kps;
  for (const cv::Point2f& p : pts) kps.emplace_back(p, 31.f);
  return kps;
}

TEST(FeatureMonitor, RatioRuleNeedsBestBelowThreeQuartersOfSecond) {
  // Silhouette descriptor: 0 ones. Image: 3 ones (d1 = 3) and 4 ones (d2 = 4) -> 3 < 0.75 * 4 is false.
  auto sil = Points({{50, 50}});
  auto img = Points({{50, 50}, {60, 60}});
  FeatureMatchCounts c = FeatureMonitor::CountInliers(sil, Descriptors({0}), img, Descriptors({3, 4}), 0.75, 26);
  EXPECT_EQ(c.inliers, 0);
  // d1 = 2, d2 = 4: 2 < 3 -> inlier.
  c = FeatureMonitor::CountInliers(sil, Descriptors({0}), img, Descriptors({2, 4}), 0.75, 26);
  EXPECT_EQ(c.inliers, 1);
  EXPECT_EQ(c.silhouette_keypoints, 1);
  EXPECT_EQ(c.image_keypoints, 2);
  EXPECT_DOUBLE_EQ(c.fraction(), 1.0);
  // Equal distances (d1 = d2) never pass.
  c = FeatureMonitor::CountInliers(sil, Descriptors({0}), img, Descriptors({5, 5}), 0.75, 26);
  EXPECT_EQ(c.inliers, 0);
}

TEST(FeatureMonitor, DistanceRuleNeedsKeypointsWithin26Pixels) {
  auto sil = Points({{100, 100}});
  // The best descriptor match is 25 px away: inlier. At 26 px: not (strict).
  auto near = Points({{125, 100}, {100, 100}});
  auto far = Points({{126, 100}, {100, 100}});
  EXPECT_EQ(FeatureMonitor::CountInliers(sil, Descriptors({0}), near, Descriptors({0, 20}), 0.75, 26).inliers, 1);
  EXPECT_EQ(FeatureMonitor::CountInliers(sil, Descriptors({0}), far, Descriptors({0, 20}), 0.75, 26).inliers, 0);
  // The distance is measured to the best descriptor match, not to the nearest keypoint in pixels.
  auto decoy = Points({{160, 100}, {100, 100}});
  EXPECT_EQ(FeatureMonitor::CountInliers(sil, Descriptors({0}), decoy, Descriptors({0, 20}), 0.75, 26).inliers, 0);
}

TEST(FeatureMonitor, FractionIsInliersOverSilhouetteKeypoints) {
  auto sil = Points({{10, 10}, {100, 100}, {200, 200}, {50, 50}});
  auto img = Points({{12, 10}, {100, 103}, {150, 150}, {0, 0}});
  // Silhouette descriptors 0, 8, 16, 24 ones; image 0, 8, 16, 100 ones. Rows 0,1,2 match their twins (d = 0 vs 8);
  // row 2's twin is 71 px away; row 3 (24 ones) has d1 = 8 (to 16) vs d2 = 16 (to 8): ratio ok but 141 px away.
  FeatureMatchCounts c = FeatureMonitor::CountInliers(sil, Descriptors({0, 8, 16, 24}), img,
                                                      Descriptors({0, 8, 16, 100}), 0.75, 26);
  EXPECT_EQ(c.inliers, 2);
  EXPECT_DOUBLE_EQ(c.fraction(), 0.5);
}

TEST(FeatureMonitor, SingleImageKeypointSkipsTheRatioTest) {
  auto sil = Points({{10, 10}});
  auto img = Points({{12, 12}});
  EXPECT_EQ(FeatureMonitor::CountInliers(sil, Descriptors({0}), img, Descriptors({40}), 0.75, 26).inliers, 1);
}

TEST(FeatureMonitor, NoImageKeypointsGiveNoInliers) {
  auto sil = Points({{10, 10}});
  FeatureMatchCounts c = FeatureMonitor::CountInliers(sil, Descriptors({0}), {}, cv::Mat(), 0.75, 26);
  EXPECT_EQ(c.inliers, 0);
  EXPECT_DOUBLE_EQ(c.fraction(), 0.0);
  EXPECT_TRUE(std::isnan(FeatureMonitor::CountInliers({}, cv::Mat(), {}, cv::Mat(), 0.75, 26).fraction()));
}

TEST(FeatureMonitor, MismatchedDescriptorsThrow) {
  auto sil = Points({{10, 10}});
  auto img = Points({{12, 12}, {1, 1}});
  EXPECT_THROW(FeatureMonitor::CountInliers(sil, Descriptors({0}), img, Descriptors({1}), 0.75, 26),
               std::invalid_argument);
}

TEST(FeatureMonitor, AlignedSilhouetteMatchesBetterThanAShiftedOne) {
  FeatureMonitor feature({});
  Scene aligned(0, 0), shifted(40, 30);
  const FeatureMatchCounts a = feature.Match(aligned.grey, aligned.silhouette);
  const FeatureMatchCounts b = feature.Match(shifted.grey, shifted.silhouette);
  ASSERT_GT(a.silhouette_keypoints, 10);
  ASSERT_GT(b.silhouette_keypoints, 10);
  EXPECT_GT(a.fraction(), 0.8);
  EXPECT_LT(b.fraction(), 0.2);
}

TEST(FeatureMonitorOptions, DefaultsAreValidAndEachConstraintIsChecked) {
  EXPECT_TRUE(FeatureMonitor::Options{}.Validate().ok());
  auto code = [](auto mutate) {
    FeatureMonitor::Options o;
    mutate(o);
    return o.Validate().code();
  };
  using C = base::StatusCode;
  EXPECT_EQ(code([](auto& o) { o.ratio = 0.0; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.ratio = 1.5; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.max_distance_px = 0.0; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.orb_features = 0; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.orb_scale_factor = 1.0; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.orb_levels = 0; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.orb_patch_size = 2; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.orb_fast_threshold = 0; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.border_pad_px = -1; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.canny.aperture = 2; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.name = ""; }), C::kInvalidArgument);
  FeatureMonitor::Options bad;
  bad.ratio = 2.0;
  EXPECT_EQ(FeatureMonitor::Create(bad).status().code(), C::kInvalidArgument);
}

}  // namespace
}  // namespace posewatch::monitors
