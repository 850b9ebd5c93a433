#include "posewatch/eval/thresholds.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace posewatch::eval {

std::string_view ToString(ThresholdTarget target) {
  switch (target) {
    case ThresholdTarget::kFailureTpr: return "failure_tpr";
    case ThresholdTarget::kKeptFailureRate: return "kept_failure_rate";
    case ThresholdTarget::kRejectFraction: return "reject_fraction";
  }
  return "unknown";
}

base::StatusOr<ThresholdTarget> ThresholdTargetFromString(std::string_view name) {
  std::string norm;
  for (char c : name) norm.push_back(c == '-' ? '_' : static_cast<char>(std::tolower(static_cast<unsigned char>(c))));
  for (ThresholdTarget t :
       {ThresholdTarget::kFailureTpr, ThresholdTarget::kKeptFailureRate, ThresholdTarget::kRejectFraction}) {
    if (norm == ToString(t)) return t;
  }
  return base::InvalidArgumentError("unknown threshold target '" + std::string(name) +
                                    "'; expected failure_tpr, kept_failure_rate or reject_fraction");
}

base::Status ThresholdRule::Validate() const {
  const std::string what = "ThresholdRule(" + std::string(ToString(target)) + ").level";
  switch (target) {
    case ThresholdTarget::kFailureTpr:
      if (!(level > 0.0 && level <= 1.0)) {
        return base::InvalidArgumentError(what + " must be in (0, 1], found " + std::to_string(level));
      }
      break;
    case ThresholdTarget::kKeptFailureRate:
    case ThresholdTarget::kRejectFraction:
      if (!(level >= 0.0 && level < 1.0)) {
        return base::InvalidArgumentError(what + " must be in [0, 1), found " + std::to_string(level));
      }
      break;
  }
  return base::Status::Ok();
}

std::string ThresholdRule::Describe() const {
  char buf[64];
  switch (target) {
    case ThresholdTarget::kFailureTpr: std::snprintf(buf, sizeof buf, "failure TPR >= %.3g", level); break;
    case ThresholdTarget::kKeptFailureRate: std::snprintf(buf, sizeof buf, "kept failure rate <= %.3g", level); break;
    case ThresholdTarget::kRejectFraction: std::snprintf(buf, sizeof buf, "reject <= %.3g%%", level * 100.0); break;
  }
  return buf;
}

namespace {

struct Labeled {
  std::vector<double> badness;
  std::vector<uint8_t> failure;
  int64_t failures = 0;
};

Labeled Filter(const std::vector<double>& badness, const std::vector<uint8_t>& failure) {
  Labeled l;
  for (size_t i = 0; i < badness.size(); ++i) {
    if (std::isnan(badness[i])) continue;
    l.badness.push_back(badness[i]);
    l.failure.push_back(failure[i] ? 1 : 0);
    l.failures += failure[i] ? 1 : 0;
  }
  return l;
}

ThresholdRates Rates(int64_t n, int64_t failures, int64_t rejected, int64_t rejected_failures) {
  ThresholdRates r;
  r.num_samples = n;
  r.num_failures = failures;
  r.num_rejected = rejected;
  const int64_t good = n - failures, kept = n - rejected;
  if (n > 0) r.rejected_fraction = static_cast<double>(rejected) / n;
  if (failures > 0) r.tpr = static_cast<double>(rejected_failures) / failures;
  if (good > 0) r.fpr = static_cast<double>(rejected - rejected_failures) / good;
  if (kept > 0) r.kept_failure_rate = static_cast<double>(failures - rejected_failures) / kept;
  if (rejected > 0) r.precision = static_cast<double>(rejected_failures) / rejected;
  return r;
}

}  // namespace

ThresholdRates RatesAtThreshold(const std::vector<double>& badness, const std::vector<uint8_t>& failure,
                                double threshold) {
  if (badness.size() != failure.size()) {
    throw std::invalid_argument("RatesAtThreshold: " + std::to_string(badness.size()) + " badness values and " +
                                std::to_string(failure.size()) + " labels");
  }
  const Labeled l = Filter(badness, failure);
  int64_t rejected = 0, rejected_failures = 0;
  for (size_t i = 0; i < l.badness.size(); ++i) {
    if (l.badness[i] > threshold) {
      ++rejected;
      rejected_failures += l.failure[i];
    }
  }
  return Rates(static_cast<int64_t>(l.badness.size()), l.failures, rejected, rejected_failures);
}

