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
    // Branch-free so that the compiler vectorises it (edge pixels are scattered: the branch mispredicts).
    int row_contour = 0, row_hit = 0;
    for (int c = 0; c < silhouette_edges.cols; ++c) {
      const int on = s[c] != 0;
      row_contour += on;
      row_hit += on & static_cast<int>(d[c] != 0);
    }
    contour += row_contour;
    hit += row_hit;
  }
  return contour == 0 ? kNaN : static_cast<double>(hit) / static_cast<double>(contour);
}

double CannyMonitor::OverlapScore(const cv::Mat& grey, const cv::Mat& silhouette) const {
  CheckPair(grey, silhouette, "CannyMonitor::OverlapScore");
  // Per-thread scratch so that the per-frame path does not allocate once warm.
  thread_local EdgeImages edges;
  ComputeEdges(grey, silhouette, options_.canny, 0, &edges);
  return OverlapScore(edges);
}

double CannyMonitor::OverlapScore(const EdgeImages& edges) const {
  thread_local cv::Mat dilated;
  if (options_.dilation_px > 1) {
    // The views' zero border (if any) cannot change a dilation: 0 is the smallest value.
    cv::dilate(edges.image, dilated, kernel_);
  } else {
    edges.image.copyTo(dilated);
  }
  return EdgeOverlapFraction(edges.silhouette, dilated);
}

MonitorOutput CannyMonitor::Evaluate(const PreparedFrame& frame, StreamState*) const noexcept {
  return internal::Fenced(options_.name, [&]() -> MonitorOutput {
    const std::string missing = internal::MissingInputs(frame, true, true, false, false);
    if (!missing.empty()) return internal::InvalidOutput(options_.name, missing);
    // The preparer's shared edges when they were made with these parameters (same bytes as computing them here).
    const double score = frame.edges.Has(options_.canny) ? OverlapScore(frame.edges)
                                                          : OverlapScore(frame.crop_grey, frame.silhouette);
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
