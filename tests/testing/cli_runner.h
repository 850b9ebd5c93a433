// tests/testing/cli_runner.h — runs the posewatch CLI (POSEWATCH_CLI_PATH, set by posewatch_add_test) from a test.
//
//   testing::CliResult r = testing::RunCli("score --data " + dir + " --out " + csv);
//   ASSERT_EQ(r.code, 0) << r.out;
//
// The command line goes through the shell (quote arguments that need it); stdout and stderr are captured
// together. code is the exit status, -1 when the process did not exit normally (a signal).
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

namespace posewatch::testing {

struct CliResult {
  int code;
  std::string out;  ///< stdout and stderr, interleaved as written
};

/// Runs `posewatch [--quiet] <args>`; quiet (the default) drops progress bars and info logs.
inline CliResult RunCli(const std::string& args, bool quiet = true) {
  const std::string cmd = std::string(POSEWATCH_CLI_PATH) + (quiet ? " --quiet " : " ") + args + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  if (pipe == nullptr) return {-1, "popen failed: " + cmd};
  std::string out;
  std::array<char, 4096> buf{};
  while (size_t n = fread(buf.data(), 1, buf.size(), pipe)) out.append(buf.data(), n);
  const int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

/// Runs `posewatch <args>` and checks that it exits with `code` and that its output contains `needle` (the file,
/// field or flag the message must name). For EXPECT_TRUE / ASSERT_TRUE; a failure shows the command's output.
///   EXPECT_TRUE(testing::CliFails("score --data " + dir + " --monitors seg", 1, "--seg-masks"));
inline ::testing::AssertionResult CliFails(const std::string& args, int code, const std::string& needle) {
  const CliResult r = RunCli(args);
  if (r.code != code) {
    return ::testing::AssertionFailure() << "posewatch " << args << ": exit " << r.code << ", expected " << code
                                         << "\n" << r.out;
  }
  if (r.out.find(needle) == std::string::npos) {
    return ::testing::AssertionFailure() << "posewatch " << args << ": output does not name '" << needle << "'\n"
                                         << r.out;
  }
  return ::testing::AssertionSuccess();
}

}  // namespace posewatch::testing
