// posewatch/learn/atom_train_options.h — what configures an ATOM training run: the ablation, the mesh and
// photometric augmentation, and the loop's schedule, selection and checkpointing (AtomTrainOptions).
//
//   learn::AtomTrainOptions options;                      // CPU defaults: ResNet-18 at 128 px, 8 epochs
//   learn::ApplyAblation(learn::Ablation::kNoAug, &options);
//   options.checkpoint_path = "out/atom.pt.ckpt";
//   POSEWATCH_RETURN_IF_ERROR(options.Validate());        // kInvalidArgument naming the field, range and value
//
// ToJson() is what the model file and the checkpoint record; the checkpoint's resume fingerprint is an allow-list
// of its fields (src/learn/atom/atom_train_loop.cc): a field added to ToJson must be classified there, or every
// training run fails with an internal error naming it.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "posewatch/base/progress.h"
#include "posewatch/base/status.h"
#include "posewatch/learn/atom_model.h"
#include "posewatch/learn/distributed.h"

namespace posewatch::learn {

/// The paper's ablations (§V-B), by the paper's names.
enum class Ablation { kNone, kNoAug, kNoJoint, kNoMask };
/// "none", "noAug", "noJoint", "noMask".
std::string_view ToString(Ablation ablation);
/// Parses the names above (case-insensitive). Errors: kInvalidArgument naming the value and the choices.
base::StatusOr<Ablation> AblationFromString(std::string_view name);

/// Mesh augmentation (paper §IV-3): with `probability` per training example and epoch, Gaussian noise is added
/// to the predicted pose and shape parameters, the body model re-run, the silhouette re-rendered, the joints
/// recomputed and all four true losses recomputed against the sample's ground truth.
struct MeshAugmentOptions {
  /// Probability that a training example is perturbed in an epoch. Range [0, 1]. Default 0.6 (the paper's
  /// reported model, §IV-3).
  double probability = 0.6;
  /// Standard deviation of the axis-angle noise added to each body joint's rotation (joints 1..23), radians.
  /// Range [0, 1]. Default 0.12: moves a wrist by ~5-10 cm, the size of a typical estimator error, so augmented
  /// losses cover the dataset's range instead of piling up beyond it.
  double pose_sigma_rad = 0.12;
  /// Standard deviation of the axis-angle noise on the global orientation (joint 0), radians. Range [0, 1].
  /// Default 0.08: a global tilt changes MPJPE little after pelvis centring but moves the silhouette.
  double global_sigma_rad = 0.08;
  /// Standard deviation of the noise added to each shape coefficient (betas, unit variance in SMPL). Range
  /// [0, 3]. Default 0.5.
  double betas_sigma = 0.5;
  /// When true each perturbed example also draws a strength u ~ U(0, 1) that scales all three sigmas, so the
  /// augmented losses spread from the original value to the full noise level rather than sitting at one
  /// distance. Default true (the paper does not say; fixed-sigma noise is `random_strength = false`).
  bool random_strength = true;
  /// Standard deviation of the log of the camera scale factor: s <- s * exp(n * sigma). Range [0, 1]. Default
  /// 0.05 (an extension of the paper, which perturbs pose and shape only): a misplaced or mis-sized silhouette
  /// changes the IoU label but not the 3D errors, which teaches the network to compare the silhouette with the
  /// image instead of judging the pose alone.
  double camera_scale_sigma = 0.05;
  /// Standard deviation of the noise on the camera translation (tx, ty), metres (model units before scaling;
  /// 0.05 m moves the silhouette by ~5 px in the 224 crop at s = 0.9). Range [0, 1]. Default 0.05.
  double camera_translation_sigma = 0.05;
  /// Probability that a perturbed example's body is also turned about its own vertical (+y) axis by 180° ± a
  /// uniform `turn_jitter_rad` — the front/back confusion that is the commonest large failure of a learned
  /// estimator (README "posewatch-hmr": `turned`), which the pose noise above never produces. The silhouette
  /// barely changes while MPJPE grows by hundreds of mm, so ATOM must read the facing direction from the image.
  /// Range [0, 1]. Default 0 (the paper's augmentation; `--aug-turn` sets it). At 0 no random number is drawn,
  /// so the other perturbations are exactly those of a run without this option.
  double turn_probability = 0.0;
  /// Half-width of the uniform jitter around 180° of a turn, radians. Range [0, pi/2]. Default 0.35 (±20°).
  double turn_jitter_rad = 0.35;
  base::Status Validate() const;
};

/// Photometric augmentation of the grey crop (an extension of the paper): the out-of-distribution domain has small,
/// blurred, low-contrast people, whose upsampled crops look unlike the studio's. With `probability` per training
/// example and epoch (its own stream, independent of mesh augmentation): the crop is downsampled by a factor
/// u ~ U(min_scale, 1) and upsampled back, then contrast and brightness are jittered and Gaussian noise added.
struct ImageAugmentOptions {
  /// Range [0, 1]. Default 0.5. 0 turns it off.
  double probability = 0.5;
  /// Smallest resolution factor. Range (0, 1]. Default 0.3 (a 60 px person's crop seen from a 200 px one).
  double min_scale = 0.3;
  /// Contrast factor drawn from [1 - contrast, 1 + contrast]. Range [0, 1). Default 0.35.
  double contrast = 0.35;
  /// Brightness offset drawn from [-brightness, brightness] x 255. Range [0, 1]. Default 0.1.
  double brightness = 0.1;
  /// Largest standard deviation of the added noise, grey levels. Range [0, 64]. Default 6.
  double noise_max = 6.0;
  base::Status Validate() const;
};

/// One training run on examples (what TrainOnExamples takes); training on a dataset wraps it with the split and
/// the cache (AtomDatasetTrainOptions, learn/atom_train_dataset.h).
struct AtomTrainOptions {
  /// The network to train. Defaults: the CPU default (ResNet-18 at 128 px). Ablations set use_mask/use_joints.
  AtomArchitecture architecture;
  /// Paper name of the run; kNoAug turns augmentation off, kNoJoint / kNoMask clear the architecture flags
  /// (ApplyAblation does both). Recorded in the model file.
  Ablation ablation = Ablation::kNone;
  MeshAugmentOptions augmentation;
  /// Photometric augmentation of the grey crop (ablation-independent: noAug keeps it, so that the ablation measures
  /// the paper's mesh augmentation alone).
  ImageAugmentOptions image_augmentation;
  /// Passes over the training split. Range [1, 10000]. Default 8: ~1000 samples x 8 epochs of ResNet-18 at 128 px
  /// is about 2 minutes on 2 cores.
  int epochs = 8;
  /// Examples per optimisation step and rank (a distributed step trains distributed.world_size · batch_size).
  /// Range [2, 4096] (BatchNorm needs 2). Default 32. A final partial batch of one example (or, distributed, of
  /// fewer examples than ranks) is dropped.
  int batch_size = 32;
  /// Adam's initial learning rate. Range (0, 1]. Default 1e-3 (Adam's usual value; the paper does not say).
  double learning_rate = 1e-3;
  /// Decoupled L2 weight decay added by Adam. Range [0, 1). Default 1e-4.
  double weight_decay = 1e-4;
  /// The cosine schedule decays the learning rate from learning_rate to learning_rate * final_lr_fraction over
  /// `epochs`. Range [0, 1]; 1 = constant. Default 0.05.
  double final_lr_fraction = 0.05;
  /// Stop when the validation score has not improved for this many epochs. 0 = never stop early. Range [0, 1000].
  /// Default 4. Epochs before the selection start (below) do not count.
  int early_stopping_patience = 4;
  /// Only epochs from ceil(selection_start_fraction * epochs) on (at least epoch 1) are candidates for the best
  /// checkpoint and count for early stopping. Range [0, 1]; 0 = every epoch. Default 0.5: the paper's validation
  /// split is small (10 % of the samples, a few dozen sequences), and in the first epochs, at a high learning
  /// rate, its correlation often peaks by chance on an under-trained network that then ranks the test split
  /// worse (measured on the demo's studio split: epoch 3 of 8 selected, test MPJPE r 0.34; README "ATOM").
  double selection_start_fraction = 0.5;
  /// Stop after the first epoch that ends beyond this many seconds of training (0 = no budget). A run cut by the
  /// budget depends on the machine's speed; one that is not cut is deterministic. Range [0, inf). Default 0.
  double max_train_seconds = 0.0;
  /// Targets whose validation Pearson correlations are averaged into the selection score. Empty = every target
  /// that has at least 3 finite validation values and non-zero variance. Default empty.
  std::vector<Target> selection_targets;
  /// The seed of initialisation, batch order and augmentation noise. Default 0.
  uint64_t seed = 0;
  /// Threads that prepare (augment) the next batch while the network trains on the current one. 0 = automatic:
  /// the cores LibTorch's threads leave free do it during the step; when they leave none (the default, LibTorch
  /// on every core), each batch is prepared just before its step with base::NumThreads() threads, since an
  /// overlapping preparation would slow the step by more than it saves. Range [0, 256]. Results do not depend on
  /// it.
  int prepare_threads = 0;
  /// Batch size for validation inference. Range [1, 4096]. Default 64.
  int eval_batch_size = 64;
  /// Arithmetic of training and validation (learn/precision.h): bf16 runs the encoder under bf16 autocast with
  /// float32 master weights, a float32 head and a float32 loss. Default kFp32 (library callers keep the float32
  /// trajectory); the CLI's --precision defaults to auto. The resolved precision is part of the resume
  /// fingerprint and stays with the trained model.
  Precision precision = Precision::kFp32;
  /// Where the checkpoint is written atomically after every epoch (and on cancellation). "" = no checkpoints.
  std::string checkpoint_path;
  /// Continue from checkpoint_path when it exists (its recorded options must match; kFailedPrecondition names
  /// the first differing field). A missing checkpoint starts from scratch.
  bool resume = false;
  /// Remove the checkpoint after a run that finished (not cancelled). Default true (checkpoints of a ResNet-18
  /// hold the weights three times over, ~130 MB).
  bool remove_checkpoint_when_done = true;
  /// Called after every step ("train epoch 3/8", done/total examples, "loss 0.41 val r 0.55 64 img/s") and after
  /// validation. Returning false, or base::CancellationRequested(), stops at the next step: the checkpoint is
  /// saved and the call returns kCancelled.
  base::ProgressCallback progress;
  /// Data-parallel training across processes (learn/distributed.h). Default: one process. The world size is part
  /// of the resume fingerprint (it sets the global batch); the rank and the address are not.
  DistributedOptions distributed;

  base::Status Validate() const;
  /// The options as a JSON object text (progress omitted) — stored in the model file and the checkpoint.
  std::string ToJson() const;
};

/// Applies an ablation to options: kNoAug clears augmentation, kNoJoint / kNoMask clear the architecture flags.
void ApplyAblation(Ablation ablation, AtomTrainOptions* options);

}  // namespace posewatch::learn
