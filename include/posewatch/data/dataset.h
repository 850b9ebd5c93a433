// posewatch/data/dataset.h — a dataset split with the estimator's predictions, in the GraphCMR/SPIN layout.
//
// One code path reads both the synthetic benchmark (a directory written by `posewatch synth`) and real data
// (GraphCMR/SPIN preprocessed .npz files plus an estimator's predictions, described by a `posewatch.json`, or
// by a bare .npz path plus DatasetOverrides from command-line flags).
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
// Real data (graphcmr-conventions.md §1): the dataset .npz of Human3.6M (`S`), LSP (`part`, `maskname`,
// `partname`), UP-3D (`pose`, `shape`, `part`), 3DPW (`pose`, `shape`, `gender`) or MPI-INF-3DHP (`part`, `S`),
// with `imgname` as bytes (`|S<n>`) or UTF-32 (`<U<n>`), `center` float or integer; any optional key may be
// absent. Predictions (the estimator's outputs, row i = sample i):
//   GraphCMR names  pred_vertices (N,V,3), pred_camera (N,3), optional pred_vertices_smpl (N,V,3),
//                   pred_rotmat (N,24,3,3), pred_betas (N,B)
//   SPIN names      camera (N,3), pose (N,72) axis-angle or (N,24,3,3), betas (N,B), pred_joints (ignored)
// in one .npz, or in a folder of per-batch .npz files concatenated in natural name order (batch_2 < batch_10).
//
//   POSEWATCH_ASSIGN_OR_RETURN(data::Dataset ds, data::Dataset::Open("out/demo/studio"));
//   POSEWATCH_ASSIGN_OR_RETURN(data::Dataset h36m, data::Dataset::Open("h36m_p2.json", overrides));
//   for (int64_t i : ds.SequenceOrder()) { const data::Sample& s = ds.sample(i); ... }
//
// Opening reads the dataset arrays (not the images) and, for a folder of per-batch predictions, only each
// batch's camera array: images, masks and prediction batches are read lazily per sample (batches through a
// small cache), so a 110 000-sample file opens in about a second. A single predictions .npz is read whole
// (N x V x 3 float32: 2.2 GB for 27 000 SMPL meshes); write per-batch files for larger sets.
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
#include <string_view>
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
  std::string imgname;           ///< image path relative to the image root (NUL padding stripped)
  geometry::CropWindow crop;     ///< center (x,y) px and scale (= box side / 200)
  bool has_joints3d = false;     ///< `S` present: 3D joints [24,4] (X,Y,Z,conf), m, pelvis-centred, camera frame
  Eigen::Matrix<float, 24, 4, Eigen::RowMajor> joints3d = Eigen::Matrix<float, 24, 4, Eigen::RowMajor>::Zero();
  bool has_joints2d = false;     ///< `part` present: 2D joints [24,3] (x,y,conf) in original pixels
  Eigen::Matrix<float, 24, 3, Eigen::RowMajor> joints2d = Eigen::Matrix<float, 24, 3, Eigen::RowMajor>::Zero();
  bool has_smpl = false;         ///< `pose`/`shape` present and valid for this sample
  std::array<float, 72> pose{};  ///< axis-angle, joint-major, global orientation first (camera frame)
  std::vector<float> betas;      ///< shape parameters (10 for SMPL)
  std::string maskname;          ///< GT silhouette PNG relative to the mask root ("" = none)
  std::string partname;          ///< GT part-label PNG relative to the mask root ("" = none; LSP)
  std::string gender;            ///< 'm'/'f' (3DPW) or ""
  int64_t seq_id = -1;           ///< sequence (person track) id; -1 = not a time series
  int64_t frame = -1;            ///< frame number within the sequence; -1 = unknown
};

