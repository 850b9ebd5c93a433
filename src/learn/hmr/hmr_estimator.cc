// src/learn/hmr/hmr_estimator.cc — posewatch-hmr: architecture, model file, network and inference.
#include "posewatch/learn/hmr_estimator.h"

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <utility>

#include "learn/hmr/hmr_net.h"
#include "learn/nn/autocast.h"
#include "learn/nn/json_fields.h"
#include "posewatch/base/file.h"
#include "posewatch/base/threads.h"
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
    base::StatusOr<Backbone> backbone = BackboneFromString(a.at("backbone").get<std::string>());
    if (!backbone.ok()) return base::DataLossError("model metadata: key 'architecture.backbone': " + backbone.status().message());
    info.architecture.backbone = *backbone;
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

std::vector<torch::Tensor> HmrNetImpl::forward(torch::Tensor images, const FastEncoder* fast, torch::Tensor* pooled,
                                               const Bf16Regressor* regressor) {
  static const float kMean[3] = {0.485f, 0.456f, 0.406f};
  static const float kStd[3] = {0.229f, 0.224f, 0.225f};
  const torch::Tensor mean = torch::tensor({kMean[0], kMean[1], kMean[2]}, images.options()).reshape({1, 3, 1, 1});
  const torch::Tensor std = torch::tensor({kStd[0], kStd[1], kStd[2]}, images.options()).reshape({1, 3, 1, 1});
  const torch::Tensor x = (images - mean) / std;
  torch::Tensor features;
  if (fast != nullptr) {
    features = fast->forward(x);
  } else {
    internal::ScopedAutocast autocast(bf16);
    features = encoder->forward(x);
  }
  features = features.to(torch::kFloat32);  // the same tensor in fp32
  if (pooled != nullptr) *pooled = features;
  torch::Tensor params = mean_params.expand({images.size(0), mean_params.size(1)});
  // bf16 without an inference copy (training): the hidden layers run in bf16 as Bf16Regressor's do, on weights
  // cast once per forward for the three iterations; the casts are on the tape, so the float32 weights get the
  // gradients. The decoder and the parameters it updates stay float32.
  Bf16Regressor cast;
  if (bf16 && regressor == nullptr) {
    cast.w1 = fc1->weight.to(torch::kBFloat16);
    cast.b1 = fc1->bias.to(torch::kBFloat16);
    cast.w2 = fc2->weight.to(torch::kBFloat16);
    cast.b2 = fc2->bias.to(torch::kBFloat16);
    regressor = &cast;
  }
  std::vector<torch::Tensor> out;
  for (int it = 0; it < arch.iterations; ++it) {
    torch::Tensor h;
    if (regressor != nullptr) {
      h = regressor->Hidden(features, params);
    } else {
      h = torch::relu(fc1->forward(torch::cat({features, params}, 1)));
      h = torch::relu(fc2->forward(h));
    }
    params = params + decoder->forward(h);
    out.push_back(params);
  }
  return out;
}

std::shared_ptr<const Bf16Regressor> Bf16Regressor::Build(HmrNetImpl& net) {
  torch::NoGradGuard no_grad;
  auto r = std::make_shared<Bf16Regressor>();
  r->w1 = net.fc1->weight.detach().to(torch::kBFloat16).contiguous();
  r->b1 = net.fc1->bias.detach().to(torch::kBFloat16).contiguous();
  r->w2 = net.fc2->weight.detach().to(torch::kBFloat16).contiguous();
  r->b2 = net.fc2->bias.detach().to(torch::kBFloat16).contiguous();
  return r;
}

torch::Tensor Bf16Regressor::Hidden(const torch::Tensor& features, const torch::Tensor& params) const {
  const torch::Tensor x = torch::cat({features, params}, 1).to(torch::kBFloat16);
  const torch::Tensor h = torch::relu(torch::nn::functional::linear(x, w1, b1));
  return torch::relu(torch::nn::functional::linear(h, w2, b2)).to(torch::kFloat32);
}

