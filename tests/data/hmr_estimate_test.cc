// With the real network (a tiny untrained posewatch-hmr: base width 8, 32 px input): EstimateDataset never reads
// ground truth, and the `estimate` / `synth --estimator` commands' file contracts and errors. LibTorch build only.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <nlohmann/json.hpp>

#include <array>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "data/fake_estimator.h"
#include "data/ground_truth_util.h"
#include "posewatch/base/file.h"
#include "posewatch/data/dataset.h"
#include "posewatch/data/estimate_dataset.h"
#include "posewatch/io/npy.h"
#include "posewatch/learn/atom_model.h"
#include "posewatch/learn/hmr_estimator.h"
#include "testing/cli_runner.h"

namespace posewatch::data {
namespace {

using estimator::Estimate;
namespace fs = std::filesystem;
using testing::FreshTempDir;
using testing::TinySplit;

// A tiny untrained estimator saved to a temporary file (created once per test program).
const std::string& TinyModelFile() {
  static const std::string path = [] {
    learn::HmrModelInfo info;
    info.architecture.base_width = 8;
    info.architecture.input_size = 32;
    info.architecture.regressor_hidden = 32;
    info.mean.betas.assign(static_cast<size_t>(info.architecture.num_betas), 0.f);
    // Mean parameters: the rest pose upside down in the camera frame (as people are), identity elsewhere.
    for (int j = 0; j < 24; ++j) {
      const Eigen::Matrix3f r = j == 0 ? (Eigen::Matrix3f() << 1, 0, 0, 0, -1, 0, 0, 0, -1).finished()
                                       : Eigen::Matrix3f::Identity().eval();
      const Eigen::Matrix<float, 6, 1> six = body::MatrixToSixD(r);
      for (int q = 0; q < 6; ++q) info.mean.rot6d[static_cast<size_t>(6 * j + q)] = six(q);
    }
    info.body_model = "builtin";
    info.body_model_vertices = body::BodyModel::Builtin().num_vertices();
    auto model = std::shared_ptr<const body::BodyModel>(&body::BodyModel::Builtin(), [](const body::BodyModel*) {});
    auto est = learn::HmrEstimator::Create(info, model, /*seed=*/3);
    EXPECT_TRUE(est.ok()) << est.status().ToString();
    const std::string p = FreshTempDir("tiny_model") + "/tiny_hmr.pt";
    if (est.ok()) EXPECT_TRUE((*est)->Save(p).ok());
    return p;
  }();
  return path;
}

std::unique_ptr<learn::HmrEstimator> LoadTiny() {
  auto est = learn::HmrEstimator::Load(TinyModelFile());
  EXPECT_TRUE(est.ok()) << est.status().ToString();
  return est.ok() ? std::move(*est) : nullptr;
}

using posewatch::testing::CliResult;
CliResult Cli(const std::string& args) { return posewatch::testing::RunCli(args); }

TEST(HmrEstimateDataset, PredictionsAreBitIdenticalWhenEveryGroundTruthArrayIsZeroed) {
  auto est = LoadTiny();
  ASSERT_NE(est, nullptr);
  const std::string dir = TinySplit("hmr_no_gt", 2, 3);
  auto before = EstimateDataset(data::Dataset::Open(dir).value(), *est);
  ASSERT_TRUE(before.ok()) << before.status().ToString();
  ASSERT_EQ(before->invalid, 0) << before->first_invalid_reason;
  ASSERT_EQ(testing::ZeroGroundTruth(dir), 4);
  const data::Dataset zeroed = data::Dataset::Open(dir).value();
  ASSERT_EQ(zeroed.sample(3).joints3d.cwiseAbs().sum(), 0.f);
  auto after = EstimateDataset(zeroed, *est);
  ASSERT_TRUE(after.ok());
  for (size_t i = 0; i < before->estimates.size(); ++i) {
    const Estimate& a = before->estimates[i];
    const Estimate& b = after->estimates[i];
    ASSERT_TRUE(b.valid);
    EXPECT_EQ(0, std::memcmp(a.vertices.data(), b.vertices.data(), sizeof(float) * a.vertices.size())) << i;
    EXPECT_EQ(a.camera.s, b.camera.s) << i;
    EXPECT_EQ(a.camera.tx, b.camera.tx) << i;
    EXPECT_EQ(a.betas, b.betas) << i;
    EXPECT_EQ(a.pose, b.pose) << i;
  }
}

class EstimateCli : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists(POSEWATCH_CLI_PATH)) GTEST_SKIP() << "CLI not built: " << POSEWATCH_CLI_PATH;
  }
};

