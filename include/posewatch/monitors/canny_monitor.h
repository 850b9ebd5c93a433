// posewatch/monitors/canny_monitor.h — CannyM: do the predicted silhouette's contours lie on image edges?
// (paper §III-C).
//
// Canny on the grey crop and on the predicted silhouette; the image edges are dilated with a 5x5 kernel;
// score = fraction of silhouette-contour pixels that land on a dilated image edge (in [0,1], higher =
// better); badness = 1 - score.
//
//   monitors::CannyMonitor canny({});
//   monitors::MonitorOutput out = canny.Evaluate(prepared, nullptr);   // stateless
//
// Thread-safety: immutable; Evaluate is const, reentrant and may run concurrently (each thread keeps its own
// scratch images). No internal OpenCV threading is requested (safe under cv::setNumThreads(1)).
#pragma once

#include <opencv2/core.hpp>

#include <string>

#include "posewatch/base/status.h"
#include "posewatch/monitors/edges.h"
#include "posewatch/monitors/monitor.h"

namespace posewatch::monitors {

class CannyMonitor : public Monitor {
 public:
  struct Options {
    CannyOptions canny;
    /// Side of the square dilation kernel applied to the image edges, px (odd, 1..31). Default 5 (paper:
    /// "a 5x5 kernel in our tests"). 1 = no dilation.
    int dilation_px = 5;
    /// Name of the monitor (CSV prefix). Default "canny".
    std::string name = "canny";
    base::Status Validate() const;
  };

  /// Throws std::invalid_argument when options.Validate() fails; use Create for a Status.
  explicit CannyMonitor(Options options);
  static base::StatusOr<CannyMonitor> Create(Options options);

  std::string name() const override { return options_.name; }
  /// Needs crop_grey and a non-empty silhouette (PreparedFrame flags has_image, crop_ok, silhouette_ok).
  /// Invalid when the silhouette has no Canny contour. score = overlap fraction in [0,1]; badness = 1 - score;
  /// predicts no loss. `state` is unused.
  MonitorOutput Evaluate(const PreparedFrame& frame, StreamState* state) const noexcept override;

  /// The score on raw inputs: `grey` CV_8UC1 and `silhouette` CV_8UC1 (nonzero = covered) of the same size.
  /// Returns NaN when the silhouette has no contour pixel. Throws std::invalid_argument on mismatched inputs.
  double OverlapScore(const cv::Mat& grey, const cv::Mat& silhouette) const;
  /// The score from edge images already computed (with these Options' canny parameters; not checked).
  double OverlapScore(const EdgeImages& edges) const;

  /// Fraction of the nonzero pixels of `silhouette_edges` that are nonzero in `image_edges_dilated` (both
  /// CV_8UC1, same size); NaN when silhouette_edges has no nonzero pixel.
  static double EdgeOverlapFraction(const cv::Mat& silhouette_edges, const cv::Mat& image_edges_dilated);

  const Options& options() const { return options_; }

 private:
  Options options_;
  cv::Mat kernel_;
};

}  // namespace posewatch::monitors
