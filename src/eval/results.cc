#include "posewatch/eval/results.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <set>
#include <stdexcept>

#include "posewatch/base/file.h"
#include "posewatch/base/json_fields.h"
#include "posewatch/base/json_reader.h"

namespace posewatch::eval {
namespace {

using nlohmann::json;

// ---------------------------------------------------------------------------------------------------------------
// Writing

json Num(double v) {
  if (std::isnan(v)) return nullptr;
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return v;
}

json NumArray(const std::vector<double>& v) {
  json a = json::array();
  for (double x : v) a.push_back(Num(x));
  return a;
}

json ToJson(const Interval& i) {
  return {{"estimate", Num(i.estimate)}, {"lo", Num(i.lo)}, {"hi", Num(i.hi)},
          {"finite_replicates", i.finite_replicates}};
}

json ToJson(const Curve& c) { return {{"x", NumArray(c.x)}, {"y", NumArray(c.y)}}; }

json ToJson(const RejectionResult& r) {
  return {{"num_samples", r.num_samples},         {"num_rejected", r.num_rejected},
          {"mean_before", Num(r.mean_before)},    {"mean_after", Num(r.mean_after)},
          {"worst_before", Num(r.worst_before)},  {"worst_after", Num(r.worst_after)},
          {"avg_improvement_pct", Num(r.avg_improvement_pct)},
          {"worst_improvement_pct", Num(r.worst_improvement_pct)}};
}

json ToJson(const ThresholdRule& r) { return {{"target", std::string(ToString(r.target))}, {"level", Num(r.level)}}; }

json ToJson(const ThresholdRates& r) {
  return {{"num_samples", r.num_samples},
          {"num_failures", r.num_failures},
          {"num_rejected", r.num_rejected},
          {"rejected_fraction", Num(r.rejected_fraction)},
          {"tpr", Num(r.tpr)},
          {"fpr", Num(r.fpr)},
          {"kept_failure_rate", Num(r.kept_failure_rate)},
          {"precision", Num(r.precision)}};
}

json ToJson(const LossEvaluation& e) {
  json thresholds = json::array();
  for (const ThresholdReport& t : e.thresholds) {
    thresholds.push_back({{"rule", ToJson(t.calibration.rule)},
                          {"threshold", Num(t.calibration.threshold)},
                          {"achievable", t.calibration.achievable},
                          {"validation", ToJson(t.calibration.validation)},
                          {"test", ToJson(t.test)}});
  }
  return {{"num_samples", e.num_samples},
          {"num_judged", e.num_judged},
          {"num_used", e.num_used},
          {"pearson", ToJson(e.pearson)},
          {"spearman", ToJson(e.spearman)},
          {"kendall", ToJson(e.kendall)},
          {"failure_threshold", Num(e.failure_threshold)},
          {"num_failures", e.num_failures},
          {"auroc", Num(e.auroc)},
          {"aupr", Num(e.aupr)},
          {"fpr_at_tpr", Num(e.fpr_at_tpr)},
          {"aurc", Num(e.aurc)},
          {"eaurc", Num(e.eaurc)},
          {"ause", Num(e.ause)},
          {"risk_coverage", ToJson(e.risk_coverage)},
          {"oracle_risk_coverage", ToJson(e.oracle_risk_coverage)},
          {"sparsification", ToJson(e.sparsification)},
          {"oracle_sparsification", ToJson(e.oracle_sparsification)},
          {"rejection", ToJson(e.rejection)},
          {"thresholds", thresholds}};
}

json ToJson(const MonitorEvaluation& m) {
  json losses = json::object();
  for (const LossEvaluation& e : m.losses) losses[std::string(ToString(e.kind))] = ToJson(e);
  return {{"name", m.name},
          {"num_samples", m.num_samples},
          {"num_valid", m.num_valid},
          {"mean_time_ms", Num(m.mean_time_ms)},
          {"losses", losses}};
}

json ToJson(const GuaranteeOutcome& o) {
  return {{"num_samples", o.num_samples}, {"num_failures", o.num_failures}, {"num_accepted", o.num_accepted},
          {"achieved", Num(o.achieved)},  {"coverage", Num(o.coverage)},    {"good_coverage", Num(o.good_coverage)},
          {"risk", Num(o.risk)}};
}

json ToJson(const GuaranteeStats& s) {
  return {{"label", s.label},
          {"num_calibration", s.num_calibration},
          {"fallback", s.fallback},
          {"test", ToJson(s.test)},
          {"oracle_test", ToJson(s.oracle_test)},
          {"partitions", s.partitions},
          {"mean_achieved", Num(s.mean_achieved)},
          {"p90_violation", Num(s.p90_violation)},
          {"share_violating", Num(s.share_violating)},
          {"mean_coverage", Num(s.mean_coverage)},
          {"oracle_mean_coverage", Num(s.oracle_mean_coverage)}};
}

json ToJson(const GuaranteeEvaluation& g) {
  json bins = json::array();
  for (const GuaranteeStats& s : g.bins) bins.push_back(ToJson(s));
  return {{"rule", g.rule},
          {"kind", std::string(ToString(g.kind))},
          {"unit", std::string(ToString(g.unit))},
          {"target", Num(g.target)},
          {"delta", Num(g.delta)},
          {"guarantee", g.guarantee},
          {"overall", ToJson(g.overall)},
          {"bins", bins}};
}

json ToJson(const EvaluateOptions& o) {
  json thresholds = json::object();
  for (const auto& [kind, t] : o.failure_thresholds) thresholds[std::string(ToString(kind))] = Num(t);
  json rules = json::array();
  for (const ThresholdRule& r : o.threshold_rules) rules.push_back(ToJson(r));
  return {{"reject_fraction", o.reject_fraction},
          {"failure_thresholds", thresholds},
          {"failure_tpr", o.failure_tpr},
          {"bootstrap_replicates", o.bootstrap_replicates},
          {"confidence", o.confidence},
          {"seed", o.seed},
          {"invalid_policy", std::string(ToString(o.invalid_policy))},
          {"curve_points", o.curve_points},
          {"sparsification_steps", o.sparsification_steps},
          {"threshold_rules", rules},
          {"threads", o.threads}};
}

// ---------------------------------------------------------------------------------------------------------------
// Reading: the first error wins and names the JSON path.

using Reader = base::JsonFieldReader;  // messages start at the JSON path; ReadJson adds the file

std::vector<double> ReadNumbers(Reader& in, const json& obj, const std::string& key, const std::string& path) {
  std::vector<double> out;
  const json* a = in.Array(obj, key, path);
  if (!a) return out;
  for (size_t i = 0; i < a->size(); ++i) out.push_back(in.Number((*a)[i], path + "." + key + "[" + std::to_string(i) + "]"));
  return out;
}

Interval ReadInterval(Reader& in, const json& obj, const std::string& key, const std::string& path) {
  Interval i;
  const json* j = in.Object(obj, key, path);
  if (!j) return i;
  const std::string p = path + "." + key;
  i.estimate = in.Number(*j, "estimate", p);
  i.lo = in.Number(*j, "lo", p);
  i.hi = in.Number(*j, "hi", p);
  i.finite_replicates = in.Integer<int>(*j, "finite_replicates", p);
  return i;
}

Curve ReadCurve(Reader& in, const json& obj, const std::string& key, const std::string& path) {
  Curve c;
  const json* j = in.Object(obj, key, path);
  if (!j) return c;
  c.x = ReadNumbers(in, *j, "x", path + "." + key);
  c.y = ReadNumbers(in, *j, "y", path + "." + key);
  if (in.ok() && c.x.size() != c.y.size()) {
    in.Check<int>(base::InvalidArgumentError("x has " + std::to_string(c.x.size()) + " values, y has " +
                                             std::to_string(c.y.size())),
                  path + "." + key);
  }
  return c;
}

ThresholdRule ReadRule(Reader& in, const json& j, const std::string& path) {
  ThresholdRule r;
  r.target = in.Check(ThresholdTargetFromString(in.String(j, "target", path)), path + ".target");
  r.level = in.Number(j, "level", path);
  return r;
}

ThresholdRates ReadRates(Reader& in, const json& obj, const std::string& key, const std::string& path) {
  ThresholdRates r;
  const json* j = in.Object(obj, key, path);
  if (!j) return r;
  const std::string p = path + "." + key;
  r.num_samples = in.Integer<int64_t>(*j, "num_samples", p);
  r.num_failures = in.Integer<int64_t>(*j, "num_failures", p);
  r.num_rejected = in.Integer<int64_t>(*j, "num_rejected", p);
  r.rejected_fraction = in.Number(*j, "rejected_fraction", p);
  r.tpr = in.Number(*j, "tpr", p);
  r.fpr = in.Number(*j, "fpr", p);
  r.kept_failure_rate = in.Number(*j, "kept_failure_rate", p);
  r.precision = in.Number(*j, "precision", p);
  return r;
}

LossEvaluation ReadLoss(Reader& in, LossKind kind, const json& j, const std::string& p) {
  LossEvaluation e;
  e.kind = kind;
  e.num_samples = in.Integer<int64_t>(j, "num_samples", p);
  e.num_judged = in.Integer<int64_t>(j, "num_judged", p);
  e.num_used = in.Integer<int64_t>(j, "num_used", p);
  e.pearson = ReadInterval(in, j, "pearson", p);
  e.spearman = ReadInterval(in, j, "spearman", p);
  e.kendall = ReadInterval(in, j, "kendall", p);
  e.failure_threshold = in.Number(j, "failure_threshold", p);
  e.num_failures = in.Integer<int64_t>(j, "num_failures", p);
  e.auroc = in.Number(j, "auroc", p);
  e.aupr = in.Number(j, "aupr", p);
  e.fpr_at_tpr = in.Number(j, "fpr_at_tpr", p);
  e.aurc = in.Number(j, "aurc", p);
  e.eaurc = in.Number(j, "eaurc", p);
  e.ause = in.Number(j, "ause", p);
  e.risk_coverage = ReadCurve(in, j, "risk_coverage", p);
  e.oracle_risk_coverage = ReadCurve(in, j, "oracle_risk_coverage", p);
  e.sparsification = ReadCurve(in, j, "sparsification", p);
  e.oracle_sparsification = ReadCurve(in, j, "oracle_sparsification", p);
  if (const json* r = in.Object(j, "rejection", p)) {
    const std::string rp = p + ".rejection";
    e.rejection.num_samples = in.Integer<int64_t>(*r, "num_samples", rp);
    e.rejection.num_rejected = in.Integer<int64_t>(*r, "num_rejected", rp);
    e.rejection.mean_before = in.Number(*r, "mean_before", rp);
    e.rejection.mean_after = in.Number(*r, "mean_after", rp);
    e.rejection.worst_before = in.Number(*r, "worst_before", rp);
    e.rejection.worst_after = in.Number(*r, "worst_after", rp);
    e.rejection.avg_improvement_pct = in.Number(*r, "avg_improvement_pct", rp);
    e.rejection.worst_improvement_pct = in.Number(*r, "worst_improvement_pct", rp);
  }
  if (const json* ts = in.Array(j, "thresholds", p)) {
    for (size_t i = 0; i < ts->size() && in.ok(); ++i) {
      const std::string tp = p + ".thresholds[" + std::to_string(i) + "]";
      const json& t = (*ts)[i];
      ThresholdReport rep;
      if (const json* rule = in.Object(t, "rule", tp)) rep.calibration.rule = ReadRule(in, *rule, tp + ".rule");
      rep.calibration.threshold = in.Number(t, "threshold", tp);
      rep.calibration.achievable = in.Bool(t, "achievable", tp);
      rep.calibration.validation = ReadRates(in, t, "validation", tp);
      rep.test = ReadRates(in, t, "test", tp);
      e.thresholds.push_back(std::move(rep));
    }
  }
  return e;
}

GuaranteeOutcome ReadOutcome(Reader& in, const json& obj, const std::string& key, const std::string& path) {
  GuaranteeOutcome o;
  const json* j = in.Object(obj, key, path);
  if (!j) return o;
  const std::string p = path + "." + key;
  o.num_samples = in.Integer<int64_t>(*j, "num_samples", p);
  o.num_failures = in.Integer<int64_t>(*j, "num_failures", p);
  o.num_accepted = in.Integer<int64_t>(*j, "num_accepted", p);
  o.achieved = in.Number(*j, "achieved", p);
  o.coverage = in.Number(*j, "coverage", p);
  o.good_coverage = in.Number(*j, "good_coverage", p);
  o.risk = in.Number(*j, "risk", p);
  return o;
}

GuaranteeStats ReadStats(Reader& in, const json& j, const std::string& p) {
  GuaranteeStats s;
  s.label = in.String(j, "label", p);
  s.num_calibration = in.Integer<int64_t>(j, "num_calibration", p);
  s.fallback = in.Bool(j, "fallback", p);
  s.test = ReadOutcome(in, j, "test", p);
  s.oracle_test = ReadOutcome(in, j, "oracle_test", p);
  s.partitions = in.Integer<int64_t>(j, "partitions", p);
  s.mean_achieved = in.Number(j, "mean_achieved", p);
  s.p90_violation = in.Number(j, "p90_violation", p);
  s.share_violating = in.Number(j, "share_violating", p);
  s.mean_coverage = in.Number(j, "mean_coverage", p);
  s.oracle_mean_coverage = in.Number(j, "oracle_mean_coverage", p);
  return s;
}

GuaranteeEvaluation ReadGuarantee(Reader& in, const json& j, const std::string& p) {
  GuaranteeEvaluation g;
  g.rule = in.String(j, "rule", p);
  g.kind = in.Check(GuaranteeKindFromString(in.String(j, "kind", p)), p + ".kind");
  g.unit = in.Check(SamplingUnitFromString(in.String(j, "unit", p)), p + ".unit");
  g.target = in.Number(j, "target", p);
  g.delta = in.Number(j, "delta", p);
  g.guarantee = in.String(j, "guarantee", p);
  if (const json* o = in.Object(j, "overall", p)) g.overall = ReadStats(in, *o, p + ".overall");
  if (const json* bins = in.Array(j, "bins", p)) {
    for (size_t k = 0; k < bins->size() && in.ok(); ++k) {
      g.bins.push_back(ReadStats(in, (*bins)[k], p + ".bins[" + std::to_string(k) + "]"));
    }
  }
  return g;
}

MonitorEvaluation ReadMonitor(Reader& in, const json& j, const std::string& p) {
  MonitorEvaluation m;
  m.name = in.String(j, "name", p);
  m.num_samples = in.Integer<int64_t>(j, "num_samples", p);
  m.num_valid = in.Integer<int64_t>(j, "num_valid", p);
  m.mean_time_ms = in.Number(j, "mean_time_ms", p);
  const json* losses = in.Object(j, "losses", p);
  if (!losses) return m;
  for (LossKind kind : kAllLossKinds) {  // canonical order, whatever the file's key order
    const auto it = losses->find(std::string(ToString(kind)));
    if (it == losses->end()) continue;
    const std::string lp = p + ".losses." + std::string(ToString(kind));
    if (!it->is_object()) {
      in.Check<int>(base::InvalidArgumentError(std::string("expected an object, found ") + it->type_name()), lp);
      return m;
    }
    m.losses.push_back(ReadLoss(in, kind, *it, lp));
  }
  for (const auto& [key, value] : losses->items()) {
    in.Check(LossKindFromString(key), p + ".losses");
  }
  return m;
}

EvaluateOptions ReadOptions(Reader& in, const json& j, const std::string& p) {
  EvaluateOptions o;
  o.reject_fraction = in.Number(j, "reject_fraction", p);
  o.failure_thresholds.clear();
  if (const json* t = in.Object(j, "failure_thresholds", p)) {
    for (const auto& [key, value] : t->items()) {
      const LossKind kind = in.Check(LossKindFromString(key), p + ".failure_thresholds");
      o.failure_thresholds[kind] = in.Number(value, p + ".failure_thresholds." + key);
    }
  }
  o.failure_tpr = in.Number(j, "failure_tpr", p);
  o.bootstrap_replicates = in.Integer<int>(j, "bootstrap_replicates", p);
  o.confidence = in.Number(j, "confidence", p);
  o.seed = in.Integer<uint64_t>(j, "seed", p);
  o.invalid_policy = in.Check(InvalidPolicyFromString(in.String(j, "invalid_policy", p)), p + ".invalid_policy");
  o.curve_points = in.Integer<int>(j, "curve_points", p);
  o.sparsification_steps = in.Integer<int>(j, "sparsification_steps", p);
  o.threshold_rules.clear();
  if (const json* rules = in.Array(j, "threshold_rules", p)) {
    for (size_t i = 0; i < rules->size(); ++i) {
      o.threshold_rules.push_back(ReadRule(in, (*rules)[i], p + ".threshold_rules[" + std::to_string(i) + "]"));
    }
  }
  o.threads = in.Integer<int>(j, "threads", p);
  return o;
}

// ---------------------------------------------------------------------------------------------------------------
// Tables

struct Layout {
  const TableOptions* options;
  std::vector<std::string> main;

