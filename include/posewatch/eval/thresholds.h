// posewatch/eval/thresholds.h — calibrated rejection thresholds for the online API.
//
// Online, a monitor's badness must be turned into a decision: reject the output iff badness > threshold.
// The threshold is chosen on validation data (badness + true failure labels) to meet a target, and the rates
// it achieves are then measured on test data:
//   kFailureTpr       — reject at least `level` of the failures (e.g. 0.95), rejecting as little as possible;
//   kKeptFailureRate  — the kept outputs' failure rate is at most `level` (e.g. 0.05), keeping as many as possible;
//   kRejectFraction   — reject at most `level` of all outputs (e.g. 0.2, the paper's operating point).
//
//   eval::ThresholdRule rule{eval::ThresholdTarget::kFailureTpr, 0.95};
//   POSEWATCH_ASSIGN_OR_RETURN(auto cal, eval::CalibrateThreshold(val_badness, val_failed, rule));
//   eval::ThresholdRates test = eval::RatesAtThreshold(test_badness, test_failed, cal.threshold);
//
// Badness may be ±inf (unjudged samples under InvalidPolicy::kWorst / kBest: +inf is rejected by every finite
// threshold, −inf never); NaN samples are skipped. Thread-safety: pure functions.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/eval/correlation.h"

namespace posewatch::eval {

enum class ThresholdTarget { kFailureTpr, kKeptFailureRate, kRejectFraction };

/// "failure_tpr", "kept_failure_rate", "reject_fraction".
std::string_view ToString(ThresholdTarget target);
/// Errors: kInvalidArgument naming the text and the accepted names.
base::StatusOr<ThresholdTarget> ThresholdTargetFromString(std::string_view name);

struct ThresholdRule {
  ThresholdTarget target = ThresholdTarget::kFailureTpr;
  /// The target's level: a TPR in (0, 1] for kFailureTpr, a failure rate in [0, 1) for kKeptFailureRate,
  /// a fraction in [0, 1) for kRejectFraction.
  double level = 0.95;

  base::Status Validate() const;
  /// "failure TPR >= 0.95", "kept failure rate <= 0.05", "reject <= 20%".
  std::string Describe() const;
};

/// What a threshold does on a set of samples (reject iff badness > threshold).
struct ThresholdRates {
  int64_t num_samples = 0;   ///< samples with a non-NaN badness
  int64_t num_failures = 0;
  int64_t num_rejected = 0;
  double rejected_fraction = kNaN;  ///< num_rejected / num_samples
  double tpr = kNaN;                ///< rejected failures / failures (NaN without failures)
  double fpr = kNaN;                ///< rejected good samples / good samples (NaN without good samples)
  double kept_failure_rate = kNaN;  ///< failures among the kept / kept (NaN when nothing is kept)
  double precision = kNaN;          ///< failures among the rejected / rejected (NaN when nothing is rejected)
};

/// Rates of the rule "reject iff badness > threshold". [N] badness, [N] labels (nonzero = failure).
/// Throws std::invalid_argument on a length mismatch.
ThresholdRates RatesAtThreshold(const std::vector<double>& badness, const std::vector<uint8_t>& failure,
                                double threshold);

struct CalibratedThreshold {
  ThresholdRule rule;
  /// Reject iff badness > threshold. One of the validation badness values, +inf (reject nothing) or −inf
  /// (reject every finite value).
  double threshold = kNaN;
  /// False when no threshold meets the target on the validation data (e.g. no failures for kFailureTpr, or even
  /// the single least-bad group exceeds the kept failure rate); `threshold` is then the closest one can get:
  /// +inf for kFailureTpr without failures, −inf (reject all finite) for kKeptFailureRate.
  bool achievable = false;
  ThresholdRates validation;
};

/// Chooses the threshold for `rule` on validation data: the largest threshold (fewest rejections) that meets
/// kFailureTpr or kKeptFailureRate, the smallest threshold that rejects at most `level` for kRejectFraction.
/// Errors: kInvalidArgument for an invalid rule, a length mismatch (naming both lengths) or no non-NaN badness.
base::StatusOr<CalibratedThreshold> CalibrateThreshold(const std::vector<double>& badness,
                                                       const std::vector<uint8_t>& failure,
                                                       const ThresholdRule& rule);

}  // namespace posewatch::eval
