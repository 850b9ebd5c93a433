// End-to-end tests of `posewatch train` and `posewatch train-segmenter` (and the score hook of the registry) on a
// small synthetic split, and of distributed training through `posewatch launch` (real processes on 127.0.0.1).
// Skipped when the CLI has not been built.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <thread>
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

// Starts `posewatch <args>` with its output to `log`; returns the pid.
pid_t Spawn(const std::vector<std::string>& args, const std::string& log) {
  std::vector<std::string> all = {Cli()};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 2, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, 2, 1);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, Cli(), &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  return rc == 0 ? pid : -1;
}

std::string ReadAll(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Waits up to `seconds` for `text` in the log.
bool WaitForLog(const std::string& log, const std::string& text, double seconds) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(static_cast<int64_t>(seconds * 1e3));
  while (std::chrono::steady_clock::now() < end) {
    if (ReadAll(log).find(text) != std::string::npos) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return false;
}

// The launcher's children (the ranks), from /proc.
std::vector<pid_t> Children(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/task/" + std::to_string(pid) + "/children");
  std::vector<pid_t> kids;
  pid_t k = 0;
  while (in >> k) kids.push_back(k);
  return kids;
}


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
  const pid_t pid = Spawn({"--threads", "1", "train", "--data", SplitDir(), "--out", model, "--epochs", "500",
                           "--patience", "0", "--input-size", "32", "--batch", "4"},
                          log);
  ASSERT_GT(pid, 0);
  ASSERT_TRUE(WaitForLog(log, "ATOM epoch 1/500", 120.0)) << "the run did not finish its first epoch in time";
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

TEST_F(LearnCli, PrecisionFlagReachesTheNetworksAndTheForcedFallbackSaysSo) {
  CliRun bad =
      RunCli("score --data " + SplitDir() + " --monitors feature --out " + OutDir() + "/x.csv --precision fp16");
  EXPECT_EQ(bad.code, 2) << bad.output;
  const std::string model = OutDir() + "/atom_for_precision.pt";
  ASSERT_EQ(RunCli("train --data " + SplitDir() + " --out " + model + " --epochs 1 --precision fp32" + kSmall).code, 0);
  const std::string score = "score --data " + SplitDir() + " --monitors atom --atom " + model + " --no-times --out ";
  const std::string fp32 = OutDir() + "/precision_fp32.csv", bf16 = OutDir() + "/precision_bf16.csv",
                    fallback = OutDir() + "/precision_fallback.csv";
  ASSERT_EQ(RunCli(score + fp32 + " --precision fp32").code, 0);
  CliRun asked = RunCli(score + bf16 + " --precision bf16");
  ASSERT_EQ(asked.code, 0) << asked.output;
  // POSEWATCH_DISABLE_BF16 forces the fallback: one info line, the fp32 numbers.
  const std::string log = OutDir() + "/precision_fallback.log";
  const int status = std::system(("POSEWATCH_THREADS=1 POSEWATCH_DISABLE_BF16=1 " + std::string(Cli()) + " " + score +
                                  fallback + " --precision bf16 > " + log + " 2>&1").c_str());
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << ReadAll(log);
  const std::string said = ReadAll(log);
  EXPECT_NE(said.find("precision bf16: running in fp32 (POSEWATCH_DISABLE_BF16 is set)"), std::string::npos) << said;
  EXPECT_EQ(said.find("running in fp32"), said.rfind("running in fp32")) << "one line: " << said;
  EXPECT_EQ(ReadAll(fallback), ReadAll(fp32));
  if (asked.output.find("running in fp32") == std::string::npos) {  // this CPU has bf16
    EXPECT_NE(ReadAll(bf16), ReadAll(fp32)) << "bf16 must reach ATOM's network";
  }
}

// --- posewatch launch: data-parallel training in local processes ----------------------------------------------

TEST_F(LearnCli, LaunchTrainsOnTwoRanksAndOnlyRankZeroWritesTheModel) {
  const std::string model = OutDir() + "/atom_two_ranks.pt";
  CliRun r = RunCli("launch --nproc 2 -- train --data " + SplitDir() + " --out " + model + " --epochs 1" + kSmall);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("rank 0 of 2 (global batch 8)"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("model written to"), r.output.rfind("model written to")) << "one rank writes: " << r.output;
  auto loaded = AtomModel::Load(model);
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  EXPECT_NE(loaded->info().training_options_json.find("\"world_size\":2"), std::string::npos)
      << loaded->info().training_options_json;
  EXPECT_FALSE(fs::exists(model + ".ckpt"));
}

TEST_F(LearnCli, KillingOneRankMakesTheLaunchFailWithinAMinuteNamingIt) {
  const std::string log = OutDir() + "/launch_kill.log";
  const pid_t launcher = Spawn({"launch", "--nproc", "2", "--", "train", "--data", SplitDir(), "--out",
                                OutDir() + "/atom_killed.pt", "--epochs", "1000", "--patience", "0", "--input-size",
                                "32", "--batch", "4"},
                               log);
  ASSERT_GT(launcher, 0);
  ASSERT_TRUE(WaitForLog(log, "ATOM epoch 1/1000", 120.0)) << ReadAll(log);
  const std::vector<pid_t> ranks = Children(launcher);
  ASSERT_EQ(ranks.size(), 2u) << ReadAll(log);
  const auto killed_at = std::chrono::steady_clock::now();
  ASSERT_EQ(kill(ranks[1], SIGKILL), 0);
  int status = 0;
  bool exited = false;
  while (std::chrono::steady_clock::now() - killed_at < std::chrono::seconds(60)) {
    if (waitpid(launcher, &status, WNOHANG) == launcher) {
      exited = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  if (!exited) {
    kill(launcher, SIGKILL);
    waitpid(launcher, &status, 0);
  }
  ASSERT_TRUE(exited) << "the launcher did not exit within 60 s of a rank's death\n" << ReadAll(log);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 128 + SIGKILL);
  EXPECT_NE(ReadAll(log).find("rank 1 (pid " + std::to_string(ranks[1]) + ") was killed by signal 9"),
            std::string::npos)
      << ReadAll(log);
  EXPECT_FALSE(fs::exists(OutDir() + "/atom_killed.pt"));
}

TEST_F(LearnCli, CtrlCReachesEveryRankAndTheLaunchResumes) {
  const std::string model = OutDir() + "/atom_launch_interrupted.pt";
  fs::remove(model + ".ckpt");
  const std::string log = OutDir() + "/launch_interrupted.log";
  const std::vector<std::string> train = {"train", "--data", SplitDir(), "--out", model, "--epochs", "400",
                                          "--patience", "0", "--input-size", "32", "--batch", "4"};
  std::vector<std::string> args = {"launch", "--nproc", "2", "--"};
  args.insert(args.end(), train.begin(), train.end());
  const pid_t launcher = Spawn(args, log);
  ASSERT_GT(launcher, 0);
  ASSERT_TRUE(WaitForLog(log, "ATOM epoch 1/400", 120.0)) << ReadAll(log);
  kill(launcher, SIGINT);
  int status = 0;
  waitpid(launcher, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 130) << ReadAll(log);  // both ranks cancelled after the same step
  EXPECT_NE(ReadAll(log).find("forwarding it to the ranks"), std::string::npos) << ReadAll(log);
  EXPECT_TRUE(fs::exists(model + ".ckpt")) << ReadAll(log);
  EXPECT_FALSE(fs::exists(model));
  // Every rank resumes from rank 0's checkpoint; a time budget (bookkeeping) ends the run after one more epoch.
  std::string cmd = "launch --nproc 2 --";
  for (const std::string& a : train) cmd += " " + a;
  CliRun r = RunCli(cmd + " --resume --time-budget 0.001");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("resuming ATOM training"), std::string::npos) << r.output;
  EXPECT_TRUE(fs::exists(model));
}

TEST_F(LearnCli, DistributedFlagsAndLaunchUsageErrorsNameTheFlag) {
  const std::string base = "train --data " + SplitDir() + " --out " + OutDir() + "/x.pt" + kSmall;
  CliRun r = RunCli(base + " --world-size 2 --rank 2");
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("--rank 2"), std::string::npos) << r.output;
  r = RunCli(base + " --world-size 2 --rank 1 --master nohostport");
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("--master"), std::string::npos) << r.output;
  r = RunCli("launch --nproc 2 --nnodes 2 -- " + base);
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("--master"), std::string::npos) << r.output;
  r = RunCli("launch --nproc 2 --nnodes 2 --node-rank 2 --master 127.0.0.1:1 -- " + base);
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("--node-rank"), std::string::npos) << r.output;
  r = RunCli("launch --nproc 2");
  EXPECT_EQ(r.code, 2) << r.output;
  r = RunCli("launch --nproc 2 -- score --data " + SplitDir() + " --out " + OutDir() + "/s.csv");
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("--shard"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace posewatch::learn
