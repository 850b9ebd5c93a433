// posewatch/monitors/score.h — run a MonitorSuite over every sample of a dataset (`posewatch score`).
//
// Samples are grouped by sequence (seq_id; a sample without one is its own sequence). Sequences run in
// parallel, the frames of one sequence in frame order on one StreamState, so TimeM sees time; the person id is
// the sequence id. The result is in dataset index order and does not depend on the thread count (except the
// measured times).
//
//   POSEWATCH_ASSIGN_OR_RETURN(monitors::ScoreTable table, monitors::ScoreDataset(dataset, suite, {}));
//   POSEWATCH_RETURN_IF_ERROR(table.WriteCsv("out/scores_studio.csv"));
//
// CSV layout (ScoreTable::ToCsvTable, written with io::WriteCsv): a header row, then one row per sample in
// index order:
//   index, then per monitor m (suite order): m_badness, m_valid, m_ms, m_pred_mask_iou, m_pred_mpjpe_mm,
//   m_pred_rec_mm, m_pred_shape_mm
// and, when the suite has reject rules, two last columns: decision (accept / reject) and decision_reason (the
// verdict's reason, with the calibrated guarantee when the rules have one).
// Numbers use io::FormatCsvDouble (9 significant digits); NaN — an invalid output's badness, a loss the monitor
// does not predict — is an empty cell; valid is 1 or 0; ms is the wall time of that monitor in milliseconds,
// excluding the shared preparation. All four prediction columns are present for every monitor.
//
// Thread-safety: ScoreDataset uses base::ParallelFor internally; call it from one thread.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "posewatch/base/progress.h"
#include "posewatch/base/status.h"
#include "posewatch/data/dataset.h"
#include "posewatch/io/csv.h"
#include "posewatch/monitors/monitor.h"
#include "posewatch/monitors/suite.h"

namespace posewatch::monitors {

struct ScoreOptions {
  /// Worker threads across sequences; 0 = base::NumThreads(). Default 0. Range [0, 4096].
  int threads = 0;
  /// Called as frames finish (stage "score <dataset name>"); returning false stops with kCancelled.
  base::ProgressCallback progress;
  /// Check that every image exists before starting (fails fast naming the first missing file). Default true.
  bool check_images = true;
  base::Status Validate() const;
};

/// One sample's outputs.
struct ScoreRow {
  int64_t index = 0;
  std::vector<MonitorOutput> outputs;  ///< in ScoreTable::monitors order
  std::string frame_reason;            ///< the preparation's reason ("" when the frame was fully valid)
  Decision decision = Decision::kNoThreshold;  ///< the suite's verdict (kNoThreshold without reject rules)
  std::string decision_reason;
};

struct ScoreTable {
  std::vector<std::string> monitors;  ///< monitor names, suite order
  std::vector<ScoreRow> rows;         ///< dataset index order, one per sample
  bool has_decisions = false;         ///< the suite had reject rules: CSV gets decision, decision_reason

  /// The CSV table described in the file comment.
  io::CsvTable ToCsvTable() const;
  /// Writes ToCsvTable() atomically. Errors: those of io::WriteCsv.
  base::Status WriteCsv(const std::string& path) const;
  /// Per monitor, the number of invalid rows and the most frequent reason, e.g.
  /// "time: 12 of 400 invalid (most often: unknown person id (person_id < 0))". For logs.
  std::vector<std::string> InvalidSummary() const;
};

/// The online Frame of dataset sample `i`: its image (LoadImage), crop, prediction, person id = seq_id,
/// timestamp unknown, index = i, image_name = imgname. Errors: those of Dataset::prediction and LoadImage.
base::StatusOr<Frame> FrameFromSample(const data::Dataset& dataset, int64_t i);

/// Evaluates `suite` on every sample of `dataset`. Errors: kFailedPrecondition (no predictions),
/// kNotFound (missing images, with check_images), kCancelled, and any data error of FrameFromSample.
/// With more than one worker thread it sets OpenCV's own pool to one thread (cv::setNumThreads(1)) while the
/// sequences run, so that each worker's OpenCV calls do not start threads of their own on top (oversubscription,
/// and TBB reports under TSan); the previous setting is restored before it returns. That setting is process-wide:
/// OpenCV work on other threads meanwhile also runs single-threaded.
base::StatusOr<ScoreTable> ScoreDataset(const data::Dataset& dataset, const MonitorSuite& suite,
                                        const ScoreOptions& options = {});

}  // namespace posewatch::monitors
