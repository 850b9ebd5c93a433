#include "posewatch/synth/background.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <algorithm>
#include <cmath>
#include <deque>
#include <mutex>
#include <sstream>

#include "posewatch/base/file.h"
#include "posewatch/base/logging.h"

namespace posewatch::synth {
namespace {

// Scene groups of real colour photographs in opencv-doc's examples/data. Logos, drawings, charts, text pages,
// calibration targets, grey images and photos showing real people (messi5.jpg) are left out: the GT mask marks
// only the synthetic person, so a real person in the background would be a wrong label.
const std::vector<std::vector<std::string>>& TrainGroups() {
  static const std::vector<std::vector<std::string>> groups = {
      {"aero1.jpg", "aero3.jpg"},  {"apple.jpg"},        {"baboon.jpg"},
      {"ela_original.jpg", "ela_modified.jpg"},           {"left.jpg", "right.jpg"},
      {"licenseplate_motion.jpg"}, {"orange.jpg"},       {"squirrel_cls.jpg"},
      {"graf1.png", "graf3.png"},  {"smarties.png"},
  };
  return groups;
}
const std::vector<std::vector<std::string>>& EvalGroups() {
  static const std::vector<std::vector<std::string>> groups = {
      {"building.jpg"}, {"home.jpg"},  {"leuvenA.jpg", "leuvenB.jpg"},         {"stuff.jpg"},
      {"rubberwhale1.png", "rubberwhale2.png"},          {"fruits.jpg"},       {"butterfly.jpg"},
      {"board.jpg"},    {"aloeL.jpg", "aloeR.jpg"},
  };
  return groups;
}

constexpr int kVideoFrames = 795;

cv::Scalar RandomColour(base::Rng& rng, double lo, double hi) {
  return cv::Scalar(rng.Uniform(lo, hi), rng.Uniform(lo, hi), rng.Uniform(lo, hi));
}

// Smooth blotchy noise in [-1, 1]: a coarse random grid upsampled with cubic interpolation.
cv::Mat SmoothNoise(int width, int height, int cells_x, base::Rng& rng) {
  const int cells_y = std::max(2, cells_x * height / std::max(1, width));
  cv::Mat coarse(cells_y + 1, cells_x + 1, CV_32FC1);
  for (int r = 0; r < coarse.rows; ++r)
    for (int c = 0; c < coarse.cols; ++c) coarse.at<float>(r, c) = static_cast<float>(rng.Uniform(-1.0, 1.0));
  cv::Mat fine;
  cv::resize(coarse, fine, cv::Size(width, height), 0, 0, cv::INTER_CUBIC);
  return fine;
}

// Adds `amount` * noise (per pixel, same on all channels) to a BGR image.
void AddLuma(cv::Mat* image, const cv::Mat& noise, double amount) {
  for (int r = 0; r < image->rows; ++r) {
    auto* p = image->ptr<cv::Vec3b>(r);
    const float* n = noise.ptr<float>(r);
    for (int c = 0; c < image->cols; ++c) {
      const double d = amount * n[c];
      for (int k = 0; k < 3; ++k) p[c][k] = cv::saturate_cast<uint8_t>(p[c][k] + d);
    }
  }
}

cv::Mat PlainWall(int width, int height, base::Rng& rng) {
  cv::Mat img(height, width, CV_8UC3);
  const cv::Scalar wall = RandomColour(rng, 90, 235);
  const double top_gain = rng.Uniform(0.85, 1.1), bottom_gain = rng.Uniform(0.8, 1.05);
  const bool has_floor = rng.Bernoulli(0.6);
  const int floor_row = has_floor ? static_cast<int>(height * rng.Uniform(0.62, 0.85)) : height;
  const cv::Scalar floor = RandomColour(rng, 50, 170);
  for (int r = 0; r < height; ++r) {
    const double g = top_gain + (bottom_gain - top_gain) * r / std::max(1, height - 1);
    const cv::Scalar& base = r < floor_row ? wall : floor;
    auto* p = img.ptr<cv::Vec3b>(r);
    const cv::Vec3b v(cv::saturate_cast<uint8_t>(base[0] * g), cv::saturate_cast<uint8_t>(base[1] * g),
                      cv::saturate_cast<uint8_t>(base[2] * g));
    for (int c = 0; c < width; ++c) p[c] = v;
  }
  if (has_floor) cv::line(img, {0, floor_row}, {width, floor_row}, floor * 0.6, 2, cv::LINE_AA);
  AddLuma(&img, SmoothNoise(width, height, 24, rng), rng.Uniform(3.0, 10.0));
  return img;
}

cv::Mat ProceduralRoom(int width, int height, base::Rng& rng) {
  cv::Mat img = PlainWall(width, height, rng);
  const int n = static_cast<int>(rng.UniformInt(3, 9));
  for (int i = 0; i < n; ++i) {
    const int w = static_cast<int>(width * rng.Uniform(0.05, 0.3));
    const int h = static_cast<int>(height * rng.Uniform(0.05, 0.6));
    const int x = static_cast<int>(rng.Uniform(0.0, width - w));
    const int y = static_cast<int>(rng.Uniform(0.0, height - h));
    const cv::Scalar col = RandomColour(rng, 20, 230);
    cv::rectangle(img, cv::Rect(x, y, w, h), col, cv::FILLED, cv::LINE_AA);
    if (rng.Bernoulli(0.5)) {  // shelf / poster detail: horizontal lines or an inner frame
      const int k = static_cast<int>(rng.UniformInt(2, 6));
      for (int j = 1; j < k; ++j) {
        const int yy = y + h * j / k;
        cv::line(img, {x, yy}, {x + w, yy}, col * 0.5, 2, cv::LINE_AA);
      }
    } else {
      cv::rectangle(img, cv::Rect(x + w / 8, y + h / 8, std::max(1, w * 3 / 4), std::max(1, h * 3 / 4)),
                    RandomColour(rng, 20, 230), cv::FILLED, cv::LINE_AA);
    }
  }
  AddLuma(&img, SmoothNoise(width, height, 60, rng), rng.Uniform(2.0, 6.0));
  return img;
}

// A procedural elevated view of a road: sky and buildings at the top, lawns and a road below, and dark moving
// figures. `t` is the frame index; the scene layout comes from `seed` so that frames of one clip agree.
cv::Mat ProceduralStreet(int width, int height, uint64_t seed, int t) {
  base::Rng rng(seed);
  cv::Mat img(height, width, CV_8UC3);
  const int horizon = static_cast<int>(height * rng.Uniform(0.12, 0.3));
  const cv::Scalar sky = cv::Scalar(rng.Uniform(170, 230), rng.Uniform(160, 210), rng.Uniform(140, 190));
  const cv::Scalar lawn = cv::Scalar(rng.Uniform(30, 70), rng.Uniform(110, 160), rng.Uniform(50, 100));
  const cv::Scalar road = cv::Scalar::all(rng.Uniform(100, 150));
  img.setTo(lawn);
  img(cv::Rect(0, 0, width, horizon)).setTo(sky);
  // Buildings along the horizon.
  int x = 0;
  while (x < width) {
    const int w = static_cast<int>(width * rng.Uniform(0.1, 0.35));
    const int h = static_cast<int>(horizon * rng.Uniform(0.5, 1.0)) + 4;
    const cv::Scalar col(rng.Uniform(40, 90), rng.Uniform(60, 110), rng.Uniform(90, 150));
    cv::rectangle(img, cv::Rect(x, horizon - h + 4, w, h), col, cv::FILLED);
    for (int wy = horizon - h + 10; wy < horizon - 4; wy += 12)
      for (int wx = x + 6; wx < x + w - 8; wx += 16) cv::rectangle(img, cv::Rect(wx, wy, 8, 6), col * 0.5, cv::FILLED);
    x += w;
  }
  // A road band crossing diagonally, with kerbs.
  const double y0 = height * rng.Uniform(0.35, 0.6), y1 = height * rng.Uniform(0.3, 0.7);
  const double half = height * rng.Uniform(0.1, 0.18);
  std::vector<cv::Point> poly = {{0, static_cast<int>(y0 - half)}, {width, static_cast<int>(y1 - half * 0.6)},
                                 {width, static_cast<int>(y1 + half * 0.6)}, {0, static_cast<int>(y0 + half)}};
  cv::fillConvexPoly(img, poly, road, cv::LINE_AA);
  cv::line(img, poly[0], poly[1], cv::Scalar::all(200), 2, cv::LINE_AA);
  cv::line(img, poly[3], poly[2], cv::Scalar::all(200), 2, cv::LINE_AA);
  base::Rng tex = rng.Fork(7);
  AddLuma(&img, SmoothNoise(width, height, 80, tex), 8.0);
  // Moving figures.
  const int figures = static_cast<int>(rng.UniformInt(2, 7));
  for (int i = 0; i < figures; ++i) {
    const double fx = rng.Uniform(0.0, width), fy = rng.Uniform(horizon + 20.0, height - 10.0);
    const double vx = rng.Uniform(-6.0, 6.0), vy = rng.Uniform(-2.0, 2.0);
    const double size = 40.0 + 60.0 * (fy - horizon) / std::max(1, height - horizon);
    const cv::Point2d p(fx + vx * t, fy + vy * t);
    const cv::Scalar col = RandomColour(rng, 20, 90);
    cv::ellipse(img, cv::Point(static_cast<int>(p.x), static_cast<int>(p.y - size * 0.45)),
                cv::Size(static_cast<int>(size * 0.13), static_cast<int>(size * 0.35)), 0, 0, 360, col, cv::FILLED,
                cv::LINE_AA);
    cv::circle(img, cv::Point(static_cast<int>(p.x), static_cast<int>(p.y - size * 0.88)),
               static_cast<int>(size * 0.08) + 1, cv::Scalar(80, 100, 140), cv::FILLED, cv::LINE_AA);
  }
  return img;
}

// Video decoding with one shared reader that moves forwards: seeking in vtest.avi decodes from the previous
// keyframe (tens of frames), so consecutive requests for nearby clips (GenerateSplit processes street
// sequences in order of their start frame, from all worker threads) read on instead of seeking again, and every
// frame is decoded once. Recently decoded frames are kept for clips that overlap or arrive slightly out of
// order. Decoding is exact either way (the same frame gives the same pixels, whatever the path).
struct VideoReaderCache {
  std::mutex mutex;
  std::string path;
  cv::VideoCapture capture;
  int next_frame = -1;                         // index the capture reads next; -1 = not open
  std::deque<std::pair<int, cv::Mat>> recent;  // (frame index, frame), increasing
};
constexpr size_t kRecentFrames = 48;
constexpr int kMaxReadAhead = 64;

VideoReaderCache& SharedVideoCache() {
  static VideoReaderCache cache;
  return cache;
}

base::Status DecodeVideoRange(const std::string& path, int lo, int hi, std::vector<cv::Mat>* out) {
  VideoReaderCache& cache = SharedVideoCache();
  std::lock_guard<std::mutex> lock(cache.mutex);
  out->clear();
  try {
    if (cache.path != path) {
      cache.capture.release();
      cache.next_frame = -1;
      cache.recent.clear();
      cache.path = path;
    }
    for (int f = lo; f <= hi; ++f) {
      auto it = std::find_if(cache.recent.begin(), cache.recent.end(), [f](const auto& e) { return e.first == f; });
      if (it != cache.recent.end()) {
        out->push_back(it->second);  // shared, read-only (callers copy before drawing)
        continue;
      }
      if (cache.next_frame < 0 || f < cache.next_frame || f - cache.next_frame > kMaxReadAhead) {
        cache.capture.release();
        if (!cache.capture.open(path) || !cache.capture.isOpened()) {
          cache.next_frame = -1;
          return base::DataLossError(path + ": cannot open the street video");
        }
        if (f > 0) cache.capture.set(cv::CAP_PROP_POS_FRAMES, f);
        cache.next_frame = f;
        cache.recent.clear();
      }
      while (cache.next_frame <= f) {
        cv::Mat frame;
        if (!cache.capture.read(frame) || frame.empty()) {
          const int bad = cache.next_frame;
          cache.next_frame = -1;
          return base::DataLossError(path + ": cannot read frame " + std::to_string(bad) + " (expected " +
                                     std::to_string(kVideoFrames) + " frames)");
        }
        cache.recent.emplace_back(cache.next_frame++, frame);
        if (cache.recent.size() > kRecentFrames) cache.recent.pop_front();
      }
      out->push_back(cache.recent.back().second);
    }
  } catch (const cv::Exception& e) {
    cache.next_frame = -1;
    return base::DataLossError(path + ": OpenCV error while decoding: " + e.what());
  }
  return base::Status::Ok();
}

}  // namespace

std::string_view ToString(BackgroundPool pool) { return pool == BackgroundPool::kTrain ? "train" : "eval"; }

base::StatusOr<BackgroundPool> BackgroundPoolFromString(std::string_view name) {
  if (name == "train") return BackgroundPool::kTrain;
  if (name == "eval") return BackgroundPool::kEval;
  return base::InvalidArgumentError("unknown background pool '" + std::string(name) + "'; expected train or eval");
}

std::vector<std::vector<std::string>> StudioPhotoGroups(BackgroundPool pool) {
  return pool == BackgroundPool::kTrain ? TrainGroups() : EvalGroups();
}

FrameRange StreetFramePool(BackgroundPool pool) {
  return pool == BackgroundPool::kTrain ? FrameRange{0, 380} : FrameRange{415, kVideoFrames};
}

base::Status BackgroundOptions::Validate() const {
  if (!(plain_wall_probability >= 0.0 && plain_wall_probability <= 1.0)) {
    return base::InvalidArgumentError("BackgroundOptions.plain_wall_probability: expected a value in [0,1], found " +
                                      std::to_string(plain_wall_probability));
  }
  if (!(min_crop_fraction > 0.0 && min_crop_fraction <= max_crop_fraction && max_crop_fraction <= 1.0)) {
    return base::InvalidArgumentError(
        "BackgroundOptions.min_crop_fraction/max_crop_fraction: expected 0 < min <= max <= 1, found " +
        std::to_string(min_crop_fraction) + " / " + std::to_string(max_crop_fraction));
  }
  return base::Status::Ok();
}

std::string BackgroundLibrary::InstallHint() {
  return "the real background photographs and the street video come from Debian's opencv-doc package: "
         "sudo apt-get install opencv-doc (files in " +
         std::string(kOpenCvDocDataDir) + ")";
}

base::StatusOr<BackgroundLibrary> BackgroundLibrary::Create(const BackgroundOptions& options, BackgroundPool pool) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  BackgroundLibrary lib;
  lib.options_ = options;
  lib.pool_ = pool;
  auto photos = std::make_shared<std::vector<cv::Mat>>();
  if (!options.force_procedural) {
    int missing = 0;
    std::string first_missing;
    for (const auto& group : StudioPhotoGroups(pool)) {
      for (const std::string& name : group) {
        const std::string path = options.data_dir + "/" + name;
        if (!base::PathExists(path)) {
          if (missing++ == 0) first_missing = path;
          continue;
        }
        cv::Mat img;
        try {
          img = cv::imread(path, cv::IMREAD_COLOR);
        } catch (const cv::Exception& e) {
          return base::DataLossError(path + ": cannot decode background photo: " + e.what());
        }
        if (img.empty()) return base::DataLossError(path + ": cannot decode background photo");
        photos->push_back(img);
      }
    }
    if (!photos->empty()) {
      lib.studio_source_ = BackgroundSource::kReal;
      if (missing > 0) {
        POSEWATCH_LOG(kWarning) << missing << " background photos missing (first: " << first_missing
                                << "); using the " << photos->size() << " present";
      }
    }
    const std::string video = options.data_dir + "/" + kStreetVideoName;
    if (base::PathExists(video)) {
      cv::VideoCapture cap;
      bool opened = false;
      try {
        opened = cap.open(video) && cap.isOpened();
      } catch (const cv::Exception&) {
        opened = false;
      }
      if (opened) {
        lib.street_source_ = BackgroundSource::kReal;
        lib.video_path_ = video;
      } else {
        POSEWATCH_LOG(kWarning) << video << ": cannot open the street video (OpenCV built without FFmpeg?)";
      }
    }
    const bool all_real = lib.studio_source_ == BackgroundSource::kReal && lib.street_source_ == BackgroundSource::kReal;
    if (!all_real) {
      if (!options.allow_procedural_fallback) {
        return base::UnavailableError(options.data_dir + ": real backgrounds not found (" +
                                      (lib.studio_source_ == BackgroundSource::kReal ? "video" : "photos") +
                                      " missing); " + InstallHint());
      }
      POSEWATCH_LOG(kWarning) << "real backgrounds not found in " << options.data_dir
                              << "; using procedural backgrounds for the missing ones. " << InstallHint();
    }
  }
  lib.photos_ = photos;
  return lib;
}

