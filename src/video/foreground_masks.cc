#include "posewatch/video/foreground_masks.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <limits>

#include "posewatch/monitors/seg_monitor.h"

namespace posewatch::video {

base::Status ForegroundSegmentation::SetFrame(int64_t frame_index, const cv::Mat& foreground) {
  if (!foreground.empty() && foreground.type() != CV_8UC1) {
    return base::InvalidArgumentError("ForegroundSegmentation::SetFrame: expected a CV_8UC1 mask, found type " +
                                      std::to_string(foreground.type()));
  }
  cv::Mat labels;
  if (!foreground.empty()) {
    try {
      cv::connectedComponents(foreground, labels, 8, CV_32S);
    } catch (const cv::Exception& e) {
      return base::InternalError(std::string("ForegroundSegmentation: OpenCV: ") + e.what());
    }
  }
  std::lock_guard<std::mutex> lock(mutex_);
  frame_index_ = frame_index;
  labels_ = labels;
  return base::Status::Ok();
}

base::StatusOr<monitors::PersonMasks> ForegroundSegmentation::Segment(const monitors::PreparedFrame& frame) const {
  const int64_t want = frame.frame != nullptr ? frame.frame->index : -1;
  std::lock_guard<std::mutex> lock(mutex_);
  if (want != frame_index_) {
    return base::NotFoundError("bgsub segmentation: the foreground held is of frame " + std::to_string(frame_index_) +
                               ", asked for frame " + std::to_string(want));
  }
  monitors::PersonMasks masks;
  masks.space = monitors::MaskSpace::kOriginal;
  if (!labels_.empty()) masks.layers.push_back(labels_);
  return masks;
}

double RealMaskIoU(const cv::Mat& silhouette_crop, const cv::Mat& foreground, const Box& box,
                   const geometry::CropWindow& window) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (silhouette_crop.empty() || silhouette_crop.type() != CV_8UC1 || foreground.empty() ||
      foreground.type() != CV_8UC1 || !window.IsValid() || box.area() <= 0.0) {
    return nan;
  }
  const cv::Rect r = cv::Rect(static_cast<int>(std::floor(box.x)), static_cast<int>(std::floor(box.y)),
                              static_cast<int>(std::ceil(box.width)), static_cast<int>(std::ceil(box.height))) &
                     cv::Rect(0, 0, foreground.cols, foreground.rows);
  if (r.area() <= 0) return nan;
  cv::Mat reference = cv::Mat::zeros(foreground.size(), CV_8UC1);
  foreground(r).copyTo(reference(r));
  if (cv::countNonZero(reference(r)) == 0) return nan;
  cv::threshold(reference(r), reference(r), 0, 1, cv::THRESH_BINARY);
  monitors::PersonMasks masks;
  masks.space = monitors::MaskSpace::kOriginal;
  masks.layers.push_back(reference);
  base::StatusOr<double> dice = monitors::BestPersonDice(silhouette_crop, masks, window, /*count_outside=*/false,
                                                         foreground.size());
  if (!dice.ok() || !std::isfinite(*dice)) return nan;
  return monitors::DiceToIoU(*dice);
}

}  // namespace posewatch::video
