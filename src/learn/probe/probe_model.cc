// src/learn/probe/probe_model.cc — the probe's input vector, network, model file and inference.
#include "posewatch/learn/probe_model.h"

#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <utility>

#include "learn/nn/atom_net.h"  // SaveArchive, LoadArchive, TorchError
#include "learn/nn/json_fields.h"
#include "learn/probe/probe_net.h"
#include "posewatch/base/file.h"
#include "posewatch/base/range_check.h"
#include "posewatch/learn/torch_runtime.h"
#include "posewatch/monitors/monitor.h"

namespace posewatch::learn {
namespace {

using json = nlohmann::json;

constexpr const char* kFormatName = "posewatch-probe";
constexpr int kFormatVersion = 1;
constexpr const char* kMetadataKey = "posewatch_probe_metadata";

json TargetsToJson(const TargetVector& v) {
  json a = json::array();
  for (double x : v) a.push_back(std::isfinite(x) ? json(x) : json(nullptr));
  return a;
}

TargetVector TargetsFromJson(const json& a) {
  TargetVector v = NaNTargets();
  for (int i = 0; i < kNumTargets && i < static_cast<int>(a.size()); ++i) {
    if (a[i].is_number()) v[static_cast<size_t>(i)] = a[i].get<double>();
  }
  return v;
}

}  // namespace

std::string_view ToString(ProbeInputs inputs) {
  switch (inputs) {
    case ProbeInputs::kOutputs: return "outputs";
    case ProbeInputs::kFeatures: return "features";
  }
  return "unknown";
}

base::StatusOr<ProbeInputs> ProbeInputsFromString(std::string_view name) {
  if (name == "outputs") return ProbeInputs::kOutputs;
  if (name == "features") return ProbeInputs::kFeatures;
  return base::InvalidArgumentError("probe inputs '" + std::string(name) + "' is not one of outputs, features");
}

base::Status ProbeArchitecture::Validate() const {
  for (size_t i = 0; i < hidden.size(); ++i) {
    POSEWATCH_RETURN_IF_ERROR(
        base::CheckIntRange("ProbeArchitecture", "hidden[" + std::to_string(i) + "]", hidden[i], 1, 8192));
  }
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange("ProbeArchitecture", "dropout", dropout, 0.0, 0.9));
  POSEWATCH_RETURN_IF_ERROR(base::CheckIntRange("ProbeArchitecture", "num_betas", num_betas, 1, 300));
  POSEWATCH_RETURN_IF_ERROR(base::CheckIntRange("ProbeArchitecture", "num_features", num_features, 0, 1 << 20));
  if (inputs == ProbeInputs::kFeatures && num_features == 0) {
    return base::InvalidArgumentError("ProbeArchitecture.num_features: a features probe needs F > 0, found 0");
  }
  return base::Status::Ok();
}

base::Status BuildProbeVector(const ProbeArchitecture& arch, const ProbeInput& in, float* out) {
  if (in.joints_h36m.rows() != 17 || in.joints_h36m.cols() != 3) {
    return base::InvalidArgumentError("probe input: joints_h36m: expected [17,3], found [" +
                                      std::to_string(in.joints_h36m.rows()) + "," +
                                      std::to_string(in.joints_h36m.cols()) + "]");
  }
  if (arch.inputs == ProbeInputs::kFeatures && static_cast<int>(in.features.size()) != arch.num_features) {
    return base::InvalidArgumentError(
        in.features.empty()
            ? std::string("probe input: no pred_features (this white-box probe reads the estimator's features: "
                          "write predictions with `posewatch estimate` or `synth --estimator` of posewatch-hmr)")
            : "probe input: pred_features: expected " + std::to_string(arch.num_features) + " values, found " +
                  std::to_string(in.features.size()));
  }
  float* p = out;
  for (int j = 0; j < 24; ++j) {
    const Eigen::Matrix3f& R = in.rotmat[static_cast<size_t>(j)];
    for (int c = 0; c < 2; ++c) {
      for (int r = 0; r < 3; ++r) *p++ = R(r, c);
    }
  }
  for (int b = 0; b < arch.num_betas; ++b) {
    *p++ = b < static_cast<int>(in.betas.size()) ? in.betas[static_cast<size_t>(b)] : 0.f;
  }
  for (float c : in.camera) *p++ = c;
  for (int j = 0; j < 17; ++j) {
    for (int c = 0; c < 3; ++c) *p++ = in.joints_h36m(j, c);
  }
  if (arch.inputs == ProbeInputs::kFeatures) p = std::copy(in.features.begin(), in.features.end(), p);
  if (arch.motion) p = std::copy(in.motion.begin(), in.motion.end(), p);
  for (float* q = out; q < p; ++q) {
    if (!std::isfinite(*q)) {
      return base::InvalidArgumentError("probe input: value " + std::to_string(q - out) + " is not finite");
    }
  }
  return base::Status::Ok();
}

