#include "posewatch/render/crop_image.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cstdint>
#include <vector>

#include "posewatch/base/logging.h"

namespace posewatch::render {
namespace {

// Largest window side that is padded into a temporary image before resizing (8192^2 x 3 bytes = 192 MiB).
constexpr int kMaxPaddedSide = 8192;

// Pillow's nearest-neighbour source indices for resizing src -> dst samples (ImagingScaleAffine): a running
// float64 position started at half a step and advanced by one step per output sample, truncated.
void NearestSourceTable(int src, int dst, int first, int count, std::vector<int>* table) {
  const double step = static_cast<double>(src) / dst;
  table->resize(count);
  // Windows that start more than 2^20 px before the image (absurd boxes) start the walk by multiplication
  // instead of replaying a million steps; everything else is Pillow's running sum.
  int i = 0;
  double pos = step * 0.5;
  if (first > (1 << 20)) {
    i = first;
    pos = step * (first + 0.5);
  }
  for (; i < first + count; ++i, pos += step) {
    if (i < first) continue;
    const int s = pos < 0.0 ? 0 : static_cast<int>(pos);
    (*table)[i - first] = std::min(s, src - 1);
  }
}

}  // namespace

cv::Mat CropImage(const cv::Mat& image, const geometry::CropWindow& window, int crop_size) {
  if (image.empty() || !window.IsValid() || crop_size <= 0) return cv::Mat();
  const geometry::CropWindow::Bounds b = window.PixelBounds(crop_size);
  const int ww = b.width(), wh = b.height();
  if (ww <= 0 || wh <= 0) return cv::Mat();
  try {
    cv::Mat out;
    const int interp = (ww > crop_size || wh > crop_size) ? cv::INTER_AREA : cv::INTER_LINEAR;
    if (b.x0 >= 0 && b.y0 >= 0 && b.x1 <= image.cols && b.y1 <= image.rows) {
      // The window lies inside the image: resize straight from it. cv::resize reads only the pixels of its input
      // (it clamps at the input's own edge, never beyond a view), so this is the padded copy below without the
      // copy — a window-sized allocation and memcpy per person per frame.
      cv::resize(image(cv::Rect(b.x0, b.y0, ww, wh)), out, cv::Size(crop_size, crop_size), 0, 0, interp);
    } else if (std::max(ww, wh) <= kMaxPaddedSide) {
      cv::Mat padded(wh, ww, image.type(), cv::Scalar::all(0));
      const int ox0 = std::max(0, b.x0), ox1 = std::min(image.cols, b.x1);
      const int oy0 = std::max(0, b.y0), oy1 = std::min(image.rows, b.y1);
      if (ox0 < ox1 && oy0 < oy1) {
        image(cv::Rect(ox0, oy0, ox1 - ox0, oy1 - oy0))
            .copyTo(padded(cv::Rect(ox0 - b.x0, oy0 - b.y0, ox1 - ox0, oy1 - oy0)));
      }
      cv::resize(padded, out, cv::Size(crop_size, crop_size), 0, 0, interp);
    } else {
      // Destination pixel centre j + 0.5 samples window coordinate (j + 0.5) * ww / crop (pixel-centre
      // convention of cv::resize); in source pixel indices: x0 + (j + 0.5) * sx - 0.5.
      const double sx = static_cast<double>(ww) / crop_size, sy = static_cast<double>(wh) / crop_size;
      cv::Mat M = (cv::Mat_<double>(2, 3) << sx, 0.0, b.x0 + 0.5 * sx - 0.5, 0.0, sy, b.y0 + 0.5 * sy - 0.5);
      cv::warpAffine(image, out, M, cv::Size(crop_size, crop_size), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                     cv::BORDER_CONSTANT, cv::Scalar::all(0));
    }
    return out;
  } catch (const cv::Exception& e) {
    POSEWATCH_LOG(kWarning) << "CropImage: OpenCV failed on a " << image.cols << "x" << image.rows
                            << " image of type " << image.type() << ": " << e.what();
    return cv::Mat();
  }
}

cv::Mat UncropMask(const cv::Mat& crop_mask, const geometry::CropWindow& window, int width, int height) {
  if (crop_mask.empty() || crop_mask.type() != CV_8UC1 || crop_mask.rows != crop_mask.cols || !window.IsValid() ||
      width <= 0 || height <= 0) {
    return cv::Mat();
  }
  const int res = crop_mask.cols;
  const geometry::CropWindow::Bounds b = window.PixelBounds(res);
  cv::Mat out(height, width, CV_8UC1, cv::Scalar(0));
  const int ww = b.width(), wh = b.height();
  if (ww <= 0 || wh <= 0) return out;
  const int ox0 = std::max(0, b.x0), ox1 = std::min(width, b.x1);
  const int oy0 = std::max(0, b.y0), oy1 = std::min(height, b.y1);
  if (ox0 >= ox1 || oy0 >= oy1) return out;
  std::vector<int> src_col, src_row;
  NearestSourceTable(res, ww, ox0 - b.x0, ox1 - ox0, &src_col);
  NearestSourceTable(res, wh, oy0 - b.y0, oy1 - oy0, &src_row);
  for (int y = oy0; y < oy1; ++y) {
    const uint8_t* src = crop_mask.ptr<uint8_t>(src_row[y - oy0]);
    uint8_t* dst = out.ptr<uint8_t>(y);
    for (int x = ox0; x < ox1; ++x) dst[x] = src[src_col[x - ox0]];
  }
  return out;
}

}  // namespace posewatch::render
