// `posewatch demo` — the main job on the embedded default data.
//
// Until the evaluation stage lands this prints the plan and exits 0 (see issue: Evaluation, the report, and
// `make demo`). The stages are listed so that a user sees what the full demo will do.
#include <iostream>

#include "../command.h"

namespace posewatch::cli {
namespace {

class DemoCommand : public Command {
 public:
  std::string name() const override { return "demo"; }
  std::string help() const override {
    return "Reproduce the paper's study on the embedded synthetic benchmark and write the report";
  }
  void Configure(CLI::App& app) override {
    app.add_option("--out", out_, "Output directory")->capture_default_str();
    app.add_flag("--force", force_, "Recompute every stage even when its outputs exist");
  }
  base::Status Run(const GlobalFlags&) override {
    std::cout << "posewatch demo (output: " << out_ << ")\n"
              << "Stages:\n"
              << "  1. generate studio and street splits and a segmenter training set\n"
              << "  2. train the person segmenter\n"
              << "  3. train ATOM and its ablations (noAug, noMask, noJoint)\n"
              << "  4. score every monitor on every split\n"
              << "  5. evaluate (Tables I-III and more) and write the report\n"
              << "The stages are not implemented in this build yet; nothing was written.\n";
    return base::Status::Ok();
  }

 private:
  std::string out_ = "out/demo";
  bool force_ = false;
};

}  // namespace
POSEWATCH_REGISTER_COMMAND(DemoCommand)
}  // namespace posewatch::cli
