// End-to-end checks of the CLI's contract: help, version, usage errors.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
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

}  // namespace
