#include "posewatch/video/person_detector.h"

#include <opencv2/imgproc.hpp>
#include <opencv2/objdetect.hpp>
#include <opencv2/video/background_segm.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "posewatch/base/file.h"
#include "posewatch/base/quote.h"

namespace posewatch::video {

namespace {

base::Status CheckFrame(const cv::Mat& frame, const char* who) {
  if (frame.empty() || frame.type() != CV_8UC3) {
    return base::InvalidArgumentError(std::string(who) + ": expected a non-empty 8-bit BGR frame (CV_8UC3), found " +
                                      (frame.empty() ? std::string("an empty image")
                                                     : "type " + std::to_string(frame.type())));
  }
  return base::Status::Ok();
}

cv::Mat Ellipse(int side) { return cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(side, side)); }

}  // namespace

// --- ForegroundModel ---------------------------------------------------------------------------------------------

base::Status ForegroundModel::Options::Validate() const {
  if (history < 1) return base::InvalidArgumentError("ForegroundModel::Options::history: expected >= 1, found " + std::to_string(history));
  if (!(var_threshold > 0.0) || !std::isfinite(var_threshold)) {
    return base::InvalidArgumentError("ForegroundModel::Options::var_threshold: expected finite > 0, found " +
                                      std::to_string(var_threshold));
  }
  if (!(downscale > 0.0 && downscale <= 1.0)) {
    return base::InvalidArgumentError("ForegroundModel::Options::downscale: expected (0, 1], found " + std::to_string(downscale));
  }
  if (open_px < 0 || open_px > 31) return base::InvalidArgumentError("ForegroundModel::Options::open_px: expected [0, 31], found " + std::to_string(open_px));
  if (close_px < 0 || close_px > 63) return base::InvalidArgumentError("ForegroundModel::Options::close_px: expected [0, 63], found " + std::to_string(close_px));
  if (!std::isfinite(learning_rate) || learning_rate > 1.0) {
    return base::InvalidArgumentError("ForegroundModel::Options::learning_rate: expected negative (automatic) or [0, 1], found " +
                                      std::to_string(learning_rate));
  }
  return base::Status::Ok();
}

struct ForegroundModel::Impl {
  cv::Ptr<cv::BackgroundSubtractorMOG2> mog;
  cv::Mat small, raw, open_kernel, close_kernel;
};

ForegroundModel::ForegroundModel(Options options) : options_(std::move(options)), impl_(std::make_unique<Impl>()) {}
ForegroundModel::~ForegroundModel() = default;

base::StatusOr<std::unique_ptr<ForegroundModel>> ForegroundModel::Create(Options options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  std::unique_ptr<ForegroundModel> m(new ForegroundModel(options));
  try {
    m->impl_->mog = cv::createBackgroundSubtractorMOG2(options.history, options.var_threshold, options.remove_shadows);
  } catch (const cv::Exception& e) {
    return base::InternalError(std::string("ForegroundModel: OpenCV MOG2: ") + e.what());
  }
  if (options.open_px > 0) m->impl_->open_kernel = Ellipse(options.open_px);
  if (options.close_px > 0) m->impl_->close_kernel = Ellipse(options.close_px);
  return m;
}

base::StatusOr<cv::Mat> ForegroundModel::Apply(const cv::Mat& frame) {
  POSEWATCH_RETURN_IF_ERROR(CheckFrame(frame, "ForegroundModel::Apply"));
  try {
    const cv::Mat* in = &frame;
    if (options_.downscale < 1.0) {
      cv::resize(frame, impl_->small, cv::Size(), options_.downscale, options_.downscale, cv::INTER_AREA);
      in = &impl_->small;
    }
    impl_->mog->apply(*in, impl_->raw, options_.learning_rate);
    ++frames_seen_;
    // MOG2 marks shadows 127, foreground 255.
    cv::threshold(impl_->raw, impl_->raw, 200, 255, cv::THRESH_BINARY);
    if (!impl_->open_kernel.empty()) cv::morphologyEx(impl_->raw, impl_->raw, cv::MORPH_OPEN, impl_->open_kernel);
    if (!impl_->close_kernel.empty()) cv::morphologyEx(impl_->raw, impl_->raw, cv::MORPH_CLOSE, impl_->close_kernel);
    cv::Mat out;
    if (options_.downscale < 1.0) {
      cv::resize(impl_->raw, out, frame.size(), 0, 0, cv::INTER_NEAREST);
    } else {
      out = impl_->raw.clone();
    }
    return out;
  } catch (const cv::Exception& e) {
    return base::InternalError(std::string("ForegroundModel::Apply: OpenCV: ") + e.what());
  }
}

