// src/learn/atom/atom_dataset_source.cc — the cached, augmented ATOM examples of a dataset
// (learn/atom_dataset_source.h).
#include "posewatch/learn/atom_dataset_source.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>

#include "learn/atom/masks.h"
#include "posewatch/base/logging.h"
#include "posewatch/base/threads.h"
#include "posewatch/body/joint_sets.h"
#include "posewatch/body/rotation.h"
#include "posewatch/learn/torch_runtime.h"
#include "posewatch/monitors/frame_prep.h"
#include "posewatch/render/rasterizer.h"

namespace posewatch::learn {
namespace {

using internal::CropIoU;
using internal::CropMaskNearest;
using Clock = std::chrono::steady_clock;

}  // namespace

base::StatusOr<std::unique_ptr<DatasetExampleSource>> DatasetExampleSource::Create(
    const data::Dataset& dataset, const std::vector<int64_t>& indices, const AtomArchitecture& architecture,
    const MeshAugmentOptions& augmentation, int threads, const base::ProgressCallback& progress,
    const std::string& stage) {
  POSEWATCH_RETURN_IF_ERROR(architecture.Validate());
  POSEWATCH_RETURN_IF_ERROR(augmentation.Validate());
  if (!dataset.has_predictions()) {
    return base::FailedPreconditionError(dataset.spec().dataset_npz + ": the dataset has no predictions to train on");
  }
  std::unique_ptr<DatasetExampleSource> src(new DatasetExampleSource());
  src->dataset_ = &dataset;
  src->architecture_ = architecture;
  src->augmentation_ = augmentation;
  POSEWATCH_ASSIGN_OR_RETURN(data::LossComputer losses, data::LossComputer::ForDataset(dataset));
  src->losses_ = std::make_unique<data::LossComputer>(std::move(losses));
  if (!src->losses_->has_regressor()) {
    const body::BodyModel& model = dataset.body_model();
    return base::FailedPreconditionError("body model '" + model.name() +
                                         "' has no 'h36m' regressor: ATOM's joint input needs one (--regressor)");
  }
  POSEWATCH_ASSIGN_OR_RETURN(monitors::FramePreparer prep,
                             monitors::FramePreparer::Create(dataset.body_model(), monitors::FramePreparer::Options{}));

  const int64_t n = static_cast<int64_t>(indices.size());
  std::vector<CachedSample> cache(static_cast<size_t>(n));
  std::vector<base::Status> errors(static_cast<size_t>(n));
  std::vector<char> usable(static_cast<size_t>(n), 0);
  std::atomic<int64_t> done{0};
  std::atomic<bool> cancelled{false};
  std::mutex progress_mutex;
  DatasetExampleSource* self = src.get();

  base::ParallelFor(
      n,
      [&](int64_t k) {
        if (cancelled.load()) return;
        const int64_t i = indices[static_cast<size_t>(k)];
        base::StatusOr<bool> ok = self->CacheSample(i, prep, &cache[static_cast<size_t>(k)]);
        if (!ok.ok()) {
          errors[static_cast<size_t>(k)] = ok.status();
          return;
        }
        usable[static_cast<size_t>(k)] = *ok ? 1 : 0;
        const int64_t d = done.fetch_add(1) + 1;
        if (progress) {
          std::lock_guard<std::mutex> lock(progress_mutex);
          if (!progress({stage, d, n, ""})) cancelled.store(true);
        }
      },
      threads);
  if (cancelled.load()) return base::CancelledError("ATOM training: cancelled while preparing samples");
  for (int64_t k = 0; k < n; ++k) {
    if (!errors[static_cast<size_t>(k)].ok()) {
      return errors[static_cast<size_t>(k)].WithContext("ATOM training: sample " +
                                                        std::to_string(indices[static_cast<size_t>(k)]));
    }
  }
  for (int64_t k = 0; k < n; ++k) {
    if (usable[static_cast<size_t>(k)]) {
      src->cache_.push_back(std::move(cache[static_cast<size_t>(k)]));
    } else {
      ++src->skipped_;
    }
  }
  return src;
}

base::StatusOr<bool> DatasetExampleSource::CacheSample(int64_t i, const monitors::FramePreparer& prep,
                                                       CachedSample* out) const {
  const data::Dataset& dataset = *dataset_;
  const body::BodyModel& model = dataset.body_model();
  CachedSample& c = *out;
  const data::Sample& sample = dataset.sample(i);
  c.index = i;
  POSEWATCH_ASSIGN_OR_RETURN(data::Prediction pred, dataset.prediction(i));
  POSEWATCH_ASSIGN_OR_RETURN(cv::Mat image, dataset.LoadImage(i));
  monitors::Frame frame;
  frame.image = image;
  frame.crop = sample.crop;
  frame.pred_vertices = pred.vertices;
  frame.pred_camera = pred.camera;
  frame.index = i;
  monitors::PreparedFrame pf;
  prep.Prepare(frame, &pf);
  if (!pf.has_image || !pf.crop_ok || !pf.mesh_ok || !pred.camera.IsFinite()) {
    POSEWATCH_LOG(kDebug) << "ATOM training: sample " << i << " skipped: " << pf.reason;
    return false;
  }
  c.camera = pred.camera;
  if (!sample.maskname.empty()) {
    POSEWATCH_ASSIGN_OR_RETURN(cv::Mat mask, dataset.LoadMask(i));
    CropMaskNearest(mask, sample.crop, pf.crop_size, &c.gt_mask_crop, &c.gt_outside_crop_px);
  }
  if (sample.has_smpl) {
    POSEWATCH_ASSIGN_OR_RETURN(c.gt_vertices, losses_->GroundTruthVertices(sample));
  }
  if (pred.rotmat) {
    c.can_augment = true;
    c.pred_rotmat = *pred.rotmat;
    if (pred.betas) c.pred_betas = *pred.betas;
    if (static_cast<int>(c.pred_betas.size()) > model.num_betas()) c.pred_betas.resize(model.num_betas());
    body::BodyOutput body;
    POSEWATCH_RETURN_IF_ERROR(
        model.Forward(c.pred_rotmat, c.pred_betas.data(), static_cast<int>(c.pred_betas.size()), &body));
    geometry::Points3f residual = pred.vertices - body.vertices;
    if (residual.cwiseAbs().maxCoeff() > 1e-7f) c.residual = std::move(residual);
  }
  AtomInput in;
  in.crop_grey = pf.crop_grey;
  in.silhouette = pf.silhouette;
  in.joints_h36m = pf.joints_h36m;
  in.camera = {static_cast<float>(c.camera.s), static_cast<float>(c.camera.tx), static_cast<float>(c.camera.ty)};
  POSEWATCH_RETURN_IF_ERROR(PackInput(in, architecture_.input_size, architecture_.use_mask, &c.input));
  // Labels through the same function augmentation uses (c is complete except for its targets).
  POSEWATCH_ASSIGN_OR_RETURN(MeshLabels labels, LabelCached(c, pred.vertices));
  c.targets = labels.targets;
  return true;
}

base::StatusOr<MeshLabels> DatasetExampleSource::LabelMesh(int64_t i, const geometry::Points3f& vertices) const {
  if (i < 0 || i >= size()) return base::OutOfRangeError("LabelMesh: index " + std::to_string(i) + " out of range");
  return LabelCached(cache_[static_cast<size_t>(i)], vertices);
}

geometry::WeakPerspectiveCamera DatasetExampleSource::PerturbCamera(const geometry::WeakPerspectiveCamera& camera,
                                                                    double strength, base::Rng& rng) const {
  geometry::WeakPerspectiveCamera out = camera;
  const double ns = rng.Normal(), nx = rng.Normal(), ny = rng.Normal();
  out.s = camera.s * std::exp(strength * augmentation_.camera_scale_sigma * ns);
  out.tx = camera.tx + strength * augmentation_.camera_translation_sigma * nx;
  out.ty = camera.ty + strength * augmentation_.camera_translation_sigma * ny;
  return out;
}

base::StatusOr<MeshLabels> DatasetExampleSource::LabelCached(const CachedSample& c,
                                                             const geometry::Points3f& vertices) const {
  return LabelCached(c, vertices, c.camera);
}

base::StatusOr<MeshLabels> DatasetExampleSource::LabelCached(const CachedSample& c, const geometry::Points3f& vertices,
                                                             const geometry::WeakPerspectiveCamera& camera) const {
  const body::BodyModel& model = dataset_->body_model();
  const data::Sample& sample = dataset_->sample(c.index);
  const int crop = losses_->options().crop_size;
  MeshLabels out;
  if (camera.IsUsable()) {
    POSEWATCH_ASSIGN_OR_RETURN(out.silhouette, render::RenderSilhouetteWeak(vertices, model.faces(), camera, crop,
                                                                            losses_->options().raster));
  } else {
    out.silhouette = cv::Mat::zeros(crop, crop, CV_8UC1);
  }
  POSEWATCH_ASSIGN_OR_RETURN(geometry::Points3f j17, model.Regress(losses_->options().regressor, vertices));
  const Eigen::RowVector3f pelvis = j17.row(body::kH36mPelvis);
  out.joints_h36m = j17.rowwise() - pelvis;
  POSEWATCH_ASSIGN_OR_RETURN(data::TrueLosses l,
                             losses_->Compute(sample, vertices, camera, cv::Mat(),
                                              c.gt_vertices.rows() > 0 ? &c.gt_vertices : nullptr));
  out.targets[static_cast<int>(Target::kMpjpe)] = l.mpjpe_mm;
  out.targets[static_cast<int>(Target::kRec)] = l.rec_mm;
  out.targets[static_cast<int>(Target::kShape)] = l.shape_mm;
  if (!c.gt_mask_crop.empty()) {
    out.targets[static_cast<int>(Target::kMaskIou)] = CropIoU(out.silhouette, c.gt_mask_crop, c.gt_outside_crop_px);
  }
  return out;
}

base::StatusOr<geometry::Points3f> DatasetExampleSource::PerturbMesh(int64_t i, double strength,
                                                                     base::Rng& rng) const {
  if (i < 0 || i >= size()) return base::OutOfRangeError("PerturbMesh: index " + std::to_string(i) + " out of range");
  const CachedSample& c = cache_[static_cast<size_t>(i)];
  if (!c.can_augment) {
    return base::FailedPreconditionError("sample " + std::to_string(c.index) +
                                         " has no pred_rotmat: its mesh cannot be perturbed");
  }
  body::RotationSet rot = c.pred_rotmat;
  for (int k = 0; k < body::kNumSmplJoints; ++k) {
    const double sigma = strength * (k == 0 ? augmentation_.global_sigma_rad : augmentation_.pose_sigma_rad);
    const Eigen::Vector3d n(rng.Normal(), rng.Normal(), rng.Normal());
    rot[static_cast<size_t>(k)] =
        rot[static_cast<size_t>(k)] * body::AxisAngleToMatrix(Eigen::Vector3d(sigma * n)).cast<float>();
  }
  std::vector<float> betas = c.pred_betas;
  for (float& b : betas) b = static_cast<float>(b + strength * augmentation_.betas_sigma * rng.Normal());
  // A turn about the body's own up axis (right-multiplied: in the body frame), drawn after the other noise so
  // that turn_probability = 0 leaves the stream of a run without it untouched.
  if (augmentation_.turn_probability > 0.0 && rng.Uniform() < augmentation_.turn_probability) {
    const double yaw = M_PI + augmentation_.turn_jitter_rad * (2.0 * rng.Uniform() - 1.0);
    rot[0] = rot[0] * body::AxisAngleToMatrix(Eigen::Vector3d(0.0, yaw, 0.0)).cast<float>();
  }
  body::BodyOutput out;
  POSEWATCH_RETURN_IF_ERROR(
      dataset_->body_model().Forward(rot, betas.data(), static_cast<int>(betas.size()), &out));
  if (c.residual.rows() > 0) out.vertices += c.residual;
  return std::move(out.vertices);
}

base::Status DatasetExampleSource::Get(int64_t i, bool augment, base::Rng& rng, AtomExample* out) const {
  if (i < 0 || i >= size()) return base::OutOfRangeError("DatasetExampleSource: index " + std::to_string(i));
  const CachedSample& c = cache_[static_cast<size_t>(i)];
  if (!augment || !c.can_augment) {
    out->input = c.input;
    out->targets = c.targets;
    out->augmented = false;
    return base::Status::Ok();
  }
  const Clock::time_point t0 = Clock::now();
  const double strength = augmentation_.random_strength ? rng.Uniform() : 1.0;
  POSEWATCH_ASSIGN_OR_RETURN(geometry::Points3f vertices, PerturbMesh(i, strength, rng));
  const geometry::WeakPerspectiveCamera camera = PerturbCamera(c.camera, strength, rng);
  POSEWATCH_ASSIGN_OR_RETURN(MeshLabels labels, LabelCached(c, vertices, camera));
  out->input = c.input;
  POSEWATCH_RETURN_IF_ERROR(PackMesh(labels.silhouette, labels.joints_h36m,
                                     {static_cast<float>(camera.s), static_cast<float>(camera.tx),
                                      static_cast<float>(camera.ty)},
                                     &out->input));
  out->targets = labels.targets;
  out->augmented = true;
  augment_ns_.fetch_add(std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now() - t0).count());
  augment_count_.fetch_add(1);
  return base::Status::Ok();
}

double DatasetExampleSource::MeanAugmentMs() const {
  const int64_t n = augment_count_.load();
  return n > 0 ? 1e-6 * static_cast<double>(augment_ns_.load()) / static_cast<double>(n) : 0.0;
}

}  // namespace posewatch::learn
