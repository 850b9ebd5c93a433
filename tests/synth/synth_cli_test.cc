#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include "synth_test_util.h"

namespace posewatch::synth {
namespace {
namespace fs = std::filesystem;

int RunCli(const std::string& args) {
  const std::string cmd = std::string(POSEWATCH_CLI_PATH) + " " + args + " > /dev/null 2>&1";
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

class SynthCli : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists(POSEWATCH_CLI_PATH)) GTEST_SKIP() << "CLI not built: " << POSEWATCH_CLI_PATH;
  }
};

TEST_F(SynthCli, GeneratesRefusesToOverwriteAndPreviews) {
  const std::string dir = testing::FreshTempDir("cli") + "/split";
  const std::string gen = "synth --domain street --sequences 1 --frames 2 --seed 3 --procedural-backgrounds -q --out " + dir;
  ASSERT_EQ(RunCli(gen), 0);
  EXPECT_TRUE(fs::exists(dir + "/dataset.npz"));
  EXPECT_TRUE(fs::exists(dir + "/predictions.npz"));
  EXPECT_TRUE(fs::exists(dir + "/images/s00000_f001.png"));
  EXPECT_EQ(RunCli(gen), 1) << "non-empty directory without --force";
  EXPECT_EQ(RunCli(gen + " --force"), 0);
  const std::string sheet = dir + "_sheet.png";
  EXPECT_EQ(RunCli("synth --preview " + dir + " --out " + sheet), 0);
  EXPECT_TRUE(fs::exists(sheet));
}

TEST_F(SynthCli, UsageErrorsExitWithTwo) {
  const std::string dir = testing::FreshTempDir("cli_usage");
  EXPECT_EQ(RunCli("synth --domain beach --out " + dir + "/x"), 2);
  EXPECT_EQ(RunCli("synth --preview " + dir + " --domain street --out " + dir + "/s.png"), 2);
  EXPECT_EQ(RunCli("synth --domain studio"), 2) << "--out is required";
  EXPECT_EQ(RunCli("synth --frames 0 --out " + dir + "/y"), 2);
}

TEST_F(SynthCli, EstimatorFlagNamesAMissingModelFileAndWorstNeedsPreview) {
  const std::string dir = testing::FreshTempDir("cli_estimator");
  const std::string missing = dir + "/no_such_estimator.pt";
  const std::string cmd = std::string(POSEWATCH_CLI_PATH) + " synth --sequences 1 --frames 1 --procedural-backgrounds "
                          "-q --estimator " + missing + " --out " + dir + "/split 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string output;
  char buf[512];
  while (fgets(buf, sizeof(buf), pipe) != nullptr) output += buf;
  const int rc = pclose(pipe);
  EXPECT_EQ(WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, 1) << output;
  EXPECT_NE(output.find(missing), std::string::npos) << output;
  EXPECT_FALSE(fs::exists(dir + "/split/dataset.npz"));
  EXPECT_EQ(RunCli("synth --worst 3 --out " + dir + "/x.png"), 2) << "--worst needs --preview";
  EXPECT_EQ(RunCli("synth --estimator x.pt --sim-option weight_small=1 --out " + dir + "/y"), 2);
}

TEST_F(SynthCli, PreviewWorstDrawsASheet) {
  const std::string dir = testing::FreshTempDir("cli_worst") + "/split";
  ASSERT_EQ(RunCli("synth --sequences 1 --frames 3 --seed 2 --image-width 160 --image-height 120 "
                   "--procedural-backgrounds -q --out " + dir), 0);
  const std::string sheet = dir + "_worst.png";
  EXPECT_EQ(RunCli("synth --preview " + dir + " --worst 2 --out " + sheet), 0);
  EXPECT_FALSE(cv::imread(sheet).empty());
}

}  // namespace
}  // namespace posewatch::synth
