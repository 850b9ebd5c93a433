// posewatch/video/box.h — axis-aligned person boxes in video pixels: overlap, non-maximum suppression and the
// GraphCMR crop window of a box.
//
//   video::Box b{100, 40, 50, 120};                                // x, y (top-left), width, height, px
//   geometry::CropWindow w = video::CropWindowForBox(b);           // centre of b, scale = 1.2 * 120 / 200
//   std::vector<video::Box> kept = video::NonMaxSuppression(boxes, 0.45);
//
// Frame: original video pixels, x right, y down, (0, 0) the top-left corner of the top-left pixel. A box covers
// [x, x + width) x [y, y + height).
//
// Thread-safety: value types and pure functions.
#pragma once

#include <vector>

#include "posewatch/geometry/camera.h"

namespace posewatch::video {

/// One person box. `score`: detector confidence (higher = surer; 1 for boxes without one).
struct Box {
  double x = 0.0;       ///< left edge, px
  double y = 0.0;       ///< top edge, px
  double width = 0.0;   ///< px, > 0 for a usable box
  double height = 0.0;  ///< px, > 0 for a usable box
  double score = 1.0;

  double area() const { return width > 0.0 && height > 0.0 ? width * height : 0.0; }
  double center_x() const { return x + 0.5 * width; }
  double center_y() const { return y + 0.5 * height; }
};

/// Intersection over union of two boxes; 0 when either is empty or they do not overlap.
double BoxIoU(const Box& a, const Box& b);

/// Fraction of `inner` covered by `outer` (|a ∩ b| / |inner|); 0 for an empty inner box.
double BoxCoverage(const Box& inner, const Box& outer);

/// Greedy non-maximum suppression: boxes in decreasing score order, each kept unless its IoU with an already
/// kept box exceeds `max_iou` (in [0, 1]). Ties in score keep the earlier box. Returns the kept boxes in that
/// order.
std::vector<Box> NonMaxSuppression(std::vector<Box> boxes, double max_iou);

/// The person's crop window as GraphCMR's pipeline forms it from a detection box (and as the synthetic
/// benchmark does, synth/scene.cc): centre = the box centre, scale = expand · max(width, height) / 200, i.e. a
/// square of side expand · the longer box side. `expand` default 1.2 (SPIN/GraphCMR's detector-box margin).
/// A box with no area gives a window with scale 0 (CropWindow::IsValid() false).
geometry::CropWindow CropWindowForBox(const Box& box, double expand = 1.2);

}  // namespace posewatch::video
