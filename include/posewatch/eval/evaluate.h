// posewatch/eval/evaluate.h — every number of the evaluation for one monitor on one dataset.
//
// Input is per-sample arrays (one entry per test sample, same order everywhere): the true losses (NaN where the
// ground truth is missing), and for each monitor its badness, the losses it predicts (NaN where it predicts
// none), its valid flags and its time per sample. EvaluateMonitor computes, for each loss the dataset has:
// Pearson / Spearman / Kendall tau-b with bootstrap intervals (Tables I–II), failure detection (AUROC, AUPR,
// FPR@95%TPR), risk–coverage (AURC, E-AURC), sparsification (AUSE), the rejection improvements of Table III
// and, when validation data is given, calibrated thresholds with their achieved test rates.
//
//   eval::LossArrays truth;  truth.values[eval::LossKind::kMpjpe] = mpjpe_mm;       // [N], NaN = missing
//   eval::MonitorArrays atom;  atom.name = "atom";  atom.badness = b;  atom.valid = v;  atom.time_ms = t;
//   atom.predicted[eval::LossKind::kMpjpe] = predicted_mpjpe_mm;
//   POSEWATCH_ASSIGN_OR_RETURN(eval::MonitorEvaluation e, eval::EvaluateMonitor(truth, atom, {}));
//   e.Find(eval::LossKind::kMpjpe)->pearson.estimate;
//
// Which score ranks the samples for loss k: the monitor's prediction of k when it has one (oriented so that
// higher = worse: predicted IoU is negated), else its badness. This is also the value correlated with the true
// loss, with the true loss oriented the same way (eval::Oriented), so that in every cell higher = better
// monitor: badness vs MPJPE gives r, badness vs Mask IoU gives −r, predicted IoU vs true IoU gives r.
//
// Missing data: a sample whose true loss k is NaN is left out of every statistic of loss k.
// Invalid outputs: a sample is "unjudged" for loss k when valid[i] == 0 or its score is not finite. What then
// happens is InvalidPolicy, applied identically in every statistic:
//   kWorst   (default) the sample is rated worse than every judged one (score +inf): rejected first, always
//            predicted a failure, last in risk–coverage, tied top rank in Spearman/Kendall/AUROC. Pearson is
//            value-based and uses the largest judged score as the stand-in value.
//   kBest    rated better than every judged one (−inf; Pearson: the smallest judged score): never rejected.
//   kExclude dropped from that monitor's statistics (its rejection then compares the judged subset before and
//            after, so rows of different monitors describe different populations; num_used says how many).
// A monitor that judges no sample for loss k gets NaN ("n/a") in every metric of k (TimeM on single images).
//
// Thread-safety: EvaluateMonitor / EvaluateDataset are reentrant; bootstrap replicates run on
// EvaluateOptions::threads threads.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "posewatch/base/progress.h"
#include "posewatch/base/status.h"
#include "posewatch/eval/correlation.h"
#include "posewatch/eval/guarantee.h"
#include "posewatch/eval/loss_kind.h"
#include "posewatch/eval/selective.h"
#include "posewatch/eval/thresholds.h"

namespace posewatch::eval {

enum class InvalidPolicy { kWorst, kBest, kExclude };
/// "worst", "best", "exclude".
std::string_view ToString(InvalidPolicy policy);
/// Errors: kInvalidArgument naming the text and the accepted names.
base::StatusOr<InvalidPolicy> InvalidPolicyFromString(std::string_view name);

/// True per-sample losses of one dataset split. Each present kind holds [N] values in natural units
/// (IoU in [0,1], errors in mm), NaN where the ground truth is missing. A kind absent from the map (or all
/// NaN) is a loss the dataset does not have.
struct LossArrays {
  std::map<LossKind, std::vector<double>> values;

