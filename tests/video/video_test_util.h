// tests/video/video_test_util.h — what the video tests share: a scoped temporary directory, a synthetic street
// video with known people (two of them crossing), and an estimator test double.
#pragma once

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <string>
#include <vector>

#include "posewatch/body/body_model.h"
#include "posewatch/body/rotation.h"
#include "posewatch/estimator/image_estimator.h"
#include "posewatch/video/box.h"
#include "testing/temp_dir.h"

namespace posewatch::video::testing {

using posewatch::testing::ScopedTempDir;  // tests/testing/temp_dir.h

/// A 320 x 240 street: a static textured background and two people (dark bodies with a head) walking toward
/// each other along nearly the same row; person 0 passes in front of person 1 around frame 40.
struct SyntheticStreet {
  static constexpr int kWidth = 320;
  static constexpr int kHeight = 240;
  static constexpr int kFrames = 80;
  static constexpr double kPersonWidth = 22.0;
  static constexpr double kPersonHeight = 64.0;

  cv::Mat background;
  SyntheticStreet() {
    background.create(kHeight, kWidth, CV_8UC3);
    cv::RNG rng(7);
    rng.fill(background, cv::RNG::UNIFORM, cv::Scalar(90, 100, 110), cv::Scalar(170, 180, 190));
    cv::GaussianBlur(background, background, cv::Size(5, 5), 1.5);
    for (int x = 0; x < kWidth; x += 40) cv::line(background, {x, 0}, {x, kHeight}, cv::Scalar(60, 60, 60), 1);
  }
  /// The true box of person p (0 or 1) in frame t.
  static Box TrueBox(int p, int t) {
    const double cx = p == 0 ? 30.0 + 3.2 * t : 290.0 - 3.2 * t;
    const double top = p == 0 ? 100.0 : 106.0;
    return Box{cx - kPersonWidth / 2, top, kPersonWidth, kPersonHeight, 1.0};
  }
  /// Whether the two people's boxes are apart (no blob merge) in frame t.
  static bool Apart(int t) { return BoxIoU(Inflate(TrueBox(0, t)), Inflate(TrueBox(1, t))) == 0.0; }
  static Box Inflate(Box b) { return Box{b.x - 4, b.y - 4, b.width + 8, b.height + 8, 1.0}; }

  cv::Mat Frame(int t) const {
    cv::Mat f = background.clone();
    for (int p : {1, 0}) {  // person 0 in front
      const Box b = TrueBox(p, t);
      const cv::Scalar colour = p == 0 ? cv::Scalar(40, 30, 160) : cv::Scalar(150, 40, 30);
      const double head = b.width * 0.5;
      cv::circle(f, cv::Point2d(b.center_x(), b.y + head / 2 + 1), static_cast<int>(head / 2), colour, cv::FILLED);
      cv::ellipse(f, cv::RotatedRect(cv::Point2f(b.center_x(), b.y + head + (b.height - head) / 2),
                                     cv::Size2f(b.width, b.height - head), 0.f),
                  colour, cv::FILLED);
    }
    return f;
  }
  /// Writes the video as MJPG AVI at 25 fps; false when OpenCV cannot.
  bool Write(const std::string& path, int frames = kFrames) const {
    cv::VideoWriter w(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 25.0, cv::Size(kWidth, kHeight), true);
    if (!w.isOpened()) return false;
    for (int t = 0; t < frames; ++t) w.write(Frame(t));
    return true;
  }
};

/// An ImageEstimator double: the built-in body at rest, turned into the camera frame, camera s = 0.9 centred
/// (a person filling the crop as GraphCMR's box makes it); invalid for an empty image or box.
class RestPoseEstimator : public estimator::ImageEstimator {
 public:
  std::string name() const override { return "rest-pose"; }
  const body::BodyModel& body_model() const override { return body::BodyModel::Builtin(); }
  std::vector<estimator::Estimate> EstimateBatch(const std::vector<estimator::EstimateRequest>& requests) const override {
    ++batches_;
    std::vector<estimator::Estimate> out;
    for (const estimator::EstimateRequest& r : requests) {
      estimator::Estimate e;
      if (r.image.empty() || !r.box.IsValid()) {
        e.reason = "empty image or box";
        out.push_back(e);
        continue;
      }
      e.rotmat = body::IdentityRotations();
      e.rotmat[0] = body::AxisAngleToMatrix(Eigen::Vector3f(3.14159265f, 0.f, 0.f));
      body::RotationsToPose(e.rotmat, e.pose.data());
      e.betas.assign(10, 0.f);
      body::BodyOutput o;
      if (!body_model().Forward(e.rotmat, e.betas.data(), 10, &o).ok()) {
        e.reason = "forward failed";
        out.push_back(e);
        continue;
      }
      e.vertices = o.vertices;
      e.camera = {0.9, 0.0, 0.0};
      e.valid = true;
      out.push_back(e);
    }
    return out;
  }
  int batches() const { return batches_; }

 private:
  mutable std::atomic<int> batches_{0};
};

}  // namespace posewatch::video::testing
