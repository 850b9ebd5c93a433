#include "posewatch/learn/atom_model.h"

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cctype>
#include <sstream>

#include "learn/nn/atom_net.h"
#include "learn/nn/json_fields.h"
#include "posewatch/base/file.h"
#include "posewatch/base/quote.h"
#include "posewatch/learn/torch_runtime.h"

namespace posewatch::learn {
namespace {

using nlohmann::json;

constexpr const char* kFormatName = "posewatch-atom";
constexpr int kFormatVersion = 1;
constexpr const char* kMetadataKey = "posewatch_metadata";

std::string Lower(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(), [](unsigned char c) { return std::tolower(c); });
  return out;
}

json TargetsToJson(const TargetVector& v) {
  json a = json::array();
  for (double x : v) a.push_back(std::isfinite(x) ? json(x) : json(nullptr));
  return a;
}

TargetVector TargetsFromJson(const json& a) {
  TargetVector v = NaNTargets();
  for (int i = 0; i < kNumTargets && i < static_cast<int>(a.size()); ++i) {
    if (a[i].is_number()) v[i] = a[i].get<double>();
  }
  return v;
}

}  // namespace

std::string_view ToString(Backbone backbone) {
  switch (backbone) {
    case Backbone::kResNet18: return "resnet18";
    case Backbone::kResNet34: return "resnet34";
    case Backbone::kResNet50: return "resnet50";
  }
  return "unknown";
}

base::StatusOr<Backbone> BackboneFromString(std::string_view name) {
  const std::string n = Lower(name);
  if (n == "resnet18") return Backbone::kResNet18;
  if (n == "resnet34") return Backbone::kResNet34;
  if (n == "resnet50") return Backbone::kResNet50;
  return base::InvalidArgumentError("backbone " + base::QuoteForMessage(name) +
                                    " is not one of resnet18, resnet34, resnet50");
}

std::string_view ToString(Target target) {
  switch (target) {
    case Target::kMaskIou: return "mask_iou";
    case Target::kMpjpe: return "mpjpe_mm";
    case Target::kRec: return "rec_mm";
    case Target::kShape: return "shape_mm";
  }
  return "unknown";
}

base::StatusOr<Target> TargetFromString(std::string_view name) {
  const std::string n = Lower(name);
  if (n == "mask_iou" || n == "iou" || n == "maskiou") return Target::kMaskIou;
  if (n == "mpjpe_mm" || n == "mpjpe") return Target::kMpjpe;
  if (n == "rec_mm" || n == "rec") return Target::kRec;
  if (n == "shape_mm" || n == "shape") return Target::kShape;
  return base::InvalidArgumentError("target " + base::QuoteForMessage(name) +
                                    " is not one of mask_iou, mpjpe_mm, rec_mm, shape_mm");
}

base::Status AtomArchitecture::Validate() const {
  if (input_size < 32 || input_size > 512 || input_size % 32 != 0) {
    return base::InvalidArgumentError("AtomArchitecture.input_size: expected a multiple of 32 in [32, 512], found " +
                                      std::to_string(input_size));
  }
  if (base_width < 8 || base_width > 256 || base_width % 8 != 0) {
    return base::InvalidArgumentError("AtomArchitecture.base_width: expected a multiple of 8 in [8, 256], found " +
                                      std::to_string(base_width));
  }
  for (size_t i = 0; i < head_hidden.size(); ++i) {
    if (head_hidden[i] < 1 || head_hidden[i] > 8192) {
      return base::InvalidArgumentError("AtomArchitecture.head_hidden[" + std::to_string(i) +
                                        "]: expected a width in [1, 8192], found " + std::to_string(head_hidden[i]));
    }
  }
  return base::Status::Ok();
}

