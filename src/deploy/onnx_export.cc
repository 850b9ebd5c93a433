// src/deploy/onnx_export.cc — the kind of a model file, each kind's graph and metadata, the checked atomic write.
#include "posewatch/deploy/onnx_export.h"

#include <onnx/checker.h>
#include <onnx/onnx_pb.h>
#include <onnx/shape_inference/implementation.h>
#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <sstream>

#include "deploy/onnx_graph.h"
#include "learn/hmr/hmr_net.h"
#include "learn/nn/atom_net.h"
#include "learn/probe/probe_net.h"
#include "learn/segmenter/segmenter_net.h"
#include "posewatch/base/file.h"
#include "posewatch/base/version.h"
#include "posewatch/io/npy.h"

namespace posewatch::deploy {
namespace {

using internal::Attr;
using internal::GraphBuilder;
using json = nlohmann::json;

// The metadata key each kind's LibTorch archive carries its record under.
struct KindKey {
  ModelKind kind;
  const char* key;
};
constexpr KindKey kKindKeys[] = {{ModelKind::kAtom, "posewatch_metadata"},
                                 {ModelKind::kHmr, "posewatch_hmr_metadata"},
                                 {ModelKind::kSegmenter, "posewatch_segmenter_metadata"},
                                 {ModelKind::kProbe, "posewatch_probe_metadata"}};

// A graph under construction with its interface and metadata.
struct Export {
  ::onnx::ModelProto model;
  GraphBuilder graph{model.mutable_graph()};
  OnnxExportResult result;
  void Input(const std::string& name, const std::vector<int64_t>& shape, const std::string& meaning) {
    graph.Input(name, shape);
    result.inputs.push_back({name, shape, meaning});
  }
  void Output(const std::string& name, const std::string& value, const std::vector<int64_t>& shape,
              const std::string& meaning) {
    graph.Output(name, value, shape);
    result.outputs.push_back({name, shape, meaning});
  }
  void Meta(const std::string& key, const std::string& value) { result.metadata.emplace_back("posewatch." + key, value); }
};

const char kCropRule[] =
    "GraphCMR's crop (posewatch render::CropImage): the square window of side 200*scale px centred on the box "
    "centre (the dataset's center/scale), cut from the BGR frame and resampled to CxC (cv::INTER_AREA when the "
    "window is larger than C, else cv::INTER_LINEAR; outside the frame = 0)";

// mean + stddev * y for the network's standardised outputs y [1,4].
std::string Destandardise(GraphBuilder& g, const std::string& y, const learn::TargetStats& stats) {
  std::vector<float> mean, stddev;
  for (int t = 0; t < learn::kNumTargets; ++t) {
    mean.push_back(static_cast<float>(stats.mean[t]));
    stddev.push_back(static_cast<float>(stats.stddev[t]));
  }
  return g.Op("Add", {g.Op("Mul", {y, g.Constant("target_std", stddev, {1, 4})}), g.Constant("target_mean", mean, {1, 4})});
}

// ATOM: (image [1,C,S,S], vector [1,54]) -> the four losses in their units.
void BuildAtom(learn::AtomModel& model, Export* ex) {
  learn::internal::AtomNetImpl& net = *learn::internal::AtomModelAccess::impl(model).net;
  const learn::AtomModelInfo& info = model.info();
  const learn::AtomArchitecture& a = info.architecture;
  const int64_t S = a.input_size, C = a.image_channels();
  ex->Input("image", {1, C, S, S},
            C == 2 ? "channel 0: the grey crop, channel 1: the predicted silhouette's coverage; float in [0, 1]"
                   : "the grey crop; float in [0, 1]");
  ex->Input("vector", {1, learn::kNumVectorInputs},
            "the predicted H36M-17 joints [17,3] row-major (m, pelvis-centred, camera frame: x right, y down, z "
            "forward), then the weak-perspective camera s, tx, ty");
  GraphBuilder& g = ex->graph;
  // Grey: single-channel ImageNet statistics; silhouette {0,1} -> {-1,1} written as (m - 0.5) / 0.5.
  const torch::Tensor mean = C == 2 ? torch::tensor({0.45f, 0.5f}) : torch::tensor({0.45f});
  const torch::Tensor stddev = C == 2 ? torch::tensor({0.225f, 0.5f}) : torch::tensor({0.225f});
  std::string x = g.Standardise("image", mean.view({1, C, 1, 1}), stddev.view({1, C, 1, 1}), "image_norm");
  const std::string features = g.ResNet(x, *net.encoder);
  std::string v = a.use_joints ? std::string("vector")
                               : g.Slice("vector", learn::kNumJointValues, learn::kNumVectorInputs, 1);
  {
    torch::NoGradGuard no_grad;
    auto& bn = *net.vector_bn;
    const torch::Tensor scale = bn.weight / torch::sqrt(bn.running_var + bn.options.eps());
    v = g.Op("Add", {g.Op("Mul", {g.Op("Sub", {v, g.Constant("vector_bn_mean", bn.running_mean.view({1, -1}))}),
                                  g.Constant("vector_bn_scale", scale.view({1, -1}))}),
                     g.Constant("vector_bn_bias", bn.bias.view({1, -1}))});
  }
  std::string h = g.Op("Concat", {features, v}, {Attr::Int("axis", 1)});
  int layer = 0;
  for (const auto& m : net.head->children()) {
    if (auto lin = std::dynamic_pointer_cast<torch::nn::LinearImpl>(m)) {
      h = g.Linear(h, lin->weight, lin->bias, "head" + std::to_string(layer++));
    } else {
      h = g.Relu(h);
    }
  }
  const std::string losses = Destandardise(g, h, info.target_stats);
  ex->Output("losses", losses, {1, 4}, "mask_iou (0..1), mpjpe_mm, rec_mm, shape_mm");

  ex->Meta("input_size", std::to_string(S));
  ex->Meta("channel_order", C == 2 ? "grey, silhouette" : "grey");
  ex->Meta("normalisation",
           "inside the graph: grey (x - 0.45) / 0.225" + std::string(C == 2 ? ", silhouette (x - 0.5) / 0.5" : "") +
               "; the vector through the model's BatchNorm (eval statistics)");
  ex->Meta("crop_window", std::string(kCropRule) + ", C = " + std::to_string(info.crop_size));
  ex->Meta("preprocessing",
           "grey = cv::cvtColor(crop, COLOR_BGR2GRAY); silhouette = the predicted mesh rendered into the crop (255 = "
           "covered); both resized from CxC to SxS with cv::INTER_AREA and divided by 255 (posewatch "
           "learn::PackInput); joints regressed with '" + info.regressor + "' from the predicted vertices");
  ex->Meta("outputs", "losses[1,4]: mask_iou (0..1), mpjpe_mm, rec_mm, shape_mm");
  ex->Meta("target_stats",
           json{{"mean", info.target_stats.mean}, {"stddev", info.target_stats.stddev},
                {"applied", "inside the graph (losses = mean + stddev * network output)"}}
               .dump());
  ex->Meta("ablation", info.ablation);
  ex->Meta("model_info", info.ToJson());
}

// posewatch-hmr: image [1,3,S,S] -> rotations, betas, camera, the raw parameters, the IEF updates, the features.
void BuildHmr(learn::HmrEstimator& estimator, Export* ex) {
  learn::internal::HmrNetImpl& net = *learn::internal::HmrAccess::impl(estimator).net;
  const learn::HmrModelInfo& info = estimator.info();
  const learn::HmrArchitecture& a = info.architecture;
  const int64_t S = a.input_size, P = a.num_parameters(), B = a.num_betas;
  ex->Input("image", {1, 3, S, S}, "the RGB crop, planar, float in [0, 1]");
  GraphBuilder& g = ex->graph;
  const std::string x = g.Standardise("image", torch::tensor({0.485f, 0.456f, 0.406f}).view({1, 3, 1, 1}),
                                      torch::tensor({0.229f, 0.224f, 0.225f}).view({1, 3, 1, 1}), "image_norm");
  const std::string features = g.ResNet(x, *net.encoder);
  const int64_t F = net.encoder->feature_dim;
  torch::NoGradGuard no_grad;
  // fc1 reads [features, params]: split its weight so that the features' part is computed once and the first
  // iteration's constant parameters (the mean) fold into a bias.
  const torch::Tensor w1 = net.fc1->weight.detach().to(torch::kCPU).to(torch::kFloat32);
  const torch::Tensor wf = w1.narrow(1, 0, F).contiguous(), wp = w1.narrow(1, F, P).contiguous();
  const torch::Tensor mean = net.mean_params.detach().to(torch::kCPU).to(torch::kFloat32);  // [1,P]
  const std::string hf = g.Linear(features, wf, net.fc1->bias, "fc1_features");
  const std::string wp_t = g.Constant("fc1_params_t", wp.t().contiguous());
  std::string params = g.Constant("mean_params", mean);
  std::vector<std::string> updates;
  for (int it = 0; it < a.iterations; ++it) {
    const std::string pre =
        it == 0 ? g.Op("Add", {hf, g.Constant("fc1_mean_term", torch::matmul(mean, wp.t()))})
                : g.Op("Add", {hf, g.Op("MatMul", {params, wp_t})});
    std::string h = g.Relu(pre);
    h = g.Relu(g.Linear(h, net.fc2->weight, net.fc2->bias, "fc2_" + std::to_string(it)));
    const std::string delta = g.Linear(h, net.decoder->weight, net.decoder->bias, "decoder_" + std::to_string(it));
    updates.push_back(delta);
    params = g.Op("Add", {params, delta}, {}, "params");
  }
  ex->Output("rotmat", g.SixDToRotmat(g.Slice(params, 0, learn::internal::kRot6dSize, 1)), {1, 24, 3, 3},
             "local rotation matrices, [0] = global orientation (SMPL's kinematic order)");
  ex->Output("betas", g.Slice(params, learn::internal::kRot6dSize, learn::internal::kRot6dSize + B, 1), {1, B},
             "shape coefficients of the body model");
  ex->Output("camera", g.Slice(params, P - 3, P, 1), {1, 3}, "weak-perspective camera s, tx, ty in the crop");
  ex->Output("params", params, {1, P}, "the raw parameters: rot6d [24 x 6] | betas | camera");
  ex->Output("updates", updates.size() == 1 ? updates[0] : g.Op("Concat", updates, {Attr::Int("axis", 1)}),
             {1, a.iterations * P}, "each IEF iteration's parameter update (part of pred_features)");
  ex->Output("features", features, {1, F}, "the encoder's pooled features (part of pred_features)");

  ex->Meta("input_size", std::to_string(S));
  ex->Meta("channel_order", "RGB");
  ex->Meta("normalisation", "inside the graph: ImageNet, (x - [0.485, 0.456, 0.406]) / [0.229, 0.224, 0.225]");
  ex->Meta("crop_window", std::string(kCropRule) + ", C = " + std::to_string(info.crop_size));
  ex->Meta("preprocessing",
           "the CxC crop resized to SxS (cv::INTER_AREA when shrinking, INTER_LINEAR when enlarging), BGR -> RGB, "
           "planar, divided by 255");
  ex->Meta("postprocessing",
           "the mesh: the body model (`posewatch body export-builtin` .npz, '" + info.body_model +
               "') at rotmat and betas; rotmat from rot6d by Gram-Schmidt (the graph does it); posewatch's "
               "pred_features = features | updates | 13 flip values computed from a second run on the "
               "horizontally mirrored crop (learn/hmr_estimator.h)");
  ex->Meta("outputs", "rotmat[1,24,3,3], betas[1," + std::to_string(B) + "], camera[1,3] (s, tx, ty), params[1," +
                          std::to_string(P) + "], updates[1," + std::to_string(a.iterations * P) + "], features[1," +
                          std::to_string(F) + "]");
  ex->Meta("model_info", info.ToJson());
}

// The segmenter: image [1,3,S,S] -> person logits [1,1,S,S].
void BuildSegmenter(learn::SegmenterModel& model, Export* ex) {
  learn::internal::SegNetImpl& net = *learn::SegmenterAccess::impl(model).net;
  const int64_t S = model.info().architecture.input_size;
  ex->Input("image", {1, 3, S, S}, "the RGB crop, planar, float in [0, 1]");
  GraphBuilder& g = ex->graph;
  const std::string x = g.Standardise("image", net.mean, net.stddev, "image_norm");
  auto cbr = [&g](const std::string& in, learn::internal::ConvBnReluImpl& m, const std::string& hint) {
    auto [w, b] = internal::FoldConvBatchNorm(*m.conv, *m.bn);
    return g.Relu(g.Conv(in, w, b, m.conv->options.stride()->at(0), hint));
  };
  auto up = [&g](const std::string& in) {  // x2 bilinear, align_corners=false
    return g.Op("Resize", {in, g.Constant("roi", std::vector<float>{}, {0}), g.Constant("scales", {1.f, 1.f, 2.f, 2.f}, {4})},
                {Attr::String("mode", "linear"), Attr::String("coordinate_transformation_mode", "half_pixel")});
  };
  const std::string s0 = cbr(cbr(x, *net.e0a, "e0a"), *net.e0b, "e0b");
  const std::string s1 = cbr(cbr(s0, *net.e1a, "e1a"), *net.e1b, "e1b");
  const std::string s2 = cbr(cbr(s1, *net.e2a, "e2a"), *net.e2b, "e2b");
  const std::string s3 = cbr(cbr(s2, *net.e3a, "e3a"), *net.e3b, "e3b");
  std::string y = cbr(g.Op("Concat", {up(s3), s2}, {Attr::Int("axis", 1)}), *net.d2, "d2");
  y = cbr(g.Op("Concat", {up(y), s1}, {Attr::Int("axis", 1)}), *net.d1, "d1");
  y = cbr(g.Op("Concat", {up(y), s0}, {Attr::Int("axis", 1)}), *net.d0, "d0");
  ex->Output("logits", g.Conv(y, net.head->weight, net.head->bias, 1, "head"), {1, 1, S, S},
             "person logits; sigmoid = the probability that the pixel shows the person");

  ex->Meta("input_size", std::to_string(S));
  ex->Meta("channel_order", "RGB");
  ex->Meta("normalisation", "inside the graph: ImageNet, (x - [0.485, 0.456, 0.406]) / [0.229, 0.224, 0.225]");
  ex->Meta("crop_window", std::string(kCropRule) + ", C = 224");
  ex->Meta("preprocessing", "the CxC crop converted to RGB, resized to SxS with cv::INTER_AREA, planar, divided by 255");
  ex->Meta("postprocessing", "probability = sigmoid(logits), resized back to CxC with cv::INTER_LINEAR");
  ex->Meta("outputs", "logits[1,1," + std::to_string(S) + "," + std::to_string(S) + "]");
  ex->Meta("model_info", model.info().ToJson());
}

// The probe: vector [1,D] (unstandardised) -> the four losses in their units.
void BuildProbe(learn::ProbeModel& model, Export* ex) {
  learn::internal::ProbeNetImpl& net = *learn::internal::ProbeAccess::impl(model).net;
  const learn::ProbeModelInfo& info = model.info();
  const learn::ProbeArchitecture& a = info.architecture;
  const int64_t D = a.input_size();
  std::string layout = "rot6d[144] (each of the 24 local rotations' first two columns, column by column) | betas[" +
                       std::to_string(a.num_betas) + "] | camera s, tx, ty | H36M-17 joints[51] (m, pelvis-centred)";
  if (a.inputs == learn::ProbeInputs::kFeatures) layout += " | pred_features[" + std::to_string(a.num_features) + "]";
  if (a.motion) layout += " | motion cue: judged (0/1), cosine, speed (monitors/motion_monitor.h; 0, 0, 0 = not judged)";
  ex->Input("vector", {1, D}, layout);
  GraphBuilder& g = ex->graph;
  std::string h = g.Standardise("vector", torch::tensor(info.input_mean).view({1, D}),
                                torch::tensor(info.input_std).view({1, D}), "vector_norm");
  for (size_t i = 0; i < net.layers.size(); ++i) {
    h = g.Relu(g.Linear(h, net.layers[i]->weight, net.layers[i]->bias, "fc" + std::to_string(i)));
  }
  h = g.Linear(h, net.head->weight, net.head->bias, "head");
  const std::string z = Destandardise(g, h, info.target_stats);
  // Mask IoU is regressed as is, the three errors as log(mm).
  const std::string losses = g.Op("Concat", {g.Slice(z, 0, 1, 1), g.Op("Exp", {g.Slice(z, 1, 4, 1)})},
                                  {Attr::Int("axis", 1)});
  ex->Output("losses", losses, {1, 4}, "mask_iou (0..1), mpjpe_mm, rec_mm, shape_mm");

  ex->Meta("input_size", std::to_string(D));
  ex->Meta("channel_order", "none (a vector): " + layout);
  ex->Meta("normalisation", "inside the graph: (vector - input_mean) / input_std of the training set");
  ex->Meta("crop_window", "none (the probe reads the estimator's outputs" +
                              std::string(a.inputs == learn::ProbeInputs::kFeatures ? " and features)" : ")"));
  ex->Meta("preprocessing", "the vector as posewatch learn::BuildProbeVector lays it out: " + layout);
  ex->Meta("outputs", "losses[1,4]: mask_iou (0..1), mpjpe_mm, rec_mm, shape_mm");
  ex->Meta("target_stats",
           json{{"mean", info.target_stats.mean}, {"stddev", info.target_stats.stddev},
                {"transform", "mask_iou as is; errors log(max(mm, 1))"},
                {"applied", "inside the graph (losses = inverse transform of mean + stddev * network output)"}}
               .dump());
  ex->Meta("model_info", info.ToJson());
}

}  // namespace

std::string ToString(ModelKind kind) {
  switch (kind) {
    case ModelKind::kAtom: return "atom";
    case ModelKind::kHmr: return "hmr";
    case ModelKind::kSegmenter: return "segmenter";
    case ModelKind::kProbe: return "probe";
  }
  return "unknown";
}

base::StatusOr<ModelKind> DetectModelKind(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return base::NotFoundError(path + ": no such model file");
  if (base::Status zip = io::VerifyZipArchive(path); !zip.ok()) {
    return base::DataLossError(zip.message() + " (not a LibTorch archive: not a posewatch model)");
  }
  torch::serialize::InputArchive archive;
  try {
    archive.load_from(path);
  } catch (const std::exception& e) {
    return base::DataLossError(path + ": not a LibTorch archive: not a posewatch model");
  }
  for (const KindKey& k : kKindKeys) {
    c10::IValue v;
    bool found = false;
    try {
      found = archive.try_read(k.key, v) && v.isString();
    } catch (const std::exception&) {
      found = false;
    }
    if (found) return k.kind;
  }
  c10::IValue state;
  bool checkpoint = false;
  try {
    checkpoint = archive.try_read("state", state);
  } catch (const std::exception&) {
    checkpoint = false;
  }
  return base::InvalidArgumentError(
      path + (checkpoint ? ": a training checkpoint, not a model (export the model file the trainer writes)"
                         : ": a LibTorch archive of no exportable kind (expected an ATOM, posewatch-hmr, segmenter or "
                           "probe model file)"));
}

base::Status OnnxExportRequest::Validate() const {
  if (model_path.empty()) return base::InvalidArgumentError("OnnxExportRequest.model_path: expected a file, found ''");
  if (out_path.empty()) return base::InvalidArgumentError("OnnxExportRequest.out_path: expected a file, found ''");
  if (format != "onnx") {
    return base::InvalidArgumentError("OnnxExportRequest.format: expected 'onnx', found '" + format + "'");
  }
  return base::Status::Ok();
}

base::StatusOr<OnnxExportResult> ExportOnnx(const OnnxExportRequest& request) {
  POSEWATCH_RETURN_IF_ERROR(request.Validate());
  POSEWATCH_RETURN_IF_ERROR(base::CheckOutputFile(request.out_path));  // before the work: fail in milliseconds
  POSEWATCH_ASSIGN_OR_RETURN(const ModelKind kind, DetectModelKind(request.model_path));
  Export ex;
  ex.result.kind = kind;
  ex.Meta("kind", ToString(kind));
  ex.Meta("version", POSEWATCH_VERSION);
  ex.Meta("source", std::filesystem::path(request.model_path).filename().string());
  try {
    torch::NoGradGuard no_grad;
    switch (kind) {
      case ModelKind::kAtom: {
        POSEWATCH_ASSIGN_OR_RETURN(learn::AtomModel m, learn::AtomModel::Load(request.model_path));
        BuildAtom(m, &ex);
        break;
      }
      case ModelKind::kHmr: {
        POSEWATCH_ASSIGN_OR_RETURN(auto m, learn::HmrEstimator::Load(request.model_path));
        BuildHmr(*m, &ex);
        break;
      }
      case ModelKind::kSegmenter: {
        POSEWATCH_ASSIGN_OR_RETURN(learn::SegmenterModel m, learn::SegmenterModel::Load(request.model_path));
        BuildSegmenter(m, &ex);
        break;
      }
      case ModelKind::kProbe: {
        POSEWATCH_ASSIGN_OR_RETURN(learn::ProbeModel m, learn::ProbeModel::Load(request.model_path));
        BuildProbe(m, &ex);
        break;
      }
    }
  } catch (const std::exception& e) {
    return base::InternalError(request.model_path + ": building the ONNX graph: " + e.what());
  }
  ::onnx::ModelProto& model = ex.model;
  model.set_ir_version(6);  // the IR of opset 11
  model.set_producer_name("posewatch");
  model.set_producer_version(POSEWATCH_VERSION);
  model.set_model_version(1);
  model.set_doc_string("posewatch " + ToString(kind) + " network exported from " +
                       std::filesystem::path(request.model_path).filename().string());
  ::onnx::OperatorSetIdProto* opset = model.add_opset_import();
  opset->set_domain("");
  opset->set_version(11);
  model.mutable_graph()->set_name("posewatch_" + ToString(kind));
  for (const auto& [k, v] : ex.result.metadata) {
    ::onnx::StringStringEntryProto* p = model.add_metadata_props();
    p->set_key(k);
    p->set_value(v);
  }
  try {
    ::onnx::checker::check_model(model);
    ::onnx::shape_inference::InferShapes(model);
  } catch (const std::exception& e) {
    return base::InternalError(request.model_path + ": the exported graph fails the ONNX checker: " + e.what());
  }
  std::string bytes;
  if (!model.SerializeToString(&bytes)) {
    return base::InternalError(request.model_path + ": serialising the ONNX model failed");
  }
  POSEWATCH_RETURN_IF_ERROR(base::WriteFileAtomically(request.out_path, bytes));
  ex.result.nodes = model.graph().node_size();
  ex.result.parameters = ex.graph.parameters();
  ex.result.bytes = static_cast<int64_t>(bytes.size());
  return ex.result;
}

}  // namespace posewatch::deploy
