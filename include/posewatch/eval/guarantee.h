// posewatch/eval/guarantee.h — calibrated reject rules over monitors and bins, and how well their guarantee holds.
//
// conformal.h calibrates one score. Here a rule is "reject when any of these monitors' badness exceeds its
// threshold in the frame's bin": one monitor (its badness is the score), or several calibrated jointly through
// JointScore (one threshold on the combined score, so the guarantee holds for the combined rule itself — no
// Bonferroni split of epsilon or delta between monitors). EvaluateGuarantee then measures what the rule
// achieves on test data and, over many random calibration/test partitions by sequence, how often the
// guarantee is violated.
//
//   eval::CalibrationPool val = ..., test = ..., train = ...;    // per-sample arrays, see CalibrationPool
//   eval::RuleOptions ro;  ro.mondrian.conformal.epsilon = 0.1;  ro.num_bins = 3;
//   POSEWATCH_ASSIGN_OR_RETURN(eval::CalibratedRule rule, eval::CalibrateRule(val, train, ro));
//   std::vector<uint8_t> accepted = rule.Accepts(test.badness, test.bin);
//   POSEWATCH_ASSIGN_OR_RETURN(eval::GuaranteeEvaluation g, eval::EvaluateGuarantee(val, test, train, ro, {}));
//
// What "violation" means per guarantee: failure recall promises E[miss rate] <= epsilon (an average over
// calibration draws), so single partitions exceed epsilon often — the check is mean_achieved <= epsilon;
// selective risk promises P(risk > alpha) <= delta — the check is share_violating <= delta, up to the
// binomial noise of a finite number of partitions (sd = sqrt(delta(1 − delta)/partitions), 0.021 for 200).
// Partitions redraw the calibration set from the validation + test pool; the true distribution is the pool,
// so partitions are not independent draws from the population, and a rule that is exact in theory shows a
// small excess or deficit from that finite pool.
//
// Thread-safety: pure functions; a CalibratedRule is immutable.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/eval/conformal.h"

namespace posewatch::eval {

/// Per-sample arrays of a set of samples: calibration, test, or reference (unlabelled use: failure ignored).
struct CalibrationPool {
  std::vector<std::string> monitors;         ///< [M] monitor names
  std::vector<std::vector<double>> badness;  ///< [M][N], higher = worse, NaN = the monitor could not judge
  std::vector<uint8_t> failure;              ///< [N] 1 = failure (e.g. MPJPE > 150 mm)
  std::vector<int64_t> sequence;             ///< [N] sequence ids (empty = every sample its own sequence)
  std::vector<int> bin;                      ///< [N] bin index, -1 = in no bin (empty = all in bin 0)

  int64_t size() const { return failure.size(); }
  /// Errors: kInvalidArgument naming the field, the expected and the found length.
  base::Status Validate() const;
  /// The samples `idx`, in that order.
  CalibrationPool Subset(const std::vector<int64_t>& idx) const;
};

struct RuleOptions {
  /// The method. Its conformal.grid is ignored: CalibrateRule builds the grid of each bin from the reference.
  MondrianOptions mondrian;
  /// Bins 0..num_bins−1 of CalibrationPool::bin. Default 1 (no bins). Valid: >= 1.
  int num_bins = 1;
  /// Points of the selective-risk grid (QuantileGrid of the reference scores in each bin). Default 100:
  /// finer than the 1 % coverage steps anyone reads, small enough that calibrating stays cheap.
  /// Valid: [2, 100000].
  int grid_points = 100;
  base::Status Validate() const;
};

/// A calibrated rule: in bin b, accept iff badness_j <= max_badness[b][j] for every monitor j (NaN rejects).
struct CalibratedRule {
  std::vector<std::string> monitors;
  /// True when several monitors were combined through JointScore.
  bool joint = false;
  /// [B] the calibration of the (joint) score in each bin: guarantee text, n, calibration coverage, fallback.
  std::vector<ConformalThreshold> bins;
  /// [B][M] per-monitor thresholds.
  std::vector<std::vector<double>> max_badness;