  /// N (0 when empty). Errors: kInvalidArgument when the kinds have different lengths (naming them).
  base::StatusOr<int64_t> NumSamples() const;
};

/// One monitor's outputs on the same samples, in the same order.
struct MonitorArrays {
  /// Monitor name as in score files ("feature", "canny", "time", "seg", "atom", "atom_noaug", ...).
  std::string name;
  /// [N] badness, higher = worse (NaN allowed where unjudged). Ranks every loss the monitor does not predict.
  std::vector<double> badness;
  /// [N] per predicted loss, natural units (NaN = not predicted for that sample).
  std::map<LossKind, std::vector<double>> predicted;
  /// [N] 1 = the monitor judged the sample, 0 = it could not. Empty = all judged.
  std::vector<uint8_t> valid;
  /// [N] wall time per sample, milliseconds. Empty = not measured (mean_time_ms is then NaN).
  std::vector<double> time_ms;

  /// Errors: kInvalidArgument naming the monitor, the field, `n` and the length found.
  base::Status Validate(int64_t n) const;
  /// The per-sample score for loss `kind` before the invalid policy: Oriented(kind, predicted) when the
  /// monitor predicts `kind`, else badness.
  std::vector<double> ScoreFor(LossKind kind) const;
};

struct EvaluateOptions {
  /// Fraction of samples each monitor rejects in Table III. Default 0.2 (paper §V-C, "worst 20 %").
  /// Valid: [0, 1).
  double reject_fraction = 0.2;
  /// Failure thresholds per loss, natural units (failure: error > t, IoU < t). Defaults: MPJPE 150 mm and
  /// Mask IoU 0.5 (outputs a perception stack should drop); REC 100 mm (about twice GraphCMR's mean REC on Human3.6M); shape 150 mm (same
  /// scale as MPJPE, its unaligned per-vertex counterpart). A missing kind or NaN disables failure detection
  /// and the failure-based threshold rules for that loss. Valid: finite or NaN; IoU thresholds in (0, 1).
  std::map<LossKind, double> failure_thresholds = {
      {LossKind::kMaskIoU, 0.5}, {LossKind::kMpjpe, 150.0}, {LossKind::kRec, 100.0}, {LossKind::kShape, 150.0}};
  /// TPR at which FprAtTpr is reported. Default 0.95 (the usual "FPR95"). Valid: (0, 1].
  double failure_tpr = 0.95;
  /// Bootstrap replicates for the correlation intervals; 0 disables the intervals. Default 1000.
  int bootstrap_replicates = 1000;
  /// Interval coverage. Default 0.95. Valid: (0, 1).
  double confidence = 0.95;
  /// Seed of the bootstrap. Every monitor of a dataset uses the same resamples (paired comparison).
  /// Default 20200920 (an arbitrary fixed value).
  uint64_t seed = 20200920;
  /// See the header comment. Default kWorst: a monitor that cannot judge an output has not vouched for it.
  InvalidPolicy invalid_policy = InvalidPolicy::kWorst;
  /// Points stored per risk–coverage curve (the AURC itself always uses every sample). Default 101. Valid: >= 2.
  int curve_points = 101;
  /// Steps of the sparsification curve and AUSE. Default 100 (1 % of the samples per step). Valid: >= 2.
  int sparsification_steps = 100;
  /// Threshold rules calibrated on validation data (only when validation data is passed). Default: catch 95 %
  /// of failures; keep a set with <= 5 % failures; the paper's 20 % rejection.
  std::vector<ThresholdRule> threshold_rules = {{ThresholdTarget::kFailureTpr, 0.95},
                                                {ThresholdTarget::kKeptFailureRate, 0.05},
                                                {ThresholdTarget::kRejectFraction, 0.2}};
  /// Threads for the bootstrap: 0 = base::NumThreads(). Results do not depend on it. Default 0.
  int threads = 0;
  /// Called once per (dataset, monitor) by EvaluateDataset; returning false cancels (kCancelled).
  base::ProgressCallback progress;

  base::Status Validate() const;
};

/// A calibrated threshold and what it achieves on the test data.
struct ThresholdReport {
  CalibratedThreshold calibration;  ///< chosen on validation data
  ThresholdRates test;              ///< the same threshold applied to the test data
};

/// Every number for one (monitor, loss).
struct LossEvaluation {
  LossKind kind = LossKind::kMpjpe;
  int64_t num_samples = 0;  ///< test samples with a true loss
  int64_t num_judged = 0;   ///< of those, judged by the monitor
  int64_t num_used = 0;     ///< entering the statistics (num_samples, or num_judged under kExclude)

