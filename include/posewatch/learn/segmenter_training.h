// posewatch/learn/segmenter_training.h — training the built-in person segmenter (learn/segmenter_model.h) on the
// ground-truth silhouettes of synthetic splits, and its held-out IoU.
//
//   learn::SegmenterTrainOptions options;                     // 96 px input, 8 epochs
//   POSEWATCH_ASSIGN_OR_RETURN(learn::SegmenterTrainResult r, learn::TrainSegmenter({&studio, &street}, options));
//   std::cerr << r.summary.FullReport();
//   POSEWATCH_RETURN_IF_ERROR(r.model.Save("out/demo/segmenter.pt"));
//
// Determinism: the same seed, datasets and options give the same weights (batch order and per-image flips and
// colour jitter come from streams of the seed). Thread-safety: reentrant for distinct models.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "posewatch/base/progress.h"
#include "posewatch/base/status.h"
#include "posewatch/data/dataset.h"
#include "posewatch/learn/segmenter_model.h"
#include "posewatch/learn/stop_reason.h"

namespace posewatch::learn {

struct SegmenterTrainOptions {
  SegmenterArchitecture architecture;
  /// Passes over the training images. Range [1, 1000]. Default 8 (held-out IoU still rises until about 8 epochs
  /// on 2 x 1 200 images; README "ATOM").
  int epochs = 8;
  /// Images per step. Range [2, 1024]. Default 16.
  int batch_size = 16;
  /// Adam's initial learning rate (cosine decay to final_lr_fraction of it). Range (0, 1]. Default 4e-3 (better
  /// held-out IoU than 2e-3 for the same epochs).
  double learning_rate = 4e-3;
  /// Range [0, 1]. Default 0.05.
  double final_lr_fraction = 0.05;
  /// Decoupled weight decay. Range [0, 1). Default 1e-4.
  double weight_decay = 1e-4;
  /// Share of each dataset's sequences (the last ones) held out to measure IoU. Range (0, 0.9]. Default 0.15.
  double heldout_fraction = 0.15;
  /// At most this many training images per dataset, evenly spaced (0 = all). Range >= 0.
  int64_t max_images_per_dataset = 0;
  /// Random horizontal flips of training crops. Default true.
  bool flip = true;
  /// Maximum relative brightness / contrast change of a training crop (uniform in [-j, j]). Range [0, 1].
  /// Default 0.25.
  double colour_jitter = 0.25;
  /// Seed of initialisation, order and jitter. Default 0.
  uint64_t seed = 0;
  /// Threads that decode and crop the images once. 0 = base::NumThreads().
  int cache_threads = 0;
  /// Arithmetic of the forward and backward passes (learn/precision.h): bf16 runs the U-Net under bf16 autocast
  /// with float32 weights and a float32 loss. Default kFp32 (library callers get the float32 trajectory); the
  /// CLI's --precision defaults to auto. The returned model keeps the resolved precision.
  Precision precision = Precision::kFp32;
  /// Called after every step and after each evaluation; false or Ctrl-C stops cleanly with kCancelled.
  base::ProgressCallback progress;
  base::Status Validate() const;
  std::string ToJson() const;
};

struct SegmenterEpochRecord {
  int epoch = 0;
  double learning_rate = 0.0;
  double train_loss = 0.0;                 ///< BCE + (1 - soft Dice), mean over steps
  std::map<std::string, double> heldout_iou;  ///< mean per-image IoU on each dataset's held-out images
  double images_per_s = 0.0;
  double seconds = 0.0;
};

struct SegmenterTrainSummary {
  std::vector<SegmenterEpochRecord> epochs;
  std::map<std::string, int64_t> train_images;    ///< per dataset name
  std::map<std::string, int64_t> heldout_images;  ///< per dataset name
  std::map<std::string, double> heldout_iou;      ///< final (last epoch) held-out IoU per dataset name
  double total_seconds = 0.0;
  std::string BriefReport() const;
  std::string FullReport() const;
  std::string ToJson() const;
};

struct SegmenterTrainResult {
  SegmenterModel model;
  SegmenterTrainSummary summary;
};

/// Trains a segmenter on the GT silhouettes of `datasets` (each with images and masks; the dataset's spec().name —
/// or its domain — names its rows in the summary). Each dataset's last heldout_fraction of sequences are held out.
/// Errors: kInvalidArgument (options, no datasets), kFailedPrecondition (a dataset without masks), errors reading
/// images / masks, kCancelled.
base::StatusOr<SegmenterTrainResult> TrainSegmenter(const std::vector<const data::Dataset*>& datasets,
                                                    const SegmenterTrainOptions& options);

/// Mean per-image IoU of the segmenter (threshold 0.5) against the GT silhouettes of `indices` of a dataset, in the
/// crop. Images with an empty GT and an empty prediction count as IoU 1.
base::StatusOr<double> SegmenterIoU(const SegmenterModel& model, const data::Dataset& dataset,
                                    const std::vector<int64_t>& indices);

}  // namespace posewatch::learn
