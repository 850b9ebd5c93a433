// tests/data/fake_estimator.h — an ImageEstimator test double and a tiny synthetic split for the estimator
// tests.
//
// FakeImageEstimator's outputs are a fixed function of the pixels inside the box and of the box: the built-in
// body model posed with a rotation whose angle is the crop's mean intensity, betas from the crop's channel means
// and a camera from the box. So an output changes when (and only when) the image or the box does, and a
// request with an empty image or an unusable box is invalid, as the ImageEstimator contract asks.
#pragma once

#include "testing/temp_dir.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <mutex>
#include <string>
#include <vector>

#include "posewatch/base/logging.h"
#include "posewatch/body/body_model.h"
#include "posewatch/body/rotation.h"
#include "posewatch/estimator/image_estimator.h"
#include "posewatch/render/crop_image.h"
#include "posewatch/synth/generate.h"

namespace posewatch::data::testing {

using estimator::Estimate;
using estimator::EstimateRequest;
using estimator::ImageEstimator;

class FakeImageEstimator : public ImageEstimator {
 public:
  explicit FakeImageEstimator(int max_batch = 4) : max_batch_(max_batch) {}
  std::string name() const override { return "fake-estimator"; }
  const body::BodyModel& body_model() const override { return body::BodyModel::Builtin(); }
  int max_batch() const override { return max_batch_; }
  std::vector<Estimate> EstimateBatch(const std::vector<EstimateRequest>& requests) const override {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      batch_sizes_.push_back(static_cast<int>(requests.size()));
    }
    std::vector<Estimate> out;
    for (const EstimateRequest& r : requests) out.push_back(One(r));
    return out;
  }
  std::vector<int> batch_sizes() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return batch_sizes_;
  }

 private:
  static Estimate One(const EstimateRequest& r) {
    Estimate e;
    if (r.image.empty() || r.image.type() != CV_8UC3) {
      e.reason = "empty image";
      return e;
    }
    if (!r.box.IsValid()) {
      e.reason = "invalid box";
      return e;
    }
    const cv::Mat crop = render::CropImage(r.image, r.box);
    const cv::Scalar mean = cv::mean(crop);
    const double intensity = (mean[0] + mean[1] + mean[2]) / (3.0 * 255.0);
    e.rotmat = body::IdentityRotations();
    e.rotmat[0] = body::AxisAngleToMatrix(Eigen::Vector3f(3.14159265f, 0.f, 0.f));
    e.rotmat[1] = body::AxisAngleToMatrix(Eigen::Vector3f(0.f, 0.f, static_cast<float>(intensity)));
    body::RotationsToPose(e.rotmat, e.pose.data());
    const body::BodyModel& m = body::BodyModel::Builtin();
    e.betas.assign(10, 0.f);
    for (int c = 0; c < 3; ++c) e.betas[static_cast<size_t>(c)] = static_cast<float>(mean[c] / 255.0 - 0.5);
    body::BodyOutput o;
    if (!m.Forward(e.rotmat, e.betas.data(), static_cast<int>(e.betas.size()), &o).ok()) {
      e.reason = "forward failed";
      return e;
    }
    e.vertices = o.vertices;
    e.camera = {0.9 + 0.01 * r.box.scale, 0.001 * r.box.center_px.x(), 0.001 * r.box.center_px.y()};
    e.valid = true;
    return e;
  }
  int max_batch_;
  mutable std::mutex mutex_;
  mutable std::vector<int> batch_sizes_;
};

using posewatch::testing::FreshTempDir;  // tests/testing/temp_dir.h

/// A small synthetic split (sim-graphcmr predictions, procedural backgrounds, 160x120 images).
inline std::string TinySplit(const std::string& tag, int sequences = 2, int frames = 3, uint64_t seed = 5) {
  base::SetLogLevel(base::LogLevel::kWarning);
  synth::SynthOptions o;
  o.domain = synth::Domain::kStudio;
  o.sequences = sequences;
  o.frames = frames;
  o.seed = seed;
  o.image_width = 160;
  o.image_height = 120;
  o.backgrounds.force_procedural = true;
  const std::string dir = FreshTempDir(tag);
  auto s = synth::GenerateSplit(o, dir);
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  return dir;
}

}  // namespace posewatch::data::testing
