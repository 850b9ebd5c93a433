// posewatch/learn/hmr_training.h — training posewatch-hmr (learn/hmr_estimator.h) on synthetic people.
//
//   learn::HmrTrainOptions o;                      // CPU defaults: ResNet-18 at 128 px (README "posewatch-hmr")
//   o.checkpoint_path = "est.pt.ckpt";
//   o.progress = bar.Callback();
//   POSEWATCH_ASSIGN_OR_RETURN(learn::HmrTrainResult r, learn::TrainHmr(o, {}));   // generates its data
//   POSEWATCH_RETURN_IF_ERROR(r.model->Save("est.pt"));
//   std::cout << r.summary.FullReport();
//
// Data. Without datasets, the trainer renders its own studio people (synth::SequenceScene) from the synthetic
// benchmark's *train* background pool with seeds of its own — never an evaluation pool, so that every evaluation
// split is unseen — `samples` training samples in sequences of `frames_per_sequence` frames, and
// `validation_samples` more from another seed for the held-out curve. With datasets (`--data`), their samples are
// used instead (they need S, part, pose and shape; the last `validation_fraction` of the sequences are held out).
// Each sample is kept in memory as the crop of a window `context` times the person's box (the room crop jitter
// and rotation need) at the matching resolution, with its labels: pose (crop-camera frame), betas, the
// pelvis-centred H36M-17 joints, their 2D positions in the crop and the true weak-perspective camera.
//
// Augmentation (per sample and epoch, from a seed of its own): the box is scaled, shifted and rotated in the
// image plane — the labels follow exactly (global orientation and 3D joints rotated about the optical axis, 2D
// joints and camera mapped by the same similarity) —, then colour, blur, down-sampling and noise are applied to
// the pixels.
//
// Losses (weights in HmrLossWeights) on the last regressor iteration: pelvis-centred H36M-17 joints (mean
// Euclidean distance, m — what MPJPE measures), their 2D reprojection with the predicted camera (mean absolute,
// crop half-widths), vertices (mean absolute, m), rotation matrices (MSE), betas (MSE), camera (MSE).
// The mesh comes from a differentiable copy of the body model (src/learn/nn/torch_body.h).
//
// Schedule: AdamW, linear warm-up then cosine decay over `epochs` (or the steps a time budget allows, when set);
// the held-out MPJPE is measured after every epoch (the learning curve) and the last epoch's weights are the
// model. Checkpoints (atomic, every epoch and on cancel) make `resume` continue to the same weights as an
// uninterrupted run; same seed, data and threads → same model.
//
// Thread-safety: TrainHmr may run concurrently with other work; it uses LibTorch's threads (torch_runtime.h).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "posewatch/base/progress.h"
#include "posewatch/base/status.h"
#include "posewatch/data/dataset.h"
#include "posewatch/learn/distributed.h"
#include "posewatch/learn/hmr_estimator.h"
#include "posewatch/learn/stop_reason.h"