std::string BackgroundLibrary::Describe() const {
  std::ostringstream os;
  os << "studio: ";
  if (studio_source_ == BackgroundSource::kReal) {
    os << photos_->size() << " opencv-doc photos (" << ToString(pool_) << " pool) + plain walls";
  } else {
    os << "procedural rooms";
  }
  os << "; street: ";
  if (street_source_ == BackgroundSource::kReal) {
    const FrameRange r = StreetFramePool(pool_);
    os << kStreetVideoName << " frames " << r.begin << "-" << (r.end - 1) << " (" << ToString(pool_) << " pool)";
  } else {
    os << "procedural roads";
  }
  return os.str();
}

cv::Mat BackgroundLibrary::StudioBackground(int width, int height, base::Rng& rng) const {
  if (studio_source_ != BackgroundSource::kReal) {
    return rng.Bernoulli(options_.plain_wall_probability) ? PlainWall(width, height, rng)
                                                          : ProceduralRoom(width, height, rng);
  }
  if (rng.Bernoulli(options_.plain_wall_probability)) return PlainWall(width, height, rng);
  const cv::Mat& photo = (*photos_)[rng.UniformInt(photos_->size())];
  const double aspect = static_cast<double>(width) / height;
  const double cw_max = std::min<double>(photo.cols, photo.rows * aspect);
  const double frac = rng.Uniform(options_.min_crop_fraction, options_.max_crop_fraction);
  const int cw = std::max(8, static_cast<int>(cw_max * frac));
  const int ch = std::max(8, std::min(photo.rows, static_cast<int>(cw / aspect)));
  const int x0 = static_cast<int>(rng.UniformInt(0, std::max(0, photo.cols - cw)));
  const int y0 = static_cast<int>(rng.UniformInt(0, std::max(0, photo.rows - ch)));
  cv::Mat out;
  const cv::Mat crop = photo(cv::Rect(x0, y0, std::min(cw, photo.cols - x0), std::min(ch, photo.rows - y0)));
  cv::resize(crop, out, cv::Size(width, height), 0, 0, crop.cols > width ? cv::INTER_AREA : cv::INTER_LINEAR);
  if (rng.Bernoulli(0.5)) cv::flip(out, out, 1);
  // Mild exposure / white-balance jitter, as between different cameras.
  const double gain = rng.Uniform(0.8, 1.15);
  const cv::Scalar wb(gain * rng.Uniform(0.93, 1.07), gain * rng.Uniform(0.95, 1.05), gain * rng.Uniform(0.93, 1.07));
  cv::multiply(out, wb, out);
  return out;
}

