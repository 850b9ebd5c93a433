// CannyM and FeatureM: known answers on constructed images and keypoints.
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include <cmath>

#include "monitors/monitors_test_util.h"
#include "posewatch/monitors/canny_monitor.h"
#include "posewatch/base/rng.h"
#include "posewatch/monitors/edges.h"
#include "posewatch/monitors/feature_monitor.h"
#include "posewatch/monitors/frame_prep.h"

namespace posewatch::monitors {
namespace {

using testing::DrawFigure;
using testing::DrawBlob;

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


// --- Shared edge images (Canny once per frame for CannyM and FeatureM) -------------------------------

/// A busy scene: textured background, the figure textured too, the silhouette shifted by `seed`-dependent pixels
/// (many ORB keypoints on both edge images, like a real crop).
Scene BusyScene(uint64_t seed) {
  base::Rng rng(seed);
  Scene s(static_cast<int>(seed % 7) - 3, static_cast<int>(seed % 5) - 2);
  for (int r = 0; r < s.grey.rows; ++r) {
    for (int c = 0; c < s.grey.cols; ++c) {
      const double v = s.grey.at<uint8_t>(r, c) + 35 * std::sin(c * 0.11 + seed) * std::cos(r * 0.09) + rng.Normal(0, 14);
      s.grey.at<uint8_t>(r, c) = cv::saturate_cast<uint8_t>(v);
    }
  }
  DrawBlob(s.silhouette, 20, -10, cv::Scalar(255));
  return s;
}

/// FeatureM as it was written before the edges were shared (Canny, copyMakeBorder, a new ORB per call): the
/// reference the faster path must match exactly.
FeatureMatchCounts ReferenceFeatureMatch(const FeatureMonitor::Options& o, const cv::Mat& grey, const cv::Mat& sil) {
  cv::Mat binary, edges, padded, sil_desc, img_desc;
  std::vector<cv::KeyPoint> sil_kps, img_kps;
  const int pad = o.border_pad_px;
  cv::Ptr<cv::ORB> orb = cv::ORB::create(o.orb_features, static_cast<float>(o.orb_scale_factor), o.orb_levels,
                                         o.orb_patch_size, 0, 2, cv::ORB::HARRIS_SCORE, o.orb_patch_size,
                                         o.orb_fast_threshold);
  auto detect = [&](const cv::Mat& src, std::vector<cv::KeyPoint>& kps, cv::Mat& desc) {
    cv::Canny(src, edges, o.canny.low, o.canny.high, o.canny.aperture, o.canny.l2_gradient);
    if (pad > 0) cv::copyMakeBorder(edges, padded, pad, pad, pad, pad, cv::BORDER_CONSTANT, cv::Scalar(0));
    orb->detectAndCompute(pad > 0 ? padded : edges, cv::noArray(), kps, desc);
    for (cv::KeyPoint& kp : kps) kp.pt -= cv::Point2f(static_cast<float>(pad), static_cast<float>(pad));
  };
  cv::compare(sil, 0, binary, cv::CMP_GT);
  detect(binary, sil_kps, sil_desc);
  detect(grey, img_kps, img_desc);
  return FeatureMonitor::CountInliers(sil_kps, sil_desc, img_kps, img_desc, o.ratio, o.max_distance_px);
}

/// CannyM as it was written before the edges were shared.
double ReferenceCannyScore(const CannyMonitor::Options& o, const cv::Mat& grey, const cv::Mat& sil) {
  cv::Mat binary, sil_edges, img_edges, dilated;
  cv::compare(sil, 0, binary, cv::CMP_GT);
  cv::Canny(binary, sil_edges, o.canny.low, o.canny.high, o.canny.aperture, o.canny.l2_gradient);
  cv::Canny(grey, img_edges, o.canny.low, o.canny.high, o.canny.aperture, o.canny.l2_gradient);
  const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(o.dilation_px, o.dilation_px));
  if (o.dilation_px > 1) {
    cv::dilate(img_edges, dilated, kernel);
  } else {
    dilated = img_edges;
  }
  return CannyMonitor::EdgeOverlapFraction(sil_edges, dilated);
}

bool SameCounts(const FeatureMatchCounts& a, const FeatureMatchCounts& b) {
  return a.silhouette_keypoints == b.silhouette_keypoints && a.image_keypoints == b.image_keypoints &&
         a.inliers == b.inliers;
}

TEST(ComputeEdges, WritesCannyInsideAZeroBorderOfTheWholeBuffer) {
  const Scene s = BusyScene(1);
  EdgeImages e;
  ComputeEdges(s.grey, s.silhouette, CannyOptions{}, 31, &e);
  ASSERT_TRUE(e.Has(CannyOptions{}));
  cv::Mat expected;
  cv::Canny(s.grey, expected, 100, 200, 3, false);
  EXPECT_EQ(cv::countNonZero(e.image != expected), 0);
  const cv::Mat padded = e.Padded(e.image);
  ASSERT_EQ(padded.size(), cv::Size(224 + 62, 224 + 62));
  EXPECT_EQ(padded.data, e.image_buffer.data) << "the padded view is the whole buffer, not a copy";
  EXPECT_EQ(cv::countNonZero(padded), cv::countNonZero(e.image)) << "the border is zero";
  CannyOptions other;
  other.low = 50;
  EXPECT_FALSE(e.Has(other));
  // A second frame reuses the buffers.
  const uchar* before = e.image_buffer.data;
  ComputeEdges(BusyScene(2).grey, s.silhouette, CannyOptions{}, 31, &e);
  EXPECT_EQ(e.image_buffer.data, before);
  EXPECT_THROW(ComputeEdges(s.grey, cv::Mat(), CannyOptions{}, 31, &e), std::invalid_argument);
}

TEST(FeatureMonitor, MatchEqualsThePipelineBeforeEdgesWereShared) {
  for (int levels : {8, 3, 1}) {
    for (int pad : {31, 0, 12}) {
      FeatureMonitor::Options o;
      o.orb_levels = levels;
      o.border_pad_px = pad;
      FeatureMonitor feature(o);
      for (uint64_t seed = 1; seed <= 4; ++seed) {
        const Scene s = BusyScene(seed);
        const FeatureMatchCounts want = ReferenceFeatureMatch(o, s.grey, s.silhouette);
        ASSERT_GT(want.silhouette_keypoints, 10);
        EXPECT_TRUE(SameCounts(feature.Match(s.grey, s.silhouette), want)) << levels << " levels, pad " << pad;
        // From shared edges with the same border (no copy) and with another border (copied).
        for (int border : {pad, 31, 0}) {
          EdgeImages e;
          ComputeEdges(s.grey, s.silhouette, o.canny, border, &e);
          EXPECT_TRUE(SameCounts(feature.Match(e), want)) << levels << " levels, pad " << pad << ", border " << border;
        }
      }
    }
  }
}

TEST(CannyMonitor, ScoreEqualsThePipelineBeforeEdgesWereShared) {
  for (int dilation : {5, 1, 9}) {
    CannyMonitor::Options o;
    o.dilation_px = dilation;
    CannyMonitor canny(o);
    for (uint64_t seed = 1; seed <= 4; ++seed) {
      const Scene s = BusyScene(seed);
      const double want = ReferenceCannyScore(o, s.grey, s.silhouette);
      EXPECT_EQ(canny.OverlapScore(s.grey, s.silhouette), want);
      for (int border : {0, 31}) {
        EdgeImages e;
        ComputeEdges(s.grey, s.silhouette, o.canny, border, &e);
        EXPECT_EQ(canny.OverlapScore(e), want) << "dilation " << dilation << ", border " << border;
      }
    }
  }
}

TEST(EdgeMonitors, EvaluateGivesTheSameVerdictWithAndWithoutThePreparersEdges) {
  FramePreparer::Options shared;
  shared.edges = CannyOptions{};
  FramePreparer plain(*testing::SquareModel(), {}), sharing(*testing::SquareModel(), shared);
  CannyMonitor::Options other_canny;
  other_canny.canny.low = 60;  // parameters that differ from the shared edges': computes its own
  CannyMonitor canny({}), canny_other(other_canny);
  FeatureMonitor feature({});
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    Frame f = testing::SquareFrame();
    base::Rng rng(seed);
    for (int r = 0; r < f.image.rows; ++r) {
      for (int c = 0; c < f.image.cols; ++c) {
        f.image.at<cv::Vec3b>(r, c) += cv::Vec3b::all(static_cast<uint8_t>(std::abs(rng.Normal(0, 20))));
      }
    }
    const PreparedFrame a = plain.Prepare(f), b = sharing.Prepare(f);
    ASSERT_FALSE(a.edges.canny.has_value());
    ASSERT_TRUE(b.edges.Has(CannyOptions{}));
    for (const Monitor* m : {static_cast<const Monitor*>(&canny), static_cast<const Monitor*>(&canny_other),
                             static_cast<const Monitor*>(&feature)}) {
      const MonitorOutput x = m->Evaluate(a, nullptr), y = m->Evaluate(b, nullptr);
      EXPECT_EQ(x.valid, y.valid) << m->name();
      EXPECT_EQ(x.reason, y.reason) << m->name();
      if (x.valid) EXPECT_EQ(x.score, y.score) << m->name() << " seed " << seed;
    }
  }
}


