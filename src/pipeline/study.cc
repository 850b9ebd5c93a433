#include "posewatch/pipeline/study.h"

#include "posewatch/pipeline/score_table.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>

#include "posewatch/base/file.h"
#include "posewatch/base/logging.h"
#include "posewatch/data/true_losses.h"
#include "posewatch/io/csv.h"
#include "posewatch/pipeline/calibration.h"
#include "posewatch/pipeline/losses_table.h"
#include "report_writer.h"

namespace posewatch::pipeline {
using base::Status;
using base::StatusOr;

std::vector<eval::ConformalOptions> DefaultGuarantees() {
  // Both methods at eval::ConformalOptions' own targets (epsilon, alpha, delta, unit).
  eval::ConformalOptions recall;
  recall.guarantee = eval::GuaranteeKind::kFailureRecall;
  eval::ConformalOptions risk;
  risk.guarantee = eval::GuaranteeKind::kSelectiveRisk;
  return {recall, risk};
}

Status StudyOptions::Validate() const {
  if (out_dir.empty()) return base::InvalidArgumentError("study: out_dir is empty");
  if (gallery_size < 0 || gallery_size > 64) {
    return base::InvalidArgumentError("study: gallery_size must be in [0, 64], found " + std::to_string(gallery_size));
  }
  POSEWATCH_RETURN_IF_ERROR(evaluate.Validate());
  POSEWATCH_RETURN_IF_ERROR(tables.Validate());
  POSEWATCH_RETURN_IF_ERROR(split.Validate());
  for (size_t i = 0; i < guarantees.size(); ++i) {
    eval::ConformalOptions g = guarantees[i];
    if (g.grid.empty()) g.grid = {0.0};  // built per bin
    POSEWATCH_RETURN_IF_ERROR(g.Validate().WithContext("study: guarantees[" + std::to_string(i) + "]"));
  }
  POSEWATCH_RETURN_IF_ERROR(BinSpec::Parse(guarantee_bins).status().WithContext("study: guarantee_bins"));
  POSEWATCH_RETURN_IF_ERROR(guarantee_evaluation.Validate().WithContext("study"));
  return Status::Ok();
}

namespace {

bool AllNaN(const std::vector<double>& v) {
  return std::none_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); });
}

// The eval::LossKind of each predicted-loss column (pipeline::kPredictedLossSuffixes order).
constexpr eval::LossKind kPredictedKinds[] = {eval::LossKind::kMaskIoU, eval::LossKind::kMpjpe, eval::LossKind::kRec,
                                              eval::LossKind::kShape};

// The monitors of one score CSV (read by ReadScoreCsv) added to `monitors`; a monitor in two files is an error.
Status ReadScores(const std::string& path, int64_t n, std::vector<eval::MonitorArrays>* monitors,
                  std::set<std::string>* seen) {
  POSEWATCH_ASSIGN_OR_RETURN(ScoreCsv csv, ReadScoreCsv(path, n));
  for (ScoreCsvMonitor& c : csv.monitors) {
    if (!seen->insert(c.name).second) {
      return base::InvalidArgumentError(path + ": monitor '" + c.name + "' appears in more than one score file");
    }
    eval::MonitorArrays m;
    m.name = c.name;
    m.badness = std::move(c.badness);
    m.valid = std::move(c.valid);
    m.time_ms = std::move(c.time_ms);
    for (size_t p = 0; p < c.predicted.size(); ++p) {
      if (!c.predicted[p].empty()) m.predicted[kPredictedKinds[p]] = std::move(c.predicted[p]);
    }
    monitors->push_back(std::move(m));
  }
  return Status::Ok();
}

template <typename T>
std::vector<T> Select(const std::vector<T>& v, const std::vector<int64_t>& idx) {
  std::vector<T> out;
  if (v.empty()) return out;
  out.reserve(idx.size());
  for (int64_t i : idx) out.push_back(v[static_cast<size_t>(i)]);
  return out;
}

eval::LossArrays SelectLosses(const eval::LossArrays& all, const std::vector<int64_t>& idx) {
  eval::LossArrays out;
  for (const auto& [k, v] : all.values) out.values[k] = Select(v, idx);
  return out;
}

