// posewatch/learn/segmentation_sources.h — the two torch-based segmentation sources of the SegIoU monitor.
//
//   POSEWATCH_ASSIGN_OR_RETURN(auto seg, learn::OpenSegmentationModel("out/demo/segmenter.pt"));
//   suite_options.segmentation = seg;                      // monitors::SegIouMonitor uses it
//
// Sources (monitors::SegmentationSource):
//   BuiltinSegmentationSource      a posewatch segmenter file (learn/segmenter_model.h)
//   TorchScriptSegmentationSource  any TorchScript module with the contract documented at its Options: e.g. a
//                                  person-segmentation network exported from Python with torch.jit.trace/script
// Both return one kCrop (or kOriginal) person layer thresholded from the probability map.
//
// Thread-safety: sources are immutable after creation; Segment may be called concurrently.
#pragma once

#include <opencv2/core.hpp>

#include <memory>
#include <string>

#include "posewatch/base/status.h"
#include "posewatch/learn/segmenter_model.h"
#include "posewatch/monitors/segmentation.h"

namespace posewatch::learn {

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
/// TorchScript file a TorchScriptSegmentationSource with default options. `precision` applies to a posewatch
/// segmenter (SegmenterModel::set_precision); a TorchScript file runs as it was exported. Errors: kNotFound,
/// kDataLoss (neither), kInvalidArgument (precision).
base::StatusOr<std::shared_ptr<const monitors::SegmentationSource>> OpenSegmentationModel(
    const std::string& path, const std::string& device = "cpu", Precision precision = Precision::kFp32);

}  // namespace posewatch::learn
