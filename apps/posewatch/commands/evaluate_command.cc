// `posewatch evaluate` — Tables I–III and the extended metrics, the HTML report.
#include <fstream>
#include <iostream>
#include <set>
#include <sstream>

#include "../command.h"
#include "posewatch/base/file.h"
#include "posewatch/base/json_reader.h"
#include "posewatch/data/dataset_flags.h"
#include "posewatch/eval/loss_kind.h"
#include "posewatch/io/csv.h"
#include "posewatch/pipeline/naming.h"
#include "posewatch/pipeline/score_table.h"
#include "posewatch/pipeline/study.h"
#include <nlohmann/json.hpp>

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
    app.add_option("--out", out_, "Report folder: index.html, tables.md, results.json, CSVs")->required();
    data::AddDatasetOverrideFlags(app, &overrides_);
    app.add_option("--reject-fraction", reject_fraction_, "Fraction each monitor rejects in Table III")
        ->check(CLI::Range(0.0, 0.99))
        ->capture_default_str();
    app.add_option("--mpjpe-fail-mm", mpjpe_fail_mm_, "MPJPE above which an output is a failure")
        ->capture_default_str();
    app.add_option("--iou-fail", iou_fail_, "Mask IoU below which an output is a failure")
        ->check(CLI::Range(0.0, 1.0))
        ->capture_default_str();
    app.add_option("--bootstrap", bootstrap_, "Bootstrap replicates for the 95 % intervals (0 = none)")
        ->check(CLI::Range(0, 100000))
        ->capture_default_str();
    app.add_option("--seed", seed_, "Bootstrap seed")->capture_default_str();
    app.add_option("--invalid", invalid_, "How unjudged outputs are ranked: worst|best|exclude")
        ->capture_default_str();
    app.add_option("--gallery", gallery_, "Thumbnails per gallery row (0 = no gallery)")
        ->check(CLI::Range(0, 64))
        ->capture_default_str();
    app.add_option("--gallery-monitor", gallery_monitor_, "Monitor whose rejection the gallery shows")
        ->capture_default_str();
    app.add_flag("--no-report", no_report_, "Write results.json, tables.md and CSVs only");
    app.add_option("--guarantee-epsilon", g_epsilon_,
                   "Calibrated rejection: failure recall target epsilon (0 = skip the failure-recall rows)")
        ->check(CLI::Range(0.0, 0.99))
        ->capture_default_str();
    app.add_option("--guarantee-alpha", g_alpha_,
                   "Calibrated rejection: selective-risk target alpha (0 = skip the selective-risk rows)")
        ->check(CLI::Range(0.0, 0.99))
        ->capture_default_str();
    app.add_option("--guarantee-delta", g_delta_, "Calibrated rejection: selective-risk delta")
        ->check(CLI::Range(0.001, 0.99))
        ->capture_default_str();
    app.add_option("--guarantee-unit", g_unit_, "Calibrated rejection: sequence, one_per_sequence or frame")
        ->check(CLI::IsMember({"sequence", "one_per_sequence", "frame"}))
        ->capture_default_str();
    app.add_option("--guarantee-bins", g_bins_, "Calibrated rejection: Mondrian bins (none, height, height:E0,E1,...)")
        ->capture_default_str();
    app.add_option("--partitions", g_partitions_,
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
    std::vector<pipeline::StudyInput> inputs;
    std::set<std::string> monitor_names;
    for (size_t i = 0; i < data_.size(); ++i) {
      pipeline::StudyInput in;
      in.data = data_[i];
      in.scores = SplitCommaList(scores_[i]);
      if (!losses_.empty()) in.losses = losses_[i];
      in.overrides = overrides_;  // applies to every --data
      for (const auto& path : in.scores) {
        // Through the score reader, so that a file it refuses (a shard of `score --shard`) is named here.
        POSEWATCH_ASSIGN_OR_RETURN(pipeline::ScoreCsv csv, pipeline::ReadScoreCsv(path));
        for (const pipeline::ScoreCsvMonitor& m : csv.monitors) monitor_names.insert(m.name);
      }
      inputs.push_back(std::move(in));
    }
    pipeline::StudyOptions o;
    o.out_dir = out_;
    o.evaluate.reject_fraction = reject_fraction_;
    o.evaluate.failure_thresholds[eval::LossKind::kMpjpe] = mpjpe_fail_mm_;
    o.evaluate.failure_thresholds[eval::LossKind::kMaskIoU] = iou_fail_;
    o.evaluate.bootstrap_replicates = bootstrap_;
    o.evaluate.seed = seed_;
    POSEWATCH_ASSIGN_OR_RETURN(o.evaluate.invalid_policy, eval::InvalidPolicyFromString(invalid_));
    o.tables = pipeline::PaperTableLayout({monitor_names.begin(), monitor_names.end()});
    o.write_report = !no_report_;
    o.guarantees.clear();
    POSEWATCH_ASSIGN_OR_RETURN(const eval::SamplingUnit unit, eval::SamplingUnitFromString(g_unit_));
    if (g_epsilon_ > 0) {
      eval::ConformalOptions c;
      c.guarantee = eval::GuaranteeKind::kFailureRecall;
      c.epsilon = g_epsilon_;
      c.unit = unit;
      o.guarantees.push_back(c);
    }
    if (g_alpha_ > 0) {
      eval::ConformalOptions c;
      c.guarantee = eval::GuaranteeKind::kSelectiveRisk;
      c.alpha = g_alpha_;
      c.delta = g_delta_;
      c.unit = unit;
      o.guarantees.push_back(c);
    }
    o.guarantee_bins = g_bins_;
    o.guarantee_evaluation.partitions = g_partitions_;
    o.gallery_size = gallery_;
    o.gallery_monitor = gallery_monitor_;
    for (size_t i = 0; i < data_.size(); ++i) {
      o.run_info.push_back({"data " + std::to_string(i + 1), data_[i] + SyntheticSplitInfo(data_[i])});
      o.run_info.push_back({"scores " + std::to_string(i + 1), scores_[i]});
    }
    {
      std::ostringstream opts;
      opts << "reject " << reject_fraction_ * 100 << " %, failure MPJPE > " << mpjpe_fail_mm_ << " mm, Mask IoU < "
           << iou_fail_ << ", unjudged outputs: " << invalid_;
      o.run_info.push_back({"evaluation", opts.str()});
    }
    o.run_info.push_back({"bootstrap", std::to_string(bootstrap_) + " replicates, seed " + std::to_string(seed_)});
    {
      std::ostringstream g;
      g << "failure recall epsilon " << g_epsilon_ << ", selective risk alpha " << g_alpha_ << " delta " << g_delta_
        << ", unit " << g_unit_ << ", bins " << g_bins_ << ", " << g_partitions_ << " partitions by sequence";
      o.run_info.push_back({"guarantees", g.str()});
    }
    for (const std::string& kv : run_info_) {
      const size_t eq = kv.find('=');
      if (eq == std::string::npos || eq == 0) {
        return base::InvalidArgumentError("--run-info '" + kv + "': expected KEY=VALUE");
      }
      o.run_info.push_back({kv.substr(0, eq), kv.substr(eq + 1)});
    }
    base::ConsoleProgressBar bar(ProgressOptions(global));
    o.progress = bar.Callback();
    POSEWATCH_ASSIGN_OR_RETURN(pipeline::StudyResult r, pipeline::RunStudy(inputs, o));
    bar.Finish();
    eval::TableOptions brief = o.tables;
    brief.extended = false;
    std::cout << r.results.TablesMarkdown(brief) << "\n";
    std::cout << "results: " << r.results_json_path << "\ntables:  " << r.tables_path << "\n";
    if (!r.report_path.empty()) std::cout << "report:  " << r.report_path << "\n";
    return base::Status::Ok();
  }

 private:
  // " (synthetic <domain>, N samples, seed S)" for a synthetic split folder with a readable meta.json, else "".
  static std::string SyntheticSplitInfo(const std::string& dir) {
    if (!base::PathExists(dir + "/meta.json")) return "";
    try {
      base::StatusOr<nlohmann::json> parsed = base::ReadJsonFile(dir + "/meta.json");
      if (!parsed.ok() || !parsed->is_object()) return "";
      const nlohmann::json& j = *parsed;
      std::ostringstream os;
      os << " (synthetic " << j.value("domain", std::string("?")) << ", " << j.value("samples", 0) << " samples, seed "
         << j.value("seed", uint64_t{0}) << ", " << j.value("estimator", std::string("?")) << ")";
      return os.str();
    } catch (const std::exception&) {
      return "";  // the study itself reports unreadable data
    }
  }
  std::vector<std::string> run_info_;
  std::vector<std::string> data_, scores_, losses_;
  std::string out_;
  double reject_fraction_ = 0.2;
  double mpjpe_fail_mm_ = 150.0;
  double iou_fail_ = 0.5;
  int bootstrap_ = 1000;
  uint64_t seed_ = 20200920;
  std::string invalid_ = "worst";
  int gallery_ = 8;
  std::string gallery_monitor_ = "atom";
  bool no_report_ = false;
  double g_epsilon_ = 0.1;
  double g_alpha_ = 0.05;
  double g_delta_ = 0.1;
  std::string g_unit_ = "sequence";
  std::string g_bins_ = "none";
  int g_partitions_ = 200;
  data::DatasetOverrides overrides_;
};

}  // namespace
POSEWATCH_REGISTER_COMMAND(EvaluateCommand)
}  // namespace posewatch::cli
