// `posewatch body ...` end to end: files written by the CLI agree with the library; errors give exit codes.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <string>

#include "body/tiny_model.h"
#include "posewatch/base/file.h"
#include "posewatch/body/builtin_model.h"
#include "posewatch/body/poses.h"
#include "posewatch/io/npy.h"

namespace posewatch::body {
namespace {

using testing::TempPath;

struct Result {
  int exit_code;
  std::string output;  // stdout and stderr
};

Result RunCli(const std::string& args) {
  const std::string log = TempPath("cli_output.txt");
  const std::string cmd = std::string(POSEWATCH_CLI_PATH) + " --threads 2 " + args + " > " + log + " 2>&1";
  const int status = std::system(cmd.c_str());
  Result r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.output = base::ReadFileToString(log).value_or("");
  return r;
}

std::string WriteParams(const std::string& name, bool rotmat, int num_betas) {
  const std::vector<float> walk = NamedPose("walk").value();
  const std::vector<float> sit = NamedPose("sit").value();
  io::NpzWriter w;
  if (rotmat) {
    std::vector<float> rm;
    for (const auto* pose : {&walk, &sit}) {
      const RotationSet R = PoseToRotations(pose->data());
      for (const Eigen::Matrix3f& m : R) {
        for (int e = 0; e < 9; ++e) rm.push_back(m(e / 3, e % 3));
      }
    }
    w.Add("rotmat", io::NpyArray::FromFloat32({2, 24, 3, 3}, rm.data()));
  } else {
    std::vector<double> pose(walk.begin(), walk.end());  // float64, as datasets store it
    pose.insert(pose.end(), sit.begin(), sit.end());
    w.Add("pose", io::NpyArray::FromFloat64({2, 72}, pose.data()));
  }
  if (num_betas > 0) {
    std::vector<float> betas(static_cast<size_t>(2 * num_betas), 0.f);
    betas[0] = 1.5f;
    betas[static_cast<size_t>(num_betas + 1)] = -2.f;
    w.Add("betas", io::NpyArray::FromFloat32({2, num_betas}, betas.data()));
  }
  const std::string path = TempPath(name);
  EXPECT_TRUE(w.Write(path).ok());
  return path;
}

TEST(BodyCli, ExportBuiltinWritesTheBuiltinModel) {
  const std::string out = TempPath("posewatch_body.npz");
  const Result r = RunCli("body export-builtin --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  base::StatusOr<BodyModel> m = BodyModel::LoadNpz(out);
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_EQ(m->data().v_template, BodyModel::Builtin().data().v_template);
  EXPECT_EQ(m->name(), kBuiltinModelName);
}

void ExpectForwardMatchesLibrary(const std::string& out, int num_betas) {
  io::NpzReader npz = io::NpzReader::Open(out).value();
  const BodyModel& m = BodyModel::Builtin();
  const int64_t V = m.num_vertices();
  const io::Array<float> v = npz.GetFloat32("vertices", {2, V, 3}).value();
  const io::Array<float> j = npz.GetFloat32("joints", {2, 24, 3}).value();
  const io::Array<float> h = npz.GetFloat32("joints_h36m", {2, 17, 3}).value();
  const io::Array<float> l = npz.GetFloat32("joints_lsp14", {2, 14, 3}).value();
  const std::vector<std::vector<float>> poses = {NamedPose("walk").value(), NamedPose("sit").value()};
  for (int i = 0; i < 2; ++i) {
    std::vector<float> betas(static_cast<size_t>(num_betas), 0.f);
    if (num_betas > 0 && i == 0) betas[0] = 1.5f;
    if (num_betas > 1 && i == 1) betas[1] = -2.f;
    const BodyOutput expected = m.ForwardAxisAngle(poses[static_cast<size_t>(i)], betas).value();
    float worst = 0.f;
    for (int64_t e = 0; e < V * 3; ++e) worst = std::max(worst, std::abs(v.data[static_cast<size_t>(i * V * 3 + e)] - expected.vertices.data()[e]));
    EXPECT_LT(worst, 1e-5f) << "sample " << i;
    for (int e = 0; e < 72; ++e) EXPECT_NEAR(j.data[static_cast<size_t>(i * 72 + e)], expected.joints.data()[e], 1e-5f);
    const geometry::Points3f eh = m.Regress("h36m", expected.vertices).value();
    for (int e = 0; e < 51; ++e) EXPECT_NEAR(h.data[static_cast<size_t>(i * 51 + e)], eh.data()[e], 1e-5f);
  }
}

TEST(BodyCli, ForwardFromAxisAnglePosesMatchesTheLibrary) {
  const std::string params = WriteParams("params_pose.npz", /*rotmat=*/false, 10);
  const std::string out = TempPath("mesh.npz");
  const Result r = RunCli("body forward --model builtin --params " + params + " --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  ExpectForwardMatchesLibrary(out, 10);
}

TEST(BodyCli, ForwardFromRotationMatricesWithFewerBetasMatchesTheLibrary) {
  const std::string params = WriteParams("params_rotmat.npz", /*rotmat=*/true, 2);
  const std::string out = TempPath("mesh.npz");
  const Result r = RunCli("body forward --params " + params + " --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  ExpectForwardMatchesLibrary(out, 2);
}

TEST(BodyCli, ForwardAddsAnExtraRegressorFromAnNpyFile) {
  const BodyModel& m = BodyModel::Builtin();
  std::vector<float> reg(static_cast<size_t>(2 * m.num_vertices()), 0.f);
  reg[5] = 1.f;
  reg[static_cast<size_t>(m.num_vertices() + 9)] = 1.f;
  const std::string npy = TempPath("two_vertices.npy");
  ASSERT_TRUE(io::WriteNpy(npy, io::NpyArray::FromFloat32({2, m.num_vertices()}, reg.data())).ok());
  const std::string params = WriteParams("params.npz", false, 0);
  const std::string out = TempPath("mesh.npz");
  const Result r = RunCli("body forward --params " + params + " --out " + out + " --regressor pick=" + npy);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  io::NpzReader npz = io::NpzReader::Open(out).value();
  const io::Array<float> v = npz.GetFloat32("vertices", {2, -1, 3}).value();
  const io::Array<float> p = npz.GetFloat32("joints_pick", {2, 2, 3}).value();
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(p.data[static_cast<size_t>(c)], v.data[static_cast<size_t>(5 * 3 + c)]);
    EXPECT_EQ(p.data[static_cast<size_t>(3 + c)], v.data[static_cast<size_t>(9 * 3 + c)]);
  }
}

TEST(BodyCli, ForwardReportsBadInputWithExitCodeOneAndUsageErrorsWithTwo) {
  const std::string out = TempPath("mesh.npz");
  Result r = RunCli("body forward --params " + TempPath("missing.npz") + " --out " + out);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("NOT_FOUND"), std::string::npos) << r.output;

  r = RunCli("body forward --params " + WriteParams("p11.npz", false, 11) + " --out " + out);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("betas"), std::string::npos) << r.output;

  r = RunCli("body forward --params " + WriteParams("p.npz", false, 0) + " --out " + out + " --regressor nonsense");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("NAME=path.npy"), std::string::npos) << r.output;

