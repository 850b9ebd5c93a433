#include "posewatch/pipeline/calibrate.h"

#include <cfloat>
#include <cmath>
#include <cstdio>

#include "posewatch/io/csv.h"
#include "posewatch/pipeline/study.h"

namespace posewatch::pipeline {
namespace {

// The flag's names; data::ToString(kValidation) is "val" (the per-sample CSVs' spelling), accepted too.
base::StatusOr<data::Split> SplitFromString(const std::string& flag, const std::string& name) {
  if (name == "train") return data::Split::kTrain;
  if (name == "validation" || name == "val") return data::Split::kValidation;
  if (name == "test") return data::Split::kTest;
  return base::InvalidArgumentError(flag + " '" + name + "': expected train, validation or test");
}

// The list as the command line gives it: "a,b".
std::string CommaList(const std::vector<std::string>& items) {
  std::string out;
  for (const std::string& item : items) out += (out.empty() ? "" : ",") + item;
  return out;
}

nlohmann::json JsonNumber(double v) {
  if (std::isnan(v)) return nullptr;
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return v;
}

// The score CSV holds each badness to kCsvDigits significant digits (io::FormatCsvDouble) and calibration ran on
// those values; the online suite compares the full double. The rule written is the largest double whose
// kCsvDigits-digit rounding the calibrated rule accepts, so that online exactly the frames are accepted whose
// CSV badness the calibration accepted (the frame at the threshold included).
constexpr int kCsvDigits = io::kCsvDefaultDigits;

double RoundedAsInCsv(double v) {
  double out = v;
  io::ParseCsvDouble(io::FormatCsvDouble(v, kCsvDigits), &out);
  return out;
}

double OnlineThreshold(double t) {
  if (!std::isfinite(t) || t >= DBL_MAX) return t;  // reject all / accept every judged output
  const double span = 2e-8 * std::abs(t) + 1e-300;  // more than one unit of the 9th digit either side
  double lo = t - span, hi = t + span;              // RoundedAsInCsv(lo) <= t < RoundedAsInCsv(hi)
  while (std::nextafter(lo, hi) < hi) {
    const double mid = lo + 0.5 * (hi - lo);
    if (mid <= lo || mid >= hi) break;
    (RoundedAsInCsv(mid) <= t ? lo : hi) = mid;
  }
  return lo;
}

monitors::RuleBin ToRuleBin(const BinSpec& bins, int b) {
  monitors::RuleBin rb;
  if (bins.feature == BinSpec::Feature::kBoxHeightPx) {
    rb.feature = monitors::RuleBin::Feature::kBoxHeightPx;
    rb.min_px = bins.edges[static_cast<size_t>(b)];
    rb.max_px = bins.edges[static_cast<size_t>(b) + 1];
  } else if (bins.feature == BinSpec::Feature::kDomain) {
    rb.feature = monitors::RuleBin::Feature::kDomain;
    rb.domain = bins.domains[static_cast<size_t>(b)];
  }
  return rb;
}

// The method and its target from the request (exactly one of epsilon and alpha).
base::StatusOr<eval::RuleOptions> RuleOptionsOf(const CalibrateRequest& q) {
  eval::RuleOptions ro;
  eval::ConformalOptions& co = ro.mondrian.conformal;
  if (!std::isnan(q.epsilon)) {
    co.guarantee = eval::GuaranteeKind::kFailureRecall;
    co.epsilon = q.epsilon;
  } else {
    co.guarantee = eval::GuaranteeKind::kSelectiveRisk;
    co.alpha = q.alpha;
    co.delta = q.delta;
  }
  POSEWATCH_ASSIGN_OR_RETURN(co.unit, eval::SamplingUnitFromString(q.unit));
  co.seed = q.seed;
  ro.grid_points = q.grid_points;
  ro.mondrian.bonferroni = q.bonferroni_bins;
  if (base::Status s = co.Validate(); !s.ok() && co.guarantee == eval::GuaranteeKind::kFailureRecall) {
    return s.WithContext("--epsilon");
  }
  return ro;
}

// One score argument per dataset, none or one losses file per dataset, and a method.
base::Status CheckInputs(const CalibrateRequest& q) {
  if (q.scores.size() != q.data.size()) {
    return base::InvalidArgumentError("--scores: expected one argument per --data (" + std::to_string(q.data.size()) +
                                      "), found " + std::to_string(q.scores.size()));
  }
  if (!q.losses.empty() && q.losses.size() != q.data.size()) {
    return base::InvalidArgumentError("--losses: expected none or one per --data (" + std::to_string(q.data.size()) +
                                      "), found " + std::to_string(q.losses.size()));
  }
  if (std::isnan(q.epsilon) && std::isnan(q.alpha)) {
    return base::InvalidArgumentError("give --epsilon (failure recall) or --alpha [--delta] (selective risk)");
  }
  return base::Status::Ok();
}

// The calibration and the reference splits of `num_monitors` monitors.
base::Status SplitsOf(const CalibrateRequest& q, size_t num_monitors, std::vector<data::Split>* cal,
                      std::vector<data::Split>* grid) {
  if (num_monitors == 0) return base::InvalidArgumentError("--monitor: no monitor name given");
  // --split all: the whole dataset calibrates. The selective-risk grid and the joint map of several monitors
  // need an unlabelled reference the calibration never saw, which a dataset used whole does not leave.
  if (q.split == "all") {
    if (!std::isnan(q.alpha) || num_monitors > 1) {
      return base::InvalidArgumentError(
          "--split all: the selective-risk grid (--alpha) and the joint rule of several monitors need an unlabelled "
          "reference split that the calibration does not use; calibrate one monitor with --epsilon, or use "
          "--split validation / test with --grid-split train");
    }
    *cal = {data::Split::kTrain, data::Split::kValidation, data::Split::kTest};
    return base::Status::Ok();
  }
  base::StatusOr<data::Split> split = SplitFromString("--split", q.split);
  if (!split.ok()) return split.status().WithContext("expected train, validation, test or all");
  base::StatusOr<data::Split> grid_split = SplitFromString("--grid-split", q.grid_split);
  if (!grid_split.ok()) return grid_split.status();
  if (*grid_split == *split) {
    return base::InvalidArgumentError("--grid-split '" + q.grid_split + "' must differ from --split '" + q.split +
                                      "' (the grid must not see the calibration data)");
  }
  *cal = {*split};
  *grid = {*grid_split};
  return base::Status::Ok();
}

// Pools every dataset of the request into `cal` and `ref`; fills result->sources and, for domain bins, the
// domains.
base::Status PoolDatasets(const CalibrateRequest& q, const std::vector<data::Split>& cal_splits,
                          const std::vector<data::Split>& grid_splits, CalibrateResult* result,
                          eval::CalibrationPool* cal, eval::CalibrationPool* ref) {
  StudyOptions so;
  so.out_dir = ".";
  BinSpec& bins = result->bins;
  for (size_t d = 0; d < q.data.size(); ++d) {
    POSEWATCH_ASSIGN_OR_RETURN(data::Dataset ds, data::Dataset::Open(q.data[d], q.overrides));
    if (bins.feature == BinSpec::Feature::kDomain) {
      const std::string domain = ds.spec().domain.empty() ? ds.spec().name : ds.spec().domain;
      for (const std::string& seen : bins.domains) {
        if (seen == domain) {
          return base::InvalidArgumentError("--bins domain: two --data have the domain '" + domain + "'");
        }
      }
      bins.domains.push_back(domain);
    }
    StudyInput in;
    in.data = q.data[d];
    in.scores = q.scores[d];
    if (!q.losses.empty()) in.losses = q.losses[d];
    in.overrides = q.overrides;
    POSEWATCH_ASSIGN_OR_RETURN(StudyDataset sd, LoadStudyDataset(in, ds, so));
    // Sequence ids stay unique across datasets.
    const int64_t offset = static_cast<int64_t>(d) * 1000000000LL;
    POSEWATCH_ASSIGN_OR_RETURN(eval::CalibrationPool c,
                               MakeCalibrationPool(sd, q.monitors, result->failure, bins, cal_splits,
                                                   static_cast<int>(d), offset));
    POSEWATCH_ASSIGN_OR_RETURN(eval::CalibrationPool r,
                               MakeCalibrationPool(sd, q.monitors, result->failure, bins, grid_splits,
                                                   static_cast<int>(d), offset));
    POSEWATCH_RETURN_IF_ERROR(AppendPool(cal, c));
    POSEWATCH_RETURN_IF_ERROR(AppendPool(ref, r));
    result->sources.push_back({q.data[d], CommaList(q.scores[d]), ds.spec().domain, c.size(), r.size()});
  }
  return base::Status::Ok();
}

// The rules of each bin, each monitor's threshold widened to the CSV rounding (see OnlineThreshold).
std::vector<monitors::RejectRule> OnlineRules(const CalibrateResult& r) {
  std::vector<monitors::RejectRule> rules;
  const std::vector<std::string>& names = r.request.monitors;
  for (int b = 0; b < r.bins.num_bins(); ++b) {
    const eval::ConformalThreshold& t = r.rule.bins[static_cast<size_t>(b)];
    const std::string where = r.bins.feature == BinSpec::Feature::kNone ? "" : r.bins.Label(b) + ": ";
    for (size_t j = 0; j < names.size(); ++j) {
      monitors::RejectRule rule;
      rule.monitor = names[j];
      rule.max_badness = OnlineThreshold(r.rule.max_badness[static_cast<size_t>(b)][j]);
      rule.reject_if_invalid = true;
      rule.bin = ToRuleBin(r.bins, b);
      rule.guarantee = where + r.failure.Describe() + " is a failure; " + t.guarantee;
      rules.push_back(rule);
    }
  }
  return rules;
}

std::string Percent(double v) {
  if (std::isnan(v)) return "n/a";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f %%", 100.0 * v);
  return buf;
}

// printf into a std::string.
template <typename... Args>
void Append(std::string* out, const char* format, Args... args) {
  const int n = std::snprintf(nullptr, 0, format, args...);
  if (n <= 0) return;
  std::string buf(static_cast<size_t>(n) + 1, '\0');
  std::snprintf(buf.data(), buf.size(), format, args...);
  buf.resize(static_cast<size_t>(n));
  *out += buf;
}

}  // namespace

nlohmann::json CalibrateResult::ToJson() const {
  const eval::ConformalOptions& co = conformal;
  const std::vector<std::string>& names = request.monitors;
  const size_t num_monitors = names.size();
  nlohmann::json bins_json = nlohmann::json::array();
  for (int b = 0; b < bins.num_bins(); ++b) {
    const eval::ConformalThreshold& t = rule.bins[static_cast<size_t>(b)];
    nlohmann::json thresholds = nlohmann::json::object();
    for (size_t j = 0; j < num_monitors; ++j) {
      thresholds[names[j]] = JsonNumber(rules[static_cast<size_t>(b) * num_monitors + j].max_badness);
    }
    bins_json.push_back({{"bin", bins.Label(b)},
                         {"max_badness", thresholds},
                         {"joint_score_threshold", rule.joint ? JsonNumber(t.max_score) : nullptr},
                         {"num_calibration_samples", t.num_samples},
                         {"num_calibration_failures", t.num_failures},
                         {"num_units", t.num_units},
                         {"expected_coverage", JsonNumber(t.coverage)},
                         {"expected_good_coverage", JsonNumber(t.good_coverage)},
                         {"calibration_failure_miss_rate", JsonNumber(t.failure_miss_rate)},
                         {"calibration_selective_risk", JsonNumber(t.selective_risk)},
                         {"p_value", JsonNumber(t.p_value)},
                         {"fallback", t.fallback},
                         {"fallback_reason", t.fallback_reason},
                         {"guarantee", rules[static_cast<size_t>(b) * num_monitors].guarantee}});
  }
  nlohmann::json sources_json = nlohmann::json::array();
  for (const CalibrateSource& s : sources) {
    sources_json.push_back({{"data", s.data},
                            {"scores", s.scores},
                            {"domain", s.domain},
                            {"calibration_samples", s.calibration_samples},
                            {"reference_samples", s.reference_samples}});
  }
  const bool recall = co.guarantee == eval::GuaranteeKind::kFailureRecall;
  return {{"method", std::string(eval::ToString(co.guarantee))},
          {"target", co.DescribeTarget()},
          {"epsilon", recall ? JsonNumber(co.epsilon) : nullptr},
          {"alpha", !recall ? JsonNumber(co.alpha) : nullptr},
          {"delta", !recall ? JsonNumber(co.delta) : nullptr},
          {"failure", failure.Describe()},
          {"unit", std::string(eval::ToString(co.unit))},
          {"split", request.split},
          {"grid_split", request.split == "all" ? std::string("none") : request.grid_split},
          {"grid_points", request.grid_points},
          {"monitors", names},
          {"combination", num_monitors > 1
                              ? "joint: one threshold on max_j F_j(badness_j), F_j = monitor j's empirical CDF on "
                                "the grid split; reject if any monitor exceeds its threshold (no Bonferroni split)"
                              : "single monitor"},
          {"bins", request.bins.empty() ? "none" : request.bins},
          {"bonferroni_bins", request.bonferroni_bins},
          {"sources", sources_json},
          {"per_bin", bins_json}};
}

std::string CalibrateResult::Summary() const {
  const std::vector<std::string>& names = request.monitors;
  std::string out;
  Append(&out, "calibrated %s on %s (%lld samples), %s, unit %s%s -> %s\n", CommaList(names).c_str(),
         request.split.c_str(), static_cast<long long>(num_calibration_samples), conformal.DescribeTarget().c_str(),
         request.unit.c_str(), names.size() > 1 ? ", joint over the monitors" : "", request.out.c_str());
  for (int b = 0; b < bins.num_bins(); ++b) {
    const eval::ConformalThreshold& t = rule.bins[static_cast<size_t>(b)];
    Append(&out, "  %s: n %lld (%lld failures, %lld units), expected coverage %s (good outputs %s)%s\n",
           bins.Label(b).c_str(), static_cast<long long>(t.num_samples), static_cast<long long>(t.num_failures),
           static_cast<long long>(t.num_units), Percent(t.coverage).c_str(), Percent(t.good_coverage).c_str(),
           t.fallback ? " — FALLBACK: reject all" : "");
    for (size_t j = 0; j < names.size(); ++j) {
      Append(&out, "    reject if %s badness > %.9g\n", names[j].c_str(),
             rules[static_cast<size_t>(b) * names.size() + j].max_badness);
    }
    Append(&out, "    guarantee: %s\n", t.guarantee.c_str());
  }
  return out;
}

base::StatusOr<CalibrateResult> Calibrate(const CalibrateRequest& request) {
  POSEWATCH_RETURN_IF_ERROR(CheckInputs(request));
  CalibrateResult result;
  result.request = request;
  base::StatusOr<FailureSpec> failure = FailureSpec::Parse(request.failure);
  if (!failure.ok()) return failure.status().WithContext("--failure");
  result.failure = *failure;
  base::StatusOr<BinSpec> bins = BinSpec::Parse(request.bins);
  if (!bins.ok()) return bins.status().WithContext("--bins");
  result.bins = *bins;
  std::vector<data::Split> cal_splits, grid_splits;
  POSEWATCH_RETURN_IF_ERROR(SplitsOf(request, request.monitors.size(), &cal_splits, &grid_splits));
  POSEWATCH_ASSIGN_OR_RETURN(eval::RuleOptions ro, RuleOptionsOf(request));
  result.conformal = ro.mondrian.conformal;

  eval::CalibrationPool cal, ref;
  POSEWATCH_RETURN_IF_ERROR(PoolDatasets(request, cal_splits, grid_splits, &result, &cal, &ref));
  if (cal.size() == 0) {
    return base::InvalidArgumentError("--split " + request.split + ": no sample with a " +
                                      std::string(eval::ToString(result.failure.loss)) +
                                      " ground truth to calibrate on");
  }
  result.num_calibration_samples = cal.size();
  ro.num_bins = result.bins.num_bins();
  base::StatusOr<eval::CalibratedRule> rule = eval::CalibrateRule(cal, ref, ro);
  if (!rule.ok()) {
    return rule.status().WithContext(result.conformal.guarantee == eval::GuaranteeKind::kSelectiveRisk
                                         ? "--alpha/--delta"
                                         : "calibration");
  }
  result.rule = std::move(rule).value();
  result.rules = OnlineRules(result);
  if (!request.out.empty()) {
    POSEWATCH_RETURN_IF_ERROR(monitors::WriteRejectRules(request.out, result.rules, result.ToJson()));
  }
  return result;
}

}  // namespace posewatch::pipeline
