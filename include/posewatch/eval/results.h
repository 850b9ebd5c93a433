// posewatch/eval/results.h — the evaluation of several datasets × monitors, as JSON and as paper-style tables.
//
//   eval::EvaluationResults results;
//   results.options = options;
//   POSEWATCH_ASSIGN_OR_RETURN(auto studio, eval::EvaluateDataset("studio", truth, monitors, options));
//   results.datasets.push_back(std::move(studio));
//   POSEWATCH_RETURN_IF_ERROR(results.WriteJson("out/demo/results.json"));
//   eval::TableOptions layout;  layout.ablation_monitors = {"atom", "atom_noaug", "atom_nomask", "atom_nojoint"};
//   layout.main_monitors = {"feature", "canny", "time", "seg", "atom"};
//   POSEWATCH_RETURN_IF_ERROR(base::WriteFileAtomically("out/demo/tables.md", results.TablesMarkdown(layout)));
//
// JSON layout ("schema": "posewatch.eval.results/1"): {"schema", "options": {...}, "datasets": [{"name",
// "num_samples", "oracle": M, "monitors": [M, ...], "guarantees": [G, ...]}]}, G = every GuaranteeEvaluation
// field (bins: [stats, ...]; stats = every GuaranteeStats field, test / oracle_test = every GuaranteeOutcome field) with M = {"name", "num_samples", "num_valid",
// "mean_time_ms", "losses": {"<loss>": {...every LossEvaluation field...}}}; NaN is written as null and read
// back as NaN; ±inf (thresholds, an improvement from a zero minimum) are written as the strings "inf" / "-inf".
//
// Thread-safety: a value type.
#pragma once

#include <nlohmann/json_fwd.hpp>

#include <map>
#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/eval/evaluate.h"
#include "posewatch/eval/table.h"

namespace posewatch::eval {

inline constexpr const char* kResultsSchema = "posewatch.eval.results/1";

/// Which rows go into which table.
struct TableOptions {
  /// Rows of Tables I and III and of the extended tables, in order. Empty = every monitor, in order of first
  /// appearance over the datasets. Names not present in a dataset give "n/a" cells.
  std::vector<std::string> main_monitors;
  /// Rows of Table II (the ablations, the full model first). Empty = no Table II.
  std::vector<std::string> ablation_monitors;
  /// Display names for monitor names ("atom" -> "ATOM"); names without an entry are shown as they are.
  std::map<std::string, std::string> display_names;
  /// Column order of the losses within a dataset group. Default as the paper's H36M/LSP/UP-3D columns.
  std::vector<LossKind> loss_order = {LossKind::kMpjpe, LossKind::kRec, LossKind::kMaskIoU, LossKind::kShape};
  /// Digits for correlations / AUROC-type numbers. Default 2 (the paper's precision).
  int decimals = 2;
  /// Digits for Table III percentages. Default 1 (the paper's precision).
  int percent_decimals = 1;
  /// Add the tables beyond the paper (rank correlations with CIs, failure detection, selective prediction,
  /// calibrated thresholds). Default true.
  bool extended = true;

  base::Status Validate() const;
};

struct EvaluationResults {
  EvaluateOptions options;  ///< what the numbers were computed with (progress is not serialised)
  std::vector<DatasetEvaluation> datasets;

  /// The dataset named `name`, or nullptr.
  const DatasetEvaluation* Find(const std::string& name) const;

  /// The whole result as JSON (see file comment).
  nlohmann::json ToJson() const;
  /// Inverse of ToJson. Errors: kInvalidArgument (wrong schema, missing or mistyped key — the message names
  /// the JSON path, the expected and the found type).
  static base::StatusOr<EvaluationResults> FromJson(const nlohmann::json& json);
  /// Writes ToJson() pretty-printed, atomically. Errors as base::WriteFileAtomically.
  base::Status WriteJson(const std::string& path) const;
  /// Reads a file written by WriteJson. Errors: as base::ReadFileToString; kDataLoss for invalid JSON
  /// (naming the file); FromJson's errors with the file name as context.
  static base::StatusOr<EvaluationResults> ReadJson(const std::string& path);

  /// Table I (Pearson), Table II (ablations, when configured), Table III (rejection + time), then, when
  /// options.extended, per dataset: rank correlations with CIs, failure detection, selective prediction, and
  /// (when present) calibrated thresholds and calibrated rejection with a guarantee. Columns are grouped by dataset; a dataset contributes the losses
  /// it has. Best value per column is marked; the oracle row (Table III and selective prediction) never is.
  /// `options` must be valid (TableOptions::Validate); throws std::invalid_argument otherwise.
  std::vector<Table> Tables(const TableOptions& options = {}) const;
  /// Tables() rendered as Markdown, separated by blank lines.
  std::string TablesMarkdown(const TableOptions& options = {}) const;
};

}  // namespace posewatch::eval
