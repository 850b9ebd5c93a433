// src/deploy/onnx_verify.cc — an exported file run by OpenCV's ONNX importer against LibTorch on real samples.
#include <onnx/onnx_pb.h>
#include <torch/torch.h>

#include <opencv2/dnn.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

#include "learn/hmr/hmr_net.h"
#include "learn/nn/atom_net.h"
#include "learn/nn/torch_body.h"
#include "learn/segmenter/segmenter_net.h"
#include "posewatch/base/file.h"
#include "posewatch/base/range_check.h"
#include "posewatch/data/dataset.h"
#include "posewatch/deploy/onnx_export.h"
#include "posewatch/learn/atom_dataset_source.h"
#include "posewatch/learn/probe_model.h"
#include "posewatch/render/crop_image.h"

namespace posewatch::deploy {
namespace {

using Clock = std::chrono::steady_clock;
double Ms(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); }

// One sample: the graph inputs by name and the reference outputs by name (float32, CPU, contiguous).
struct Case {
  std::map<std::string, torch::Tensor> inputs, expected;
};

// What each kind's reference run produced, and how long LibTorch took in total.
struct Cases {
  std::vector<Case> cases;
  std::vector<double> libtorch_ms;  // per case
  std::string note;
};

cv::Mat ToBlob(const torch::Tensor& t) {
  const torch::Tensor c = t.to(torch::kFloat32).contiguous();
  std::vector<int> dims(c.sizes().begin(), c.sizes().end());
  cv::Mat m(static_cast<int>(dims.size()), dims.data(), CV_32F);
  std::copy_n(c.data_ptr<float>(), c.numel(), m.ptr<float>());
  return m;
}

torch::Tensor TargetsTensor(const learn::TargetVector& v) {
  return torch::tensor({static_cast<float>(v[0]), static_cast<float>(v[1]), static_cast<float>(v[2]),
                        static_cast<float>(v[3])})
      .view({1, 4});
}

// The first samples (dataset order) whose image can be read and cropped: the crops, CxC BGR.
base::StatusOr<std::vector<cv::Mat>> Crops(const data::Dataset& ds, int crop_size, int n, std::string* note) {
  std::vector<cv::Mat> crops;
  for (int64_t i = 0; i < ds.size() && static_cast<int>(crops.size()) < n; ++i) {
    const data::Sample& s = ds.sample(i);
    const cv::Mat img = cv::imread(ds.spec().image_root + "/" + s.imgname, cv::IMREAD_COLOR);
    if (img.empty()) continue;
    cv::Mat crop = render::CropImage(img, s.crop, crop_size);
    if (!crop.empty()) crops.push_back(crop);
  }
  if (crops.empty()) {
    return base::FailedPreconditionError(ds.spec().dataset_npz + ": no sample whose image can be read and cropped");
  }
  *note = std::to_string(crops.size()) + " samples of " + ds.spec().dataset_npz + ": the " +
          std::to_string(crop_size) + " px crop of each box";
  return crops;
}

base::StatusOr<Cases> AtomCases(const std::string& path, const data::Dataset& ds, int n) {
  POSEWATCH_ASSIGN_OR_RETURN(learn::AtomModel model, learn::AtomModel::Load(path));
  model.set_precision(learn::Precision::kFp32);
  if (!ds.has_predictions()) {
    return base::FailedPreconditionError(ds.spec().dataset_npz + ": no predictions (ATOM reads the estimator's outputs)");
  }
  std::vector<int64_t> indices;
  for (int64_t i = 0; i < std::min<int64_t>(ds.size(), 2 * static_cast<int64_t>(n)); ++i) indices.push_back(i);
  POSEWATCH_ASSIGN_OR_RETURN(auto source, learn::DatasetExampleSource::Create(ds, indices, model.info().architecture,
                                                                             learn::MeshAugmentOptions{}));
  Cases out;
  const learn::AtomArchitecture& a = model.info().architecture;
  const int64_t S = a.input_size, C = a.image_channels();
  for (int64_t k = 0; k < source->size() && static_cast<int>(out.cases.size()) < n; ++k) {
    const learn::PackedInput& in = source->cached(k).input;
    Case c;
    c.inputs["image"] = torch::tensor(std::vector<float>(in.pixels.begin(), in.pixels.end())).div_(255.0).view({1, C, S, S});
    c.inputs["vector"] = torch::tensor(std::vector<float>(in.vector.begin(), in.vector.end())).view({1, -1});
    const auto t0 = Clock::now();
    POSEWATCH_ASSIGN_OR_RETURN(auto pred, model.PredictPacked({&in}));
    out.libtorch_ms.push_back(Ms(t0, Clock::now()));
    c.expected["losses"] = TargetsTensor(pred[0]);
    out.cases.push_back(std::move(c));
  }
  if (out.cases.empty()) return base::FailedPreconditionError(ds.spec().dataset_npz + ": no sample ATOM can read");
  out.note = std::to_string(out.cases.size()) + " samples of " + ds.spec().dataset_npz +
             ": ATOM's packed inputs (learn::PackInput) of the dataset's predictions";
  return out;
}

base::StatusOr<Cases> HmrCases(const std::string& path, const data::Dataset& ds, int n) {
  POSEWATCH_ASSIGN_OR_RETURN(auto estimator, learn::HmrEstimator::Load(path));
  learn::internal::HmrNetImpl& net = *learn::internal::HmrAccess::impl(*estimator).net;
  const learn::HmrArchitecture& a = estimator->info().architecture;
  const int S = a.input_size;
  const int64_t P = a.num_parameters();
  Cases out;
  POSEWATCH_ASSIGN_OR_RETURN(std::vector<cv::Mat> crops, Crops(ds, estimator->info().crop_size, n, &out.note));
  out.note += ", resized to " + std::to_string(S) + " as posewatch-hmr packs it";
  const auto fast = learn::internal::FastEncoder::Build(*net.encoder, /*bf16=*/false);
  const torch::Tensor mean = net.mean_params.detach().clone();
  std::vector<uint8_t> px(static_cast<size_t>(3 * S * S));
  for (const cv::Mat& crop : crops) {
    learn::internal::PackRgb(crop, S, px.data());
    const torch::Tensor x = torch::from_blob(px.data(), {1, 3, S, S}, torch::kUInt8).to(torch::kFloat32).div(255.0);
    Case c;
    c.inputs["image"] = x.clone();
    const auto t0 = Clock::now();
    torch::Tensor feat;
    std::vector<torch::Tensor> iters;
    {
      c10::InferenceMode guard;
      iters = net.forward(x, fast.get(), &feat);
    }
    out.libtorch_ms.push_back(Ms(t0, Clock::now()));
    const torch::Tensor p = iters.back();
    std::vector<torch::Tensor> updates;
    for (size_t it = 0; it < iters.size(); ++it) updates.push_back(iters[it] - (it == 0 ? mean : iters[it - 1]));
    c.expected["params"] = p.clone();
    c.expected["rotmat"] =
        learn::internal::SixDToRotmat(p.narrow(1, 0, learn::internal::kRot6dSize).reshape({1, 24, 6})).clone();
    c.expected["betas"] = p.narrow(1, learn::internal::kRot6dSize, a.num_betas).clone();
    c.expected["camera"] = p.narrow(1, P - 3, 3).clone();
    c.expected["updates"] = torch::cat(updates, 1);
    c.expected["features"] = feat.clone();
    out.cases.push_back(std::move(c));
  }
  return out;
}

base::StatusOr<Cases> SegmenterCases(const std::string& path, const data::Dataset& ds, int n) {
  POSEWATCH_ASSIGN_OR_RETURN(learn::SegmenterModel model, learn::SegmenterModel::Load(path));
  learn::internal::SegNetImpl& net = *learn::SegmenterAccess::impl(model).net;
  net.bf16 = false;
  const int S = model.info().architecture.input_size;
  Cases out;
  POSEWATCH_ASSIGN_OR_RETURN(std::vector<cv::Mat> crops, Crops(ds, 224, n, &out.note));
  out.note += ", RGB, resized to " + std::to_string(S) + " as the segmenter does";
  for (const cv::Mat& crop : crops) {
    cv::Mat rgb, small;
    cv::cvtColor(crop, rgb, cv::COLOR_BGR2RGB);
    cv::resize(rgb, small, cv::Size(S, S), 0, 0, cv::INTER_AREA);
    const torch::Tensor x =
        torch::from_blob(small.data, {1, S, S, 3}, torch::kUInt8).permute({0, 3, 1, 2}).to(torch::kFloat32).div(255.0).contiguous();
    Case c;
    c.inputs["image"] = x;
    const auto t0 = Clock::now();
    torch::Tensor logits;
    {
      c10::InferenceMode guard;
      logits = net.forward(x);
    }
    out.libtorch_ms.push_back(Ms(t0, Clock::now()));
    c.expected["logits"] = logits.clone();
    out.cases.push_back(std::move(c));
  }
  return out;
}

base::StatusOr<Cases> ProbeCases(const std::string& path, const data::Dataset& ds, int n) {
  POSEWATCH_ASSIGN_OR_RETURN(learn::ProbeModel model, learn::ProbeModel::Load(path));
  const learn::ProbeArchitecture& a = model.info().architecture;
  if (!ds.has_predictions()) {
    return base::FailedPreconditionError(ds.spec().dataset_npz + ": no predictions (the probe reads the estimator's outputs)");
  }
  const body::BodyModel& body = ds.body_model();
  const int64_t D = a.input_size();
  std::vector<float> row(static_cast<size_t>(D));
  Cases out;
  std::string first_error;
  for (int64_t i = 0; i < ds.size() && static_cast<int>(out.cases.size()) < n; ++i) {
    base::StatusOr<data::Prediction> p = ds.prediction(i);
    if (!p.ok() || !p->rotmat || !std::isfinite(p->camera.s)) continue;
    learn::ProbeInput in;
    in.rotmat = *p->rotmat;
    if (p->betas) in.betas = *p->betas;
    in.camera = {static_cast<float>(p->camera.s), static_cast<float>(p->camera.tx), static_cast<float>(p->camera.ty)};
    base::StatusOr<geometry::Points3f> j17 = body.Regress("h36m", p->vertices);
    if (!j17.ok()) return j17.status().WithContext(ds.spec().dataset_npz);
    in.joints_h36m = std::move(*j17);
    const Eigen::RowVector3f pelvis = in.joints_h36m.row(0);
    in.joints_h36m.rowwise() -= pelvis;
    if (p->features) in.features = std::move(*p->features);
    // The motion cue needs the track's history: "not judged" (zeros) here, a legal input the probe was trained on.
    if (base::Status s = learn::BuildProbeVector(a, in, row.data()); !s.ok()) {
      if (first_error.empty()) first_error = s.message();
      continue;
    }
    Case c;
    c.inputs["vector"] = torch::tensor(row).view({1, D});
    const auto t0 = Clock::now();
    POSEWATCH_ASSIGN_OR_RETURN(auto pred, model.PredictVectors(row, 1));
    out.libtorch_ms.push_back(Ms(t0, Clock::now()));
    c.expected["losses"] = TargetsTensor(pred[0]);
    out.cases.push_back(std::move(c));
  }
  if (out.cases.empty()) {
    return base::FailedPreconditionError(ds.spec().predictions + ": no output the probe can read" +
                                         (first_error.empty() ? std::string() : " (" + first_error + ")"));
  }
  out.note = std::to_string(out.cases.size()) + " outputs of " + ds.spec().predictions +
             " as the probe's vectors (motion cue: not judged)";
  return out;
}

// The ONNX file's "posewatch.kind" metadata value ("" when absent).
base::StatusOr<std::string> OnnxKind(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return base::NotFoundError(path + ": no such ONNX file");
  ::onnx::ModelProto m;
  if (!m.ParseFromIstream(&f)) return base::DataLossError(path + ": not an ONNX model (protobuf parse failed)");
  for (const auto& p : m.metadata_props()) {
    if (p.key() == "posewatch.kind") return p.value();
  }
  return std::string();
}

}  // namespace

