#include "posewatch/monitors/canny_monitor.h"

#include <opencv2/imgproc.hpp>

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "monitors/monitor_util.h"

namespace posewatch::monitors {
namespace {

void CheckPair(const cv::Mat& grey, const cv::Mat& silhouette, const char* who) {
  if (grey.type() != CV_8UC1 || silhouette.type() != CV_8UC1 || grey.size() != silhouette.size() || grey.empty()) {
    std::ostringstream msg;
    msg << who << ": expected two non-empty CV_8UC1 images of the same size, found grey " << grey.cols << "x"
        << grey.rows << " type " << grey.type() << " and silhouette " << silhouette.cols << "x" << silhouette.rows
        << " type " << silhouette.type();
    throw std::invalid_argument(msg.str());
  }
}

}  // namespace

base::Status CannyOptions::Validate() const {
  if (!(low >= 0.0 && low <= high && high <= 10000.0)) {
    std::ostringstream msg;
    msg << "CannyOptions: expected 0 <= low <= high <= 10000, found low=" << low << " high=" << high;
    return base::InvalidArgumentError(msg.str());
  }
  if (aperture != 3 && aperture != 5 && aperture != 7) {
    return base::InvalidArgumentError("CannyOptions.aperture: expected 3, 5 or 7, found " + std::to_string(aperture));
  }
  return base::Status::Ok();
}

base::Status CannyMonitor::Options::Validate() const {
  POSEWATCH_RETURN_IF_ERROR(canny.Validate().WithContext("CannyMonitor::Options.canny"));
  if (dilation_px < 1 || dilation_px > 31 || dilation_px % 2 == 0) {
    return base::InvalidArgumentError("CannyMonitor::Options.dilation_px: expected an odd integer in [1, 31], found " +
                                      std::to_string(dilation_px));
  }
  if (name.empty()) return base::InvalidArgumentError("CannyMonitor::Options.name: expected a non-empty name");
  return base::Status::Ok();
}

CannyMonitor::CannyMonitor(Options options) : options_(std::move(options)) {
  const base::Status s = options_.Validate();
  if (!s.ok()) throw std::invalid_argument(s.ToString());
  kernel_ = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(options_.dilation_px, options_.dilation_px));
}

base::StatusOr<CannyMonitor> CannyMonitor::Create(Options options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  return CannyMonitor(std::move(options));
}

double CannyMonitor::EdgeOverlapFraction(const cv::Mat& silhouette_edges, const cv::Mat& image_edges_dilated) {
  CheckPair(image_edges_dilated, silhouette_edges, "CannyMonitor::EdgeOverlapFraction");
  int64_t contour = 0, hit = 0;
  for (int r = 0; r < silhouette_edges.rows; ++r) {
    const uint8_t* s = silhouette_edges.ptr<uint8_t>(r);
    const uint8_t* d = image_edges_dilated.ptr<uint8_t>(r);
    for (int c = 0; c < silhouette_edges.cols; ++c) {
      if (s[c] != 0) {
        ++contour;
        hit += d[c] != 0;
      }
    }
  }
  return contour == 0 ? kNaN : static_cast<double>(hit) / static_cast<double>(contour);
}

double CannyMonitor::OverlapScore(const cv::Mat& grey, const cv::Mat& silhouette) const {
  CheckPair(grey, silhouette, "CannyMonitor::OverlapScore");
  // Per-thread scratch so that the per-frame path does not allocate once warm.
  thread_local cv::Mat binary, sil_edges, img_edges, dilated;
  const CannyOptions& c = options_.canny;
  cv::compare(silhouette, 0, binary, cv::CMP_GT);  // any nonzero -> 255, so 0/1 masks work too
  cv::Canny(binary, sil_edges, c.low, c.high, c.aperture, c.l2_gradient);
  cv::Canny(grey, img_edges, c.low, c.high, c.aperture, c.l2_gradient);
  if (options_.dilation_px > 1) {
    cv::dilate(img_edges, dilated, kernel_);
  } else {
    img_edges.copyTo(dilated);
  }
  return EdgeOverlapFraction(sil_edges, dilated);
}

MonitorOutput CannyMonitor::Evaluate(const PreparedFrame& frame, StreamState*) const noexcept {
  return internal::Fenced(options_.name, [&]() -> MonitorOutput {
    const std::string missing = internal::MissingInputs(frame, true, true, false, false);
    if (!missing.empty()) return internal::InvalidOutput(options_.name, missing);
    const double score = OverlapScore(frame.crop_grey, frame.silhouette);
    if (!std::isfinite(score)) {
      return internal::InvalidOutput(options_.name, "the silhouette has no Canny contour inside the crop");
    }
    MonitorOutput out;
    out.valid = true;
    out.score = score;
    out.badness = 1.0 - score;
    return out;
  });
}

}  // namespace posewatch::monitors
