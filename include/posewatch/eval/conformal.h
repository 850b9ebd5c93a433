// posewatch/eval/conformal.h — rejection thresholds with a finite-sample statistical guarantee.
//
// thresholds.h picks a threshold that meets a target on the validation data; nothing says it meets it on new
// data. The methods here come with a guarantee instead. Input is a calibration set: per sample a score (higher
// = worse: a monitor's badness, or JointScore's combination of several monitors), a failure label (e.g.
// MPJPE > 150 mm) and a sequence id. The rule is "accept iff score <= max_score"; an invalid output (NaN
// score: the monitor could not judge it) is always rejected, so it counts as +inf everywhere below.
//
//   eval::ConformalOptions o;
//   o.guarantee = eval::GuaranteeKind::kFailureRecall;  o.epsilon = 0.1;  o.unit = eval::SamplingUnit::kFrame;
//   POSEWATCH_ASSIGN_OR_RETURN(eval::ConformalThreshold t, eval::CalibrateConformal(score, failed, seq, o));
//   bool accept = score_new <= t.max_score;                 // t.guarantee says what this promises
//
// The guarantees (exchangeable = the calibration units and the new unit are drawn i.i.d., or more generally
// their joint law is invariant to permutation; "unit" is a frame, or a sequence, see SamplingUnit):
//   kFailureRecall, unit frame — conformal quantile with the (n+1) correction: with n calibration failures
//     and k = floor(epsilon·(n+1)), accept iff score < s_(k), the k-th smallest failure score. For a new
//     failure exchangeable with them, P(accepted | failure) <= k/(n+1) <= epsilon, averaged over the draw of
//     the calibration set (Vovk et al. 2005; the rank of the new score among the n+1 is uniform, ties broken
//     at random, and the strict "<" keeps ties on the safe side). Without ties it is also >= epsilon −
//     1/(n+1) in expectation. k = 0 (n < 1/epsilon − 1 failures) leaves no finite threshold: reject all.
//   kFailureRecall, unit sequence — conformal risk control (Angelopoulos et al., ICLR 2024) over the n
//     calibration sequences that contain a failure, with the loss L_s(t) = share of sequence s's failures
//     accepted (monotone, in [0, 1]): the most permissive t with (Σ_s L_s(t) + 1)/(n + 1) <= epsilon. For a new
//     sequence with failures, E[share of its failures that are accepted] <= epsilon. With one failure per
//     sequence it is exactly the frame rule above.
//   kSelectiveRisk, unit frame — Learn-then-Test (Angelopoulos et al. 2021): for each grid threshold λ, the
//     null "P(failure | score <= λ) > alpha" is tested with the exact binomial p-value P(Bin(n_λ, alpha) <=
//     k_λ) (n_λ accepted calibration samples, k_λ failures among them; valid given n_λ, since the accepted
//     samples are i.i.d. from the accepted population); the grid is tested in its order (restrictive first)
//     at level delta and testing stops at the first null not rejected (fixed-sequence testing: family-wise
//     error <= delta). The most permissive rejected λ is returned. With probability >= 1 − delta over the
//     calibration set, the failure rate among accepted new outputs is <= alpha. None rejected: reject all
//     (the guarantee then holds trivially, coverage 0).
//   kSelectiveRisk, unit sequence — the same test on the per-sequence losses Y_s(λ) = (failures accepted −
//     alpha·accepted)/frames of s + alpha, in [0, 1], with a p-value of "E[Y] >= alpha": by default the
//     Waudby-Smith–Ramdas betting p-value (predictable plug-in bets; valid for any bet sequence by Ville's
//     inequality, and it adapts to the small variance of Y, which the Hoeffding–Bentkus p-value of Bates et al.
//     2021 — ConformalOptions::sequence_p_value — ignores: at 100 sequences HB needs ~60 % coverage at zero
//     failures before it can certify anything). With probability >= 1 − delta: E_s[share of s's frames that
//     are accepted failures] <= alpha · E_s[share of s's frames accepted], every sequence weighted equally —
//     the failure rate among accepted frames when sequences are drawn at random.
//   kOneFramePerSequence — one frame per calibration sequence drawn at random (seeded), then the frame
//     rules: the guarantee holds for a random frame of a new sequence, exactly, at the cost of a smaller n.
// Frames of one video are not exchangeable (neighbours share the failure), so kFrame on video claims more
// than it can prove; the sequence units are what the 50/10/40 split by sequence supports.
//
// The LTT grid must not depend on the calibration labels: build it with QuantileGrid from scores of other
// data (the train split; labels are not needed). Mondrian (group-conditional) calibration runs the method in
// each bin of a run-time-observable feature (box height, domain) on that bin's samples, so each bin gets its
// own guarantee (per bin, not simultaneous: with B bins and selective risk, all hold together with
// probability >= 1 − B·delta; set MondrianOptions::bonferroni for that). A bin without the data for a finite
// threshold (no samples, too few failures) gets the fallback rule "reject all in this bin", flagged
// fallback = true with the reason: its guarantee holds vacuously and its coverage is 0.
//
// Thread-safety: pure functions; JointScore is immutable.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/eval/correlation.h"