// --- HOG -----------------------------------------------------------------------------------------------------------

base::Status HogOptions::Validate() const {
  if (!std::isfinite(hit_threshold)) return base::InvalidArgumentError("HogOptions::hit_threshold: expected finite");
  if (!(scale_step > 1.0 && scale_step <= 2.0)) {
    return base::InvalidArgumentError("HogOptions::scale_step: expected (1, 2], found " + std::to_string(scale_step));
  }
  if (stride_px < 1 || stride_px > 64) return base::InvalidArgumentError("HogOptions::stride_px: expected [1, 64], found " + std::to_string(stride_px));
  if (!(upscale >= 1.0 && upscale <= 4.0)) {
    return base::InvalidArgumentError("HogOptions::upscale: expected [1, 4], found " + std::to_string(upscale));
  }
  if (!(nms_iou >= 0.0 && nms_iou <= 1.0)) {
    return base::InvalidArgumentError("HogOptions::nms_iou: expected [0, 1], found " + std::to_string(nms_iou));
  }
  return base::Status::Ok();
}

struct HogPeopleDetector::Impl {
  cv::HOGDescriptor hog;
};

HogPeopleDetector::HogPeopleDetector(HogOptions options, std::unique_ptr<Impl> impl)
    : options_(options), impl_(std::move(impl)) {}
HogPeopleDetector::~HogPeopleDetector() = default;

base::StatusOr<std::unique_ptr<HogPeopleDetector>> HogPeopleDetector::Create(HogOptions options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  auto impl = std::make_unique<Impl>();
  try {
    impl->hog.setSVMDetector(cv::HOGDescriptor::getDefaultPeopleDetector());
  } catch (const cv::Exception& e) {
    return base::InternalError(std::string("HogPeopleDetector: OpenCV: ") + e.what());
  }
  return std::unique_ptr<HogPeopleDetector>(new HogPeopleDetector(options, std::move(impl)));
}

base::StatusOr<std::vector<Box>> HogPeopleDetector::DetectInRegion(const cv::Mat& frame_bgr, const cv::Rect& roi) const {
  POSEWATCH_RETURN_IF_ERROR(CheckFrame(frame_bgr, "HogPeopleDetector"));
  const cv::Rect r = roi & cv::Rect(0, 0, frame_bgr.cols, frame_bgr.rows);
  std::vector<Box> out;
  const double k = options_.upscale;
  // The window is 64 x 128 px: a region smaller than that after upscaling cannot hold a detection.
  if (r.width * k < 64 || r.height * k < 128) return out;
  try {
    cv::Mat patch;
    cv::resize(frame_bgr(r), patch, cv::Size(), k, k, cv::INTER_LINEAR);
    std::vector<cv::Rect> found;
    std::vector<double> weights;
    impl_->hog.detectMultiScale(patch, found, weights, options_.hit_threshold,
                                cv::Size(options_.stride_px, options_.stride_px), cv::Size(0, 0), options_.scale_step,
                                2.0, false);
    for (size_t i = 0; i < found.size(); ++i) {
      // OpenCV's people window has ~1/8 margin on each side around the person: shrink to the body.
      const double w = found[i].width / k, h = found[i].height / k;
      Box b;
      b.x = r.x + found[i].x / k + 0.15 * w;
      b.y = r.y + found[i].y / k + 0.06 * h;
      b.width = 0.7 * w;
      b.height = 0.88 * h;
      b.score = i < weights.size() ? weights[i] : 1.0;
      out.push_back(b);
    }
  } catch (const cv::Exception& e) {
    return base::InternalError(std::string("HogPeopleDetector: OpenCV: ") + e.what());
  }
  return out;
}

base::StatusOr<std::vector<Box>> HogPeopleDetector::Detect(const cv::Mat& frame_bgr, int64_t) {
  POSEWATCH_ASSIGN_OR_RETURN(std::vector<Box> boxes,
                             DetectInRegion(frame_bgr, cv::Rect(0, 0, frame_bgr.cols, frame_bgr.rows)));
  return NonMaxSuppression(std::move(boxes), options_.nms_iou);
}

// --- Background subtraction ----------------------------------------------------------------------------------------

