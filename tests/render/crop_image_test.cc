#include "posewatch/render/crop_image.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <cmath>

#include "posewatch/base/rng.h"

namespace posewatch::render {
namespace {

using geometry::CropWindow;

cv::Mat RandomImage(int rows, int cols, int type, uint64_t seed) {
  cv::Mat m(rows, cols, type);
  cv::RNG rng(seed);
  rng.fill(m, cv::RNG::UNIFORM, 0, 256);
  return m;
}

int64_t CountDiff(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat d;
  cv::absdiff(a, b, d);
  return cv::countNonZero(d.reshape(1));
}

// Windows whose GraphCMR arithmetic is exact in float64 (crop 200, h = 200 * scale with scale 1 or 2, centres
// at multiples of 25), so their PixelBounds are known by hand. With crop 224 the float64 rounding of GraphCMR's
// formula moves many "round" windows by a pixel (see geometry's PixelBounds tests).
constexpr int kCrop = 200;
CropWindow ExactWindow(double cx, double cy, double scale) { return CropWindow{{cx, cy}, scale}; }

TEST(CropImage, WindowOfCropSizeInsideTheImageIsAnExactCopy) {
  const cv::Mat img = RandomImage(300, 400, CV_8UC3, 1);
  const CropWindow win = ExactWindow(150, 125, 1.0);  // [50, 250) x [25, 225)
  const CropWindow::Bounds b = win.PixelBounds(kCrop);
  ASSERT_EQ(b.x0, 50);
  ASSERT_EQ(b.y0, 25);
  ASSERT_EQ(b.x1, 250);
  ASSERT_EQ(b.y1, 225);
  const cv::Mat crop = CropImage(img, win, kCrop);
  ASSERT_EQ(crop.rows, kCrop);
  ASSERT_EQ(crop.cols, kCrop);
  ASSERT_EQ(crop.type(), CV_8UC3);
  EXPECT_EQ(CountDiff(crop, img(cv::Rect(50, 25, kCrop, kCrop))), 0);
}

TEST(CropImage, ZeroPadsWhereTheWindowLeavesTheImage) {
  const cv::Mat img(100, 120, CV_8UC1, cv::Scalar(200));
  const CropWindow win = ExactWindow(50, 75, 1.0);  // window [-50, 150) x [-25, 175)
  const cv::Mat crop = CropImage(img, win, kCrop);
  ASSERT_EQ(crop.size(), cv::Size(kCrop, kCrop));
  // Original pixel (x, y) sits at crop (x + 50, y + 25).
  EXPECT_EQ(crop.at<uint8_t>(0, 0), 0);
  EXPECT_EQ(crop.at<uint8_t>(25, 50), 200);
  EXPECT_EQ(crop.at<uint8_t>(25 + 99, 50 + 119), 200);
  EXPECT_EQ(crop.at<uint8_t>(25 + 100, 50), 0);
  EXPECT_EQ(crop.at<uint8_t>(25, 50 + 120), 0);
  EXPECT_EQ(cv::countNonZero(crop), 100 * 120);
}

TEST(CropImage, LargerWindowIsDownscaledWithAreaAveraging) {
  // A window of 400 px into a 200 crop: every crop pixel is the mean of a 2 x 2 block (INTER_AREA).
  const cv::Mat img = RandomImage(500, 500, CV_8UC1, 2);
  const CropWindow win = ExactWindow(225, 250, 2.0);  // [25, 425) x [50, 450)
  const CropWindow::Bounds b = win.PixelBounds(kCrop);
  ASSERT_EQ(b.x0, 25);
  ASSERT_EQ(b.y0, 50);
  ASSERT_EQ(b.width(), 400);
  ASSERT_EQ(b.height(), 400);
  const cv::Mat crop = CropImage(img, win, kCrop);
  ASSERT_EQ(crop.size(), cv::Size(kCrop, kCrop));
  for (int r : {0, 17, 199}) {
    for (int c : {0, 101, 199}) {
      const cv::Rect block(b.x0 + 2 * c, b.y0 + 2 * r, 2, 2);
      EXPECT_NEAR(crop.at<uint8_t>(r, c), cv::mean(img(block))[0], 0.51) << r << "," << c;
    }
  }
}

TEST(CropImage, SmallerWindowIsUpscaledBilinearly) {
  cv::Mat img(50, 50, CV_32FC1);
  for (int r = 0; r < 50; ++r) {
    for (int c = 0; c < 50; ++c) img.at<float>(r, c) = static_cast<float>(3 * c + r);  // linear ramp
  }
  const CropWindow win{{25.0, 25.0}, 0.2};  // h = 40: window [5, 45)
  const cv::Mat crop = CropImage(img, win);
  ASSERT_EQ(crop.type(), CV_32FC1);
  // Bilinear interpolation reproduces a linear ramp exactly away from the clamped border.
  const double scale = 40.0 / 224.0;
  for (int r = 10; r < 214; r += 37) {
    for (int c = 10; c < 214; c += 41) {
      const double x = 5 + (c + 0.5) * scale - 0.5, y = 5 + (r + 0.5) * scale - 0.5;
      EXPECT_NEAR(crop.at<float>(r, c), 3 * x + y, 1e-3);
    }
  }
}

TEST(CropImage, WindowInsideTheImageEqualsResizingACopyOfIt) {
  // Inside the image CropImage resizes straight from a view of the window (no copy); cv::resize must then give
  // the bytes it gives on a standalone copy of the window — the image around the view must not leak in.
  for (int type : {CV_8UC3, CV_8UC1}) {
    const cv::Mat img = RandomImage(480, 640, type, 11);
    for (const CropWindow& win : {CropWindow{{330.0, 250.0}, 1.6}, CropWindow{{300.0, 200.0}, 0.5},
                                  CropWindow{{320.0, 240.0}, 1.12}, CropWindow{{170.3, 310.7}, 1.31}}) {
      const CropWindow::Bounds b = win.PixelBounds(224);
      ASSERT_TRUE(b.x0 >= 0 && b.y0 >= 0 && b.x1 <= img.cols && b.y1 <= img.rows);
      cv::Mat copy = img(cv::Rect(b.x0, b.y0, b.width(), b.height())).clone(), want;
      const int interp = b.width() > 224 || b.height() > 224 ? cv::INTER_AREA : cv::INTER_LINEAR;
      cv::resize(copy, want, cv::Size(224, 224), 0, 0, interp);
      EXPECT_EQ(CountDiff(CropImage(img, win), want), 0) << "window side " << b.width() << ", type " << type;
    }
  }
}

TEST(CropImage, HugeWindowIsWarpedWithoutAPaddedCopy) {
  const cv::Mat img(400, 400, CV_8UC1, cv::Scalar(255));
  const CropWindow win{{200.0, 200.0}, 100.0};  // a 20 000 px window; the image covers ~4.5 crop pixels
  const cv::Mat crop = CropImage(img, win);
  ASSERT_EQ(crop.size(), cv::Size(224, 224));
  EXPECT_GT(cv::countNonZero(crop), 0);
  EXPECT_LT(cv::countNonZero(crop), 50);
  EXPECT_EQ(crop.at<uint8_t>(0, 0), 0);
  EXPECT_GT(crop.at<uint8_t>(112, 112), 0);
}

TEST(CropImage, InvalidInputGivesEmptyMat) {
  const cv::Mat img(10, 10, CV_8UC1, cv::Scalar(1));
  EXPECT_TRUE(CropImage(cv::Mat(), ExactWindow(100, 100, 1.0)).empty());
  EXPECT_TRUE(CropImage(img, CropWindow{{5, 5}, 0.0}).empty());
  EXPECT_TRUE(CropImage(img, CropWindow{{5, 5}, NAN}).empty());
  EXPECT_TRUE(CropImage(img, ExactWindow(100, 100, 1.0), 0).empty());
  EXPECT_TRUE(CropImage(img, CropWindow{{5.5, 5.5}, 0.001}).empty());  // a window of 0 px
}

TEST(UncropMask, UnitWindowRoundTripRestoresTheMaskInsideTheWindow) {
  cv::Mat full = RandomImage(260, 300, CV_8UC1, 3) > 128;
  const CropWindow win = ExactWindow(150, 75, 1.0);  // [50, 250) x [-25, 175)
  const cv::Mat crop = CropImage(full, win, kCrop);
  const cv::Mat back = UncropMask(crop, win, 300, 260);
  ASSERT_EQ(back.size(), full.size());
  ASSERT_EQ(back.type(), CV_8UC1);
  const cv::Rect inside(50, 0, 200, 175);  // the window clipped to the image
  EXPECT_EQ(CountDiff(back(inside), full(inside)), 0);
  cv::Mat outside = back.clone();
  outside(inside).setTo(0);
  EXPECT_EQ(cv::countNonZero(outside), 0);
  EXPECT_GT(cv::countNonZero(back), 1000);
}

TEST(UncropMask, DoubleSizeWindowReplicatesEachCropPixel) {
  const cv::Mat crop = RandomImage(kCrop, kCrop, CV_8UC1, 4);
  const CropWindow win = ExactWindow(225, 250, 2.0);  // [25, 425) x [50, 450)
  const cv::Mat back = UncropMask(crop, win, 460, 470);
  ASSERT_EQ(back.size(), cv::Size(460, 470));
  for (int y = 0; y < 470; ++y) {
    for (int x = 0; x < 460; ++x) {
      const bool in = x >= 25 && x < 425 && y >= 50 && y < 450;
      const int expected = in ? crop.at<uint8_t>((y - 50) / 2, (x - 25) / 2) : 0;
      ASSERT_EQ(back.at<uint8_t>(y, x), expected) << x << "," << y;
    }
  }
}

TEST(UncropMask, NearestRuleIsFloorOfPixelCentreOnNonIntegerRatios) {
  const cv::Mat crop = RandomImage(224, 224, CV_8UC1, 5);
  const CropWindow win{{151.3, 97.8}, 1.37};  // h = 274: the ratio is not an integer
  const CropWindow::Bounds b = win.PixelBounds();
  const cv::Mat back = UncropMask(crop, win, 320, 240);
  int64_t checked = 0;
  for (int y = std::max(0, b.y0); y < std::min(240, b.y1); ++y) {
    for (int x = std::max(0, b.x0); x < std::min(320, b.x1); ++x) {
      // Exact ties ((i + 0.5) * src / dst an integer, e.g. i = 205 here) are where Pillow's running sum may
      // land just below the integer; skip them (tested separately below).
      const int64_t ix = x - b.x0, iy = y - b.y0;
      if ((2 * ix + 1) * 224 % (2 * b.width()) == 0 || (2 * iy + 1) * 224 % (2 * b.height()) == 0) continue;
      const int sx = static_cast<int>(std::floor((ix + 0.5) * 224.0 / b.width()));
      const int sy = static_cast<int>(std::floor((iy + 0.5) * 224.0 / b.height()));
      ASSERT_EQ(back.at<uint8_t>(y, x), crop.at<uint8_t>(sy, sx)) << x << "," << y;
      ++checked;
    }
  }
  EXPECT_GT(checked, 40000);
}

TEST(UncropMask, NearestRuleReplaysPillowsRunningSumAtExactTies) {
  // One crop row of distinct values, uncropped into a 274 px window (ratio 112/137): at window column 205
  // the exact position is 168.0, which Pillow's accumulated float64 position reaches from below.
  cv::Mat crop(224, 224, CV_8UC1);
  for (int c = 0; c < 224; ++c) crop.col(c).setTo(c);
  const CropWindow win{{151.3, 97.8}, 1.37};
  const CropWindow::Bounds b = win.PixelBounds();
  ASSERT_EQ(b.width(), 274);
  const cv::Mat back = UncropMask(crop, win, 320, 240);
  double pos = 0.5 * (224.0 / 274.0);
  for (int i = 0; i < 274; ++i, pos += 224.0 / 274.0) {
    const int x = b.x0 + i;
    if (x < 0 || x >= 320) continue;
    ASSERT_EQ(back.at<uint8_t>(10, x), static_cast<int>(pos)) << "window column " << i;
  }
  EXPECT_EQ(back.at<uint8_t>(10, b.x0 + 205), 167);  // floor would give 168
}

TEST(UncropMask, InvalidInputGivesEmptyMat) {
  const cv::Mat crop(224, 224, CV_8UC1, cv::Scalar(255));
  EXPECT_TRUE(UncropMask(cv::Mat(), ExactWindow(100, 100, 1.0), 10, 10).empty());
  EXPECT_TRUE(UncropMask(cv::Mat(224, 224, CV_32FC1), ExactWindow(100, 100, 1.0), 10, 10).empty());
  EXPECT_TRUE(UncropMask(cv::Mat(224, 200, CV_8UC1), ExactWindow(100, 100, 1.0), 10, 10).empty());
  EXPECT_TRUE(UncropMask(crop, CropWindow{{5, 5}, -1.0}, 10, 10).empty());
  EXPECT_TRUE(UncropMask(crop, ExactWindow(100, 100, 1.0), 0, 10).empty());
  const cv::Mat off = UncropMask(crop, ExactWindow(1100, 1100, 1.0), 10, 10);  // window off the image: all zero
  ASSERT_EQ(off.size(), cv::Size(10, 10));
  EXPECT_EQ(cv::countNonZero(off), 0);
}

}  // namespace
}  // namespace posewatch::render
