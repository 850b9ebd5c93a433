#include "posewatch/eval/evaluate.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <set>

#include "posewatch/base/logging.h"
#include "posewatch/base/rng.h"
#include "posewatch/eval/failure_detection.h"
#include "eval/weighted_correlations.h"

namespace posewatch::eval {

std::string_view ToString(InvalidPolicy policy) {
  switch (policy) {
    case InvalidPolicy::kWorst: return "worst";
    case InvalidPolicy::kBest: return "best";
    case InvalidPolicy::kExclude: return "exclude";
  }
  return "unknown";
}

base::StatusOr<InvalidPolicy> InvalidPolicyFromString(std::string_view name) {
  std::string norm;
  for (char c : name) norm.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(c))));
  for (InvalidPolicy p : {InvalidPolicy::kWorst, InvalidPolicy::kBest, InvalidPolicy::kExclude}) {
    if (norm == ToString(p)) return p;
  }
  return base::InvalidArgumentError("unknown invalid-output policy '" + std::string(name) +
                                    "'; expected worst, best or exclude");
}

base::StatusOr<int64_t> LossArrays::NumSamples() const {
  int64_t n = -1;
  LossKind first = LossKind::kMaskIoU;
  for (const auto& [kind, v] : values) {
    const int64_t len = static_cast<int64_t>(v.size());
    if (n < 0) {
      n = len;
      first = kind;
    } else if (len != n) {
      return base::InvalidArgumentError("LossArrays: '" + std::string(ToString(kind)) + "' has " +
                                        std::to_string(len) + " samples but '" + std::string(ToString(first)) +
                                        "' has " + std::to_string(n));
    }
  }
  return n < 0 ? int64_t{0} : n;
}

base::Status MonitorArrays::Validate(int64_t n) const {
  auto check = [&](const std::string& field, size_t len, bool may_be_empty) -> base::Status {
    if (static_cast<int64_t>(len) == n || (may_be_empty && len == 0)) return base::Status::Ok();
    return base::InvalidArgumentError("monitor '" + name + "': " + field + " has " + std::to_string(len) +
                                      " entries, expected " + std::to_string(n) +
                                      (may_be_empty ? " (or none)" : "") + " (one per sample)");
  };
  if (name.empty()) return base::InvalidArgumentError("MonitorArrays.name is empty");
  POSEWATCH_RETURN_IF_ERROR(check("badness", badness.size(), false));
  for (const auto& [kind, v] : predicted) {
    POSEWATCH_RETURN_IF_ERROR(check("predicted[" + std::string(ToString(kind)) + "]", v.size(), false));
  }
  POSEWATCH_RETURN_IF_ERROR(check("valid", valid.size(), true));
  POSEWATCH_RETURN_IF_ERROR(check("time_ms", time_ms.size(), true));
  return base::Status::Ok();
}

std::vector<double> MonitorArrays::ScoreFor(LossKind kind) const {
  const auto it = predicted.find(kind);
  if (it == predicted.end()) return badness;
  std::vector<double> s(it->second.size());
  for (size_t i = 0; i < s.size(); ++i) s[i] = Oriented(kind, it->second[i]);
  return s;
}

base::Status EvaluateOptions::Validate() const {
  if (!(reject_fraction >= 0.0 && reject_fraction < 1.0)) {
    return base::InvalidArgumentError("EvaluateOptions.reject_fraction must be in [0, 1), found " +
                                      std::to_string(reject_fraction));
  }
  for (const auto& [kind, t] : failure_thresholds) {
    const std::string what = "EvaluateOptions.failure_thresholds[" + std::string(ToString(kind)) + "]";
    if (std::isinf(t)) return base::InvalidArgumentError(what + " must be finite or NaN, found " + std::to_string(t));
    if (kind == LossKind::kMaskIoU && !std::isnan(t) && !(t > 0.0 && t < 1.0)) {
      return base::InvalidArgumentError(what + " must be in (0, 1), found " + std::to_string(t));
    }
  }
  if (!(failure_tpr > 0.0 && failure_tpr <= 1.0)) {
    return base::InvalidArgumentError("EvaluateOptions.failure_tpr must be in (0, 1], found " +
                                      std::to_string(failure_tpr));
  }
  if (bootstrap_replicates < 0) {
    return base::InvalidArgumentError("EvaluateOptions.bootstrap_replicates must be >= 0, found " +
                                      std::to_string(bootstrap_replicates));
  }
  if (!(confidence > 0.0 && confidence < 1.0)) {
    return base::InvalidArgumentError("EvaluateOptions.confidence must be in (0, 1), found " +
                                      std::to_string(confidence));
  }
  if (curve_points < 2) {
    return base::InvalidArgumentError("EvaluateOptions.curve_points must be >= 2, found " +
                                      std::to_string(curve_points));
  }
  if (sparsification_steps < 2) {
    return base::InvalidArgumentError("EvaluateOptions.sparsification_steps must be >= 2, found " +
                                      std::to_string(sparsification_steps));
  }
  for (const ThresholdRule& rule : threshold_rules) {
    POSEWATCH_RETURN_IF_ERROR(rule.Validate().WithContext("EvaluateOptions.threshold_rules"));
  }
  if (threads < 0) {
    return base::InvalidArgumentError("EvaluateOptions.threads must be >= 0, found " + std::to_string(threads));
  }
  return base::Status::Ok();
}

