// posewatch/estimator/image_estimator.h — the monitored network as the online loop sees it: (image, box) in,
// GraphCMR-shaped outputs out.
//
// An ImageEstimator is what a perception stack runs before posewatch: a network that maps a person's crop window
// in a camera image to an SMPL-layout mesh and a weak-perspective camera. It reads only the pixels and the box —
// never ground truth. posewatch's learned `posewatch-hmr` (learn/hmr_estimator.h) implements it; a wrapper around
// a user's own network can too. The outputs plug straight into monitors::Frame.
//
//   POSEWATCH_ASSIGN_OR_RETURN(auto est, learn::HmrEstimator::Load("out/demo/models/estimator.pt"));
//   monitors::StreamState stream;
//   for (const cv::Mat& image : camera) {
//     estimator::EstimateRequest req{image, box};
//     estimator::Estimate e = est->EstimateOne(req);             // never throws; e.valid / e.reason
//     monitors::Frame f = monitors::ToMonitorFrame(req, e, track_id);  // monitors/estimate_frame.h
//     monitors::FrameVerdict v = suite.Evaluate(f, &stream);     // monitors/suite.h
//   }
//
// Contract of every implementation:
//   - outputs are in GraphCMR's conventions (graphcmr-conventions.md §3): vertices [V,3] m, camera-frame
//     orientation, no translation; camera [s, tx, ty] in the 224 crop of the box; rotmat [24,3,3] local rotations
//     with [0] the global orientation; betas [B];
//   - EstimateBatch returns one Estimate per request, in order; a request it cannot process (empty image, invalid
//     box) yields valid = false with a reason and the others are unaffected;
//   - the result for a request does not depend on the other requests of the batch (to float rounding).
//
// Thread-safety: implementations are immutable after creation; EstimateBatch is const and may be called
// concurrently.
#pragma once

#include <opencv2/core.hpp>

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "posewatch/base/progress.h"
#include "posewatch/base/status.h"
#include "posewatch/body/body_model.h"
#include "posewatch/body/rotation.h"
#include "posewatch/geometry/camera.h"
#include "posewatch/geometry/types.h"

namespace posewatch::estimator {

/// One person to estimate: the full image and the person's box.
struct EstimateRequest {
  /// Full original image, 8-bit BGR (CV_8UC3, as cv::imread gives it). Shared, not copied.
  cv::Mat image;
  /// The person's crop window in original-image pixels (GraphCMR/SPIN center and scale = side / 200).
  geometry::CropWindow box;
};

/// The network's output for one request (GraphCMR names in the comments).
struct Estimate {
  bool valid = false;                     ///< false: the request could not be processed (see reason)
  std::string reason;                     ///< why not valid ("" when valid)
  geometry::Points3f vertices;            ///< pred_vertices [V,3] m
  geometry::WeakPerspectiveCamera camera; ///< pred_camera [s, tx, ty]
  body::RotationSet rotmat{};             ///< pred_rotmat [24,3,3]
  std::array<float, 72> pose{};           ///< pred_pose [72], axis-angle of rotmat
  std::vector<float> betas;               ///< pred_betas [B]
  /// The network's own view of the input (pred_features [F] float32), for white-box monitors that read an
  /// estimator's internals; empty when the estimator exposes none. Its layout is the estimator's
  /// (ImageEstimator::features_layout()); every valid estimate of one estimator has the same F.
  std::vector<float> features;
};

class ImageEstimator {
 public:
  virtual ~ImageEstimator() = default;
  /// Short name recorded wherever an estimator is named (meta.json, report headers): "posewatch-hmr".
  virtual std::string name() const = 0;
  /// The body model whose topology the vertices have (the monitors need the same one).
  virtual const body::BodyModel& body_model() const = 0;
  /// What Estimate::features holds, as one line (e.g. "posewatch-hmr/1 pooled:512 ief:3x157 flip:12"); "" when the
  /// estimator writes no features. Recorded beside the features so that a monitor trained on one layout refuses
  /// another.
  virtual std::string features_layout() const { return ""; }
  /// A short hash identifying these weights ("" = unknown). Datasets labelled by one estimator record it, so that
  /// training data from two different networks is not mixed by mistake.
  virtual std::string fingerprint() const { return ""; }
  /// The largest batch EstimateBatch processes at once (callers may pass more; they are chunked).
  virtual int max_batch() const { return 32; }
  /// One output per request, in order. Never throws; invalid requests give valid = false.
  virtual std::vector<Estimate> EstimateBatch(const std::vector<EstimateRequest>& requests) const = 0;
  /// EstimateBatch of one request.
  Estimate EstimateOne(const EstimateRequest& request) const { return EstimateBatch({request}).front(); }
};

}  // namespace posewatch::estimator
