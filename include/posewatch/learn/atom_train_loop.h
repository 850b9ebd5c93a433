// posewatch/learn/atom_train_loop.h — the ATOM training loop (paper §IV): Adam, a cosine learning-rate schedule,
// masked MSE on standardised targets, early stopping and best-checkpoint selection on validation correlation,
// atomic per-epoch checkpoints, exact resume, clean cancellation.
//
// The loop reads examples through `AtomExampleSource`, so it trains on anything that yields (input, true loss)
// pairs: the dataset source with on-the-fly mesh augmentation (learn/atom_dataset_source.h) or a test's synthetic
// tensors.
//
//   learn::AtomTrainOptions options;                          // CPU defaults: ResNet-18 at 128 px
//   options.checkpoint_path = "out/atom.pt.ckpt";
//   POSEWATCH_ASSIGN_OR_RETURN(learn::AtomModel model, learn::AtomModel::Create(options.architecture, options.seed));
//   POSEWATCH_ASSIGN_OR_RETURN(learn::AtomTrainSummary summary,
//                              learn::TrainOnExamples(train_source, validation_source, options, &model));
//   std::cerr << summary.FullReport();
//
// Determinism: the same seed, sources, options and thread count give bit-identical weights. The batch order of
// epoch e is a permutation drawn from base::Rng(seed).Fork(e); whether example i is augmented in epoch e, and its
// noise, come from the stream ExampleRng(seed, e, i), so the worker threads that prepare examples never change the
// result. A run resumed from a checkpoint (taken at an epoch end or at a cancelled step) ends with the weights
// of the uninterrupted run.
//
// Thread-safety: TrainOnExamples is reentrant for distinct models; sources must allow concurrent Get calls.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/learn/atom_examples.h"
#include "posewatch/learn/atom_model.h"
#include "posewatch/learn/atom_train_options.h"
#include "posewatch/learn/stop_reason.h"

namespace posewatch::learn {

/// One row of the per-epoch table.
struct AtomEpochRecord {
  int epoch = 0;                   ///< 1-based
  double learning_rate = 0.0;
  double train_loss = 0.0;         ///< mean masked MSE over the epoch's steps (standardised units)
  double validation_loss = 0.0;    ///< masked MSE on the validation split (standardised units)
  TargetVector validation_pearson = NaNTargets();  ///< per target; NaN where not computable
  double validation_score = 0.0;   ///< mean of the selected Pearson correlations
  double augmented_fraction = 0.0; ///< share of the epoch's examples that were perturbed
  double images_per_s = 0.0;       ///< training throughput (examples per second of training steps)
  double seconds = 0.0;            ///< wall time of the epoch including validation
  bool best = false;               ///< the selected checkpoint so far
};

/// What a training run did (Ceres-style summary).
struct AtomTrainSummary {
  std::vector<AtomEpochRecord> epochs;
  int best_epoch = 0;                  ///< 1-based epoch whose weights the model holds (0 = none)
  double best_validation_score = 0.0;
  StopReason stop_reason = StopReason::kCompleted;
  int64_t train_examples = 0;
  int64_t validation_examples = 0;
  double total_seconds = 0.0;
  bool resumed = false;                ///< the run continued from a checkpoint

  /// One line: epochs, best epoch and score, stop reason, time.
  std::string BriefReport() const;
  /// The per-epoch table plus the brief report.
  std::string FullReport() const;
  /// JSON object text with every field and the table.
  std::string ToJson() const;
  static base::StatusOr<AtomTrainSummary> FromJson(const std::string& json_text);
};

/// Trains `model` (which fixes the architecture; options.architecture must equal it) on `train`, selecting the
/// best epoch on `validation`. Sets model->mutable_info().target_stats from the training split's unaugmented
/// targets and the training options/summary JSON. On return the model holds the best epoch's weights.
/// Errors: kInvalidArgument (options, architecture mismatch, empty split, an example of the wrong size),
/// kFailedPrecondition (a checkpoint of a different run), kDataLoss (corrupt checkpoint), kCancelled (stopped; the
/// checkpoint is saved and the model holds the best weights so far), errors of the sources.
base::StatusOr<AtomTrainSummary> TrainOnExamples(const AtomExampleSource& train, const AtomExampleSource& validation,
                                             const AtomTrainOptions& options, AtomModel* model);

/// Runs the model on every example of `source` (unaugmented); returns predictions in raw units, in order.
base::StatusOr<std::vector<TargetVector>> PredictExamples(const AtomModel& model, const AtomExampleSource& source,
                                                          int batch_size = 64);

}  // namespace posewatch::learn
