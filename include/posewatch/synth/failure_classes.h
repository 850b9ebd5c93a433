// posewatch/synth/failure_classes.h — what went wrong with a prediction, decided after the fact from the ground
// truth: the labels of a learned estimator's failures.
//
// sim-graphcmr draws its failures and so knows them (failure_mode in dataset.npz). A learned estimator's
// failures happen inside the network; they are classified here by comparing each prediction with the truth:
//   turned            the body turned by ~180 deg about its vertical axis: the yaw difference of the global
//                     orientations (forward axes compared in the plane perpendicular to the true body's up axis)
//                     exceeds turned_min_yaw_deg
//   left_right_swap   swapping the prediction's left and right joints (legs, arms or both; the best of the three)
//                     lowers its MPJPE by at least swap_min_gain times
//   collapsed_pose    the limbs folded towards the reference pose (the split's mean ground-truth pose; the rest
//                     pose without one): the prediction's limb articulation relative to the reference is at most
//                     collapse_max_articulation_ratio of the truth's, while the truth is clearly articulated
//   misplaced_camera  the mask IoU is low while the 3D pose is fine (MPJPE and REC under their limits): the mesh is
//                     right, its placement in the image is not
//   none              none of the above (which includes small errors and large errors of no recognised kind)
// The first that applies, in this order, wins: a turned body also looks swapped and badly placed.
//
//   FailureClassOptions o;                                            // documented defaults
//   FailureClassification c = ClassifyPrediction(in, o);
//   std::cout << ToString(c.failure_class) << ": " << c.evidence.ToString() << "\n";
//
// Frames: all rotations local (SMPL kinematic tree), [0] = global orientation in the camera frame; the model
// frame has y up and faces +z (body/body_model.h). Joints: predicted H36M-17 from the body model's "h36m"
// regressor (not centred) against the 24-slot `S`, as metrics::ComputeJointLosses takes them.
// Thread-safety: pure functions.
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/body/rotation.h"
#include "posewatch/geometry/types.h"
#include "posewatch/metrics/losses.h"

namespace posewatch::synth {

enum class FailureClass : uint8_t { kNone = 0, kTurned, kLeftRightSwap, kCollapsedPose, kMisplacedCamera };
inline constexpr int kNumFailureClasses = 5;
/// "none", "turned", "left_right_swap", "collapsed_pose", "misplaced_camera".
std::string_view ToString(FailureClass c);
/// Errors: kInvalidArgument naming the value and the valid ones.
base::StatusOr<FailureClass> FailureClassFromString(std::string_view name);

struct FailureClassOptions {
  /// Yaw difference above which a prediction is `turned`, degrees in (0, 180]. Default 120: a 180 deg flip with
  /// a network's usual +-30 deg orientation noise stays above it, an honest 90 deg error does not.
  double turned_min_yaw_deg = 120.0;
  /// MPJPE / (MPJPE with left and right swapped) at or above which a prediction is a `left_right_swap`, > 1.
  /// Default 1.5: a swap halves or better the error of a swapped output; a correct output only gets worse.
  double swap_min_gain = 1.5;
  /// Smallest MPJPE that can be a swap, mm >= 0. Default 50 (below it the limbs are close to the truth and the
  /// ratio only measures noise).
  double swap_min_mpjpe_mm = 50.0;
  /// Largest (prediction's articulation / truth's articulation) of a `collapsed_pose`, in (0, 1). Default 0.5:
  /// the limbs have lost at least half of their motion away from the reference pose.
  double collapse_max_articulation_ratio = 0.5;
  /// Smallest articulation of the truth for which collapse can be judged, degrees > 0 (mean limb-joint angle from
  /// the reference pose). Default 12: a person standing in the reference pose cannot collapse onto it.
  double collapse_min_truth_articulation_deg = 12.0;
  /// Smallest MPJPE of a `collapsed_pose`, mm >= 0. Default 70 (a smoothed but accurate pose is no failure).
  double collapse_min_mpjpe_mm = 70.0;
  /// Mask IoU below which the camera is `misplaced` (when the pose is fine), in (0, 1]. Default 0.5 (the
  /// evaluation's failure threshold for the mask, eval --iou-fail).
  double camera_max_iou = 0.5;
  /// The pose is "fine" for `misplaced_camera` when MPJPE <= this (mm > 0) and REC <= camera_max_rec_mm.
  /// Defaults 120 and 90 mm (below the evaluation's 150 mm MPJPE failure threshold, eval --mpjpe-fail).
  double camera_max_mpjpe_mm = 120.0;
  double camera_max_rec_mm = 90.0;

  /// kInvalidArgument naming the field, the valid range and the value found.
  base::Status Validate() const;
};

/// Everything the classifier looks at for one sample.
struct FailureInput {
  body::RotationSet pred_rotmat{};     ///< predicted local rotations, [0] global (camera frame)
  body::RotationSet truth_rotmat{};    ///< true local rotations, same layout
  geometry::Points3f pred_joints_h36m; ///< [17,3] m, regressed from the predicted mesh
  metrics::GtJoints24 truth_s24 = metrics::GtJoints24::Zero();  ///< dataset key `S` of the sample
  /// Mask IoU of the prediction at original resolution (NaN = unknown: `misplaced_camera` cannot apply).
  double mask_iou = std::numeric_limits<double>::quiet_NaN();
  /// Reference pose for `collapsed_pose` (local rotations; [0] is ignored). Default: rest pose (identity).
  body::RotationSet reference = body::IdentityRotations();
};

/// The measurements behind a class (NaN where not computable).
struct FailureEvidence {
  double yaw_difference_deg = std::numeric_limits<double>::quiet_NaN();  ///< [0, 180]
  double mpjpe_mm = std::numeric_limits<double>::quiet_NaN();
  double rec_mm = std::numeric_limits<double>::quiet_NaN();
  double swapped_mpjpe_mm = std::numeric_limits<double>::quiet_NaN();   ///< best of legs / arms / both swapped
  double pred_articulation_deg = std::numeric_limits<double>::quiet_NaN();   ///< mean limb angle from reference
  double truth_articulation_deg = std::numeric_limits<double>::quiet_NaN();
  double mask_iou = std::numeric_limits<double>::quiet_NaN();
  /// "yaw 171 deg, MPJPE 240 mm (swapped 230), REC 80 mm, articulation 20/25 deg, IoU 0.31".
  std::string ToString() const;
};

struct FailureClassification {
  FailureClass failure_class = FailureClass::kNone;
  FailureEvidence evidence;
};

/// Classifies one prediction. Never throws for finite inputs; a non-finite prediction (an invalid estimate's
/// NaN row) has NaN evidence and is `none`. Throws std::invalid_argument if pred_joints_h36m is not [17,3] (a
/// caller bug). `options` must be valid (checked by the caller once).
FailureClassification ClassifyPrediction(const FailureInput& input, const FailureClassOptions& options);

/// The chordal mean of a set of poses, joint by joint (the sum of rotations projected onto SO(3)): the
/// reference pose of `collapsed_pose` for a split. Identity rotations for an empty set.
body::RotationSet MeanPose(const std::vector<body::RotationSet>& poses);

/// The limb joints whose articulation `collapsed_pose` compares (SMPL indices: hips, knees, shoulders, elbows).
inline constexpr int kArticulationJoints[] = {1, 2, 4, 5, 16, 17, 18, 19};

}  // namespace posewatch::synth
