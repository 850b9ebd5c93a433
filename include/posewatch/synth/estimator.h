// posewatch/synth/estimator.h — the estimator interface of the synthetic benchmark, and `sim-graphcmr`, a
// simulated GraphCMR whose errors follow a documented model of a regression network's failures.
//
// An Estimator plays the monitored network: given a frame's ground truth and its hidden difficulty factors it
// returns GraphCMR-shaped outputs (pred_vertices, pred_camera, pred_rotmat, pred_betas). Monitors only ever see
// the outputs and the image. A learned estimator can implement the same interface later.
//
//   POSEWATCH_ASSIGN_OR_RETURN(auto est, synth::SimGraphCmr::Create(model, {}));
//   auto state = est->NewSequence(rng);                 // temporal error processes of one sequence
//   for (...) {
//     POSEWATCH_ASSIGN_OR_RETURN(synth::EstimatorOutput out, est->Predict(frame.truth, frame.factors, state.get(), rng));
//   }
//
// The error model of SimGraphCmr (parameters in SimGraphCmrOptions; defaults calibrated so that the studio
// domain has a median MPJPE of 60-90 mm with a heavy tail, like GraphCMR's ~70 mm on Human3.6M, and the street
// domain is clearly worse with more failures — README "Synthetic benchmark"):
//  1. Difficulty D >= 0 of a frame from its hidden factors:
//       D = w_small * max(0, ln(h_ref / height_px)) + w_occ * occlusion + w_trunc * truncation
//         + w_contrast * max(0, 1 - contrast / c_ref) + w_clutter * clutter
//         + w_blur * blur_px * 100 / height_px + w_atyp * atypicality,
//     times a per-sequence factor exp(N(0, sequence_sigma^2)) (some people are harder than their scene says).
//     Errors scale with m = 1 + error_growth * D.
//  2. Continuous errors, each the sum of an AR(1) process over the frames of a sequence (correlation rho per
//     frame, variance share `correlated_fraction`) and independent per-frame noise:
//       per-joint rotation noise  R_j <- Exp(e_j) R_j,  e_j ~ sigma_joint * distal_j * m  (distal joints larger)
//       global orientation noise  R_0 <- Exp(e_0) R_0,  e_0 ~ sigma_global * m   (camera frame)
//       shape noise               beta <- beta + sigma_beta * m * n
//       camera error              s <- s * exp(sigma_scale * m * n), (tx, ty) += sigma_translation * m * n
//       vertex noise              pred_vertices += N(0, sigma_vertex^2) per coordinate (GraphCMR's graph CNN)
//  3. Discrete failures: a burst starts at a frame with hazard min(max_hazard, base_rate * exp(growth * D)) and
//     lasts 1 + Geometric frames (mean `mean_burst_frames`), keeping its parameters; the mode repeats the
//     sequence's previous one with probability `mode_persistence`, else it is drawn with weights that depend on
//     the factors (the `*_weight*` options), and the burst's shape is drawn from the mode's options:
//       flip_yaw     body turned by ~180 deg about its vertical axis  (small, low-contrast people)
//       limb_swap    left/right legs and/or arms exchanged             (atypical poses, small people)
//       depth_flip   a limb mirrored in depth about its root joint     (atypical poses)
//       mean_pose    the pose collapses towards the mean pose          (occlusion, truncation, blur)
//       misalign     gross camera scale / translation error            (truncation, clutter, occlusion)
//       wrong_shape  betas far from the truth                          (occlusion, small people)
//  4. Outputs: the body model at the predicted (rotations, betas) plus vertex noise; pred_camera is the
//     weak-perspective camera fitted (geometry::FitWeakPerspective) to the predicted mesh's vertices projected
//     by the TRUE scene camera into crop coordinates, then perturbed — so a perfect estimator gets an almost
//     perfect mask IoU, and pose errors move the silhouette the way a real network's do.
//
// Thread-safety: an Estimator is immutable after Create; Predict may run concurrently for different states.
// An EstimatorState is not thread-safe.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "posewatch/base/rng.h"
#include "posewatch/base/status.h"
#include "posewatch/body/body_model.h"
#include "posewatch/body/rotation.h"
#include "posewatch/geometry/camera.h"
#include "posewatch/geometry/types.h"
#include "posewatch/synth/scene.h"