TEST_F(EstimateCli, WritesTheFileContractRowIBeingSampleI) {
  const std::string dir = TinySplit("cli_contract", 2, 3);
  const std::string out = dir + "/hmr_pred.npz";
  const CliResult r = Cli("estimate --model " + TinyModelFile() + " --data " + dir + " --out " + out + " --batch 4");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("6 samples by posewatch-hmr"), std::string::npos) << r.out;
  auto npz = io::NpzReader::Open(out);
  ASSERT_TRUE(npz.ok()) << npz.status().ToString();
  // posewatch-hmr also writes its features (the white-box probe's input, learn/probe_model.h).
  EXPECT_EQ(npz->keys(), (std::vector<std::string>{"pred_vertices", "pred_camera", "pred_rotmat", "pred_betas",
                                                    "pred_pose", "pred_features"}));
  const int64_t V = body::BodyModel::Builtin().num_vertices();
  auto model = learn::HmrEstimator::Load(TinyModelFile());
  ASSERT_TRUE(model.ok());
  const int64_t F = (*model)->num_features();
  for (const auto& [key, shape] : std::vector<std::pair<std::string, std::vector<int64_t>>>{
           {"pred_vertices", {6, V, 3}}, {"pred_camera", {6, 3}}, {"pred_rotmat", {6, 24, 3, 3}},
           {"pred_betas", {6, 10}}, {"pred_pose", {6, 72}}, {"pred_features", {6, F}}}) {
    auto a = npz->Read(key);
    ASSERT_TRUE(a.ok()) << key;
    EXPECT_EQ(a->dtype(), io::DType::kFloat32) << key;
    EXPECT_EQ(a->shape(), shape) << key;
  }
  // Row i is the network's output for sample i's image and box.
  auto est = LoadTiny();
  ASSERT_NE(est, nullptr);
  const data::Dataset ds = data::Dataset::Open(dir).value();
  const auto cams = npz->GetFloat32("pred_camera", {6, 3}).value();
  const auto verts = npz->GetFloat32("pred_vertices", {6, V, 3}).value();
  for (int64_t i = 0; i < 6; ++i) {
    const Estimate e = est->EstimateOne({ds.LoadImage(i).value(), ds.sample(i).crop});
    ASSERT_TRUE(e.valid) << e.reason;
    EXPECT_NEAR(cams.data[static_cast<size_t>(3 * i)], e.camera.s, 1e-4) << "row " << i;
    EXPECT_NEAR(cams.data[static_cast<size_t>(3 * i + 2)], e.camera.ty, 1e-4) << "row " << i;
    EXPECT_NEAR(verts.data[static_cast<size_t>((i * V + 100) * 3 + 1)], e.vertices(100, 1), 1e-4) << "row " << i;
  }
  // Usable everywhere through --predictions.
  const CliResult losses = Cli("losses --data " + dir + " --predictions " + out + " --out " + dir + "/losses.csv");
  EXPECT_EQ(losses.code, 0) << losses.out;
}

TEST_F(EstimateCli, AFileThatIsNotAnEstimatorExitsOneNamingTheFile) {
  const std::string dir = TinySplit("cli_errors", 1, 2);
  const std::string junk = dir + "/not_an_estimator.pt";
  { std::ofstream(junk) << "this is not a LibTorch archive"; }
  CliResult r = Cli("estimate --model " + junk + " --data " + dir + " --out " + dir + "/p.npz");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find(junk), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(dir + "/p.npz"));
  learn::AtomArchitecture arch;
  arch.base_width = 8;
  arch.input_size = 32;
  auto atom = learn::AtomModel::Create(arch, 1);
  ASSERT_TRUE(atom.ok());
  const std::string atom_file = dir + "/atom.pt";
  ASSERT_TRUE(atom->Save(atom_file).ok());
  r = Cli("estimate --model " + atom_file + " --data " + dir + " --out " + dir + "/p.npz");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find(atom_file), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("not a posewatch-hmr estimator"), std::string::npos) << r.out;
  const std::string missing = dir + "/missing.pt";
  r = Cli("estimate --model " + missing + " --data " + dir + " --out " + dir + "/p.npz");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find(missing), std::string::npos) << r.out;
  // A missing image is an error before any work, naming it.
  fs::remove(dir + "/images/s00000_f001.png");
  r = Cli("estimate --model " + TinyModelFile() + " --data " + dir + " --out " + dir + "/p.npz");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("s00000_f001.png"), std::string::npos) << r.out;
  EXPECT_EQ(Cli("estimate --data " + dir + " --out " + dir + "/p.npz").code, 2) << "--model is required";
}

TEST_F(EstimateCli, SynthWithTheEstimatorFileNamesPosewatchHmrInMeta) {
  const std::string dir = FreshTempDir("cli_synth") + "/split";
  const CliResult r = Cli("synth --sequences 1 --frames 2 --seed 4 --image-width 160 --image-height 120 "
                    "--procedural-backgrounds --estimator " + TinyModelFile() + " --out " + dir);
  ASSERT_EQ(r.code, 0) << r.out;
  const auto meta = nlohmann::json::parse(base::ReadFileToString(dir + "/meta.json").value());
  EXPECT_EQ(meta["estimator"], "posewatch-hmr");
  EXPECT_EQ(meta["failure_labels"], "post-hoc");
  EXPECT_NE(r.out.find("predictions by posewatch-hmr"), std::string::npos) << r.out;
  // Its predictions are the network's on the written images and boxes.
  auto est = LoadTiny();
  const data::Dataset ds = data::Dataset::Open(dir).value();
  const Estimate e = est->EstimateOne({ds.LoadImage(1).value(), ds.sample(1).crop});
  auto p = ds.prediction(1);
  ASSERT_TRUE(p.ok());
  EXPECT_NEAR(p->camera.s, e.camera.s, 1e-4);
  const CliResult stats = Cli("synth --stats " + dir + " --out " + dir + "_hist.png");
  EXPECT_EQ(stats.code, 0) << stats.out;
  EXPECT_NE(stats.out.find("(posewatch-hmr)"), std::string::npos) << stats.out;
}

}  // namespace
}  // namespace posewatch::data
