// posewatch — the command-line tool. See README.md for the subcommands.
//
// Two executables are built from this file (apps/posewatch/CMakeLists.txt):
//   posewatch       the core: the commands that need neither LibTorch nor OpenCV's video I/O (body, losses,
//                   score, merge-scores, calibrate, evaluate, demo), so they start in milliseconds. For a command of
//                   kFullCommands, or `score` with a flag of kFullScoreFlags or a --monitors name beyond the built-in
//                   ones (it may be a learned monitor), or the top-level --help, it execs
//                   posewatch-full from its own folder with the same arguments.
//   posewatch-full  every command (POSEWATCH_CLI_FULL); in LibTorch builds it registers learn's monitor and
//                   segmentation factories (ATOM, the built-in segmenter) before parsing.
#include <CLI/CLI.hpp>

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <string_view>
#include <vector>

#include "command.h"
#ifndef POSEWATCH_CLI_FULL
#include "posewatch/cli_command_tables.h"
#endif
#include "posewatch/base/logging.h"
#include "posewatch/base/threads.h"
#include "posewatch/base/version.h"
#if defined(POSEWATCH_CLI_FULL) && defined(POSEWATCH_CLI_HAS_LEARN)
#include "posewatch/learn/registry.h"
#endif

namespace posewatch::cli {
namespace {

#ifndef POSEWATCH_CLI_FULL
// kFullCommands (they need LibTorch or OpenCV's video I/O, whose shared libraries take most of a second to load)
// and kLearnCommands (of those, the LibTorch ones) are generated from apps/posewatch/CMakeLists.txt.
// `score` flags that load a network (the learn module's factories): such a score runs in posewatch-full.
constexpr std::string_view kFullScoreFlags[] = {"--atom", "--seg-model"};
// The monitors the core's `score` builds itself (monitors::kBuiltinMonitorNames; the core does not link learn).
constexpr std::string_view kCoreMonitors[] = {"feature", "canny", "time", "seg", "motion"};
// Global options that take a value (their value is not the subcommand).
constexpr std::string_view kGlobalOptionsWithValue[] = {"--threads", "--log-level"};

template <size_t N>
bool Contains(const std::string_view (&list)[N], std::string_view s) {
  return std::find(std::begin(list), std::end(list), s) != std::end(list);
}

std::string FullBinaryPath() {
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) return "posewatch-full";
  return (self.parent_path() / "posewatch-full").string();
}

// The subcommand of a command line ("" when none) and whether it asks for the top-level help.
struct CommandLine {
  std::string command;
  bool top_level_help = false;
  bool full_score_flag = false;
};

CommandLine Inspect(int argc, char** argv) {
  CommandLine c;
  for (int i = 1; i < argc; ++i) {
    const std::string_view a = argv[i];
    if (c.command.empty()) {
      if (Contains(kGlobalOptionsWithValue, a)) {
        ++i;
      } else if (a == "-h" || a == "--help") {
        c.top_level_help = true;
      } else if (!a.empty() && a[0] != '-') {
        c.command = std::string(a);
      }
      continue;
    }
    for (std::string_view flag : kFullScoreFlags) {
      if (a == flag || (a.size() > flag.size() && a.substr(0, flag.size()) == flag && a[flag.size()] == '=')) {
        c.full_score_flag = true;
      }
    }
    // --monitors naming anything but a built-in monitor may name a learned one (its factory is in
    // posewatch-full; an unknown name is then reported with the factories that exist).
    std::string_view monitors;
    if (a == "--monitors" && i + 1 < argc) monitors = argv[i + 1];
    if (a.substr(0, 11) == "--monitors=") monitors = a.substr(11);
    while (!monitors.empty()) {
      const size_t comma = monitors.find(',');
      const std::string_view name = monitors.substr(0, comma);
      if (!name.empty() && !Contains(kCoreMonitors, name)) c.full_score_flag = true;
      if (comma == std::string_view::npos) break;
      monitors.remove_prefix(comma + 1);
    }
  }
  if (!c.command.empty()) c.top_level_help = false;
  return c;
}

// The online loop runs its own threads (decoding, detection, the per-person monitors, the annotation) beside
// LibTorch's OpenMP pool. libgomp's default lets an idle OpenMP thread spin for ~300 000 iterations after each
// parallel region, which takes the cores from those threads: on two cores a fifth of `watch`'s CPU went to
// spinning. A short spin (then sleep) gave it 10-15 % more frames per second, and cost isolated network calls
// nothing measurable (README "Mixed precision", the watch table). libgomp reads the variable when it loads, so
// it is set here, before the exec; a user's own GOMP_SPINCOUNT or OMP_WAIT_POLICY wins.
void TuneOpenMpForTheOnlineLoop(const std::string& command) {
  if (command != "watch") return;
  if (std::getenv("GOMP_SPINCOUNT") != nullptr || std::getenv("OMP_WAIT_POLICY") != nullptr) return;
  setenv("GOMP_SPINCOUNT", "3000", /*overwrite=*/0);
}

// Replaces this process by posewatch-full with the same arguments; returns (exit code 1) only when that fails.
int ExecFull(int argc, char** argv, const std::string& why, const std::string& command = "") {
  TuneOpenMpForTheOnlineLoop(command);
  const std::string path = FullBinaryPath();
  std::vector<char*> args(argv, argv + argc);
  args.push_back(nullptr);
  args[0] = const_cast<char*>(path.c_str());
  execv(path.c_str(), args.data());
  std::cerr << "posewatch: error: " << why << " runs in posewatch-full, which could not be started (" << path
            << ": " << std::strerror(errno) << ")\n";
  return 1;
}
#endif

}  // namespace