namespace posewatch::synth {

/// Discrete failure modes of the simulated estimator.
enum class FailureMode : uint8_t { kNone = 0, kFlipYaw, kLimbSwap, kDepthFlip, kMeanPose, kMisalign, kWrongShape };
inline constexpr int kNumFailureModes = 7;  ///< including kNone
/// "none", "flip_yaw", "limb_swap", "depth_flip", "mean_pose", "misalign", "wrong_shape".
std::string_view ToString(FailureMode mode);
/// Errors: kInvalidArgument naming the value and the valid ones.
base::StatusOr<FailureMode> FailureModeFromString(std::string_view name);

/// GraphCMR-shaped output of one frame.
struct EstimatorOutput {
  body::RotationSet rotmat{};             ///< pred_rotmat [24,3,3], local rotations, [0] = global (camera frame)
  std::array<float, 72> pose{};           ///< pred_pose [72], axis-angle of rotmat
  std::vector<float> betas;               ///< pred_betas [B] (B = 10 for SMPL-size models)
  geometry::WeakPerspectiveCamera camera; ///< pred_camera [s, tx, ty] in the 224 crop
  geometry::Points3f vertices;            ///< pred_vertices [V,3] m, crop-camera orientation (scene.h), no translation
  FailureMode failure = FailureMode::kNone;  ///< the failure active in this frame (ground truth, hidden)
  double difficulty = 0.0;                ///< the combined difficulty D the error model used (hidden)
};

/// Per-sequence memory of an estimator (temporal error processes). Opaque.
class EstimatorState {
 public:
  virtual ~EstimatorState() = default;
};

class Estimator {
 public:
  virtual ~Estimator() = default;
  /// Short name written to meta.json ("sim-graphcmr").
  virtual std::string name() const = 0;
  /// A fresh state for a new sequence (one person track).
  virtual std::unique_ptr<EstimatorState> NewSequence(base::Rng& rng) const = 0;
  /// The estimate for one frame; frames of a sequence must come in time order with the same state.
  /// Errors: kInvalidArgument (state of another estimator type, truth inconsistent with the model).
  virtual base::StatusOr<EstimatorOutput> Predict(const FrameTruth& truth, const HiddenFactors& factors,
                                                  EstimatorState* state, base::Rng& rng) const = 0;
};

/// Parameters of the sim-graphcmr error model (see the file comment for the formulas).
struct SimGraphCmrOptions {
  // --- difficulty -------------------------------------------------------------------------------------------
  /// Person height at which size stops mattering, px (> 0). Default 250 (GraphCMR's training crops).
  double reference_height_px = 250.0;
  /// Weight of the log size deficit. Default 0.6 (a 60 px person adds ~0.86).
  double weight_small = 0.6;
  /// Weight of the occluded fraction. Default 1.5.
  double weight_occlusion = 1.5;
  /// Weight of the truncated fraction. Default 1.5.
  double weight_truncation = 1.5;
  /// Contrast at which it stops mattering (> 0), and the weight of the deficit. Defaults 0.15 and 0.5.
  double reference_contrast = 0.15;
  double weight_contrast = 0.5;
  /// Weight of background clutter (mean Sobel magnitude / 255). Default 1.0.
  double weight_clutter = 1.0;
  /// Weight of blur relative to size (blur px per 100 px of person). Default 0.2.
  double weight_blur = 0.2;
  /// Weight of pose atypicality. Default 0.35.
  double weight_atypicality = 0.35;
  /// Error scale growth: m = 1 + error_growth * D. Default 1.0.
  double error_growth = 1.0;
  /// Log-normal spread of a per-sequence difficulty multiplier (some people are hard to estimate for reasons no
  /// scene factor captures; this makes the tail heavy). Default 0.4.
  double sequence_sigma = 0.4;
  // --- continuous errors ------------------------------------------------------------------------------------
  /// Per-axis rotation noise of a body joint at m = 1, rad (times the joint's distal weight). Default 0.065.
  double joint_rotation_sigma_rad = 0.065;
  /// Per-axis noise of the global orientation at m = 1, rad. Default 0.055.
  double global_rotation_sigma_rad = 0.055;
  /// Noise of each beta at m = 1. Default 0.3.
  double betas_sigma = 0.3;
  /// Log-scale noise of the camera scale at m = 1. Default 0.02.
  double camera_scale_sigma = 0.02;
  /// Noise of the camera translation tx, ty at m = 1, m. Default 0.008.
  double camera_translation_sigma_m = 0.008;
  /// Non-parametric per-vertex noise, m (not scaled by m). Default 0.004.
  double vertex_noise_m = 0.004;
  /// AR(1) correlation of the correlated error part from one frame (0.1 s) to the next, [0,1). Default 0.8.
  double temporal_correlation = 0.8;
  /// Share of the error variance that is temporally correlated, [0,1]. Default 0.6.
  double correlated_fraction = 0.6;
  // --- failures ---------------------------------------------------------------------------------------------
  /// Hazard of a failure burst starting at D = 0, per frame, [0,1]. Default 0.008.
  double failure_base_rate = 0.008;
  /// Growth of the hazard with D (hazard = base * exp(growth * D)). Default 1.35.
  double failure_growth = 1.35;
  /// Upper bound of the hazard, [0,1]. Default 0.5.
  double max_hazard = 0.5;
  /// Mean burst length in frames (>= 1). Default 2.5.
  double mean_burst_frames = 2.5;
  /// Probability that a new burst in a sequence repeats the mode of the sequence's previous burst, [0,1]: the
  /// same hard input tends to fool a network the same way. Default 0.6.
  double mode_persistence = 0.6;
  // --- failure modes --------------------------------------------------------------------------------------
  // A new burst's mode is drawn with probability proportional to its weight, each a base plus factor terms:
  //   flip_yaw     flip_yaw_weight    + _small * small + _contrast * low_contrast
  //   limb_swap    limb_swap_weight   + _atypicality * atypicality + _small * small
  //   depth_flip   depth_flip_weight  + _atypicality * atypicality
  //   mean_pose    mean_pose_weight   + _occlusion * occlusion + _truncation * truncation + _blur * blur
  //   misalign     misalign_weight    + _truncation * truncation + _clutter * clutter + _occlusion * occlusion
  //   wrong_shape  wrong_shape_weight + _occlusion * occlusion + _small * small
  // (`_small` stands for flip_yaw_weight_small and so on) with the difficulty's factor terms: small =
  // max(0, ln(reference_height_px / height_px)), low_contrast = max(0, 1 - contrast / reference_contrast),
  // blur = blur_px * 100 / height_px, and occlusion, truncation, clutter, atypicality as in HiddenFactors. Every
  // weight is >= 0 and the base weights must not all be 0 (the draw must be defined for an easy frame). The
  // defaults follow the failure descriptions in the file comment; README "Calibration" was measured with them.
  double flip_yaw_weight = 1.0;                ///< Default 1.0.
  double flip_yaw_weight_small = 2.0;          ///< Default 2.0: small people are turned around most.
  double flip_yaw_weight_contrast = 1.0;       ///< Default 1.0.
  double limb_swap_weight = 1.0;               ///< Default 1.0.
  double limb_swap_weight_atypicality = 2.0;   ///< Default 2.0: atypical poses confuse left and right.
  double limb_swap_weight_small = 1.0;         ///< Default 1.0.
  double depth_flip_weight = 0.8;              ///< Default 0.8.
  double depth_flip_weight_atypicality = 2.0;  ///< Default 2.0.
  double mean_pose_weight = 0.5;               ///< Default 0.5.
  double mean_pose_weight_occlusion = 4.0;     ///< Default 4.0: a hidden body collapses to the mean pose.
  double mean_pose_weight_truncation = 4.0;    ///< Default 4.0.
  double mean_pose_weight_blur = 0.5;          ///< Default 0.5.
  double misalign_weight = 0.6;                ///< Default 0.6.
  double misalign_weight_truncation = 4.0;     ///< Default 4.0: a cut-off body misplaces the camera most.
  double misalign_weight_clutter = 2.0;        ///< Default 2.0.
  double misalign_weight_occlusion = 2.0;      ///< Default 2.0.
  double wrong_shape_weight = 0.5;             ///< Default 0.5.
  double wrong_shape_weight_occlusion = 2.0;   ///< Default 2.0.
  double wrong_shape_weight_small = 1.0;       ///< Default 1.0.
  // --- burst shape: drawn once when a burst starts and kept for its frames ---------------------------------
  /// Longest burst in frames (>= 1); the geometric length is cut here. Default 50 (5 s at 10 fps; at the
  /// default mean of 2.5 frames the cut is almost never reached).
  int max_burst_frames = 50;
  /// flip_yaw: the body turns by pi + N(0, flip_yaw_sigma_rad^2) about its vertical axis, plus a per-frame
  /// N(0, flip_yaw_jitter_rad^2); rad, [0, pi]. Defaults 0.2 (~11 deg) and 0.05 (~3 deg).
  double flip_yaw_sigma_rad = 0.2;
  double flip_yaw_jitter_rad = 0.05;
  /// limb_swap: the legs only with this probability, [0,1]. Default 0.6.
  double limb_swap_legs_probability = 0.6;
  /// limb_swap: otherwise the arms only with this probability (else both), [0,1]. Default 0.6.
  double limb_swap_arms_probability = 0.6;
  /// mean_pose: the pose moves this share of the way to the mean pose (and the betas towards 0), uniform in
  /// [min, max] within [0, 1]. Defaults 0.7 and 1.0 (a near-complete collapse, as GraphCMR's on hard inputs).
  double mean_pose_min_blend = 0.7;
  double mean_pose_max_blend = 1.0;
  /// misalign: the camera scale is off with this probability, [0,1], by a factor exp(+-U(min, max)) with
  /// 0 <= min <= max <= 2. Defaults 0.6, 0.2 and 0.45 (a 20-55 % scale error).
  double misalign_scale_probability = 0.6;
  double misalign_min_log_scale = 0.2;
  double misalign_max_log_scale = 0.45;
  /// misalign: when the scale is off, the translation is too with this probability, [0,1] (when it is not,
  /// always), by U(min, max) in a uniform direction, m (the units of camera_translation_sigma_m),
  /// 0 <= min <= max <= 2. Defaults 0.5, 0.15 and 0.45 (gross: 20-55 times the default camera_translation_sigma_m).
  double misalign_shift_probability = 0.5;
  double misalign_min_shift_m = 0.15;
  double misalign_max_shift_m = 0.45;
  /// wrong_shape: one to three betas (the first among the first two) are offset by +-U(min, max),
  /// 0 <= min <= max <= 5. Defaults 1.8 and 3.2 (a clearly different body, within the [-5, 5] clamp).
  double wrong_shape_min_beta_offset = 1.8;
  double wrong_shape_max_beta_offset = 3.2;
  /// Testing and demonstration aid: when set, every frame is in a burst of this mode (kNone: never fails).
  /// Default unset (failures follow the hazard model).
  std::optional<FailureMode> forced_failure;
  /// Every n-th vertex enters the camera fit (>= 1). Default 4 (the fit is exact linear least squares; the
  /// subsample changes it negligibly and saves time).
  int camera_fit_stride = 4;

