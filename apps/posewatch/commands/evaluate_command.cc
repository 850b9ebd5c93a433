// `posewatch evaluate` — Tables I–III and the extended metrics, the HTML report. The job is pipeline::Evaluate
// (pipeline/evaluate_request.h); the flags bind to the request's fields, whose defaults are the library's.
#include <iostream>
#include <string>
#include <vector>

#include "../command.h"
#include "posewatch/data/dataset_flags.h"
#include "posewatch/pipeline/evaluate_request.h"

namespace posewatch::cli {
namespace {

class EvaluateCommand : public Command {
 public:
  std::string name() const override { return "evaluate"; }
  std::string help() const override {
    return "Evaluate monitors against the true losses: Tables I-III, rank metrics, failure detection, "
           "risk-coverage, calibrated thresholds, and the HTML report";
  }
  void Configure(CLI::App& app) override {
    app.add_option("--data", data_, "Dataset directory or posewatch.json (repeat: one column group each)")
        ->required();
    app.add_option("--scores", scores_,
                   "Score CSV(s) from `posewatch score`, one argument per --data in the same order "
                   "(several files of one dataset: comma-separated)")
        ->required();
    app.add_option("--losses", losses_,
                   "Optional `posewatch losses` CSV per --data (default: compute the true losses)");
    app.add_option("--out", request_.out_dir, "Report folder: index.html, tables.md, results.json, CSVs")
        ->required();
    data::AddDatasetOverrideFlags(app, &overrides_);
    app.add_option("--reject-fraction", request_.reject_fraction, "Fraction each monitor rejects in Table III")
        ->check(CLI::Range(0.0, 0.99))
        ->capture_default_str();
    app.add_option("--mpjpe-fail-mm", request_.mpjpe_fail_mm, "MPJPE above which an output is a failure")
        ->capture_default_str();
    app.add_option("--iou-fail", request_.iou_fail, "Mask IoU below which an output is a failure")
        ->check(CLI::Range(0.0, 1.0))
        ->capture_default_str();
    app.add_option("--bootstrap", request_.bootstrap, "Bootstrap replicates for the 95 % intervals (0 = none)")
        ->check(CLI::Range(0, 100000))
        ->capture_default_str();
    app.add_option("--seed", request_.seed, "Bootstrap seed")->capture_default_str();
    app.add_option("--invalid", request_.invalid, "How unjudged outputs are ranked: worst|best|exclude")
        ->capture_default_str();
    app.add_option("--gallery", request_.gallery, "Thumbnails per gallery row (0 = no gallery)")
        ->check(CLI::Range(0, 64))
        ->capture_default_str();
    app.add_option("--gallery-monitor", request_.gallery_monitor, "Monitor whose rejection the gallery shows")
        ->capture_default_str();
    app.add_flag_callback("--no-report", [this] { request_.report = false; },
                          "Write results.json, tables.md and CSVs only");
    app.add_option("--guarantee-epsilon", request_.guarantee_epsilon,
                   "Calibrated rejection: failure recall target epsilon (0 = skip the failure-recall rows)")
        ->check(CLI::Range(0.0, 0.99))
        ->capture_default_str();
    app.add_option("--guarantee-alpha", request_.guarantee_alpha,
                   "Calibrated rejection: selective-risk target alpha (0 = skip the selective-risk rows)")
        ->check(CLI::Range(0.0, 0.99))
        ->capture_default_str();
    app.add_option("--guarantee-delta", request_.guarantee_delta, "Calibrated rejection: selective-risk delta")
        ->check(CLI::Range(0.001, 0.99))
        ->capture_default_str();
    app.add_option("--guarantee-unit", request_.guarantee_unit,
                   "Calibrated rejection: sequence, one_per_sequence or frame")
        ->check(CLI::IsMember({"sequence", "one_per_sequence", "frame"}))
        ->capture_default_str();
    app.add_option("--guarantee-bins", request_.guarantee_bins,
                   "Calibrated rejection: Mondrian bins (none, height, height:E0,E1,...)")
        ->capture_default_str();
    app.add_option("--partitions", request_.partitions,
                   "Calibrated rejection: random calibration/test partitions by sequence (0 = fixed split only)")
        ->check(CLI::Range(0, 100000))
        ->capture_default_str();
    app.add_option("--run-info", run_info_,
                   "KEY=VALUE shown in the report's header (repeatable; e.g. the demo's preset and stage times)");
  }
  base::Status Run(const GlobalFlags& global) override {
    if (scores_.size() != data_.size()) {
      return base::InvalidArgumentError("--scores: expected one argument per --data (" + std::to_string(data_.size()) +
                                        "), found " + std::to_string(scores_.size()));
    }
    if (!losses_.empty() && losses_.size() != data_.size()) {
      return base::InvalidArgumentError("--losses: expected none or one per --data (" + std::to_string(data_.size()) +
                                        "), found " + std::to_string(losses_.size()));
    }
    for (size_t i = 0; i < data_.size(); ++i) {
      pipeline::StudyInput in;
      in.data = data_[i];
      in.scores = SplitCommaList(scores_[i]);
      if (!losses_.empty()) in.losses = losses_[i];
      in.overrides = overrides_;  // applies to every --data
      request_.inputs.push_back(std::move(in));
    }
    for (const std::string& kv : run_info_) {
      const size_t eq = kv.find('=');
      if (eq == std::string::npos || eq == 0) {
        return base::InvalidArgumentError("--run-info '" + kv + "': expected KEY=VALUE");
      }
      request_.run_info.push_back({kv.substr(0, eq), kv.substr(eq + 1)});
    }
    base::ConsoleProgressBar bar(ProgressOptions(global));
    request_.progress = bar.Callback();
    POSEWATCH_ASSIGN_OR_RETURN(pipeline::StudyResult r, pipeline::Evaluate(request_));
    bar.Finish();
    eval::TableOptions brief = r.tables;
    brief.extended = false;
    std::cout << r.results.TablesMarkdown(brief) << "\n";
    std::cout << "results: " << r.results_json_path << "\ntables:  " << r.tables_path << "\n";
    if (!r.report_path.empty()) std::cout << "report:  " << r.report_path << "\n";
    return base::Status::Ok();
  }

 private:
  // The flags that describe the inputs (one entry per --data); every other flag is a field of the request.
  std::vector<std::string> data_, scores_, losses_;
  data::DatasetOverrides overrides_;
  std::vector<std::string> run_info_;
  pipeline::EvaluateRequest request_;
};

}  // namespace
POSEWATCH_REGISTER_COMMAND(EvaluateCommand)
}  // namespace posewatch::cli
