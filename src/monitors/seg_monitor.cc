#include "posewatch/monitors/seg_monitor.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "monitors/monitor_util.h"

namespace posewatch::monitors {
namespace {

/// Largest label value handled (dense per-label counters).
constexpr int64_t kMaxLabel = int64_t{1} << 20;

struct LabelCounts {
  std::vector<int64_t> crop;    // pixels of the label in the crop (crop pixels)
  std::vector<int64_t> inter;   // of which covered by the silhouette
  std::vector<int64_t> full;    // pixels of the label in the whole layer (layer pixels)
  std::vector<int64_t> window;  // pixels of the label inside the crop window (layer pixels)
  void Resize(size_t n) {
    crop.assign(n, 0);
    inter.assign(n, 0);
    full.assign(n, 0);
    window.assign(n, 0);
  }
};

inline int64_t LabelAt(const cv::Mat& layer, int r, int c) {
  switch (layer.depth()) {
    case CV_8U:
      return layer.ptr<uint8_t>(r)[c];
    case CV_16U:
      return layer.ptr<uint16_t>(r)[c];
    default:
      return layer.ptr<int32_t>(r)[c];
  }
}

}  // namespace

double DiceCoefficient(const cv::Mat& a, const cv::Mat& b) {
  if (a.type() != CV_8UC1 || b.type() != CV_8UC1 || a.size() != b.size()) {
    throw std::invalid_argument("DiceCoefficient: expected two CV_8UC1 masks of the same size");
  }
  int64_t na = 0, nb = 0, both = 0;
  for (int r = 0; r < a.rows; ++r) {
    const uint8_t* pa = a.ptr<uint8_t>(r);
    const uint8_t* pb = b.ptr<uint8_t>(r);
    for (int c = 0; c < a.cols; ++c) {
      const bool ia = pa[c] != 0, ib = pb[c] != 0;
      na += ia;
      nb += ib;
      both += ia && ib;
    }
  }
  if (na + nb == 0) return kNaN;
  return 2.0 * static_cast<double>(both) / static_cast<double>(na + nb);
}

double DiceToIoU(double dice) { return std::isnan(dice) ? kNaN : dice / (2.0 - dice); }

namespace {

// The steps of BestPersonDice, in the order it runs them.

// Where each crop pixel comes from in the original image (nearest neighbour), when that is known.
struct CropSampling {
  bool know_image = false;  ///< the image size is known: pixels outside the image are not compared
  cv::Size image_size;
  std::vector<int> col_src, row_src;  ///< the image column (row) of each crop column (row)
  geometry::CropWindow::Bounds bounds;
  double outside_scale = 0.0;  ///< crop pixels per image pixel