base::Status TargetStats::Validate() const {
  for (int t = 0; t < kNumTargets; ++t) {
    const std::string name(ToString(static_cast<Target>(t)));
    if (!std::isfinite(mean[t])) return base::InvalidArgumentError("TargetStats.mean[" + name + "] is not finite");
    if (!std::isfinite(stddev[t]) || stddev[t] <= 0.0) {
      std::ostringstream os;
      os << "TargetStats.stddev[" << name << "]: expected a finite value > 0, found " << stddev[t];
      return base::InvalidArgumentError(os.str());
    }
  }
  return base::Status::Ok();
}

namespace {

base::Status CheckSquareGrey(const cv::Mat& m, const char* field) {
  if (m.empty()) return base::InvalidArgumentError(std::string("AtomInput.") + field + ": empty image");
  if (m.type() != CV_8UC1 || m.rows != m.cols || m.rows < 8) {
    std::ostringstream os;
    os << "AtomInput." << field << ": expected a square CV_8UC1 image of side >= 8, found " << m.cols << "x" << m.rows
       << " type " << m.type();
    return base::InvalidArgumentError(os.str());
  }
  return base::Status::Ok();
}

// Resizes a square 8-bit image into a size x size plane (cv::INTER_AREA; a copy when the sizes agree).
void ResizeInto(const cv::Mat& src, int size, uint8_t* plane) {
  cv::Mat dst(size, size, CV_8UC1, plane);
  if (src.rows == size) {
    src.copyTo(dst);
  } else {
    cv::resize(src, dst, cv::Size(size, size), 0, 0, cv::INTER_AREA);
  }
}

}  // namespace

base::Status PackMesh(const cv::Mat& silhouette, const geometry::Points3f& joints_h36m,
                      const std::array<float, 3>& camera, PackedInput* inout) {
  if (inout->channels > 1) {
    POSEWATCH_RETURN_IF_ERROR(CheckSquareGrey(silhouette, "silhouette"));
  }
  if (joints_h36m.rows() != 17) {
    return base::InvalidArgumentError("AtomInput.joints_h36m: expected [17,3], found [" +
                                      std::to_string(joints_h36m.rows()) + ",3]");
  }
  if (!joints_h36m.allFinite()) return base::InvalidArgumentError("AtomInput.joints_h36m: non-finite value");
  for (float c : camera) {
    if (!std::isfinite(c)) return base::InvalidArgumentError("AtomInput.camera: non-finite value");
  }
  const size_t plane = static_cast<size_t>(inout->size) * inout->size;
  if (inout->size < 1 || inout->pixels.size() != plane * static_cast<size_t>(inout->channels)) {
    return base::InvalidArgumentError("PackMesh: the packed input is not initialised");
  }
  if (inout->channels > 1) ResizeInto(silhouette, inout->size, inout->pixels.data() + plane);
  for (int j = 0; j < 17; ++j) {
    for (int k = 0; k < 3; ++k) inout->vector[static_cast<size_t>(j * 3 + k)] = joints_h36m(j, k);
  }
  for (int k = 0; k < 3; ++k) inout->vector[static_cast<size_t>(kNumJointValues + k)] = camera[k];
  return base::Status::Ok();
}

base::Status PackInput(const AtomInput& input, int size, bool use_mask, PackedInput* out) {
  POSEWATCH_RETURN_IF_ERROR(CheckSquareGrey(input.crop_grey, "crop_grey"));
  if (use_mask) {
    POSEWATCH_RETURN_IF_ERROR(CheckSquareGrey(input.silhouette, "silhouette"));
    if (input.silhouette.size() != input.crop_grey.size()) {
      return base::InvalidArgumentError("AtomInput.silhouette: expected the crop's size " +
                                        std::to_string(input.crop_grey.cols) + ", found " +
                                        std::to_string(input.silhouette.cols));
    }
  }
  if (size < 1) return base::InvalidArgumentError("PackInput: size must be >= 1, found " + std::to_string(size));
  PackedInput packed;
  packed.size = size;
  packed.channels = use_mask ? 2 : 1;
  packed.pixels.resize(static_cast<size_t>(packed.channels) * size * size);
  ResizeInto(input.crop_grey, size, packed.pixels.data());
  POSEWATCH_RETURN_IF_ERROR(PackMesh(input.silhouette, input.joints_h36m, input.camera, &packed));
  *out = std::move(packed);
  return base::Status::Ok();
}