  io::NpzWriter w;
  const float x[3] = {0.f, 0.f, 0.f};
  w.Add("something", io::NpyArray::FromFloat32({3}, x));
  const std::string empty = TempPath("no_pose.npz");
  ASSERT_TRUE(w.Write(empty).ok());
  r = RunCli("body forward --params " + empty + " --out " + out);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("'pose'"), std::string::npos) << r.output;

  r = RunCli("body forward --model " + TempPath("no_model.npz") + " --params " + empty + " --out " + out);
  EXPECT_EQ(r.exit_code, 1) << r.output;

  EXPECT_EQ(RunCli("body forward --params x.npz").exit_code, 2) << "--out is required";
  EXPECT_EQ(RunCli("body").exit_code, 2) << "a subcommand is required";
  EXPECT_FALSE(base::PathExists(out)) << "nothing written on failure";
}

TEST(BodyCli, InfoDescribesAModelFile) {
  const std::string path = TempPath("tiny.npz");
  ASSERT_TRUE(testing::TinyModel().SaveNpz(path).ok());
  const Result r = RunCli("body info --model " + path);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("vertices:     50"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("pair (2)"), std::string::npos) << r.output;
  const Result b = RunCli("body info");
  ASSERT_EQ(b.exit_code, 0) << b.output;
  EXPECT_NE(b.output.find("closed genus-0 surface: yes"), std::string::npos) << b.output;
}

TEST(BodyCli, RenderSheetWritesAPng) {
  const std::string out = TempPath("sheet.png");
  const Result r = RunCli("body render-sheet --out " + out + " --cell-width 80 --cell-height 120");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string png = base::ReadFileToString(out).value();
  ASSERT_GT(png.size(), 1000u);
  EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
}

}  // namespace
}  // namespace posewatch::body
