// src/learn/segmenter/segmentation_sources.cc — the torch-based segmentation sources (learn/segmentation_sources.h).
#include "posewatch/learn/segmentation_sources.h"

#include <opencv2/imgproc.hpp>
#include <torch/script.h>
#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <mutex>

#include "learn/nn/atom_net.h"
#include "posewatch/base/file.h"
#include "posewatch/io/npy.h"
#include "posewatch/learn/torch_runtime.h"

namespace posewatch::learn {

// ------------------------------------------------------------------------------------------------------------------
// Sources.

base::StatusOr<std::shared_ptr<BuiltinSegmentationSource>> BuiltinSegmentationSource::Create(
    std::shared_ptr<const SegmenterModel> model, double threshold, std::string label) {
  if (model == nullptr) return base::InvalidArgumentError("BuiltinSegmentationSource: model is null");
  if (!(threshold > 0.0 && threshold < 1.0)) {
    return base::InvalidArgumentError("BuiltinSegmentationSource: threshold expected in (0, 1), found " +
                                      std::to_string(threshold));
  }
  std::shared_ptr<BuiltinSegmentationSource> s(new BuiltinSegmentationSource());
  s->model_ = std::move(model);
  s->threshold_ = threshold;
  s->label_ = std::move(label);
  return s;
}

base::StatusOr<monitors::PersonMasks> BuiltinSegmentationSource::Segment(const monitors::PreparedFrame& frame) const {
  if (frame.crop_rgb.empty()) {
    return base::InvalidArgumentError("segmenter: the frame has no RGB crop (it needs an image and a usable crop window)");
  }
  POSEWATCH_ASSIGN_OR_RETURN(std::vector<cv::Mat> prob, model_->PersonProbability({frame.crop_rgb}));
  return monitors::PersonMasksFromProbability(prob[0], threshold_, monitors::MaskSpace::kCrop);
}

struct TorchScriptSegmentationSource::Impl {
  torch::jit::Module module;
  torch::Device device{torch::kCPU};
};

TorchScriptSegmentationSource::~TorchScriptSegmentationSource() = default;

base::Status TorchScriptSegmentationSource::Options::Validate() const {
  if (path.empty()) return base::InvalidArgumentError("TorchScriptSegmentationSource::Options.path: required");
  if (input_size < 0 || input_size > 4096) {
    return base::InvalidArgumentError("TorchScriptSegmentationSource::Options.input_size: expected [0, 4096], found " +
                                      std::to_string(input_size));
  }
  if (!(threshold > 0.0 && threshold < 1.0)) {
    return base::InvalidArgumentError("TorchScriptSegmentationSource::Options.threshold: expected (0, 1), found " +
                                      std::to_string(threshold));
  }
  base::Status d = CheckDevice(device);
  if (d.code() == base::StatusCode::kInvalidArgument) return d;
  return base::Status::Ok();
}

base::StatusOr<std::shared_ptr<TorchScriptSegmentationSource>> TorchScriptSegmentationSource::Create(Options options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  POSEWATCH_RETURN_IF_ERROR(CheckDevice(options.device));
  if (!base::PathExists(options.path)) return base::NotFoundError(options.path + ": no such TorchScript file");
  EnsureTorchThreadsConfigured();
  std::shared_ptr<TorchScriptSegmentationSource> src(new TorchScriptSegmentationSource());
  src->options_ = options;
  src->impl_ = std::make_unique<Impl>();
  src->impl_->device = torch::Device(options.device);
  // As for every LibTorch archive posewatch opens (LoadArchive, OpenCheckpoint): LibTorch does not check the
  // records' CRC-32s and its TorchScript parser crashes on some corrupt code records, so every record is checked
  // before torch::jit::load reads one.
  if (base::Status zip = io::VerifyZipArchive(options.path); !zip.ok()) {
    return base::DataLossError(zip.message() + " (not a whole TorchScript archive)");
  }
  try {
    src->impl_->module = torch::jit::load(options.path, src->impl_->device);
    src->impl_->module.eval();
  } catch (const std::exception& e) {
    return base::DataLossError(options.path + ": not a TorchScript module (" + internal::TorchError("", e).message() + ")");
  }
  // One dummy call checks the output contract.
  const int side = options.input_size > 0 ? options.input_size : 64;
  cv::Mat dummy(side, side, CV_8UC3, cv::Scalar(128, 128, 128));
  base::StatusOr<cv::Mat> probe = src->PersonProbability(dummy);
  if (!probe.ok()) {
    return base::InvalidArgumentError(options.path + ": the module does not follow the segmentation contract: " +
                                      probe.status().message());
  }
  return src;
}

base::StatusOr<cv::Mat> TorchScriptSegmentationSource::PersonProbability(const cv::Mat& rgb) const {
  if (rgb.empty() || rgb.type() != CV_8UC3) {
    return base::InvalidArgumentError("TorchScript segmenter: expected a CV_8UC3 RGB image");
  }
  cv::Mat in = rgb;
  if (options_.input_size > 0) {
    const double f = static_cast<double>(options_.input_size) / std::max(rgb.rows, rgb.cols);
    const cv::Size size = options_.space == monitors::MaskSpace::kCrop
                              ? cv::Size(options_.input_size, options_.input_size)
                              : cv::Size(std::max(1, static_cast<int>(std::lround(rgb.cols * f))),
                                         std::max(1, static_cast<int>(std::lround(rgb.rows * f))));
    cv::resize(rgb, in, size, 0, 0, f < 1.0 ? cv::INTER_AREA : cv::INTER_LINEAR);
  }
  if (!in.isContinuous()) in = in.clone();
  try {
    c10::InferenceMode guard;
    torch::Tensor x = torch::from_blob(in.data, {1, in.rows, in.cols, 3}, torch::kUInt8)
                          .permute({0, 3, 1, 2})
                          .to(torch::kFloat32)
                          .div(255.0);
    if (options_.normalize) {
      const torch::Tensor mean = torch::tensor({0.485f, 0.456f, 0.406f}).view({1, 3, 1, 1});
      const torch::Tensor sd = torch::tensor({0.229f, 0.224f, 0.225f}).view({1, 3, 1, 1});
      x = (x - mean) / sd;
    }
    x = x.contiguous().to(impl_->device);
    c10::IValue result = impl_->module.forward({x});
    if (result.isTuple()) result = result.toTupleRef().elements().at(0);
    if (result.isList()) result = result.toListRef().at(0);
    if (!result.isTensor()) return base::InvalidArgumentError("TorchScript segmenter: the output is not a tensor");
    torch::Tensor t = result.toTensor().to(torch::kCPU).to(torch::kFloat32);
    std::ostringstream shape;
    shape << t.sizes();
    torch::Tensor prob;
    if (t.dim() == 4 && t.size(0) == 1 && (t.size(1) == 1 || t.size(1) == 2)) {
      if (t.size(1) == 1) {
        prob = options_.output == OutputKind::kLogits ? torch::sigmoid(t[0][0]) : t[0][0];
      } else {
        prob = options_.output == OutputKind::kLogits ? torch::softmax(t[0], 0)[1] : t[0][1];
      }
    } else if (t.dim() == 3 && t.size(0) == 1) {
      prob = options_.output == OutputKind::kLogits ? torch::sigmoid(t[0]) : t[0];
    } else if (t.dim() == 2) {
      prob = options_.output == OutputKind::kLogits ? torch::sigmoid(t) : t;
    } else {
      return base::InvalidArgumentError("TorchScript segmenter: output shape " + shape.str() +
                                        " is not [1,1,h,w], [1,2,h,w], [1,h,w] or [h,w]");
    }
    prob = prob.clamp(0.0, 1.0).contiguous();
    cv::Mat small(static_cast<int>(prob.size(0)), static_cast<int>(prob.size(1)), CV_32FC1, prob.data_ptr<float>());
    cv::Mat out;
    if (small.size() == rgb.size()) {
      out = small.clone();
    } else {
      cv::resize(small, out, rgb.size(), 0, 0, cv::INTER_LINEAR);
    }
    return out;
  } catch (const std::exception& e) {
    return internal::TorchError("TorchScript segmenter " + options_.path, e);
  }
}

base::StatusOr<monitors::PersonMasks> TorchScriptSegmentationSource::Segment(const monitors::PreparedFrame& frame) const {
  cv::Mat rgb;
  if (options_.space == monitors::MaskSpace::kCrop) {
    if (frame.crop_rgb.empty()) {
      return base::InvalidArgumentError("TorchScript segmenter: the frame has no RGB crop (needs an image and a crop)");
    }
    rgb = frame.crop_rgb;
  } else {
    if (frame.frame == nullptr || frame.frame->image.empty()) {
      return base::InvalidArgumentError("TorchScript segmenter: the frame has no image");
    }
    const cv::Mat& img = frame.frame->image;
    if (img.channels() == 3) {
      cv::cvtColor(img, rgb, cv::COLOR_BGR2RGB);
    } else if (img.channels() == 4) {
      cv::cvtColor(img, rgb, cv::COLOR_BGRA2RGB);
    } else {
      cv::cvtColor(img, rgb, cv::COLOR_GRAY2RGB);
    }
  }
  POSEWATCH_ASSIGN_OR_RETURN(cv::Mat prob, PersonProbability(rgb));
  return monitors::PersonMasksFromProbability(prob, options_.threshold, options_.space);
}

base::StatusOr<std::shared_ptr<const monitors::SegmentationSource>> OpenSegmentationModel(const std::string& path,
                                                                                         const std::string& device,
                                                                                         Precision precision) {
  POSEWATCH_RETURN_IF_ERROR(CheckPrecision("OpenSegmentationModel", precision));
  if (!base::PathExists(path)) return base::NotFoundError(path + ": no such segmentation model file");
  base::StatusOr<SegmenterModel> builtin = SegmenterModel::Load(path, device);
  if (builtin.ok()) {
    builtin->set_precision(precision);
    auto model = std::make_shared<const SegmenterModel>(std::move(builtin).value());
    POSEWATCH_ASSIGN_OR_RETURN(auto src, BuiltinSegmentationSource::Create(model, 0.5, path));
    return std::shared_ptr<const monitors::SegmentationSource>(src);
  }
  if (builtin.status().code() == base::StatusCode::kUnavailable) return builtin.status();
  TorchScriptSegmentationSource::Options o;
  o.path = path;
  o.device = device;
  base::StatusOr<std::shared_ptr<TorchScriptSegmentationSource>> ts = TorchScriptSegmentationSource::Create(o);
  if (!ts.ok()) {
    return base::DataLossError(path + ": neither a posewatch segmenter (" + builtin.status().message() +
                               ") nor a usable TorchScript segmenter (" + ts.status().message() + ")");
  }
  return std::shared_ptr<const monitors::SegmentationSource>(*ts);
}

}  // namespace posewatch::learn