std::string AtomModelInfo::ToJson() const {
  json j;
  j["format"] = kFormatName;
  j["version"] = kFormatVersion;
  j["architecture"] = {{"backbone", std::string(ToString(architecture.backbone))},
                       {"input_size", architecture.input_size},
                       {"base_width", architecture.base_width},
                       {"use_mask", architecture.use_mask},
                       {"use_joints", architecture.use_joints},
                       {"head_hidden", architecture.head_hidden}};
  j["targets"] = json::array();
  for (int t = 0; t < kNumTargets; ++t) j["targets"].push_back(std::string(ToString(static_cast<Target>(t))));
  j["target_mean"] = TargetsToJson(target_stats.mean);
  j["target_stddev"] = TargetsToJson(target_stats.stddev);
  j["crop_size"] = crop_size;
  j["regressor"] = regressor;
  j["body_model"] = body_model;
  j["body_model_vertices"] = body_model_vertices;
  j["ablation"] = ablation;
  j["dataset"] = {{"name", dataset_name}, {"path", dataset_path}, {"size", dataset_size}};
  std::string codes;
  codes.reserve(split.size());
  for (uint8_t s : split) codes.push_back(s == 0 ? 't' : s == 1 ? 'v' : 'e');
  j["split"] = codes;  // one character per sample: t(rain) v(alidation) e(valuation/test)
  j["training_options"] = training_options_json.empty() ? json(nullptr) : json::parse(training_options_json);
  j["training_summary"] = training_summary_json.empty() ? json(nullptr) : json::parse(training_summary_json);
  return j.dump();
}

base::StatusOr<AtomModelInfo> AtomModelInfo::FromJson(const std::string& json_text) {
  POSEWATCH_ASSIGN_OR_RETURN(json j, internal::ParseRecord(json_text, "model metadata"));
  if (!j.is_object()) return base::DataLossError("model metadata is not a JSON object");
  if (internal::JsonStringOr(j, "format", "") != kFormatName) {
    return base::DataLossError("model metadata: key 'format' expected '" + std::string(kFormatName) + "', found " +
                               internal::JsonFound(j, "format"));
  }
  if (internal::JsonIntegerOr<int64_t>(j, "version", -1) != kFormatVersion) {
    return base::DataLossError("model metadata: key 'version' expected " + std::to_string(kFormatVersion) +
                               ", found " + internal::JsonFound(j, "version"));
  }
  AtomModelInfo info;
  try {
    const json& a = j.at("architecture");
    // A name the file should not hold is a corrupt file (kDataLoss), not a caller's bad argument.
    base::StatusOr<Backbone> backbone = BackboneFromString(a.at("backbone").get<std::string>());
    if (!backbone.ok()) return base::DataLossError("model metadata: key 'architecture.backbone': " + backbone.status().message());
    info.architecture.backbone = *backbone;
    info.architecture.input_size = internal::JsonInteger<int>(a.at("input_size"));
    info.architecture.base_width = internal::JsonInteger<int>(a.at("base_width"));
    info.architecture.use_mask = a.at("use_mask").get<bool>();
    info.architecture.use_joints = a.at("use_joints").get<bool>();
    info.architecture.head_hidden = internal::JsonIntegers<int>(a.at("head_hidden"));
    info.target_stats.mean = TargetsFromJson(j.at("target_mean"));
    info.target_stats.stddev = TargetsFromJson(j.at("target_stddev"));
    info.crop_size = internal::JsonInteger<int>(j.at("crop_size"));
    info.regressor = j.at("regressor").get<std::string>();
    info.body_model = j.at("body_model").get<std::string>();
    info.body_model_vertices = internal::JsonInteger<int64_t>(j.at("body_model_vertices"));
    info.ablation = j.at("ablation").get<std::string>();
    info.dataset_name = j.at("dataset").at("name").get<std::string>();
    info.dataset_path = j.at("dataset").at("path").get<std::string>();
    info.dataset_size = internal::JsonInteger<int64_t>(j.at("dataset").at("size"));
    for (char c : j.at("split").get<std::string>()) {
      if (c != 't' && c != 'v' && c != 'e') return base::DataLossError("model metadata: key 'split' has a bad code");
      info.split.push_back(c == 't' ? 0 : c == 'v' ? 1 : 2);
    }
    if (!j.at("training_options").is_null()) info.training_options_json = j.at("training_options").dump();
    if (!j.at("training_summary").is_null()) info.training_summary_json = j.at("training_summary").dump();
  } catch (const std::exception& e) {  // json::exception, or std::out_of_range from JsonInteger
    return base::DataLossError(std::string("model metadata: ") + e.what());
  }
  base::Status arch = info.architecture.Validate();
  if (!arch.ok()) return base::DataLossError("model metadata: " + arch.message());
  base::Status stats = info.target_stats.Validate();
  if (!stats.ok()) return base::DataLossError("model metadata: " + stats.message());
  return info;
}