/// The estimator's output for one sample (GraphCMR names).
struct Prediction {
  geometry::Points3f vertices;                  ///< the mesh chosen by DatasetSpec::mesh [V,3] m, camera frame
  geometry::WeakPerspectiveCamera camera;       ///< pred_camera [s, tx, ty] (SPIN: camera)
  std::optional<body::RotationSet> rotmat;      ///< pred_rotmat [24,3,3] (SPIN: pose, converted)
  std::optional<std::vector<float>> betas;      ///< pred_betas [B] (SPIN: betas)
  /// pred_features [F]: the estimator's internals for white-box monitors (data/predictions_file.h); absent
  /// when the file has no such array.
  std::optional<std::vector<float>> features;
};

/// Which predicted mesh the losses and monitors use.
enum class MeshSource : uint8_t {
  kAuto,              ///< pred_vertices if present, else pred_vertices_smpl, else the body model at the parameters
  kPredVertices,      ///< GraphCMR's non-parametric mesh `pred_vertices` (its main output; the paper's choice)
  kPredVerticesSmpl,  ///< GraphCMR's `pred_vertices_smpl` (SMPL at the regressed parameters)
  kParameters,        ///< the body model evaluated at pred_rotmat / pose and pred_betas / betas (SPIN)
};
/// "auto", "pred_vertices", "pred_vertices_smpl", "parameters".
std::string_view ToString(MeshSource source);
/// Inverse of ToString. Errors: kInvalidArgument naming the value and the valid ones.
base::StatusOr<MeshSource> MeshSourceFromString(std::string_view name);

/// Where a dataset's parts live. `Dataset::Open(dir)` fills it from the directory layout above or from
/// DIR/posewatch.json / a .json path (real data; keys documented in README "Using your own data"; relative
/// paths in a JSON file are relative to the file's folder).
struct DatasetSpec {
  std::string name;               ///< column-group name in reports ("studio", "h36m-p2", ...)
  std::string dataset_npz;        ///< the GraphCMR/SPIN-layout .npz
  std::string predictions;        ///< predictions .npz, or a folder of per-batch .npz ("" = none)
  std::string image_root;         ///< images are image_root/imgname
  std::string mask_root;          ///< masks are mask_root/maskname (and part labels mask_root/partname)
  std::string body_model = "builtin";  ///< "builtin" or an SMPL-layout .npz: the estimator's model
  std::string body_model_male;    ///< optional SMPL-layout .npz for GT meshes of samples with gender 'm' (3DPW)
  std::string body_model_female;  ///< optional SMPL-layout .npz for GT meshes of samples with gender 'f' (3DPW)
  std::string regressor;          ///< optional J_regressor_h36m .npy (overrides the models' "h36m")
  MeshSource mesh = MeshSource::kAuto;  ///< which predicted mesh to use
  bool in_distribution = true;    ///< false: evaluate on all samples (the paper's PedX role)
  bool synthetic = false;         ///< has the hidden difficulty factors
  std::string domain;             ///< "studio", "street", or "" for real data
};

/// Command-line replacements for parts of a spec (flags --predictions, --image-root, --mask-root, --body-model,
/// --body-model-male, --body-model-female, --regressor, --mesh, --name; see dataset_flags.h). An empty field
/// keeps the spec's value. Paths are used as given (relative to the working directory).
struct DatasetOverrides {
  std::string name;
  std::string predictions;
  std::string image_root;
  std::string mask_root;
  std::string body_model;
  std::string body_model_male;
  std::string body_model_female;
  std::string regressor;
  std::string mesh;  ///< a MeshSource name
  /// True when no field is set.
  bool empty() const;
  /// Writes the set fields into `spec`. Errors: kInvalidArgument for an unknown mesh name.
  base::Status ApplyTo(DatasetSpec* spec) const;
};

/// The spec a path describes, without opening anything else: a directory (posewatch.json inside, else the
/// synthetic layout), a .json description, or a dataset .npz (images, masks under its folder; no predictions
/// unless overridden). Errors: kNotFound (missing path, not a dataset directory), kInvalidArgument / kDataLoss
/// for a malformed JSON file (message names the file and key).
base::StatusOr<DatasetSpec> LoadDatasetSpec(const std::string& path);

