// posewatch/learn/atom_dataset_source.h — ATOM's training examples from a dataset split: the per-sample cache
// and the mesh augmentation of the paper (§IV-3), behind the AtomExampleSource interface (learn/atom_examples.h).
//
//   POSEWATCH_ASSIGN_OR_RETURN(auto source, learn::DatasetExampleSource::Create(ds, indices, arch, augmentation));
//   learn::AtomExample ex;
//   base::Rng rng = learn::ExampleRng(seed, epoch, 0);
//   POSEWATCH_RETURN_IF_ERROR(source->Get(0, /*augment=*/true, rng, &ex));   // a perturbed mesh, all four labels
//
// What happens:
//  1. Every train and validation sample is prepared once, exactly as the online loop prepares a frame
//     (monitors::FramePreparer: GraphCMR's crop, the predicted silhouette, the H36M-17 joints), packed at the
//     network's input size and cached in memory together with what augmentation needs: the ground-truth mask in
//     the crop, the ground-truth vertices, and the estimator's non-parametric residual (pred_vertices minus the
//     body model at pred_rotmat / pred_betas). About 200 KB per training sample with the built-in body model.
//  2. Labels. All four training targets come from one function (LabelMesh) for both original and perturbed
//     meshes, so a zero-noise perturbation reproduces the original labels: MPJPE, REC and shape error exactly as
//     data::LossComputer computes them; mask IoU in the 224 crop against the ground-truth mask cut into the crop
//     with nearest neighbour, counting ground-truth pixels outside the crop window in the union and ignoring
//     crop pixels outside the image — the crop-space equivalent of GraphCMR's full-image IoU (they agree up to
//     the uncrop resampling, ~0.01 IoU).
//  3. Augmentation (with probability options.train.augmentation.probability per sample and epoch, noise from the
//     trainer's per-(epoch, sample) stream): local joint rotations R_k <- R_k Exp(n_k), n_k ~ N(0, sigma^2 I),
//     betas += N(0, sigma_b^2); the body model is re-run and the residual added back; the camera's scale and
//     translation are jittered (our extension, MeshAugmentOptions::camera_*); the silhouette is re-rendered
//     (render::RenderSilhouetteWeak), the joints regressed, and the four labels recomputed. Samples without
//     pred_rotmat are never perturbed.
//
// Thread-safety: DatasetExampleSource::Get is thread-safe.
#pragma once

#include <opencv2/core.hpp>

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "posewatch/base/progress.h"
#include "posewatch/base/status.h"
#include "posewatch/data/dataset.h"
#include "posewatch/data/true_losses.h"
#include "posewatch/learn/atom_examples.h"
#include "posewatch/learn/atom_model.h"
#include "posewatch/learn/atom_train_options.h"
#include "posewatch/monitors/frame_prep.h"

namespace posewatch::learn {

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
      const MeshAugmentOptions& augmentation, int threads = 0, const base::ProgressCallback& progress = nullptr,
      const std::string& stage = "prepare");

  int64_t size() const override { return static_cast<int64_t>(cache_.size()); }
  base::Status Get(int64_t i, bool augment, base::Rng& rng, AtomExample* out) const override;

  /// The labels of an arbitrary mesh of cached sample i (what augmentation uses): silhouette, joints, targets.
  base::StatusOr<MeshLabels> LabelMesh(int64_t i, const geometry::Points3f& vertices) const;
  /// The mesh of cached sample i perturbed with the noise of `rng` (the residual added back). `strength` (0..1)
  /// scales the sigmas; rng is not advanced for a strength draw (callers draw it).
  base::StatusOr<geometry::Points3f> PerturbMesh(int64_t i, double strength, base::Rng& rng) const;
  /// The camera perturbed with the noise of `rng` (MeshAugmentOptions::camera_*; three draws).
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
  // Fills `out` for dataset sample i: true when usable, false when skipped (no image, bad crop or camera).
  base::StatusOr<bool> CacheSample(int64_t i, const monitors::FramePreparer& prep, CachedSample* out) const;
  base::StatusOr<MeshLabels> LabelCached(const CachedSample& c, const geometry::Points3f& vertices) const;
  base::StatusOr<MeshLabels> LabelCached(const CachedSample& c, const geometry::Points3f& vertices,
                                         const geometry::WeakPerspectiveCamera& camera) const;
  const data::Dataset* dataset_ = nullptr;
  std::unique_ptr<data::LossComputer> losses_;
  AtomArchitecture architecture_;
  MeshAugmentOptions augmentation_;
  std::vector<CachedSample> cache_;
  int64_t skipped_ = 0;
  mutable std::atomic<int64_t> augment_count_{0};
  mutable std::atomic<int64_t> augment_ns_{0};
};

}  // namespace posewatch::learn