base::StatusOr<ProbeInput> ProbeInputFromFrame(const monitors::PreparedFrame& frame, const ProbeArchitecture& arch) {
  if (frame.frame == nullptr) return base::InvalidArgumentError("probe: no frame");
  if (!frame.mesh_ok || frame.joints_h36m.rows() != 17) {
    return base::InvalidArgumentError("probe: no valid mesh (" + frame.reason + ")");
  }
  if (!frame.camera_ok) return base::InvalidArgumentError("probe: no usable camera (" + frame.reason + ")");
  const monitors::Frame& f = *frame.frame;
  if (!f.pred_rotmat) return base::InvalidArgumentError("probe: the frame has no pred_rotmat (the probe reads rotations)");
  ProbeInput in;
  in.rotmat = *f.pred_rotmat;
  if (f.pred_betas) in.betas = *f.pred_betas;
  in.camera = {static_cast<float>(f.pred_camera.s), static_cast<float>(f.pred_camera.tx),
               static_cast<float>(f.pred_camera.ty)};
  in.joints_h36m = frame.joints_h36m;
  if (arch.inputs == ProbeInputs::kFeatures) {
    if (!f.pred_features || f.pred_features->empty()) {
      return base::InvalidArgumentError("probe: no pred_features (a white-box probe reads the estimator's features)");
    }
    in.features = *f.pred_features;
  }
  return in;
}

double ProbeTargetTransform(Target target, double value) {
  return target == Target::kMaskIou ? value : std::log(std::max(value, 1.0));
}

double ProbeTargetInverse(Target target, double value) {
  return target == Target::kMaskIou ? value : std::exp(value);
}

std::string ProbeModelInfo::ToJson() const {
  json j;
  j["format"] = kFormatName;
  j["version"] = kFormatVersion;
  json a;
  a["inputs"] = std::string(ToString(architecture.inputs));
  a["hidden"] = architecture.hidden;
  a["dropout"] = architecture.dropout;
  a["num_betas"] = architecture.num_betas;
  a["num_features"] = architecture.num_features;
  a["motion"] = architecture.motion;
  j["architecture"] = a;
  j["input_mean"] = input_mean;
  j["input_std"] = input_std;
  j["target_mean"] = TargetsToJson(target_stats.mean);
  j["target_stddev"] = TargetsToJson(target_stats.stddev);
  j["regressor"] = regressor;
  j["body_model"] = body_model;
  j["body_model_vertices"] = body_model_vertices;
  j["estimator"] = estimator;
  j["estimator_fingerprint"] = estimator_fingerprint;
  j["features_layout"] = features_layout;
  j["dataset"] = {{"name", dataset_name}, {"path", dataset_path}, {"size", dataset_samples}};
  j["extra_datasets"] = extra_datasets;
  j["training_options"] =
      training_options_json.empty() ? json(nullptr) : json::parse(training_options_json, nullptr, false);
  j["training_summary"] =
      training_summary_json.empty() ? json(nullptr) : json::parse(training_summary_json, nullptr, false);
  return j.dump();
}

