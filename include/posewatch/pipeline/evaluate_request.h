// posewatch/pipeline/evaluate_request.h — the evaluation job of `posewatch evaluate` and Python's
// posewatch.evaluate(): the study (pipeline/study.h) described by the options a front end offers, with their
// defaults in one place.
//
//   pipeline::EvaluateRequest request;                       // every option at its default
//   request.inputs = {{"out/demo/studio", {"out/demo/scores_studio.csv"}, ""}};
//   request.out_dir = "out/demo/report";
//   request.bootstrap = 200;
//   POSEWATCH_ASSIGN_OR_RETURN(pipeline::StudyResult r, pipeline::Evaluate(request));
//
// Contract:
//  - The defaults are the library's own: each field's default is read from the Options it fills
//    (eval::EvaluateOptions, pipeline::StudyOptions, eval::ConformalOptions, eval::GuaranteeOptions), so a front
//    end that binds its flags or keyword arguments to a default-constructed request shows the library's defaults,
//    typed nowhere else.
//  - The study's tables hold the monitors present in the score files (pipeline::PaperTableLayout); the report's
//    header lists the datasets (with a synthetic split's domain, size, seed and estimator), the score files, the
//    options, then `run_info`.
//  - Errors: kInvalidArgument naming the field for an unknown `invalid` or `guarantee_unit`, a score file that is
//    a shard (pipeline::ReadScoreCsv), and RunStudy's errors.
//
// Thread-safety: Evaluate runs RunStudy (base::ParallelFor inside); call it from one thread.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "posewatch/base/progress.h"
#include "posewatch/base/status.h"
#include "posewatch/eval/conformal.h"
#include "posewatch/eval/evaluate.h"
#include "posewatch/eval/guarantee.h"
#include "posewatch/pipeline/study.h"

namespace posewatch::pipeline {

struct EvaluateRequest {
  /// The datasets, one column group each, with their score files. Required (at least one).
  std::vector<StudyInput> inputs;
  /// Report folder (created if missing): index.html, tables.md, results.json, CSVs. Required.
  std::string out_dir;
  /// Fraction each monitor rejects in Table III: eval::EvaluateOptions::reject_fraction.
  double reject_fraction = eval::EvaluateOptions{}.reject_fraction;
  /// MPJPE above which an output is a failure, mm: eval::EvaluateOptions::failure_thresholds' MPJPE entry.
  double mpjpe_fail_mm = eval::EvaluateOptions{}.failure_thresholds.at(eval::LossKind::kMpjpe);
  /// Mask IoU below which an output is a failure: eval::EvaluateOptions::failure_thresholds' Mask IoU entry.
  double iou_fail = eval::EvaluateOptions{}.failure_thresholds.at(eval::LossKind::kMaskIoU);
  /// Bootstrap replicates of the 95 % intervals (0 = none): eval::EvaluateOptions::bootstrap_replicates.
  int bootstrap = eval::EvaluateOptions{}.bootstrap_replicates;
  /// Bootstrap seed: eval::EvaluateOptions::seed.
  uint64_t seed = eval::EvaluateOptions{}.seed;
  /// How unjudged outputs are ranked, "worst", "best" or "exclude": eval::EvaluateOptions::invalid_policy.
  std::string invalid = std::string(eval::ToString(eval::EvaluateOptions{}.invalid_policy));
  /// Thumbnails per gallery row (0 = no gallery): StudyOptions::gallery_size.
  int gallery = StudyOptions{}.gallery_size;
  /// Monitor whose rejection the gallery shows: StudyOptions::gallery_monitor.
  std::string gallery_monitor = StudyOptions{}.gallery_monitor;
  /// Write index.html with its figures (false: results.json, tables.md and CSVs only): StudyOptions::write_report.
  bool report = StudyOptions{}.write_report;
  /// Calibrated rejection, failure recall target; 0 = no failure-recall rows. eval::ConformalOptions::epsilon.
  double guarantee_epsilon = eval::ConformalOptions{}.epsilon;
  /// Calibrated rejection, selective-risk target; 0 = no selective-risk rows. eval::ConformalOptions::alpha.
  double guarantee_alpha = eval::ConformalOptions{}.alpha;
  /// Calibrated rejection, selective-risk delta: eval::ConformalOptions::delta.
  double guarantee_delta = eval::ConformalOptions{}.delta;
  /// Calibrated rejection, exchangeable unit ("sequence", "one_per_sequence", "frame"): eval::ConformalOptions::unit.
  std::string guarantee_unit = std::string(eval::ToString(eval::ConformalOptions{}.unit));
  /// Calibrated rejection, Mondrian bins ("none", "height", "height:E0,E1,..."): StudyOptions::guarantee_bins.
  std::string guarantee_bins = StudyOptions{}.guarantee_bins;
  /// Random calibration/test partitions by sequence (0 = the fixed split only): eval::GuaranteeOptions::partitions.
  int partitions = eval::GuaranteeOptions{}.partitions;
  /// Shown in the report's header after what Evaluate lists itself, in order.
  std::vector<std::pair<std::string, std::string>> run_info;
  /// Progress of the study (StudyOptions::progress).
  base::ProgressCallback progress;

  /// The study's options for the monitors `monitors_present` (the table layout). Errors: kInvalidArgument naming
  /// `invalid` or `guarantee_unit` when not one of their names.
  base::StatusOr<StudyOptions> ToStudyOptions(const std::vector<std::string>& monitors_present) const;
};

/// Reads the monitor names of every score file (ReadScoreCsv) and runs the study. Errors: see the file comment.
base::StatusOr<StudyResult> Evaluate(const EvaluateRequest& request);

/// " (synthetic <domain>, N samples, seed S, <estimator>)" for a synthetic split folder with a readable
/// meta.json, else "" (the study itself reports unreadable data).
std::string SyntheticSplitInfo(const std::string& dir);

}  // namespace posewatch::pipeline
