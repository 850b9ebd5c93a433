// posewatch/learn/atom_training.h — training ATOM on a dataset split: the paper's 50/10/40 split by sequence, the
// per-sample cache, mesh augmentation (§IV-3) and the training loop of atom_trainer.h.
//
//   POSEWATCH_ASSIGN_OR_RETURN(data::Dataset ds, data::Dataset::Open("out/demo/studio"));
//   learn::AtomTrainingOptions options;                       // CPU default: ResNet-18 at 128 px
//   options.train.checkpoint_path = "out/demo/atom.pt.ckpt";
//   options.train.progress = bar.Callback();
//   POSEWATCH_ASSIGN_OR_RETURN(learn::AtomTrainingResult result, learn::TrainAtom(ds, options));
//   POSEWATCH_RETURN_IF_ERROR(result.model.Save("out/demo/atom.pt"));
//
// What happens:
//  1. The dataset is split by sequence (data::SplitBySequence: first 50 % train, next 10 % validation, rest test);
//     the split is stored in the model file and evaluation reuses it.
//  2. Every train and validation sample is prepared once, exactly as the online loop prepares a frame
//     (monitors::FramePreparer: GraphCMR's crop, the predicted silhouette, the H36M-17 joints), packed at the
//     network's input size and cached in memory together with what augmentation needs: the ground-truth mask in
//     the crop, the ground-truth vertices, and the estimator's non-parametric residual (pred_vertices minus the
//     body model at pred_rotmat / pred_betas). About 200 KB per training sample with the built-in body model.
//  3. Labels. All four training targets come from one function (LabelMesh) for both original and perturbed
//     meshes, so a zero-noise perturbation reproduces the original labels: MPJPE, REC and shape error exactly as
//     data::LossComputer computes them; mask IoU in the 224 crop against the ground-truth mask cut into the crop
//     with nearest neighbour, counting ground-truth pixels outside the crop window in the union and ignoring
//     crop pixels outside the image — the crop-space equivalent of GraphCMR's full-image IoU (they agree up to
//     the uncrop resampling, ~0.01 IoU).
//  4. Augmentation (with probability options.train.augmentation.probability per sample and epoch, noise from the
//     trainer's per-(epoch, sample) stream): local joint rotations R_k <- R_k Exp(n_k), n_k ~ N(0, sigma^2 I),
//     betas += N(0, sigma_b^2); the body model is re-run and the residual added back; the camera's scale and
//     translation are jittered (our extension, AugmentOptions::camera_*); the silhouette is re-rendered
//     (render::RenderSilhouetteWeak), the joints regressed, and the four labels recomputed. Samples without
//     pred_rotmat are never perturbed.
//
// Thread-safety: TrainAtom may run concurrently for different datasets; DatasetExampleSource::Get is thread-safe.
#pragma once

#include <opencv2/core.hpp>

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/data/dataset.h"
#include "posewatch/data/true_losses.h"
#include "posewatch/learn/atom_model.h"
#include "posewatch/learn/atom_trainer.h"
#include "posewatch/monitors/frame_prep.h"

namespace posewatch::learn {

struct AtomTrainingOptions {
  /// The training loop, the architecture and the augmentation. Defaults: the CPU default.
  TrainOptions train;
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
  static AtomTrainingOptions PaperPreset();
  base::Status Validate() const;
};

/// The labels and inputs of one mesh of one sample.
struct MeshLabels {
  TargetVector targets = NaNTargets();
  cv::Mat silhouette;             ///< [crop,crop] CV_8UC1, 255 = covered
  geometry::Points3f joints_h36m; ///< [17,3] m, pelvis-centred
};

/// Everything about one sample that stays fixed across augmentations (built once per training run).
struct CachedSample {
  int64_t index = -1;                 ///< row in the dataset
  PackedInput input;                  ///< the unperturbed network input
  TargetVector targets = NaNTargets();///< the unperturbed labels (LabelMesh)
  /// [crop,crop] CV_8UC1: 255 = person, 0 = background, 1 = outside the original image; empty = no mask GT.
  cv::Mat gt_mask_crop;
  /// GT mask pixels outside the crop window, in crop-pixel units ((crop/w)(crop/h) per original pixel).
  double gt_outside_crop_px = 0.0;
  geometry::Points3f gt_vertices;     ///< [V,3] body model at the GT pose and shape; empty without SMPL GT
  geometry::Points3f residual;        ///< [V,3] pred_vertices - body(pred_rotmat, pred_betas); empty = zero
  bool can_augment = false;           ///< pred_rotmat present
  body::RotationSet pred_rotmat{};
  std::vector<float> pred_betas;
  geometry::WeakPerspectiveCamera camera;
};

/// The (input, label) source over a set of dataset samples, with mesh augmentation. Get(i, augment=false) returns
/// the cached example; Get(i, true) perturbs the mesh as described in the file comment.
class DatasetExampleSource : public AtomExampleSource {
 public:
  /// Builds the cache for `indices` of `dataset` (which must outlive the source). Samples that cannot be prepared
  /// (no image, non-finite camera, mesh of the wrong size) are skipped and counted in skipped(); their reasons are
  /// logged at debug level. Errors: kFailedPrecondition (no predictions, no regressor), kInvalidArgument (options),
  /// errors reading images/masks (kNotFound naming the file), kCancelled (progress returned false).
  static base::StatusOr<std::unique_ptr<DatasetExampleSource>> Create(
      const data::Dataset& dataset, const std::vector<int64_t>& indices, const AtomArchitecture& architecture,
      const AugmentOptions& augmentation, int threads = 0, const base::ProgressCallback& progress = nullptr,
      const std::string& stage = "prepare");