namespace {

// A threshold of the sweep with what it rejects: the samples with badness > threshold.
struct Candidate {
  double threshold;
  int64_t rejected, rejected_failures;
};

// Candidate thresholds from high to low: +inf (reject nothing), then, after each tie group of badness in
// decreasing order, the next lower distinct value (or -inf after the last group): threshold t rejects the
// samples with badness > t, i.e. exactly the groups swept so far.
std::vector<Candidate> SweepCandidates(const Labeled& l) {
  std::vector<size_t> order(l.badness.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return l.badness[a] > l.badness[b]; });
  std::vector<Candidate> candidates;
  candidates.push_back({kInf, 0, 0});
  int64_t rej = 0, rej_f = 0;
  size_t i = 0;
  while (i < order.size() && l.badness[order[i]] != -kInf) {  // a -inf group can never be rejected
    size_t j = i;
    while (j < order.size() && l.badness[order[j]] == l.badness[order[i]]) {
      ++rej;
      rej_f += l.failure[order[j]];
      ++j;
    }
    const double next = j < order.size() ? l.badness[order[j]] : -kInf;
    // A group at +inf can only be rejected by a finite threshold: the candidate after it is the next value.
    candidates.push_back({next, rej, rej_f});
    i = j;
  }
  return candidates;
}

// Fewest rejections (first in the sweep) whose TPR reaches the level; none without failures.
const Candidate* FirstReachingTpr(const std::vector<Candidate>& candidates, const Labeled& l, double level) {
  if (l.failures == 0) return nullptr;
  for (const Candidate& c : candidates) {
    if (static_cast<double>(c.rejected_failures) / l.failures >= level - 1e-12) return &c;
  }
  return nullptr;
}

// Fewest rejections whose kept set is non-empty and has failure rate <= level.
const Candidate* FirstKeptFailureRateAtMost(const std::vector<Candidate>& candidates, const Labeled& l,
                                            double level) {
  const int64_t n = static_cast<int64_t>(l.badness.size());
  for (const Candidate& c : candidates) {
    const int64_t kept = n - c.rejected;
    if (kept > 0 && static_cast<double>(l.failures - c.rejected_failures) / kept <= level + 1e-12) return &c;
  }
  return nullptr;
}

// Most rejections not exceeding the level (the sweep rejects more and more).
const Candidate* LastRejectFractionAtMost(const std::vector<Candidate>& candidates, const Labeled& l,
                                          double level) {
  const int64_t n = static_cast<int64_t>(l.badness.size());
  const Candidate* chosen = nullptr;
  for (const Candidate& c : candidates) {
    if (static_cast<double>(c.rejected) / n <= level + 1e-12) chosen = &c; else break;
  }
  return chosen;
}

}  // namespace

base::StatusOr<CalibratedThreshold> CalibrateThreshold(const std::vector<double>& badness,
                                                       const std::vector<uint8_t>& failure,
                                                       const ThresholdRule& rule) {
  POSEWATCH_RETURN_IF_ERROR(rule.Validate());
  if (badness.size() != failure.size()) {
    return base::InvalidArgumentError("CalibrateThreshold: badness has " + std::to_string(badness.size()) +
                                      " values but failure has " + std::to_string(failure.size()));
  }
  const Labeled l = Filter(badness, failure);
  if (l.badness.empty()) return base::InvalidArgumentError("CalibrateThreshold: no sample with a non-NaN badness");

  const std::vector<Candidate> candidates = SweepCandidates(l);
  CalibratedThreshold out;
  out.rule = rule;
  const Candidate* chosen = nullptr;
  // Without a candidate meeting the target, the threshold is the closest one can get (see the header).
  switch (rule.target) {
    case ThresholdTarget::kFailureTpr:
      chosen = FirstReachingTpr(candidates, l, rule.level);
      if (chosen == nullptr) {
        out.threshold = kInf;
        out.achievable = false;
      }
      break;
    case ThresholdTarget::kKeptFailureRate:
      chosen = FirstKeptFailureRateAtMost(candidates, l, rule.level);
      if (chosen == nullptr) {
        out.threshold = -kInf;
        out.achievable = false;
      }
      break;
    case ThresholdTarget::kRejectFraction:
      chosen = LastRejectFractionAtMost(candidates, l, rule.level);
      break;
  }
  if (chosen != nullptr) {
    out.threshold = chosen->threshold;
    out.achievable = true;
  }
  out.validation = RatesAtThreshold(l.badness, l.failure, out.threshold);
  return out;
}

}  // namespace posewatch::eval
