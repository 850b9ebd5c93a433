// `posewatch calibrate` — a monitor's reject threshold with a finite-sample guarantee (eval/conformal.h).
//
//   posewatch calibrate --data out/studio --scores scores_studio.csv --monitor canny --failure 'mpjpe_mm>150'
//       --epsilon 0.1 --out rules_canny.json                       (failure recall >= 90 %)
//   posewatch calibrate --data out/studio --scores scores_studio.csv --monitor feature,canny,time
//       --failure 'mpjpe_mm>150' --alpha 0.05 --delta 0.1 --bins height:0,80,150,inf --out rules.json
//
// Calibrates on the validation split (the paper's 50/10/40 split by sequence; --split to choose), builds the
// selective-risk grid and the joint map of several monitors from the train split (labels unused; --grid-split),
// writes RULES.json (monitors/reject_rules.h: the rules, each with its guarantee in words, plus a
// "calibration" block with n, the expected coverage and the method) atomically, and prints the rules.
// Several monitors in --monitor make one rule "reject if any monitor says so", calibrated jointly by a
// threshold search along the max of the monitors' train-split CDFs (eval::JointScore) — no Bonferroni split.
#include <nlohmann/json.hpp>

#include <cfloat>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "../command.h"
#include "posewatch/data/dataset.h"
#include "posewatch/data/dataset_flags.h"
#include "posewatch/eval/guarantee.h"
#include "posewatch/io/csv.h"
#include "posewatch/monitors/reject_rules.h"
#include "posewatch/pipeline/calibration.h"
#include "posewatch/pipeline/study.h"

