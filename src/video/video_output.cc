#include "video/video_output.h"

#include <cmath>
#include <sys/stat.h>

namespace {

// The size of `path` in bytes, -1 when it cannot be read.
int64_t FileSize(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0 ? static_cast<int64_t>(st.st_size) : -1;
}

// Frames written between two checks that the file grew: OpenCV's AVI writers buffer at most a few tens of KiB,
// and even a tiny MJPG frame is a few hundred bytes, so 256 frames always reach the disk.
constexpr int64_t kFramesPerGrowthCheck = 256;

}  // namespace

namespace posewatch::video {

base::StatusOr<VideoSource> VideoSource::Open(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return base::NotFoundError("video " + path + ": no such file");
  if (S_ISDIR(st.st_mode)) return base::InvalidArgumentError("video " + path + ": is a directory, expected a video file");
  VideoSource s;
  s.path_ = path;
  try {
    s.capture_ = std::make_shared<cv::VideoCapture>(path, cv::CAP_ANY);
    if (!s.capture_->isOpened()) {
      return base::DataLossError("video " + path + ": OpenCV cannot open it (not a video, or a codec this OpenCV lacks)");
    }
    if (!s.capture_->read(s.first_) || s.first_.empty()) {
      return base::DataLossError("video " + path + ": cannot decode its first frame");
    }
    const double fps = s.capture_->get(cv::CAP_PROP_FPS);
    s.fps_ = std::isfinite(fps) && fps > 0.0 && fps < 1000.0 ? fps : 25.0;
    const double n = s.capture_->get(cv::CAP_PROP_FRAME_COUNT);
    s.frame_count_ = std::isfinite(n) && n > 0 ? static_cast<int64_t>(n) : 0;
  } catch (const cv::Exception& e) {
    return base::DataLossError("video " + path + ": OpenCV: " + e.what());
  }
  if (s.first_.type() != CV_8UC3) {
    return base::DataLossError("video " + path + ": expected 8-bit BGR frames, found type " + std::to_string(s.first_.type()));
  }
  s.width_ = s.first_.cols;
  s.height_ = s.first_.rows;
  s.first_pending_ = true;
  return s;
}

base::StatusOr<bool> VideoSource::Read(cv::Mat* frame) {
  if (first_pending_) {
    first_pending_ = false;
    *frame = first_;
    first_.release();
    return true;
  }
  try {
    if (!capture_->read(*frame) || frame->empty()) return false;
  } catch (const cv::Exception& e) {
    return base::DataLossError("video " + path_ + ": OpenCV: " + e.what());
  }
  if (frame->type() != CV_8UC3 || frame->cols != width_ || frame->rows != height_) {
    return base::DataLossError("video " + path_ + ": a frame of another size or type than the first");
  }
  return true;
}

base::StatusOr<std::unique_ptr<AnnotatedVideoWriter>> AnnotatedVideoWriter::Open(const std::string& path, double fps,
                                                                                  cv::Size size) {
  POSEWATCH_ASSIGN_OR_RETURN(base::AtomicFile file, base::AtomicFile::Create(path));
  std::unique_ptr<AnnotatedVideoWriter> w(new AnnotatedVideoWriter(std::move(file)));
  try {
    w->writer_.open(w->file_.temp_path(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), fps, size, true);
  } catch (const cv::Exception& e) {
    return base::InternalError("annotated video " + path + ": OpenCV: " + e.what());
  }
  if (!w->writer_.isOpened()) return base::InternalError("annotated video " + path + ": OpenCV cannot open an MJPG writer");
  return w;
}

base::Status AnnotatedVideoWriter::Write(const cv::Mat& frame) {
  try {
    writer_.write(frame);
  } catch (const cv::Exception& e) {
    return base::InternalError("annotated video " + file_.target_path() + ": OpenCV: " + e.what());
  }
  ++frames_;
  if (frames_ - frames_at_check_ >= kFramesPerGrowthCheck) {
    const int64_t size = FileSize(file_.temp_path());
    if (size_at_check_ >= 0 && size <= size_at_check_) {
      writer_.release();
      return base::ResourceExhaustedError(
          "annotated video " + file_.target_path() + ": the file stopped growing at " + std::to_string(size) +
          " bytes after " + std::to_string(frames_) + " frames (the disk is full or a file-size limit was reached)");
    }
    size_at_check_ = size;
    frames_at_check_ = frames_;
  }
  return base::Status::Ok();
}

base::Status AnnotatedVideoWriter::Truncated(int64_t frames_found) const {
  return base::ResourceExhaustedError("annotated video " + file_.target_path() + ": the written file holds " +
                                      std::to_string(frames_found) + " of the " + std::to_string(frames_) +
                                      " frames written (the disk is full or a file-size limit was reached); "
                                      "nothing was kept");
}

base::Status AnnotatedVideoWriter::Commit() {
  try {
    writer_.release();
    // Read back: every frame must decode. A truncated file opens (its header was written first) and ends early.
    cv::VideoCapture check(file_.temp_path(), cv::CAP_ANY);
    if (!check.isOpened()) return Truncated(0);
    int64_t found = 0;
    while (found < frames_ && check.grab()) ++found;
    if (found < frames_) return Truncated(found);
  } catch (const cv::Exception& e) {
    return base::DataLossError("annotated video " + file_.target_path() + ": reading it back: OpenCV: " + e.what());
  }
  return file_.Commit();
}

}  // namespace posewatch::video