base::Status OnnxVerifyRequest::Validate() const {
  if (model_path.empty()) return base::InvalidArgumentError("OnnxVerifyRequest.model_path: expected a file, found ''");
  if (onnx_path.empty()) return base::InvalidArgumentError("OnnxVerifyRequest.onnx_path: expected a file, found ''");
  if (data_dir.empty()) {
    return base::InvalidArgumentError("OnnxVerifyRequest.data_dir: expected a dataset folder (--data), found ''");
  }
  return base::CheckIntRange("OnnxVerifyRequest", "samples", samples, 1, 100000);
}

base::StatusOr<OnnxVerifyResult> VerifyOnnx(const OnnxVerifyRequest& request) {
  POSEWATCH_RETURN_IF_ERROR(request.Validate());
  POSEWATCH_ASSIGN_OR_RETURN(const ModelKind kind, DetectModelKind(request.model_path));
  POSEWATCH_ASSIGN_OR_RETURN(const std::string onnx_kind, OnnxKind(request.onnx_path));
  if (onnx_kind != ToString(kind)) {
    return base::InvalidArgumentError(request.onnx_path + ": metadata 'posewatch.kind': expected '" + ToString(kind) +
                                      "' (the kind of " + request.model_path + "), found '" + onnx_kind + "'");
  }
  POSEWATCH_ASSIGN_OR_RETURN(data::Dataset ds, data::Dataset::Open(request.data_dir));
  Cases cases;
  try {
    torch::NoGradGuard no_grad;
    switch (kind) {
      case ModelKind::kAtom: { POSEWATCH_ASSIGN_OR_RETURN(cases, AtomCases(request.model_path, ds, request.samples)); break; }
      case ModelKind::kHmr: { POSEWATCH_ASSIGN_OR_RETURN(cases, HmrCases(request.model_path, ds, request.samples)); break; }
      case ModelKind::kSegmenter: {
        POSEWATCH_ASSIGN_OR_RETURN(cases, SegmenterCases(request.model_path, ds, request.samples));
        break;
      }
      case ModelKind::kProbe: { POSEWATCH_ASSIGN_OR_RETURN(cases, ProbeCases(request.model_path, ds, request.samples)); break; }
    }
  } catch (const std::exception& e) {
    return base::InternalError(request.model_path + ": the LibTorch reference run: " + e.what());
  }
  OnnxVerifyResult result;
  result.kind = kind;
  result.samples = static_cast<int64_t>(cases.cases.size());
  result.inputs_note = cases.note;
  std::vector<std::string> names;
  for (const auto& [name, t] : cases.cases.front().expected) names.push_back(name);
  for (const std::string& name : names) result.outputs.push_back({name, 0.0, 0.0});
  double opencv_ms = 0.0;
  try {
    cv::dnn::Net net = cv::dnn::readNetFromONNX(request.onnx_path);
    net.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
    net.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
    std::vector<cv::String> out_names(names.begin(), names.end());
    for (size_t k = 0; k <= cases.cases.size(); ++k) {
      const Case& c = cases.cases[k == 0 ? 0 : k - 1];  // pass 0: warm-up, not counted
      for (const auto& [name, t] : c.inputs) net.setInput(ToBlob(t), name);
      std::vector<cv::Mat> outs;
      const auto t0 = Clock::now();
      net.forward(outs, out_names);
      if (k == 0) continue;
      opencv_ms += Ms(t0, Clock::now());
      for (size_t o = 0; o < names.size(); ++o) {
        const torch::Tensor ref = c.expected.at(names[o]).to(torch::kFloat32).contiguous();
        if (static_cast<int64_t>(outs[o].total()) != ref.numel()) {
          return base::InternalError(request.onnx_path + ": output '" + names[o] + "' has " +
                                     std::to_string(outs[o].total()) + " values under OpenCV, expected " +
                                     std::to_string(ref.numel()));
        }
        const float* a = outs[o].ptr<float>();
        const float* b = ref.data_ptr<float>();
        double max_abs = 0.0, scale = 0.0;
        for (int64_t q = 0; q < ref.numel(); ++q) {
          max_abs = std::max(max_abs, std::abs(static_cast<double>(a[q]) - b[q]));
          scale = std::max(scale, std::abs(static_cast<double>(b[q])));
        }
        if (!std::isfinite(max_abs)) max_abs = std::numeric_limits<double>::infinity();
        OnnxOutputDiff& d = result.outputs[o];
        d.max_abs = std::max(d.max_abs, max_abs);
        d.max_relative = std::max(d.max_relative, scale > 0 ? max_abs / scale : max_abs);
      }
    }
  } catch (const cv::Exception& e) {
    return base::InternalError(request.onnx_path + ": OpenCV's ONNX importer: " + e.what());
  }
  for (const OnnxOutputDiff& d : result.outputs) result.max_relative = std::max(result.max_relative, d.max_relative);
  result.opencv_ms = opencv_ms / static_cast<double>(result.samples);
  // The first LibTorch call builds the folded encoder and warms the allocator: left out like OpenCV's warm-up.
  const size_t skip = cases.libtorch_ms.size() > 1 ? 1 : 0;
  double total = 0.0;
  for (size_t k = skip; k < cases.libtorch_ms.size(); ++k) total += cases.libtorch_ms[k];
  result.libtorch_ms = total / static_cast<double>(cases.libtorch_ms.size() - skip);
  return result;
}

}  // namespace posewatch::deploy