base::Status BackgroundSubtractionDetector::Options::Validate() const {
  POSEWATCH_RETURN_IF_ERROR(foreground.Validate());
  POSEWATCH_RETURN_IF_ERROR(hog.Validate());
  if (!(min_area_px >= 1.0)) return base::InvalidArgumentError("BackgroundSubtractionDetector::Options::min_area_px: expected >= 1, found " + std::to_string(min_area_px));
  if (!(min_height_px >= 1.0)) return base::InvalidArgumentError("BackgroundSubtractionDetector::Options::min_height_px: expected >= 1, found " + std::to_string(min_height_px));
  if (!(min_aspect > 0.0 && min_aspect <= 10.0)) {
    return base::InvalidArgumentError("BackgroundSubtractionDetector::Options::min_aspect: expected (0, 10], found " + std::to_string(min_aspect));
  }
  if (warmup_frames < 0) return base::InvalidArgumentError("BackgroundSubtractionDetector::Options::warmup_frames: expected >= 0, found " + std::to_string(warmup_frames));
  return base::Status::Ok();
}

BackgroundSubtractionDetector::BackgroundSubtractionDetector(Options options, std::unique_ptr<ForegroundModel> model,
                                                             std::unique_ptr<HogPeopleDetector> hog)
    : options_(std::move(options)), model_(std::move(model)), hog_(std::move(hog)) {}
BackgroundSubtractionDetector::~BackgroundSubtractionDetector() = default;

base::StatusOr<std::unique_ptr<BackgroundSubtractionDetector>> BackgroundSubtractionDetector::Create(Options options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  POSEWATCH_ASSIGN_OR_RETURN(std::unique_ptr<ForegroundModel> model, ForegroundModel::Create(options.foreground));
  std::unique_ptr<HogPeopleDetector> hog;
  if (options.hog_split) {
    POSEWATCH_ASSIGN_OR_RETURN(hog, HogPeopleDetector::Create(options.hog));
  }
  return std::unique_ptr<BackgroundSubtractionDetector>(
      new BackgroundSubtractionDetector(std::move(options), std::move(model), std::move(hog)));
}

base::StatusOr<std::vector<Box>> BackgroundSubtractionDetector::Detect(const cv::Mat& frame_bgr, int64_t) {
  POSEWATCH_ASSIGN_OR_RETURN(foreground_, model_->Apply(frame_bgr));
  std::vector<Box> out;
  if (model_->frames_seen() <= options_.warmup_frames) return out;
  try {
    cv::Mat labels, stats, centroids;
    const int n = cv::connectedComponentsWithStats(foreground_, labels, stats, centroids, 8, CV_32S);
    std::vector<Box> candidates;
    for (int i = 1; i < n; ++i) {
      const double area = stats.at<int>(i, cv::CC_STAT_AREA);
      Box b;
      b.x = stats.at<int>(i, cv::CC_STAT_LEFT);
      b.y = stats.at<int>(i, cv::CC_STAT_TOP);
      b.width = stats.at<int>(i, cv::CC_STAT_WIDTH);
      b.height = stats.at<int>(i, cv::CC_STAT_HEIGHT);
      // Score: how much of its box the blob fills (a person fills ~40-60 %), so NMS prefers solid blobs.
      b.score = area / std::max(1.0, b.area());
      if (area < options_.min_area_px || b.height < options_.min_height_px) continue;
      if (b.height >= options_.min_aspect * b.width) {
        candidates.push_back(b);
        continue;
      }
      if (!hog_) continue;
      // A wide blob: side-by-side people, or a person with a large shadow/bag. Let HOG split it.
      const int pad = static_cast<int>(0.25 * b.height);
      const cv::Rect roi(static_cast<int>(b.x) - pad, static_cast<int>(b.y) - pad, static_cast<int>(b.width) + 2 * pad,
                         static_cast<int>(b.height) + 2 * pad);
      POSEWATCH_ASSIGN_OR_RETURN(std::vector<Box> people, hog_->DetectInRegion(frame_bgr, roi));
      people = NonMaxSuppression(std::move(people), options_.hog.nms_iou);
      for (Box& p : people) {
        // Keep HOG boxes mostly on the blob (not on background texture beside it).
        if (BoxCoverage(p, b) >= 0.5) candidates.push_back(p);
      }
    }
    out = NonMaxSuppression(std::move(candidates), 0.5);
  } catch (const cv::Exception& e) {
    return base::InternalError(std::string("BackgroundSubtractionDetector: OpenCV: ") + e.what());
  }
  return out;
}

// --- MOT boxes -----------------------------------------------------------------------------------------------------

