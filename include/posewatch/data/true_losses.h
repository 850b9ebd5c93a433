// posewatch/data/true_losses.h — the four ground-truth losses of one estimator output (what monitors predict).
//
// Exactly GraphCMR's evaluation definitions (../shared/reference/graphcmr-conventions.md §5):
//   mask_iou  IoU of the predicted silhouette (rendered in the 224 crop with GraphCMR's camera, uncropped to the
//             original image with nearest neighbour) and the ground-truth silhouette, at original resolution
//   mpjpe_mm  MPJPE over the 14 evaluation joints, pelvis-centred
//   rec_mm    reconstruction error (MPJPE after similarity Procrustes)
//   shape_mm  mean vertex distance to the body model at the GT pose and shape, no alignment
// A loss whose ground truth is missing is NaN (written as an empty CSV cell), never zero.
// Joint ground truth is the dataset's `S` (Human3.6M, MPI-INF-3DHP); a sample without `S` but with SMPL ground
// truth (3DPW, UP-3D) gets J_regressor_h36m applied to its GT mesh, pelvis-centred (SPIN's 3DPW protocol; see
// Options::joints_from_smpl_gt). GT meshes use the sample's gendered model when the dataset has one
// (Dataset::ground_truth_model). A predicted mask that renders nothing (camera scale below 0.446, s <= 0, a
// NaN camera) is an empty prediction: IoU 0 against a non-empty GT, not an error.
//
//   POSEWATCH_ASSIGN_OR_RETURN(data::LossComputer lc, data::LossComputer::ForDataset(ds));
//   POSEWATCH_ASSIGN_OR_RETURN(data::TrueLosses l, lc.Compute(ds.sample(i), pred.vertices, pred.camera, mask));
//   POSEWATCH_ASSIGN_OR_RETURN(data::DatasetLosses all, data::ComputeDatasetLosses(ds));
//
// Thread-safety: stateless functions; LossComputer is immutable and safe to share.
#pragma once

#include <opencv2/core.hpp>

#include <cmath>
#include <limits>
#include <optional>
#include <string>

#include "posewatch/base/status.h"
#include "posewatch/body/body_model.h"
#include "posewatch/base/progress.h"
#include "posewatch/data/dataset.h"
#include "posewatch/geometry/camera.h"
#include "posewatch/metrics/losses.h"
#include "posewatch/render/rasterizer.h"

namespace posewatch::data {

struct TrueLosses {
  double mask_iou = std::numeric_limits<double>::quiet_NaN();
  double mpjpe_mm = std::numeric_limits<double>::quiet_NaN();
  double rec_mm = std::numeric_limits<double>::quiet_NaN();
  double shape_mm = std::numeric_limits<double>::quiet_NaN();
};

class LossComputer {
 public:
  struct Options {
    /// Crop side the estimator works in. Default 224 (GraphCMR).
    int crop_size = geometry::kDefaultCropSize;
    /// Name of the body model's H36M-17 regressor. Default "h36m" (what --regressor / "regressor" loads).
    std::string regressor = "h36m";
    /// When a sample has no `S` but has SMPL ground truth, derive its GT joints from the GT mesh with the
    /// regressor (needs the regressor; without one the joint losses of such samples stay NaN). Default true:
    /// SPIN's 3DPW evaluation does this; it leaves samples with `S` untouched.
    bool joints_from_smpl_gt = true;
    /// Silhouette rasterization; the defaults are GraphCMR's renderer (near 0.1 m, far 100 m).
    render::RasterOptions raster;
    /// kInvalidArgument for crop_size outside [8, 4096], an empty regressor name, or invalid raster options.
    base::Status Validate() const;
  };
  /// `model` must outlive the computer. The regressor named in options is optional: without it, Compute fails
  /// with kFailedPrecondition on samples with joint ground truth. Errors: kInvalidArgument for invalid options
  /// or a regressor without 17 rows.
  static base::StatusOr<LossComputer> Create(const body::BodyModel& model, Options options);
  static base::StatusOr<LossComputer> Create(const body::BodyModel& model) { return Create(model, Options{}); }
  /// A computer for a dataset: its body model, plus its gendered models for GT meshes. `dataset` must outlive it.
  static base::StatusOr<LossComputer> ForDataset(const Dataset& dataset, Options options);
  static base::StatusOr<LossComputer> ForDataset(const Dataset& dataset) { return ForDataset(dataset, Options{}); }

