// The ONNX export: every kind and input variant runs under OpenCV's importer with LibTorch's numbers, the metadata
// says how to feed it, and bad files are refused by name.
#include <gtest/gtest.h>

#include <onnx/onnx_pb.h>
#include <torch/torch.h>

#include <nlohmann/json.hpp>
#include <opencv2/dnn.hpp>

#include <filesystem>
#include <fstream>
#include <map>
#include <random>

#include "learn/hmr/hmr_net.h"
#include "learn/nn/atom_net.h"
#include "learn/nn/torch_body.h"
#include "learn/probe/probe_net.h"
#include "learn/scoped_dir.h"
#include "learn/segmenter/segmenter_net.h"
#include "learn/tiny_split.h"
#include "posewatch/body/body_model.h"
#include "posewatch/deploy/onnx_export.h"
#include "posewatch/learn/atom_model.h"
#include "posewatch/learn/hmr_estimator.h"
#include "posewatch/learn/probe_model.h"
#include "posewatch/learn/segmenter_model.h"

namespace posewatch::deploy {
namespace {

using learn::testing::ScopedDir;

// Gives every weight and BatchNorm statistic a random value: a freshly initialised ResNet has zero last-BatchNorm
// weights and unit statistics, under which a wrong fold or a missing branch would go unnoticed.
void Randomise(torch::nn::Module& m, uint64_t seed) {
  torch::NoGradGuard no_grad;
  torch::manual_seed(seed);
  for (auto& p : m.parameters()) p.copy_(torch::randn_like(p) * 0.2);
  for (auto& item : m.named_buffers()) {
    torch::Tensor& b = item.value();
    if (!b.is_floating_point()) continue;
    if (item.key().find("running_var") != std::string::npos) {
      b.copy_(torch::rand_like(b) + 0.5);
    } else if (item.key().find("running_mean") != std::string::npos) {
      b.copy_(torch::randn_like(b) * 0.1);
    }
  }
}

std::map<std::string, std::string> Metadata(const std::string& onnx_path) {
  std::ifstream f(onnx_path, std::ios::binary);
  ::onnx::ModelProto m;
  EXPECT_TRUE(m.ParseFromIstream(&f));
  std::map<std::string, std::string> out;
  for (const auto& p : m.metadata_props()) out[p.key()] = p.value();
  return out;
}

// Runs `path` under cv::dnn with the given inputs; the named outputs as float vectors.
std::map<std::string, std::vector<float>> RunOpenCv(const std::string& path,
                                                    const std::map<std::string, torch::Tensor>& inputs,
                                                    const std::vector<std::string>& outputs) {
  cv::dnn::Net net = cv::dnn::readNetFromONNX(path);
  for (const auto& [name, t] : inputs) {
    const torch::Tensor c = t.contiguous();
    std::vector<int> dims(c.sizes().begin(), c.sizes().end());
    cv::Mat blob(static_cast<int>(dims.size()), dims.data(), CV_32F);
    std::copy_n(c.data_ptr<float>(), c.numel(), blob.ptr<float>());
    net.setInput(blob, name);
  }
  std::vector<cv::Mat> outs;
  net.forward(outs, std::vector<cv::String>(outputs.begin(), outputs.end()));
  std::map<std::string, std::vector<float>> result;
  for (size_t k = 0; k < outputs.size(); ++k) {
    result[outputs[k]] = std::vector<float>(outs[k].ptr<float>(), outs[k].ptr<float>() + outs[k].total());
  }
  return result;
}

// max |a - b| / max |b|.
double Relative(const std::vector<float>& a, const torch::Tensor& b_tensor) {
  const torch::Tensor b = b_tensor.to(torch::kFloat32).contiguous();
  EXPECT_EQ(static_cast<int64_t>(a.size()), b.numel());
  double diff = 0.0, scale = 0.0;
  for (int64_t i = 0; i < b.numel() && i < static_cast<int64_t>(a.size()); ++i) {
    diff = std::max(diff, std::abs(static_cast<double>(a[i]) - b.data_ptr<float>()[i]));
    scale = std::max(scale, std::abs(static_cast<double>(b.data_ptr<float>()[i])));
  }
  return scale > 0 ? diff / scale : diff;
}

std::string Export(const std::string& model, const std::string& out) {
  OnnxExportRequest r;
  r.model_path = model;
  r.out_path = out;
  base::StatusOr<OnnxExportResult> e = ExportOnnx(r);
  EXPECT_TRUE(e.ok()) << e.status().ToString();
  return out;
}

learn::AtomModel TinyAtom(learn::AtomArchitecture a) {
  a.input_size = 32;
  a.base_width = 8;
  auto m = learn::AtomModel::Create(a, 3);
  EXPECT_TRUE(m.ok()) << m.status().ToString();
  m->mutable_info().target_stats.mean = {0.6, 110.0, 80.0, 90.0};
  m->mutable_info().target_stats.stddev = {0.1, 60.0, 50.0, 55.0};
  Randomise(*learn::internal::AtomModelAccess::impl(*m).net, 11);
  learn::internal::AtomModelAccess::impl(*m).net->eval();
  return std::move(m).value();
}

void ExpectAtomMatches(const learn::AtomArchitecture& arch, const std::string& label) {
  SCOPED_TRACE(label);
  ScopedDir dir("onnx_atom");
  learn::AtomModel model = TinyAtom(arch);
  ASSERT_TRUE(model.Save(dir.file("atom.pt")).ok());
  const std::string onnx = Export(dir.file("atom.pt"), dir.file("atom.onnx"));
  const learn::AtomArchitecture& a = model.info().architecture;
  std::mt19937 rng(5);
  for (int sample = 0; sample < 3; ++sample) {
    learn::PackedInput in;
    in.size = a.input_size;
    in.channels = a.image_channels();
    in.pixels.resize(static_cast<size_t>(in.channels * in.size * in.size));
    for (auto& p : in.pixels) p = static_cast<uint8_t>(rng() % 256);
    std::normal_distribution<float> n(0.f, 0.3f);
    for (auto& v : in.vector) v = n(rng);
    auto expected = model.PredictPacked({&in});
    ASSERT_TRUE(expected.ok());
    const torch::Tensor image =
        torch::tensor(std::vector<float>(in.pixels.begin(), in.pixels.end())).div(255.0).view({1, in.channels, in.size, in.size});
    const torch::Tensor vector = torch::tensor(std::vector<float>(in.vector.begin(), in.vector.end())).view({1, -1});
    auto got = RunOpenCv(onnx, {{"image", image}, {"vector", vector}}, {"losses"});
    const learn::TargetVector& e = (*expected)[0];
    const torch::Tensor want = torch::tensor({float(e[0]), float(e[1]), float(e[2]), float(e[3])});
    EXPECT_LT(Relative(got["losses"], want), 1e-4);
  }
}

TEST(OnnxExport, AtomOfEveryInputKindRunsUnderOpenCvWithLibTorchsNumbers) {
  learn::AtomArchitecture a;
  ExpectAtomMatches(a, "default (grey + silhouette + joints)");
  a.use_mask = false;
  ExpectAtomMatches(a, "noMask: one channel");
  a = learn::AtomArchitecture{};
  a.use_joints = false;
  ExpectAtomMatches(a, "noJoint: the camera only");
  a = learn::AtomArchitecture{};
  a.backbone = learn::Backbone::kResNet50;
  a.head_hidden = {};
  ExpectAtomMatches(a, "ResNet-50 bottlenecks, a linear head");
}

std::unique_ptr<learn::HmrEstimator> TinyHmr() {
  learn::HmrModelInfo info;
  info.architecture.input_size = 32;
  info.architecture.base_width = 8;
  info.architecture.regressor_hidden = 32;
  info.mean.betas.assign(10, 0.f);
  for (int j = 0; j < 24; ++j) {  // identity rotations
    info.mean.rot6d[static_cast<size_t>(6 * j + 0)] = 1.f;
    info.mean.rot6d[static_cast<size_t>(6 * j + 4)] = 1.f;
  }
  auto builtin = std::shared_ptr<const body::BodyModel>(&body::BodyModel::Builtin(), [](const body::BodyModel*) {});
  auto e = learn::HmrEstimator::Create(info, builtin, 4);
  EXPECT_TRUE(e.ok()) << e.status().ToString();
  auto& net = *learn::internal::HmrAccess::impl(**e).net;
  Randomise(net, 12);
  {
    torch::NoGradGuard no_grad;  // small updates, so that every 6-D pair stays far from degenerate
    net.decoder->weight.mul_(0.05);
    net.decoder->bias.mul_(0.05);
  }
  net.eval();
  return std::move(e).value();
}

TEST(OnnxExport, HmrGivesRotationsBetasCameraUpdatesAndFeaturesAsLibTorch) {
  ScopedDir dir("onnx_hmr");
  auto est = TinyHmr();
  ASSERT_TRUE(est->Save(dir.file("hmr.pt")).ok());
  const std::string onnx = Export(dir.file("hmr.pt"), dir.file("hmr.onnx"));
  auto& net = *learn::internal::HmrAccess::impl(*est).net;
  const int64_t P = est->info().architecture.num_parameters();
  torch::manual_seed(2);
  const torch::Tensor x = torch::rand({1, 3, 32, 32});
  torch::Tensor feat;
  std::vector<torch::Tensor> iters;
  {
    torch::NoGradGuard no_grad;
    iters = net.forward(x, nullptr, &feat);
  }
  const torch::Tensor p = iters.back();
  auto got = RunOpenCv(onnx, {{"image", x}}, {"rotmat", "betas", "camera", "params", "updates", "features"});
  EXPECT_LT(Relative(got["params"], p), 1e-4);
  EXPECT_LT(Relative(got["rotmat"], learn::internal::SixDToRotmat(p.narrow(1, 0, 144).reshape({1, 24, 6}))), 1e-4);
  EXPECT_LT(Relative(got["betas"], p.narrow(1, 144, 10)), 1e-4);
  EXPECT_LT(Relative(got["camera"], p.narrow(1, P - 3, 3)), 1e-4);
  EXPECT_LT(Relative(got["features"], feat), 1e-4);
  std::vector<torch::Tensor> updates;
  for (size_t it = 0; it < iters.size(); ++it) updates.push_back(iters[it] - (it == 0 ? net.mean_params : iters[it - 1]));
  EXPECT_LT(Relative(got["updates"], torch::cat(updates, 1)), 1e-4);
}

TEST(OnnxExport, SegmenterLogitsEqualLibTorchs) {
  ScopedDir dir("onnx_seg");
  learn::SegmenterArchitecture a;
  a.input_size = 32;
  a.base_width = 4;
  auto model = learn::SegmenterModel::Create(a, 6);
  ASSERT_TRUE(model.ok());
  auto& net = *learn::SegmenterAccess::impl(*model).net;
  Randomise(net, 13);
  net.eval();
  ASSERT_TRUE(model->Save(dir.file("seg.pt")).ok());
  const std::string onnx = Export(dir.file("seg.pt"), dir.file("seg.onnx"));
  torch::manual_seed(3);
  const torch::Tensor x = torch::rand({1, 3, 32, 32});
  torch::Tensor logits;
  {
    torch::NoGradGuard no_grad;
    logits = net.forward(x);
  }
  auto got = RunOpenCv(onnx, {{"image", x}}, {"logits"});
  EXPECT_LT(Relative(got["logits"], logits), 1e-4);
}

learn::ProbeModel TinyProbe(learn::ProbeInputs inputs, bool motion) {
  learn::ProbeModelInfo info;
  info.architecture.inputs = inputs;
  info.architecture.num_features = inputs == learn::ProbeInputs::kFeatures ? 20 : 0;
  info.architecture.motion = motion;
  info.architecture.hidden = {16, 8};
  const int D = info.architecture.input_size();
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> u(0.5f, 2.f);
  for (int d = 0; d < D; ++d) {
    info.input_mean.push_back(u(rng) - 1.f);
    info.input_std.push_back(u(rng));
  }
  info.target_stats.mean = {0.6, 4.5, 4.2, 4.4};
  info.target_stats.stddev = {0.1, 0.5, 0.4, 0.45};
  auto m = learn::ProbeModel::Create(info, 1);
  EXPECT_TRUE(m.ok()) << m.status().ToString();
  return std::move(m).value();
}

TEST(OnnxExport, ProbeOfBothInputKindsGivesThePredictedLossesInTheirUnits) {
  for (auto [inputs, motion] : {std::pair{learn::ProbeInputs::kOutputs, false}, std::pair{learn::ProbeInputs::kFeatures, true}}) {
    SCOPED_TRACE(std::string(learn::ToString(inputs)));
    ScopedDir dir("onnx_probe");
    learn::ProbeModel model = TinyProbe(inputs, motion);
    ASSERT_TRUE(model.Save(dir.file("probe.pt")).ok());
    const std::string onnx = Export(dir.file("probe.pt"), dir.file("probe.onnx"));
    const int64_t D = model.info().architecture.input_size();
    torch::manual_seed(4);
    const torch::Tensor v = torch::randn({1, D});
    std::vector<float> row(v.data_ptr<float>(), v.data_ptr<float>() + D);
    auto expected = model.PredictVectors(row, 1);
    ASSERT_TRUE(expected.ok());
    const learn::TargetVector& e = (*expected)[0];
    auto got = RunOpenCv(onnx, {{"vector", v}}, {"losses"});
    EXPECT_LT(Relative(got["losses"], torch::tensor({float(e[0]), float(e[1]), float(e[2]), float(e[3])})), 1e-4);
    EXPECT_GT(got["losses"][1], 0.f);  // an error in mm: the exp of the log target
  }
}

TEST(OnnxExport, MetadataSaysHowToFeedTheNetworkAndWhatComesOut) {
  ScopedDir dir("onnx_meta");
  learn::AtomModel model = TinyAtom(learn::AtomArchitecture{});
  ASSERT_TRUE(model.Save(dir.file("atom.pt")).ok());
  OnnxExportRequest r;
  r.model_path = dir.file("atom.pt");
  r.out_path = dir.file("atom.onnx");
  auto result = ExportOnnx(r);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_EQ(result->kind, ModelKind::kAtom);
  ASSERT_EQ(result->inputs.size(), 2u);
  EXPECT_EQ(result->inputs[0].shape, (std::vector<int64_t>{1, 2, 32, 32}));
  const auto meta = Metadata(r.out_path);
  for (const char* key : {"posewatch.kind", "posewatch.version", "posewatch.input_size", "posewatch.channel_order",
                          "posewatch.normalisation", "posewatch.crop_window", "posewatch.preprocessing",
                          "posewatch.outputs", "posewatch.target_stats", "posewatch.model_info"}) {
    EXPECT_EQ(meta.count(key), 1u) << key;
  }
  EXPECT_EQ(meta.at("posewatch.kind"), "atom");
  EXPECT_EQ(meta.at("posewatch.input_size"), "32");
  EXPECT_EQ(meta.at("posewatch.channel_order"), "grey, silhouette");
  EXPECT_NE(meta.at("posewatch.crop_window").find("C = 224"), std::string::npos);
  EXPECT_NE(meta.at("posewatch.outputs").find("mpjpe_mm"), std::string::npos);
  const auto stats = nlohmann::json::parse(meta.at("posewatch.target_stats"));
  EXPECT_DOUBLE_EQ(stats.at("mean")[1].get<double>(), 110.0);
  EXPECT_DOUBLE_EQ(stats.at("stddev")[1].get<double>(), 60.0);
  auto info = learn::AtomModelInfo::FromJson(meta.at("posewatch.model_info"));
  ASSERT_TRUE(info.ok()) << info.status().ToString();
  EXPECT_EQ(info->architecture, model.info().architecture);

  // The HMR file names its body model and the RGB order; the probe its vector layout.
  auto est = TinyHmr();
  ASSERT_TRUE(est->Save(dir.file("hmr.pt")).ok());
  Export(dir.file("hmr.pt"), dir.file("hmr.onnx"));
  const auto hmeta = Metadata(dir.file("hmr.onnx"));
  EXPECT_EQ(hmeta.at("posewatch.kind"), "hmr");
  EXPECT_EQ(hmeta.at("posewatch.channel_order"), "RGB");
  EXPECT_NE(hmeta.at("posewatch.postprocessing").find("body export-builtin"), std::string::npos);
  learn::ProbeModel probe = TinyProbe(learn::ProbeInputs::kFeatures, true);
  ASSERT_TRUE(probe.Save(dir.file("probe.pt")).ok());
  Export(dir.file("probe.pt"), dir.file("probe.onnx"));
  const auto pmeta = Metadata(dir.file("probe.onnx"));
  EXPECT_EQ(pmeta.at("posewatch.input_size"), std::to_string(probe.info().architecture.input_size()));
  EXPECT_NE(pmeta.at("posewatch.preprocessing").find("pred_features[20]"), std::string::npos);
  EXPECT_NE(pmeta.at("posewatch.target_stats").find("log"), std::string::npos);
}

TEST(OnnxExport, AFileThatIsNotAModelIsRefusedByName) {
  ScopedDir dir("onnx_bad");
  const std::string text = dir.file("notes.pt");
  std::ofstream(text) << "not a model\n";
  OnnxExportRequest r;
  r.model_path = text;
  r.out_path = dir.file("out.onnx");
  auto e = ExportOnnx(r);
  ASSERT_FALSE(e.ok());
  EXPECT_EQ(e.status().code(), base::StatusCode::kDataLoss);
  EXPECT_NE(e.status().message().find(text), std::string::npos) << e.status().message();
  EXPECT_FALSE(std::filesystem::exists(r.out_path));
  r.model_path = dir.file("missing.pt");
  EXPECT_EQ(ExportOnnx(r).status().code(), base::StatusCode::kNotFound);
}

TEST(OnnxExport, AnArchiveOfAnotherKindOrAnotherFormatIsRefusedNamingIt) {
  ScopedDir dir("onnx_kind");
  {  // a LibTorch archive of plain weights: no posewatch record
    torch::nn::Linear lin(3, 2);
    torch::serialize::OutputArchive archive;
    lin->save(archive);
    archive.save_to(dir.file("linear.pt"));
  }
  OnnxExportRequest r;
  r.model_path = dir.file("linear.pt");
  r.out_path = dir.file("out.onnx");
  auto e = ExportOnnx(r);
  ASSERT_FALSE(e.ok());
  EXPECT_EQ(e.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(e.status().message().find("linear.pt"), std::string::npos);
  EXPECT_NE(e.status().message().find("no exportable kind"), std::string::npos) << e.status().message();
  {  // a trainer checkpoint
    torch::serialize::OutputArchive archive;
    archive.write("state", c10::IValue(std::string("{\"format\":\"posewatch-atom-checkpoint\"}")));
    archive.save_to(dir.file("ckpt.pt"));
  }
  r.model_path = dir.file("ckpt.pt");
  e = ExportOnnx(r);
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.status().message().find("training checkpoint"), std::string::npos) << e.status().message();
  learn::ProbeModel probe = TinyProbe(learn::ProbeInputs::kOutputs, false);
  ASSERT_TRUE(probe.Save(dir.file("probe.pt")).ok());
  r.model_path = dir.file("probe.pt");
  r.format = "tensorrt";
  e = ExportOnnx(r);
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.status().message().find("'tensorrt'"), std::string::npos) << e.status().message();
  EXPECT_FALSE(std::filesystem::exists(r.out_path));
}

TEST(OnnxExport, VerifyComparesOnRealSamplesAndRefusesAFileOfAnotherModel) {
  ScopedDir dir("onnx_verify");
  const data::Dataset& ds = learn::testing::TinySplit();
  const std::string data_dir = std::filesystem::path(ds.spec().dataset_npz).parent_path().string();
  learn::AtomModel atom = TinyAtom(learn::AtomArchitecture{});
  ASSERT_TRUE(atom.Save(dir.file("atom.pt")).ok());
  Export(dir.file("atom.pt"), dir.file("atom.onnx"));
  learn::SegmenterArchitecture sa;
  sa.input_size = 32;
  sa.base_width = 4;
  auto seg = learn::SegmenterModel::Create(sa, 6);
  ASSERT_TRUE(seg.ok());
  ASSERT_TRUE(seg->Save(dir.file("seg.pt")).ok());
  Export(dir.file("seg.pt"), dir.file("seg.onnx"));
  for (const std::string kind : {"atom", "seg"}) {
    OnnxVerifyRequest v;
    v.model_path = dir.file(kind + ".pt");
    v.onnx_path = dir.file(kind + ".onnx");
    v.data_dir = data_dir;
    v.samples = 5;
    auto r = VerifyOnnx(v);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    EXPECT_EQ(r->samples, 5);
    EXPECT_LT(r->max_relative, 1e-4) << kind;
    EXPECT_GT(r->opencv_ms, 0.0);
    EXPECT_GT(r->libtorch_ms, 0.0);
  }
  OnnxVerifyRequest v;
  v.model_path = dir.file("atom.pt");
  v.onnx_path = dir.file("seg.onnx");
  v.data_dir = data_dir;
  auto r = VerifyOnnx(v);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("posewatch.kind"), std::string::npos) << r.status().message();
  v.onnx_path = dir.file("atom.onnx");
  v.data_dir = "";
  EXPECT_EQ(VerifyOnnx(v).status().code(), base::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace posewatch::deploy