namespace posewatch::eval {

enum class GuaranteeKind { kFailureRecall, kSelectiveRisk };
/// "failure_recall", "selective_risk".
std::string_view ToString(GuaranteeKind kind);
/// Errors: kInvalidArgument naming the text and the accepted names.
base::StatusOr<GuaranteeKind> GuaranteeKindFromString(std::string_view name);

enum class SamplingUnit { kFrame, kOneFramePerSequence, kSequence };
/// The p-value of the sequence-unit selective-risk test (see the file comment).
enum class SequencePValue { kBetting, kHoeffdingBentkus };
/// "frame", "one_per_sequence", "sequence".
std::string_view ToString(SamplingUnit unit);
/// Errors: kInvalidArgument naming the text and the accepted names.
base::StatusOr<SamplingUnit> SamplingUnitFromString(std::string_view name);

struct ConformalOptions {
  GuaranteeKind guarantee = GuaranteeKind::kFailureRecall;
  /// kFailureRecall: the largest share of failures that may be accepted. Default 0.1 (at most 10 % of
  /// the outputs with MPJPE > 150 mm get through: a typical target of a safety case). Valid: (0, 1).
  double epsilon = 0.1;
  /// kSelectiveRisk: the largest failure rate among accepted outputs. Default 0.05. Valid: (0, 1).
  double alpha = 0.05;
  /// kSelectiveRisk: the probability that the calibration set is unlucky and the bound fails. Default 0.1.
  /// Valid: (0, 1).
  double delta = 0.1;
  /// Default kSequence: video frames are not exchangeable, sequences are (the split is by sequence).
  SamplingUnit unit = SamplingUnit::kSequence;
  /// kSelectiveRisk: candidate thresholds, tested in this order (restrictive first = ascending). Required
  /// (non-empty, no NaN) for kSelectiveRisk; see QuantileGrid.
  std::vector<double> grid;
  /// kSelectiveRisk with kSequence. Default kBetting (see the file comment).
  SequencePValue sequence_p_value = SequencePValue::kBetting;
  /// kOneFramePerSequence: seed of the frame drawn per sequence. Default 20200920 (an arbitrary fixed value).
  uint64_t seed = 20200920;