base::StatusOr<ProbeModelInfo> ProbeModelInfo::FromJson(const std::string& json_text) {
  POSEWATCH_ASSIGN_OR_RETURN(const json j, internal::ParseRecord(json_text, "probe metadata"));
  if (!j.is_object()) return base::DataLossError("probe metadata is not a JSON object");
  if (internal::JsonStringOr(j, "format", "") != kFormatName) {
    return base::DataLossError("probe metadata: key 'format' expected '" + std::string(kFormatName) + "', found " +
                               internal::JsonFound(j, "format"));
  }
  if (internal::JsonIntegerOr<int64_t>(j, "version", -1) != kFormatVersion) {
    return base::DataLossError("probe metadata: key 'version' expected " + std::to_string(kFormatVersion) +
                               ", found " + internal::JsonFound(j, "version"));
  }
  ProbeModelInfo info;
  try {
    const json& a = j.at("architecture");
    base::StatusOr<ProbeInputs> inputs = ProbeInputsFromString(a.at("inputs").get<std::string>());
    if (!inputs.ok()) return base::DataLossError("probe metadata: key 'architecture.inputs': " + inputs.status().message());
    info.architecture.inputs = *inputs;
    info.architecture.hidden = internal::JsonIntegers<int>(a.at("hidden"));
    info.architecture.dropout = a.at("dropout").get<double>();
    info.architecture.num_betas = internal::JsonInteger<int>(a.at("num_betas"));
    info.architecture.num_features = internal::JsonInteger<int>(a.at("num_features"));
    // Absent in files written before the motion cue existed: those probes read no motion.
    info.architecture.motion = a.contains("motion") && a.at("motion").get<bool>();
    info.input_mean = j.at("input_mean").get<std::vector<float>>();
    info.input_std = j.at("input_std").get<std::vector<float>>();
    info.target_stats.mean = TargetsFromJson(j.at("target_mean"));
    info.target_stats.stddev = TargetsFromJson(j.at("target_stddev"));
    info.regressor = j.at("regressor").get<std::string>();
    info.body_model = j.at("body_model").get<std::string>();
    info.body_model_vertices = internal::JsonInteger<int64_t>(j.at("body_model_vertices"));
    info.estimator = j.at("estimator").get<std::string>();
    info.estimator_fingerprint = j.at("estimator_fingerprint").get<std::string>();
    info.features_layout = j.at("features_layout").get<std::string>();
    info.dataset_name = j.at("dataset").at("name").get<std::string>();
    info.dataset_path = j.at("dataset").at("path").get<std::string>();
    info.dataset_samples = internal::JsonInteger<int64_t>(j.at("dataset").at("size"));
    info.extra_datasets = j.at("extra_datasets").get<std::vector<std::string>>();
    if (!j.at("training_options").is_null()) info.training_options_json = j.at("training_options").dump();
    if (!j.at("training_summary").is_null()) info.training_summary_json = j.at("training_summary").dump();
  } catch (const std::exception& e) {  // json::exception, or std::out_of_range from JsonInteger
    return base::DataLossError(std::string("probe metadata: ") + e.what());
  }
  base::Status arch = info.architecture.Validate();
  if (!arch.ok()) return base::DataLossError("probe metadata: " + arch.message());
  base::Status stats = info.target_stats.Validate();
  if (!stats.ok()) return base::DataLossError("probe metadata: " + stats.message());
  const size_t n = static_cast<size_t>(info.architecture.input_size());
  if (info.input_mean.size() != n || info.input_std.size() != n) {
    return base::DataLossError("probe metadata: key 'input_mean' / 'input_std': expected " + std::to_string(n) +
                               " values each, found " + std::to_string(info.input_mean.size()) + " / " +
                               std::to_string(info.input_std.size()));
  }
  for (float s : info.input_std) {
    if (!(s > 0.f) || !std::isfinite(s)) return base::DataLossError("probe metadata: key 'input_std' has a value <= 0");
  }
  return info;
}