  bool InImage(int r, int c) const {
    if (!know_image) return true;
    const int y = row_src[static_cast<size_t>(r)], x = col_src[static_cast<size_t>(c)];
    return y >= 0 && y < image_size.height && x >= 0 && x < image_size.width;
  }
};

base::StatusOr<CropSampling> SampleCrop(const geometry::CropWindow& window, int crop, bool original,
                                        cv::Size image_size) {
  CropSampling s;
  s.know_image = image_size.area() > 0;
  s.image_size = image_size;
  if (original || s.know_image) {
    if (!window.IsValid()) return base::InvalidArgumentError("BestPersonDice: the crop window is not valid");
    s.bounds = window.PixelBounds(crop);
    if (s.bounds.width() <= 0 || s.bounds.height() <= 0) {
      return base::InvalidArgumentError("BestPersonDice: the crop window has no pixels");
    }
    s.col_src.resize(static_cast<size_t>(crop));
    s.row_src.resize(static_cast<size_t>(crop));
    for (int i = 0; i < crop; ++i) {
      s.col_src[static_cast<size_t>(i)] =
          s.bounds.x0 + static_cast<int>(std::floor((i + 0.5) * s.bounds.width() / static_cast<double>(crop)));
      s.row_src[static_cast<size_t>(i)] =
          s.bounds.y0 + static_cast<int>(std::floor((i + 0.5) * s.bounds.height() / static_cast<double>(crop)));
    }
    s.outside_scale =
        (static_cast<double>(crop) / s.bounds.width()) * (static_cast<double>(crop) / s.bounds.height());
  }
  return s;
}

// The silhouette's area over the comparable pixels.
int64_t SilhouetteArea(const cv::Mat& silhouette, const CropSampling& sampling) {
  const int crop = silhouette.cols;
  int64_t sil_area = 0;
  for (int r = 0; r < crop; ++r) {
    const uint8_t* sil = silhouette.ptr<uint8_t>(r);
    for (int c = 0; c < crop; ++c) sil_area += sil[c] != 0 && sampling.InImage(r, c);
  }
  return sil_area;
}

// A layer's type, size and labels; *max_label is its largest label.
base::Status CheckLayer(const cv::Mat& layer, size_t li, cv::Size size, bool original, const cv::Mat& silhouette,
                        double* max_label) {
  const int crop = silhouette.cols;
  const std::string where = "BestPersonDice: layer " + std::to_string(li);
  if (layer.channels() != 1 || (layer.depth() != CV_8U && layer.depth() != CV_16U && layer.depth() != CV_32S)) {
    return base::InvalidArgumentError(where + ": expected CV_8UC1, CV_16UC1 or CV_32SC1, found type " +
                                      std::to_string(layer.type()));
  }
  if (layer.size() != size) {
    return base::InvalidArgumentError(where + ": size differs from layer 0");
  }
  if (!original && layer.size() != silhouette.size()) {
    return base::InvalidArgumentError(where + ": crop-space layer is " + std::to_string(layer.cols) + "x" +
                                      std::to_string(layer.rows) + ", expected " + std::to_string(crop) + "x" +
                                      std::to_string(crop));
  }
  double min_label = 0.0;
  cv::minMaxLoc(layer, &min_label, max_label);
  if (min_label < 0) return base::InvalidArgumentError(where + ": negative label");
  if (*max_label >= static_cast<double>(kMaxLabel)) {
    return base::InvalidArgumentError(where + ": labels must be < 2^20, found " + std::to_string(*max_label));
  }
  return base::Status::Ok();
}

// In-crop counts and intersections, over the comparable pixels.
void CountInCrop(const cv::Mat& layer, const cv::Mat& silhouette, const CropSampling& sampling, bool original,
                 LabelCounts* counts) {
  const int crop = silhouette.cols;
  for (int r = 0; r < crop; ++r) {
    const uint8_t* sil = silhouette.ptr<uint8_t>(r);
    for (int c = 0; c < crop; ++c) {
      if (!sampling.InImage(r, c)) continue;
      const int64_t label = original ? LabelAt(layer, sampling.row_src[static_cast<size_t>(r)],
                                               sampling.col_src[static_cast<size_t>(c)])
                                     : LabelAt(layer, r, c);
      if (label == 0) continue;
      ++counts->crop[static_cast<size_t>(label)];
      if (sil[c] != 0) ++counts->inter[static_cast<size_t>(label)];
    }
  }
}

// Whole-layer and in-window counts (original space), for the pixels outside the crop window. Typed per label
// depth: it reads every pixel of the image for every person, so it is the costly step of SegIoU on large frames.
template <typename Label>
void CountWholeLayerOf(const cv::Mat& layer, const geometry::CropWindow::Bounds& bounds, LabelCounts* counts) {
  int64_t* full = counts->full.data();
  int64_t* window = counts->window.data();
  // Most of a foreground layer is background (0): skip it eight bytes at a time.
  constexpr int kPerWord = static_cast<int>(sizeof(uint64_t) / sizeof(Label));
  for (int r = 0; r < layer.rows; ++r) {
    const Label* row = layer.ptr<Label>(r);
    int c = 0;
    for (; c + kPerWord <= layer.cols; c += kPerWord) {
      uint64_t word;
      std::memcpy(&word, row + c, sizeof(word));
      if (word == 0) continue;
      for (int k = c; k < c + kPerWord; ++k) {
        if (row[k] != 0) ++full[row[k]];
      }
    }
    for (; c < layer.cols; ++c) {
      if (row[c] != 0) ++full[row[c]];
    }
  }
  const int wx0 = std::max(bounds.x0, 0), wx1 = std::min(bounds.x1, layer.cols);
  const int wy0 = std::max(bounds.y0, 0), wy1 = std::min(bounds.y1, layer.rows);
  for (int r = wy0; r < wy1; ++r) {
    const Label* row = layer.ptr<Label>(r);
    for (int c = wx0; c < wx1; ++c) {
      if (row[c] != 0) ++window[row[c]];
    }
  }
}

void CountWholeLayer(const cv::Mat& layer, const geometry::CropWindow::Bounds& bounds, LabelCounts* counts) {
  switch (layer.depth()) {
    case CV_8U: return CountWholeLayerOf<uint8_t>(layer, bounds, counts);
    case CV_16U: return CountWholeLayerOf<uint16_t>(layer, bounds, counts);
    default: return CountWholeLayerOf<int32_t>(layer, bounds, counts);  // CheckLayer allows only these three
  }
}

// The best Dice of the layer's people, at least `best`.
double BestDiceOfLayer(const LabelCounts& counts, int64_t sil_area, bool outside, double outside_scale, double best) {
  for (size_t label = 1; label < counts.crop.size(); ++label) {
    double area = static_cast<double>(counts.crop[label]);
    if (outside) area += static_cast<double>(counts.full[label] - counts.window[label]) * outside_scale;
    const double denom = static_cast<double>(sil_area) + area;
    if (area <= 0.0 || denom <= 0.0) continue;  // label absent (or entirely outside without counting it)
    best = std::max(best, 2.0 * static_cast<double>(counts.inter[label]) / denom);
  }
  return best;
}

}  // namespace

base::StatusOr<double> BestPersonDice(const cv::Mat& silhouette, const PersonMasks& masks,
                                      const geometry::CropWindow& window, bool count_outside, cv::Size image_size) {
  if (silhouette.type() != CV_8UC1 || silhouette.empty() || silhouette.rows != silhouette.cols) {
    return base::InvalidArgumentError("BestPersonDice: expected a square CV_8UC1 silhouette, found " +
                                      std::to_string(silhouette.cols) + "x" + std::to_string(silhouette.rows) +
                                      " type " + std::to_string(silhouette.type()));
  }
  const int crop = silhouette.cols;
  double best = 0.0;
  if (masks.layers.empty()) return best;
  const cv::Size size = masks.layers.front().size();
  const bool original = masks.space == MaskSpace::kOriginal;
  if (original && image_size.area() == 0) image_size = size;
  if (original && size != image_size) {
    return base::InvalidArgumentError("BestPersonDice: masks are " + std::to_string(size.width) + "x" +
                                      std::to_string(size.height) + ", the image is " +
                                      std::to_string(image_size.width) + "x" + std::to_string(image_size.height));
  }
  POSEWATCH_ASSIGN_OR_RETURN(const CropSampling sampling, SampleCrop(window, crop, original, image_size));
  const int64_t sil_area = SilhouetteArea(silhouette, sampling);
  const bool outside = original && count_outside;
  LabelCounts counts;
  for (size_t li = 0; li < masks.layers.size(); ++li) {
    const cv::Mat& layer = masks.layers[li];
    double max_label = 0.0;
    POSEWATCH_RETURN_IF_ERROR(CheckLayer(layer, li, size, original, silhouette, &max_label));
    if (max_label == 0) continue;  // nobody in this layer
    counts.Resize(static_cast<size_t>(max_label) + 1);
    CountInCrop(layer, silhouette, sampling, original, &counts);
    if (outside) CountWholeLayer(layer, sampling.bounds, &counts);
    best = BestDiceOfLayer(counts, sil_area, outside, sampling.outside_scale, best);
  }
  return best;
}

base::Status SegIouMonitor::Options::Validate() const {
  if (name.empty()) return base::InvalidArgumentError("SegIouMonitor::Options.name: expected a non-empty name");
  return base::Status::Ok();
}

SegIouMonitor::SegIouMonitor(std::shared_ptr<const SegmentationSource> source, Options options)
    : source_(std::move(source)), options_(std::move(options)) {
  if (source_ == nullptr) throw std::invalid_argument("SegIouMonitor: segmentation source is null");
  const base::Status s = options_.Validate();
  if (!s.ok()) throw std::invalid_argument(s.ToString());
}

base::StatusOr<SegIouMonitor> SegIouMonitor::Create(std::shared_ptr<const SegmentationSource> source,
                                                    Options options) {
  if (source == nullptr) return base::InvalidArgumentError("SegIouMonitor: segmentation source is null");
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  return SegIouMonitor(std::move(source), std::move(options));
}

MonitorOutput SegIouMonitor::Evaluate(const PreparedFrame& frame, StreamState*) const noexcept {
  return internal::Fenced(options_.name, [&]() -> MonitorOutput {
    const std::string missing = internal::MissingInputs(frame, false, true, false, true);
    if (!missing.empty()) return internal::InvalidOutput(options_.name, missing);
    base::StatusOr<PersonMasks> masks = source_->Segment(frame);
    if (!masks.ok()) {
      return internal::InvalidOutput(options_.name, "segmentation " + source_->name() + ": " + masks.status().ToString());
    }
    if (masks->space == MaskSpace::kOriginal && !frame.frame->image.empty()) {
      for (const cv::Mat& layer : masks->layers) {
        if (layer.size() != frame.frame->image.size()) {
          return internal::InvalidOutput(
              options_.name, "segmentation " + source_->name() + ": mask is " + std::to_string(layer.cols) + "x" +
                                 std::to_string(layer.rows) + ", image is " + std::to_string(frame.frame->image.cols) +
                                 "x" + std::to_string(frame.frame->image.rows));
        }
      }
    }
    base::StatusOr<double> dice = BestPersonDice(frame.silhouette, *masks, frame.frame->crop,
                                                 options_.count_mask_outside_crop, frame.frame->image.size());
    if (!dice.ok()) return internal::InvalidOutput(options_.name, dice.status().ToString());
    MonitorOutput out;
    out.valid = true;
    out.score = *dice;
    out.badness = 1.0 - *dice;
    out.predicted.mask_iou = DiceToIoU(*dice);
    return out;
  });
}

}  // namespace posewatch::monitors
