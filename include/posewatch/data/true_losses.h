// posewatch/data/true_losses.h — the four ground-truth losses of one estimator output (what monitors predict).
//
// Exactly GraphCMR's evaluation definitions (../shared/reference/graphcmr-conventions.md §5):
//   mask_iou  IoU of the predicted silhouette (rendered in the 224 crop with GraphCMR's camera, uncropped to the
//             original image with nearest neighbour) and the ground-truth silhouette, at original resolution
//   mpjpe_mm  MPJPE over the 14 evaluation joints, pelvis-centred
//   rec_mm    reconstruction error (MPJPE after similarity Procrustes)
//   shape_mm  mean vertex distance to the body model at the GT pose and shape, no alignment
// A loss whose ground truth is missing is NaN (written as an empty CSV cell), never zero.
//
// Thread-safety: stateless functions; LossComputer is immutable and safe to share.
#pragma once

#include <opencv2/core.hpp>

#include <cmath>
#include <limits>

#include "posewatch/base/status.h"
#include "posewatch/body/body_model.h"
#include "posewatch/base/progress.h"
#include "posewatch/data/dataset.h"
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
    int crop_size = 224;
    /// Name of the body model's H36M-17 regressor. Default "h36m".
    std::string regressor = "h36m";
    render::RasterOptions raster;
    base::Status Validate() const;
  };
  /// `model` must outlive the computer and have the regressor named in options.
  static base::StatusOr<LossComputer> Create(const body::BodyModel& model, Options options);
  static base::StatusOr<LossComputer> Create(const body::BodyModel& model) { return Create(model, Options{}); }

  /// Ground-truth vertices of a sample (body model at the GT pose and shape); kFailedPrecondition without SMPL GT.
  base::StatusOr<geometry::Points3f> GroundTruthVertices(const Sample& sample) const;

  /// All four losses. When `confusion` is given and the sample has a GT mask, the pixel counts of the
  /// uncropped prediction against it are added (GraphCMR's dataset-level mask accuracy / F1). `gt_mask` is the original-resolution GT silhouette (empty Mat = no mask GT);
  /// `gt_vertices` may be nullptr (computed from the sample when it has SMPL GT). Errors: kInvalidArgument when the
  /// predicted vertex count differs from the model's (the message names both counts).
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
/// Errors: kFailedPrecondition without predictions; any image/mask/prediction read error with its path.
base::StatusOr<DatasetLosses> ComputeDatasetLosses(const Dataset& dataset, const DatasetLossOptions& options = {});

}  // namespace posewatch::data