namespace internal {

ProbeNetImpl::ProbeNetImpl(const ProbeArchitecture& architecture) : arch(architecture) {
  int64_t in = arch.input_size();
  for (size_t i = 0; i < arch.hidden.size(); ++i) {
    layers.push_back(register_module("fc" + std::to_string(i), torch::nn::Linear(in, arch.hidden[i])));
    in = arch.hidden[i];
  }
  head = register_module("head", torch::nn::Linear(in, kNumTargets));
}

torch::Tensor ProbeNetImpl::forward(torch::Tensor x) {
  for (auto& layer : layers) {
    x = torch::relu(layer->forward(x));
    if (arch.dropout > 0.0) x = torch::dropout(x, arch.dropout, is_training());
  }
  return head->forward(x);
}

std::shared_ptr<const ProbeWeights> ProbeWeights::From(ProbeNetImpl& net) {
  torch::NoGradGuard no_grad;
  auto w = std::make_shared<ProbeWeights>();
  auto add = [&](torch::nn::Linear& l) {
    const torch::Tensor W = l->weight.detach().to(torch::kCPU).to(torch::kFloat32).contiguous();
    const torch::Tensor b = l->bias.detach().to(torch::kCPU).to(torch::kFloat32).contiguous();
    w->weight.push_back(Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        W.data_ptr<float>(), W.size(0), W.size(1)));
    w->bias.push_back(Eigen::Map<const Eigen::VectorXf>(b.data_ptr<float>(), b.size(0)));
  };
  for (auto& l : net.layers) add(l);
  add(net.head);
  return w;
}

Eigen::MatrixXf ProbeWeights::Forward(const Eigen::MatrixXf& x) const {
  Eigen::MatrixXf h = x;
  for (size_t k = 0; k < weight.size(); ++k) {
    Eigen::MatrixXf y = weight[k] * h;
    y.colwise() += bias[k];
    if (k + 1 < weight.size()) y = y.cwiseMax(0.f);  // dropout is the identity at inference
    h = std::move(y);
  }
  return h;
}

}  // namespace internal

