// posewatch/data/dataset.h — a dataset split with the estimator's predictions, in the GraphCMR/SPIN layout.
//
// One code path reads both the synthetic benchmark (a directory written by `posewatch synth`) and real data
// (GraphCMR/SPIN preprocessed .npz files plus an estimator's predictions, described by a `posewatch.json`).
//
// A synthetic split directory:
//   DIR/dataset.npz      imgname (N,) str, center (N,2), scale (N,), S (N,24,4), part (N,24,3), pose (N,72),
//                        shape (N,10), has_smpl (N,), maskname (N,) str, seq_id (N,) int, frame (N,) int,
//                        difficulty_* (N,) float, failure_mode (N,) str — the hidden factors (never shown to monitors)
//   DIR/predictions.npz  pred_vertices (N,V,3), pred_camera (N,3), pred_rotmat (N,24,3,3), pred_betas (N,10),
//                        pred_pose (N,72)
//   DIR/images/*.png     full scene images; DIR/masks/*.png ground-truth silhouettes (255 = person)
//   DIR/meta.json        generator version, domain, seed, options, body model, estimator name
//
//   POSEWATCH_ASSIGN_OR_RETURN(data::Dataset ds, data::Dataset::Open("out/demo/studio"));
//   for (int64_t i : ds.SequenceOrder()) { const data::Sample& s = ds.sample(i); ... }
//
// Images, masks and predictions are read lazily per sample, so a 110 000-sample file opens in well under a second.
// Thread-safety: a Dataset is immutable after Open; const methods may be called concurrently.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/body/body_model.h"
#include "posewatch/geometry/camera.h"
#include "posewatch/geometry/types.h"

namespace posewatch::data {

/// Ground truth and bookkeeping of one sample. Fields that a dataset lacks are flagged, never zero-filled
/// silently: check the has_* flags.
struct Sample {
  int64_t index = 0;             ///< row in the dataset file
  std::string imgname;           ///< image path relative to the image root
  geometry::CropWindow crop;     ///< center (x,y) px and scale (= box side / 200)
  bool has_joints3d = false;     ///< `S` present: 3D joints [24,4] (X,Y,Z,conf), m, pelvis-centred, camera frame
  Eigen::Matrix<float, 24, 4, Eigen::RowMajor> joints3d = Eigen::Matrix<float, 24, 4, Eigen::RowMajor>::Zero();
  bool has_joints2d = false;     ///< `part` present: 2D joints [24,3] (x,y,conf) in original pixels
  Eigen::Matrix<float, 24, 3, Eigen::RowMajor> joints2d = Eigen::Matrix<float, 24, 3, Eigen::RowMajor>::Zero();
  bool has_smpl = false;         ///< `pose`/`shape` present and valid for this sample
  std::array<float, 72> pose{};  ///< axis-angle, joint-major, global orientation first (camera frame)
  std::vector<float> betas;      ///< shape parameters (10 for SMPL)
  std::string maskname;          ///< GT silhouette PNG relative to the mask root ("" = none)
  std::string gender;            ///< 'm'/'f' (3DPW) or ""
  int64_t seq_id = -1;           ///< sequence (person track) id; -1 = not a time series
  int64_t frame = -1;            ///< frame number within the sequence; -1 = unknown
};

/// The estimator's output for one sample (GraphCMR names).
struct Prediction {
  geometry::Points3f vertices;                  ///< pred_vertices [V,3] m
  geometry::WeakPerspectiveCamera camera;       ///< pred_camera [s, tx, ty]
  std::optional<body::RotationSet> rotmat;      ///< pred_rotmat [24,3,3]
  std::optional<std::vector<float>> betas;      ///< pred_betas [10]
};

/// Where a dataset's parts live. `Dataset::Open(dir)` fills it from the directory layout above or from
/// DIR/posewatch.json / a .json path (real data; keys documented in README "Using your own data").
struct DatasetSpec {
  std::string name;               ///< column-group name in reports ("studio", "h36m-p2", ...)
  std::string dataset_npz;        ///< the GraphCMR/SPIN-layout .npz
  std::string predictions;        ///< predictions .npz, or a folder of per-batch .npz ("" = none)
  std::string image_root;         ///< images are image_root/imgname
  std::string mask_root;          ///< masks are mask_root/maskname
  std::string body_model = "builtin";  ///< "builtin" or an SMPL-layout .npz
  std::string regressor;          ///< optional J_regressor_h36m .npy (overrides the model's "h36m")
  bool in_distribution = true;    ///< false: evaluate on all samples (the paper's PedX role)
  bool synthetic = false;         ///< has the hidden difficulty factors
  std::string domain;             ///< "studio", "street", or "" for real data
};

class Dataset {
 public:
  /// Opens a split directory (dataset.npz [+ predictions.npz] [+ posewatch.json]) or a posewatch.json file.
  /// Errors name the file and key: kNotFound (missing file/key), kInvalidArgument (shape/count mismatch,
  /// e.g. predictions with a different sample count), kDataLoss (corrupt files).
  static base::StatusOr<Dataset> Open(const std::string& dir_or_json);
  static base::StatusOr<Dataset> Open(const DatasetSpec& spec);