  /// kInvalidArgument naming the field, the valid range and the value found.
  base::Status Validate() const;

  /// Sets one field from "name=value", with the field names of this struct (the keys meta.json's "estimator"
  /// object uses): a number for the numeric fields, a failure mode name (ToString) or "unset" for
  /// forced_failure. Lets a split be generated with a variant of the error model (`synth --sim-option`).
  /// Errors: kInvalidArgument naming the assignment and, for an unknown name, listing the known ones; for a
  /// value that is not a number. The range is checked by Validate(), not here.
  base::Status Set(std::string_view assignment);
  /// The names Set() accepts, in declaration order.
  static std::vector<std::string> FieldNames();
};

class SimGraphCmr : public Estimator {
 public:
  /// `model` must outlive the estimator. Errors: options' Validate().
  static base::StatusOr<std::unique_ptr<SimGraphCmr>> Create(const body::BodyModel& model,
                                                             const SimGraphCmrOptions& options);
  std::string name() const override { return "sim-graphcmr"; }
  std::unique_ptr<EstimatorState> NewSequence(base::Rng& rng) const override;
  base::StatusOr<EstimatorOutput> Predict(const FrameTruth& truth, const HiddenFactors& factors,
                                          EstimatorState* state, base::Rng& rng) const override;

  /// The difficulty D of the factors before the per-sequence multiplier (formula in the file comment).
  double Difficulty(const HiddenFactors& factors) const;
  const SimGraphCmrOptions& options() const { return options_; }

 private:
  SimGraphCmr(const body::BodyModel& model, const SimGraphCmrOptions& options) : model_(&model), options_(options) {}
  const body::BodyModel* model_;
  SimGraphCmrOptions options_;
};

}  // namespace posewatch::synth
