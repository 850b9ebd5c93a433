// posewatch/learn/probe_model.h — the probe: a learned monitor that reads what the estimator produced (and,
// white-box, what it computed on the way) instead of the image, and regresses the four losses.
//
// ATOM (atom_model.h) looks at the crop and the predicted silhouette. Watching posewatch-hmr, its dominant failure
// is a body turned by ~180°, whose silhouette is nearly the mirror image of the right one, so an image-and-mask
// monitor is close to blind to it. The probe reads instead:
//   - kOutputs (black-box): the predicted parameters — 24 local rotations (6-D: the first two columns of each
//     matrix), the betas, the camera [s, tx, ty] — and the predicted H36M-17 joints (pelvis-centred, metres). It
//     needs only a predictions file, so it can watch any network known from its outputs alone.
//   - kFeatures (white-box): the same plus the estimator's `pred_features` (Estimate::features: for posewatch-hmr
//     its pooled encoder features, each IEF update and the flip block, learn/hmr_estimator.h). It needs an
//     estimator that exposes them, and predictions written by `posewatch estimate` / `synth --estimator`.
// The vector is standardised with the training set's mean and deviation (stored in the file) and goes through a
// small MLP (ReLU, dropout) to four outputs. The error targets are regressed as log(mm) and Mask IoU as is, each
// standardised; Predict returns raw units.
//
//   POSEWATCH_ASSIGN_OR_RETURN(learn::ProbeModel probe, learn::ProbeModel::Load("out/demo/models/probe.pt"));
//   learn::ProbeInput in = ...;                                   // ProbeInputFromFrame(prepared) online
//   POSEWATCH_ASSIGN_OR_RETURN(auto losses, probe.Predict({in}));  // losses[0][Target::kMpjpe] in mm
//
// The model file is one LibTorch archive (weights + a JSON record under "posewatch_probe_metadata"), written
// atomically; `posewatch score --atom FILE` runs it as the `atom` monitor, whatever the file's kind.
//
// Thread-safety: a loaded model is safe for concurrent Predict calls.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/body/rotation.h"
#include "posewatch/geometry/types.h"
#include "posewatch/learn/atom_model.h"  // Target, TargetVector, TargetStats

namespace posewatch::monitors {
struct PreparedFrame;
}

namespace posewatch::learn {

/// What the probe reads (see the banner).
enum class ProbeInputs { kOutputs, kFeatures };
/// "outputs", "features".
std::string_view ToString(ProbeInputs inputs);
/// Errors: kInvalidArgument naming the value and the choices.
base::StatusOr<ProbeInputs> ProbeInputsFromString(std::string_view name);

/// Values of the outputs part of the vector: 24 x 6 rotations, then betas, camera, 17 x 3 joints.
inline constexpr int kProbeRotationValues = 24 * 6;

struct ProbeArchitecture {
  /// Default kFeatures: on posewatch-hmr the white-box probe is the best monitor measured (README Results).
  ProbeInputs inputs = ProbeInputs::kFeatures;
  /// Hidden widths of the MLP, each in [1, 8192], may be empty (a linear model). Default {256, 128}: wide enough
  /// for ~700 inputs, small enough to train in seconds on 10^4 outputs.
  std::vector<int> hidden = {256, 128};
  /// Dropout after each hidden layer during training, [0, 0.9]. Default 0.2 (a few thousand training outputs of
  /// a few hundred sequences: the inputs are highly redundant).
  double dropout = 0.2;
  /// Betas read from the outputs, [1, 300] (fewer predicted: zero-padded; more: cut). Default 10 (SMPL's).
  int num_betas = 10;
  /// F of pred_features (kFeatures; 0 for kOutputs), [0, 1 << 20].
  int num_features = 0;
  /// Also read the track's motion cue (monitors/motion_monitor.h: judged, cosine between the facing and the
  /// walking direction, speed), which makes the probe stateful: online it follows each person id in the
  /// StreamState (a frame without an id or a state reads "not judged", as a standing person does). Default true:
  /// it raised the validation MPJPE r of both probes the most of every input tried (README Results).
  bool motion = true;