  const DatasetSpec& spec() const { return spec_; }
  int64_t size() const { return static_cast<int64_t>(samples_.size()); }
  const Sample& sample(int64_t i) const { return samples_.at(static_cast<size_t>(i)); }
  const std::vector<Sample>& samples() const { return samples_; }
  /// The body model named by the spec (shared; the built-in model is not copied).
  const body::BodyModel& body_model() const { return *body_model_; }
  std::shared_ptr<const body::BodyModel> body_model_ptr() const { return body_model_; }

  bool has_predictions() const;
  /// Prediction of sample i. Errors: kFailedPrecondition if the dataset has no predictions, kDataLoss.
  base::StatusOr<Prediction> prediction(int64_t i) const;
  /// The full image (BGR CV_8UC3). Errors: kNotFound naming the path.
  base::StatusOr<cv::Mat> LoadImage(int64_t i) const;
  /// The ground-truth silhouette at original resolution (CV_8UC1, 255 = person). Errors: kNotFound when the
  /// sample has no mask or the file is missing.
  base::StatusOr<cv::Mat> LoadMask(int64_t i) const;
  /// Sample indices sorted by (seq_id, frame, index): the order a stream would deliver them.
  std::vector<int64_t> SequenceOrder() const;
  /// Hidden difficulty factors of a synthetic split (name -> [N]); empty for real data.
  const std::map<std::string, std::vector<double>>& hidden_factors() const { return hidden_; }
  /// Failure-mode label per sample of a synthetic split ("none", "flip_yaw", ...); empty for real data.
  const std::vector<std::string>& failure_modes() const { return failure_modes_; }

  /// Checks that every listed image exists; kNotFound names the first missing path and how many are missing.
  base::Status CheckImagesExist() const;

 private:
  friend struct PredictionLoader;
  struct PredictionStore;
  DatasetSpec spec_;
  std::vector<Sample> samples_;
  std::shared_ptr<const body::BodyModel> body_model_;
  std::shared_ptr<const PredictionStore> predictions_;
  std::map<std::string, std::vector<double>> hidden_;
  std::vector<std::string> failure_modes_;
};

/// The paper's split (§V-A): first 50 % train, next 10 % validation, last 40 % test — cut by sequence so that the
/// frames of one person never straddle two splits (samples without a sequence are their own sequence).
enum class Split : uint8_t { kTrain, kValidation, kTest };
std::string_view ToString(Split split);
struct SplitOptions {
  /// Fraction of samples for training. Default 0.5 (paper §V-A).
  double train_fraction = 0.5;
  /// Fraction for validation. Default 0.1 (paper §V-A). The rest is test.
  double validation_fraction = 0.1;
  base::Status Validate() const;
};
/// Split label per sample, in dataset order. Sequences are taken in order of first appearance.
std::vector<Split> SplitBySequence(const Dataset& dataset, const SplitOptions& options = {});

}  // namespace posewatch::data
