// src/learn/hmr_estimator.cc — posewatch-hmr: architecture, model file, network and inference.
#include "posewatch/learn/hmr_estimator.h"

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <utility>

#include "hmr_net.h"
#include "learn/json_fields.h"
#include "posewatch/base/file.h"
#include "posewatch/base/quote.h"
#include "posewatch/body/rotation.h"
#include "posewatch/learn/torch_runtime.h"
#include "posewatch/render/crop_image.h"

namespace posewatch::learn {
namespace {

using json = nlohmann::json;
namespace nn = torch::nn;

constexpr const char* kMetadataKey = "posewatch_hmr_metadata";
constexpr const char* kFormat = "posewatch-hmr-1";

base::Status CheckRange(const char* field, double v, double lo, double hi) {
  if (!(v >= lo && v <= hi)) {
    return base::InvalidArgumentError(std::string("HmrArchitecture.") + field + ": expected a value in [" +
                                      std::to_string(lo) + ", " + std::to_string(hi) + "], found " +
                                      std::to_string(v));
  }
  return base::Status::Ok();
}

}  // namespace

base::Status HmrArchitecture::Validate() const {
  POSEWATCH_RETURN_IF_ERROR(CheckRange("input_size", input_size, 32, 512));
  if (input_size % 32 != 0) {
    return base::InvalidArgumentError("HmrArchitecture.input_size: expected a multiple of 32, found " +
                                      std::to_string(input_size));
  }
  POSEWATCH_RETURN_IF_ERROR(CheckRange("base_width", base_width, 8, 256));
  if (base_width % 8 != 0) {
    return base::InvalidArgumentError("HmrArchitecture.base_width: expected a multiple of 8, found " +
                                      std::to_string(base_width));
  }
  POSEWATCH_RETURN_IF_ERROR(CheckRange("iterations", iterations, 1, 10));
  POSEWATCH_RETURN_IF_ERROR(CheckRange("regressor_hidden", regressor_hidden, 8, 8192));
  POSEWATCH_RETURN_IF_ERROR(CheckRange("num_betas", num_betas, 1, 300));
  return base::Status::Ok();
}

std::string HmrModelInfo::ToJson() const {
  json j;
  j["format"] = kFormat;
  j["estimator"] = std::string(kHmrEstimatorName);
  json a;
  a["backbone"] = std::string(ToString(architecture.backbone));
  a["input_size"] = architecture.input_size;
  a["base_width"] = architecture.base_width;
  a["iterations"] = architecture.iterations;
  a["regressor_hidden"] = architecture.regressor_hidden;
  a["num_betas"] = architecture.num_betas;
  j["architecture"] = a;
  json m;
  m["rot6d"] = std::vector<float>(mean.rot6d.begin(), mean.rot6d.end());
  m["betas"] = mean.betas;
  m["camera"] = std::vector<float>(mean.camera.begin(), mean.camera.end());
  j["mean"] = m;
  j["crop_size"] = crop_size;
  j["body_model"] = body_model;
  j["body_model_vertices"] = body_model_vertices;
  j["training_options"] = training_options_json.empty() ? json(nullptr) : json::parse(training_options_json, nullptr, false);
  j["training_summary"] = training_summary_json.empty() ? json(nullptr) : json::parse(training_summary_json, nullptr, false);
  return j.dump();
}

base::StatusOr<HmrModelInfo> HmrModelInfo::FromJson(const std::string& json_text) {
  POSEWATCH_ASSIGN_OR_RETURN(const json j, internal::ParseRecord(json_text, "model metadata"));
  if (!j.is_object()) return base::DataLossError("model metadata: not a JSON object");
  if (internal::JsonStringOr(j, "format", "") != kFormat) {
    return base::DataLossError("model metadata key 'format': expected '" + std::string(kFormat) + "', found " +
                               internal::JsonFound(j, "format"));
  }
  HmrModelInfo info;
  std::string key;
  try {
    key = "architecture";
    const json& a = j.at("architecture");
    POSEWATCH_ASSIGN_OR_RETURN(info.architecture.backbone, BackboneFromString(a.at("backbone").get<std::string>()));
    info.architecture.input_size = internal::JsonInteger<int>(a.at("input_size"));
    info.architecture.base_width = internal::JsonInteger<int>(a.at("base_width"));
    info.architecture.iterations = internal::JsonInteger<int>(a.at("iterations"));
    info.architecture.regressor_hidden = internal::JsonInteger<int>(a.at("regressor_hidden"));
    info.architecture.num_betas = internal::JsonInteger<int>(a.at("num_betas"));
    key = "mean";
    const json& m = j.at("mean");
    const auto rot = m.at("rot6d").get<std::vector<float>>();
    if (rot.size() != info.mean.rot6d.size()) return base::DataLossError("model metadata key 'mean.rot6d': expected 144 values");
    std::copy(rot.begin(), rot.end(), info.mean.rot6d.begin());
    info.mean.betas = m.at("betas").get<std::vector<float>>();
    const auto cam = m.at("camera").get<std::vector<float>>();
    if (cam.size() != 3) return base::DataLossError("model metadata key 'mean.camera': expected 3 values");
    std::copy(cam.begin(), cam.end(), info.mean.camera.begin());
    key = "crop_size";
    info.crop_size = internal::JsonInteger<int>(j.at("crop_size"));
    key = "body_model";
    info.body_model = j.at("body_model").get<std::string>();
    info.body_model_vertices = internal::JsonInteger<int64_t>(j.at("body_model_vertices"));
    if (j.contains("training_options") && !j["training_options"].is_null()) info.training_options_json = j["training_options"].dump();
    if (j.contains("training_summary") && !j["training_summary"].is_null()) info.training_summary_json = j["training_summary"].dump();
  } catch (const std::exception& e) {
    return base::DataLossError("model metadata key '" + key + "': " + e.what());
  }
  base::Status s = info.architecture.Validate();
  if (!s.ok()) return base::DataLossError("model metadata: " + s.message());
  if (static_cast<int>(info.mean.betas.size()) != info.architecture.num_betas) {
    return base::DataLossError("model metadata key 'mean.betas': expected " +
                               std::to_string(info.architecture.num_betas) + " values, found " +
                               std::to_string(info.mean.betas.size()));
  }
  return info;
}

namespace internal {

std::vector<float> MeanParameterVector(const HmrMeanParameters& mean, int num_betas) {
  std::vector<float> p(mean.rot6d.begin(), mean.rot6d.end());
  for (int b = 0; b < num_betas; ++b) p.push_back(b < static_cast<int>(mean.betas.size()) ? mean.betas[b] : 0.f);
  p.insert(p.end(), mean.camera.begin(), mean.camera.end());
  return p;
}

HmrNetImpl::HmrNetImpl(const HmrArchitecture& architecture, const HmrMeanParameters& mean) : arch(architecture) {
  encoder = register_module("encoder", ResNet(arch.backbone, 3, arch.base_width));
  const int64_t P = arch.num_parameters();
  const int64_t F = encoder->feature_dim;
  fc1 = register_module("fc1", nn::Linear(F + P, arch.regressor_hidden));
  fc2 = register_module("fc2", nn::Linear(arch.regressor_hidden, arch.regressor_hidden));
  decoder = register_module("decoder", nn::Linear(arch.regressor_hidden, P));
  // HMR / SPIN: the decoder starts near zero so the first iterations stay close to the mean parameters.
  torch::NoGradGuard no_grad;
  nn::init::xavier_uniform_(decoder->weight, 0.01);
  decoder->bias.zero_();
  std::vector<float> m = MeanParameterVector(mean, arch.num_betas);
  mean_params = register_buffer("mean_params", torch::tensor(m, torch::kFloat32).reshape({1, P}));
}

std::vector<torch::Tensor> HmrNetImpl::forward(torch::Tensor images, const FastEncoder* fast) {
  static const float kMean[3] = {0.485f, 0.456f, 0.406f};
  static const float kStd[3] = {0.229f, 0.224f, 0.225f};
  const torch::Tensor mean = torch::tensor({kMean[0], kMean[1], kMean[2]}, images.options()).reshape({1, 3, 1, 1});
  const torch::Tensor std = torch::tensor({kStd[0], kStd[1], kStd[2]}, images.options()).reshape({1, 3, 1, 1});
  const torch::Tensor x = (images - mean) / std;
  const torch::Tensor features = fast != nullptr ? fast->forward(x) : encoder->forward(x);
  torch::Tensor params = mean_params.expand({images.size(0), mean_params.size(1)});
  std::vector<torch::Tensor> out;
  for (int it = 0; it < arch.iterations; ++it) {
    torch::Tensor h = torch::relu(fc1->forward(torch::cat({features, params}, 1)));
    h = torch::relu(fc2->forward(h));
    params = params + decoder->forward(h);
    out.push_back(params);
  }
  return out;
}

void PackRgb(const cv::Mat& crop_bgr, int size, uint8_t* out) {
  cv::Mat resized;
  if (crop_bgr.cols == size && crop_bgr.rows == size) {
    resized = crop_bgr;
  } else {
    cv::resize(crop_bgr, resized, cv::Size(size, size), 0, 0, crop_bgr.cols > size ? cv::INTER_AREA : cv::INTER_LINEAR);
  }
  const int64_t plane = static_cast<int64_t>(size) * size;
  for (int r = 0; r < size; ++r) {
    const uint8_t* row = resized.ptr<uint8_t>(r);
    for (int c = 0; c < size; ++c) {
      const int64_t q = static_cast<int64_t>(r) * size + c;
      out[q] = row[3 * c + 2];              // R
      out[plane + q] = row[3 * c + 1];      // G
      out[2 * plane + q] = row[3 * c + 0];  // B
    }
  }
}

torch::Tensor ImagesToFloat(const torch::Tensor& pixels, const torch::Device& device) {
  torch::Tensor x = pixels.to(torch::kFloat32).div_(255.0);
  return device.is_cpu() ? x : x.to(device);
}

}  // namespace internal

HmrEstimator::HmrEstimator(HmrModelInfo info, std::shared_ptr<const body::BodyModel> model,
                           std::unique_ptr<Impl> impl)
    : info_(std::move(info)), body_model_(std::move(model)), impl_(std::move(impl)) {}

HmrEstimator::~HmrEstimator() = default;

base::StatusOr<std::unique_ptr<HmrEstimator>> HmrEstimator::Create(const HmrModelInfo& info_in,
                                                                   std::shared_ptr<const body::BodyModel> model,
                                                                   uint64_t seed) {
  POSEWATCH_RETURN_IF_ERROR(info_in.architecture.Validate());
  if (model == nullptr) return base::InvalidArgumentError("HmrEstimator::Create: no body model");
  if (info_in.architecture.num_betas > model->num_betas()) {
    return base::InvalidArgumentError("HmrArchitecture.num_betas: expected at most the body model's " +
                                      std::to_string(model->num_betas()) + ", found " +
                                      std::to_string(info_in.architecture.num_betas));
  }
  if (!model->HasRegressor("h36m")) {
    return base::InvalidArgumentError("HmrEstimator::Create: body model '" + model->name() +
                                      "' has no 'h36m' joint regressor (the training losses need it)");
  }
  EnsureTorchThreadsConfigured();
  HmrModelInfo info = info_in;
  info.mean.betas.resize(static_cast<size_t>(info.architecture.num_betas), 0.f);
  info.body_model_vertices = model->num_vertices();
  auto impl = std::make_unique<Impl>();
  try {
    torch::manual_seed(seed);
    impl->net = internal::HmrNet(info.architecture, info.mean);
    impl->net->eval();  // inference until a trainer says otherwise
    impl->body = std::make_unique<internal::TorchBody>(*model);
  } catch (const std::exception& e) {
    return internal::TorchError("HmrEstimator::Create", e);
  }
  return std::unique_ptr<HmrEstimator>(new HmrEstimator(std::move(info), std::move(model), std::move(impl)));
}

base::StatusOr<std::unique_ptr<HmrEstimator>> HmrEstimator::Load(const std::string& path,
                                                                 const LoadOptions& options) {
  POSEWATCH_RETURN_IF_ERROR(CheckDevice(options.device));
  if (!base::PathExists(path)) return base::NotFoundError(path + ": no such estimator model file");
  EnsureTorchThreadsConfigured();
  const torch::Device device(options.device);
  torch::serialize::InputArchive archive;
  POSEWATCH_ASSIGN_OR_RETURN(const std::string meta,
                             internal::LoadArchive(path, device, kMetadataKey, "a posewatch-hmr estimator model",
                                                   &archive));
  base::StatusOr<HmrModelInfo> info = HmrModelInfo::FromJson(meta);
  if (!info.ok()) return info.status().WithContext(path);
  const std::string body_path = options.body_model.empty() ? info->body_model : options.body_model;
  base::StatusOr<std::shared_ptr<const body::BodyModel>> loaded = body::BodyModel::LoadShared(body_path);
  if (!loaded.ok()) return loaded.status().WithContext(path + ": the estimator's body model");
  std::shared_ptr<const body::BodyModel> model = std::move(loaded).value();
  if (info->body_model_vertices != 0 && model->num_vertices() != info->body_model_vertices) {
    return base::InvalidArgumentError(path + ": the estimator was trained with a " +
                                      std::to_string(info->body_model_vertices) + "-vertex body model, found " +
                                      base::QuoteForMessage(body_path) + " with " +
                                      std::to_string(model->num_vertices()));
  }
  if (info->architecture.num_betas > model->num_betas()) {
    return base::InvalidArgumentError(path + ": the estimator regresses " +
                                      std::to_string(info->architecture.num_betas) + " betas, body model '" +
                                      body_path + "' has " + std::to_string(model->num_betas()));
  }
  auto impl = std::make_unique<Impl>();
  impl->device = device;
  try {
    torch::manual_seed(0);
    impl->net = internal::HmrNet(info->architecture, info->mean);
    impl->net->load(archive);
    impl->net->to(device);
    impl->net->eval();
    if (model->HasRegressor("h36m")) {
      impl->body = std::make_unique<internal::TorchBody>(*model);
      impl->body->To(device);
    }
  } catch (const std::exception& e) {
    return base::DataLossError(path + ": weights do not match the recorded architecture (" +
                               std::string(ToString(info->architecture.backbone)) + ", input " +
                               std::to_string(info->architecture.input_size) +
                               "): " + internal::TorchError("", e).message());
  }
  return std::unique_ptr<HmrEstimator>(new HmrEstimator(std::move(info).value(), std::move(model), std::move(impl)));
}

base::Status HmrEstimator::Save(const std::string& path) const {
  return internal::SaveArchive(*impl_->net, kMetadataKey, info_.ToJson(), path, "the estimator");
}

int64_t HmrEstimator::NumParameters() const {
  int64_t n = 0;
  for (const auto& p : impl_->net->parameters()) n += p.numel();
  return n;
}

std::vector<estimator::Estimate> HmrEstimator::EstimateBatch(
    const std::vector<estimator::EstimateRequest>& requests) const {
  std::vector<estimator::Estimate> result(requests.size());
  const HmrArchitecture& arch = info_.architecture;
  const int S = arch.input_size;
  const int64_t plane = static_cast<int64_t>(S) * S;
  // Pack the valid requests.
  std::vector<size_t> rows;
  std::vector<uint8_t> pixels;
  for (size_t i = 0; i < requests.size(); ++i) {
    const estimator::EstimateRequest& r = requests[i];
    if (r.image.empty() || r.image.type() != CV_8UC3) {
      result[i].reason = r.image.empty() ? "empty image" : "image is not 8-bit BGR (CV_8UC3)";
      continue;
    }
    if (!r.box.IsValid()) {
      result[i].reason = "invalid box (center/scale not finite or scale <= 0)";
      continue;
    }
    const cv::Mat crop = render::CropImage(r.image, r.box, info_.crop_size);
    if (crop.empty()) {
      result[i].reason = "the box's crop window is empty";
      continue;
    }
    rows.push_back(i);
    pixels.resize(rows.size() * 3 * plane);
    internal::PackRgb(crop, S, pixels.data() + (rows.size() - 1) * 3 * plane);
  }
  const int64_t n = static_cast<int64_t>(rows.size());
  if (n == 0) return result;
  const int64_t P = arch.num_parameters();
  const int nb = arch.num_betas;
  std::vector<float> params(static_cast<size_t>(n * P));
  try {
    c10::InferenceMode guard;
    std::shared_ptr<const internal::FastEncoder> fast;
    if (impl_->device.is_cpu() && !impl_->net->is_training()) {
      const int64_t version = internal::StateVersion(*impl_->net->encoder);
      std::lock_guard<std::mutex> lock(impl_->fast_mutex);
      if (impl_->fast == nullptr || impl_->fast_version != version) {
        impl_->fast = internal::FastEncoder::Build(*impl_->net->encoder);
        impl_->fast_version = version;
      }
      fast = impl_->fast;
    }
    const torch::Tensor px = torch::from_blob(pixels.data(), {n, 3, S, S}, torch::kUInt8);
    const torch::Tensor x = internal::ImagesToFloat(px, impl_->device);
    const torch::Tensor out = impl_->net->forward(x, fast.get()).back().to(torch::kCPU).contiguous();
    std::copy(out.data_ptr<float>(), out.data_ptr<float>() + n * P, params.begin());
  } catch (const std::exception& e) {
    const std::string why = internal::TorchError("HmrEstimator::EstimateBatch", e).message();
    for (size_t i : rows) result[i].reason = why;
    return result;
  }
  // Rotations (Gram–Schmidt in double as body/rotation.h does), axis-angle, betas, camera, mesh.
  std::vector<body::RotationSet> rotsets(static_cast<size_t>(n));
  std::vector<float> betas(static_cast<size_t>(n * nb));
  for (int64_t k = 0; k < n; ++k) {
    const float* p = params.data() + k * P;
    for (int j = 0; j < 24; ++j) {
      Eigen::Matrix<float, 6, 1> six;
      for (int q = 0; q < 6; ++q) six(q) = p[6 * j + q];
      rotsets[static_cast<size_t>(k)][static_cast<size_t>(j)] = body::SixDToMatrix(six);
    }
    for (int b = 0; b < nb; ++b) betas[static_cast<size_t>(k * nb + b)] = p[internal::kRot6dSize + b];
  }
  std::vector<body::BodyOutput> meshes(static_cast<size_t>(n));
  const base::Status fs = body_model_->ForwardBatch(rotsets.data(), n, betas.data(), nb, meshes.data());
  for (int64_t k = 0; k < n; ++k) {
    estimator::Estimate& e = result[rows[static_cast<size_t>(k)]];
    if (!fs.ok()) {
      e.reason = "body model: " + fs.message();
      continue;
    }
    const float* p = params.data() + k * P;
    e.valid = true;
    e.rotmat = rotsets[static_cast<size_t>(k)];
    for (int j = 0; j < 24; ++j) {
      const Eigen::Vector3f aa = body::MatrixToAxisAngle(e.rotmat[static_cast<size_t>(j)]);
      for (int c = 0; c < 3; ++c) e.pose[static_cast<size_t>(3 * j + c)] = aa(c);
    }
    e.betas.assign(betas.begin() + k * nb, betas.begin() + (k + 1) * nb);
    e.camera.s = p[P - 3];
    e.camera.tx = p[P - 2];
    e.camera.ty = p[P - 1];
    e.vertices = std::move(meshes[static_cast<size_t>(k)].vertices);
  }
  return result;
}

}  // namespace posewatch::learn
