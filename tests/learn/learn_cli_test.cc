// End-to-end tests of `posewatch train` and `posewatch train-segmenter` (and the score hook of the registry) on a
// small synthetic split. Skipped when the CLI has not been built.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "posewatch/base/file.h"
#include "posewatch/learn/atom_model.h"
#include "posewatch/learn/segmentation_sources.h"
#include "posewatch/learn/segmenter_model.h"
#include "posewatch/learn/segmenter_training.h"
#include "posewatch/synth/generate.h"
#include "tiny_split.h"

extern char** environ;

namespace posewatch::learn {
namespace {

namespace fs = std::filesystem;

const char* Cli() { return POSEWATCH_CLI_PATH; }

// 10 sequences x 3 frames, so that the paper's 50/10/40 split leaves >= 3 validation samples.
const std::string& SplitDir() {
  static const std::string dir = [] {
    const fs::path d = fs::temp_directory_path() / ("posewatch_learn_cli_" + std::to_string(::getpid())) / "studio";
    testing::GenerateTinySplit(d, synth::Domain::kStudio, 10, 3, 21);
    return d.string();
  }();
  return dir;
}

std::string OutDir() {
  const fs::path d = fs::temp_directory_path() / ("posewatch_learn_cli_" + std::to_string(::getpid())) / "out";
  fs::create_directories(d);
  return d.string();
}

struct CliRun {
  int code = -1;
  std::string output;  // stdout + stderr
};

CliRun RunCli(const std::string& args) {
  const std::string log = OutDir() + "/last_run.log";
  const std::string cmd = std::string("POSEWATCH_THREADS=1 ") + Cli() + " " + args + " > " + log + " 2>&1";
  CliRun r;
  const int status = std::system(cmd.c_str());
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(log);
  std::stringstream ss;
  ss << in.rdbuf();
  r.output = ss.str();
  return r;
}

class LearnCli : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists(Cli())) GTEST_SKIP() << "posewatch CLI not built at " << Cli();
  }
};

const std::string kSmall = " --input-size 32 --batch 4 --seed 3";

TEST_F(LearnCli, TrainWritesModelAndSummaryAndPrintsTheTable) {
  const std::string model = OutDir() + "/atom_nomask.pt";
  CliRun r = RunCli("train --data " + SplitDir() + " --out " + model + " --epochs 2 --ablation noMask" + kSmall);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("r_mpjpe"), std::string::npos) << r.output;
  EXPECT_TRUE(fs::exists(OutDir() + "/atom_nomask.train.json"));
  EXPECT_FALSE(fs::exists(model + ".ckpt")) << "the checkpoint of a finished run is removed";
  auto loaded = AtomModel::Load(model);
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  EXPECT_EQ(loaded->info().ablation, "noMask");
  EXPECT_FALSE(loaded->info().architecture.use_mask);
  EXPECT_EQ(loaded->info().architecture.input_size, 32);
  EXPECT_EQ(loaded->info().dataset_size, 30);
}

TEST_F(LearnCli, UnknownAblationIsAUsageError) {
  CliRun r = RunCli("train --data " + SplitDir() + " --out " + OutDir() + "/x.pt --ablation dropout");
  EXPECT_EQ(r.code, 2) << r.output;
}

TEST_F(LearnCli, MissingDataIsARuntimeErrorNamingThePath) {
  CliRun r = RunCli("train --data " + OutDir() + "/no_such_split --out " + OutDir() + "/x.pt");
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("no_such_split"), std::string::npos) << r.output;
}