AtomModel::AtomModel(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
AtomModel::AtomModel(AtomModel&&) noexcept = default;
AtomModel& AtomModel::operator=(AtomModel&&) noexcept = default;
AtomModel::~AtomModel() = default;

const AtomModelInfo& AtomModel::info() const { return impl_->info; }
AtomModelInfo& AtomModel::mutable_info() { return impl_->info; }
std::string AtomModel::device() const { return impl_->device.str(); }

base::Status AtomModel::ToDevice(const std::string& device) {
  POSEWATCH_RETURN_IF_ERROR(CheckDevice(device));
  try {
    impl_->device = torch::Device(device);
    impl_->net->to(impl_->device);
  } catch (const std::exception& e) {
    return internal::TorchError("moving ATOM to " + device, e);
  }
  return base::Status::Ok();
}

int64_t AtomModel::NumParameters() const {
  int64_t n = 0;
  for (const auto& p : impl_->net->parameters()) n += p.numel();
  return n;
}

void AtomModel::set_precision(Precision precision) {
  impl_->net->bf16 = ResolvePrecision(precision) == Precision::kBf16;
}

Precision AtomModel::precision() const { return impl_->net->bf16 ? Precision::kBf16 : Precision::kFp32; }

base::StatusOr<AtomModel> AtomModel::Create(const AtomArchitecture& architecture, uint64_t seed) {
  POSEWATCH_RETURN_IF_ERROR(architecture.Validate());
  EnsureTorchThreadsConfigured();
  auto impl = std::make_unique<Impl>();
  impl->info.architecture = architecture;
  try {
    torch::manual_seed(seed);
    impl->net = internal::AtomNet(architecture);
    impl->net->eval();
  } catch (const std::exception& e) {
    return internal::TorchError("creating the ATOM network", e);
  }
  return AtomModel(std::move(impl));
}

base::StatusOr<AtomModel> AtomModel::Clone() const {
  auto impl = std::make_unique<Impl>();
  impl->info = impl_->info;
  impl->device = impl_->device;
  try {
    impl->net = internal::AtomNet(impl_->info.architecture);
    impl->net->to(impl->device);
    internal::RestoreState(*impl->net, internal::SnapshotState(*impl_->net));
    impl->net->train(impl_->net->is_training());
    impl->net->bf16 = impl_->net->bf16;
  } catch (const std::exception& e) {
    return internal::TorchError("cloning the ATOM network", e);
  }
  return AtomModel(std::move(impl));
}

base::Status AtomModel::Save(const std::string& path) const {
  return internal::SaveArchive(*impl_->net, kMetadataKey, impl_->info.ToJson(), path, "the model");
}

base::StatusOr<AtomModel> AtomModel::Load(const std::string& path, const LoadOptions& options) {
  POSEWATCH_RETURN_IF_ERROR(CheckDevice(options.device));
  if (!base::PathExists(path)) return base::NotFoundError(path + ": no such model file");
  EnsureTorchThreadsConfigured();
  auto impl = std::make_unique<Impl>();
  impl->device = torch::Device(options.device);
  torch::serialize::InputArchive archive;
  POSEWATCH_ASSIGN_OR_RETURN(const std::string meta,
                             internal::LoadArchive(path, impl->device, kMetadataKey, "an ATOM model", &archive));
  base::StatusOr<AtomModelInfo> info = AtomModelInfo::FromJson(meta);
  if (!info.ok()) return info.status().WithContext(path);
  impl->info = std::move(info).value();
  try {
    torch::manual_seed(0);
    impl->net = internal::AtomNet(impl->info.architecture);
    impl->net->to(impl->device);
    impl->net->load(archive);
    impl->net->eval();
    impl->net->bf16 = ResolvePrecision(options.precision) == Precision::kBf16;
  } catch (const std::exception& e) {
    return base::DataLossError(path + ": weights do not match the recorded architecture (" +
                               std::string(ToString(impl->info.architecture.backbone)) + ", input " +
                               std::to_string(impl->info.architecture.input_size) +
                               "): " + internal::TorchError("", e).message());
  }
  return AtomModel(std::move(impl));
}

base::StatusOr<std::vector<TargetVector>> AtomModel::Predict(const std::vector<AtomInput>& inputs) const {
  const AtomArchitecture& arch = impl_->info.architecture;
  std::vector<PackedInput> packed(inputs.size());
  std::vector<const PackedInput*> ptrs(inputs.size());
  for (size_t i = 0; i < inputs.size(); ++i) {
    base::Status s = PackInput(inputs[i], arch.input_size, arch.use_mask, &packed[i]);
    if (!s.ok()) return s.WithContext("batch item " + std::to_string(i));
    ptrs[i] = &packed[i];
  }
  return PredictPacked(ptrs);
}

base::StatusOr<std::vector<TargetVector>> AtomModel::PredictPacked(
    const std::vector<const PackedInput*>& inputs) const {
  std::vector<TargetVector> result;
  if (inputs.empty()) return result;
  const AtomArchitecture& arch = impl_->info.architecture;
  try {
    c10::InferenceMode guard;
    auto [images, vector] =
        internal::CollateInputs(inputs, arch.input_size, arch.image_channels(), impl_->device);
    // On CPU in eval mode the encoder runs through the folded, prepacked copy (internal::FastEncoder), rebuilt
    // whenever the weights changed since it was made.
    const std::shared_ptr<const internal::FastEncoder> fast = impl_->fast.ForInference(
        *impl_->net->encoder, impl_->net->bf16, impl_->net->is_training(), impl_->device);
    torch::Tensor out = impl_->net->forward(images, vector, fast.get()).to(torch::kCPU).to(torch::kFloat64).contiguous();
    const double* p = out.data_ptr<double>();
    const TargetStats& st = impl_->info.target_stats;
    result.resize(inputs.size());
    for (size_t i = 0; i < inputs.size(); ++i) {
      for (int t = 0; t < kNumTargets; ++t) result[i][t] = st.mean[t] + st.stddev[t] * p[i * kNumTargets + t];
    }
  } catch (const std::invalid_argument& e) {
    return base::InvalidArgumentError(std::string("AtomModel::PredictPacked: ") + e.what());
  } catch (const std::exception& e) {
    return internal::TorchError("AtomModel::PredictPacked", e);
  }
  return result;
}

}  // namespace posewatch::learn