std::vector<CommandFactory>& CommandRegistry() {
  static std::vector<CommandFactory> registry;
  return registry;
}

bool RegisterCommand(CommandFactory factory) {
  CommandRegistry().push_back(std::move(factory));
  return true;
}

std::vector<std::string> SplitCommaList(const std::string& value) {
  std::vector<std::string> out;
  std::stringstream ss(value);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

bool CommandAvailable(const std::string& name) {
  for (const auto& f : CommandRegistry()) {
    if (f()->name() == name) return true;
  }
#ifndef POSEWATCH_CLI_FULL
  if (Contains(kFullCommands, name) && access(FullBinaryPath().c_str(), X_OK) == 0) {
#ifdef POSEWATCH_FULL_HAS_LEARN
    return true;
#else
    return !Contains(kLearnCommands, name);
#endif
  }
#endif
  return false;
}

base::ConsoleProgressBar::Options ProgressOptions(const GlobalFlags& global) {
  base::ConsoleProgressBar::Options o;
  o.quiet = global.quiet;
  return o;
}

namespace {

#ifndef POSEWATCH_CLI_FULL
// A command line that needs posewatch-full execs it; the exit code when that exec failed, nothing when the core
// runs the command itself.
std::optional<int> HandOverToFull(int argc, char** argv) {
  const CommandLine line = Inspect(argc, argv);
  if (Contains(kFullCommands, line.command)) return ExecFull(argc, argv, "'" + line.command + "'", line.command);
  if (line.command == "score" && line.full_score_flag) return ExecFull(argc, argv, "score with a network");
  if (line.top_level_help && access(FullBinaryPath().c_str(), X_OK) == 0) {
    return ExecFull(argc, argv, "the full --help");
  }
  return std::nullopt;
}
#endif

void AddGlobalFlags(CLI::App& app, GlobalFlags& global) {
  app.set_version_flag("--version", std::string("posewatch ") + POSEWATCH_VERSION);
  app.add_option("--threads", global.threads, "Worker threads (0 = POSEWATCH_THREADS or all cores)")
      ->check(CLI::Range(0, 4096));
  app.add_flag("-q,--quiet", global.quiet, "No progress bars; warnings and errors only");
  app.add_option("--log-level", global.log_level, "debug|info|warning|error|silent");
  app.require_subcommand(1);
  app.fallthrough();
}

// Every registered command, each configured as a subcommand of app.
std::vector<std::unique_ptr<Command>> AddCommands(CLI::App& app) {
  std::vector<std::unique_ptr<Command>> commands;
  for (const auto& factory : CommandRegistry()) {
    auto cmd = factory();
    CLI::App* sub = app.add_subcommand(cmd->name(), cmd->help());
    cmd->app = sub;
    cmd->Configure(*sub);
    commands.push_back(std::move(cmd));
  }
  return commands;
}

// Parses the command line; the exit code when parsing ends the run (help or version: 0, a usage error: 2).
std::optional<int> Parse(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);  // help to stdout, exit 0
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // Usage errors go to stderr with the usage line, exit code 2.
    std::cerr << "posewatch: error: " << e.what() << "\n";
    std::cerr << "Run 'posewatch --help' (or 'posewatch <command> --help') for usage.\n";
    return 2;
  }
  return std::nullopt;
}

