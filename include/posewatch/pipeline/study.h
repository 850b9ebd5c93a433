// posewatch/pipeline/study.h — the paper's evaluation study over several datasets (`posewatch evaluate`).
//
// For each dataset (a column group of the paper's tables: LSP, UP-3D, H36M, PedX; here studio, street, ...):
// open it, take the true losses (computed, or read from a `posewatch losses` CSV), read one or more
// `posewatch score` CSVs (every `<m>_badness` column is a monitor m), keep the test samples (the last 40 % by
// sequence for in-distribution data, every sample of an out-of-distribution set), evaluate every monitor and
// the oracle, and write results.json, tables.md, per-sample CSVs and the HTML report into the output folder.
//
//   pipeline::StudyOptions o;
//   o.out_dir = "out/demo/report";
//   std::vector<pipeline::StudyInput> in = {{"out/demo/studio", {"out/demo/scores_studio.csv"}, ""}};
//   POSEWATCH_ASSIGN_OR_RETURN(pipeline::StudyResult r, pipeline::RunStudy(in, o));
//   std::cout << r.tables_markdown;
//
// Thread-safety: RunStudy uses base::ParallelFor internally; call it from one thread.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "posewatch/base/progress.h"
#include "posewatch/base/status.h"
#include "posewatch/data/dataset.h"
#include "posewatch/eval/evaluate.h"
#include "posewatch/eval/results.h"

namespace posewatch::pipeline {

struct StudyInput {
  /// Dataset directory or posewatch.json.
  std::string data;
  /// One or more score CSVs of this dataset (columns merge; a monitor name may appear in only one file).
  std::vector<std::string> scores;
  /// Optional `posewatch losses` CSV; "" = compute the true losses now.
  std::string losses;
  /// Flag overrides of the dataset description (--body-model, --regressor, --predictions, ...).
  data::DatasetOverrides overrides;
};

/// Per-sample arrays of one dataset, as the study uses them.
struct StudyDataset {
  std::string name;
  bool in_distribution = true;
  std::vector<data::Split> split;                   ///< [N]
  std::vector<int64_t> test_indices;                ///< the samples evaluated
  std::vector<int64_t> validation_indices;          ///< for threshold calibration ("" for OOD sets)
  std::vector<int64_t> sequence;                    ///< [N] seq_id (-1: not a time series)
  std::vector<double> box_height_px;                ///< [N] 200 · crop scale, original-image pixels
  std::string domain;                               ///< the dataset's domain ("" for real data)
  eval::LossArrays losses;                          ///< [N] all samples
  std::vector<eval::MonitorArrays> monitors;        ///< [N] all samples
};

/// Failure recall and selective risk at eval::ConformalOptions' defaults (epsilon 0.1; alpha 0.05, delta 0.1; unit
/// sequence).
std::vector<eval::ConformalOptions> DefaultGuarantees();

struct StudyOptions {
  /// Output folder (created if missing). Required.
  std::string out_dir;
  eval::EvaluateOptions evaluate;
  eval::TableOptions tables;
  data::SplitOptions split;
  /// Write index.html with its figures (false: only results.json, tables.md and CSVs). Default true.
  bool write_report = true;
  /// Thumbnails per row of the Fig. 3-style gallery (worst outputs before / after rejection). Default 8.
  int gallery_size = 8;
  /// Monitor whose rejection the gallery shows. Default "atom" (falls back to the first monitor present).
  std::string gallery_monitor = "atom";
  /// What was run, for the report header: (label, value) pairs in order (data, seeds, versions, timings, ...).
  std::vector<std::pair<std::string, std::string>> run_info;
  std::string title = "posewatch evaluation";
  /// Calibrated rejection with a guarantee (eval/conformal.h), evaluated per monitor of each dataset on its own split
  /// by sequence (out-of-distribution sets included: a guarantee holds for the population it is calibrated on):
  /// calibrate on validation, test on test, and over random partitions by sequence of validation + test
  /// (eval::EvaluateGuarantee; the train split is the unlabelled reference). One entry per method. Default:
  /// failure recall with epsilon 0.1 and selective risk with alpha 0.05, delta 0.1 (typical targets of a safety case), unit
  /// sequence (frames of a video are not exchangeable). Empty = none. The grid of each is filled per bin.
  std::vector<eval::ConformalOptions> guarantees = DefaultGuarantees();
  /// The loss whose failure (EvaluateOptions::failure_thresholds) the guarantees are about. Default MPJPE.
  eval::LossKind guarantee_loss = eval::LossKind::kMpjpe;
  /// Mondrian bins of the guarantees: "none", "height", "height:E0,E1,...". Default "none".
  std::string guarantee_bins = "none";
  /// Also calibrate one joint rule over all monitors of a dataset ("reject if any says so"). Default true.
  bool guarantee_joint = true;
  eval::GuaranteeOptions guarantee_evaluation;

  base::ProgressCallback progress;
  base::Status Validate() const;
};

struct StudyResult {
  eval::EvaluationResults results;
  /// The table layout of `tables_markdown` (StudyOptions::tables).
  eval::TableOptions tables;
  std::string tables_markdown;
  std::string results_json_path;
  std::string tables_path;
  std::string report_path;  ///< "" when write_report is false
};

/// Loads one dataset's true losses and monitor outputs. Errors name the file and column: a score CSV whose row
/// count or index column disagrees with the dataset (kInvalidArgument), a monitor present in two score files,
/// missing files (kNotFound).
base::StatusOr<StudyDataset> LoadStudyDataset(const StudyInput& input, const data::Dataset& dataset,
                                              const StudyOptions& options);

/// The whole study. Errors: any of LoadStudyDataset's, eval's, or an output write error.
base::StatusOr<StudyResult> RunStudy(const std::vector<StudyInput>& inputs, const StudyOptions& options);

}  // namespace posewatch::pipeline