std::vector<eval::MonitorArrays> SelectMonitors(const std::vector<eval::MonitorArrays>& all,
                                                const std::vector<int64_t>& idx) {
  std::vector<eval::MonitorArrays> out;
  for (const auto& m : all) {
    eval::MonitorArrays s;
    s.name = m.name;
    s.badness = Select(m.badness, idx);
    s.valid = Select(m.valid, idx);
    s.time_ms = Select(m.time_ms, idx);
    for (const auto& [k, v] : m.predicted) s.predicted[k] = Select(v, idx);
    out.push_back(std::move(s));
  }
  return out;
}

Status WritePerSampleCsv(const std::string& path, const StudyDataset& sd) {
  std::vector<std::string> cols = {"index", "split", "evaluated"};
  for (eval::LossKind k : eval::kAllLossKinds) {
    if (sd.losses.values.count(k)) cols.push_back("true_" + std::string(eval::ToString(k)));
  }
  for (const auto& m : sd.monitors) cols.push_back(m.name + "_badness");
  io::CsvTable table(cols, path);
  std::vector<char> evaluated(sd.split.size(), 0);
  for (int64_t i : sd.test_indices) evaluated[static_cast<size_t>(i)] = 1;
  for (size_t i = 0; i < sd.split.size(); ++i) {
    std::vector<std::string> row = {std::to_string(i), std::string(data::ToString(sd.split[i])),
                                    evaluated[i] ? "1" : "0"};
    for (eval::LossKind k : eval::kAllLossKinds) {
      auto it = sd.losses.values.find(k);
      if (it != sd.losses.values.end()) row.push_back(io::FormatCsvDouble(it->second[i]));
    }
    for (const auto& m : sd.monitors) row.push_back(io::FormatCsvDouble(m.badness[i]));
    POSEWATCH_RETURN_IF_ERROR(table.AddRow(std::move(row)));
  }
  return io::WriteCsv(path, table);
}

std::string SafeName(const std::string& name) {
  std::string s;
  for (char c : name) s += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_') ? c : '_';
  return s.empty() ? "dataset" : s;
}

// Every monitor (and the joint rule) × every method of options.guarantees on one dataset.
StatusOr<std::vector<eval::GuaranteeEvaluation>> EvaluateGuarantees(const StudyDataset& sd,
                                                                   const StudyOptions& options) {
  std::vector<eval::GuaranteeEvaluation> out;
  const auto thr = options.evaluate.failure_thresholds.find(options.guarantee_loss);
  if (thr == options.evaluate.failure_thresholds.end() || std::isnan(thr->second) ||
      sd.losses.values.count(options.guarantee_loss) == 0) {
    return out;  // no failure definition or no ground truth for that loss: nothing to guarantee
  }
  FailureSpec failure;
  failure.loss = options.guarantee_loss;
  failure.threshold = thr->second;
  POSEWATCH_ASSIGN_OR_RETURN(BinSpec bins, BinSpec::Parse(options.guarantee_bins));
  if (bins.feature == BinSpec::Feature::kDomain) bins.domains = {sd.domain.empty() ? sd.name : sd.domain};
  std::vector<std::vector<std::string>> rules;
  for (const auto& m : sd.monitors) rules.push_back({m.name});
  if (options.guarantee_joint && sd.monitors.size() > 1) {
    std::vector<std::string> all;
    for (const auto& m : sd.monitors) all.push_back(m.name);
    rules.push_back(all);
  }
  POSEWATCH_ASSIGN_OR_RETURN(eval::CalibrationPool oval, MakeOraclePool(sd, failure, bins, {data::Split::kValidation}));
  POSEWATCH_ASSIGN_OR_RETURN(eval::CalibrationPool otest, MakeOraclePool(sd, failure, bins, {data::Split::kTest}));
  eval::GuaranteeOptions go = options.guarantee_evaluation;
  go.bin_labels.clear();
  for (int b = 0; b < bins.num_bins(); ++b) go.bin_labels.push_back(bins.Label(b));
  for (const std::vector<std::string>& monitors : rules) {
    POSEWATCH_ASSIGN_OR_RETURN(eval::CalibrationPool val,
                               MakeCalibrationPool(sd, monitors, failure, bins, {data::Split::kValidation}));
    POSEWATCH_ASSIGN_OR_RETURN(eval::CalibrationPool test,
                               MakeCalibrationPool(sd, monitors, failure, bins, {data::Split::kTest}));
    POSEWATCH_ASSIGN_OR_RETURN(eval::CalibrationPool ref,
                               MakeCalibrationPool(sd, monitors, failure, bins, {data::Split::kTrain}));
    for (const eval::ConformalOptions& co : options.guarantees) {
      eval::RuleOptions ro;
      ro.mondrian.conformal = co;
      ro.num_bins = bins.num_bins();
      base::StatusOr<eval::GuaranteeEvaluation> g = eval::EvaluateGuarantee(val, test, ref, ro, go, &oval, &otest);
      if (!g.ok()) return g.status().WithContext("rule '" + monitors.front() + (monitors.size() > 1 ? "+..." : "") + "'");
      out.push_back(std::move(g).value());
    }
  }
  return out;
}

}  // namespace

