// src/video/frame_source.h (private) — the first half of the watch loop, decode + detect, optionally on a thread
// of its own so that frame t+1 is decoded and its people found while the networks run on frame t.
#pragma once

#include <opencv2/core.hpp>

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/video/person_detector.h"
#include "video/video_output.h"

namespace posewatch::video {

/// One decoded frame with its people and foreground.
struct DetectedFrame {
  base::Status status;    ///< not OK: decoding or detection failed (the rest is empty)
  bool end = false;       ///< no more frames
  int64_t index = 0;
  cv::Mat image;          ///< CV_8UC3
  std::vector<Box> detections;
  cv::Mat foreground;     ///< CV_8UC1
  double decode_ms = 0.0;
  double detect_ms = 0.0;
};

/// Decodes frames [0, end_frame) (end_frame -1 = all), runs the detector on every one (its background model
/// learns from the frames before first_frame too) and hands out frames [first_frame, end_frame) in order.
/// With `threaded`, the work runs on one background thread, at most `depth` frames ahead. Next() is called from
/// one thread. The source and detector are used only by that work, never concurrently.
class DetectedFrames {
 public:
  DetectedFrames(VideoSource* source, PersonDetector* detector, const ForegroundModel::Options& foreground,
                 int64_t first_frame, int64_t end_frame, bool threaded, int depth = 2);
  ~DetectedFrames();
  DetectedFrames(const DetectedFrames&) = delete;
  DetectedFrames& operator=(const DetectedFrames&) = delete;

  /// The next watched frame (end = true after the last; status not OK on a failure, after which it ends).
  DetectedFrame Next();
  /// Frames decoded so far (the watched ones and those before first_frame).
  int64_t decoded() const;

 private:
  DetectedFrame Produce();  // decode + detect the next watched frame (skipping earlier ones)
  void Run();

  VideoSource* source_;
  PersonDetector* detector_;
  ForegroundModel::Options foreground_options_;
  std::unique_ptr<ForegroundModel> own_foreground_;
  int64_t first_frame_, end_frame_;
  int64_t next_index_ = 0;
  bool finished_ = false;
  bool threaded_;
  size_t depth_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<DetectedFrame> queue_;
  bool stop_ = false;
  std::thread worker_;
};

}  // namespace posewatch::video