  base::Status Validate() const;
  /// "failure recall >= 90 %" or "selective risk <= 5 % w.p. >= 90 %".
  std::string DescribeTarget() const;
};

/// A calibrated threshold: accept iff score <= max_score (invalid = NaN score is never accepted).
struct ConformalThreshold {
  /// -inf = reject all; +inf is never returned (the most permissive finite rule is DBL_MAX).
  double max_score = -kInf;
  /// True when no finite threshold could be justified and the rule is "reject all" (see fallback_reason).
  bool fallback = false;
  std::string fallback_reason;
  int64_t num_samples = 0;   ///< calibration samples (frames) used (after one-per-sequence subsampling)
  int64_t num_failures = 0;  ///< of those, failures
  int64_t num_units = 0;     ///< units the guarantee counts: failures (recall, frame), failing sequences
                             ///< (recall, sequence), samples (risk, frame), sequences (risk, sequence)
  /// On the calibration samples: accepted share, accepted share of the good ones, failures accepted / failures
  /// and failures among accepted / accepted (NaN when undefined).
  double coverage = kNaN;
  double good_coverage = kNaN;
  double failure_miss_rate = kNaN;
  double selective_risk = kNaN;
  /// kSelectiveRisk: p-value of the returned threshold (NaN for recall or the fallback).
  double p_value = kNaN;
  /// The guarantee in words, with the numbers: what the rule promises and under which assumption.
  std::string guarantee;
};

/// Calibrates one threshold. [N] score (NaN = invalid = rejected; ±inf allowed), [N] failure (nonzero =
/// failure), [N] sequence ids (empty = every sample its own sequence; needed for the sequence units).
/// Errors: kInvalidArgument for invalid options or mismatched lengths (naming both). No data or too little
/// data is not an error: the result is the fallback.
base::StatusOr<ConformalThreshold> CalibrateConformal(const std::vector<double>& score,
                                                      const std::vector<uint8_t>& failure,
                                                      const std::vector<int64_t>& sequence,
                                                      const ConformalOptions& options);

struct MondrianOptions {
  ConformalOptions conformal;
  /// Divide delta by the number of bins (Bonferroni) so that the selective-risk bounds of all bins hold
  /// together with probability >= 1 − delta. Default false: each bin's guarantee is stated on its own.
  bool bonferroni = false;
  base::Status Validate() const;
};

/// Mondrian calibration: one threshold per bin 0..num_bins−1, each calibrated on the samples with bin[i] == b
/// (bin[i] < 0: in no bin, left out). Errors: as CalibrateConformal; kInvalidArgument for num_bins < 1, a bin
/// index >= num_bins or a length mismatch.
base::StatusOr<std::vector<ConformalThreshold>> CalibrateMondrian(const std::vector<double>& score,
                                                                  const std::vector<uint8_t>& failure,
                                                                  const std::vector<int64_t>& sequence,
                                                                  const std::vector<int>& bin, int num_bins,
                                                                  const MondrianOptions& options);

/// Ascending LTT grid: the quantiles of `reference` (finite values; NaN and ±inf are skipped) at levels
/// q_j = q0 + (1 − q0)·j/(points − 1), duplicates removed, then DBL_MAX (accept every valid output). The
/// reference must be independent of the calibration labels (another split; its labels are not used).
/// Empty when `reference` has no finite value. points >= 2, q0 in [0, 1] (throws std::invalid_argument).
std::vector<double> QuantileGrid(const std::vector<double>& reference, int points, double q0);

/// Where the fixed sequence should start: twice the smallest accepted share at which accepting without any
/// failure could be certified at level delta, so that testing does not stop on a hopeless or borderline first
/// point. That share: frame units m/num_samples with m = ceil(ln delta / ln(1 − alpha)) (binomial); sequence
/// unit the betting p-value's best case ((1/delta)^(1/S) − 1) / (λ_max · alpha), S = num_sequences (HB: found
/// numerically). Uses only the counts, not the labels (validity does not depend on it). In [0, 1].
double GridStart(const ConformalOptions& options, int64_t num_samples, int64_t num_sequences);

/// P(Bin(n, p) <= k), exact (log-space sum). 1 for k >= n, 0 for k < 0.
double BinomialCdf(int64_t k, int64_t n, double p);
/// Hoeffding–Bentkus p-value of the null "mean > alpha" for n i.i.d. values in [0, 1] with sample mean
/// `mean`: min(exp(−n·h(min(mean, alpha), alpha)), e·P(Bin(n, alpha) <= ceil(n·mean))), h the binary KL.
double HoeffdingBentkusPValue(double mean, int64_t n, double alpha);
/// Betting p-value of the null "E[Y] >= alpha" for i.i.d. y in [0, 1], in the given order (Waudby-Smith &
/// Ramdas 2023): capital K_t = Π (1 + λ_t (alpha − y_t)) with predictable plug-in bets λ_t = min(λ_max,
/// sqrt(2 ln(1/delta) / (n σ̂²_{t−1}))), λ_max = 0.75/(1 − alpha); p = min(1, 1/max_t K_t). 1 for no data.
double BettingPValue(const std::vector<double>& y, double alpha, double delta);

/// Several monitors as one score, so that "reject if any monitor rejects" is one threshold calibrated jointly:
/// score = max_j F_j(badness_j), F_j the empirical CDF of monitor j's badness on reference data (unlabelled,
/// disjoint from the calibration set: the train split). Accepting score <= t is "every monitor j has badness_j
/// <= MonitorThresholds(t)[j]", so the calibrated guarantee holds for the combined rule exactly (the map is
/// fixed before calibration). An invalid output of any monitor (NaN) gives +inf (rejected).
class JointScore {
 public:
  /// [M][R_j] reference badness per monitor (non-finite values skipped). Errors: kInvalidArgument when there
  /// is no monitor or a monitor has no finite reference value (naming its index).
  static base::StatusOr<JointScore> Create(const std::vector<std::vector<double>>& reference);
  /// [M][N] badness -> [N] joint scores in [0, 1] (or +inf). Throws std::invalid_argument on a shape mismatch.
  std::vector<double> Scores(const std::vector<std::vector<double>>& badness) const;
  /// Per monitor the max_badness that reproduces "joint score <= t": -inf for t < 0 (reject all), DBL_MAX
  /// when every badness passes.
  std::vector<double> MonitorThresholds(double t) const;
  int num_monitors() const { return static_cast<int>(sorted_.size()); }

 private:
  explicit JointScore(std::vector<std::vector<double>> sorted) : sorted_(std::move(sorted)) {}
  std::vector<std::vector<double>> sorted_;
};

}  // namespace posewatch::eval