StatusOr<StudyDataset> LoadStudyDataset(const StudyInput& input, const data::Dataset& dataset,
                                        const StudyOptions& options) {
  StudyDataset sd;
  sd.name = dataset.spec().name;
  sd.in_distribution = dataset.spec().in_distribution;
  const int64_t n = dataset.size();
  if (n == 0) return base::InvalidArgumentError(input.data + ": dataset has no samples");

  // True losses.
  std::vector<data::TrueLosses> per_sample;
  if (!input.losses.empty()) {
    POSEWATCH_ASSIGN_OR_RETURN(per_sample, ReadLossesCsv(input.losses, n));
  } else {
    data::DatasetLossOptions lo;
    lo.progress = options.progress;
    POSEWATCH_ASSIGN_OR_RETURN(data::DatasetLosses dl, data::ComputeDatasetLosses(dataset, lo));
    per_sample = std::move(dl.per_sample);
  }
  std::vector<double> iou(n), mpjpe(n), rec(n), shape(n);
  for (int64_t i = 0; i < n; ++i) {
    const auto& l = per_sample[static_cast<size_t>(i)];
    iou[i] = l.mask_iou;
    mpjpe[i] = l.mpjpe_mm;
    rec[i] = l.rec_mm;
    shape[i] = l.shape_mm;
  }
  if (!AllNaN(iou)) sd.losses.values[eval::LossKind::kMaskIoU] = std::move(iou);
  if (!AllNaN(mpjpe)) sd.losses.values[eval::LossKind::kMpjpe] = std::move(mpjpe);
  if (!AllNaN(rec)) sd.losses.values[eval::LossKind::kRec] = std::move(rec);
  if (!AllNaN(shape)) sd.losses.values[eval::LossKind::kShape] = std::move(shape);
  if (sd.losses.values.empty()) {
    return base::InvalidArgumentError(input.data + ": no sample has any ground-truth loss to evaluate against");
  }

  // Monitor outputs.
  if (input.scores.empty()) return base::InvalidArgumentError(input.data + ": no score file given");
  std::set<std::string> seen;
  for (const std::string& path : input.scores) POSEWATCH_RETURN_IF_ERROR(ReadScores(path, n, &sd.monitors, &seen));

  // What a calibration needs: sequences (the exchangeable units) and the run-time-observable box height.
  sd.domain = dataset.spec().domain;
  for (int64_t i = 0; i < n; ++i) {
    sd.sequence.push_back(dataset.sample(i).seq_id);
    sd.box_height_px.push_back(200.0 * dataset.sample(i).crop.scale);
  }

  // Which samples are evaluated.
  sd.split = data::SplitBySequence(dataset, options.split);
  for (int64_t i = 0; i < n; ++i) {
    const data::Split s = sd.split[static_cast<size_t>(i)];
    if (!sd.in_distribution || s == data::Split::kTest) sd.test_indices.push_back(i);
    if (sd.in_distribution && s == data::Split::kValidation) sd.validation_indices.push_back(i);
  }
  if (sd.test_indices.empty()) return base::InvalidArgumentError(input.data + ": the test split is empty");
  return sd;
}

