#include "posewatch/monitors/edges.h"

#include <opencv2/imgproc.hpp>

#include <sstream>
#include <stdexcept>

namespace posewatch::monitors {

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

cv::Mat EdgeImages::Padded(const cv::Mat& view, int border_px) {
  cv::Mat padded = view;
  padded.adjustROI(border_px, border_px, border_px, border_px);
  return padded;
}

void CannyInBorder(const cv::Mat& src, const CannyOptions& canny, int border_px, cv::Mat* buffer, cv::Mat* view) {
  if (border_px < 0 || border_px > 255) {
    throw std::invalid_argument("CannyInBorder: border_px must be in [0, 255], found " + std::to_string(border_px));
  }
  const cv::Size whole(src.cols + 2 * border_px, src.rows + 2 * border_px);
  if (buffer->size() != whole || buffer->type() != CV_8UC1) {
    buffer->create(whole, CV_8UC1);
    buffer->setTo(0);  // the border stays zero: Canny below writes only the middle
  }
  *view = (*buffer)(cv::Rect(border_px, border_px, src.cols, src.rows));
  // dst is a view of the right size and type, so Canny writes into the buffer without reallocating.
  cv::Canny(src, *view, canny.low, canny.high, canny.aperture, canny.l2_gradient);
  if (view->data != buffer->data + static_cast<size_t>(border_px) * buffer->step[0] + border_px) {
    throw std::logic_error("CannyInBorder: cv::Canny reallocated its output");  // broken invariant
  }
}

void ComputeEdges(const cv::Mat& grey, const cv::Mat& silhouette, const CannyOptions& canny, int border_px,
                  EdgeImages* out) {
  if (grey.type() != CV_8UC1 || silhouette.type() != CV_8UC1 || grey.size() != silhouette.size() || grey.empty()) {
    std::ostringstream msg;
    msg << "ComputeEdges: expected two non-empty CV_8UC1 images of the same size, found grey " << grey.cols << "x"
        << grey.rows << " type " << grey.type() << " and silhouette " << silhouette.cols << "x" << silhouette.rows
        << " type " << silhouette.type();
    throw std::invalid_argument(msg.str());
  }
  out->canny.reset();
  thread_local cv::Mat binary;
  cv::compare(silhouette, 0, binary, cv::CMP_GT);  // any nonzero -> 255, so 0/1 masks work too
  CannyInBorder(binary, canny, border_px, &out->silhouette_buffer, &out->silhouette);
  CannyInBorder(grey, canny, border_px, &out->image_buffer, &out->image);
  out->border_px = border_px;
  out->canny = canny;
}

}  // namespace posewatch::monitors
