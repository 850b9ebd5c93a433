#include "video/annotation.h"

#include <opencv2/highgui.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>

#include "posewatch/base/logging.h"
#include "posewatch/render/crop_image.h"
#include "video/thread_priority.h"
#include "video/video_output.h"

namespace posewatch::video {

cv::Scalar DecisionColour(bool estimate_valid, monitors::Decision d) {
  if (!estimate_valid) return {160, 160, 160};
  switch (d) {
    case monitors::Decision::kAccept: return {60, 200, 60};
    case monitors::Decision::kReject: return {40, 40, 230};
    case monitors::Decision::kNoThreshold: return {40, 210, 230};
  }
  return {255, 255, 255};
}

void BlendMask(cv::Mat* image, const cv::Mat& mask, const cv::Scalar& colour, double alpha, const cv::Rect& roi) {
  if (mask.empty()) return;
  // Per-pixel arithmetic: blending inside the region that holds the mask is the same image as blending all of it.
  const cv::Rect r = roi & cv::Rect(0, 0, image->cols, image->rows);
  if (r.empty()) return;
  cv::Mat part = (*image)(r);
  cv::Mat colour_img(part.size(), part.type(), colour);
  cv::Mat blended;
  cv::addWeighted(part, 1.0 - alpha, colour_img, alpha, 0.0, blended);
  blended.copyTo(part, mask(r));
}

void PutLabel(cv::Mat* image, const std::string& text, cv::Point at, const cv::Scalar& colour, double scale) {
  int baseline = 0;
  const cv::Size sz = cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &baseline);
  at.x = std::clamp(at.x, 0, std::max(0, image->cols - sz.width));
  at.y = std::clamp(at.y, sz.height + 2, std::max(sz.height + 2, image->rows - 2));
  cv::rectangle(*image, cv::Point(at.x, at.y - sz.height - 2), cv::Point(at.x + sz.width, at.y + baseline),
                cv::Scalar(0, 0, 0), cv::FILLED);
  cv::putText(*image, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv::LINE_AA);
}

int ToPixel(double v) {
  if (!std::isfinite(v)) return 0;
  return static_cast<int>(std::clamp(v, -1e7, 1e7));
}

cv::Mat DrawFrame(const FrameDrawing& d) {
  cv::Mat out = d.frame.clone();
  for (const PersonDrawing& p : d.persons) {
    if (!p.silhouette.empty()) {
      const geometry::CropWindow::Bounds b = p.window.PixelBounds(p.silhouette.cols);
      BlendMask(&out, render::UncropMask(p.silhouette, p.window, out.cols, out.rows), p.colour, 0.45,
                cv::Rect(b.x0, b.y0, b.width(), b.height()));
    }
    const cv::Rect r(ToPixel(p.x), ToPixel(p.y), ToPixel(p.width), ToPixel(p.height));
    cv::rectangle(out, r, p.colour, 1);
    PutLabel(&out, "id " + std::to_string(p.track_id), cv::Point(r.x, r.y - 2), p.colour, 0.4);
    if (!p.explanation.empty()) {
      PutLabel(&out, p.explanation.substr(0, 40), cv::Point(r.x, r.y + r.height + 12), p.colour, 0.33);
    }
  }
  PutLabel(&out, "frame " + std::to_string(d.index) + "  people " + std::to_string(d.people), cv::Point(4, 16),
           cv::Scalar(255, 255, 255), 0.45);
  return out;
}

AnnotationWorker::AnnotationWorker(AnnotatedVideoWriter* writer, bool live, int depth)
    : writer_(writer), live_(live), depth_(static_cast<size_t>(std::max(1, depth))) {
  thread_ = std::thread([this] { Run(); });
}

AnnotationWorker::~AnnotationWorker() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  changed_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void AnnotationWorker::Submit(FrameDrawing d) {
  std::unique_lock<std::mutex> lock(mutex_);
  changed_.wait(lock, [&] { return queue_.size() < depth_ || !status_.ok(); });
  if (!status_.ok()) return;
  queue_.push_back(std::move(d));
  lock.unlock();
  changed_.notify_all();
}

base::Status AnnotationWorker::Finish() {
  std::unique_lock<std::mutex> lock(mutex_);
  changed_.wait(lock, [&] { return (queue_.empty() && !busy_) || !status_.ok(); });
  return status_;
}

base::Status AnnotationWorker::status() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return status_;
}

double AnnotationWorker::busy_ms() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return busy_ms_;
}

base::Status AnnotationWorker::DrawAndWrite(const FrameDrawing& d) {
  const cv::Mat annotated = DrawFrame(d);
  if (writer_ != nullptr) POSEWATCH_RETURN_IF_ERROR(writer_->Write(annotated));
  if (live_) {
    try {
      cv::imshow("posewatch watch", annotated);
      cv::waitKey(1);
    } catch (const cv::Exception& e) {
      POSEWATCH_LOG(kWarning) << "watch --live: cannot show the window: " << e.what();
    }
  }
  return base::Status::Ok();
}

void AnnotationWorker::Run() {
  LowerThisThreadsPriority("drawing");
  while (true) {
    FrameDrawing d;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      changed_.wait(lock, [&] { return stop_ || !queue_.empty(); });
      if (queue_.empty()) return;  // stopped with nothing left to draw
      d = std::move(queue_.front());
      queue_.pop_front();
      busy_ = true;
    }
    changed_.notify_all();
    const auto t0 = std::chrono::steady_clock::now();
    base::Status s = status().ok() ? DrawAndWrite(d) : base::Status::Ok();
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      busy_ = false;
      busy_ms_ += ms;
      if (!s.ok() && status_.ok()) {
        status_ = std::move(s);
        queue_.clear();
      }
    }
    changed_.notify_all();
  }
}

}  // namespace posewatch::video
