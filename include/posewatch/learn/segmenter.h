// posewatch/learn/segmenter.h — the built-in person segmenter (our stand-in for the paper's Mask R-CNN, §III-E) and
// the two torch-based segmentation sources of the SegIoU monitor.
//
// The segmenter is a small U-Net-style encoder-decoder: it takes the 224 RGB person crop that every monitor sees,
// resized to its input size, and returns a person probability per pixel of the crop. It is trained with the same
// LibTorch stack on synthetic splits generated from the *train* background pool, with seeds different from any
// evaluation split (`posewatch train-segmenter`), so — like Mask R-CNN for GraphCMR — it has seen other 2D data than
// the estimator under test.
//
//   POSEWATCH_ASSIGN_OR_RETURN(auto seg, learn::OpenSegmentationModel("out/demo/segmenter.pt"));
//   suite_options.segmentation = seg;                      // monitors::SegIouMonitor uses it
//
// Sources (monitors::SegmentationSource):
//   BuiltinSegmentationSource      a posewatch segmenter file (this header's SegmenterModel)
//   TorchScriptSegmentationSource  any TorchScript module with the contract documented at its Options: e.g. a
//                                  person-segmentation network exported from Python with torch.jit.trace/script
// Both return one kCrop (or kOriginal) person layer thresholded from the probability map.
//
// Thread-safety: models and sources are immutable after creation; Segment / PersonProbability may be called
// concurrently. Training mutates its model only.
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "posewatch/base/progress.h"
#include "posewatch/base/status.h"
#include "posewatch/data/dataset.h"
#include "posewatch/monitors/segmentation.h"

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

struct SegmenterTrainOptions {
  SegmenterArchitecture architecture;
  /// Passes over the training images. Range [1, 1000]. Default 8 (held-out IoU still rises until about 8 epochs
  /// on 2 x 1 200 images; README "ATOM").
  int epochs = 8;
  /// Images per step. Range [2, 1024]. Default 16.
  int batch_size = 16;
  /// Adam's initial learning rate (cosine decay to final_lr_fraction of it). Range (0, 1]. Default 4e-3 (better
  /// held-out IoU than 2e-3 for the same epochs).
  double learning_rate = 4e-3;
  /// Range [0, 1]. Default 0.05.
  double final_lr_fraction = 0.05;
  /// Decoupled weight decay. Range [0, 1). Default 1e-4.
  double weight_decay = 1e-4;
  /// Share of each dataset's sequences (the last ones) held out to measure IoU. Range (0, 0.9]. Default 0.15.
  double heldout_fraction = 0.15;
  /// At most this many training images per dataset, evenly spaced (0 = all). Range >= 0.
  int64_t max_images_per_dataset = 0;
  /// Random horizontal flips of training crops. Default true.
  bool flip = true;
  /// Maximum relative brightness / contrast change of a training crop (uniform in [-j, j]). Range [0, 1].
  /// Default 0.25.
  double colour_jitter = 0.25;
  /// Seed of initialisation, order and jitter. Default 0.
  uint64_t seed = 0;
  /// Threads that decode and crop the images once. 0 = base::NumThreads().
  int cache_threads = 0;
  /// Called after every step and after each evaluation; false or Ctrl-C stops cleanly with kCancelled.
  base::ProgressCallback progress;
  base::Status Validate() const;
  std::string ToJson() const;
};

struct SegmenterEpochRecord {
  int epoch = 0;
  double learning_rate = 0.0;
  double train_loss = 0.0;                 ///< BCE + (1 - soft Dice), mean over steps
  std::map<std::string, double> heldout_iou;  ///< mean per-image IoU on each dataset's held-out images
  double images_per_s = 0.0;
  double seconds = 0.0;
};

struct SegmenterTrainSummary {
  std::vector<SegmenterEpochRecord> epochs;
  std::map<std::string, int64_t> train_images;    ///< per dataset name
  std::map<std::string, int64_t> heldout_images;  ///< per dataset name
  std::map<std::string, double> heldout_iou;      ///< final (last epoch) held-out IoU per dataset name
  double total_seconds = 0.0;
  std::string BriefReport() const;
  std::string FullReport() const;
  std::string ToJson() const;
};

struct SegmenterTrainResult {
  SegmenterModel model;
  SegmenterTrainSummary summary;
};

/// Trains a segmenter on the GT silhouettes of `datasets` (each with images and masks; the dataset's spec().name —
/// or its domain — names its rows in the summary). Each dataset's last heldout_fraction of sequences are held out.
/// Errors: kInvalidArgument (options, no datasets), kFailedPrecondition (a dataset without masks), errors reading
/// images / masks, kCancelled.
base::StatusOr<SegmenterTrainResult> TrainSegmenter(const std::vector<const data::Dataset*>& datasets,
                                                    const SegmenterTrainOptions& options);