namespace posewatch::learn {

/// Loss weights. Units: joints m, 2D crop half-widths ([-1,1] spans the crop), vertices m, rotations and
/// betas unitless, camera mixed (s, tx, ty).
struct HmrLossWeights {
  /// Pelvis-centred 3D joints (the MPJPE the evaluation reports). Default 5 (SPIN's 3D-keypoint weight).
  double joints3d = 5.0;
  /// 2D joints reprojected with the predicted camera. Default 5 (SPIN's 2D-keypoint weight).
  double joints2d = 5.0;
  /// Per-vertex L1 of the mesh. Default 1 (GraphCMR's shape loss weight).
  double vertices = 1.0;
  /// Rotation matrices of the 24 joints (MSE). Default 1 (SPIN's pose weight).
  double rotations = 1.0;
  /// Betas (MSE). Default 0.01 (SPIN's 0.001 is for noisy fits; our labels are exact).
  double betas = 0.01;
  /// Weak-perspective camera (MSE against the true camera). Default 1 (our labels have it; the mask IoU
  /// depends on it).
  double camera = 1.0;
  /// Each >= 0 and finite, and at least one > 0.
  base::Status Validate() const;
};

/// Augmentation of the training crops.
struct HmrAugmentOptions {
  /// Off: every sample is seen exactly as stored (crop = the box). Default on.
  bool enabled = true;
  /// Box side scaled by a factor in [1 - scale_jitter, 1 + scale_jitter], [0, 0.5). Default 0.15.
  double scale_jitter = 0.15;
  /// Box centre shifted by up to this fraction of the box side per axis, [0, 0.5). Default 0.08.
  double translation_jitter = 0.08;
  /// In-plane rotation: with probability `rotation_probability`, an angle uniform in +-rotation_deg.
  /// Defaults 0.4 and 25 deg (SPIN rotates 60 % of its crops by up to 30 deg).
  double rotation_probability = 0.4;
  double rotation_deg = 25.0;
  /// Per-channel colour gains in [1 - colour_jitter, 1 + colour_jitter], [0, 1). Default 0.3 (SPIN: 0.4).
  double colour_jitter = 0.3;
  /// Gaussian blur with probability `blur_probability`, sigma up to max_blur_px (at the input size).
  /// Defaults 0.3 and 1.2 px.
  double blur_probability = 0.3;
  double max_blur_px = 1.2;
  /// Down- and up-sampling with probability `downsample_probability` to a factor in [min_downsample, 1).
  /// Defaults 0.25 and 0.4 (small, distant people).
  double downsample_probability = 0.25;
  double min_downsample = 0.4;
  /// Gaussian pixel noise, sigma up to this many 8-bit levels. Default 4.
  double max_noise = 4.0;
  /// Every probability in [0, 1], the ranges above.
  base::Status Validate() const;
};

struct HmrTrainOptions {
  HmrArchitecture architecture;
  /// Generated training samples (without datasets), >= 32. Default 20 000: ~40 s of rendering on 2 cores, ~2 GB
  /// in memory. For the same minutes of training, more distinct renders seen fewer times reached a better held-out
  /// error than fewer renders seen more often (README learning curve).
  int64_t samples = 20000;
  /// Frames per generated sequence, [1, 100]. Default 4 (many short sequences: more people, poses, scenes).
  int frames_per_sequence = 4;
  /// Generated held-out samples for the learning curve, [0, 100000]. Default 500 (another seed).
  int64_t validation_samples = 500;
  /// With datasets: share of the sequences (the last ones) held out, [0, 0.5]. Default 0.05.
  double validation_fraction = 0.05;
  /// Context around the box kept per sample, [1, 2]: the jitter and rotation stay inside it. Default 1.35.
  double context = 1.35;
  /// Epochs over the training samples, [1, 1000]. Default 8 (about 27 min in bf16 on the 2-core development
  /// machine, ~45 min in fp32; README learning curve).
  int epochs = 8;
  /// Batch size per rank, [2, 1024] (a distributed step trains distributed.world_size · batch_size). Default 32.
  int batch_size = 32;
  /// Peak learning rate, (0, 1]. Default 1e-3 (AdamW; with the clipping below, on the default schedule).
  double learning_rate = 1e-3;
  /// Decoupled weight decay, [0, 1]. Default 1e-4.
  double weight_decay = 1e-4;
  /// Share of the steps spent warming up linearly, [0, 0.5]. Default 0.03.
  double warmup_fraction = 0.03;
  /// Learning rate at the end of the cosine, as a fraction of the peak, [0, 1]. Default 0.02.
  double final_lr_fraction = 0.02;
  /// Largest global L2 norm of the gradient, [0, 1e6] (0 = no clipping): a step whose gradient is longer is
  /// scaled down to this length before AdamW sees it. Default 10: about three times the typical norm, so ~1 % of
  /// the steps after the first epoch are clipped — the rare steps of norm 30–130 that made the unclipped bf16
  /// runs' loss rise mid-run. Whatever the setting, every epoch records the median and largest norm and the share
  /// of steps clipped (HmrEpochRecord).
  double gradient_clip_norm = 10.0;
  /// Wall-clock budget for the optimisation, s (0 = none). With a budget the schedule is stretched over the
  /// steps that fit into it at the speed of the first run's steps 6-20 (the first five warm up; at most
  /// `epochs`), so the cosine still ends at its floor.
  double time_budget_s = 0.0;
  /// Seed of data, initialisation, order and augmentation.
  uint64_t seed = 0;
  /// Seed of the generated held-out samples, as if `seed` were this: unset (the default), each run holds out
  /// renders of its own seed. Set, runs of different seeds print their learning curves on the same held-out
  /// renders — comparable, where seeds' own held-out sets differ in difficulty by ~20 mm of median MPJPE
  /// (README, the recipe comparison). Setting it to `seed` changes nothing. Not used with datasets.
  std::optional<uint64_t> validation_seed;
  /// Body model: "builtin" or an SMPL-layout .npz (needs a J_regressor_h36m).
  std::string body_model = "builtin";
  /// Render the generated samples over procedural rooms instead of the opencv-doc photographs (tests; machines
  /// without opencv-doc fall back to them anyway). Default false.
  bool procedural_backgrounds = false;
  HmrLossWeights loss;
  HmrAugmentOptions augment;
  /// Arithmetic of training (learn/precision.h): bf16 runs the encoder's forward and backward under bf16 autocast
  /// and the regressor's two hidden layers in bf16, with float32 master weights, a float32 decoder and float32
  /// losses. kAuto (train-estimator's default) is bf16 where the CPU has it, else fp32 with one info line
  /// (learn/precision.h): the default schedule was measured in bf16 (README "Mixed precision"). Default kFp32, as
  /// every Options of the library, so that a library caller gets float32 unless it asks. The resolved precision is
  /// part of the resume fingerprint (a bf16 checkpoint continues only in bf16) and stays with the returned model.
  Precision precision = Precision::kFp32;
  /// Checkpoint file ("" = none), written atomically after every epoch and when cancelled.
  std::string checkpoint_path;
  /// Continue from checkpoint_path when it exists (the options that shape the run must be equal).
  bool resume = false;
  /// Called with (done, total) units of work (data generation, then samples trained); false cancels.
  base::ProgressCallback progress;
  /// Data-parallel training across processes (learn/distributed.h). Default: one process. Every rank generates or
  /// reads the whole sample set; each trains its slice of every global batch. The 2D keypoint term is normalised
  /// by the global batch's visible-joint count and the other terms are means over equal per-rank batches, so the
  /// ranks' averaged gradient is the global batch's.
  DistributedOptions distributed;