  /// [N] 1 = accepted. `badness` [M][N]; `bin` [N] (empty = all bin 0; bin < 0 or >= B: rejected).
  std::vector<uint8_t> Accepts(const std::vector<std::vector<double>>& badness, const std::vector<int>& bin) const;
};

/// Calibrates on `calibration`; `reference` (same monitors, unlabelled, disjoint: the train split) gives the
/// JointScore map and the selective-risk grid. Errors: kInvalidArgument for invalid options or pools, pools
/// with different monitor lists, a reference without finite badness for some monitor.
base::StatusOr<CalibratedRule> CalibrateRule(const CalibrationPool& calibration, const CalibrationPool& reference,
                                             const RuleOptions& options);

/// Achieved on one test set (one bin or all).
struct GuaranteeOutcome {
  int64_t num_samples = 0;
  int64_t num_failures = 0;
  int64_t num_accepted = 0;
  /// failure_recall: accepted failures / failures; selective_risk: failures / accepted (0 when none accepted).
  /// NaN when undefined (no failure for recall, no sample).
  double achieved = kNaN;
  double coverage = kNaN;       ///< accepted / samples
  double good_coverage = kNaN;  ///< accepted good / good
  double risk = kNaN;           ///< failures among accepted (both methods; for the risk–coverage plot)
};

/// Statistics of one bin (or of all samples) for one rule.
struct GuaranteeStats {
  std::string label;         ///< "all" or the bin's label
  int64_t num_calibration = 0;  ///< validation samples (fixed split)
  bool fallback = false;        ///< fixed split: the calibration fell back to "reject all"
  GuaranteeOutcome test;        ///< calibrated on validation, applied to test
  GuaranteeOutcome oracle_test;  ///< the oracle calibrated the same way (when an oracle pool is given)
  /// Over the partitions where `achieved` is defined (`partitions` of them):
  int64_t partitions = 0;
  double mean_achieved = kNaN;
  double p90_violation = kNaN;    ///< 90th percentile of achieved − target
  double share_violating = kNaN;  ///< share of partitions with achieved > target
  double mean_coverage = kNaN;
  double oracle_mean_coverage = kNaN;
};

struct GuaranteeOptions {
  /// Random calibration/test partitions of the validation + test pool, by sequence. Default 200 (enough for the
  /// spread of the realised failure rate to be read to about a percent).
  /// 0 = only the fixed split. Valid: [0, 100000].
  int partitions = 200;
  /// Share of the pool's sequences that calibrate in each partition. Default 0.2 = 10 / (10 + 40), the
  /// paper's validation share of validation + test. Valid: (0, 1).
  double calibration_fraction = 0.2;
  /// Seed of the partitions. Default 13 (any fixed value: the same partitions, the same report).
  uint64_t seed = 13;
  /// Labels of bins 0..B−1 for the report ("box height [0, 80) px"); empty = "bin 0", "bin 1", ...
  std::vector<std::string> bin_labels;
  base::Status Validate() const;
};

struct GuaranteeEvaluation {
  std::string rule;  ///< monitor name, or "a+b" for a joint rule
  GuaranteeKind kind = GuaranteeKind::kFailureRecall;
  SamplingUnit unit = SamplingUnit::kSequence;
  double target = kNaN;  ///< epsilon (failure recall) or alpha (selective risk)
  double delta = kNaN;   ///< selective risk only
  std::string guarantee;  ///< the fixed split's calibration, in words (bin 0)
  GuaranteeStats overall;
  std::vector<GuaranteeStats> bins;  ///< per bin (empty when num_bins == 1)
};

/// Calibrates on `validation`, tests on `test` and, over options.partitions random partitions by sequence of
/// validation ∪ test, recalibrates and retests. `oracle_validation` / `oracle_test` (one monitor whose badness is
/// the true loss, same samples; may be null) give the oracle's coverage at the same guarantee; the oracle's
/// reference is its own validation pool (its badness is the label, so its grid cannot be label-free anyway;
/// it is an upper bound, not a deployable rule). Errors: as CalibrateRule; kInvalidArgument for invalid
/// options or pools whose monitors differ.
base::StatusOr<GuaranteeEvaluation> EvaluateGuarantee(const CalibrationPool& validation, const CalibrationPool& test,
                                                      const CalibrationPool& reference, const RuleOptions& rule,
                                                      const GuaranteeOptions& options,
                                                      const CalibrationPool* oracle_validation = nullptr,
                                                      const CalibrationPool* oracle_test = nullptr);

/// Outcome of accepted[i] on (failure, bin == b or all when b < 0) for `kind`.
GuaranteeOutcome MeasureOutcome(const std::vector<uint8_t>& accepted, const std::vector<uint8_t>& failure,
                                const std::vector<int>& bin, int b, GuaranteeKind kind);

}  // namespace posewatch::eval
