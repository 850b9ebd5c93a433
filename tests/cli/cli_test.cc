// End-to-end checks of the CLI's contract: help, version, usage errors.
#include <gtest/gtest.h>

#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

namespace {

struct Result {
  int code;
  std::string out;  // stdout and stderr together when merge is set
};

Result RunCli(const std::string& args, bool merge_stderr = false) {
  std::string cmd = std::string(POSEWATCH_CLI_PATH) + " " + args + (merge_stderr ? " 2>&1" : " 2>/dev/null");
  FILE* pipe = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf{};
  while (size_t n = fread(buf.data(), 1, buf.size(), pipe)) out.append(buf.data(), n);
  int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

TEST(Cli, HelpListsTheSubcommands) {
  Result r = RunCli("--help");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("demo"), std::string::npos) << r.out;
}

TEST(Cli, VersionPrintsTheVersion) {
  Result r = RunCli("--version");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("posewatch 0."), std::string::npos) << r.out;
}

TEST(Cli, UnknownSubcommandExitsNonZeroWithUsageOnStderr) {
  Result quiet = RunCli("no-such-command");
  EXPECT_NE(quiet.code, 0);
  EXPECT_EQ(quiet.out, "");  // nothing on stdout
  Result r = RunCli("no-such-command", /*merge_stderr=*/true);
  EXPECT_NE(r.out.find("error"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("--help"), std::string::npos) << r.out;
}

TEST(Cli, UnknownFlagExitsNonZero) {
  EXPECT_EQ(RunCli("demo --no-such-flag").code, 2);
  EXPECT_EQ(RunCli("--threads -3 demo").code, 2);
}

TEST(Cli, NoSubcommandIsAUsageError) { EXPECT_EQ(RunCli("").code, 2); }

TEST(Cli, EverySubcommandHasHelp) {
  Result r = RunCli("demo --help");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("--out"), std::string::npos);
}

bool HasCommand(const std::string& name) {
  const Result r = RunCli("--help");
  return r.out.find("\n  " + name + " ") != std::string::npos;
}

std::string TempOut(const std::string& tag) {
  return (std::filesystem::temp_directory_path() / ("posewatch_cli_test_" + std::to_string(::getpid()) + "_" + tag))
      .string();
}

TEST(DemoCli, DryRunWithSimEstimatorKeepsTheSimulatedSplits) {
  const std::string out = TempOut("demo_sim");
  const Result r = RunCli("demo --dry-run --estimator sim --out " + out);
  std::filesystem::remove_all(out);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(r.out.find("train-estimator"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("--estimator"), std::string::npos) << "sim-graphcmr writes the splits: " << r.out;
  EXPECT_NE(r.out.find("synth --domain studio"), std::string::npos) << r.out;
}

TEST(DemoCli, DryRunLearnedTrainsTheEstimatorFirstAndSynthUsesItForTheEvaluationSplits) {
  const std::string out = TempOut("demo_learned");
  const Result r = RunCli("demo --dry-run --out " + out, /*merge_stderr=*/true);
  std::filesystem::remove_all(out);
  ASSERT_EQ(r.code, 0) << r.out;
  if (!HasCommand("train-estimator")) {
    EXPECT_NE(r.out.find("no train-estimator"), std::string::npos) << r.out;  // falls back to sim, and says so
    EXPECT_EQ(r.out.find("--estimator"), std::string::npos) << r.out;
    return;
  }
  const std::string model = out + "/models/estimator.pt";
  const size_t train = r.out.find("train-estimator --out " + model);
  ASSERT_NE(train, std::string::npos) << r.out;
  EXPECT_NE(r.out.find("--samples 5000 --epochs 15 --time-budget 780 --lr 0.0012 --clip-grad-norm 0"), std::string::npos) << r.out;
  // The quick preset trains the paper's ATOM and the probes; the ablations are the full preset's.
  EXPECT_NE(r.out.find("--arch paper --ablation none"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("--ablation noAug"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("--arch features"), std::string::npos) << r.out;
  const size_t studio = r.out.find("--out " + out + "/studio --force --estimator " + model);
  const size_t street = r.out.find("--out " + out + "/street --force --estimator " + model);
  EXPECT_NE(studio, std::string::npos) << r.out;
  EXPECT_NE(street, std::string::npos) << r.out;
  EXPECT_LT(train, studio) << "the estimator is trained before the splits it predicts";
  // The segmenter's training splits keep sim-graphcmr (only their images and masks are used).
  EXPECT_EQ(r.out.find("segtrain_studio --force --estimator"), std::string::npos) << r.out;
}

TEST(DemoCli, GivenEstimatorFileIsUsedAndAMissingOneIsAnErrorNamingIt) {
  const std::string out = TempOut("demo_file");
  const std::string missing = out + "_no_such_model.pt";
  const Result r = RunCli("demo --dry-run --estimator " + missing + " --out " + out, /*merge_stderr=*/true);
  std::filesystem::remove_all(out);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find(missing), std::string::npos) << r.out;
  if (!HasCommand("estimate")) return;
  const std::string model = out + "_given.pt";
  { std::ofstream(model) << "a model file"; }
  const Result ok = RunCli("demo --dry-run --estimator " + model + " --out " + out);
  std::filesystem::remove(model);
  std::filesystem::remove_all(out);
  ASSERT_EQ(ok.code, 0) << ok.out;
  EXPECT_EQ(ok.out.find("train-estimator"), std::string::npos) << ok.out;
  EXPECT_NE(ok.out.find("--out " + out + "/street --force --estimator " + model), std::string::npos) << ok.out;
}

}  // namespace
