// posewatch/monitors/feature_monitor.h — FeatureM: ORB features of the silhouette's contours matched to the
// image's edges (paper §III-B).
//
// Canny on the grey crop and on the predicted silhouette; ORB keypoints and descriptors on both edge images;
// each silhouette keypoint is matched to its two nearest image keypoints by Hamming distance; the match is an
// inlier when its distance is < ratio (0.75) x the second's and the two keypoints are < 26 px apart.
// score = inliers / silhouette keypoints (in [0,1], higher = better); badness = 1 - score.
//
//   monitors::FeatureMonitor feature({});
//   monitors::MonitorOutput out = feature.Evaluate(prepared, nullptr);   // stateless
//
// Thread-safety: immutable; Evaluate is const and may run concurrently (the ORB detector and the scratch images
// are per thread).
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

#include <cstdint>
#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/monitors/canny_monitor.h"
#include "posewatch/monitors/monitor.h"

namespace posewatch::monitors {

/// Counts of one silhouette-to-image matching.
struct FeatureMatchCounts {
  int64_t silhouette_keypoints = 0;
  int64_t image_keypoints = 0;
  int64_t inliers = 0;
  /// inliers / silhouette_keypoints; NaN when there is no silhouette keypoint.
  double fraction() const;
};

class FeatureMonitor : public Monitor {
 public:
  struct Options {
    CannyOptions canny;
    /// Lowe ratio: the best match is accepted when its Hamming distance is < ratio x the second best's.
    /// Default 0.75 (paper). Range (0, 1]. With a single image keypoint there is no second distance and the
    /// ratio test passes.
    double ratio = 0.75;
    /// Largest pixel distance (crop pixels, strict <) between matched keypoints. Default 26 (paper,
    /// "determined experimentally"; in the 224 crop). Range (0, 10000].
    double max_distance_px = 26.0;
    /// ORB: most keypoints kept per image. Default 500 (OpenCV's default). Range [1, 100000].
    int orb_features = 500;
    /// ORB pyramid scale factor. Default 1.2 (OpenCV). Range (1, 4].
    double orb_scale_factor = 1.2;
    /// ORB pyramid levels. Default 8 (OpenCV). Range [1, 16].
    int orb_levels = 8;
    /// ORB border without keypoints and BRIEF patch size, px. Default 31 (OpenCV). Range [3, 255].
    int orb_patch_size = 31;
    /// ORB's FAST threshold. Default 20 (OpenCV). Range [1, 255].
    int orb_fast_threshold = 20;
    /// Zero border added around both edge images before ORB, px. ORB finds no keypoint within
    /// orb_patch_size of the border, and GraphCMR's crops put the head and feet close to it; padding by the
    /// patch size keeps the whole crop usable. Default 31. Range [0, 255]. Keypoint positions are reported
    /// in unpadded crop pixels.
    int border_pad_px = 31;
    /// Name of the monitor (CSV prefix). Default "feature".
    std::string name = "feature";
    base::Status Validate() const;
  };

  /// Throws std::invalid_argument when options.Validate() fails; use Create for a Status.
  explicit FeatureMonitor(Options options);
  static base::StatusOr<FeatureMonitor> Create(Options options);

  std::string name() const override { return options_.name; }
  /// Needs crop_grey and a non-empty silhouette. Invalid when the silhouette's contours give no ORB keypoint;
  /// an image without keypoints is a valid judgement with score 0. Predicts no loss. `state` is unused.
  MonitorOutput Evaluate(const PreparedFrame& frame, StreamState* state) const noexcept override;

  /// The whole pipeline on raw inputs: `grey` CV_8UC1 and `silhouette` CV_8UC1 (nonzero = covered), same size.
  /// Throws std::invalid_argument on mismatched inputs.
  FeatureMatchCounts Match(const cv::Mat& grey, const cv::Mat& silhouette) const;
  /// The same from edge images already computed (with these Options' canny parameters; not checked). Pads for
  /// ORB without a copy when edges.border_px equals border_pad_px.
  FeatureMatchCounts Match(const EdgeImages& edges) const;

  /// The matching rule alone. `silhouette_descriptors` / `image_descriptors` are CV_8U rows of equal width
  /// (ORB: 32 bytes), one per keypoint. For each silhouette keypoint the two image keypoints with the
  /// smallest Hamming distances d1 <= d2 (ties: lower index first) are found; it is an inlier when
  /// d1 < ratio * d2 (or there is one image keypoint) and |p_sil - p_img1| < max_distance_px.
  /// Throws std::invalid_argument when the counts or widths do not match.
  static FeatureMatchCounts CountInliers(const std::vector<cv::KeyPoint>& silhouette_keypoints,
                                         const cv::Mat& silhouette_descriptors,
                                         const std::vector<cv::KeyPoint>& image_keypoints,
                                         const cv::Mat& image_descriptors, double ratio, double max_distance_px);

  const Options& options() const { return options_; }

 private:
  Options options_;
};

}  // namespace posewatch::monitors