const LossEvaluation* MonitorEvaluation::Find(LossKind kind) const {
  for (const LossEvaluation& e : losses) {
    if (e.kind == kind) return &e;
  }
  return nullptr;
}

const MonitorEvaluation* DatasetEvaluation::Find(std::string_view monitor) const {
  if (monitor == oracle.name && !oracle.name.empty()) return &oracle;
  for (const MonitorEvaluation& m : monitors) {
    if (m.name == monitor) return &m;
  }
  return nullptr;
}

namespace {

// One loss of one monitor after the missing-data rule and the invalid policy.
struct Prepared {
  std::vector<double> loss;           // natural units
  std::vector<double> score;          // ±inf for unjudged (kWorst / kBest)
  std::vector<double> pearson_score;  // ±inf replaced by the extreme judged score
  int64_t num_samples = 0;
  int64_t num_judged = 0;
};

Prepared Prepare(const std::vector<double>& truth, const MonitorArrays& m, LossKind kind, InvalidPolicy policy) {
  const std::vector<double> raw = m.ScoreFor(kind);
  Prepared p;
  double lo = kInf, hi = -kInf;
  for (size_t i = 0; i < truth.size(); ++i) {
    if (std::isnan(truth[i])) continue;
    ++p.num_samples;
    const bool judged = (m.valid.empty() || m.valid[i] != 0) && std::isfinite(raw[i]);
    double s = raw[i];
    if (judged) {
      ++p.num_judged;
      lo = std::min(lo, s);
      hi = std::max(hi, s);
    } else if (policy == InvalidPolicy::kExclude) {
      continue;
    } else {
      s = policy == InvalidPolicy::kWorst ? kInf : -kInf;
    }
    p.loss.push_back(truth[i]);
    p.score.push_back(s);
  }
  p.pearson_score = p.score;
  for (double& s : p.pearson_score) {
    if (s == kInf) s = p.num_judged > 0 ? hi : kNaN;
    if (s == -kInf) s = p.num_judged > 0 ? lo : kNaN;
  }
  return p;
}

std::vector<double> Map(const std::vector<double>& v, double (*fn)(LossKind, double), LossKind kind) {
  std::vector<double> out(v.size());
  for (size_t i = 0; i < v.size(); ++i) out[i] = fn(kind, v[i]);
  return out;
}

std::vector<uint8_t> Labels(const std::vector<double>& loss, LossKind kind, double threshold) {
  std::vector<uint8_t> out(loss.size());
  for (size_t i = 0; i < loss.size(); ++i) out[i] = IsFailure(kind, loss[i], threshold) ? 1 : 0;
  return out;
}

struct ValidationData {
  const LossArrays* losses;
  const MonitorArrays* outputs;
};

base::StatusOr<LossEvaluation> EvaluateLoss(LossKind kind, const std::vector<double>& truth, const MonitorArrays& m,
                                            const EvaluateOptions& options, const ValidationData* val,
                                            int bootstrap_replicates) {
  LossEvaluation e;
  e.kind = kind;
  const Prepared p = Prepare(truth, m, kind, options.invalid_policy);
  e.num_samples = p.num_samples;
  e.num_judged = p.num_judged;
  e.num_used = static_cast<int64_t>(p.loss.size());
  const auto thr_it = options.failure_thresholds.find(kind);
  e.failure_threshold = thr_it == options.failure_thresholds.end() ? kNaN : thr_it->second;
  const bool has_failures = !std::isnan(e.failure_threshold);
  const std::vector<uint8_t> failed = Labels(p.loss, kind, e.failure_threshold);
  for (uint8_t f : failed) e.num_failures += f;
  e.rejection.num_samples = e.num_used;
  if (e.num_judged == 0) return e;  // the monitor does not apply: every metric stays n/a

  const std::vector<double> truth_oriented = Map(p.loss, Oriented, kind);
  const std::vector<double> risk = Map(p.loss, ToRisk, kind);
  e.pearson.estimate = Pearson(p.pearson_score, truth_oriented);
  e.spearman.estimate = Spearman(p.score, truth_oriented);
  e.kendall.estimate = KendallTauB(p.score, truth_oriented);
  if (bootstrap_replicates > 0 && e.num_used > 0) {
    BootstrapOptions bo;
    bo.replicates = bootstrap_replicates;
    bo.confidence = options.confidence;
    bo.seed = base::Mix64(options.seed ^ (0x9E3779B97F4A7C15ULL * (static_cast<uint64_t>(kind) + 1)));
    bo.threads = options.threads;
    // Sorted once; each replicate is then a multiplicity vector (see weighted_correlations.h).
    const internal::WeightedCorrelations wc(p.pearson_score, p.score, truth_oriented);
    POSEWATCH_ASSIGN_OR_RETURN(std::vector<Interval> ci,
                               BootstrapCI(e.num_used, 3,
                                           [&](const std::vector<int64_t>& idx, double* out) {
                                             std::vector<int32_t> counts(idx.size(), 0);
                                             for (int64_t i : idx) ++counts[static_cast<size_t>(i)];
                                             wc.Compute(counts, out);
                                           },
                                           bo));
    // Keep the point estimates of the exact functions (identical up to summation order).
    ci[0].estimate = e.pearson.estimate;
    ci[1].estimate = e.spearman.estimate;
    ci[2].estimate = e.kendall.estimate;
    e.pearson = ci[0];
    e.spearman = ci[1];
    e.kendall = ci[2];
  }

  if (has_failures) {
    e.auroc = Auroc(p.score, failed);
    e.aupr = Aupr(p.score, failed);
    e.fpr_at_tpr = FprAtTpr(p.score, failed, options.failure_tpr);
  }
  e.aurc = Aurc(p.score, risk);
  e.eaurc = Eaurc(p.score, risk);
  e.ause = Ause(p.score, risk, options.sparsification_steps);
  e.risk_coverage = RiskCoverageCurve(p.score, risk, options.curve_points);
  e.oracle_risk_coverage = RiskCoverageCurve(risk, risk, options.curve_points);
  e.sparsification = SparsificationCurve(p.score, risk, options.sparsification_steps, true);
  e.oracle_sparsification = SparsificationCurve(risk, risk, options.sparsification_steps, true);
  e.rejection = RejectionImprovement(p.loss, kind, p.score, options.reject_fraction);

  if (val != nullptr) {
    const auto vit = val->losses->values.find(kind);
    if (vit != val->losses->values.end()) {
      const Prepared vp = Prepare(vit->second, *val->outputs, kind, options.invalid_policy);
      const std::vector<uint8_t> val_failed = Labels(vp.loss, kind, e.failure_threshold);
      for (const ThresholdRule& rule : options.threshold_rules) {
        if (rule.target != ThresholdTarget::kRejectFraction && !has_failures) continue;
        if (vp.loss.empty()) continue;
        POSEWATCH_ASSIGN_OR_RETURN(CalibratedThreshold cal, CalibrateThreshold(vp.score, val_failed, rule));
        ThresholdReport report;
        report.calibration = cal;
        report.test = RatesAtThreshold(p.score, failed, cal.threshold);
        e.thresholds.push_back(std::move(report));
      }
    }
  }
  return e;
}

base::StatusOr<MonitorEvaluation> EvaluateImpl(const LossArrays& test_losses, const MonitorArrays& outputs,
                                               const EvaluateOptions& options, const ValidationData* val,
                                               int bootstrap_replicates) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  POSEWATCH_ASSIGN_OR_RETURN(const int64_t n, test_losses.NumSamples());
  POSEWATCH_RETURN_IF_ERROR(outputs.Validate(n).WithContext("test data"));
  if (val != nullptr) {
    POSEWATCH_ASSIGN_OR_RETURN(const int64_t nv, val->losses->NumSamples());
    POSEWATCH_RETURN_IF_ERROR(val->outputs->Validate(nv).WithContext("validation data"));
  }
  MonitorEvaluation me;
  me.name = outputs.name;
  me.num_samples = n;
  me.num_valid = outputs.valid.empty()
                     ? n
                     : static_cast<int64_t>(std::count_if(outputs.valid.begin(), outputs.valid.end(),
                                                          [](uint8_t v) { return v != 0; }));
  long double time_sum = 0;
  int64_t time_n = 0;
  for (double t : outputs.time_ms) {
    if (std::isfinite(t)) {
      time_sum += t;
      ++time_n;
    }
  }
  if (time_n > 0) me.mean_time_ms = static_cast<double>(time_sum / time_n);
  for (LossKind kind : kAllLossKinds) {
    const auto it = test_losses.values.find(kind);
    if (it == test_losses.values.end()) continue;
    if (std::none_of(it->second.begin(), it->second.end(), [](double v) { return !std::isnan(v); })) continue;
    POSEWATCH_ASSIGN_OR_RETURN(LossEvaluation e,
                               EvaluateLoss(kind, it->second, outputs, options, val, bootstrap_replicates));
    me.losses.push_back(std::move(e));
  }
  return me;
}

}  // namespace

