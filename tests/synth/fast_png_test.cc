#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <vector>

#include "posewatch/base/rng.h"
#include "synth/fast_png.h"

namespace posewatch::synth::internal {
namespace {

cv::Mat Decode(const std::string& png) {
  const std::vector<uchar> bytes(png.begin(), png.end());
  return cv::imdecode(bytes, cv::IMREAD_UNCHANGED);
}

void ExpectRoundTrip(const cv::Mat& img, const char* what) {
  auto png = EncodePngFast(img);
  ASSERT_TRUE(png.ok()) << what;
  const cv::Mat back = Decode(*png);
  ASSERT_FALSE(back.empty()) << what << ": not decodable";
  ASSERT_EQ(back.type(), CV_8UC3) << what;
  ASSERT_EQ(back.size(), img.size()) << what;
  EXPECT_EQ(cv::norm(back, img, cv::NORM_INF), 0.0) << what;
}

TEST(FastPng, RoundTripsExactlyThroughOpenCvsDecoder) {
  cv::Mat noise(301, 417, CV_8UC3);
  base::Rng rng(3);
  for (int r = 0; r < noise.rows; ++r)
    for (int c = 0; c < noise.cols * 3; ++c) noise.ptr<uint8_t>(r)[c] = static_cast<uint8_t>(rng.UniformInt(256));
  ExpectRoundTrip(noise, "uniform noise");
  ExpectRoundTrip(cv::Mat(5, 7, CV_8UC3, cv::Scalar(9, 9, 9)), "flat");
  ExpectRoundTrip(cv::Mat::zeros(1, 1, CV_8UC3), "1x1");
  cv::Mat grad(256, 300, CV_8UC3);
  for (int y = 0; y < grad.rows; ++y)
    for (int x = 0; x < grad.cols; ++x) grad.at<cv::Vec3b>(y, x) = cv::Vec3b(x & 255, y, (x * y) & 255);
  ExpectRoundTrip(grad, "gradient");
  // Several deflate blocks (an image of more than 128 KiB) with different statistics per block.
  cv::Mat big(700, 500, CV_8UC3, cv::Scalar(0, 0, 0));
  big(cv::Rect(0, 350, 500, 350)) = cv::Scalar(10, 200, 30);
  for (int i = 0; i < 700; ++i) big.at<cv::Vec3b>(i, i % 500) = cv::Vec3b(255, 1, 2);
  ExpectRoundTrip(big, "multi-block");
}

// Fibonacci-distributed byte values make the unrestricted Huffman code ~24 bits deep; deflate allows 15.
TEST(FastPng, LimitsCodeLengthsForSkewedStatistics) {
  std::vector<uint8_t> values;
  uint64_t a = 1, b = 1;
  for (int symbol = 0; symbol < 24; ++symbol) {
    for (uint64_t k = 0; k < a; ++k) values.push_back(static_cast<uint8_t>(symbol * 10));
    const uint64_t c = a + b;
    a = b;
    b = c;
  }
  while (values.size() % 3) values.push_back(0);
  cv::Mat row(1, static_cast<int>(values.size() / 3), CV_8UC3, values.data());
  ExpectRoundTrip(row.clone(), "fibonacci");
}

TEST(FastPng, SamePixelsGiveSameBytesAndBadInputIsRejected) {
  cv::Mat img(40, 30, CV_8UC3, cv::Scalar(1, 2, 3));
  EXPECT_EQ(*EncodePngFast(img), *EncodePngFast(img.clone()));
  EXPECT_EQ(EncodePngFast(cv::Mat()).status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(EncodePngFast(cv::Mat(4, 4, CV_8UC1)).status().code(), base::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace posewatch::synth::internal
