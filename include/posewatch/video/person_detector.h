// posewatch/video/person_detector.h — finding the people in each video frame, with what OpenCV provides and no
// downloaded weights: background subtraction for a static camera, OpenCV's HOG people detector, or boxes that a
// real detector wrote to a MOT-challenge file.
//
//   POSEWATCH_ASSIGN_OR_RETURN(auto det, video::BackgroundSubtractionDetector::Create({}));
//   while (capture.read(frame)) {
//     POSEWATCH_ASSIGN_OR_RETURN(std::vector<video::Box> people, det->Detect(frame, frame_index));
//     cv::Mat fg = det->foreground();        // the frame's cleaned foreground (255 = moving), for SegIoU
//   }
//
//   // A real detector's boxes, MOT-challenge det.txt / gt.txt (frame,id,left,top,width,height,conf,...):
//   POSEWATCH_ASSIGN_OR_RETURN(auto det, video::MotBoxesDetector::Open("det.txt", {}));
//
// Contract of every PersonDetector: Detect is called once per frame, frames in increasing index order (a
// background model learns from them); it returns the people's boxes in that frame's pixels (video/box.h), in no
// particular order, after non-maximum suppression. Finding nobody is a result (an empty list), not an error.
// Errors: kInvalidArgument for an empty or non-BGR frame; OpenCV exceptions are caught and returned as kInternal.
//
// Thread-safety: detectors are stateful (background model, file cursor); one detector per stream, one thread.
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/video/box.h"

namespace posewatch::video {

/// A background model of a static camera: OpenCV's MOG2 (Zivkovic 2004) on the frame, shadows removed,
/// morphological opening (specks) then closing (holes, a person's limbs joined to the torso).
class ForegroundModel {
 public:
  struct Options {
    /// MOG2 history, frames. Default 300 (12 s at 25 fps: a person standing still longer fades into the background).
    int history = 300;
    /// MOG2 squared Mahalanobis threshold. Default 25 (above OpenCV's 16: fewer false pixels from compression
    /// noise on a real video). Valid > 0.
    double var_threshold = 25.0;
    /// Mark shadows (grey 127 in MOG2's output) and drop them. Default true: a shadow is not the person.
    bool remove_shadows = true;
    /// Model the background at this fraction of the frame's size (speed); masks come back at full size.
    /// Default 0.5 (768x576 -> 384x288, a person stays > 30 px tall). Valid (0, 1].
    double downscale = 0.5;
    /// Side of the elliptical opening kernel, px at the model's size; 0 = no opening. Default 3. Valid [0, 31].
    int open_px = 3;
    /// Side of the elliptical closing kernel, px at the model's size; 0 = no closing. Default 7. Valid [0, 63].
    int close_px = 7;
    /// MOG2 learning rate; negative = automatic (1 / min(frames seen, history)). Default -1.
    double learning_rate = -1.0;
    base::Status Validate() const;
  };
  /// Errors: kInvalidArgument naming the field.
  static base::StatusOr<std::unique_ptr<ForegroundModel>> Create(Options options);
  ~ForegroundModel();

  /// Updates the model with `frame` (CV_8UC3) and returns its foreground, CV_8UC1 of the frame's size,
  /// 255 = foreground, 0 = background. Errors: kInvalidArgument (empty / wrong type), kInternal (OpenCV).
  base::StatusOr<cv::Mat> Apply(const cv::Mat& frame);
  /// Frames seen so far.
  int64_t frames_seen() const { return frames_seen_; }
  const Options& options() const { return options_; }

 private:
  struct Impl;
  explicit ForegroundModel(Options options);
  Options options_;
  std::unique_ptr<Impl> impl_;
  int64_t frames_seen_ = 0;
};

class PersonDetector {
 public:
  virtual ~PersonDetector() = default;
  /// "bgsub", "bgsub+hog", "hog", "boxes:det.txt".
  virtual std::string name() const = 0;
  /// The people in frame `frame_index` (0-based index in the video). See the file comment.
  virtual base::StatusOr<std::vector<Box>> Detect(const cv::Mat& frame_bgr, int64_t frame_index) = 0;
  /// The last Detect's foreground mask (CV_8UC1, 255 = foreground) when the detector models the background;
  /// empty otherwise.
  virtual cv::Mat foreground() const { return {}; }
  /// A warning about input the detector holds for frames past the end of the video (a box file naming frame 900
  /// of a 600-frame video: those boxes are never used), given the number of frames the video turned out to have;
  /// "" when there is none.
  virtual std::string InputBeyondVideo(int64_t video_frames) const { return ""; }
};

/// OpenCV's HOG + linear SVM people detector (Dalal & Triggs 2005; cv::HOGDescriptor::getDefaultPeopleDetector,
/// 64x128 window), with the options shared by the HOG-only detector and the blob splitter.
struct HogOptions {
  /// SVM score threshold (detectMultiScale's hitThreshold). Default 0.3: OpenCV's 0 gives many false people on
  /// a textured street. Valid finite.
  double hit_threshold = 0.3;
  /// Pyramid scale step. Default 1.05 (OpenCV's). Valid (1, 2].
  double scale_step = 1.05;
  /// Window stride, px. Default 8 (one HOG cell). Valid [1, 64].
  int stride_px = 8;
  /// The image is enlarged by this factor before detection so that people shorter than the 128 px window are
  /// found. Default 1.6 (vtest's people are ~80-110 px tall). Valid [1, 4].
  double upscale = 1.6;
  /// NMS IoU. Default 0.45. Valid [0, 1].
  double nms_iou = 0.45;
  base::Status Validate() const;
};

/// HOG on the whole frame: for moving cameras (no background model). Slow (~0.3 s per 768x576 frame, 1 core).
class HogPeopleDetector : public PersonDetector {
 public:
  static base::StatusOr<std::unique_ptr<HogPeopleDetector>> Create(HogOptions options);
  ~HogPeopleDetector() override;
  std::string name() const override { return "hog"; }
  base::StatusOr<std::vector<Box>> Detect(const cv::Mat& frame_bgr, int64_t frame_index) override;
  /// HOG detections inside `roi` of `frame_bgr` (frame pixels), before NMS across ROIs. Used by the splitter.
  base::StatusOr<std::vector<Box>> DetectInRegion(const cv::Mat& frame_bgr, const cv::Rect& roi) const;