base::StatusOr<MonitorEvaluation> EvaluateMonitor(const LossArrays& test_losses, const MonitorArrays& test_outputs,
                                                  const EvaluateOptions& options) {
  return EvaluateImpl(test_losses, test_outputs, options, nullptr, options.bootstrap_replicates);
}

base::StatusOr<MonitorEvaluation> EvaluateMonitor(const LossArrays& test_losses, const MonitorArrays& test_outputs,
                                                  const LossArrays& val_losses, const MonitorArrays& val_outputs,
                                                  const EvaluateOptions& options) {
  const ValidationData val{&val_losses, &val_outputs};
  return EvaluateImpl(test_losses, test_outputs, options, &val, options.bootstrap_replicates);
}

base::StatusOr<MonitorEvaluation> EvaluateOracle(const LossArrays& test_losses, const EvaluateOptions& options) {
  POSEWATCH_ASSIGN_OR_RETURN(const int64_t n, test_losses.NumSamples());
  MonitorArrays oracle;
  oracle.name = "oracle";
  oracle.badness.assign(static_cast<size_t>(n), kNaN);
  oracle.predicted = test_losses.values;
  // Its correlations are 1 by construction: no bootstrap.
  return EvaluateImpl(test_losses, oracle, options, nullptr, 0);
}

