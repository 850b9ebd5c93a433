// `posewatch losses` end to end on the real-data fixtures: a JSON description and a bare .npz plus flags give
// the same CSV, whose values match the numpy reference; each user error exits 1 with an actionable message.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <string>

#include "data/test_util.h"
#include "posewatch/body/body_model.h"
#include "posewatch/io/csv.h"

namespace posewatch::data {
namespace {
using testing::NearOrBothNan;
using testing::ReadExpected;
using testing::Real;
using testing::TempDir;

struct Result {
  int code;
  std::string out;  // stdout (+ stderr when merged)
};

Result RunCli(const std::string& args, bool merge_stderr = true) {
  const std::string cmd = std::string(POSEWATCH_CLI_PATH) + " --quiet " + args + (merge_stderr ? " 2>&1" : " 2>/dev/null");
  FILE* pipe = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf{};
  while (size_t n = fread(buf.data(), 1, buf.size(), pipe)) out.append(buf.data(), n);
  const int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

bool Contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

TEST(LossesCommand, WritesOneRowPerSampleMatchingNumpyWithEmptyCellsForMissingGroundTruth) {
  const std::string out = TempDir("out") + "/h36m.csv";
  Result r = RunCli("losses --data " + Real("h36m_p2.json") + " --out " + out);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "dataset h36m-p2: 24 samples, mesh pred_vertices")) << r.out;
  EXPECT_TRUE(Contains(r.out, "mpjpe_mm  mean")) << r.out;
  EXPECT_TRUE(Contains(r.out, "mask_iou  no ground truth")) << r.out;
  auto table = io::ReadCsv(out);
  ASSERT_TRUE(table.ok()) << table.status().ToString();
  EXPECT_EQ(table->columns(), (std::vector<std::string>{"index", "mask_iou", "mpjpe_mm", "rec_mm", "shape_mm"}));
  ASSERT_EQ(table->num_rows(), 24);
  EXPECT_EQ(table->row(5)[2], "");  // no joint ground truth
  EXPECT_EQ(table->row(7)[3], "");  // two joints: no REC
  auto mpjpe = table->GetColumnDouble("mpjpe_mm");
  auto rec = table->GetColumnDouble("rec_mm");
  ASSERT_TRUE(mpjpe.ok() && rec.ok());
  const auto expected = ReadExpected("h36m_p2", "pred_vertices");
  for (size_t i = 0; i < expected.size(); ++i) {
    EXPECT_TRUE(NearOrBothNan(expected[i].mpjpe_mm, (*mpjpe)[i], 5e-3)) << i;
    EXPECT_TRUE(NearOrBothNan(expected[i].rec_mm, (*rec)[i], 5e-3)) << i;
  }
}

TEST(LossesCommand, BareNpzWithFlagsGivesTheSameCsvAsTheJsonDescription) {
  const std::string dir = TempDir("out");
  Result a = RunCli("losses --data " + Real("h36m_p2.json") + " --out " + dir + "/a.csv");
  Result b = RunCli("losses --data " + Real("h36m_p2.npz") + " --predictions " + Real("h36m_p2_predictions.npz") +
                    " --body-model " + Real("body/smpl_neutral.npz") + " --regressor " +
                    Real("body/J_regressor_h36m.npy") + " --out " + dir + "/b.csv");
  ASSERT_EQ(a.code, 0) << a.out;
  ASSERT_EQ(b.code, 0) << b.out;
  auto ta = io::ReadCsv(dir + "/a.csv");
  auto tb = io::ReadCsv(dir + "/b.csv");
  ASSERT_TRUE(ta.ok() && tb.ok());
  EXPECT_EQ(ta->rows(), tb->rows());
}

TEST(LossesCommand, LspPrintsGraphCmrMaskAccuracyAndF1) {
  const std::string out = TempDir("out") + "/lsp.csv";
  Result r = RunCli("losses --data " + Real("lsp.json") + " --out " + out);
  ASSERT_EQ(r.code, 0) << r.out;
  auto summary = io::ReadCsv(Real("expected_mask_summary.csv"));
  ASSERT_TRUE(summary.ok());
  double acc = 0, f1 = 0;
  ASSERT_TRUE(io::ParseCsvDouble(summary->row(0)[5], &acc));
  ASSERT_TRUE(io::ParseCsvDouble(summary->row(0)[8], &f1));
  char want[128];
  std::snprintf(want, sizeof(want), "over 24 images: accuracy %.4f, F1 %.4f", acc, f1);
  EXPECT_TRUE(Contains(r.out, want)) << r.out << "\nwanted: " << want;
  auto table = io::ReadCsv(out);
  ASSERT_TRUE(table.ok());
  auto iou = table->GetColumnDouble("mask_iou");
  ASSERT_TRUE(iou.ok());
  const auto expected = ReadExpected("lsp", "pred_vertices");
  for (size_t i = 0; i < expected.size(); ++i) EXPECT_TRUE(NearOrBothNan(expected[i].mask_iou, (*iou)[i], 1e-8)) << i;
  EXPECT_EQ(table->row(0)[2], "");  // LSP has no 3D ground truth
}

TEST(LossesCommand, PredictionCountMismatchExitsOneNamingTheFile) {
  Result r = RunCli("losses --data " + Real("h36m_p2.json") + " --predictions " +
                    Real("h36m_p2_predictions_23.npz") + " --out " + TempDir("out") + "/x.csv");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "h36m_p2_predictions_23.npz")) << r.out;
  EXPECT_TRUE(Contains(r.out, "holds 23 samples")) << r.out;
}

TEST(LossesCommand, WrongBodyModelExitsOneWithBothVertexCounts) {
  Result r = RunCli("losses --data " + Real("lsp.json") + " --body-model builtin --out " + TempDir("out") + "/x.csv");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "batch_0.npz: key 'pred_vertices' has 115 vertices per mesh, the body model has " +
                                  std::to_string(body::BodyModel::Builtin().num_vertices())))
      << r.out;
}

TEST(LossesCommand, WrongRegressorWidthExitsOneNamingTheFile) {
  Result r = RunCli("losses --data " + Real("h36m_p2.json") + " --regressor " +
                    Real("body/J_regressor_h36m_wide.npy") + " --out " + TempDir("out") + "/x.csv");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "J_regressor_h36m_wide.npy")) << r.out;
}

TEST(LossesCommand, MissingOutIsAUsageError) {
  Result r = RunCli("losses --data " + Real("h36m_p2.json"));
  EXPECT_EQ(r.code, 2) << r.out;
}

TEST(LossesCommand, UnknownMeshNameExitsOne) {
  Result r = RunCli("losses --data " + Real("h36m_p2.json") + " --mesh smpl --out " + TempDir("out") + "/x.csv");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "pred_vertices_smpl")) << r.out;  // the message lists the valid names
}

}  // namespace
}  // namespace posewatch::data