  base::Status Validate() const;
  /// The length of the input vector.
  int input_size() const {
    return kProbeRotationValues + num_betas + 3 + 17 * 3 + (inputs == ProbeInputs::kFeatures ? num_features : 0) +
           (motion ? 3 : 0);
  }
};

/// One estimator output as the probe reads it.
struct ProbeInput {
  body::RotationSet rotmat{};        ///< [24,3,3] local rotations, [0] = global orientation
  std::vector<float> betas;          ///< [B]
  std::array<float, 3> camera{};     ///< [s, tx, ty]
  geometry::Points3f joints_h36m;    ///< [17,3] m, pelvis-centred
  std::vector<float> features;       ///< [F] pred_features (kFeatures)
  std::array<float, 3> motion{};     ///< the motion cue: judged (0/1), cosine, speed (ProbeArchitecture::motion)
};

/// The input vector of `in` for `arch` (arch.input_size() floats, unstandardised). Errors: kInvalidArgument when
/// joints are not [17,3], a value is not finite, or (kFeatures) the features are missing — "pred_features"
/// named — or have another length.
base::Status BuildProbeVector(const ProbeArchitecture& arch, const ProbeInput& in, float* out);

/// A prepared frame as probe input: its rotations (needed: Frame::pred_rotmat), betas, camera, joints and
/// features. Errors: kInvalidArgument naming what the frame lacks (an invalid mesh, no rotations,
/// no pred_features for a white-box probe).
base::StatusOr<ProbeInput> ProbeInputFromFrame(const monitors::PreparedFrame& frame, const ProbeArchitecture& arch);

/// How targets are regressed: log(max(mm, 1)) for the three errors, IoU as is.
double ProbeTargetTransform(Target target, double value);
double ProbeTargetInverse(Target target, double value);

/// Everything besides the weights that a probe file carries.
struct ProbeModelInfo {
  ProbeArchitecture architecture;
  /// Standardisation of the input vector, [input_size] each (std > 0).
  std::vector<float> input_mean, input_std;
  /// Standardisation of the transformed targets.
  TargetStats target_stats;
  /// Regressor of the joints, body model name and vertex count of the training data.
  std::string regressor = "h36m";
  std::string body_model = "builtin";
  int64_t body_model_vertices = 0;
  /// The estimator that labelled the training data: name, fingerprint (ImageEstimator::fingerprint) and features
  /// layout (ImageEstimator::features_layout; kFeatures refuses predictions of another layout when it is known).
  std::string estimator;
  std::string estimator_fingerprint;
  std::string features_layout;
  /// The main dataset (its train part) and the extra splits trained on; sample counts.
  std::string dataset_name, dataset_path;
  int64_t dataset_samples = 0;
  std::vector<std::string> extra_datasets;
  /// Training options and summary as JSON object texts.
  std::string training_options_json, training_summary_json;

  std::string ToJson() const;
  /// Errors: kDataLoss naming the key.
  static base::StatusOr<ProbeModelInfo> FromJson(const std::string& json_text);
};

namespace internal {
struct ProbeAccess;
}

class ProbeModel {
 public:
  /// A freshly initialised network (same seed = same weights). Errors: kInvalidArgument (architecture, statistics
  /// of the wrong length or not positive).
  static base::StatusOr<ProbeModel> Create(const ProbeModelInfo& info, uint64_t seed);
  /// Errors: kNotFound, kDataLoss (not a probe file — e.g. an ATOM model —, corrupt, weights that do not match).
  static base::StatusOr<ProbeModel> Load(const std::string& path);
  /// Whether `path` is a probe file (false for ATOM models, other files and unreadable paths).
  static bool IsProbeFile(const std::string& path);
  /// Atomic. Errors: kNotFound (directory), kInternal.
  base::Status Save(const std::string& path) const;

  /// Raw-unit predictions, one per input, in inference mode. Errors: BuildProbeVector's, kInternal (LibTorch).
  base::StatusOr<std::vector<TargetVector>> Predict(const std::vector<ProbeInput>& inputs) const;
  /// The same from unstandardised vectors [n, input_size] row-major.
  base::StatusOr<std::vector<TargetVector>> PredictVectors(const std::vector<float>& vectors, int64_t n) const;

  const ProbeModelInfo& info() const;
  ProbeModelInfo& mutable_info();
  int64_t NumParameters() const;

  ProbeModel(ProbeModel&&) noexcept;
  ProbeModel& operator=(ProbeModel&&) noexcept;
  ~ProbeModel();

  struct Impl;

 private:
  explicit ProbeModel(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
  friend struct internal::ProbeAccess;
};

}  // namespace posewatch::learn
