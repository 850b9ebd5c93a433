// End to end on real-format data: `losses`, `score` and `evaluate` on the Human3.6M-like fixture (an SMPL-layout
// body model, a Fortran-ordered regressor, GraphCMR outputs, images) described by a posewatch.json — exactly as a
// user with their own SMPL, dataset and GraphCMR outputs would run them.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <array>
#include <cmath>
#include <cstdio>
#include <set>
#include <string>

#include "data/test_util.h"
#include "posewatch/base/file.h"
#include "posewatch/io/csv.h"

namespace posewatch::data {
namespace {
using testing::Real;
using testing::TempDir;

struct Result {
  int code;
  std::string out;
};

Result RunCli(const std::string& args) {
  const std::string cmd = std::string(POSEWATCH_CLI_PATH) + " --quiet " + args + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf{};
  while (size_t n = fread(buf.data(), 1, buf.size(), pipe)) out.append(buf.data(), n);
  const int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

TEST(RealDataPipeline, LossesScoreAndEvaluateRunOnAPosewatchJsonDescription) {
  const std::string help = RunCli("--help").out;
  if (help.find("  score ") == std::string::npos || help.find("  evaluate ") == std::string::npos) {
    GTEST_SKIP() << "this build of the CLI has no score / evaluate command";
  }
  const std::string dir = TempDir("run");
  const std::string json = Real("h36m_p2.json");
  Result losses = RunCli("losses --data " + json + " --out " + dir + "/losses.csv");
  ASSERT_EQ(losses.code, 0) << losses.out;
  Result score = RunCli("score --data " + json + " --monitors feature,canny --out " + dir + "/scores.csv");
  ASSERT_EQ(score.code, 0) << score.out;
  Result eval = RunCli("evaluate --data " + json + " --scores " + dir + "/scores.csv --losses " + dir +
                       "/losses.csv --bootstrap 20 --run-info 'camera rig=front left' --out " + dir + "/report");
  ASSERT_EQ(eval.code, 0) << eval.out;

  auto scores = io::ReadCsv(dir + "/scores.csv");
  ASSERT_TRUE(scores.ok()) << scores.status().ToString();
  EXPECT_EQ(scores->num_rows(), 24);

  // evaluate used our losses, on the paper's test split (last 40 %: samples 15..23, each its own sequence).
  auto ours = io::ReadCsv(dir + "/losses.csv");
  auto per_sample = io::ReadCsv(dir + "/report/per_sample_h36m-p2.csv");
  ASSERT_TRUE(ours.ok() && per_sample.ok()) << per_sample.status().ToString();
  auto our_mpjpe = ours->GetColumnDouble("mpjpe_mm");
  auto their_mpjpe = per_sample->GetColumnDouble("true_mpjpe");
  auto evaluated = per_sample->GetColumnDouble("evaluated");
  ASSERT_TRUE(our_mpjpe.ok() && their_mpjpe.ok() && evaluated.ok());
  ASSERT_EQ(their_mpjpe->size(), 24u);
  for (size_t i = 0; i < 24; ++i) {
    EXPECT_TRUE(testing::NearOrBothNan((*our_mpjpe)[i], (*their_mpjpe)[i], 1e-6 * std::abs((*our_mpjpe)[i]))) << i;
    EXPECT_EQ((*evaluated)[i], i >= 15 ? 1.0 : 0.0) << i;
  }

  auto text = base::ReadFileToString(dir + "/report/results.json");
  ASSERT_TRUE(text.ok());
  const nlohmann::json results = nlohmann::json::parse(*text);
  ASSERT_EQ(results["datasets"].size(), 1u);
  const auto& ds = results["datasets"][0];
  EXPECT_EQ(ds["name"], "h36m-p2");
  EXPECT_EQ(ds["num_samples"], 9);
  std::set<std::string> names;
  for (const auto& m : ds["monitors"]) names.insert(m["name"].get<std::string>());
  EXPECT_EQ(names, (std::set<std::string>{"feature", "canny"}));
  // Rejecting by the true loss must improve the mean MPJPE (the fixture's errors differ between samples).
  EXPECT_GT(ds["oracle"]["losses"]["mpjpe"]["rejection"]["avg_improvement_pct"].get<double>(), 0.0);
  // The report's header says what was run: the data, the score files, the evaluation options, --run-info.
  auto html = base::ReadFileToString(dir + "/report/index.html");
  ASSERT_TRUE(html.ok()) << html.status().ToString();
  EXPECT_NE(html->find("camera rig"), std::string::npos);
  EXPECT_NE(html->find("front left"), std::string::npos);
  EXPECT_NE(html->find("scores.csv"), std::string::npos);
  EXPECT_NE(html->find("failure MPJPE &gt; 150 mm"), std::string::npos);
  // A --run-info without '=' is a runtime error naming the flag; nothing is written.
  Result bad = RunCli("evaluate --data " + json + " --scores " + dir + "/scores.csv --losses " + dir +
                      "/losses.csv --run-info nokey --out " + dir + "/report_bad");
  EXPECT_EQ(bad.code, 1) << bad.out;
  EXPECT_NE(bad.out.find("--run-info 'nokey'"), std::string::npos) << bad.out;
  EXPECT_FALSE(base::PathExists(dir + "/report_bad/index.html"));
}

}  // namespace
}  // namespace posewatch::data