int BackgroundLibrary::SampleStreetStart(int num_frames, base::Rng& rng) const {
  const FrameRange r = StreetFramePool(pool_);
  const int last = std::max(r.begin, r.end - std::max(1, num_frames));
  return static_cast<int>(rng.UniformInt(r.begin, last));
}

base::StatusOr<std::vector<cv::Mat>> BackgroundLibrary::StreetFrames(int start, int count, int width, int height,
                                                                    base::Rng& rng) const {
  std::vector<cv::Mat> frames;
  frames.reserve(static_cast<size_t>(std::max(0, count)));
  const FrameRange r = StreetFramePool(pool_);
  // Frame index of clip position k: forwards, then reflected at the pool's end (and start).
  auto index = [&](int k) {
    const int period = 2 * std::max(1, r.size() - 1);
    int p = (start - r.begin + k) % period;
    if (p >= r.size()) p = period - p;
    return r.begin + p;
  };
  if (street_source_ != BackgroundSource::kReal) {
    const uint64_t seed = rng.NextU64();
    for (int k = 0; k < count; ++k) frames.push_back(ProceduralStreet(width, height, seed, index(k) - start));
    return frames;
  }
  int lo = start, hi = start;
  for (int k = 0; k < count; ++k) {
    lo = std::min(lo, index(k));
    hi = std::max(hi, index(k));
  }
  std::vector<cv::Mat> decoded;
  POSEWATCH_RETURN_IF_ERROR(DecodeVideoRange(video_path_, lo, hi, &decoded));
  for (cv::Mat& f : decoded) {
    if (f.cols != width || f.rows != height) {
      cv::Mat resized;
      cv::resize(f, resized, cv::Size(width, height), 0, 0, f.cols > width ? cv::INTER_AREA : cv::INTER_LINEAR);
      f = resized;
    }
  }
  for (int k = 0; k < count; ++k) frames.push_back(decoded[static_cast<size_t>(index(k) - lo)]);  // shared, read-only
  return frames;
}

}  // namespace posewatch::synth