/// Mean per-image IoU of the segmenter (threshold 0.5) against the GT silhouettes of `indices` of a dataset, in the
/// crop. Images with an empty GT and an empty prediction count as IoU 1.
base::StatusOr<double> SegmenterIoU(const SegmenterModel& model, const data::Dataset& dataset,
                                    const std::vector<int64_t>& indices);

/// A posewatch segmenter as a SegmentationSource: the frame's 224 RGB crop in, one kCrop person layer out
/// (probability >= threshold).
class BuiltinSegmentationSource : public monitors::SegmentationSource {
 public:
  /// threshold in (0, 1); default 0.5. Errors: kInvalidArgument (null model, threshold out of range).
  static base::StatusOr<std::shared_ptr<BuiltinSegmentationSource>> Create(std::shared_ptr<const SegmenterModel> model,
                                                                          double threshold = 0.5,
                                                                          std::string label = "builtin");
  std::string name() const override { return "segmenter:" + label_; }
  /// Needs frame.crop_rgb (kInvalidArgument naming what is missing otherwise).
  base::StatusOr<monitors::PersonMasks> Segment(const monitors::PreparedFrame& frame) const override;

 private:
  BuiltinSegmentationSource() = default;
  std::shared_ptr<const SegmenterModel> model_;
  double threshold_ = 0.5;
  std::string label_;
};

/// A TorchScript person segmenter as a SegmentationSource.
class TorchScriptSegmentationSource : public monitors::SegmentationSource {
 public:
  enum class OutputKind : uint8_t {
    kLogits,         ///< the module returns logits; sigmoid (1 channel) or softmax (2 channels) is applied
    kProbabilities,  ///< the module returns probabilities in [0, 1]
  };
  /// The module's contract: forward(x) with x a float32 tensor [1, 3, H, W] — RGB, values in [0, 1], then
  /// (normalize) the ImageNet mean (0.485, 0.456, 0.406) subtracted and divided by std (0.229, 0.224, 0.225) —
  /// returns a tensor [1, 1, h, w], [1, h, w] or [h, w] (person channel) or [1, 2, h, w] (background, person), at
  /// any h, w (resized back bilinearly), or a tuple/list whose first element is such a tensor.
  struct Options {
    /// The TorchScript file (torch.jit.save). Required.
    std::string path;
    /// kCrop: the 224 RGB crop goes in and a crop layer comes out. kOriginal: the full image (converted to RGB)
    /// goes in and an original-image layer comes out. Default kCrop.
    monitors::MaskSpace space = monitors::MaskSpace::kCrop;
    /// Side the (square) crop is resized to before the call; 0 = as is. For kOriginal the image is resized so its
    /// longer side is input_size (0 = as is). Range [0, 4096]. Default 0.
    int input_size = 0;
    /// Apply the ImageNet normalisation. Default true (torchvision's convention).
    bool normalize = true;
    OutputKind output = OutputKind::kLogits;
    /// Person threshold on the probability, (0, 1). Default 0.5.
    double threshold = 0.5;
    /// "cpu", "cuda", "cuda:N". Default "cpu".
    std::string device = "cpu";
    base::Status Validate() const;
  };
  /// Loads and checks the module with one dummy call. Errors: kNotFound, kDataLoss (not TorchScript), kInvalidArgument
  /// (options; the dummy call fails or returns an unusable shape — the message says what was returned),
  /// kUnavailable (device).
  static base::StatusOr<std::shared_ptr<TorchScriptSegmentationSource>> Create(Options options);

  ~TorchScriptSegmentationSource() override;
  std::string name() const override { return "torchscript:" + options_.path; }
  base::StatusOr<monitors::PersonMasks> Segment(const monitors::PreparedFrame& frame) const override;
  /// The person probability map for an RGB image (CV_8UC3), CV_32FC1 of the image's size.
  base::StatusOr<cv::Mat> PersonProbability(const cv::Mat& rgb) const;

  struct Impl;

 private:
  TorchScriptSegmentationSource() = default;
  Options options_;
  std::unique_ptr<Impl> impl_;
};

/// Opens a segmentation model file: a posewatch segmenter file becomes a BuiltinSegmentationSource, any other
/// TorchScript file a TorchScriptSegmentationSource with default options. Errors: kNotFound, kDataLoss (neither).
base::StatusOr<std::shared_ptr<const monitors::SegmentationSource>> OpenSegmentationModel(
    const std::string& path, const std::string& device = "cpu");

}  // namespace posewatch::learn
