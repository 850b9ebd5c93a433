// src/video/video_output.h (private) — reading a video file and writing the annotated one, OpenCV's videoio
// behind Status.
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include <memory>
#include <string>

#include "posewatch/base/file.h"
#include "posewatch/base/status.h"

namespace posewatch::video {

class VideoSource {
 public:
  /// Errors: kNotFound (no such file), kInvalidArgument (a directory), kDataLoss (OpenCV cannot open it or
  /// decode its first frame), each naming the file.
  static base::StatusOr<VideoSource> Open(const std::string& path);
  /// The next frame (the first one was decoded by Open and is returned first). false at the end.
  /// Errors: kDataLoss for a decoded frame that is not 8-bit BGR.
  base::StatusOr<bool> Read(cv::Mat* frame);
  int width() const { return width_; }
  int height() const { return height_; }
  /// Frames per second from the container; 25 when it does not say.
  double fps() const { return fps_; }
  /// Frame count from the container; 0 when unknown.
  int64_t frame_count() const { return frame_count_; }

 private:
  std::string path_;
  std::shared_ptr<cv::VideoCapture> capture_;
  cv::Mat first_;
  bool first_pending_ = false;
  int width_ = 0, height_ = 0;
  double fps_ = 25.0;
  int64_t frame_count_ = 0;
};

/// MJPG AVI through an AtomicFile: the target appears only on Commit, and only once the file was read back whole.
/// OpenCV's writer reports no write error (a full disk or a file-size limit leaves a truncated file and a writer
/// that still says it is open), so the file is checked from outside: it must grow while frames are written, and
/// at Commit it is reopened and must hold every frame written.
class AnnotatedVideoWriter {
 public:
  /// Errors: base::AtomicFile::Create's, kInternal (OpenCV cannot open a writer).
  static base::StatusOr<std::unique_ptr<AnnotatedVideoWriter>> Open(const std::string& path, double fps,
                                                                    cv::Size size);
  /// Errors: kInternal (OpenCV threw), kResourceExhausted (the file stopped growing: the disk is full or a
  /// file-size limit was reached).
  base::Status Write(const cv::Mat& frame);
  /// Closes the writer, reads the file back and renames it onto the target. Errors: kResourceExhausted naming the
  /// file and the frames found against the frames written; AtomicFile::Commit's. On error the temporary file is
  /// removed and nothing is left at the target.
  base::Status Commit();
  int64_t frames_written() const { return frames_; }

 private:
  explicit AnnotatedVideoWriter(base::AtomicFile file) : file_(std::move(file)) {}
  base::Status Truncated(int64_t frames_found) const;
  base::AtomicFile file_;
  cv::VideoWriter writer_;
  int64_t frames_ = 0;
  int64_t size_at_check_ = -1;     // the temporary's size at the last growth check
  int64_t frames_at_check_ = 0;    // frames written at that check
};

}  // namespace posewatch::video
