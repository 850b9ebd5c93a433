// posewatch/monitors/segmentation.h — 2D person segmentation sources for SegIoU (the paper's MRcnnM, §III-E).
//
// SegIoU compares the predicted silhouette with the people a 2D segmenter finds. Where the masks come from is
// behind one interface, `SegmentationSource`:
//   * precomputed masks on disk (this module): a PNG per image (binary or instance-labelled) or an `.npz`
//     stack — how users who run Mask R-CNN offline plug it in;
//   * a TorchScript model, or the built-in segmenter trained by posewatch (the learn module; they implement
//     this interface and are passed in through MonitorSuite::Options::segmentation).
//
//   POSEWATCH_ASSIGN_OR_RETURN(auto masks, monitors::OpenPrecomputedMasks("out/maskrcnn_png"));
//   suite_options.segmentation = masks;
//
// Contract for model-based sources (implemented in `learn`, registered as the "model" segmentation factory of
// registry.h for `posewatch score --seg-model FILE`):
//   input   RGB float32 [1,3,H,W], values in [0,1] (no mean/std normalisation unless the model file says so),
//           H x W = the PreparedFrame's crop (crop_rgb, 224 x 224: results in MaskSpace::kCrop) or the whole
//           image (Frame::image converted BGR -> RGB: results in MaskSpace::kOriginal);
//   output  either a person probability [1,1,H,W] -> PersonMasksFromProbability(p, 0.5, space), one layer; or
//           instance masks / probabilities [K,H,W] (K >= 0 detected people) -> PersonMasksFromProbability(
//           {p_1..p_K}, 0.5, space), one layer per person (instances may overlap).
//   Exceptions from LibTorch are caught inside Segment and returned as kInternal with the model path.
//
// Result representation (`PersonMasks`): a list of label layers. In each layer, 0 is background and every
// distinct nonzero value is one person. A binary mask per person is a layer with a single nonzero value; an
// instance-labelled PNG is one layer holding all people; overlapping instance masks are several layers.
//
// Thread-safety: a SegmentationSource must be safe to call concurrently from several threads (Segment is
// const). The sources here are immutable after creation and read files per call.
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/monitors/monitor.h"

namespace posewatch::monitors {

/// The pixel grid a segmentation is on.
enum class MaskSpace : uint8_t {
  /// The full original image (Frame::image's size): what a detector such as Mask R-CNN outputs.
  kOriginal,
  /// The crop_size x crop_size person crop of the PreparedFrame (what a crop-based segmenter outputs).
  kCrop,
};
std::string_view ToString(MaskSpace space);
/// Parses "original" / "crop". Errors: kInvalidArgument naming the accepted values.
base::StatusOr<MaskSpace> MaskSpaceFromString(std::string_view name);

/// The people a segmenter found in one image.
struct PersonMasks {
  MaskSpace space = MaskSpace::kOriginal;
  /// Label layers, all of the same size (the image's for kOriginal, crop_size x crop_size for kCrop), each
  /// CV_8UC1, CV_16UC1 or CV_32SC1: 0 = background, each distinct nonzero value = one person. Empty = nobody.
  std::vector<cv::Mat> layers;
};

/// Turns a person-probability map (CV_32FC1, values in [0,1]) into a single-person layer: pixels with
/// probability >= threshold are the person. For segmenters that output one semantic "person" channel.
PersonMasks PersonMasksFromProbability(const cv::Mat& probability, double threshold, MaskSpace space);
/// One layer per person from K per-instance probability maps (each CV_32FC1 in [0,1], same size): pixels
/// >= threshold belong to that person. Empty maps are skipped. For instance-segmentation outputs [K,H,W].
PersonMasks PersonMasksFromProbability(const std::vector<cv::Mat>& instance_probabilities, double threshold,
                                       MaskSpace space);

/// A source of person masks, one call per frame.
class SegmentationSource {
 public:
  virtual ~SegmentationSource() = default;
  /// Short description for logs and reports, e.g. "png:/data/masks" or "torchscript:seg.pt".
  virtual std::string name() const = 0;
  /// The people in `frame`'s image. The frame's source Frame (frame.frame) gives the image, its dataset
  /// index and image name; crop_rgb is the 224 crop. Finding nobody is a result (empty layers), not an error.
  /// Errors: kNotFound (no masks for this image; the message names the file or key), kDataLoss (unreadable
  /// file), kInvalidArgument (masks of the wrong size or type). Must not throw; must be thread-safe.
  virtual base::StatusOr<PersonMasks> Segment(const PreparedFrame& frame) const = 0;
};

/// Masks stored as one PNG per image in a directory.
class PngMaskSource : public SegmentationSource {
 public:
  /// How a frame finds its PNG.
  enum class Naming : uint8_t {
    /// DIR/<image_name with its extension replaced by .png>; if absent, DIR/<file name of image_name>.png.
    /// A frame without an image name falls back to the kIndex name.
    kImageName,
    /// DIR/<dataset index, zero-padded to index_digits>.png (e.g. 000042.png).
    kIndex,
  };
  /// How pixel values are read.
  enum class Kind : uint8_t {
    /// 8- or 16-bit single channel: 0 = background, every distinct nonzero value = one person (a 0/255
    /// binary mask is then one person). Default.
    kInstanceLabels,
    /// Grey or colour, thresholded: a pixel (grey value after conversion) >= binary_threshold is "person", all
    /// such pixels form one person.
    kBinary,
  };
  struct Options {
    /// The directory. Required.
    std::string dir;
    /// Default kImageName, falling back to kIndex-style names only when configured.
    Naming naming = Naming::kImageName;
    /// Digits of zero-padded index names. Default 6. Range [1, 12].
    int index_digits = 6;
    Kind kind = Kind::kInstanceLabels;
    /// Threshold of kBinary, grey levels. Default 128 (half of 255). Range [1, 65535].
    int binary_threshold = 128;
    /// The grid the PNGs are on. Default kOriginal (a detector run on the full image).
    MaskSpace space = MaskSpace::kOriginal;
    base::Status Validate() const;
  };
  /// Errors: the Options' kInvalidArgument, kNotFound when dir does not exist.
  static base::StatusOr<std::shared_ptr<PngMaskSource>> Create(Options options);