TEST_F(LearnCli, CtrlCSavesACheckpointAndResumeFinishes) {
  const std::string model = OutDir() + "/atom_interrupted.pt";
  fs::remove(model + ".ckpt");
  const std::string log = OutDir() + "/interrupted.log";
  // Start a long run, wait for the first epoch to finish, then send SIGINT as Ctrl-C would.
  std::vector<std::string> args = {Cli(), "--threads", "1", "train", "--data", SplitDir(), "--out", model,
                                   "--epochs", "500", "--patience", "0", "--input-size", "32", "--batch", "4"};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 2, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
  pid_t pid = 0;
  ASSERT_EQ(posix_spawn(&pid, Cli(), &actions, nullptr, argv.data(), environ), 0);
  posix_spawn_file_actions_destroy(&actions);
  bool saw_epoch = false;
  for (int i = 0; i < 1200 && !saw_epoch; ++i) {  // up to 120 s
    usleep(100 * 1000);
    std::ifstream in(log);
    std::stringstream ss;
    ss << in.rdbuf();
    saw_epoch = ss.str().find("ATOM epoch 1/500") != std::string::npos;
  }
  ASSERT_TRUE(saw_epoch) << "the run did not finish its first epoch in time";
  kill(pid, SIGINT);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 130);
  EXPECT_TRUE(fs::exists(model + ".ckpt"));
  EXPECT_FALSE(fs::exists(model)) << "an interrupted run writes no model file";
  // Resume with a time budget (not part of the run's identity): it continues and stops after one more epoch.
  CliRun r = RunCli("train --data " + SplitDir() + " --out " + model +
                 " --epochs 500 --patience 0 --input-size 32 --batch 4 --resume --time-budget 0.001");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("resuming ATOM training"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("time_budget"), std::string::npos) << r.output;
  EXPECT_TRUE(fs::exists(model));
}

TEST_F(LearnCli, ResumeWithoutACheckpointStartsFromScratch) {
  const std::string model = OutDir() + "/atom_fresh.pt";
  CliRun first = RunCli("train --data " + SplitDir() + " --out " + model + " --epochs 1" + kSmall);
  ASSERT_EQ(first.code, 0) << first.output;
  EXPECT_FALSE(fs::exists(model + ".ckpt"));
  // Without a checkpoint, --resume starts from scratch and succeeds.
  CliRun again = RunCli("train --data " + SplitDir() + " --out " + model + " --epochs 1 --resume" + kSmall);
  EXPECT_EQ(again.code, 0) << again.output;
}

TEST_F(LearnCli, TrainSegmenterOnGivenDataReportsHeldOutIoU) {
  const std::string seg = OutDir() + "/seg.pt";
  CliRun r = RunCli("train-segmenter --data " + SplitDir() + " --out " + seg +
                 " --epochs 1 --input-size 32 --width 4 --batch 4 --heldout 0.3");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("iou_studio"), std::string::npos) << r.output;
  auto loaded = SegmenterModel::Load(seg);
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  EXPECT_EQ(loaded->info().heldout_iou.count("studio"), 1u);
}

TEST_F(LearnCli, ScoreRunsAtomAndTheSegmenterThroughTheRegistry) {
  const std::string model = OutDir() + "/atom_for_score.pt";
  ASSERT_EQ(RunCli("train --data " + SplitDir() + " --out " + model + " --epochs 1" + kSmall).code, 0);
  const std::string seg = OutDir() + "/seg_for_score.pt";
  ASSERT_EQ(RunCli("train-segmenter --data " + SplitDir() + " --out " + seg +
                   " --epochs 1 --input-size 32 --width 4 --batch 4")
                .code,
            0);
  const std::string csv = OutDir() + "/scores.csv";
  CliRun r = RunCli("score --data " + SplitDir() + " --monitors seg,atom --seg-model " + seg + " --atom " + model +
                 " --out " + csv);
  ASSERT_EQ(r.code, 0) << r.output;
  std::ifstream in(csv);
  std::string header;
  std::getline(in, header);
  EXPECT_NE(header.find("atom_badness"), std::string::npos) << header;
  EXPECT_NE(header.find("seg_badness"), std::string::npos) << header;
}

}  // namespace
}  // namespace posewatch::learn
