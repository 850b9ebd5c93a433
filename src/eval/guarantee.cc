#include "posewatch/eval/guarantee.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <map>
#include <numeric>
#include <string>
#include <utility>
#include <vector>

#include "posewatch/base/rng.h"

namespace posewatch::eval {
namespace {

int BinAt(const std::vector<int>& bin, size_t i) { return bin.empty() ? 0 : bin[i]; }

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return kNaN;
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(v.size() - 1, lo + 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

double Mean(const std::vector<double>& v) {
  if (v.empty()) return kNaN;
  return std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
}

}  // namespace

base::Status CalibrationPool::Validate() const {
  const size_t n = failure.size();
  if (monitors.empty()) return base::InvalidArgumentError("CalibrationPool.monitors: empty (expected >= 1 monitor)");
  if (badness.size() != monitors.size()) {
    return base::InvalidArgumentError("CalibrationPool.badness: " + std::to_string(badness.size()) +
                                      " monitors, expected " + std::to_string(monitors.size()));
  }
  for (size_t j = 0; j < badness.size(); ++j) {
    if (badness[j].size() != n) {
      return base::InvalidArgumentError("CalibrationPool.badness[" + monitors[j] + "]: " +
                                        std::to_string(badness[j].size()) + " samples, expected " + std::to_string(n));
    }
  }
  if (!sequence.empty() && sequence.size() != n) {
    return base::InvalidArgumentError("CalibrationPool.sequence: " + std::to_string(sequence.size()) +
                                      " entries, expected " + std::to_string(n) + " (or none)");
  }
  if (!bin.empty() && bin.size() != n) {
    return base::InvalidArgumentError("CalibrationPool.bin: " + std::to_string(bin.size()) + " entries, expected " +
                                      std::to_string(n) + " (or none)");
  }
  return base::Status::Ok();
}

CalibrationPool CalibrationPool::Subset(const std::vector<int64_t>& idx) const {
  CalibrationPool out;
  out.monitors = monitors;
  out.badness.resize(badness.size());
  for (size_t j = 0; j < badness.size(); ++j) {
    out.badness[j].reserve(idx.size());
    for (int64_t i : idx) out.badness[j].push_back(badness[j][static_cast<size_t>(i)]);
  }
  for (int64_t i : idx) {
    const size_t k = static_cast<size_t>(i);
    out.failure.push_back(failure[k]);
    if (!sequence.empty()) out.sequence.push_back(sequence[k]);
    if (!bin.empty()) out.bin.push_back(bin[k]);
  }
  return out;
}

base::Status RuleOptions::Validate() const {
  MondrianOptions m = mondrian;
  if (m.conformal.grid.empty()) m.conformal.grid = {0.0};  // CalibrateRule builds the grid per bin
  POSEWATCH_RETURN_IF_ERROR(m.Validate().WithContext("RuleOptions"));
  if (num_bins < 1) return base::InvalidArgumentError("RuleOptions.num_bins: expected >= 1, found " + std::to_string(num_bins));
  if (grid_points < 2 || grid_points > 100000) {
    return base::InvalidArgumentError("RuleOptions.grid_points: expected [2, 100000], found " +
                                      std::to_string(grid_points));
  }
  return base::Status::Ok();
}

base::Status GuaranteeOptions::Validate() const {
  if (partitions < 0 || partitions > 100000) {
    return base::InvalidArgumentError("GuaranteeOptions.partitions: expected [0, 100000], found " +
                                      std::to_string(partitions));
  }
  if (!(calibration_fraction > 0.0 && calibration_fraction < 1.0)) {
    return base::InvalidArgumentError("GuaranteeOptions.calibration_fraction: expected (0, 1), found " +
                                      std::to_string(calibration_fraction));
  }
  return base::Status::Ok();
}

std::vector<uint8_t> CalibratedRule::Accepts(const std::vector<std::vector<double>>& badness,
                                             const std::vector<int>& bin) const {
  const size_t n = badness.empty() ? 0 : badness.front().size();
  std::vector<uint8_t> out(n, 0);
  for (size_t i = 0; i < n; ++i) {
    const int b = BinAt(bin, i);
    if (b < 0 || b >= static_cast<int>(max_badness.size())) continue;
    bool ok = true;
    for (size_t j = 0; j < badness.size() && ok; ++j) {
      const double v = badness[j][i];
      ok = !std::isnan(v) && v <= max_badness[static_cast<size_t>(b)][j];
    }
    out[i] = ok ? 1 : 0;
  }
  return out;
}

base::StatusOr<CalibratedRule> CalibrateRule(const CalibrationPool& calibration, const CalibrationPool& reference,
                                             const RuleOptions& options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  POSEWATCH_RETURN_IF_ERROR(calibration.Validate().WithContext("calibration"));
  POSEWATCH_RETURN_IF_ERROR(reference.Validate().WithContext("reference"));
  if (reference.monitors != calibration.monitors) {
    return base::InvalidArgumentError("CalibrateRule: the reference pool has other monitors than the calibration pool");
  }
  CalibratedRule rule;
  rule.monitors = calibration.monitors;
  rule.joint = calibration.monitors.size() > 1;
  std::optional<JointScore> joint;
  std::vector<double> score, ref_score;
  if (rule.joint) {
    POSEWATCH_ASSIGN_OR_RETURN(JointScore js, JointScore::Create(reference.badness));
    score = js.Scores(calibration.badness);
    ref_score = js.Scores(reference.badness);
    joint = std::move(js);
  } else {
    score = calibration.badness.front();
    ref_score = reference.badness.front();
  }
  std::vector<int> bin = calibration.bin;
  if (bin.empty()) bin.assign(score.size(), 0);
  for (int b = 0; b < options.num_bins; ++b) {
    MondrianOptions mo = options.mondrian;
    ConformalOptions& co = mo.conformal;
    if (mo.bonferroni) co.delta /= static_cast<double>(options.num_bins);
    std::vector<double> s, ref;
    std::vector<uint8_t> f;
    std::vector<int64_t> q;
    for (size_t i = 0; i < score.size(); ++i) {
      if (bin[i] != b) continue;
      s.push_back(score[i]);
      f.push_back(calibration.failure[i]);
      if (!calibration.sequence.empty()) q.push_back(calibration.sequence[i]);
    }
    for (size_t i = 0; i < ref_score.size(); ++i) {
      if (BinAt(reference.bin, i) == b) ref.push_back(ref_score[i]);
    }
    ConformalThreshold t;
    if (co.guarantee == GuaranteeKind::kSelectiveRisk) {
      std::vector<int64_t> ids = q;
      std::sort(ids.begin(), ids.end());
      const int64_t num_seq = q.empty() ? static_cast<int64_t>(s.size())
                                        : std::unique(ids.begin(), ids.end()) - ids.begin();
      co.grid = QuantileGrid(ref, options.grid_points, GridStart(co, static_cast<int64_t>(s.size()), num_seq));
      if (co.grid.empty()) co.grid = {DBL_MAX};  // no reference in this bin: only "accept all valid" is tested
    }
    if (s.empty()) {
      POSEWATCH_ASSIGN_OR_RETURN(t, CalibrateConformal(s, f, q, co));
      t.fallback = true;
      t.max_score = -kInf;
      const std::string reason = "no calibration sample in this bin";
      // The method's own reason ("... on 0 samples") would hide why; the guarantee text says it too.
      const size_t at = t.fallback_reason.empty() ? std::string::npos : t.guarantee.find(t.fallback_reason);
      if (at != std::string::npos) t.guarantee.replace(at, t.fallback_reason.size(), reason);
      t.fallback_reason = reason;
    } else {
      POSEWATCH_ASSIGN_OR_RETURN(t, CalibrateConformal(s, f, q, co));
    }
    std::vector<double> thr = joint ? joint->MonitorThresholds(t.max_score) : std::vector<double>{t.max_score};
    rule.bins.push_back(std::move(t));
    rule.max_badness.push_back(std::move(thr));
  }
  return rule;
}

GuaranteeOutcome MeasureOutcome(const std::vector<uint8_t>& accepted, const std::vector<uint8_t>& failure,
                                const std::vector<int>& bin, int b, GuaranteeKind kind) {
  GuaranteeOutcome o;
  int64_t good = 0, acc_good = 0, acc_fail = 0;
  for (size_t i = 0; i < failure.size(); ++i) {
    if (b >= 0 && BinAt(bin, i) != b) continue;
    ++o.num_samples;
    const bool f = failure[i] != 0, a = accepted[i] != 0;
    o.num_failures += f;
    good += !f;
    o.num_accepted += a;
    acc_fail += a && f;
    acc_good += a && !f;
  }
  if (o.num_samples == 0) return o;
  o.coverage = double(o.num_accepted) / double(o.num_samples);
  o.good_coverage = good > 0 ? double(acc_good) / double(good) : kNaN;
  o.risk = o.num_accepted > 0 ? double(acc_fail) / double(o.num_accepted) : 0.0;
  if (kind == GuaranteeKind::kFailureRecall) {
    o.achieved = o.num_failures > 0 ? double(acc_fail) / double(o.num_failures) : kNaN;
  } else {
    o.achieved = o.risk;
  }
  return o;
}

namespace {

// The steps of EvaluateGuarantee, in the order it runs them.

// Bin b of the evaluation: -1 = all samples, else the bin's own statistics.
GuaranteeStats& StatsOf(GuaranteeEvaluation& ev, int b) {
  return b < 0 ? ev.overall : ev.bins[static_cast<size_t>(b)];
}

base::Status CheckGuaranteeInputs(const CalibrationPool& validation, const CalibrationPool& test,
                                  const GuaranteeOptions& options, const CalibrationPool* oracle_validation,
                                  const CalibrationPool* oracle_test) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  POSEWATCH_RETURN_IF_ERROR(test.Validate().WithContext("test"));
  if (test.monitors != validation.monitors) {
    return base::InvalidArgumentError("EvaluateGuarantee: the test pool has other monitors than the validation pool");
  }
  const bool with_oracle = oracle_validation != nullptr && oracle_test != nullptr;
  if (with_oracle && (oracle_validation->size() != validation.size() || oracle_test->size() != test.size())) {
    return base::InvalidArgumentError("EvaluateGuarantee: the oracle pools must have the sizes of validation and test");
  }
  return base::Status::Ok();
}

// The evaluation's header (rule, guarantee, target) and its labelled bins, before any measurement.
GuaranteeEvaluation EmptyEvaluation(const CalibrationPool& validation, const RuleOptions& rule_options,
                                    const GuaranteeOptions& options) {
  const ConformalOptions& co = rule_options.mondrian.conformal;
  GuaranteeEvaluation ev;
  for (size_t j = 0; j < validation.monitors.size(); ++j) ev.rule += (j ? "+" : "") + validation.monitors[j];
  ev.kind = co.guarantee;
  ev.unit = co.unit;
  ev.target = co.guarantee == GuaranteeKind::kFailureRecall ? co.epsilon : co.alpha;
  ev.delta = co.guarantee == GuaranteeKind::kSelectiveRisk ? co.delta : kNaN;
  const int nb = rule_options.num_bins;
  ev.overall.label = "all";
  if (nb > 1) ev.bins.resize(static_cast<size_t>(nb));
  for (int b = 0; b < nb && nb > 1; ++b) {
    ev.bins[static_cast<size_t>(b)].label = static_cast<size_t>(b) < options.bin_labels.size()
                                                ? options.bin_labels[static_cast<size_t>(b)]
                                                : "bin " + std::to_string(b);
  }
  return ev;
}

// The fixed split: calibrated on validation, measured on test (and the oracle the same way).
base::Status EvaluateFixedSplit(const CalibrationPool& validation, const CalibrationPool& test,
                                const CalibrationPool& reference, const RuleOptions& rule_options,
                                const CalibrationPool* oracle_validation, const CalibrationPool* oracle_test,
                                GuaranteeEvaluation* ev) {
  const bool with_oracle = oracle_validation != nullptr && oracle_test != nullptr;
  const GuaranteeKind kind = rule_options.mondrian.conformal.guarantee;
  POSEWATCH_ASSIGN_OR_RETURN(CalibratedRule rule, CalibrateRule(validation, reference, rule_options));
  ev->guarantee = rule.bins.front().guarantee;
  const std::vector<uint8_t> acc = rule.Accepts(test.badness, test.bin);
  std::vector<uint8_t> oracle_acc;
  if (with_oracle) {
    POSEWATCH_ASSIGN_OR_RETURN(CalibratedRule orule, CalibrateRule(*oracle_validation, *oracle_validation, rule_options));
    oracle_acc = orule.Accepts(oracle_test->badness, oracle_test->bin);
  }
  const int last = static_cast<int>(ev->bins.size()) - 1;
  for (int b = -1; b <= last; ++b) {
    GuaranteeStats& st = StatsOf(*ev, b);
    st.test = MeasureOutcome(acc, test.failure, test.bin, b, kind);
    if (with_oracle) st.oracle_test = MeasureOutcome(oracle_acc, oracle_test->failure, oracle_test->bin, b, kind);
    if (b >= 0) {
      st.num_calibration = rule.bins[static_cast<size_t>(b)].num_samples;
      st.fallback = rule.bins[static_cast<size_t>(b)].fallback;
    } else {
      st.num_calibration = validation.size();
      st.fallback = std::all_of(rule.bins.begin(), rule.bins.end(), [](const ConformalThreshold& t) { return t.fallback; });
    }
  }
  return base::Status::Ok();
}

// Validation ∪ test in one pool, every sample with a sequence id and a bin.
CalibrationPool JoinPools(const CalibrationPool& validation, const CalibrationPool& test) {
  CalibrationPool pool = validation;
  const CalibrationPool& t = test;
  for (size_t j = 0; j < pool.badness.size(); ++j) pool.badness[j].insert(pool.badness[j].end(), t.badness[j].begin(), t.badness[j].end());
  pool.failure.insert(pool.failure.end(), t.failure.begin(), t.failure.end());
  auto seq = [](const CalibrationPool& p, int64_t offset) {
    std::vector<int64_t> s = p.sequence;
    if (s.empty()) {
      s.resize(static_cast<size_t>(p.size()));
      std::iota(s.begin(), s.end(), offset);
    }
    return s;
  };
  // Sequence ids of the validation and test pools never coincide (a split by sequence); samples without
  // ids get unique ones.
  std::vector<int64_t> sv = seq(validation, -1000000000LL - validation.size() - test.size());
  std::vector<int64_t> st = seq(test, -1000000000LL - test.size());
  pool.sequence = sv;
  pool.sequence.insert(pool.sequence.end(), st.begin(), st.end());
  std::vector<int> bv = validation.bin, bt = test.bin;
  if (bv.empty()) bv.assign(static_cast<size_t>(validation.size()), 0);
  if (bt.empty()) bt.assign(static_cast<size_t>(test.size()), 0);
  pool.bin = bv;
  pool.bin.insert(pool.bin.end(), bt.begin(), bt.end());
  return pool;
}

// The joined pool with the oracle's badness in place of the monitors'.
CalibrationPool JoinOraclePools(const CalibrationPool& pool, const CalibrationPool& oracle_validation,
                                const CalibrationPool& oracle_test) {
  CalibrationPool oracle_pool = pool;
  oracle_pool.monitors = oracle_validation.monitors;
  oracle_pool.badness = oracle_validation.badness;
  for (size_t j = 0; j < oracle_pool.badness.size(); ++j) {
    oracle_pool.badness[j].insert(oracle_pool.badness[j].end(), oracle_test.badness[j].begin(),
                                  oracle_test.badness[j].end());
  }
  return oracle_pool;
}

// The sample indices of each sequence, in the order of the sequence ids.
std::vector<std::vector<int64_t>> SequenceGroups(const CalibrationPool& pool) {
  std::map<int64_t, std::vector<int64_t>> by_seq;
  for (size_t i = 0; i < pool.sequence.size(); ++i) by_seq[pool.sequence[i]].push_back(static_cast<int64_t>(i));
  std::vector<std::vector<int64_t>> groups;
  for (auto& [id, members] : by_seq) groups.push_back(std::move(members));
  return groups;
}

// One random partition: the first num_cal groups of a shuffled order calibrate, the rest test.
void SplitGroups(const std::vector<std::vector<int64_t>>& groups, size_t num_cal, base::Rng* rng,
                 std::vector<size_t>* order, std::vector<int64_t>* cal_idx, std::vector<int64_t>* test_idx) {
  std::iota(order->begin(), order->end(), 0);
  for (size_t i = order->size(); i > 1; --i) std::swap((*order)[i - 1], (*order)[rng->UniformInt(static_cast<uint64_t>(i))]);
  for (size_t k = 0; k < order->size(); ++k) {
    std::vector<int64_t>& dst = k < num_cal ? *cal_idx : *test_idx;
    dst.insert(dst.end(), groups[(*order)[k]].begin(), groups[(*order)[k]].end());
  }
}

// What the partitions measured, per bin (index b + 1, 0 = all samples).
struct PartitionMeasures {
  explicit PartitionMeasures(size_t n)
      : achieved(n), excess(n), coverage(n), oracle_coverage(n), violating(n, 0) {}
  std::vector<std::vector<double>> achieved, excess, coverage, oracle_coverage;
  std::vector<int64_t> violating;
};

// Recalibrates on each of options.partitions random partitions of the joined pool by sequence and measures
// the held-out part.
base::StatusOr<PartitionMeasures> MeasurePartitions(const CalibrationPool& pool, const CalibrationPool* oracle_pool,
                                                    const CalibrationPool& reference, const RuleOptions& rule_options,
                                                    const GuaranteeOptions& options, const GuaranteeEvaluation& ev) {
  const GuaranteeKind kind = rule_options.mondrian.conformal.guarantee;
  const std::vector<std::vector<int64_t>> groups = SequenceGroups(pool);
  const size_t num_cal = std::max<size_t>(
      1, std::min(groups.size() - 1, static_cast<size_t>(std::llround(options.calibration_fraction * groups.size()))));
  const int last = static_cast<int>(ev.bins.size()) - 1;
  PartitionMeasures m(ev.bins.size() + 1);
  base::Rng rng(options.seed);
  std::vector<size_t> order(groups.size());
  for (int p = 0; p < options.partitions; ++p) {
    std::vector<int64_t> cal_idx, test_idx;
    SplitGroups(groups, num_cal, &rng, &order, &cal_idx, &test_idx);
    const CalibrationPool cal = pool.Subset(cal_idx), tst = pool.Subset(test_idx);
    POSEWATCH_ASSIGN_OR_RETURN(CalibratedRule r, CalibrateRule(cal, reference, rule_options));
    const std::vector<uint8_t> a = r.Accepts(tst.badness, tst.bin);
    std::vector<uint8_t> oa;
    if (oracle_pool != nullptr) {
      const CalibrationPool ocal = oracle_pool->Subset(cal_idx);
      POSEWATCH_ASSIGN_OR_RETURN(CalibratedRule orule, CalibrateRule(ocal, ocal, rule_options));
      oa = orule.Accepts(oracle_pool->Subset(test_idx).badness, tst.bin);
    }
    for (int b = -1; b <= last; ++b) {
      const size_t k = static_cast<size_t>(b + 1);
      const GuaranteeOutcome o = MeasureOutcome(a, tst.failure, tst.bin, b, kind);
      if (std::isnan(o.achieved)) continue;
      m.achieved[k].push_back(o.achieved);
      m.excess[k].push_back(o.achieved - ev.target);
      m.coverage[k].push_back(o.coverage);
      m.violating[k] += o.achieved > ev.target + 1e-12;
      if (oracle_pool != nullptr) {
        m.oracle_coverage[k].push_back(MeasureOutcome(oa, tst.failure, tst.bin, b, kind).coverage);
      }
    }
  }
  return m;
}

void SummarizePartitions(const PartitionMeasures& m, GuaranteeEvaluation* ev) {
  for (size_t k = 0; k < m.achieved.size(); ++k) {
    GuaranteeStats& st = StatsOf(*ev, static_cast<int>(k) - 1);
    st.partitions = static_cast<int64_t>(m.achieved[k].size());
    if (st.partitions == 0) continue;
    st.mean_achieved = Mean(m.achieved[k]);
    st.p90_violation = Percentile(m.excess[k], 0.9);
    st.share_violating = double(m.violating[k]) / double(st.partitions);
    st.mean_coverage = Mean(m.coverage[k]);
    st.oracle_mean_coverage = Mean(m.oracle_coverage[k]);
  }
}

}  // namespace

base::StatusOr<GuaranteeEvaluation> EvaluateGuarantee(const CalibrationPool& validation, const CalibrationPool& test,
                                                      const CalibrationPool& reference, const RuleOptions& rule_options,
                                                      const GuaranteeOptions& options,
                                                      const CalibrationPool* oracle_validation,
                                                      const CalibrationPool* oracle_test) {
  POSEWATCH_RETURN_IF_ERROR(CheckGuaranteeInputs(validation, test, options, oracle_validation, oracle_test));
  const bool with_oracle = oracle_validation != nullptr && oracle_test != nullptr;
  GuaranteeEvaluation ev = EmptyEvaluation(validation, rule_options, options);
  POSEWATCH_RETURN_IF_ERROR(
      EvaluateFixedSplit(validation, test, reference, rule_options, oracle_validation, oracle_test, &ev));
  if (options.partitions == 0) return ev;

  const CalibrationPool pool = JoinPools(validation, test);
  CalibrationPool oracle_pool;
  if (with_oracle) oracle_pool = JoinOraclePools(pool, *oracle_validation, *oracle_test);
  POSEWATCH_ASSIGN_OR_RETURN(const PartitionMeasures measures,
                             MeasurePartitions(pool, with_oracle ? &oracle_pool : nullptr, reference, rule_options,
                                               options, ev));
  SummarizePartitions(measures, &ev);
  return ev;
}

}  // namespace posewatch::eval
