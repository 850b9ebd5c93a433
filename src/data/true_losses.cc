#include "posewatch/data/true_losses.h"

#include <atomic>
#include <mutex>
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
    return base::InvalidArgumentError("crop_size must be in [8, 4096], found " + std::to_string(crop_size));
  }
  if (regressor.empty()) return base::InvalidArgumentError("regressor name is empty");
  return Status::Ok();
}

StatusOr<LossComputer> LossComputer::Create(const body::BodyModel& model, Options options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  if (!model.HasRegressor(options.regressor)) {
    return base::InvalidArgumentError("body model '" + model.data().name + "' has no joint regressor '" +
                                      options.regressor + "' (needed for MPJPE/REC); give one with --regressor");
  }
  if (model.regressor(options.regressor).rows() != body::kNumH36mJoints) {
    return base::InvalidArgumentError("regressor '" + options.regressor + "' has " +
                                      std::to_string(model.regressor(options.regressor).rows()) +
                                      " rows, expected 17 (Human3.6M order)");
  }
  return LossComputer(model, std::move(options));
}

StatusOr<geometry::Points3f> LossComputer::GroundTruthVertices(const Sample& sample) const {
  if (!sample.has_smpl) {
    return base::FailedPreconditionError("sample " + std::to_string(sample.index) + " has no SMPL ground truth");
  }
  const body::RotationSet rot = body::PoseToRotations(sample.pose.data());
  body::BodyOutput out;
  POSEWATCH_RETURN_IF_ERROR(
      model_->Forward(rot, sample.betas.data(), static_cast<int>(sample.betas.size()), &out));
  return std::move(out.vertices);
}

StatusOr<TrueLosses> LossComputer::Compute(const Sample& sample, const geometry::Points3f& pred_vertices,
                                           const geometry::WeakPerspectiveCamera& pred_camera,
                                           const cv::Mat& gt_mask, const geometry::Points3f* gt_vertices,
                                           metrics::MaskConfusion* confusion) const {
  if (pred_vertices.rows() != model_->num_vertices()) {
    return base::InvalidArgumentError("sample " + std::to_string(sample.index) + ": predicted mesh has " +
                                      std::to_string(pred_vertices.rows()) + " vertices, the body model has " +
                                      std::to_string(model_->num_vertices()));
  }
  TrueLosses out;
  if (sample.has_joints3d) {
    POSEWATCH_ASSIGN_OR_RETURN(geometry::Points3f j17, model_->Regress(options_.regressor, pred_vertices));
    const metrics::JointLosses jl = metrics::ComputeJointLosses(j17, sample.joints3d);
    out.mpjpe_mm = jl.mpjpe_mm;
    out.rec_mm = jl.rec_mm;
  }
  if (sample.has_smpl) {
    if (gt_vertices != nullptr) {
      out.shape_mm = metrics::ShapeErrorMm(pred_vertices, *gt_vertices);
    } else {
      POSEWATCH_ASSIGN_OR_RETURN(geometry::Points3f gt, GroundTruthVertices(sample));
      out.shape_mm = metrics::ShapeErrorMm(pred_vertices, gt);
    }
  }
  if (!gt_mask.empty()) {
    cv::Mat full;
    if (pred_camera.IsUsable()) {
      POSEWATCH_ASSIGN_OR_RETURN(cv::Mat sil, render::RenderSilhouetteWeak(pred_vertices, model_->faces(), pred_camera,
                                                                           options_.crop_size, options_.raster));
      full = render::UncropMask(sil, sample.crop, gt_mask.cols, gt_mask.rows);
    } else {
      // A NaN or non-positive scale renders nothing (GraphCMR clips it away): an empty prediction, IoU 0.
      full = cv::Mat::zeros(gt_mask.rows, gt_mask.cols, CV_8UC1);
    }
    CV_Assert(full.isContinuous() && gt_mask.isContinuous());
    out.mask_iou = metrics::MaskIoU(full.ptr<uint8_t>(), gt_mask.ptr<uint8_t>(), static_cast<int64_t>(full.total()));
    if (confusion != nullptr) confusion->Add(full.ptr<uint8_t>(), gt_mask.ptr<uint8_t>(), static_cast<int64_t>(full.total()));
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
  POSEWATCH_ASSIGN_OR_RETURN(LossComputer computer, LossComputer::Create(dataset.body_model(), options.losses));
  const int64_t n = dataset.size();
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