void PackRgb(const cv::Mat& crop_bgr, int size, uint8_t* out, bool interleaved) {
  cv::Mat resized;
  if (crop_bgr.cols == size && crop_bgr.rows == size) {
    resized = crop_bgr;
  } else {
    cv::resize(crop_bgr, resized, cv::Size(size, size), 0, 0, crop_bgr.cols > size ? cv::INTER_AREA : cv::INTER_LINEAR);
  }
  if (interleaved) {
    cv::Mat rgb(size, size, CV_8UC3, out);
    cv::cvtColor(resized, rgb, cv::COLOR_BGR2RGB);
    return;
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
    impl->net->bf16 = ResolvePrecision(options.precision) == Precision::kBf16;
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

void HmrEstimator::set_precision(Precision precision) {
  impl_->net->bf16 = ResolvePrecision(precision) == Precision::kBf16;
}

Precision HmrEstimator::precision() const { return impl_->net->bf16 ? Precision::kBf16 : Precision::kFp32; }

int64_t HmrEstimator::NumParameters() const {
  int64_t n = 0;
  for (const auto& p : impl_->net->parameters()) n += p.numel();
  return n;
}

namespace {

// SMPL's left/right joint pairs (the built-in model has SMPL's tree and order): what a horizontally mirrored
// image turns each joint into.
constexpr std::array<int, 24> kMirrorJoint = {0,  2,  1,  3,  5,  4,  6,  8,  7,  9,  11, 10,
                                              12, 14, 13, 15, 17, 16, 19, 18, 21, 20, 23, 22};

double AngleDeg(const Eigen::Matrix3f& a, const Eigen::Matrix3f& b) {
  const double c = std::clamp((static_cast<double>((a.transpose() * b).trace()) - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c) * 180.0 / body::kPi;
}

body::RotationSet RotationsOf(const float* p) {
  body::RotationSet r;
  for (int j = 0; j < 24; ++j) {
    Eigen::Matrix<float, 6, 1> six;
    for (int q = 0; q < 6; ++q) six(q) = p[6 * j + q];
    r[static_cast<size_t>(j)] = body::SixDToMatrix(six);
  }
  return r;
}

// How far the network's answer for the mirrored crop, mirrored back, is from its answer for the crop. A network
// sure of a body's pose gives the mirror image of its answer; one that cannot tell front from back (its dominant
// failure) often gives another global orientation.
void FlipBlock(const body::RotationSet& r, const float* p, const float* pf, int nb, int64_t P, float* out) {
  const body::RotationSet rf = RotationsOf(pf);
  const Eigen::Matrix3f M = Eigen::Vector3f(-1.f, 1.f, 1.f).asDiagonal();
  double local_sum = 0.0, local_max = 0.0;
  Eigen::Matrix3f global_back;
  for (int j = 0; j < 24; ++j) {
    const Eigen::Matrix3f back = M * rf[static_cast<size_t>(kMirrorJoint[static_cast<size_t>(j)])] * M;
    const double a = AngleDeg(r[static_cast<size_t>(j)], back);
    if (j == 0) {
      out[0] = static_cast<float>(a);
      global_back = back;
    } else {
      local_sum += a;
      local_max = std::max(local_max, a);
    }
  }
  out[1] = static_cast<float>(local_sum / 23.0);
  out[2] = static_cast<float>(local_max);
  double db = 0.0;
  for (int b = 0; b < nb; ++b) db += std::pow(static_cast<double>(p[internal::kRot6dSize + b] - pf[internal::kRot6dSize + b]), 2);
  out[3] = static_cast<float>(std::sqrt(db));
  out[4] = p[P - 3] - pf[P - 3];
  out[5] = p[P - 2] + pf[P - 2];  // tx mirrors to -tx
  out[6] = p[P - 1] - pf[P - 1];
  // The relative global rotation (crop answer -> mirrored answer), 6-D: which way the two disagree.
  const Eigen::Matrix3f rel = r[0].transpose() * global_back;
  for (int c = 0; c < 2; ++c) {
    for (int q = 0; q < 3; ++q) out[7 + 3 * c + q] = rel(q, c);
  }
}


// The crops of the requests the network can run (the others get their reason), packed as its input: the crops,
// then, for the flip features, their mirror images. Cropping and packing run in parallel over the requests: at
// batch 32 they are a fifth of the call, and nothing else runs on the cores meanwhile.
struct PackedBatch {
  std::vector<size_t> rows;     // the request of each packed crop
  std::vector<uint8_t> pixels;  // [passes * rows, 3, S, S]
  int size = 0;                 // S
};

PackedBatch PackRequests(const std::vector<estimator::EstimateRequest>& requests, int crop_size, int S,
                         bool mirrored, std::vector<estimator::Estimate>* result) {
  auto runnable = [](const estimator::EstimateRequest& r) {
    return !r.image.empty() && r.image.type() == CV_8UC3 && r.box.IsValid();
  };
  std::vector<cv::Mat> crops(requests.size());
  base::ParallelFor(static_cast<int64_t>(requests.size()), [&](int64_t i) {
    const estimator::EstimateRequest& r = requests[static_cast<size_t>(i)];
    if (runnable(r)) crops[static_cast<size_t>(i)] = render::CropImage(r.image, r.box, crop_size);
  });
  PackedBatch b;
  b.size = S;
  for (size_t i = 0; i < requests.size(); ++i) {
    const estimator::EstimateRequest& r = requests[i];
    std::string& reason = (*result)[i].reason;
    if (r.image.empty() || r.image.type() != CV_8UC3) {
      reason = r.image.empty() ? "empty image" : "image is not 8-bit BGR (CV_8UC3)";
    } else if (!r.box.IsValid()) {
      reason = "invalid box (center/scale not finite or scale <= 0)";
    } else if (crops[i].empty()) {
      reason = "the box's crop window is empty";
    } else {
      b.rows.push_back(i);
    }
  }
  const int64_t n = static_cast<int64_t>(b.rows.size());
  const int64_t image = 3 * static_cast<int64_t>(S) * S;
  b.pixels.resize(static_cast<size_t>((mirrored ? 2 : 1) * n * image));
  base::ParallelFor(n, [&](int64_t k) {
    const cv::Mat& crop = crops[b.rows[static_cast<size_t>(k)]];
    internal::PackRgb(crop, S, b.pixels.data() + k * image);
    if (!mirrored) return;
    cv::Mat flipped;
    cv::flip(crop, flipped, 1);
    internal::PackRgb(flipped, S, b.pixels.data() + (n + k) * image);
  });
  return b;
}

// What one network call returns, per pass row: the parameters after each iteration, and the pooled features of
// the first pass.
struct NetworkOutputs {
  std::vector<std::vector<float>> iterations;
  std::vector<float> pooled;
  int64_t feature_dim = 0;
};

// The network over the packed batch: its fast inference copies on CPU (the encoder, and the regressor in bf16).
// Throws what LibTorch throws.
NetworkOutputs RunNetwork(HmrEstimator::Impl& impl, const PackedBatch& batch, int64_t passes) {
  c10::InferenceMode guard;
  internal::HmrNetImpl& net = *impl.net;
  const std::shared_ptr<const internal::FastEncoder> fast =
      impl.fast.ForInference(*net.encoder, net.bf16, net.is_training(), impl.device);
  const std::shared_ptr<const internal::Bf16Regressor> regressor =
      net.bf16 ? impl.regressor.ForInference(net, true, net.is_training(), impl.device,
                                             [&] { return internal::Bf16Regressor::Build(net); })
               : nullptr;
  const int64_t n = static_cast<int64_t>(batch.rows.size());
  const int S = batch.size;
  const torch::Tensor px =
      torch::from_blob(const_cast<uint8_t*>(batch.pixels.data()), {passes * n, 3, S, S}, torch::kUInt8);
  const torch::Tensor x = internal::ImagesToFloat(px, impl.device);
  torch::Tensor feat;
  const std::vector<torch::Tensor> out = net.forward(x, fast.get(), &feat, regressor.get());
  NetworkOutputs o;
  for (const torch::Tensor& it : out) {
    const torch::Tensor c = it.to(torch::kCPU).contiguous();
    o.iterations.emplace_back(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
  }
  const torch::Tensor f = feat.to(torch::kCPU).to(torch::kFloat32).contiguous();
  o.feature_dim = f.size(1);
  o.pooled.assign(f.data_ptr<float>(), f.data_ptr<float>() + n * o.feature_dim);
  return o;
}

// Axis-angle pose, betas, camera and mesh of one output row `p` (the network's last iteration).
void FillEstimate(const float* p, body::RotationSet rotmat, int nb, int64_t P, geometry::Points3f vertices,
                  estimator::Estimate* e) {
  e->valid = true;
  e->rotmat = std::move(rotmat);
  for (int j = 0; j < 24; ++j) {
    const Eigen::Vector3f aa = body::MatrixToAxisAngle(e->rotmat[static_cast<size_t>(j)]);
    for (int c = 0; c < 3; ++c) e->pose[static_cast<size_t>(3 * j + c)] = aa(c);
  }
  e->betas.assign(p + internal::kRot6dSize, p + internal::kRot6dSize + nb);
  e->camera.s = p[P - 3];
  e->camera.tx = p[P - 2];
  e->camera.ty = p[P - 1];
  e->vertices = std::move(vertices);
}

// The white-box features of row k (features_layout()): pooled encoder output, each iteration's update, the flip
// block from the mirrored pass (row n + k).
void WriteFeatures(const NetworkOutputs& net, const std::vector<float>& mean, int64_t k, int64_t n,
                   const HmrArchitecture& arch, const body::RotationSet& rotmat, std::vector<float>* features) {
  const int64_t P = arch.num_parameters();
  const int64_t D = net.feature_dim;
  features->resize(static_cast<size_t>(D + arch.iterations * P + HmrEstimator::kFlipFeatures));
  float* out = features->data();
  std::copy_n(net.pooled.data() + k * D, D, out);
  out += D;
  for (int it = 0; it < arch.iterations; ++it) {
    const float* cur = net.iterations[static_cast<size_t>(it)].data() + k * P;
    const float* prev = it == 0 ? mean.data() : net.iterations[static_cast<size_t>(it - 1)].data() + k * P;
    for (int64_t q = 0; q < P; ++q) out[q] = cur[q] - prev[q];
    out += P;
  }
  const std::vector<float>& params = net.iterations.back();
  FlipBlock(rotmat, params.data() + k * P, params.data() + (n + k) * P, arch.num_betas, P, out);
}

}  // namespace

int HmrEstimator::num_features() const {
  const HmrArchitecture& a = info_.architecture;
  const int pooled = a.backbone == Backbone::kResNet50 ? 32 * a.base_width : 8 * a.base_width;
  return pooled + a.iterations * a.num_parameters() + kFlipFeatures;
}

std::string HmrEstimator::FeaturesLayout() const {
  const HmrArchitecture& a = info_.architecture;
  const int pooled = a.backbone == Backbone::kResNet50 ? 32 * a.base_width : 8 * a.base_width;
  return std::string(kHmrEstimatorName) + "/1 pooled:" + std::to_string(pooled) + " ief:" +
         std::to_string(a.iterations) + "x" + std::to_string(a.num_parameters()) + " flip:" +
         std::to_string(kFlipFeatures);
}

std::string HmrEstimator::fingerprint() const {
  // FNV-1a over every parameter and buffer, in registration order: the same weights give the same hash.
  uint64_t h = 1469598103934665603ull;
  auto mix = [&h](const torch::Tensor& t) {
    const torch::Tensor c = t.detach().to(torch::kCPU).to(torch::kFloat32).contiguous();
    const auto* b = reinterpret_cast<const unsigned char*>(c.data_ptr<float>());
    for (int64_t i = 0; i < c.numel() * 4; ++i) h = (h ^ b[i]) * 1099511628211ull;
  };
  try {
    torch::NoGradGuard no_grad;
    for (const auto& p : impl_->net->parameters()) mix(p);
    for (const auto& b : impl_->net->buffers()) mix(b);
  } catch (const std::exception&) {
    return "";
  }
  char text[17];
  std::snprintf(text, sizeof(text), "%016llx", static_cast<unsigned long long>(h));
  return text;
}

std::vector<estimator::Estimate> HmrEstimator::EstimateBatch(
    const std::vector<estimator::EstimateRequest>& requests) const {
  std::vector<estimator::Estimate> result(requests.size());
  const HmrArchitecture& arch = info_.architecture;
  const PackedBatch batch = PackRequests(requests, info_.crop_size, arch.input_size, flip_features_, &result);
  const int64_t n = static_cast<int64_t>(batch.rows.size());
  if (n == 0) return result;
  NetworkOutputs net;
  try {
    net = RunNetwork(*impl_, batch, flip_features_ ? 2 : 1);
  } catch (const std::exception& e) {
    const std::string why = internal::TorchError("HmrEstimator::EstimateBatch", e).message();
    for (size_t i : batch.rows) result[i].reason = why;
    return result;
  }
  const int64_t P = arch.num_parameters();
  const int nb = arch.num_betas;
  const std::vector<float>& params = net.iterations.back();
  // Rotations (Gram–Schmidt in double as body/rotation.h does), betas, then the meshes in one batch.
  std::vector<body::RotationSet> rotsets(static_cast<size_t>(n));
  std::vector<float> betas(static_cast<size_t>(n * nb));
  for (int64_t k = 0; k < n; ++k) {
    const float* p = params.data() + k * P;
    rotsets[static_cast<size_t>(k)] = RotationsOf(p);
    for (int b = 0; b < nb; ++b) betas[static_cast<size_t>(k * nb + b)] = p[internal::kRot6dSize + b];
  }
  std::vector<body::BodyOutput> meshes(static_cast<size_t>(n));
  const base::Status fs = body_model_->ForwardBatch(rotsets.data(), n, betas.data(), nb, meshes.data());
  const std::vector<float> mean = internal::MeanParameterVector(info_.mean, nb);
  for (int64_t k = 0; k < n; ++k) {
    estimator::Estimate& e = result[batch.rows[static_cast<size_t>(k)]];
    if (!fs.ok()) {
      e.reason = "body model: " + fs.message();
      continue;
    }
    FillEstimate(params.data() + k * P, std::move(rotsets[static_cast<size_t>(k)]), nb, P,
                 std::move(meshes[static_cast<size_t>(k)].vertices), &e);
    if (flip_features_) WriteFeatures(net, mean, k, n, arch, e.rotmat, &e.features);
  }
  return result;
}

}  // namespace posewatch::learn
