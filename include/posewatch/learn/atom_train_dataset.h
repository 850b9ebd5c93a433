// posewatch/learn/atom_train_dataset.h — training ATOM on a dataset: the paper's 50/10/40 split by sequence,
// the cached and augmented examples of learn/atom_dataset_source.h and the loop of learn/atom_train_loop.h.
//
//   POSEWATCH_ASSIGN_OR_RETURN(data::Dataset ds, data::Dataset::Open("out/demo/studio"));
//   learn::AtomDatasetTrainOptions options;                   // CPU default: ResNet-18 at 128 px
//   options.train.checkpoint_path = "out/demo/atom.pt.ckpt";
//   options.train.progress = bar.Callback();
//   POSEWATCH_ASSIGN_OR_RETURN(learn::AtomDatasetTrainResult result, learn::TrainAtom(ds, options));
//   POSEWATCH_RETURN_IF_ERROR(result.model.Save("out/demo/atom.pt"));
//
// The dataset is split by sequence (data::SplitBySequence: first 50 % train, next 10 % validation, rest test);
// the split is stored in the model file and evaluation reuses it.
//
// Thread-safety: TrainAtom may run concurrently for different datasets.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/data/dataset.h"
#include "posewatch/learn/atom_model.h"
#include "posewatch/learn/atom_train_loop.h"
#include "posewatch/learn/atom_train_options.h"

namespace posewatch::learn {

/// What TrainAtom takes: the training run itself (AtomTrainOptions, what TrainOnExamples takes) and what
/// training on a dataset adds to it (the split, sample caps, cache threads, device).
struct AtomDatasetTrainOptions {
  /// The training loop, the architecture and the augmentation. Defaults: the CPU default.
  AtomTrainOptions train;
  /// The paper's split fractions (50 % / 10 %, §V-A).
  data::SplitOptions split;
  /// Use at most this many training samples, evenly spaced over the training split (0 = all). Range >= 0.
  int64_t max_train_samples = 0;
  /// Use at most this many validation samples, evenly spaced (0 = all). Range >= 0.
  int64_t max_validation_samples = 0;
  /// Threads that build the cache (image decoding, crops, rendering, labels). 0 = base::NumThreads().
  int cache_threads = 0;
  /// Where the network trains: "cpu", "cuda", "cuda:N" (learn::CheckDevice). Default "cpu".
  std::string device = "cpu";
  /// `--preset full`: ResNet-50 at 224 px as in the paper (§IV), for machines with a GPU or time to spare.
  static AtomDatasetTrainOptions PaperPreset();
  base::Status Validate() const;
};

/// What TrainAtom returns.
struct AtomDatasetTrainResult {
  AtomModel model;
  AtomTrainSummary summary;
  int64_t train_samples = 0;       ///< cached training samples (after skips and max_train_samples)
  int64_t validation_samples = 0;
  int64_t skipped_samples = 0;     ///< samples that could not be prepared
  double cache_seconds = 0.0;      ///< building the cache
  double augment_ms_per_example = 0.0;  ///< measured cost of one perturbed example (body + render + labels)
};

/// Splits, caches, trains; the returned model carries the split, the dataset's identity, the body model's name
/// and vertex count, and the options. Errors: those of DatasetExampleSource::Create and TrainOnExamples;
/// kFailedPrecondition when a split has too few usable samples (message names the split and the counts).
base::StatusOr<AtomDatasetTrainResult> TrainAtom(const data::Dataset& dataset,
                                                 const AtomDatasetTrainOptions& options);

/// The sample indices of one split label, in dataset order.
std::vector<int64_t> SplitIndices(const std::vector<data::Split>& split, data::Split which);

}  // namespace posewatch::learn
