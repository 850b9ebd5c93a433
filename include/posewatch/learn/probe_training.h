// posewatch/learn/probe_training.h — training the probe (learn/probe_model.h) on labelled estimator outputs.
//
// The labels cost one estimator pass per rendered image and the network is a small MLP, so the probe can use far
// more data than ATOM: the training part (first 50 % of the sequences, paper §V-A) and validation part (next 10 %)
// of the main split, plus every sequence of any number of extra splits labelled by the same estimator
// (`posewatch train --extra-data DIR ...`, generated with `synth --estimator` from seeds of their own). Of each
// extra split the last `extra_validation_fraction` of the sequences join the validation part, so that the epoch
// is selected on enough sequences to mean something; the test 40 % of the main split is never read.
//
//   learn::ProbeTrainOptions o;                          // white-box probe, 60 epochs
//   POSEWATCH_ASSIGN_OR_RETURN(auto r, learn::TrainProbe(studio, {&extra1, &extra2}, o));
//   POSEWATCH_RETURN_IF_ERROR(r.model.Save("out/demo/models/probe.pt"));
//
// Refused: extra splits of another body model (vertex count), another estimator (meta.json's name or
// fingerprint differ from the main split's), or other features (F or layout) — their outputs are not what the
// probe will watch. Same seed, data and threads -> the same model file.
//
// Thread-safety: TrainProbe may run concurrently with other work; it configures LibTorch's threads once.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "posewatch/base/progress.h"
#include "posewatch/base/status.h"
#include "posewatch/data/dataset.h"
#include "posewatch/learn/probe_model.h"

namespace posewatch::learn {

struct ProbeTrainOptions {
  /// inputs, hidden, dropout (num_betas and num_features are taken from the data).
  ProbeArchitecture architecture;
  /// Epochs, [1, 10000]. Default 60: an epoch of 10^4 outputs takes well under a second.
  int epochs = 60;
  /// Batch size, [2, 65536]. Default 256.
  int batch_size = 256;
  /// Peak learning rate of AdamW with a cosine decay, (0, 1]. Default 1e-3.
  double learning_rate = 1e-3;
  /// Decoupled weight decay, [0, 1]. Default 1e-2: the features are wide and the outputs few.
  double weight_decay = 1e-2;
  /// Weight of a pairwise ranking term on the MPJPE output beside the MSE (Yoo & Kweon's learning loss: for pairs
  /// in a batch, max(0, margin - sign(y_i - y_j) (p_i - p_j)) on standardised values), [0, 100]. Default 0.
  double ranking_weight = 0.0;
  /// Its margin in standardised units, [0, 10]. Default 0.1.
  double ranking_margin = 0.1;
  /// Fraction of the epochs before which no epoch is selected, [0, 1). Default 0.25.
  double selection_start_fraction = 0.25;
  /// Share of each extra split's sequences (its last ones) used for validation, [0, 1). Default 0.2.
  double extra_validation_fraction = 0.2;
  /// Fewer validation sequences than this is warned about (an epoch chosen on a few sequences is noise).
  /// Default 40.
  int min_validation_sequences = 40;
  /// The main split's train / validation fractions (paper: 0.5 / 0.1).
  data::SplitOptions split;
  uint64_t seed = 0;
  /// Called with stage "probe" and (epoch, epochs); false cancels (kCancelled).
  base::ProgressCallback progress;

  base::Status Validate() const;
  std::string ToJson() const;
};

struct ProbeEpoch {
  int epoch = 0;
  double train_loss = 0.0;
  /// Validation Pearson r per target (NaN when a target has no labels) and their mean (the selection score).
  TargetVector validation_r = NaNTargets();
  double validation_score = 0.0;
};

struct ProbeTrainSummary {
  std::vector<ProbeEpoch> epochs;
  int best_epoch = 0;
  int64_t train_samples = 0, validation_samples = 0, skipped_samples = 0;
  int64_t validation_sequences = 0;
  double label_seconds = 0.0, train_seconds = 0.0;
  std::string BriefReport() const;
  std::string FullReport() const;
  std::string ToJson() const;
};

struct ProbeTrainingResult {
  ProbeModel model;
  ProbeTrainSummary summary;
};

/// Trains a probe on `main` (train + validation parts) and all of `extra`. Every dataset needs predictions (and,
/// for a features probe, `pred_features`: kInvalidArgument naming the file and the array otherwise) and ground
/// truth for the losses. Errors: options' Validate(); kInvalidArgument for the refusals above (naming both
/// datasets and what differs) or no usable training sample; the datasets' and losses' errors; kCancelled.
base::StatusOr<ProbeTrainingResult> TrainProbe(const data::Dataset& main, const std::vector<const data::Dataset*>& extra,
                                               const ProbeTrainOptions& options);

}  // namespace posewatch::learn