 private:
  struct Impl;
  HogPeopleDetector(HogOptions options, std::unique_ptr<Impl> impl);
  HogOptions options_;
  std::unique_ptr<Impl> impl_;
};

/// Static camera: the foreground's connected components are people; HOG confirms or splits blobs that look
/// like several people side by side (wider than `split_aspect` times their height).
class BackgroundSubtractionDetector : public PersonDetector {
 public:
  struct Options {
    ForegroundModel::Options foreground;
    /// A component smaller than this (px², at full frame size) is noise. Default 250. Valid >= 1.
    double min_area_px = 250.0;
    /// A component shorter than this (px) is not a person. Default 30. Valid >= 1.
    double min_height_px = 30.0;
    /// A component whose height/width is below this is not one upright person (a car, a merged pair or an
    /// opened door): it goes to the HOG splitter, or is dropped without HOG. Default 0.9. Valid (0, 10].
    double min_aspect = 0.9;
    /// Frames to learn the background before reporting anyone (a fresh model calls everything foreground).
    /// Default 10. Valid >= 0.
    int warmup_frames = 10;
    /// Run HOG inside blobs that fail min_aspect (splits side-by-side people); false = drop such blobs.
    /// Default true.
    bool hog_split = true;
    HogOptions hog;
    base::Status Validate() const;
  };
  static base::StatusOr<std::unique_ptr<BackgroundSubtractionDetector>> Create(Options options);
  ~BackgroundSubtractionDetector() override;
  std::string name() const override { return options_.hog_split ? "bgsub+hog" : "bgsub"; }
  base::StatusOr<std::vector<Box>> Detect(const cv::Mat& frame_bgr, int64_t frame_index) override;
  cv::Mat foreground() const override { return foreground_; }

 private:
  BackgroundSubtractionDetector(Options options, std::unique_ptr<ForegroundModel> model,
                                std::unique_ptr<HogPeopleDetector> hog);
  Options options_;
  std::unique_ptr<ForegroundModel> model_;
  std::unique_ptr<HogPeopleDetector> hog_;
  cv::Mat foreground_;
};

/// Boxes from a MOT-challenge CSV (MOT16/17/20 det.txt or gt.txt): one line per box,
///   frame, id, bb_left, bb_top, bb_width, bb_height, conf[, x, y, z]
/// frame 1-based (frame 1 = video frame index 0), id ignored (-1 in detection files), conf the score; lines
/// with conf < min_score are skipped (gt.txt's conf 0 marks boxes to ignore). Blank lines and '#' comments are
/// allowed.
class MotBoxesDetector : public PersonDetector {
 public:
  /// The largest box file read: 1 GiB (MOT17's largest det.txt is a few MB).
  static constexpr size_t kMaxMotFileBytes = size_t{1} << 30;
  /// The largest frame number accepted (1-based): far beyond any video, and exact as a double and an int64.
  static constexpr double kMaxMotFrame = 1e9;
  /// The largest |left|, |top|, width and height accepted, px: boxes may reach outside the image, but a value
  /// beyond this is no pixel coordinate (and would overflow the integer casts of drawing and cropping).
  static constexpr double kMaxMotCoordinatePx = 1e6;
  struct Options {
    /// Boxes with a score below this are dropped. Default 0 (keep all, including gt.txt's "considered" rows
    /// of conf 1; its ignored rows have conf 0 and are dropped only with min_score > 0).
    double min_score = 0.0;
    /// NMS IoU applied per frame; >= 1 = none. Default 1 (the file's boxes are taken as they are).
    double nms_iou = 1.0;
    base::Status Validate() const;
  };
  /// Reads the whole file (at most kMaxMotFileBytes). Errors: kNotFound (missing file), kOutOfRange (a bigger
  /// file), kDataLoss naming the file, line and field for a malformed line (fewer than 7 fields, a non-number, a
  /// NUL byte, frame outside [1, kMaxMotFrame], a coordinate outside ±kMaxMotCoordinatePx, width or height <= 0);
  /// the offending field is quoted in bounded size.
  static base::StatusOr<std::unique_ptr<MotBoxesDetector>> Open(const std::string& path, Options options);
  std::string name() const override { return "boxes:" + path_; }
  /// The file's boxes for frame_index + 1 (the frame is not looked at, except that it must not be empty).
  base::StatusOr<std::vector<Box>> Detect(const cv::Mat& frame_bgr, int64_t frame_index) override;
  std::string InputBeyondVideo(int64_t video_frames) const override;
  /// Number of boxes read.
  int64_t num_boxes() const { return num_boxes_; }

 private:
  MotBoxesDetector() = default;
  std::string path_;
  Options options_;
  std::map<int64_t, std::vector<Box>> by_frame_;  // 1-based frame -> boxes
  int64_t num_boxes_ = 0;
};

}  // namespace posewatch::video