  base::Status Validate() const;
  /// The options as a JSON object text (stored in the model file and the summary).
  std::string ToJson() const;
};

/// One row of the learning curve.
struct HmrEpochRecord {
  int epoch = 0;                   ///< 1-based
  double learning_rate = 0.0;      ///< at the epoch's last step
  double train_loss = 0.0;         ///< mean weighted loss over the epoch
  double train_mpjpe_mm = 0.0;     ///< mean training MPJPE (17 joints, augmented crops) over the epoch
  double val_mpjpe_median_mm = 0.0;  ///< held-out MPJPE (GraphCMR's 14 joints), median / mean; NaN without
  double val_mpjpe_mean_mm = 0.0;    ///< held-out samples
  double val_rec_median_mm = 0.0;
  double seconds = 0.0;            ///< cumulative optimisation time at the end of the epoch (data excluded)
  int64_t samples_seen = 0;        ///< cumulative
  double grad_norm_median = 0.0;   ///< global L2 norm of the steps' gradients before clipping, median / largest
  double grad_norm_max = 0.0;
  double clipped_fraction = 0.0;   ///< share of the epoch's steps whose gradient was clipped
};

struct HmrTrainSummary {
  std::vector<HmrEpochRecord> epochs;
  int64_t train_samples = 0;
  int64_t validation_samples = 0;
  double seconds_data = 0.0;       ///< rendering / loading the training set
  double seconds_train = 0.0;      ///< optimisation (all epochs, validation included)
  double images_per_second = 0.0;  ///< training throughput
  StopReason stop_reason = StopReason::kCompleted;  ///< kCompleted or kTimeBudget (a cancelled run returns kCancelled)
  std::string options_json;
  std::string ToJson() const;
  /// The learning-curve table, one line per epoch, and the totals.
  std::string FullReport() const;
};

struct HmrTrainResult {
  std::unique_ptr<HmrEstimator> model;
  HmrTrainSummary summary;
};

/// Trains posewatch-hmr. `datasets` empty = generate the data (see the file comment). Errors: Validate();
/// kInvalidArgument for datasets without S / part / pose / shape; kCancelled (progress returned false; the
/// checkpoint is saved first); kFailedPrecondition (a checkpoint of another run); kDataLoss (corrupt checkpoint);
/// kInternal (LibTorch).
base::StatusOr<HmrTrainResult> TrainHmr(const HmrTrainOptions& options,
                                        const std::vector<const data::Dataset*>& datasets);

}  // namespace posewatch::learn