  std::string name() const override { return "png:" + options_.dir; }
  base::StatusOr<PersonMasks> Segment(const PreparedFrame& frame) const override;
  /// The PNG path tried first for a frame (for messages and tests).
  std::string PathFor(const Frame& frame) const;

 private:
  explicit PngMaskSource(Options options) : options_(std::move(options)) {}
  Options options_;
};

/// Masks stored as one `.npz` archive, loaded into memory at Open (K x H x W bytes; use PNGs for big sets).
/// Keys:
///   `masks`   (K,H,W) uint8, bool, or integer labels — each slice is one label layer (see PersonMasks)
///   `index`   (K,) int, optional — the dataset sample index each slice belongs to (several slices per sample =
///             several layers, e.g. one binary mask per detected person). Without it (and without `imgname`)
///             slice k belongs to sample k.
///   `imgname` (K,) str, optional — used instead of `index` when `index` is absent: slices are found by
///             Frame::image_name.
/// A sample with no slice has nobody detected (empty PersonMasks), unless the key covers fewer samples than
/// asked for without `index`/`imgname` (then kNotFound).
class NpzMaskSource : public SegmentationSource {
 public:
  struct Options {
    /// The grid of the stored masks. Default kOriginal.
    MaskSpace space = MaskSpace::kOriginal;
  };
  /// Errors: those of io::NpzReader (kNotFound, kDataLoss), kInvalidArgument naming the key for wrong shapes,
  /// dtypes or an `index`/`imgname` of a length other than K.
  static base::StatusOr<std::shared_ptr<NpzMaskSource>> Open(const std::string& path, Options options);
  static base::StatusOr<std::shared_ptr<NpzMaskSource>> Open(const std::string& path) { return Open(path, {}); }

  std::string name() const override { return "npz:" + path_; }
  base::StatusOr<PersonMasks> Segment(const PreparedFrame& frame) const override;
  /// Number of slices K.
  int64_t num_slices() const { return static_cast<int64_t>(slices_.size()); }

 private:
  NpzMaskSource() = default;
  enum class Key : uint8_t { kPosition, kIndex, kImageName };
  std::string path_;
  Options options_;
  Key key_ = Key::kPosition;
  std::vector<cv::Mat> slices_;                                         // K label layers
  std::unordered_map<int64_t, std::vector<int32_t>> by_index_;          // kIndex: sample -> slices
  std::unordered_map<std::string, std::vector<int32_t>> by_name_;       // kImageName: image name -> slices
};

/// Opens precomputed masks: a directory -> PngMaskSource (default options), a `.npz` file -> NpzMaskSource.
/// `space` applies to both. Errors: kNotFound (missing path), those of the sources.
base::StatusOr<std::shared_ptr<const SegmentationSource>> OpenPrecomputedMasks(
    const std::string& path, MaskSpace space = MaskSpace::kOriginal);

}  // namespace posewatch::monitors