  /// Whether the body model has the regressor (MPJPE / REC are computable).
  bool has_regressor() const;
  /// Ground-truth vertices of a sample (its GT body model at the GT pose and shape) [V,3] m;
  /// kFailedPrecondition without SMPL GT.
  base::StatusOr<geometry::Points3f> GroundTruthVertices(const Sample& sample) const;
  /// The 24-slot GT joints used for MPJPE / REC: the sample's `S`, or (joints_from_smpl_gt) the regressor
  /// applied to the GT mesh, pelvis-centred, in the H36M slots with confidence 1. nullopt when neither exists.
  /// `gt_vertices` may be nullptr (computed when needed).
  base::StatusOr<std::optional<metrics::GtJoints24>> GroundTruthJoints(const Sample& sample,
                                                                       const geometry::Points3f* gt_vertices) const;

  /// All four losses. When `confusion` is given and the sample has a GT mask, the pixel counts of the
  /// uncropped prediction against it are added (GraphCMR's dataset-level mask accuracy / F1). `gt_mask` is the original-resolution GT silhouette (empty Mat = no mask GT);
  /// `gt_vertices` may be nullptr (computed from the sample when it has SMPL GT). Errors: kInvalidArgument when the
  /// predicted vertex count differs from the model's (the message names both counts); kFailedPrecondition when
  /// the sample has joint ground truth and the model has no regressor (the message says how to give one).
  base::StatusOr<TrueLosses> Compute(const Sample& sample, const geometry::Points3f& pred_vertices,
                                     const geometry::WeakPerspectiveCamera& pred_camera, const cv::Mat& gt_mask,
                                     const geometry::Points3f* gt_vertices = nullptr,
                                     metrics::MaskConfusion* confusion = nullptr) const;

  /// Mask IoU alone, with the GT mask already cropped into the crop frame (crop_size x crop_size, nearest):
  /// the cheap variant used on the fly by ATOM's augmentation. Agrees with Compute's IoU up to uncrop resampling.
  double CropMaskIoU(const cv::Mat& pred_silhouette_crop, const cv::Mat& gt_mask_crop) const;

  const Options& options() const { return options_; }

 private:
  LossComputer(const body::BodyModel& model, Options options) : model_(&model), options_(std::move(options)) {}
  const body::BodyModel* model_;
  const Dataset* dataset_ = nullptr;  // for gendered GT models; may be null
  Options options_;
};

/// Losses of every sample of a dataset with predictions, in dataset order.
struct DatasetLosses {
  std::vector<TrueLosses> per_sample;      ///< [N]
  metrics::MaskConfusion mask_confusion;   ///< summed over samples with a GT mask (GraphCMR's LSP accuracy / F1)
  int64_t samples_with_mask = 0;
};
struct DatasetLossOptions {
  LossComputer::Options losses;
  /// Called after each sample; returning false cancels (kCancelled). Default: none.
  base::ProgressCallback progress;
  /// Worker threads; 0 = base::NumThreads(). Results do not depend on it.
  int threads = 0;
};
/// Checks first that every listed mask exists (kNotFound naming the first missing path and how many) and that
/// the model has the regressor when a sample has `S` (kFailedPrecondition). Errors: kFailedPrecondition
/// without predictions; any mask/prediction read error with its path; kCancelled when progress returns false.
base::StatusOr<DatasetLosses> ComputeDatasetLosses(const Dataset& dataset, const DatasetLossOptions& options = {});

}  // namespace posewatch::data
