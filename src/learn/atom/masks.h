// src/learn/atom/masks.h — private: ground-truth masks in the crop frame, and the crop-space IoU of ATOM's labels.
#pragma once

#include <opencv2/core.hpp>

#include "posewatch/geometry/camera.h"

namespace posewatch::learn::internal {

inline constexpr uint8_t kMaskPerson = 255;
inline constexpr uint8_t kMaskOutsideImage = 1;

/// The GT mask (CV_8UC1, nonzero = person) cut into a crop x crop grid with nearest neighbour: crop pixel (r, c)
/// samples window pixel (y0 + floor((r + 0.5) h / crop), x0 + floor((c + 0.5) w / crop)) of the window
/// PixelBounds(crop) — the same sampling SegIoU uses — giving 255 (person), 0 (background) or 1 (outside the
/// image). `outside_px` receives the person pixels outside the window, in crop-pixel units ((crop/w)(crop/h) each).
void CropMaskNearest(const cv::Mat& mask, const geometry::CropWindow& window, int crop, cv::Mat* out,
                     double* outside_px);

/// IoU of a crop silhouette (nonzero = covered) with a mask from CropMaskNearest plus its outside count; crop pixels
/// outside the image are ignored (GraphCMR's uncrop drops them). NaN when both are empty.
double CropIoU(const cv::Mat& silhouette, const cv::Mat& gt_crop, double gt_outside_px);

}  // namespace posewatch::learn::internal
