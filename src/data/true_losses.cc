#include "posewatch/data/true_losses.h"

#include <atomic>
#include <mutex>
#include <optional>
#include <vector>

#include "posewatch/base/threads.h"
#include "posewatch/body/joint_sets.h"
#include "posewatch/metrics/losses.h"
#include "posewatch/render/crop_image.h"

namespace posewatch::data {
using base::Status;
using base::StatusOr;

Status LossComputer::Options::Validate() const {
  if (crop_size < 8 || crop_size > 4096) {
    return base::InvalidArgumentError("LossComputer::Options.crop_size: expected [8, 4096], found " +
                                      std::to_string(crop_size));
  }
  if (regressor.empty()) return base::InvalidArgumentError("LossComputer::Options.regressor: expected a name, found ''");
  POSEWATCH_RETURN_IF_ERROR(raster.Validate());
  return Status::Ok();
}

StatusOr<LossComputer> LossComputer::Create(const body::BodyModel& model, Options options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  if (model.HasRegressor(options.regressor) && model.regressor(options.regressor).rows() != body::kNumH36mJoints) {
    return base::InvalidArgumentError("body model '" + model.name() + "': regressor '" + options.regressor + "' has " +
                                      std::to_string(model.regressor(options.regressor).rows()) +
                                      " rows, expected 17 (Human3.6M order)");
  }
  return LossComputer(model, std::move(options));
}

StatusOr<LossComputer> LossComputer::ForDataset(const Dataset& dataset, Options options) {
  POSEWATCH_ASSIGN_OR_RETURN(LossComputer computer, Create(dataset.body_model(), std::move(options)));
  computer.dataset_ = &dataset;
  return computer;
}

bool LossComputer::has_regressor() const { return model_->HasRegressor(options_.regressor); }

StatusOr<geometry::Points3f> LossComputer::GroundTruthVertices(const Sample& sample) const {
  if (!sample.has_smpl) {
    return base::FailedPreconditionError("sample " + std::to_string(sample.index) + " has no SMPL ground truth");
  }
  const body::BodyModel& model = dataset_ != nullptr ? dataset_->ground_truth_model(sample) : *model_;
  const body::RotationSet rot = body::PoseToRotations(sample.pose.data());
  body::BodyOutput out;
  POSEWATCH_RETURN_IF_ERROR(model.Forward(rot, sample.betas.data(), static_cast<int>(sample.betas.size()), &out));
  return std::move(out.vertices);
}

StatusOr<std::optional<metrics::GtJoints24>> LossComputer::GroundTruthJoints(
    const Sample& sample, const geometry::Points3f* gt_vertices) const {
  if (sample.has_joints3d) return std::optional<metrics::GtJoints24>(sample.joints3d);
  if (!sample.has_smpl || !options_.joints_from_smpl_gt || !has_regressor()) {
    return std::optional<metrics::GtJoints24>();
  }
  geometry::Points3f computed;
  if (gt_vertices == nullptr) {
    POSEWATCH_ASSIGN_OR_RETURN(computed, GroundTruthVertices(sample));
    gt_vertices = &computed;
  }
  // The GT model has the regressor too (Dataset loads --regressor into every model); fall back to the main one.
  const body::BodyModel& gt_model = dataset_ != nullptr ? dataset_->ground_truth_model(sample) : *model_;
  const body::BodyModel& reg_model = gt_model.HasRegressor(options_.regressor) ? gt_model : *model_;
  POSEWATCH_ASSIGN_OR_RETURN(geometry::Points3f j17, reg_model.Regress(options_.regressor, *gt_vertices));
  metrics::GtJoints24 s24 = metrics::GtJoints24::Zero();
  for (int j = 0; j < body::kNumH36mJoints; ++j) {
    const int slot = body::kH36mToGt24[static_cast<size_t>(j)];
    for (int c = 0; c < 3; ++c) s24(slot, c) = j17(j, c) - j17(body::kH36mPelvis, c);
    s24(slot, 3) = 1.0f;
  }
  return std::optional<metrics::GtJoints24>(s24);
}

StatusOr<TrueLosses> LossComputer::Compute(const Sample& sample, const geometry::Points3f& pred_vertices,
                                           const geometry::WeakPerspectiveCamera& pred_camera,
                                           const cv::Mat& gt_mask, const geometry::Points3f* gt_vertices,
                                           metrics::MaskConfusion* confusion) const {
  if (pred_vertices.rows() != model_->num_vertices()) {
    return base::InvalidArgumentError("sample " + std::to_string(sample.index) + ": predicted mesh has " +
                                      std::to_string(pred_vertices.rows()) + " vertices, the body model '" +
                                      model_->name() + "' has " + std::to_string(model_->num_vertices()));
  }
  TrueLosses out;
  geometry::Points3f gt_computed;
  if (sample.has_smpl && gt_vertices == nullptr) {
    POSEWATCH_ASSIGN_OR_RETURN(gt_computed, GroundTruthVertices(sample));
    gt_vertices = &gt_computed;
  }
  if (sample.has_joints3d && !has_regressor()) {
    return base::FailedPreconditionError(
        "sample " + std::to_string(sample.index) + " has 3D joint ground truth ('S') but the body model '" +
        model_->name() + "' has no joint regressor '" + options_.regressor +
        "': give J_regressor_h36m.npy with --regressor or \"regressor\" in posewatch.json");
  }
  POSEWATCH_ASSIGN_OR_RETURN(std::optional<metrics::GtJoints24> gt_joints, GroundTruthJoints(sample, gt_vertices));
  if (gt_joints) {
    POSEWATCH_ASSIGN_OR_RETURN(geometry::Points3f j17, model_->Regress(options_.regressor, pred_vertices));
    const metrics::JointLosses jl = metrics::ComputeJointLosses(j17, *gt_joints);
    out.mpjpe_mm = jl.mpjpe_mm;
    out.rec_mm = jl.rec_mm;
  }
  if (sample.has_smpl) out.shape_mm = metrics::ShapeErrorMm(pred_vertices, *gt_vertices);
  if (!gt_mask.empty()) {
    if (gt_mask.type() != CV_8UC1) {
      return base::InvalidArgumentError("sample " + std::to_string(sample.index) +
                                        ": ground-truth mask must be CV_8UC1, found type " +
                                        std::to_string(gt_mask.type()));
    }
    if (!sample.crop.IsValid()) {
      return base::InvalidArgumentError("sample " + std::to_string(sample.index) + ": invalid crop window (center " +
                                        std::to_string(sample.crop.center_px.x()) + ", " +
                                        std::to_string(sample.crop.center_px.y()) + ", scale " +
                                        std::to_string(sample.crop.scale) + ")");
    }
    cv::Mat full;
    if (pred_camera.IsUsable()) {
      POSEWATCH_ASSIGN_OR_RETURN(cv::Mat sil, render::RenderSilhouetteWeak(pred_vertices, model_->faces(), pred_camera,
                                                                           options_.crop_size, options_.raster));
      full = render::UncropMask(sil, sample.crop, gt_mask.cols, gt_mask.rows);
    } else {
      // A NaN or non-positive scale renders nothing (GraphCMR clips it away): an empty prediction, IoU 0.
      full = cv::Mat::zeros(gt_mask.rows, gt_mask.cols, CV_8UC1);
    }
    const cv::Mat gt = gt_mask.isContinuous() ? gt_mask : gt_mask.clone();
    out.mask_iou = metrics::MaskIoU(full.ptr<uint8_t>(), gt.ptr<uint8_t>(), static_cast<int64_t>(full.total()));
    if (confusion != nullptr) confusion->Add(full.ptr<uint8_t>(), gt.ptr<uint8_t>(), static_cast<int64_t>(full.total()));
  }
  return out;
}

double LossComputer::CropMaskIoU(const cv::Mat& pred_silhouette_crop, const cv::Mat& gt_mask_crop) const {
  CV_Assert(pred_silhouette_crop.size() == gt_mask_crop.size() && pred_silhouette_crop.type() == CV_8UC1 &&
            gt_mask_crop.type() == CV_8UC1 && pred_silhouette_crop.isContinuous() && gt_mask_crop.isContinuous());
  return metrics::MaskIoU(pred_silhouette_crop.ptr<uint8_t>(), gt_mask_crop.ptr<uint8_t>(),
                          static_cast<int64_t>(gt_mask_crop.total()));
}

StatusOr<DatasetLosses> ComputeDatasetLosses(const Dataset& dataset, const DatasetLossOptions& options) {
  if (!dataset.has_predictions()) {
    return base::FailedPreconditionError(dataset.spec().dataset_npz + ": no predictions to compute losses for");
  }
  POSEWATCH_ASSIGN_OR_RETURN(LossComputer computer, LossComputer::ForDataset(dataset, options.losses));
  const int64_t n = dataset.size();
  // Fail before any work on what would fail half-way.
  POSEWATCH_RETURN_IF_ERROR(dataset.CheckMasksExist());
  if (!computer.has_regressor()) {
    for (const Sample& s : dataset.samples()) {
      if (s.has_joints3d) {
        return base::FailedPreconditionError(
            dataset.spec().dataset_npz + ": the dataset has 3D joints ('S') but the body model '" +
            dataset.body_model().name() + "' has no joint regressor '" + options.losses.regressor +
            "': give J_regressor_h36m.npy with --regressor or \"regressor\" in posewatch.json");
      }
    }
  }
  DatasetLosses out;
  out.per_sample.resize(static_cast<size_t>(n));
  std::vector<metrics::MaskConfusion> confusions(static_cast<size_t>(n));
  std::vector<Status> errors(static_cast<size_t>(n));
  std::vector<char> has_mask(static_cast<size_t>(n), 0);
  std::atomic<int64_t> done{0};
  std::atomic<bool> cancelled{false};
  std::mutex progress_mutex;
  base::ParallelFor(
      n,
      [&](int64_t i) {
        if (cancelled.load()) return;
        if (base::CancellationRequested()) {
          cancelled.store(true);
          return;
        }
        const Sample& s = dataset.sample(i);
        StatusOr<Prediction> pred = dataset.prediction(i);
        if (!pred.ok()) {
          errors[static_cast<size_t>(i)] = pred.status();
          cancelled.store(true);
          return;
        }
        cv::Mat mask;
        if (!s.maskname.empty()) {
          StatusOr<cv::Mat> m = dataset.LoadMask(i);
          if (!m.ok()) {
            errors[static_cast<size_t>(i)] = m.status();
            cancelled.store(true);
            return;
          }
          mask = *m;
          has_mask[static_cast<size_t>(i)] = 1;
        }
        StatusOr<TrueLosses> l =
            computer.Compute(s, pred->vertices, pred->camera, mask, nullptr, &confusions[static_cast<size_t>(i)]);
        if (!l.ok()) {
          errors[static_cast<size_t>(i)] = l.status();
          cancelled.store(true);
          return;
        }
        out.per_sample[static_cast<size_t>(i)] = *l;
        const int64_t d = done.fetch_add(1) + 1;
        if (options.progress) {
          std::lock_guard<std::mutex> lock(progress_mutex);
          if (!options.progress({"losses " + dataset.spec().name, d, n, ""})) cancelled.store(true);
        }
      },
      options.threads);
  for (const Status& e : errors) {
    if (!e.ok()) return e;
  }
  if (cancelled.load()) return base::CancelledError("loss computation cancelled");
  for (int64_t i = 0; i < n; ++i) {
    out.mask_confusion.Merge(confusions[static_cast<size_t>(i)]);
    out.samples_with_mask += has_mask[static_cast<size_t>(i)];
  }
  return out;
}

}  // namespace posewatch::data
