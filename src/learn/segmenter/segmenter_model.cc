// src/learn/segmenter/segmenter_model.cc — the built-in person segmenter: architecture, file, inference
// (learn/segmenter_model.h).
#include "posewatch/learn/segmenter_model.h"

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <torch/torch.h>

#include <algorithm>
#include <cmath>

#include "learn/nn/atom_net.h"
#include "learn/nn/json_fields.h"
#include "learn/segmenter/segmenter_net.h"
#include "posewatch/base/file.h"
#include "posewatch/learn/torch_runtime.h"

namespace posewatch::learn {
namespace {

using nlohmann::json;

namespace nn = torch::nn;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

constexpr const char* kFormatName = "posewatch-segmenter";
constexpr int kFormatVersion = 1;
constexpr const char* kMetadataKey = "posewatch_segmenter_metadata";

base::Status CheckRgb(const cv::Mat& m, size_t index) {
  if (m.empty() || m.type() != CV_8UC3 || m.rows != m.cols || m.rows < 8) {
    std::ostringstream os;
    os << "batch item " << index << ": expected a square CV_8UC3 RGB crop of side >= 8, found " << m.cols << "x"
       << m.rows << " type " << m.type();
    return base::InvalidArgumentError(os.str());
  }
  return base::Status::Ok();
}

// [B,3,S,S] float in [0,1] from S x S RGB buffers.
torch::Tensor RgbBatch(const std::vector<const uint8_t*>& rgb, int size) {
  const int64_t b = static_cast<int64_t>(rgb.size());
  torch::Tensor t = torch::empty({b, size, size, 3}, torch::kUInt8);
  uint8_t* p = t.data_ptr<uint8_t>();
  const size_t n = static_cast<size_t>(size) * size * 3;
  for (int64_t i = 0; i < b; ++i) std::copy(rgb[static_cast<size_t>(i)], rgb[static_cast<size_t>(i)] + n, p + i * n);
  return t.permute({0, 3, 1, 2}).to(torch::kFloat32).div_(255.0).contiguous();
}

}  // namespace

// ------------------------------------------------------------------------------------------------------------------
// Architecture, metadata, model.

base::Status SegmenterArchitecture::Validate() const {
  if (input_size < 32 || input_size > 512 || input_size % 16 != 0) {
    return base::InvalidArgumentError("SegmenterArchitecture.input_size: expected a multiple of 16 in [32, 512], found " +
                                      std::to_string(input_size));
  }
  if (base_width < 4 || base_width > 128 || base_width % 4 != 0) {
    return base::InvalidArgumentError("SegmenterArchitecture.base_width: expected a multiple of 4 in [4, 128], found " +
                                      std::to_string(base_width));
  }
  return base::Status::Ok();
}

std::string SegmenterInfo::ToJson() const {
  json j;
  j["format"] = kFormatName;
  j["version"] = kFormatVersion;
  j["architecture"] = {{"input_size", architecture.input_size}, {"base_width", architecture.base_width}};
  j["heldout_iou"] = heldout_iou;
  j["training_options"] = training_options_json.empty() ? json(nullptr) : json::parse(training_options_json);
  j["training_summary"] = training_summary_json.empty() ? json(nullptr) : json::parse(training_summary_json);
  return j.dump();
}

base::StatusOr<SegmenterInfo> SegmenterInfo::FromJson(const std::string& text) {
  POSEWATCH_ASSIGN_OR_RETURN(json j, internal::ParseRecord(text, "segmenter metadata"));
  if (!j.is_object()) return base::DataLossError("segmenter metadata is not a JSON object");
  if (internal::JsonStringOr(j, "format", "") != kFormatName) {
    return base::DataLossError("segmenter metadata key 'format': expected '" + std::string(kFormatName) +
                               "', found " + internal::JsonFound(j, "format"));
  }
  if (internal::JsonIntegerOr<int64_t>(j, "version", -1) != kFormatVersion) {
    return base::DataLossError("segmenter metadata key 'version': expected " + std::to_string(kFormatVersion) +
                               ", found " + internal::JsonFound(j, "version"));
  }
  SegmenterInfo info;
  std::string key;  // the key being read, for the message
  try {
    key = "architecture.input_size";
    info.architecture.input_size = internal::JsonInteger<int>(j.at("architecture").at("input_size"));
    key = "architecture.base_width";
    info.architecture.base_width = internal::JsonInteger<int>(j.at("architecture").at("base_width"));
    key = "heldout_iou";
    for (const auto& [name, iou] : j.at("heldout_iou").items()) {
      if (!iou.is_number()) {
        return base::DataLossError("segmenter metadata key 'heldout_iou." + base::EscapeForMessage(name, 40) +
                                   "': expected a number (the held-out IoU), found " + base::JsonForMessage(iou, 40));
      }
      info.heldout_iou[name] = iou.get<double>();
    }
    key = "training_options";
    if (!j.at("training_options").is_null()) info.training_options_json = j.at("training_options").dump();
    key = "training_summary";
    if (!j.at("training_summary").is_null()) info.training_summary_json = j.at("training_summary").dump();
  } catch (const std::exception& e) {  // json::exception, or std::out_of_range from JsonInteger
    return base::DataLossError("segmenter metadata key '" + key + "': " + e.what());
  }
  base::Status s = info.architecture.Validate();
  if (!s.ok()) return base::DataLossError("segmenter metadata: " + s.message());
  return info;
}


SegmenterModel::SegmenterModel(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
SegmenterModel::SegmenterModel(SegmenterModel&&) noexcept = default;
SegmenterModel& SegmenterModel::operator=(SegmenterModel&&) noexcept = default;
SegmenterModel::~SegmenterModel() = default;
const SegmenterInfo& SegmenterModel::info() const { return impl_->info; }
SegmenterInfo& SegmenterModel::mutable_info() { return impl_->info; }

int64_t SegmenterModel::NumParameters() const {
  int64_t n = 0;
  for (const auto& p : impl_->net->parameters()) n += p.numel();
  return n;
}

base::StatusOr<SegmenterModel> SegmenterModel::Create(const SegmenterArchitecture& architecture, uint64_t seed) {
  POSEWATCH_RETURN_IF_ERROR(architecture.Validate());
  EnsureTorchThreadsConfigured();
  auto impl = std::make_unique<Impl>();
  impl->info.architecture = architecture;
  try {
    torch::manual_seed(seed);
    impl->net = internal::SegNet(architecture);
    impl->net->eval();
  } catch (const std::exception& e) {
    return internal::TorchError("creating the segmenter", e);
  }
  return SegmenterModel(std::move(impl));
}

void SegmenterModel::set_precision(Precision precision) {
  // kAuto is bf16 where the CPU has it, as for the other networks: with its activations channels-last the U-Net
  // is faster in bf16 than in float32 (bench_learn BM_Segmenter*); in NCHW it was slower.
  impl_->net->bf16 = ResolvePrecision(precision) == Precision::kBf16;
}

Precision SegmenterModel::precision() const { return impl_->net->bf16 ? Precision::kBf16 : Precision::kFp32; }

base::Status SegmenterModel::Save(const std::string& path) const {
  return internal::SaveArchive(*impl_->net, kMetadataKey, impl_->info.ToJson(), path, "the segmenter");
}

base::StatusOr<SegmenterModel> SegmenterModel::Load(const std::string& path, const std::string& device) {
  POSEWATCH_RETURN_IF_ERROR(CheckDevice(device));
  if (!base::PathExists(path)) return base::NotFoundError(path + ": no such segmenter file");
  EnsureTorchThreadsConfigured();
  auto impl = std::make_unique<Impl>();
  impl->device = torch::Device(device);
  torch::serialize::InputArchive archive;
  POSEWATCH_ASSIGN_OR_RETURN(const std::string meta, internal::LoadArchive(path, impl->device, kMetadataKey,
                                                                          "a posewatch segmenter", &archive));
  base::StatusOr<SegmenterInfo> info = SegmenterInfo::FromJson(meta);
  if (!info.ok()) return info.status().WithContext(path);
  impl->info = std::move(info).value();
  try {
    impl->net = internal::SegNet(impl->info.architecture);
    impl->net->to(impl->device);
    impl->net->load(archive);
    impl->net->eval();
  } catch (const std::exception& e) {
    return base::DataLossError(path + ": weights do not match the recorded architecture: " +
                               internal::TorchError("", e).message());
  }
  return SegmenterModel(std::move(impl));
}

base::StatusOr<std::vector<cv::Mat>> SegmenterModel::PersonProbability(const std::vector<cv::Mat>& crops) const {
  std::vector<cv::Mat> out;
  if (crops.empty()) return out;
  const int s = impl_->info.architecture.input_size;
  std::vector<cv::Mat> resized(crops.size());
  std::vector<const uint8_t*> ptrs;
  for (size_t i = 0; i < crops.size(); ++i) {
    POSEWATCH_RETURN_IF_ERROR(CheckRgb(crops[i], i));
    if (crops[i].rows == s) {
      resized[i] = crops[i].isContinuous() ? crops[i] : crops[i].clone();
    } else {
      cv::resize(crops[i], resized[i], cv::Size(s, s), 0, 0, cv::INTER_AREA);
    }
    ptrs.push_back(resized[i].ptr<uint8_t>());
  }
  try {
    c10::InferenceMode guard;
    torch::Tensor x = RgbBatch(ptrs, s).to(impl_->device);
    torch::Tensor p = torch::sigmoid(impl_->net->forward(x)).to(torch::kCPU).contiguous();
    for (size_t i = 0; i < crops.size(); ++i) {
      cv::Mat small(s, s, CV_32FC1, p[static_cast<int64_t>(i)][0].data_ptr<float>());
      cv::Mat full;
      if (crops[i].rows == s) {
        full = small.clone();
      } else {
        cv::resize(small, full, crops[i].size(), 0, 0, cv::INTER_LINEAR);
      }
      out.push_back(full);
    }
  } catch (const std::exception& e) {
    return internal::TorchError("SegmenterModel::PersonProbability", e);
  }
  return out;
}

}  // namespace posewatch::learn