// Sets the log level, the threads and the interrupt handler from the global flags; exit code 2 for an unknown
// --log-level.
std::optional<int> ApplyGlobalFlags(const GlobalFlags& global) {
  auto level = base::LogLevelFromString(global.log_level);
  if (!level.ok()) {
    std::cerr << "posewatch: error: --log-level: " << level.status().message() << "\n";
    return 2;
  }
  base::SetLogLevel(global.quiet && *level < base::LogLevel::kWarning ? base::LogLevel::kWarning : *level);
  base::ConfigureThreads(global.threads);
  base::InstallInterruptHandler();
  return std::nullopt;
}

// Runs the parsed command; its exit code (an exception is an internal error).
int RunParsedCommand(const std::vector<std::unique_ptr<Command>>& commands, const GlobalFlags& global) {
  for (auto& cmd : commands) {
    if (!cmd->app->parsed()) continue;
    base::Status status;
    try {
      status = cmd->Run(global);
    } catch (const std::exception& e) {
      status = base::InternalError(std::string("unexpected exception: ") + e.what());
    }
    if (!status.ok()) {
      std::cerr << "posewatch " << cmd->name() << ": error: " << status.ToString() << "\n";
      return cmd->ExitCodeFor(status);
    }
    return 0;
  }
  std::cerr << "posewatch: error: no command given\n";
  return 2;
}

}  // namespace
}  // namespace posewatch::cli

int main(int argc, char** argv) {
  using namespace posewatch;
  // A write beyond a file-size limit (ulimit -f) then fails with EFBIG, which the writers report naming the file,
  // instead of killing the process with SIGXFSZ mid-write. Inherited by posewatch-full across the exec.
  std::signal(SIGXFSZ, SIG_IGN);
#ifdef POSEWATCH_CLI_FULL
#ifdef POSEWATCH_CLI_HAS_LEARN
  learn::RegisterLearnFactories();  // ATOM ("atom") and the model segmenters ("model") for score / watch
#endif
#else
  if (const std::optional<int> exit_code = cli::HandOverToFull(argc, argv)) return *exit_code;
#endif
  base::TuneMalloc();
  cli::GlobalFlags global;
  CLI::App app{"posewatch " POSEWATCH_VERSION
               " — online monitoring of neural 3D human pose-and-shape estimators "
               "(Gupta & Carlone, ITSC 2020)",
               "posewatch"};
  cli::AddGlobalFlags(app, global);
  const std::vector<std::unique_ptr<cli::Command>> commands = cli::AddCommands(app);
  if (const std::optional<int> exit_code = cli::Parse(app, argc, argv)) return *exit_code;
  if (const std::optional<int> exit_code = cli::ApplyGlobalFlags(global)) return *exit_code;
  return cli::RunParsedCommand(commands, global);
}
