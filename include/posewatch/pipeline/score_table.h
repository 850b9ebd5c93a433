// posewatch/pipeline/score_table.h — the score table of `posewatch score`: one row of every monitor's outputs
// per dataset sample, its CSV writer and, beside it, the reader that `evaluate` / `calibrate` use.
//
//   POSEWATCH_RETURN_IF_ERROR(table.WriteCsv("out/scores_studio.csv"));            // pipeline::ScoreDataset's result
//   POSEWATCH_ASSIGN_OR_RETURN(pipeline::ScoreCsv csv, pipeline::ReadScoreCsv("out/scores_studio.csv", n));
//   for (const pipeline::ScoreCsvMonitor& m : csv.monitors) use(m.name, m.badness, m.valid);
//
// CSV layout (ScoreTable::ToCsvTable, written with io::WriteCsv): a header row, then one row per sample in
// index order:
//   index, then per monitor m (suite order): m_badness, m_valid, m_ms, m_pred_mask_iou, m_pred_mpjpe_mm,
//   m_pred_rec_mm, m_pred_shape_mm
// and, when the suite has reject rules, two last columns: decision (accept / reject) and decision_reason (the
// verdict's reason, with the calibrated guarantee when the rules have one).
// Numbers use io::FormatCsvDouble (9 significant digits); NaN — an invalid output's badness, a loss the monitor
// does not predict — is an empty cell; valid is 1 or 0; ms is the wall time of that monitor in milliseconds,
// excluding the shared preparation (empty when ScoreOptions::record_times is false: `score --no-times`). All four
// prediction columns are present for every monitor.
//
// A shard's table (`score --shard K/N`, `shard` set) is written with one metadata line before the header and only
// the shard's rows (pipeline/score_shard.h); `posewatch merge-scores` (pipeline/merge_scores.h) joins the shards.
//
// Thread-safety: plain values; the functions are reentrant.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/io/csv.h"
#include "posewatch/monitors/monitor.h"
#include "posewatch/monitors/suite.h"
#include "posewatch/pipeline/score_shard.h"

namespace posewatch::pipeline {

/// The per-monitor column suffixes, in CSV order: "_badness", "_valid", "_ms", then the four predicted losses.
inline constexpr const char* kScoreColumnSuffixes[] = {"_badness",       "_valid",       "_ms",
                                                       "_pred_mask_iou", "_pred_mpjpe_mm", "_pred_rec_mm",
                                                       "_pred_shape_mm"};
/// The predicted-loss suffixes, in eval::LossKind order (mask IoU, MPJPE, REC, shape).
inline constexpr const char* kPredictedLossSuffixes[] = {"_pred_mask_iou", "_pred_mpjpe_mm", "_pred_rec_mm",
                                                         "_pred_shape_mm"};

/// One sample's outputs.
struct ScoreRow {
  int64_t index = 0;
  std::vector<monitors::MonitorOutput> outputs;  ///< in ScoreTable::monitors order
  std::string frame_reason;            ///< the preparation's reason ("" when the frame was fully valid)
  monitors::Decision decision = monitors::Decision::kNoThreshold;  ///< the suite's verdict (kNoThreshold without reject rules)
  std::string decision_reason;
};

struct ScoreTable {
  std::vector<std::string> monitors;  ///< monitor names, suite order
  std::vector<ScoreRow> rows;         ///< dataset index order, one per sample (per sample of the shard)
  bool has_decisions = false;         ///< the suite had reject rules: CSV gets decision, decision_reason
  /// Set for one shard of a sharded run: the metadata line WriteCsv puts before the header. Its `rows` is
  /// rows.size() by construction.
  std::optional<ScoreShardInfo> shard;

  /// The CSV table described in the file comment (without the shard line).
  io::CsvTable ToCsvTable() const;
  /// The file's text: the shard line when `shard` is set, then io::SerializeCsv(ToCsvTable()).
  std::string ToCsvText() const;
  /// Writes ToCsvText() atomically. Errors: those of base::WriteFileAtomically.
  base::Status WriteCsv(const std::string& path) const;
  /// Per monitor, the number of invalid rows and the most frequent reason, e.g.
  /// "time: 12 of 400 invalid (most often: unknown person id (person_id < 0))". For logs.
  std::vector<std::string> InvalidSummary() const;
};

/// One monitor's columns as read back. Optional columns that are absent are empty vectors.
struct ScoreCsvMonitor {
  std::string name;
  std::vector<double> badness;  ///< NaN where the monitor could not judge
  std::vector<uint8_t> valid;   ///< 1 / 0; empty when the file has no <name>_valid column
  std::vector<double> time_ms;  ///< empty when absent
  /// Per predicted loss (kPredictedLossSuffixes order); empty when absent or all NaN (the monitor predicts none).
  std::array<std::vector<double>, 4> predicted;
};

/// A score CSV as read back: the monitors in column order.
struct ScoreCsv {
  int64_t rows = 0;
  std::vector<ScoreCsvMonitor> monitors;
};

/// Reads a score CSV written by ScoreTable::WriteCsv (or by hand in its layout; only `index` and one
/// `<monitor>_badness` column are required). `expected_rows` >= 0 checks the row count (the dataset's size).
/// Errors (kInvalidArgument naming the file): a row count other than expected_rows, an `index` column that is not
/// 0, 1, 2, ... (rows must be in dataset index order), no `<monitor>_badness` column, a shard file of
/// `score --shard` (it names `posewatch merge-scores`); those of io::ReadCsv and of the column accessors (a cell
/// that is not a number names its row and column).
base::StatusOr<ScoreCsv> ReadScoreCsv(const std::string& path, int64_t expected_rows = -1);

}  // namespace posewatch::pipeline