namespace posewatch::cli {
namespace {

// The flag's names; data::ToString(kValidation) is "val" (the per-sample CSVs' spelling), accepted too.
base::StatusOr<data::Split> SplitFromString(const std::string& flag, const std::string& name) {
  if (name == "train") return data::Split::kTrain;
  if (name == "validation" || name == "val") return data::Split::kValidation;
  if (name == "test") return data::Split::kTest;
  return base::InvalidArgumentError(flag + " '" + name + "': expected train, validation or test");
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

monitors::RuleBin ToRuleBin(const pipeline::BinSpec& bins, int b) {
  monitors::RuleBin rb;
  if (bins.feature == pipeline::BinSpec::Feature::kBoxHeightPx) {
    rb.feature = monitors::RuleBin::Feature::kBoxHeightPx;
    rb.min_px = bins.edges[static_cast<size_t>(b)];
    rb.max_px = bins.edges[static_cast<size_t>(b) + 1];
  } else if (bins.feature == pipeline::BinSpec::Feature::kDomain) {
    rb.feature = monitors::RuleBin::Feature::kDomain;
    rb.domain = bins.domains[static_cast<size_t>(b)];
  }
  return rb;
}

class CalibrateCommand : public Command {
 public:
  std::string name() const override { return "calibrate"; }
  std::string help() const override {
    return "Calibrate reject thresholds with a statistical guarantee (conformal failure recall or "
           "Learn-then-Test selective risk) and write a rules file for `score --reject`";
  }
  void Configure(CLI::App& app) override {
    app.add_option("--data", data_, "Dataset directory or posewatch.json (repeat for several domains)")->required();
    app.add_option("--scores", scores_,
                   "Score CSV(s) from `posewatch score`, one argument per --data (several files: comma-separated)")
        ->required();
    app.add_option("--losses", losses_, "Optional `posewatch losses` CSV per --data (default: compute them)");
    data::AddDatasetOverrideFlags(app, &overrides_);
    app.add_option("--monitor", monitor_,
                   "Monitor to calibrate; several comma-separated = one joint rule (reject if any says so)")
        ->required();
    app.add_option("--failure", failure_, "What is a failure: LOSS>VALUE (mpjpe_mm, rec_mm, shape_mm) or mask_iou<VALUE")
        ->capture_default_str();
    auto* eps = app.add_option("--epsilon", epsilon_,
                               "Failure recall: at most this share of failures may be accepted (e.g. 0.1)");
    auto* alpha = app.add_option("--alpha", alpha_,
                                 "Selective risk: at most this failure rate among accepted outputs (e.g. 0.05)");
    eps->excludes(alpha);
    app.add_option("--delta", delta_, "Selective risk: the bound may fail with probability delta")
        ->capture_default_str();
    app.add_option("--unit", unit_,
                   "Exchangeable unit: sequence (frames of a video are not exchangeable), one_per_sequence, or "
                   "frame (i.i.d. images only)")
        ->check(CLI::IsMember({"sequence", "one_per_sequence", "frame"}))
        ->capture_default_str();
    app.add_option("--bins", bins_,
                   "Mondrian bins: none, height (box height px; default edges 0,80,150,inf), height:E0,E1,..., or "
                   "domain (one bin per --data)")
        ->capture_default_str();
    app.add_option("--split", split_,
                   "Calibration split: train, validation or test (the paper's 50/10/40 parts), or all: every sample "
                   "of a dedicated calibration dataset (one monitor with --epsilon: no grid split is needed)")
        ->capture_default_str();
    app.add_option("--grid-split", grid_split_,
                   "Unlabelled reference split for the selective-risk grid and the joint map of several monitors")
        ->capture_default_str();
    app.add_option("--grid-points", grid_points_, "Selective-risk grid points")
        ->check(CLI::Range(2, 100000))
        ->capture_default_str();
    app.add_flag("--bonferroni-bins", bonferroni_,
                 "Selective risk: divide delta by the number of bins so that all bins hold together");
    app.add_option("--seed", seed_, "Seed of the one_per_sequence draw")->capture_default_str();
    app.add_option("--out", out_, "Rules file to write (JSON, atomically)")->required();
  }

  base::Status Run(const GlobalFlags& global) override {
    if (scores_.size() != data_.size()) {
      return base::InvalidArgumentError("--scores: expected one argument per --data (" +
                                        std::to_string(data_.size()) + "), found " + std::to_string(scores_.size()));
    }
    if (!losses_.empty() && losses_.size() != data_.size()) {
      return base::InvalidArgumentError("--losses: expected none or one per --data (" + std::to_string(data_.size()) +
                                        "), found " + std::to_string(losses_.size()));
    }
    if (std::isnan(epsilon_) && std::isnan(alpha_)) {
      return base::InvalidArgumentError("give --epsilon (failure recall) or --alpha [--delta] (selective risk)");
    }
    base::StatusOr<pipeline::FailureSpec> failure = pipeline::FailureSpec::Parse(failure_);
    if (!failure.ok()) return failure.status().WithContext("--failure");
    base::StatusOr<pipeline::BinSpec> bins = pipeline::BinSpec::Parse(bins_);
    if (!bins.ok()) return bins.status().WithContext("--bins");
    const std::vector<std::string> monitor_names = SplitCommaList(monitor_);
    if (monitor_names.empty()) return base::InvalidArgumentError("--monitor: no monitor name given");
    // --split all: the whole dataset calibrates. The selective-risk grid and the joint map of several monitors
    // need an unlabelled reference the calibration never saw, which a dataset used whole does not leave.
    const bool whole = split_ == "all";
    if (whole && (!std::isnan(alpha_) || monitor_names.size() > 1)) {
      return base::InvalidArgumentError(
          "--split all: the selective-risk grid (--alpha) and the joint rule of several monitors need an unlabelled "
          "reference split that the calibration does not use; calibrate one monitor with --epsilon, or use "
          "--split validation / test with --grid-split train");
    }
    std::vector<data::Split> cal_splits, grid_splits;
    if (whole) {
      cal_splits = {data::Split::kTrain, data::Split::kValidation, data::Split::kTest};
    } else {
      base::StatusOr<data::Split> split = SplitFromString("--split", split_);
      if (!split.ok()) return split.status().WithContext("expected train, validation, test or all");
      base::StatusOr<data::Split> grid_split = SplitFromString("--grid-split", grid_split_);
      if (!grid_split.ok()) return grid_split.status();
      if (*grid_split == *split) {
        return base::InvalidArgumentError("--grid-split '" + grid_split_ + "' must differ from --split '" + split_ +
                                          "' (the grid must not see the calibration data)");
      }
      cal_splits = {*split};
      grid_splits = {*grid_split};
    }

    eval::RuleOptions ro;
    eval::ConformalOptions& co = ro.mondrian.conformal;
    if (!std::isnan(epsilon_)) {
      co.guarantee = eval::GuaranteeKind::kFailureRecall;
      co.epsilon = epsilon_;
    } else {
      co.guarantee = eval::GuaranteeKind::kSelectiveRisk;
      co.alpha = alpha_;
      co.delta = delta_;
    }
    POSEWATCH_ASSIGN_OR_RETURN(co.unit, eval::SamplingUnitFromString(unit_));
    co.seed = seed_;
    ro.grid_points = grid_points_;
    ro.mondrian.bonferroni = bonferroni_;
    if (base::Status s = co.Validate(); !s.ok() && co.guarantee == eval::GuaranteeKind::kFailureRecall) {
      return s.WithContext("--epsilon");
    }

    // Pools over every --data.
    eval::CalibrationPool cal, ref;
    pipeline::StudyOptions so;
    so.out_dir = ".";
    nlohmann::json sources = nlohmann::json::array();
    for (size_t d = 0; d < data_.size(); ++d) {
      POSEWATCH_ASSIGN_OR_RETURN(data::Dataset ds, data::Dataset::Open(data_[d], overrides_));
      if (bins->feature == pipeline::BinSpec::Feature::kDomain) {
        const std::string domain = ds.spec().domain.empty() ? ds.spec().name : ds.spec().domain;
        for (const std::string& seen : bins->domains) {
          if (seen == domain) {
            return base::InvalidArgumentError("--bins domain: two --data have the domain '" + domain + "'");
          }
        }
        bins->domains.push_back(domain);
      }
      pipeline::StudyInput in;
      in.data = data_[d];
      in.scores = SplitCommaList(scores_[d]);
      if (!losses_.empty()) in.losses = losses_[d];
      in.overrides = overrides_;
      POSEWATCH_ASSIGN_OR_RETURN(pipeline::StudyDataset sd, pipeline::LoadStudyDataset(in, ds, so));
      const int64_t offset = static_cast<int64_t>(d) * 1000000000LL;
      POSEWATCH_ASSIGN_OR_RETURN(eval::CalibrationPool c,
                                 pipeline::MakeCalibrationPool(sd, monitor_names, *failure, *bins, cal_splits,
                                                               static_cast<int>(d), offset));
      POSEWATCH_ASSIGN_OR_RETURN(eval::CalibrationPool r,
                                 pipeline::MakeCalibrationPool(sd, monitor_names, *failure, *bins, grid_splits,
                                                               static_cast<int>(d), offset));
      POSEWATCH_RETURN_IF_ERROR(pipeline::AppendPool(&cal, c));
      POSEWATCH_RETURN_IF_ERROR(pipeline::AppendPool(&ref, r));
      sources.push_back({{"data", data_[d]},
                         {"scores", scores_[d]},
                         {"domain", ds.spec().domain},
                         {"calibration_samples", c.size()},
                         {"reference_samples", r.size()}});
    }
    if (cal.size() == 0) {
      return base::InvalidArgumentError("--split " + split_ + ": no sample with a " +
                                        std::string(eval::ToString(failure->loss)) + " ground truth to calibrate on");
    }
    ro.num_bins = bins->num_bins();
    base::StatusOr<eval::CalibratedRule> rule = eval::CalibrateRule(cal, ref, ro);
    if (!rule.ok()) {
      return rule.status().WithContext(co.guarantee == eval::GuaranteeKind::kSelectiveRisk ? "--alpha/--delta"
                                                                                            : "calibration");
    }

    // Rules and the calibration block.
    std::vector<monitors::RejectRule> rules;
    nlohmann::json bins_json = nlohmann::json::array();
    for (int b = 0; b < ro.num_bins; ++b) {
      const eval::ConformalThreshold& t = rule->bins[static_cast<size_t>(b)];
      const std::string where = bins->feature == pipeline::BinSpec::Feature::kNone ? "" : bins->Label(b) + ": ";
      const std::string guarantee = where + failure->Describe() + " is a failure; " + t.guarantee;
      nlohmann::json thresholds = nlohmann::json::object();
      for (size_t j = 0; j < monitor_names.size(); ++j) {
        monitors::RejectRule r;
        r.monitor = monitor_names[j];
        r.max_badness = OnlineThreshold(rule->max_badness[static_cast<size_t>(b)][j]);
        r.reject_if_invalid = true;
        r.bin = ToRuleBin(*bins, b);
        r.guarantee = guarantee;
        rules.push_back(r);
        thresholds[monitor_names[j]] = JsonNumber(r.max_badness);
      }
      bins_json.push_back({{"bin", bins->Label(b)},
                           {"max_badness", thresholds},
                           {"joint_score_threshold", rule->joint ? JsonNumber(t.max_score) : nullptr},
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
                           {"guarantee", guarantee}});
    }
    nlohmann::json calibration = {
        {"method", std::string(eval::ToString(co.guarantee))},
        {"target", co.DescribeTarget()},
        {"epsilon", co.guarantee == eval::GuaranteeKind::kFailureRecall ? JsonNumber(co.epsilon) : nullptr},
        {"alpha", co.guarantee == eval::GuaranteeKind::kSelectiveRisk ? JsonNumber(co.alpha) : nullptr},
        {"delta", co.guarantee == eval::GuaranteeKind::kSelectiveRisk ? JsonNumber(co.delta) : nullptr},
        {"failure", failure->Describe()},
        {"unit", std::string(eval::ToString(co.unit))},
        {"split", split_},
        {"grid_split", whole ? std::string("none") : grid_split_},
        {"grid_points", grid_points_},
        {"monitors", monitor_names},
        {"combination", monitor_names.size() > 1
                            ? "joint: one threshold on max_j F_j(badness_j), F_j = monitor j's empirical CDF on the "
                              "grid split; reject if any monitor exceeds its threshold (no Bonferroni split)"
                            : "single monitor"},
        {"bins", bins_.empty() ? "none" : bins_},
        {"bonferroni_bins", bonferroni_},
        {"sources", sources},
        {"per_bin", bins_json}};
    POSEWATCH_RETURN_IF_ERROR(monitors::WriteRejectRules(out_, rules, calibration));

    std::printf("calibrated %s on %s (%lld samples), %s, unit %s%s -> %s\n", monitor_.c_str(), split_.c_str(),
                static_cast<long long>(cal.size()), co.DescribeTarget().c_str(), unit_.c_str(),
                monitor_names.size() > 1 ? ", joint over the monitors" : "", out_.c_str());
    for (int b = 0; b < ro.num_bins; ++b) {
      const eval::ConformalThreshold& t = rule->bins[static_cast<size_t>(b)];
      auto pct = [](double v) {
        if (std::isnan(v)) return std::string("n/a");
        char buf[32];
        std::snprintf(buf, sizeof buf, "%.1f %%", 100.0 * v);
        return std::string(buf);
      };
      std::printf("  %s: n %lld (%lld failures, %lld units), expected coverage %s (good outputs %s)%s\n",
                  bins->Label(b).c_str(), static_cast<long long>(t.num_samples),
                  static_cast<long long>(t.num_failures), static_cast<long long>(t.num_units),
                  pct(t.coverage).c_str(), pct(t.good_coverage).c_str(), t.fallback ? " — FALLBACK: reject all" : "");
      for (size_t j = 0; j < monitor_names.size(); ++j) {
        std::printf("    reject if %s badness > %.9g\n", monitor_names[j].c_str(),
                    OnlineThreshold(rule->max_badness[static_cast<size_t>(b)][j]));
      }
      std::printf("    guarantee: %s\n", t.guarantee.c_str());
    }
    (void)global;
    return base::Status::Ok();
  }

 private:
  std::vector<std::string> data_, scores_, losses_;
  data::DatasetOverrides overrides_;
  std::string monitor_;
  std::string failure_ = "mpjpe_mm>150";
  double epsilon_ = std::nan("");
  double alpha_ = std::nan("");
  double delta_ = 0.1;
  std::string unit_ = "sequence";
  std::string bins_ = "none";
  std::string split_ = "validation";
  std::string grid_split_ = "train";
  int grid_points_ = eval::RuleOptions{}.grid_points;
  bool bonferroni_ = false;
  uint64_t seed_ = eval::ConformalOptions{}.seed;
  std::string out_;
};

}  // namespace
POSEWATCH_REGISTER_COMMAND(CalibrateCommand)
}  // namespace posewatch::cli
