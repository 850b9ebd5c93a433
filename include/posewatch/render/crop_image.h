// posewatch/render/crop_image.h — the crop GraphCMR's network sees, and the inverse "uncrop" of a crop mask
// back to the original image (conventions §2; GraphCMR/SPIN utils/imutils.py `crop` and `uncrop`).
//
//   cv::Mat crop = render::CropImage(image_bgr, sample.crop);                 // 224 x 224, same type
//   cv::Mat full = render::UncropMask(silhouette_224, sample.crop, image.cols, image.rows);
//
// Both use the integer window geometry::CropWindow::PixelBounds() (bit-exact with GraphCMR): columns
// [x0, x1), rows [y0, y1) of the original image, zero outside the image.
//
// Thread-safety: pure functions; thread-safe (OpenCV may use its own threads inside cv::resize).
#pragma once

#include <opencv2/core.hpp>

#include "posewatch/geometry/camera.h"

namespace posewatch::render {

/// The network's input crop: the window PixelBounds(crop_size) cut from `image` (any OpenCV type and channel
/// count; channel order untouched), zero-padded where it leaves the image, resized to crop_size x crop_size.
/// Interpolation: cv::INTER_AREA when the window is larger than the crop along either axis (the closest
/// OpenCV filter to the antialiased PIL bilinear filter behind GraphCMR's scipy.misc.imresize), otherwise
/// cv::INTER_LINEAR (PIL's bilinear and OpenCV's agree when enlarging). Not reproduced: scipy's imresize of a
/// float crop also stretched its value range to [0, 255] (bytescale); posewatch keeps the values.
/// Windows with a side above 8192 px are resampled directly with a bilinear affine warp (same geometry,
/// no padded copy is allocated).
/// Returns an empty cv::Mat when the image is empty, the window is not IsValid() or its pixel window is empty
/// (a side of 0 px), crop_size <= 0, or OpenCV rejects the image type (logged as a warning).
cv::Mat CropImage(const cv::Mat& image, const geometry::CropWindow& window,
                  int crop_size = geometry::kDefaultCropSize);

/// GraphCMR's LSP-evaluation uncrop of a square crop mask (CV_8UC1, crop_size x crop_size; any values) to a
/// width x height CV_8UC1 original-image mask: the mask is resized to the window size with PIL's nearest
/// neighbour rule and pasted into the window; pixels outside the window are 0. The crop size used for
/// PixelBounds is crop_mask.cols. The nearest rule is reproduced bit-exactly from Pillow's ImagingScaleAffine
/// (scipy.misc.imresize(..., interp='nearest') calls it): source index = trunc(x_i) with x_0 = 0.5 * a,
/// x_{i+1} = x_i + a, a = src / dst in float64 (mathematically floor((i + 0.5) * src / dst)). OpenCV's
/// INTER_NEAREST_EXACT approximates this in 16-bit fixed point and differs on some rows and columns.
/// Returns an empty cv::Mat when crop_mask is empty or not CV_8UC1 or not square, the window is not
/// IsValid(), or width/height <= 0. A window of 0 px gives an all-zero mask.
cv::Mat UncropMask(const cv::Mat& crop_mask, const geometry::CropWindow& window, int width, int height);

}  // namespace posewatch::render
