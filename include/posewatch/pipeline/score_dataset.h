// posewatch/pipeline/score_dataset.h — run a MonitorSuite over every sample of a dataset (`posewatch score`).
//
// Samples are grouped by sequence (seq_id; a sample without one is its own sequence). Sequences run in
// parallel, the frames of one sequence in frame order on one StreamState, so TimeM sees time; the person id is
// the sequence id. The result is in dataset index order and does not depend on the thread count (except the
// measured times, which record_times = false leaves out). The table and its CSV: pipeline/score_table.h.
//
//   POSEWATCH_ASSIGN_OR_RETURN(pipeline::ScoreTable table, pipeline::ScoreDataset(dataset, suite, {}));
//   POSEWATCH_RETURN_IF_ERROR(table.WriteCsv("out/scores_studio.csv"));
//
// Sharded (one machine of several): options.shard = {K, N} scores only the whole sequences of shard K
// (pipeline/score_shard.h has the rule) and the table carries the shard's metadata line; the shards' files,
// joined by MergeScoreShards (pipeline/merge_scores.h), are byte for byte the unsharded table when
// record_times is false (with times, every row keeps the time measured on its own machine).
//
// Thread-safety: ScoreDataset uses base::ParallelFor internally; call it from one thread.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "posewatch/base/progress.h"
#include "posewatch/base/status.h"
#include "posewatch/data/dataset.h"
#include "posewatch/monitors/monitor.h"
#include "posewatch/monitors/suite.h"
#include "posewatch/pipeline/score_shard.h"
#include "posewatch/pipeline/score_table.h"

namespace posewatch::pipeline {

struct ScoreOptions {
  /// Worker threads across sequences; 0 = base::NumThreads(). Default 0. Range [0, 4096].
  int threads = 0;
  /// Called as frames finish (stage "score <dataset name>"); returning false stops with kCancelled.
  base::ProgressCallback progress;
  /// Check that every image exists before starting (fails fast naming the first missing file). Default true.
  bool check_images = true;
  /// Write each monitor's wall time (the `_ms` columns). Default true (the timing study of README "Results").
  /// false leaves them NaN (empty cells), so the table is the same bytes for any thread count, machine or shard
  /// split — what a byte-for-byte comparison of runs needs.
  bool record_times = true;
  /// Score only the sequences of this shard (pipeline/score_shard.h) and describe it in ScoreTable::shard.
  /// Default none: the whole dataset, no shard line. Validated with ScoreShard::Validate.
  std::optional<ScoreShard> shard;
  /// For a shard: the scoring settings as a JSON object's text, recorded in the shard line so that merge-scores
  /// refuses shards scored with different settings. Default "{}" (nothing to compare). The CLI records its flags.
  std::string shard_settings_json = "{}";
  base::Status Validate() const;
};

/// The online Frame of dataset sample `i`: its image (LoadImage), crop, prediction, person id = seq_id,
/// timestamp unknown, index = i, image_name = imgname. Errors: those of Dataset::prediction and LoadImage.
base::StatusOr<monitors::Frame> FrameFromSample(const data::Dataset& dataset, int64_t i);

/// Evaluates `suite` on every sample of `dataset` (of options.shard's sequences when set: then rows holds that
/// shard's samples only, in index order, and progress counts them). Errors: kFailedPrecondition (no predictions),
/// kNotFound (missing images, with check_images), kCancelled, and any data error of FrameFromSample.
/// With more than one worker thread it sets OpenCV's own pool to one thread (cv::setNumThreads(1)) while the
/// sequences run, so that each worker's OpenCV calls do not start threads of their own on top (oversubscription,
/// and TBB reports under TSan); the previous setting is restored before it returns. That setting is process-wide:
/// OpenCV work on other threads meanwhile also runs single-threaded.
base::StatusOr<ScoreTable> ScoreDataset(const data::Dataset& dataset, const monitors::MonitorSuite& suite,
                                        const ScoreOptions& options = {});

}  // namespace posewatch::pipeline
