// posewatch/pipeline/calibrate.h — the calibration job of `posewatch calibrate`: a monitor's reject threshold with a
// finite-sample guarantee (eval/conformal.h), from score CSVs and the true losses, written as a rules file for
// `score --reject` (monitors/reject_rules.h).
//
//   pipeline::CalibrateRequest request;
//   request.data = {"out/studio"};
//   request.scores = {{"out/scores_studio.csv"}};
//   request.monitors = {"canny"};
//   request.epsilon = 0.1;                                   // failure recall >= 90 %
//   request.out = "rules_canny.json";
//   POSEWATCH_ASSIGN_OR_RETURN(pipeline::CalibrateResult r, pipeline::Calibrate(request));
//   std::fputs(r.Summary().c_str(), stdout);                 // what `posewatch calibrate` prints
//
// Contract:
//  - Calibrates on `split` (the paper's 50/10/40 split by sequence) of every dataset in `data`, pooled; the
//    selective-risk grid and the joint map of several monitors come from the unlabelled `grid_split`. Several
//    names in `monitors` make one rule "reject if any monitor says so", calibrated jointly by a threshold search
//    along the max of the monitors' grid-split CDFs (eval::JointScore), with no Bonferroni split.
//  - The thresholds written are the online ones: the score CSV holds each badness to 9 significant digits and
//    calibration ran on those values, so each rule is the largest double whose 9-digit rounding the calibrated
//    rule accepts (exactly the frames whose CSV badness calibration accepted pass online).
//  - The request's fields are `posewatch calibrate`'s flags, and errors spell them as the flags ("--split all:
//    ...", "--bins: ..."): kInvalidArgument for inconsistent fields, kNotFound for missing files, and the data,
//    score and loss readers' errors naming the file.
//  - Nothing is printed; `out` is written atomically (a failed run leaves what was there).
//
// Thread-safety: Calibrate is reentrant (it writes only `out`).
#pragma once

#include <nlohmann/json.hpp>

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/data/dataset.h"
#include "posewatch/eval/conformal.h"
#include "posewatch/eval/guarantee.h"
#include "posewatch/monitors/reject_rules.h"
#include "posewatch/pipeline/calibration.h"

namespace posewatch::pipeline {

/// What to calibrate, as `posewatch calibrate`'s flags say it (each field is the flag of the same name; the
/// command splits the comma-separated --scores and --monitor into lists).
struct CalibrateRequest {
  /// Dataset directories or posewatch.json files, one per domain. Required (at least one).
  std::vector<std::string> data;
  /// Per entry of `data`: its score CSV(s) from `posewatch score`. One entry per `data`.
  std::vector<std::vector<std::string>> scores;
  /// Per entry of `data`: its `posewatch losses` CSV; empty = compute the true losses. None or one per `data`.
  std::vector<std::string> losses;
  /// Dataset description overrides, applied to every entry of `data`.
  data::DatasetOverrides overrides;
  /// Monitors to calibrate; several = one joint rule (reject if any says so). Required (at least one).
  std::vector<std::string> monitors;
  /// What is a failure (FailureSpec::Parse). Default MPJPE > 150 mm, FailureSpec's default.
  std::string failure = "mpjpe_mm>150";
  /// Failure recall: at most this share of failures may be accepted. NaN = not this method. Exactly one of
  /// `epsilon` and `alpha` is given.
  double epsilon = std::numeric_limits<double>::quiet_NaN();
  /// Selective risk: at most this failure rate among accepted outputs. NaN = not this method.
  double alpha = std::numeric_limits<double>::quiet_NaN();
  /// Selective risk: the probability that the bound fails. Default: eval::ConformalOptions's.
  double delta = eval::ConformalOptions{}.delta;
  /// Exchangeable unit: "sequence", "one_per_sequence" or "frame". Default: eval::ConformalOptions's (sequence:
  /// frames of a video are not exchangeable).
  std::string unit = std::string(eval::ToString(eval::ConformalOptions{}.unit));
  /// Mondrian bins (BinSpec::Parse): "none", "height", "height:E0,E1,...", "domain" (one bin per `data`).
  std::string bins = "none";
  /// Calibration split: "train", "validation" (or "val"), "test", or "all" (every sample of a dedicated
  /// calibration dataset; one monitor with `epsilon` only). Default validation: the paper's 10 % part.
  std::string split = "validation";
  /// The unlabelled reference split of the grid and the joint map; must differ from `split`. Default train.
  std::string grid_split = "train";
  /// Selective-risk grid points. Default: eval::RuleOptions's.
  int grid_points = eval::RuleOptions{}.grid_points;
  /// Selective risk: divide delta by the number of bins so that all bins hold together. Default false.
  bool bonferroni_bins = false;
  /// Seed of the one_per_sequence draw. Default: eval::ConformalOptions's.
  uint64_t seed = eval::ConformalOptions{}.seed;
  /// Rules file to write (JSON, atomically); empty = write nothing (the caller takes CalibrateResult::rules).
  std::string out;
};

/// One dataset of a calibration: how many samples it gave to each pool.
struct CalibrateSource {
  std::string data;
  std::string scores;  ///< its score files, comma-separated
  std::string domain;
  int64_t calibration_samples = 0;
  int64_t reference_samples = 0;
};

/// A calibrated rule set and how it was obtained.
struct CalibrateResult {
  /// The request it answers (its text fields appear as given in the calibration block and the summary).
  CalibrateRequest request;
  eval::ConformalOptions conformal;
  FailureSpec failure;
  /// The bins; for "domain", one per dataset in `data` order.
  BinSpec bins;
  std::vector<CalibrateSource> sources;
  /// Samples pooled for calibration over every dataset.
  int64_t num_calibration_samples = 0;
  eval::CalibratedRule rule;
  /// [bins · monitors], bin-major: the rules `score --reject` applies, thresholds widened to the CSV rounding.
  std::vector<monitors::RejectRule> rules;

  /// The "calibration" block of the rules file: method, target, failure, unit, splits, monitors, sources and per
  /// bin the thresholds, counts, expected coverage, p-value and the guarantee in words. Non-finite numbers are
  /// written as null (NaN) or "inf" / "-inf".
  nlohmann::json ToJson() const;
  /// What `posewatch calibrate` prints: a line naming the job, then per bin its counts, expected coverage, each
  /// monitor's threshold and the guarantee.
  std::string Summary() const;
};

/// Runs the calibration of `request` and writes `request.out` (when not empty). Errors: see the file comment.
base::StatusOr<CalibrateResult> Calibrate(const CalibrateRequest& request);

}  // namespace posewatch::pipeline