  /// Oriented correlations (higher = better monitor) with bootstrap intervals (NaN when disabled).
  Interval pearson;
  Interval spearman;
  Interval kendall;

  double failure_threshold = kNaN;  ///< natural units; NaN = failure detection disabled
  int64_t num_failures = 0;
  double auroc = kNaN;
  double aupr = kNaN;
  double fpr_at_tpr = kNaN;  ///< at EvaluateOptions::failure_tpr

  double aurc = kNaN;   ///< risk unit: mm, or 1 − IoU
  double eaurc = kNaN;
  double ause = kNaN;   ///< on normalised sparsification curves (unitless)
  Curve risk_coverage;          ///< this monitor, EvaluateOptions::curve_points points
  Curve oracle_risk_coverage;   ///< ordering by the true risk (same samples)
  Curve sparsification;         ///< normalised, sparsification_steps points
  Curve oracle_sparsification;

  RejectionResult rejection;  ///< Table III cells for this monitor
  std::vector<ThresholdReport> thresholds;  ///< one per applicable rule when validation data was given
};

struct MonitorEvaluation {
  std::string name;
  int64_t num_samples = 0;  ///< N
  int64_t num_valid = 0;    ///< samples with valid[i] != 0
  double mean_time_ms = kNaN;  ///< mean of the finite time_ms entries
  std::vector<LossEvaluation> losses;  ///< in kAllLossKinds order, only the losses the dataset has

  /// The entry for `kind`, or nullptr when the dataset has no such loss.
  const LossEvaluation* Find(LossKind kind) const;
};

/// Evaluates one monitor on test data. Errors: kInvalidArgument for invalid options or arrays whose lengths
/// disagree (the message names the monitor, field, expected and found lengths).
base::StatusOr<MonitorEvaluation> EvaluateMonitor(const LossArrays& test_losses, const MonitorArrays& test_outputs,
                                                  const EvaluateOptions& options);

/// As above, plus thresholds calibrated on validation data (same monitor, other samples) for each rule in
/// options.threshold_rules (failure-based rules only for losses with a failure threshold).
base::StatusOr<MonitorEvaluation> EvaluateMonitor(const LossArrays& test_losses, const MonitorArrays& test_outputs,
                                                  const LossArrays& val_losses, const MonitorArrays& val_outputs,
                                                  const EvaluateOptions& options);

/// The oracle: a monitor whose prediction of each loss is the true loss (always valid, time NaN). Its
/// rejection row is Table III's upper bound; its E-AURC and AUSE are 0.
base::StatusOr<MonitorEvaluation> EvaluateOracle(const LossArrays& test_losses, const EvaluateOptions& options);

/// All monitors of one dataset.
struct DatasetEvaluation {
  std::string name;  ///< e.g. "studio", "street"
  int64_t num_samples = 0;
  MonitorEvaluation oracle;
  std::vector<MonitorEvaluation> monitors;  ///< in the order given
  /// Calibrated rejection with a guarantee (guarantee.h), per monitor and method; filled by the study
  /// (pipeline::StudyOptions::guarantees), empty otherwise.
  std::vector<GuaranteeEvaluation> guarantees;

  /// The monitor named `name`, or nullptr.
  const MonitorEvaluation* Find(std::string_view monitor) const;
};

/// Evaluates every monitor and the oracle on one dataset. When `val_losses` and `val_monitors` are given,
/// thresholds are calibrated per monitor on the validation monitor of the same name (a monitor missing there
/// gets no thresholds). Errors: as EvaluateMonitor; kInvalidArgument for duplicate monitor names;
/// kCancelled when options.progress returns false.
base::StatusOr<DatasetEvaluation> EvaluateDataset(const std::string& name, const LossArrays& test_losses,
                                                  const std::vector<MonitorArrays>& test_monitors,
                                                  const EvaluateOptions& options,
                                                  const LossArrays* val_losses = nullptr,
                                                  const std::vector<MonitorArrays>* val_monitors = nullptr);

}  // namespace posewatch::eval
