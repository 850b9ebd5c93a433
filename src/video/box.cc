#include "posewatch/video/box.h"

#include <algorithm>
#include <numeric>

namespace posewatch::video {

namespace {
double Intersection(const Box& a, const Box& b) {
  const double w = std::min(a.x + a.width, b.x + b.width) - std::max(a.x, b.x);
  const double h = std::min(a.y + a.height, b.y + b.height) - std::max(a.y, b.y);
  return w > 0.0 && h > 0.0 ? w * h : 0.0;
}
}  // namespace

double BoxIoU(const Box& a, const Box& b) {
  const double i = Intersection(a, b);
  const double u = a.area() + b.area() - i;
  return u > 0.0 ? i / u : 0.0;
}

double BoxCoverage(const Box& inner, const Box& outer) {
  const double a = inner.area();
  return a > 0.0 ? Intersection(inner, outer) / a : 0.0;
}

std::vector<Box> NonMaxSuppression(std::vector<Box> boxes, double max_iou) {
  std::vector<size_t> order(boxes.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return boxes[a].score > boxes[b].score; });
  std::vector<Box> kept;
  for (size_t i : order) {
    bool suppressed = false;
    for (const Box& k : kept) {
      if (BoxIoU(boxes[i], k) > max_iou) {
        suppressed = true;
        break;
      }
    }
    if (!suppressed) kept.push_back(boxes[i]);
  }
  return kept;
}

geometry::CropWindow CropWindowForBox(const Box& box, double expand) {
  geometry::CropWindow w;
  w.center_px = {box.center_x(), box.center_y()};
  w.scale = box.area() > 0.0 ? expand * std::max(box.width, box.height) / 200.0 : 0.0;
  return w;
}

}  // namespace posewatch::video