class Dataset {
 public:
  /// Opens a split directory (dataset.npz [+ predictions.npz] [+ posewatch.json]), a posewatch.json file or a
  /// dataset .npz (see LoadDatasetSpec), then applies `overrides`.
  /// Errors name the file and key: kNotFound (missing file/key), kInvalidArgument (shape/count mismatch:
  /// predictions with a different sample count, a body model whose vertex count differs from pred_vertices,
  /// a regressor of the wrong width, gendered models with another vertex count), kDataLoss (corrupt files).
  static base::StatusOr<Dataset> Open(const std::string& dir_or_json);
  static base::StatusOr<Dataset> Open(const std::string& dir_or_json, const DatasetOverrides& overrides);
  static base::StatusOr<Dataset> Open(const DatasetSpec& spec);

  const DatasetSpec& spec() const { return spec_; }
  int64_t size() const { return static_cast<int64_t>(samples_.size()); }
  const Sample& sample(int64_t i) const { return samples_.at(static_cast<size_t>(i)); }
  const std::vector<Sample>& samples() const { return samples_; }
  /// The body model named by the spec (shared; the built-in model is not copied).
  const body::BodyModel& body_model() const { return *body_model_; }
  std::shared_ptr<const body::BodyModel> body_model_ptr() const { return body_model_; }
  /// The model for a sample's ground-truth mesh: the male / female model for gender 'm' / 'f' when the spec
  /// names one, else body_model().
  const body::BodyModel& ground_truth_model(const Sample& sample) const;

  bool has_predictions() const;
  /// F of the predictions' `pred_features` array (0 when the file has none or there are no predictions); reads
  /// the first prediction file of a folder. Errors: that file's read errors.
  base::StatusOr<int64_t> NumPredictionFeatures() const;
  /// The mesh source in use after resolving kAuto (kAuto when there are no predictions).
  MeshSource mesh_source() const;
  /// Number of prediction files (1 for a single .npz, the batch count for a folder, 0 without predictions).
  int64_t num_prediction_files() const;
  /// Prediction of sample i. Errors: kFailedPrecondition if the dataset has no predictions, kOutOfRange,
  /// and for a per-batch folder the read errors of the batch (kDataLoss / kInvalidArgument / kNotFound naming
  /// the batch file and key).
  base::StatusOr<Prediction> prediction(int64_t i) const;
  /// The full image (BGR CV_8UC3). Errors: kNotFound naming the path, kDataLoss when it cannot be decoded.
  base::StatusOr<cv::Mat> LoadImage(int64_t i) const;
  /// The ground-truth silhouette at original resolution (CV_8UC1, nonzero = person). Errors: kNotFound when
  /// the sample has no mask or the file is missing, kDataLoss when it cannot be decoded (or its image's PNG/JPEG
  /// header is corrupt), kInvalidArgument when its size is not that of its image (read from the image's header
  /// when the image file exists; naming both files and sizes).
  base::StatusOr<cv::Mat> LoadMask(int64_t i) const;
  /// The ground-truth part labels (CV_8UC1 as stored) of `partname`. Errors: as LoadMask.
  base::StatusOr<cv::Mat> LoadPartMask(int64_t i) const;
  /// Sample indices sorted by (seq_id, frame, index): the order a stream would deliver them.
  std::vector<int64_t> SequenceOrder() const;
  /// Hidden difficulty factors of a synthetic split (name -> [N]); empty for real data.
  const std::map<std::string, std::vector<double>>& hidden_factors() const { return hidden_; }
  /// Failure-mode label per sample of a synthetic split ("none", "flip_yaw", ...); empty for real data.
  const std::vector<std::string>& failure_modes() const { return failure_modes_; }

  /// Checks that every listed image exists; kNotFound names the image root, the first missing path and how
  /// many of the N are missing.
  base::Status CheckImagesExist() const;
  /// The same for the listed masks (samples without a maskname are skipped).
  base::Status CheckMasksExist() const;

 private:
  friend struct PredictionLoader;
  struct PredictionStore;
  DatasetSpec spec_;
  std::vector<Sample> samples_;
  std::shared_ptr<const body::BodyModel> body_model_;
  std::shared_ptr<const body::BodyModel> male_model_;
  std::shared_ptr<const body::BodyModel> female_model_;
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
