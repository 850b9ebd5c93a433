#include "video/frame_source.h"

#include <chrono>

#include "video/thread_priority.h"

namespace posewatch::video {

namespace {
using Clock = std::chrono::steady_clock;
double MsSince(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }
}  // namespace

DetectedFrames::DetectedFrames(VideoSource* source, PersonDetector* detector,
                               const ForegroundModel::Options& foreground, int64_t first_frame, int64_t end_frame,
                               bool threaded, int depth)
    : source_(source),
      detector_(detector),
      foreground_options_(foreground),
      first_frame_(first_frame),
      end_frame_(end_frame),
      threaded_(threaded),
      depth_(static_cast<size_t>(std::max(1, depth))) {
  if (threaded_) worker_ = std::thread([this] { Run(); });
}

DetectedFrames::~DetectedFrames() {
  if (worker_.joinable()) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    changed_.notify_all();
    worker_.join();
  }
}

int64_t DetectedFrames::decoded() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return next_index_;
}

DetectedFrame DetectedFrames::Produce() {
  DetectedFrame out;
  while (true) {
    if (finished_ || (end_frame_ >= 0 && next_index_ >= end_frame_)) {
      finished_ = true;
      out.end = true;
      return out;
    }
    const Clock::time_point t0 = Clock::now();
    base::StatusOr<bool> got = source_->Read(&out.image);
    if (!got.ok() || !*got) {
      finished_ = true;
      out.status = got.ok() ? base::Status::Ok() : got.status();
      out.end = true;
      out.image.release();
      return out;
    }
    out.decode_ms = MsSince(t0);
    out.index = next_index_;
    const Clock::time_point t1 = Clock::now();
    base::StatusOr<std::vector<Box>> dets = detector_->Detect(out.image, out.index);
    if (!dets.ok()) {
      finished_ = true;
      out.status = dets.status();
      out.end = true;
      return out;
    }
    out.detections = std::move(*dets);
    out.foreground = detector_->foreground();
    if (out.foreground.empty()) {
      if (!own_foreground_) {
        base::StatusOr<std::unique_ptr<ForegroundModel>> m = ForegroundModel::Create(foreground_options_);
        if (!m.ok()) {
          finished_ = true;
          out.status = m.status();
          out.end = true;
          return out;
        }
        own_foreground_ = std::move(*m);
      }
      base::StatusOr<cv::Mat> fg = own_foreground_->Apply(out.image);
      if (!fg.ok()) {
        finished_ = true;
        out.status = fg.status();
        out.end = true;
        return out;
      }
      out.foreground = std::move(*fg);
    }
    out.detect_ms = MsSince(t1);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      ++next_index_;
    }
    if (out.index >= first_frame_) return out;
    out = DetectedFrame();
  }
}

void DetectedFrames::Run() {
  LowerThisThreadsPriority("detection");
  while (true) {
    {
      std::unique_lock<std::mutex> lock(mutex_);
      changed_.wait(lock, [&] { return stop_ || queue_.size() < depth_; });
      if (stop_) return;
    }
    DetectedFrame f = Produce();
    const bool end = f.end;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      queue_.push_back(std::move(f));
    }
    changed_.notify_all();
    if (end) return;
  }
}

DetectedFrame DetectedFrames::Next() {
  if (!threaded_) return Produce();
  std::unique_lock<std::mutex> lock(mutex_);
  changed_.wait(lock, [&] { return !queue_.empty(); });
  DetectedFrame f = std::move(queue_.front());
  queue_.pop_front();
  if (f.end) {  // later calls see the end again
    DetectedFrame again;
    again.status = f.status;
    again.end = true;
    queue_.push_front(std::move(again));
  }
  lock.unlock();
  changed_.notify_all();
  return f;
}

}  // namespace posewatch::video
