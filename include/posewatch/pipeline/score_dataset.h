// posewatch/pipeline/score_dataset.h — run a MonitorSuite over every sample of a dataset (`posewatch score`).
//
// Samples are grouped by sequence (seq_id; a sample without one is its own sequence). Sequences run in
// parallel, the frames of one sequence in frame order on one StreamState, so TimeM sees time; the person id is
// the sequence id. The result is in dataset index order and does not depend on the thread count (except the
// measured times). The table and its CSV: pipeline/score_table.h.
//
//   POSEWATCH_ASSIGN_OR_RETURN(pipeline::ScoreTable table, pipeline::ScoreDataset(dataset, suite, {}));
//   POSEWATCH_RETURN_IF_ERROR(table.WriteCsv("out/scores_studio.csv"));
//
// Thread-safety: ScoreDataset uses base::ParallelFor internally; call it from one thread.
#pragma once

#include <cstdint>

#include "posewatch/base/progress.h"
#include "posewatch/base/status.h"
#include "posewatch/data/dataset.h"
#include "posewatch/monitors/monitor.h"
#include "posewatch/monitors/suite.h"
#include "posewatch/pipeline/score_table.h"

namespace posewatch::pipeline {

struct ScoreOptions {
  /// Worker threads across sequences; 0 = base::NumThreads(). Default 0. Range [0, 4096].
  int threads = 0;
  /// Called as frames finish (stage "score <dataset name>"); returning false stops with kCancelled.
  base::ProgressCallback progress;
  /// Check that every image exists before starting (fails fast naming the first missing file). Default true.
  bool check_images = true;
  base::Status Validate() const;
};

/// The online Frame of dataset sample `i`: its image (LoadImage), crop, prediction, person id = seq_id,
/// timestamp unknown, index = i, image_name = imgname. Errors: those of Dataset::prediction and LoadImage.
base::StatusOr<monitors::Frame> FrameFromSample(const data::Dataset& dataset, int64_t i);

/// Evaluates `suite` on every sample of `dataset`. Errors: kFailedPrecondition (no predictions),
/// kNotFound (missing images, with check_images), kCancelled, and any data error of FrameFromSample.
/// With more than one worker thread it sets OpenCV's own pool to one thread (cv::setNumThreads(1)) while the
/// sequences run, so that each worker's OpenCV calls do not start threads of their own on top (oversubscription,
/// and TBB reports under TSan); the previous setting is restored before it returns. That setting is process-wide:
/// OpenCV work on other threads meanwhile also runs single-threaded.
base::StatusOr<ScoreTable> ScoreDataset(const data::Dataset& dataset, const monitors::MonitorSuite& suite,
                                        const ScoreOptions& options = {});

}  // namespace posewatch::pipeline
