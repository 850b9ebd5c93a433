// apps/posewatch/command.h — how a CLI subcommand plugs into `posewatch`.
//
// Each subcommand lives in commands/<name>_command.cc, subclasses Command and registers itself with
// POSEWATCH_REGISTER_COMMAND. The pattern is: flags -> Options -> one library call -> results on stdout,
// progress and logs on stderr, a Status turned into an exit code by main().
//
//   class FooCommand : public Command {
//    public:
//     std::string name() const override { return "foo"; }
//     std::string help() const override { return "Does foo"; }
//     void Configure(CLI::App& app) override { app.add_option("--in", in_, "input")->required(); }
//     base::Status Run(const GlobalFlags& g) override { return DoFoo(in_); }
//    private:
//     std::string in_;
//   };
//   POSEWATCH_REGISTER_COMMAND(FooCommand);
#pragma once

#include <CLI/CLI.hpp>

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "posewatch/base/progress.h"
#include "posewatch/base/status.h"

namespace posewatch::cli {

/// Flags every subcommand shares (given before or after the subcommand name).
struct GlobalFlags {
  int threads = 0;                 ///< --threads; 0 = POSEWATCH_THREADS or all cores
  bool quiet = false;              ///< --quiet: no progress bars, warnings and errors only
  std::string log_level = "info";  ///< --log-level debug|info|warning|error|silent
};

class Command {
 public:
  virtual ~Command() = default;
  virtual std::string name() const = 0;
  virtual std::string help() const = 0;
  /// Adds this command's flags (and nested subcommands) to `app`.
  virtual void Configure(CLI::App& app) = 0;
  /// Runs after flags were parsed and threads configured. Non-OK -> exit code 1 and the message on stderr.
  virtual base::Status Run(const GlobalFlags& global) = 0;
  /// The exit code for a failed Run: 130 for kCancelled (Ctrl-C), else 1. `launch` returns its failed rank's.
  virtual int ExitCodeFor(const base::Status& status) const {
    return status.code() == base::StatusCode::kCancelled ? 130 : 1;
  }
  /// Set by main(): the parsed CLI11 node of this command (to see which nested subcommand was chosen).
  CLI::App* app = nullptr;
};

using CommandFactory = std::function<std::unique_ptr<Command>()>;

/// Registry of all commands, in registration (link) order.
std::vector<CommandFactory>& CommandRegistry();
bool RegisterCommand(CommandFactory factory);

/// Whether `posewatch <name>` exists: a command of this executable, or (in the core `posewatch`) one that it
/// hands to posewatch-full when that is installed beside it (and, for learn's commands, was built with LibTorch).
bool CommandAvailable(const std::string& name);

/// A progress bar configured from the global flags.
base::ConsoleProgressBar::Options ProgressOptions(const GlobalFlags& global);

/// The items of a comma-separated flag value ("a.csv,b.csv" -> {"a.csv", "b.csv"}), empty items dropped.
std::vector<std::string> SplitCommaList(const std::string& value);

}  // namespace posewatch::cli

#define POSEWATCH_REGISTER_COMMAND(Type)                                              \
  namespace {                                                                         \
  const bool posewatch_registered_##Type = ::posewatch::cli::RegisterCommand(         \
      [] { return std::unique_ptr<::posewatch::cli::Command>(new Type()); });         \
  }
