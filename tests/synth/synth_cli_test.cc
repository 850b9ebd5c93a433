#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <string>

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

}  // namespace
}  // namespace posewatch::synth