base::Status MotBoxesDetector::Options::Validate() const {
  if (!std::isfinite(min_score)) return base::InvalidArgumentError("MotBoxesDetector::Options::min_score: expected finite");
  if (!(nms_iou >= 0.0)) return base::InvalidArgumentError("MotBoxesDetector::Options::nms_iou: expected >= 0, found " + std::to_string(nms_iou));
  return base::Status::Ok();
}

base::StatusOr<std::unique_ptr<MotBoxesDetector>> MotBoxesDetector::Open(const std::string& path, Options options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  POSEWATCH_ASSIGN_OR_RETURN(std::string text, base::ReadFileToString(path, kMaxMotFileBytes));
  std::unique_ptr<MotBoxesDetector> d(new MotBoxesDetector());
  d->path_ = path;
  d->options_ = options;
  std::istringstream in(text);
  std::string line;
  int64_t line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const size_t first = line.find_first_not_of(" \t");
    if (first == std::string::npos || line[first] == '#') continue;
    std::vector<double> v;
    std::stringstream fields(line);
    std::string f;
    int field_no = 0;
    while (std::getline(fields, f, ',')) {
      ++field_no;
      char* end = nullptr;
      const double x = std::strtod(f.c_str(), &end);
      while (end && (*end == ' ' || *end == '\t')) ++end;
      // The whole field must be the number: strtod stops at a NUL byte, which must not hide what follows it.
      if (end == f.c_str() || end != f.c_str() + f.size() || !std::isfinite(x)) {
        return base::DataLossError(path + ":" + std::to_string(line_no) + ": field " + std::to_string(field_no) +
                                   ": expected a number, found " + base::QuoteForMessage(f));
      }
      v.push_back(x);
    }
    if (v.size() < 7) {
      return base::DataLossError(path + ":" + std::to_string(line_no) +
                                 ": expected at least 7 fields (frame,id,left,top,width,height,conf), found " +
                                 std::to_string(v.size()));
    }
    if (v[0] < 1.0 || v[0] > kMaxMotFrame || v[0] != std::floor(v[0])) {
      return base::DataLossError(path + ":" + std::to_string(line_no) + ": frame: expected an integer in [1, 1e9], found " +
                                 base::QuoteForMessage(std::to_string(v[0]), 40));
    }
    for (int k = 2; k <= 5; ++k) {
      if (std::abs(v[static_cast<size_t>(k)]) > kMaxMotCoordinatePx) {
        static const char* const kNames[] = {"", "", "left", "top", "width", "height"};
        return base::DataLossError(path + ":" + std::to_string(line_no) + ": " + kNames[k] +
                                   ": expected a value in [-1e6, 1e6] px, found " +
                                   base::QuoteForMessage(std::to_string(v[static_cast<size_t>(k)]), 40));
      }
    }
    if (!(v[4] > 0.0) || !(v[5] > 0.0)) {
      return base::DataLossError(path + ":" + std::to_string(line_no) + ": width/height: expected > 0, found " +
                                 std::to_string(v[4]) + " x " + std::to_string(v[5]));
    }
    if (v[6] < options.min_score) continue;
    d->by_frame_[static_cast<int64_t>(v[0])].push_back(Box{v[2], v[3], v[4], v[5], v[6]});
    ++d->num_boxes_;
  }
  return d;
}

std::string MotBoxesDetector::InputBeyondVideo(int64_t video_frames) const {
  // Keys are 1-based frames: frame f + 1 is video frame f.
  auto it = by_frame_.upper_bound(video_frames);
  if (it == by_frame_.end()) return "";
  int64_t boxes = 0;
  for (auto j = it; j != by_frame_.end(); ++j) boxes += static_cast<int64_t>(j->second.size());
  return "box file " + path_ + ": " + std::to_string(boxes) + " box(es) name frames " + std::to_string(it->first) +
         " to " + std::to_string(by_frame_.rbegin()->first) + " (1-based), beyond the video's " +
         std::to_string(video_frames) + " frames: they were not used (a box file of another video?)";
}

base::StatusOr<std::vector<Box>> MotBoxesDetector::Detect(const cv::Mat& frame_bgr, int64_t frame_index) {
  if (frame_bgr.empty()) return base::InvalidArgumentError("MotBoxesDetector: empty frame " + std::to_string(frame_index));
  auto it = by_frame_.find(frame_index + 1);
  if (it == by_frame_.end()) return std::vector<Box>{};
  if (options_.nms_iou >= 1.0) return it->second;
  return NonMaxSuppression(it->second, options_.nms_iou);
}

}  // namespace posewatch::video
