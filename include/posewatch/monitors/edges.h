// posewatch/monitors/edges.h — the Canny edge images that CannyM and FeatureM share, computed once per frame.
//
// CannyM and FeatureM both run Canny on the grey crop and on the predicted silhouette, with the same parameters
// by default. FramePreparer computes the two edge images once when asked to (FramePreparer::Options::edges, which
// MonitorSuite sets when FeatureM or CannyM is listed) and writes them inside a zero border, which is FeatureM's
// padding before ORB. Each monitor reuses them when they were made with its own CannyOptions (and, for FeatureM,
// with its own padding) and computes its own otherwise. Either way the edge images are the same bytes, so the
// verdicts do not depend on whether they were shared.
//
//   monitors::EdgeImages e;
//   monitors::ComputeEdges(grey, silhouette, monitors::CannyOptions{}, /*border_px=*/31, &e);  // reuses e's buffers
//   const cv::Mat& edges = e.image;              // [H,W] CV_8UC1, 255 = edge
//   cv::Mat padded = e.Padded(e.image);          // [H+62,W+62], the zero border included (a view, no copy)
//
// Thread-safety: plain data and functions; distinct EdgeImages may be computed concurrently.
#pragma once

#include <opencv2/core.hpp>

#include <optional>

#include "posewatch/base/status.h"

namespace posewatch::monitors {

/// Parameters of cv::Canny, shared by CannyM and FeatureM. The paper gives none.
struct CannyOptions {
  /// Hysteresis low threshold on the gradient magnitude (8-bit grey levels). Default 100 (the customary
  /// OpenCV example value). Range [0, high].
  double low = 100.0;
  /// Hysteresis high threshold. Default 200. Range [low, 10000].
  double high = 200.0;
  /// Sobel aperture: 3, 5 or 7. Default 3.
  int aperture = 3;
  /// Use the L2 gradient norm instead of L1. Default false (OpenCV's default).
  bool l2_gradient = false;
  base::Status Validate() const;
  bool operator==(const CannyOptions& o) const {
    return low == o.low && high == o.high && aperture == o.aperture && l2_gradient == o.l2_gradient;
  }
  bool operator!=(const CannyOptions& o) const { return !(*this == o); }
};

/// The two edge images of one prepared frame, each a view into a buffer that extends `border_px` zero pixels
/// beyond it on every side (the buffer is exactly that size: the view plus its border is the whole buffer).
struct EdgeImages {
  /// The Canny parameters the images were made with; unset = not computed (then `image` and `silhouette` are
  /// meaningless).
  std::optional<CannyOptions> canny;
  /// Zero pixels around each view inside its buffer. In [0, 255].
  int border_px = 0;
  /// Canny of the grey crop, [C,C] CV_8UC1, 255 = edge.
  cv::Mat image;
  /// Canny of the silhouette's coverage (silhouette > 0 -> 255), [C,C] CV_8UC1.
  cv::Mat silhouette;
  /// The buffers behind the two views (kept so that the next frame reuses them).
  cv::Mat image_buffer, silhouette_buffer;

  /// Whether the images were computed with exactly these parameters.
  bool Has(const CannyOptions& c) const { return canny.has_value() && *canny == c; }
  /// `view` (image or silhouette) with its whole zero border: [C + 2 border_px]^2, a view of the buffer.
  static cv::Mat Padded(const cv::Mat& view, int border_px);
  cv::Mat Padded(const cv::Mat& view) const { return Padded(view, border_px); }
};

/// Canny of `src` (CV_8UC1) written into the middle of a zero buffer with `border_px` on each side, reusing
/// `buffer` when it already has the size. `view` becomes the [src.rows, src.cols] part without the border.
/// Throws cv::Exception / std::invalid_argument on a wrong type or border_px outside [0, 255].
void CannyInBorder(const cv::Mat& src, const CannyOptions& canny, int border_px, cv::Mat* buffer, cv::Mat* view);

/// Both edge images: Canny of `grey` (CV_8UC1) and of `silhouette > 0` (CV_8UC1, same size), into `out`, reusing
/// its buffers. Sets out->canny and out->border_px. Throws std::invalid_argument on mismatched inputs.
void ComputeEdges(const cv::Mat& grey, const cv::Mat& silhouette, const CannyOptions& canny, int border_px,
                  EdgeImages* out);

}  // namespace posewatch::monitors
