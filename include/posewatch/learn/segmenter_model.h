// posewatch/learn/segmenter_model.h — the built-in person segmenter (our stand-in for the paper's Mask R-CNN,
// §III-E): its architecture, its file, and inference.
//
// The segmenter is a small U-Net-style encoder-decoder: it takes the 224 RGB person crop that every monitor sees,
// resized to its input size, and returns a person probability per pixel of the crop. It is trained with the same
// LibTorch stack on synthetic splits generated from the *train* background pool, with seeds different from any
// evaluation split (`posewatch train-segmenter`, learn/segmenter_training.h), so — like Mask R-CNN for GraphCMR —
// it has seen other 2D data than the estimator under test. As a SegIoU source: learn/segmentation_sources.h.
//
//   POSEWATCH_ASSIGN_OR_RETURN(learn::SegmenterModel seg, learn::SegmenterModel::Load("out/demo/segmenter.pt"));
//   POSEWATCH_ASSIGN_OR_RETURN(std::vector<cv::Mat> prob, seg.PersonProbability({crop_rgb}));
//
// Thread-safety: a model is immutable after creation (training aside); PersonProbability may be called
// concurrently.
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/learn/precision.h"

namespace posewatch::learn {

struct SegmenterArchitecture {
  /// Side of the square network input, px (the 224 crop is resized to it; the output is resized back). A multiple
  /// of 16 in [32, 512]. Default 96: a pedestrian crop's silhouette at 96 px keeps limbs 3-6 px wide, and a
  /// training step costs a quarter of one at 192 px (the demo trains it in about two minutes on 2 cores).
  int input_size = 96;
  /// Channels of the first level; each of the three downsampling levels doubles it. A multiple of 4 in [4, 128].
  /// Default 16.
  int base_width = 16;
  base::Status Validate() const;
  friend bool operator==(const SegmenterArchitecture& a, const SegmenterArchitecture& b) {
    return a.input_size == b.input_size && a.base_width == b.base_width;
  }
};

/// What a segmenter file carries besides its weights.
struct SegmenterInfo {
  SegmenterArchitecture architecture;
  /// Held-out IoU per dataset/domain name measured at the end of training ("studio" -> 0.91, ...).
  std::map<std::string, double> heldout_iou;
  std::string training_options_json;  ///< "" when unknown
  std::string training_summary_json;  ///< "" when unknown
  std::string ToJson() const;
  /// Errors: kDataLoss naming the key.
  static base::StatusOr<SegmenterInfo> FromJson(const std::string& json_text);
};

class SegmenterModel {
 public:
  /// A freshly initialised network (same seed, same weights). Errors: kInvalidArgument from Validate().
  static base::StatusOr<SegmenterModel> Create(const SegmenterArchitecture& architecture, uint64_t seed);
  /// Errors: kNotFound, kDataLoss (not a posewatch segmenter or corrupt; the message names the file),
  /// kUnavailable / kInvalidArgument (device, as learn::CheckDevice).
  static base::StatusOr<SegmenterModel> Load(const std::string& path, const std::string& device = "cpu");
  /// Atomic write. Errors: kNotFound (directory), kInternal.
  base::Status Save(const std::string& path) const;

  SegmenterModel(SegmenterModel&&) noexcept;
  SegmenterModel& operator=(SegmenterModel&&) noexcept;
  ~SegmenterModel();

  const SegmenterInfo& info() const;
  SegmenterInfo& mutable_info();
  int64_t NumParameters() const;
  /// The arithmetic of PersonProbability and of training's forward (learn/precision.h): kBf16 and kAuto are bf16
  /// (activations channels-last) where the CPU has it, else kFp32. Default kFp32. Not thread-safe against
  /// concurrent PersonProbability calls. precision() is the resolved one.
  void set_precision(Precision precision);
  Precision precision() const;

  /// Person probability for RGB crops (each square CV_8UC3, RGB order, any side >= 8), as CV_32FC1 maps of the
  /// crops' sizes, values in [0, 1]. Errors: kInvalidArgument naming the batch index (wrong type or shape),
  /// kInternal (LibTorch).
  base::StatusOr<std::vector<cv::Mat>> PersonProbability(const std::vector<cv::Mat>& crops_rgb) const;

  struct Impl;

 private:
  explicit SegmenterModel(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
  friend struct SegmenterAccess;
};

}  // namespace posewatch::learn