TEST(FeatureMonitor, CountInliersEqualsABruteForceCountOnRandomDescriptors) {
  // 32-byte rows take the vectorised Hamming kernel where the CPU has one, 31-byte rows the portable loop; both
  // must count exactly what the rule says.
  for (int bytes : {32, 31}) {
    base::Rng rng(static_cast<uint64_t>(bytes));
    const int ns = 150, ni = 170;
    cv::Mat sd(ns, bytes, CV_8UC1), id(ni, bytes, CV_8UC1);
    for (int r = 0; r < ni; ++r) {
      for (int c = 0; c < bytes; ++c) id.at<uint8_t>(r, c) = static_cast<uint8_t>(rng.UniformInt(256));
    }
    for (int r = 0; r < ns; ++r) {
      // Near copies of image rows (a few bits flipped), so that the ratio test passes for some.
      const int src = static_cast<int>(rng.UniformInt(ni));
      for (int c = 0; c < bytes; ++c) {
        uint8_t v = id.at<uint8_t>(src, c);
        if (rng.UniformInt(4) == 0) v ^= static_cast<uint8_t>(1u << rng.UniformInt(8));
        sd.at<uint8_t>(r, c) = r % 3 == 0 ? static_cast<uint8_t>(rng.UniformInt(256)) : v;
      }
    }
    std::vector<cv::KeyPoint> sk(ns), ik(ni);
    for (auto& k : sk) k.pt = cv::Point2f(static_cast<float>(rng.UniformInt(224)), static_cast<float>(rng.UniformInt(224)));
    for (auto& k : ik) k.pt = cv::Point2f(static_cast<float>(rng.UniformInt(224)), static_cast<float>(rng.UniformInt(224)));
    int64_t want = 0;
    for (int i = 0; i < ns; ++i) {
      int best = 1 << 30, second = 1 << 30, best_j = -1;
      for (int j = 0; j < ni; ++j) {
        const int d = static_cast<int>(cv::norm(sd.row(i), id.row(j), cv::NORM_HAMMING));
        if (d < best) {
          second = best;
          best = d;
          best_j = j;
        } else if (d < second) {
          second = d;
        }
      }
      const cv::Point2f dp = sk[static_cast<size_t>(i)].pt - ik[static_cast<size_t>(best_j)].pt;
      want += best < 0.75 * second && dp.x * dp.x + dp.y * dp.y < 100.0 * 100.0;
    }
    const FeatureMatchCounts got = FeatureMonitor::CountInliers(sk, sd, ik, id, 0.75, 100.0);
    EXPECT_GT(want, 10) << bytes;
    EXPECT_EQ(got.inliers, want) << bytes << "-byte descriptors";
  }
}

}  // namespace
}  // namespace posewatch::monitors
