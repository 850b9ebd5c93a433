// `posewatch calibrate` — a monitor's reject threshold with a finite-sample guarantee (eval/conformal.h).
//
//   posewatch calibrate --data out/studio --scores scores_studio.csv --monitor canny --failure 'mpjpe_mm>150'
//       --epsilon 0.1 --out rules_canny.json                       (failure recall >= 90 %)
//   posewatch calibrate --data out/studio --scores scores_studio.csv --monitor feature,canny,time
//       --failure 'mpjpe_mm>150' --alpha 0.05 --delta 0.1 --bins height:0,80,150,inf --out rules.json
//
// The job is pipeline::Calibrate (pipeline/calibrate.h); this command binds its flags to the request's fields.
// Calibrates on the validation split (the paper's 50/10/40 split by sequence; --split to choose), builds the
// selective-risk grid and the joint map of several monitors from the train split (labels unused; --grid-split),
// writes RULES.json (monitors/reject_rules.h: the rules, each with its guarantee in words, plus a
// "calibration" block with n, the expected coverage and the method) atomically, and prints the rules.
// Several monitors in --monitor make one rule "reject if any monitor says so", calibrated jointly by a
// threshold search along the max of the monitors' train-split CDFs (eval::JointScore) — no Bonferroni split.
#include <cstdio>

#include "../command.h"
#include "posewatch/data/dataset_flags.h"
#include "posewatch/pipeline/calibrate.h"

namespace posewatch::cli {
namespace {

class CalibrateCommand : public Command {
 public:
  std::string name() const override { return "calibrate"; }
  std::string help() const override {
    return "Calibrate reject thresholds with a statistical guarantee (conformal failure recall or "
           "Learn-then-Test selective risk) and write a rules file for `score --reject`";
  }
  void Configure(CLI::App& app) override {
    app.add_option("--data", request_.data, "Dataset directory or posewatch.json (repeat for several domains)")
        ->required();
    app.add_option("--scores", scores_,
                   "Score CSV(s) from `posewatch score`, one argument per --data (several files: comma-separated)")
        ->required();
    app.add_option("--losses", request_.losses, "Optional `posewatch losses` CSV per --data (default: compute them)");
    data::AddDatasetOverrideFlags(app, &request_.overrides);
    app.add_option("--monitor", monitor_,
                   "Monitor to calibrate; several comma-separated = one joint rule (reject if any says so)")
        ->required();
    app.add_option("--failure", request_.failure,
                   "What is a failure: LOSS>VALUE (mpjpe_mm, rec_mm, shape_mm) or mask_iou<VALUE")
        ->capture_default_str();
    auto* eps = app.add_option("--epsilon", request_.epsilon,
                               "Failure recall: at most this share of failures may be accepted (e.g. 0.1)");
    auto* alpha = app.add_option("--alpha", request_.alpha,
                                 "Selective risk: at most this failure rate among accepted outputs (e.g. 0.05)");
    eps->excludes(alpha);
    app.add_option("--delta", request_.delta, "Selective risk: the bound may fail with probability delta")
        ->capture_default_str();
    app.add_option("--unit", request_.unit,
                   "Exchangeable unit: sequence (frames of a video are not exchangeable), one_per_sequence, or "
                   "frame (i.i.d. images only)")
        ->check(CLI::IsMember({"sequence", "one_per_sequence", "frame"}))
        ->capture_default_str();
    app.add_option("--bins", request_.bins,
                   "Mondrian bins: none, height (box height px; default edges 0,80,150,inf), height:E0,E1,..., or "
                   "domain (one bin per --data)")
        ->capture_default_str();
    app.add_option("--split", request_.split,
                   "Calibration split: train, validation or test (the paper's 50/10/40 parts), or all: every sample "
                   "of a dedicated calibration dataset (one monitor with --epsilon: no grid split is needed)")
        ->capture_default_str();
    app.add_option("--grid-split", request_.grid_split,
                   "Unlabelled reference split for the selective-risk grid and the joint map of several monitors")
        ->capture_default_str();
    app.add_option("--grid-points", request_.grid_points, "Selective-risk grid points")
        ->check(CLI::Range(2, 100000))
        ->capture_default_str();
    app.add_flag("--bonferroni-bins", request_.bonferroni_bins,
                 "Selective risk: divide delta by the number of bins so that all bins hold together");
    app.add_option("--seed", request_.seed, "Seed of the one_per_sequence draw")->capture_default_str();
    app.add_option("--out", request_.out, "Rules file to write (JSON, atomically)")->required();
  }

  base::Status Run(const GlobalFlags& global) override {
    request_.scores.clear();
    for (const std::string& s : scores_) request_.scores.push_back(SplitCommaList(s));
    request_.monitors = SplitCommaList(monitor_);
    POSEWATCH_ASSIGN_OR_RETURN(pipeline::CalibrateResult result, pipeline::Calibrate(request_));
    std::fputs(result.Summary().c_str(), stdout);
    (void)global;
    return base::Status::Ok();
  }

 private:
  // The comma-separated flags, split into the request's lists; every other flag is a field of the request.
  std::vector<std::string> scores_;
  std::string monitor_;
  pipeline::CalibrateRequest request_;
};

}  // namespace
POSEWATCH_REGISTER_COMMAND(CalibrateCommand)
}  // namespace posewatch::cli