  std::string Display(const std::string& name) const {
    const auto it = options->display_names.find(name);
    return it == options->display_names.end() ? name : it->second;
  }
};

std::vector<LossKind> DatasetLosses(const DatasetEvaluation& d, const std::vector<LossKind>& order) {
  std::vector<LossKind> out;
  for (LossKind k : order) {
    bool has = d.oracle.Find(k) != nullptr;
    for (const MonitorEvaluation& m : d.monitors) has = has || m.Find(k) != nullptr;
    if (has) out.push_back(k);
  }
  return out;
}

const LossEvaluation* FindLoss(const DatasetEvaluation& d, const std::string& monitor, LossKind kind) {
  const MonitorEvaluation* m = d.Find(monitor);
  return m ? m->Find(kind) : nullptr;
}

std::string Str(LossKind k) { return std::string(DisplayName(k)); }

// A Table id from a dataset name: lower case, anything outside [a-z0-9_-] becomes '-'.
std::string Slug(const std::string& name) {
  std::string s;
  for (char c : name) {
    const char l = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    s.push_back((l >= 'a' && l <= 'z') || (l >= '0' && l <= '9') || l == '_' || l == '-' ? l : '-');
  }
  return s;
}

Table CorrelationTable(const EvaluationResults& r, const Layout& layout, const std::vector<std::string>& rows,
                       const std::string& id, const std::string& title) {
  Table t;
  t.id = id;
  t.title = title;
  t.note =
      "Pearson r between each monitor's prediction of the loss (its badness when it does not predict that loss) "
      "and the true loss, both oriented so that higher = worse; higher = better monitor in every cell (badness vs "
      "Mask IoU enters as -r, a predicted IoU vs the true IoU as r). n/a: the monitor judged no sample, or a side "
      "was constant. Best per column in bold.";
  for (const DatasetEvaluation& d : r.datasets) {
    for (LossKind k : DatasetLosses(d, layout.options->loss_order)) t.columns.push_back({d.name, "", Str(k), Better::kHigher});
  }
  for (const std::string& name : rows) {
    TableRow row{layout.Display(name), {}, true};
    for (const DatasetEvaluation& d : r.datasets) {
      for (LossKind k : DatasetLosses(d, layout.options->loss_order)) {
        const LossEvaluation* e = FindLoss(d, name, k);
        row.cells.push_back(NumberCell(e ? e->pearson.estimate : kNaN, layout.options->decimals));
      }
    }
    t.rows.push_back(std::move(row));
  }
  return t;
}

double OverallTimeMs(const EvaluationResults& r, const std::string& monitor) {
  long double sum = 0;
  int64_t n = 0;
  for (const DatasetEvaluation& d : r.datasets) {
    const MonitorEvaluation* m = d.Find(monitor);
    if (m && std::isfinite(m->mean_time_ms)) {
      sum += m->mean_time_ms * static_cast<long double>(m->num_samples);
      n += m->num_samples;
    }
  }
  return n > 0 ? static_cast<double>(sum / n) : kNaN;
}

Table RejectionTable(const EvaluationResults& r, const Layout& layout) {
  Table t;
  t.id = "table3";
  char pct[32];
  std::snprintf(pct, sizeof pct, "%g", r.options.reject_fraction * 100.0);
  t.title = std::string("Table III — % improvement after rejecting the ") + pct + " % of outputs each monitor rates worst";
  t.note = "Errors: avg ↓ = (mean before − mean after) / mean before · 100, max ↓ likewise with the maximum; "
           "Mask IoU: avg ↑ = (mean after − mean before) / mean before · 100, min ↑ likewise with the minimum. "
           "Higher = better; ∞: the worst value before rejection was 0 (an IoU of 0, e.g. an empty silhouette) "
           "and rejection raised it. Ties in a monitor's badness are resolved by expectation over a random order. "
           "Unjudged outputs: policy '" + std::string(ToString(r.options.invalid_policy)) +
           "'. The oracle rejects by the true loss (upper bound, not ranked). Time: mean wall time per "
           "prediction over all datasets, excluding shared preparation.";
  const int dec = layout.options->percent_decimals;
  for (const DatasetEvaluation& d : r.datasets) {
    for (LossKind k : DatasetLosses(d, layout.options->loss_order)) {
      const bool worse = HigherIsWorse(k);
      t.columns.push_back({d.name, Str(k), worse ? "avg ↓" : "avg ↑", Better::kHigher});
      t.columns.push_back({d.name, Str(k), worse ? "max ↓" : "min ↑", Better::kHigher});
    }
  }
  t.columns.push_back({"", "", "time / prediction (ms)", Better::kLower});
  auto add_row = [&](const std::string& name, const std::string& label, bool compete) {
    TableRow row{label, {}, compete};
    for (const DatasetEvaluation& d : r.datasets) {
      for (LossKind k : DatasetLosses(d, layout.options->loss_order)) {
        const LossEvaluation* e = FindLoss(d, name, k);
        row.cells.push_back(NumberCell(e ? e->rejection.avg_improvement_pct : kNaN, dec, "%"));
        row.cells.push_back(NumberCell(e ? e->rejection.worst_improvement_pct : kNaN, dec, "%"));
      }
    }
    row.cells.push_back(compete ? NumberCell(OverallTimeMs(r, name), 2) : TextCell("—"));
    t.rows.push_back(std::move(row));
  };
  for (const std::string& name : layout.main) add_row(name, layout.Display(name), true);
  add_row("oracle", "oracle (reject by true loss)", false);
  return t;
}

Table RankTable(const EvaluationResults& r, const DatasetEvaluation& d, const Layout& layout) {
  Table t;
  t.id = "rank-" + Slug(d.name);
  char conf[32];
  std::snprintf(conf, sizeof conf, "%g", r.options.confidence * 100.0);
  t.title = d.name + ": rank correlations (Spearman ρ, Kendall τ-b) with " + conf + " % bootstrap intervals";
  t.note = "Oriented like Table I (higher = better monitor). Intervals: percentile bootstrap, B = " +
           std::to_string(r.options.bootstrap_replicates) + ", seed " + std::to_string(r.options.seed) +
           ", the same resamples for every monitor.";
  for (LossKind k : DatasetLosses(d, layout.options->loss_order)) {
    t.columns.push_back({Str(k), "", "Spearman", Better::kHigher});
    t.columns.push_back({Str(k), "", "Kendall", Better::kHigher});
  }
  const int dec = layout.options->decimals;
  for (const std::string& name : layout.main) {
    TableRow row{layout.Display(name), {}, true};
    for (LossKind k : DatasetLosses(d, layout.options->loss_order)) {
      const LossEvaluation* e = FindLoss(d, name, k);
      row.cells.push_back(e ? IntervalCell(e->spearman.estimate, e->spearman.lo, e->spearman.hi, dec)
                            : NumberCell(kNaN, dec));
      row.cells.push_back(e ? IntervalCell(e->kendall.estimate, e->kendall.lo, e->kendall.hi, dec)
                            : NumberCell(kNaN, dec));
    }
    t.rows.push_back(std::move(row));
  }
  return t;
}

std::string ThresholdText(LossKind k, double thr) {
  char buf[64];
  if (HigherIsWorse(k)) {
    std::snprintf(buf, sizeof buf, "%s > %g %s", Str(k).c_str(), thr, std::string(Unit(k)).c_str());
  } else {
    std::snprintf(buf, sizeof buf, "%s < %g", Str(k).c_str(), thr);
  }
  return buf;
}

Table FailureTable(const EvaluationResults& r, const DatasetEvaluation& d, const Layout& layout) {
  Table t;
  t.id = "failure-" + Slug(d.name);
  t.title = d.name + ": failure detection (failure = positive class)";
  char tpr[32];
  std::snprintf(tpr, sizeof tpr, "%g", r.options.failure_tpr * 100.0);
  t.note = "AUROC and AUPR (average precision) of the monitor's score for detecting failures, FPR at " +
           std::string(tpr) + " % TPR. Failures in the test set:";
  std::vector<LossKind> kinds;
  for (LossKind k : DatasetLosses(d, layout.options->loss_order)) {
    const LossEvaluation* o = d.oracle.Find(k);
    if (!o || std::isnan(o->failure_threshold)) continue;
    kinds.push_back(k);
    const std::string g = ThresholdText(k, o->failure_threshold);
    t.columns.push_back({g, "", "AUROC ↑", Better::kHigher});
    t.columns.push_back({g, "", "AUPR ↑", Better::kHigher});
    t.columns.push_back({g, "", std::string("FPR@") + tpr + "TPR ↓", Better::kLower});
    t.note += " " + g + ": " + std::to_string(o->num_failures) + " of " + std::to_string(o->num_samples) + ";";
  }
  if (!t.note.empty() && t.note.back() == ';') t.note.back() = '.';
  const int dec = layout.options->decimals;
  for (const std::string& name : layout.main) {
    TableRow row{layout.Display(name), {}, true};
    for (LossKind k : kinds) {
      const LossEvaluation* e = FindLoss(d, name, k);
      row.cells.push_back(NumberCell(e ? e->auroc : kNaN, dec));
      row.cells.push_back(NumberCell(e ? e->aupr : kNaN, dec));
      row.cells.push_back(NumberCell(e ? e->fpr_at_tpr : kNaN, dec));
    }
    t.rows.push_back(std::move(row));
  }
  return t;
}

Table SelectiveTable(const DatasetEvaluation& d, const Layout& layout) {
  Table t;
  t.id = "selective-" + Slug(d.name);
  t.title = d.name + ": selective prediction (risk–coverage and sparsification)";
  t.note = "AURC: mean risk of the kept outputs averaged over all coverages (risk = error in mm, or 1 − IoU); "
           "E-AURC = AURC − oracle AURC; AUSE: area between the normalised sparsification curves of the monitor "
           "and the oracle. Lower = better; 0 = oracle ordering.";
  const std::vector<LossKind> kinds = DatasetLosses(d, layout.options->loss_order);
  for (LossKind k : kinds) {
    const std::string unit = HigherIsWorse(k) ? " (mm)" : "";
    t.columns.push_back({Str(k), "", "AURC" + unit + " ↓", Better::kLower});
    t.columns.push_back({Str(k), "", "E-AURC" + unit + " ↓", Better::kLower});
    t.columns.push_back({Str(k), "", "AUSE ↓", Better::kLower});
  }
  auto add_row = [&](const std::string& name, const std::string& label, bool compete) {
    TableRow row{label, {}, compete};
    for (LossKind k : kinds) {
      const LossEvaluation* e = FindLoss(d, name, k);
      const int dec = HigherIsWorse(k) ? 1 : 3;
      row.cells.push_back(NumberCell(e ? e->aurc : kNaN, dec));
      row.cells.push_back(NumberCell(e ? e->eaurc : kNaN, dec));
      row.cells.push_back(NumberCell(e ? e->ause : kNaN, 3));
    }
    t.rows.push_back(std::move(row));
  };
  for (const std::string& name : layout.main) add_row(name, layout.Display(name), true);
  add_row("oracle", "oracle", false);
  return t;
}

std::string Percent(double v) { return std::isnan(v) ? "n/a" : FormatNumber(v * 100.0, 1) + "%"; }

bool HasThresholds(const DatasetEvaluation& d) {
  for (const MonitorEvaluation& m : d.monitors) {
    for (const LossEvaluation& e : m.losses) {
      if (!e.thresholds.empty()) return true;
    }
  }
  return false;
}

Table ThresholdTable(const DatasetEvaluation& d, const Layout& layout) {
  Table t;
  t.id = "thresholds-" + Slug(d.name);
  t.title = d.name + ": calibrated rejection thresholds (chosen on validation data, applied to test data)";
  t.note = "Rule: reject an output iff its score > threshold (the score is the monitor's prediction of the loss, "
           "negated for IoU, else its badness). TPR = share of failures rejected; FPR = share of good outputs "
           "rejected; kept fail = failure rate among the kept outputs. '(not met)': no threshold met the target on "
           "validation data; the closest one is shown.";
  t.row_header = "Monitor";
  t.columns = {{"", "", "loss", Better::kNone},          {"", "", "target", Better::kNone},
               {"", "", "threshold", Better::kNone},     {"validation", "", "rejected", Better::kNone},
               {"validation", "", "TPR", Better::kNone}, {"test", "", "rejected", Better::kNone},
               {"test", "", "TPR", Better::kNone},       {"test", "", "FPR", Better::kNone},
               {"test", "", "kept fail", Better::kNone}};
  for (const std::string& name : layout.main) {
    const MonitorEvaluation* m = d.Find(name);
    if (!m) continue;
    for (LossKind k : DatasetLosses(d, layout.options->loss_order)) {
      const LossEvaluation* e = m->Find(k);
      if (!e) continue;
      for (const ThresholdReport& rep : e->thresholds) {
        const CalibratedThreshold& c = rep.calibration;
        TableRow row{layout.Display(name), {}, true};  // no column competes (Better::kNone)
        row.cells.push_back(TextCell(Str(k)));
        row.cells.push_back(TextCell(c.rule.Describe() + (c.achievable ? "" : " (not met)")));
        row.cells.push_back(TextCell(FormatNumber(c.threshold, 4)));
        row.cells.push_back(TextCell(Percent(c.validation.rejected_fraction)));
        row.cells.push_back(TextCell(Percent(c.validation.tpr)));
        row.cells.push_back(TextCell(Percent(rep.test.rejected_fraction)));
        row.cells.push_back(TextCell(Percent(rep.test.tpr)));
        row.cells.push_back(TextCell(Percent(rep.test.fpr)));
        row.cells.push_back(TextCell(Percent(rep.test.kept_failure_rate)));
        t.rows.push_back(std::move(row));
      }
    }
  }
  return t;
}

std::string GuaranteeTarget(const GuaranteeEvaluation& g) {
  if (g.kind == GuaranteeKind::kFailureRecall) return "miss <= " + Percent(g.target);
  return "risk <= " + Percent(g.target) + " w.p. " + Percent(1.0 - g.delta);
}

Table GuaranteeTable(const DatasetEvaluation& d, const Layout& layout) {
  Table t;
  t.id = "guarantees-" + Slug(d.name);
  t.title = d.name + ": calibrated rejection with a guarantee (conformal / Learn-then-Test)";
  t.note = "Calibrated on the validation split, applied to the test split (test columns), and over random "
           "calibration/test partitions of validation + test by sequence (partition columns). Failure recall: "
           "achieved = share of failures accepted (miss), guaranteed on average (mean <= target); selective risk: "
           "achieved = failure rate among the accepted, guaranteed with probability 1 − δ (share violating <= δ, "
           "up to the noise of a finite number of partitions). p90 viol. = 90th percentile of achieved − target. "
           "Coverage = share of outputs accepted; the oracle (rejecting by the true loss) calibrated the same "
           "way bounds it. Rows per bin follow each rule when it was calibrated per bin (Mondrian).";
  t.row_header = "Rule";
  t.columns = {{"", "", "unit", Better::kNone},
               {"", "", "target", Better::kNone},
               {"test", "", "achieved", Better::kNone},
               {"test", "", "coverage", Better::kNone},
               {"test", "", "oracle coverage", Better::kNone},
               {"partitions", "", "mean achieved", Better::kNone},
               {"partitions", "", "p90 viol.", Better::kNone},
               {"partitions", "", "share violating", Better::kNone},
               {"partitions", "", "mean coverage", Better::kNone},
               {"partitions", "", "oracle coverage", Better::kNone}};
  auto add = [&](const GuaranteeEvaluation& g, const GuaranteeStats& s, const std::string& label) {
    TableRow row{label, {}, true};
    row.cells.push_back(TextCell(std::string(ToString(g.unit))));
    row.cells.push_back(TextCell(GuaranteeTarget(g)));
    row.cells.push_back(TextCell(Percent(s.test.achieved) + (s.fallback ? " (fallback)" : "")));
    row.cells.push_back(TextCell(Percent(s.test.coverage)));
    row.cells.push_back(TextCell(Percent(s.oracle_test.coverage)));
    row.cells.push_back(TextCell(Percent(s.mean_achieved)));
    row.cells.push_back(TextCell(std::isnan(s.p90_violation) ? "n/a" : FormatNumber(s.p90_violation * 100.0, 1) + " pp"));
    row.cells.push_back(TextCell(Percent(s.share_violating) + " of " + std::to_string(s.partitions)));
    row.cells.push_back(TextCell(Percent(s.mean_coverage)));
    row.cells.push_back(TextCell(Percent(s.oracle_mean_coverage)));
    t.rows.push_back(std::move(row));
  };
  for (const GuaranteeEvaluation& g : d.guarantees) {
    add(g, g.overall, layout.Display(g.rule));
    for (const GuaranteeStats& s : g.bins) add(g, s, layout.Display(g.rule) + " · " + s.label);
  }
  return t;
}

}  // namespace

base::Status TableOptions::Validate() const {
  if (decimals < 0 || decimals > 9) {
    return base::InvalidArgumentError("TableOptions.decimals must be in [0, 9], found " + std::to_string(decimals));
  }
  if (percent_decimals < 0 || percent_decimals > 9) {
    return base::InvalidArgumentError("TableOptions.percent_decimals must be in [0, 9], found " +
                                      std::to_string(percent_decimals));
  }
  std::set<LossKind> seen;
  for (LossKind k : loss_order) {
    if (!seen.insert(k).second) {
      return base::InvalidArgumentError("TableOptions.loss_order lists '" + std::string(ToString(k)) + "' twice");
    }
  }
  return base::Status::Ok();
}

const DatasetEvaluation* EvaluationResults::Find(const std::string& name) const {
  for (const DatasetEvaluation& d : datasets) {
    if (d.name == name) return &d;
  }
  return nullptr;
}

nlohmann::json EvaluationResults::ToJson() const {
  json ds = json::array();
  for (const DatasetEvaluation& d : datasets) {
    json monitors = json::array();
    for (const MonitorEvaluation& m : d.monitors) monitors.push_back(eval::ToJson(m));
    json guarantees = json::array();
    for (const GuaranteeEvaluation& g : d.guarantees) guarantees.push_back(eval::ToJson(g));
    ds.push_back({{"name", d.name},
                  {"num_samples", d.num_samples},
                  {"oracle", eval::ToJson(d.oracle)},
                  {"monitors", monitors},
                  {"guarantees", guarantees}});
  }
  return {{"schema", kResultsSchema}, {"options", eval::ToJson(options)}, {"datasets", ds}};
}

base::StatusOr<EvaluationResults> EvaluationResults::FromJson(const nlohmann::json& j) {
  Reader in;
  EvaluationResults r;
  const std::string schema = in.String(j, "schema", "$");
  if (in.ok() && schema != kResultsSchema) {
    return base::InvalidArgumentError(std::string("$.schema: expected \"") + kResultsSchema + "\", found \"" +
                                      schema + "\"");
  }
  if (const json* o = in.Object(j, "options", "$")) r.options = ReadOptions(in, *o, "$.options");
  if (const json* ds = in.Array(j, "datasets", "$")) {
    for (size_t i = 0; i < ds->size() && in.ok(); ++i) {
      const std::string p = "$.datasets[" + std::to_string(i) + "]";
      const json& dj = (*ds)[i];
      DatasetEvaluation d;
      d.name = in.String(dj, "name", p);
      d.num_samples = in.Integer<int64_t>(dj, "num_samples", p);
      if (const json* o = in.Object(dj, "oracle", p)) d.oracle = ReadMonitor(in, *o, p + ".oracle");
      if (const json* ms = in.Array(dj, "monitors", p)) {
        for (size_t k = 0; k < ms->size() && in.ok(); ++k) {
          d.monitors.push_back(ReadMonitor(in, (*ms)[k], p + ".monitors[" + std::to_string(k) + "]"));
        }
      }
      // Optional: files written before calibrated guarantees existed have no "guarantees".
      if (in.ok() && dj.is_object() && dj.contains("guarantees")) {
        if (const json* gs = in.Array(dj, "guarantees", p)) {
          for (size_t k = 0; k < gs->size() && in.ok(); ++k) {
            d.guarantees.push_back(ReadGuarantee(in, (*gs)[k], p + ".guarantees[" + std::to_string(k) + "]"));
          }
        }
      }
      r.datasets.push_back(std::move(d));
    }
  }
  if (!in.ok()) return in.status();
  return r;
}

base::Status EvaluationResults::WriteJson(const std::string& path) const {
  return base::WriteFileAtomically(path, ToJson().dump(2) + "\n");
}

base::StatusOr<EvaluationResults> EvaluationResults::ReadJson(const std::string& path) {
  POSEWATCH_ASSIGN_OR_RETURN(json j, base::ReadJsonFile(path));
  base::StatusOr<EvaluationResults> r = FromJson(j);
  if (!r.ok()) return r.status().WithContext(path);
  return r;
}

std::vector<Table> EvaluationResults::Tables(const TableOptions& options) const {
  const base::Status valid = options.Validate();
  if (!valid.ok()) throw std::invalid_argument(valid.message());
  Layout layout{&options, options.main_monitors};
  if (layout.main.empty()) {
    std::set<std::string> seen;
    for (const DatasetEvaluation& d : datasets) {
      for (const MonitorEvaluation& m : d.monitors) {
        if (seen.insert(m.name).second) layout.main.push_back(m.name);
      }
    }
  }
  std::vector<Table> tables;
  tables.push_back(CorrelationTable(*this, layout, layout.main, "table1",
                                    "Table I — Loss correlation (Pearson r, higher = better monitor)"));
  if (!options.ablation_monitors.empty()) {
    tables.push_back(CorrelationTable(*this, layout, options.ablation_monitors, "table2",
                                      "Table II — Ablation study: loss correlation (Pearson r)"));
  }
  tables.push_back(RejectionTable(*this, layout));
  if (options.extended) {
    for (const DatasetEvaluation& d : datasets) {
      tables.push_back(RankTable(*this, d, layout));
      Table f = FailureTable(*this, d, layout);
      if (!f.columns.empty()) tables.push_back(std::move(f));
      tables.push_back(SelectiveTable(d, layout));
      if (HasThresholds(d)) tables.push_back(ThresholdTable(d, layout));
      if (!d.guarantees.empty()) tables.push_back(GuaranteeTable(d, layout));
    }
  }
  return tables;
}

std::string EvaluationResults::TablesMarkdown(const TableOptions& options) const {
  std::string md;
  for (const Table& t : Tables(options)) {
    if (!md.empty()) md += "\n";
    md += t.ToMarkdown();
  }
  return md;
}

}  // namespace posewatch::eval
