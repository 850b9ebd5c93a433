// posewatch — the command-line tool. See README.md for the subcommands.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <iostream>
#include <memory>
#include <sstream>
#include <vector>

#include "command.h"
#include "posewatch/base/logging.h"
#include "posewatch/base/threads.h"
#include "posewatch/base/version.h"

namespace posewatch::cli {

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

base::ConsoleProgressBar::Options ProgressOptions(const GlobalFlags& global) {
  base::ConsoleProgressBar::Options o;
  o.quiet = global.quiet;
  return o;
}

}  // namespace posewatch::cli

int main(int argc, char** argv) {
  using namespace posewatch;
  base::TuneMalloc();
  cli::GlobalFlags global;
  CLI::App app{"posewatch " POSEWATCH_VERSION
               " — online monitoring of neural 3D human pose-and-shape estimators "
               "(Gupta & Carlone, ITSC 2020)",
               "posewatch"};
  app.set_version_flag("--version", std::string("posewatch ") + POSEWATCH_VERSION);
  app.add_option("--threads", global.threads, "Worker threads (0 = POSEWATCH_THREADS or all cores)")
      ->check(CLI::Range(0, 4096));
  app.add_flag("-q,--quiet", global.quiet, "No progress bars; warnings and errors only");
  app.add_option("--log-level", global.log_level, "debug|info|warning|error|silent");
  app.require_subcommand(1);
  app.fallthrough();

  std::vector<std::unique_ptr<cli::Command>> commands;
  for (const auto& factory : cli::CommandRegistry()) {
    auto cmd = factory();
    CLI::App* sub = app.add_subcommand(cmd->name(), cmd->help());
    cmd->app = sub;
    cmd->Configure(*sub);
    commands.push_back(std::move(cmd));
  }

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

  auto level = base::LogLevelFromString(global.log_level);
  if (!level.ok()) {
    std::cerr << "posewatch: error: --log-level: " << level.status().message() << "\n";
    return 2;
  }
  base::SetLogLevel(global.quiet && *level < base::LogLevel::kWarning ? base::LogLevel::kWarning : *level);
  base::ConfigureThreads(global.threads);
  base::InstallInterruptHandler();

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
      return status.code() == base::StatusCode::kCancelled ? 130 : 1;
    }
    return 0;
  }
  std::cerr << "posewatch: error: no command given\n";
  return 2;
}