  int64_t size() const override { return static_cast<int64_t>(cache_.size()); }
  base::Status Get(int64_t i, bool augment, base::Rng& rng, AtomExample* out) const override;

  /// The labels of an arbitrary mesh of cached sample i (what augmentation uses): silhouette, joints, targets.
  base::StatusOr<MeshLabels> LabelMesh(int64_t i, const geometry::Points3f& vertices) const;
  /// The mesh of cached sample i perturbed with the noise of `rng` (the residual added back). `strength` (0..1)
  /// scales the sigmas; rng is not advanced for a strength draw (callers draw it).
  base::StatusOr<geometry::Points3f> PerturbMesh(int64_t i, double strength, base::Rng& rng) const;
  /// The camera perturbed with the noise of `rng` (AugmentOptions::camera_*; three draws).
  geometry::WeakPerspectiveCamera PerturbCamera(const geometry::WeakPerspectiveCamera& camera, double strength,
                                                base::Rng& rng) const;

  const CachedSample& cached(int64_t i) const { return cache_.at(static_cast<size_t>(i)); }
  /// The loss computer of the dataset (crop size, regressor, raster options in use).
  const data::LossComputer& loss_computer() const { return *losses_; }
  int64_t skipped() const { return skipped_; }
  /// Mean wall time of one augmented Get so far, ms (0 before the first).
  double MeanAugmentMs() const;

 private:
  DatasetExampleSource() = default;
  base::StatusOr<MeshLabels> LabelCached(const CachedSample& c, const geometry::Points3f& vertices) const;
  base::StatusOr<MeshLabels> LabelCached(const CachedSample& c, const geometry::Points3f& vertices,
                                         const geometry::WeakPerspectiveCamera& camera) const;
  const data::Dataset* dataset_ = nullptr;
  std::unique_ptr<data::LossComputer> losses_;
  AtomArchitecture architecture_;
  AugmentOptions augmentation_;
  std::vector<CachedSample> cache_;
  int64_t skipped_ = 0;
  mutable std::atomic<int64_t> augment_count_{0};
  mutable std::atomic<int64_t> augment_ns_{0};
};

/// What TrainAtom returns.
struct AtomTrainingResult {
  AtomModel model;
  TrainSummary summary;
  int64_t train_samples = 0;       ///< cached training samples (after skips and max_train_samples)
  int64_t validation_samples = 0;
  int64_t skipped_samples = 0;     ///< samples that could not be prepared
  double cache_seconds = 0.0;      ///< building the cache
  double augment_ms_per_example = 0.0;  ///< measured cost of one perturbed example (body + render + labels)
};

/// Splits, caches, trains; the returned model carries the split, the dataset's identity, the body model's name
/// and vertex count, and the options. Errors: those of DatasetExampleSource::Create and TrainOnExamples;
/// kFailedPrecondition when a split has too few usable samples (message names the split and the counts).
base::StatusOr<AtomTrainingResult> TrainAtom(const data::Dataset& dataset, const AtomTrainingOptions& options);

/// The sample indices of one split label, in dataset order.
std::vector<int64_t> SplitIndices(const std::vector<data::Split>& split, data::Split which);

}  // namespace posewatch::learn