ProbeModel::ProbeModel(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
ProbeModel::ProbeModel(ProbeModel&&) noexcept = default;
ProbeModel& ProbeModel::operator=(ProbeModel&&) noexcept = default;
ProbeModel::~ProbeModel() = default;

const ProbeModelInfo& ProbeModel::info() const { return impl_->info; }
ProbeModelInfo& ProbeModel::mutable_info() { return impl_->info; }

int64_t ProbeModel::NumParameters() const {
  int64_t n = 0;
  for (const auto& p : impl_->net->parameters()) n += p.numel();
  return n;
}

base::StatusOr<ProbeModel> ProbeModel::Create(const ProbeModelInfo& info, uint64_t seed) {
  POSEWATCH_RETURN_IF_ERROR(info.architecture.Validate());
  POSEWATCH_RETURN_IF_ERROR(info.target_stats.Validate());
  const size_t n = static_cast<size_t>(info.architecture.input_size());
  auto impl = std::make_unique<Impl>();
  impl->info = info;
  if (impl->info.input_mean.empty()) impl->info.input_mean.assign(n, 0.f);
  if (impl->info.input_std.empty()) impl->info.input_std.assign(n, 1.f);
  if (impl->info.input_mean.size() != n || impl->info.input_std.size() != n) {
    return base::InvalidArgumentError("ProbeModelInfo.input_mean / input_std: expected " + std::to_string(n) +
                                      " values each, found " + std::to_string(impl->info.input_mean.size()) + " / " +
                                      std::to_string(impl->info.input_std.size()));
  }
  EnsureTorchThreadsConfigured();
  try {
    torch::manual_seed(seed);
    impl->net = internal::ProbeNet(info.architecture);
    impl->net->eval();
  } catch (const std::exception& e) {
    return internal::TorchError("ProbeModel::Create", e);
  }
  return ProbeModel(std::move(impl));
}

base::StatusOr<ProbeModel> ProbeModel::Load(const std::string& path) {
  if (!base::PathExists(path)) return base::NotFoundError(path + ": no such probe model file");
  EnsureTorchThreadsConfigured();
  torch::serialize::InputArchive archive;
  POSEWATCH_ASSIGN_OR_RETURN(const std::string meta,
                             internal::LoadArchive(path, torch::Device(torch::kCPU), kMetadataKey,
                                                   "a posewatch probe model", &archive));
  base::StatusOr<ProbeModelInfo> info = ProbeModelInfo::FromJson(meta);
  if (!info.ok()) return info.status().WithContext(path);
  auto impl = std::make_unique<Impl>();
  impl->info = std::move(info).value();
  try {
    torch::manual_seed(0);
    impl->net = internal::ProbeNet(impl->info.architecture);
    impl->net->load(archive);
    impl->net->eval();
  } catch (const std::exception& e) {
    return base::DataLossError(path + ": weights do not match the recorded probe architecture: " +
                               internal::TorchError("", e).message());
  }
  return ProbeModel(std::move(impl));
}

bool ProbeModel::IsProbeFile(const std::string& path) {
  if (!base::PathExists(path)) return false;
  torch::serialize::InputArchive archive;
  return internal::LoadArchive(path, torch::Device(torch::kCPU), kMetadataKey, "a posewatch probe model", &archive)
      .ok();
}

base::Status ProbeModel::Save(const std::string& path) const {
  return internal::SaveArchive(*impl_->net, kMetadataKey, impl_->info.ToJson(), path, "the probe");
}

base::StatusOr<std::vector<TargetVector>> ProbeModel::PredictVectors(const std::vector<float>& vectors,
                                                                      int64_t n) const {
  const ProbeModelInfo& info = impl_->info;
  const int64_t D = info.architecture.input_size();
  if (static_cast<int64_t>(vectors.size()) != n * D) {
    return base::InvalidArgumentError("probe: expected " + std::to_string(n) + " x " + std::to_string(D) +
                                      " values, found " + std::to_string(vectors.size()));
  }
  std::vector<TargetVector> out(static_cast<size_t>(n), NaNTargets());
  if (n == 0) return out;
  std::vector<float> z(vectors.size());
  for (int64_t i = 0; i < n; ++i) {
    for (int64_t d = 0; d < D; ++d) {
      const size_t k = static_cast<size_t>(i * D + d);
      z[k] = (vectors[k] - info.input_mean[static_cast<size_t>(d)]) / info.input_std[static_cast<size_t>(d)];
    }
  }
  try {
    std::shared_ptr<const internal::ProbeWeights> w;
    {
      std::lock_guard<std::mutex> lock(impl_->weights_mutex);
      const int64_t version = internal::StateVersion(*impl_->net);
      if (impl_->weights == nullptr || impl_->weights_version != version) {
        impl_->weights = internal::ProbeWeights::From(*impl_->net);
        impl_->weights_version = version;
      }
      w = impl_->weights;
    }
    const Eigen::MatrixXf y = w->Forward(Eigen::Map<const Eigen::MatrixXf>(z.data(), D, n));
    for (int64_t i = 0; i < n; ++i) {
      for (int t = 0; t < kNumTargets; ++t) {
        const size_t u = static_cast<size_t>(t);
        const double v = y(t, i) * info.target_stats.stddev[u] + info.target_stats.mean[u];
        out[static_cast<size_t>(i)][u] = ProbeTargetInverse(static_cast<Target>(t), v);
      }
    }
  } catch (const std::exception& e) {
    return internal::TorchError("ProbeModel::Predict", e);
  }
  return out;
}

base::StatusOr<std::vector<TargetVector>> ProbeModel::Predict(const std::vector<ProbeInput>& inputs) const {
  const ProbeArchitecture& arch = impl_->info.architecture;
  const int64_t D = arch.input_size();
  std::vector<float> v(inputs.size() * static_cast<size_t>(D));
  for (size_t i = 0; i < inputs.size(); ++i) {
    POSEWATCH_RETURN_IF_ERROR(BuildProbeVector(arch, inputs[i], v.data() + i * static_cast<size_t>(D)));
  }
  return PredictVectors(v, static_cast<int64_t>(inputs.size()));
}

}  // namespace posewatch::learn