base::StatusOr<DatasetEvaluation> EvaluateDataset(const std::string& name, const LossArrays& test_losses,
                                                  const std::vector<MonitorArrays>& test_monitors,
                                                  const EvaluateOptions& options, const LossArrays* val_losses,
                                                  const std::vector<MonitorArrays>* val_monitors) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  std::set<std::string> names;
  for (const MonitorArrays& m : test_monitors) {
    if (!names.insert(m.name).second) {
      return base::InvalidArgumentError("dataset '" + name + "': monitor name '" + m.name + "' appears twice");
    }
    if (m.name == "oracle") {
      return base::InvalidArgumentError("dataset '" + name + "': 'oracle' is reserved for the reference row");
    }
  }
  DatasetEvaluation d;
  d.name = name;
  POSEWATCH_ASSIGN_OR_RETURN(d.num_samples, test_losses.NumSamples());
  POSEWATCH_ASSIGN_OR_RETURN(d.oracle, EvaluateOracle(test_losses, options));
  const int64_t total = static_cast<int64_t>(test_monitors.size());
  for (int64_t k = 0; k < total; ++k) {
    const MonitorArrays& m = test_monitors[static_cast<size_t>(k)];
    if (!base::ReportProgress(options.progress, {"evaluate " + name, k, total, m.name})) {
      return base::CancelledError("evaluation of '" + name + "' cancelled before monitor '" + m.name + "'");
    }
    const MonitorArrays* vm = nullptr;
    if (val_losses != nullptr && val_monitors != nullptr) {
      for (const MonitorArrays& v : *val_monitors) {
        if (v.name == m.name) vm = &v;
      }
    }
    base::StatusOr<MonitorEvaluation> e = vm != nullptr ? EvaluateMonitor(test_losses, m, *val_losses, *vm, options)
                                                        : EvaluateMonitor(test_losses, m, options);
    if (!e.ok()) return e.status().WithContext("dataset '" + name + "'");
    d.monitors.push_back(std::move(e).value());
  }
  base::ReportProgress(options.progress, {"evaluate " + name, total, total, ""});
  return d;
}

}  // namespace posewatch::eval