StatusOr<StudyResult> RunStudy(const std::vector<StudyInput>& inputs, const StudyOptions& options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  if (inputs.empty()) return base::InvalidArgumentError("study: no dataset given");
  POSEWATCH_RETURN_IF_ERROR(base::CreateDirectories(options.out_dir));

  std::vector<data::Dataset> datasets;
  std::vector<StudyDataset> studies;
  std::set<std::string> names;
  for (const StudyInput& in : inputs) {
    POSEWATCH_ASSIGN_OR_RETURN(data::Dataset ds, data::Dataset::Open(in.data, in.overrides));
    POSEWATCH_ASSIGN_OR_RETURN(StudyDataset sd, LoadStudyDataset(in, ds, options));
    if (!names.insert(sd.name).second) {
      return base::InvalidArgumentError("study: two datasets are named '" + sd.name +
                                        "'; give them distinct folder names or \"name\" keys");
    }
    datasets.push_back(std::move(ds));
    studies.push_back(std::move(sd));
  }

  // Thresholds are calibrated on in-distribution validation data; an out-of-distribution set is judged with
  // the thresholds of the first in-distribution set (one does not get to calibrate on the deployment domain).
  const StudyDataset* calibration = nullptr;
  for (const auto& sd : studies) {
    if (sd.in_distribution && !sd.validation_indices.empty()) {
      calibration = &sd;
      break;
    }
  }
  StudyResult result;
  result.results.options = options.evaluate;
  for (const StudyDataset& sd : studies) {
    const eval::LossArrays test_losses = SelectLosses(sd.losses, sd.test_indices);
    const auto test_monitors = SelectMonitors(sd.monitors, sd.test_indices);
    eval::LossArrays val_losses;
    std::vector<eval::MonitorArrays> val_monitors;
    const StudyDataset* cal = sd.in_distribution ? &sd : calibration;
    if (cal != nullptr && !cal->validation_indices.empty()) {
      val_losses = SelectLosses(cal->losses, cal->validation_indices);
      val_monitors = SelectMonitors(cal->monitors, cal->validation_indices);
    }
    POSEWATCH_ASSIGN_OR_RETURN(
        eval::DatasetEvaluation de,
        eval::EvaluateDataset(sd.name, test_losses, test_monitors, options.evaluate,
                              val_monitors.empty() ? nullptr : &val_losses,
                              val_monitors.empty() ? nullptr : &val_monitors));
    // Guarantees are calibrated within each dataset on its own validation sequences (a guarantee holds for
    // the population it was calibrated on; an out-of-distribution set gets its own calibration here).
    const bool has_validation = std::count(sd.split.begin(), sd.split.end(), data::Split::kValidation) > 0;
    if (has_validation && !options.guarantees.empty()) {
      base::StatusOr<std::vector<eval::GuaranteeEvaluation>> g = EvaluateGuarantees(sd, options);
      if (!g.ok()) return g.status().WithContext("dataset '" + sd.name + "': guarantees");
      de.guarantees = std::move(g).value();
    }
    result.results.datasets.push_back(std::move(de));
    POSEWATCH_RETURN_IF_ERROR(
        WritePerSampleCsv(options.out_dir + "/per_sample_" + SafeName(sd.name) + ".csv", sd));
  }

  result.results_json_path = options.out_dir + "/results.json";
  POSEWATCH_RETURN_IF_ERROR(result.results.WriteJson(result.results_json_path));
  result.tables = options.tables;
  result.tables_markdown = result.results.TablesMarkdown(options.tables);
  result.tables_path = options.out_dir + "/tables.md";
  POSEWATCH_RETURN_IF_ERROR(base::WriteFileAtomically(result.tables_path, result.tables_markdown));
  if (options.write_report) {
    std::vector<const data::Dataset*> ds_ptrs;
    for (const auto& d : datasets) ds_ptrs.push_back(&d);
    POSEWATCH_ASSIGN_OR_RETURN(result.report_path, internal::WriteReport(result.results, studies, ds_ptrs, options));
  }
  return result;
}

}  // namespace posewatch::pipeline
