#include "learn/atom/masks.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace posewatch::learn::internal {


// The GT mask cut into the crop with nearest neighbour: crop pixel (r, c) samples window pixel
// (y0 + floor((r + 0.5) h / crop), x0 + floor((c + 0.5) w / crop)) — the same sampling SegIoU uses — giving 255
// (person), 0 (background) or 1 (the window pixel is outside the image). `outside_px` receives the person pixels
// outside the window, in crop-pixel units.
void CropMaskNearest(const cv::Mat& mask, const geometry::CropWindow& window, int crop, cv::Mat* out,
                     double* outside_px) {
  const geometry::CropWindow::Bounds b = window.PixelBounds(crop);
  const int w = std::max(1, b.width());
  const int h = std::max(1, b.height());
  out->create(crop, crop, CV_8UC1);
  std::vector<int> cols(static_cast<size_t>(crop));
  for (int c = 0; c < crop; ++c) {
    cols[static_cast<size_t>(c)] = b.x0 + static_cast<int>(std::floor((c + 0.5) * w / crop));
  }
  for (int r = 0; r < crop; ++r) {
    const int y = b.y0 + static_cast<int>(std::floor((r + 0.5) * h / crop));
    uint8_t* dst = out->ptr<uint8_t>(r);
    const bool row_inside = y >= 0 && y < mask.rows;
    const uint8_t* src = row_inside ? mask.ptr<uint8_t>(y) : nullptr;
    for (int c = 0; c < crop; ++c) {
      const int x = cols[static_cast<size_t>(c)];
      if (!row_inside || x < 0 || x >= mask.cols) {
        dst[c] = kMaskOutsideImage;
      } else {
        dst[c] = src[x] != 0 ? kMaskPerson : 0;
      }
    }
  }
  int64_t outside = 0;
  for (int y = 0; y < mask.rows; ++y) {
    const uint8_t* src = mask.ptr<uint8_t>(y);
    const bool row_in = y >= b.y0 && y < b.y1;
    for (int x = 0; x < mask.cols; ++x) {
      if (src[x] != 0 && !(row_in && x >= b.x0 && x < b.x1)) ++outside;
    }
  }
  *outside_px = static_cast<double>(outside) * (static_cast<double>(crop) / w) * (static_cast<double>(crop) / h);
}

// IoU of a crop silhouette with the cropped GT (see CropMaskNearest); NaN when both are empty.
double CropIoU(const cv::Mat& silhouette, const cv::Mat& gt_crop, double gt_outside_px) {
  int64_t inter = 0, pred = 0, gt = 0;
  for (int r = 0; r < gt_crop.rows; ++r) {
    const uint8_t* s = silhouette.ptr<uint8_t>(r);
    const uint8_t* g = gt_crop.ptr<uint8_t>(r);
    for (int c = 0; c < gt_crop.cols; ++c) {
      if (g[c] == kMaskOutsideImage) continue;  // not part of the original image: GraphCMR's uncrop drops it
      const bool p = s[c] != 0;
      const bool t = g[c] == kMaskPerson;
      pred += p;
      gt += t;
      inter += p && t;
    }
  }
  const double uni = static_cast<double>(pred) + static_cast<double>(gt) + gt_outside_px - static_cast<double>(inter);
  if (uni <= 0.0) return std::numeric_limits<double>::quiet_NaN();
  return static_cast<double>(inter) / uni;
}

}  // namespace posewatch::learn::internal
