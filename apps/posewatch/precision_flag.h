// apps/posewatch/precision_flag.h — `--precision fp32|bf16|auto`, shared by the commands that run networks.
//
//   PrecisionFlag precision;
//   precision.Add(app);                                          // in Configure
//   POSEWATCH_ASSIGN_OR_RETURN(options.precision, learn::PrecisionFromString(precision.text()));
//   args.precision = precision.text();                           // monitors::FactoryArgs (score)
//
// Header-only and free of LibTorch, so that the core `score` command carries the flag too.
#pragma once

#include <CLI/CLI.hpp>

#include <string>

namespace posewatch::cli {

class PrecisionFlag {
 public:
  /// `what` names the networks the flag applies to, for --help.
  void Add(CLI::App& app, const std::string& what) { AddTo(app, &text_, what); }
  /// The same flag bound to a caller's string (which should start as "auto").
  static void AddTo(CLI::App& app, std::string* text, const std::string& what) {
    app.add_option("--precision", *text,
                   "Arithmetic of " + what +
                       ": fp32, bf16 (bfloat16 mixed precision, AVX-512 BF16 CPUs) or auto (bf16 where the CPU "
                       "has it, else fp32; README \"Mixed precision\")")
        ->check(CLI::IsMember({"fp32", "bf16", "auto"}))
        ->capture_default_str();
  }
  const std::string& text() const { return text_; }

 private:
  std::string text_ = "auto";
};

}  // namespace posewatch::cli
