#include "posewatch/synth/failure_classes.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace posewatch::synth {
namespace {

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;

// Left/right pairs of the H36M-17 joints (body/joint_sets.h order).
constexpr int kLegPairs[][2] = {{1, 4}, {2, 5}, {3, 6}};
constexpr int kArmPairs[][2] = {{11, 14}, {12, 15}, {13, 16}};

double AngleDeg(const Eigen::Matrix3d& R) {
  const double c = std::clamp((R.trace() - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c) * kRadToDeg;
}

// Yaw between the forward (+z) axes of two global orientations, about the true body's up (+y) axis.
double YawDifferenceDeg(const Eigen::Matrix3d& pred, const Eigen::Matrix3d& truth) {
  const Eigen::Vector3d up = truth.col(1).normalized();
  Eigen::Vector3d fp = pred.col(2) - pred.col(2).dot(up) * up;
  Eigen::Vector3d ft = truth.col(2) - truth.col(2).dot(up) * up;
  if (fp.norm() < 0.1 || ft.norm() < 0.1) return std::numeric_limits<double>::quiet_NaN();  // forward ~ up: no yaw
  fp.normalize();
  ft.normalize();
  return std::abs(std::atan2(fp.cross(ft).dot(up), fp.dot(ft))) * kRadToDeg;  // [0, 180]
}

double Articulation(const body::RotationSet& pose, const body::RotationSet& reference) {
  double sum = 0.0;
  for (int j : kArticulationJoints) {
    sum += AngleDeg(pose[static_cast<size_t>(j)].cast<double>() *
                    reference[static_cast<size_t>(j)].cast<double>().transpose());
  }
  return sum / static_cast<double>(std::size(kArticulationJoints));
}

geometry::Points3f Swapped(const geometry::Points3f& j17, bool legs, bool arms) {
  geometry::Points3f out = j17;
  auto swap = [&](const int (&pairs)[3][2]) {
    for (const auto& p : pairs) {
      out.row(p[0]) = j17.row(p[1]);
      out.row(p[1]) = j17.row(p[0]);
    }
  };
  if (legs) swap(kLegPairs);
  if (arms) swap(kArmPairs);
  return out;
}

bool AllFinite(const body::RotationSet& r) {
  for (const auto& m : r) {
    if (!m.allFinite()) return false;
  }
  return true;
}

}  // namespace

std::string_view ToString(FailureClass c) {
  switch (c) {
    case FailureClass::kNone: return "none";
    case FailureClass::kTurned: return "turned";
    case FailureClass::kLeftRightSwap: return "left_right_swap";
    case FailureClass::kCollapsedPose: return "collapsed_pose";
    case FailureClass::kMisplacedCamera: return "misplaced_camera";
  }
  return "unknown";
}

base::StatusOr<FailureClass> FailureClassFromString(std::string_view name) {
  std::string valid;
  for (int i = 0; i < kNumFailureClasses; ++i) {
    const auto c = static_cast<FailureClass>(i);
    if (name == ToString(c)) return c;
    valid += (i ? ", " : "") + std::string(ToString(c));
  }
  return base::InvalidArgumentError("unknown failure class '" + std::string(name) + "' (valid: " + valid + ")");
}

base::Status FailureClassOptions::Validate() const {
  auto bad = [](const char* field, const char* range, double v) {
    return base::InvalidArgumentError(std::string("FailureClassOptions.") + field + ": expected " + range +
                                      ", found " + std::to_string(v));
  };
  if (!(turned_min_yaw_deg > 0.0 && turned_min_yaw_deg <= 180.0)) return bad("turned_min_yaw_deg", "(0, 180]", turned_min_yaw_deg);
  if (!(swap_min_gain > 1.0) || !std::isfinite(swap_min_gain)) return bad("swap_min_gain", "a finite value > 1", swap_min_gain);
  if (!(swap_min_mpjpe_mm >= 0.0) || !std::isfinite(swap_min_mpjpe_mm)) return bad("swap_min_mpjpe_mm", ">= 0", swap_min_mpjpe_mm);
  if (!(collapse_max_articulation_ratio > 0.0 && collapse_max_articulation_ratio < 1.0)) {
    return bad("collapse_max_articulation_ratio", "(0, 1)", collapse_max_articulation_ratio);
  }
  if (!(collapse_min_truth_articulation_deg > 0.0 && collapse_min_truth_articulation_deg < 180.0)) {
    return bad("collapse_min_truth_articulation_deg", "(0, 180)", collapse_min_truth_articulation_deg);
  }
  if (!(collapse_min_mpjpe_mm >= 0.0) || !std::isfinite(collapse_min_mpjpe_mm)) {
    return bad("collapse_min_mpjpe_mm", ">= 0", collapse_min_mpjpe_mm);
  }
  if (!(camera_max_iou > 0.0 && camera_max_iou <= 1.0)) return bad("camera_max_iou", "(0, 1]", camera_max_iou);
  if (!(camera_max_mpjpe_mm > 0.0) || !std::isfinite(camera_max_mpjpe_mm)) {
    return bad("camera_max_mpjpe_mm", "a finite value > 0", camera_max_mpjpe_mm);
  }
  if (!(camera_max_rec_mm > 0.0) || !std::isfinite(camera_max_rec_mm)) {
    return bad("camera_max_rec_mm", "a finite value > 0", camera_max_rec_mm);
  }
  return base::Status::Ok();
}

std::string FailureEvidence::ToString() const {
  char buf[200];
  std::snprintf(buf, sizeof(buf), "yaw %.0f deg, MPJPE %.0f mm (swapped %.0f), REC %.0f mm, articulation %.0f/%.0f deg, IoU %.2f",
                yaw_difference_deg, mpjpe_mm, swapped_mpjpe_mm, rec_mm, pred_articulation_deg,
                truth_articulation_deg, mask_iou);
  return buf;
}

FailureClassification ClassifyPrediction(const FailureInput& in, const FailureClassOptions& o) {
  if (in.pred_joints_h36m.rows() != 17) {
    throw std::invalid_argument("ClassifyPrediction: pred_joints_h36m must have 17 rows, found " +
                                std::to_string(in.pred_joints_h36m.rows()));
  }
  FailureClassification out;
  FailureEvidence& e = out.evidence;
  e.mask_iou = in.mask_iou;
  if (!in.pred_joints_h36m.allFinite() || !AllFinite(in.pred_rotmat)) return out;  // no output: nothing to classify
  const metrics::JointLosses jl = metrics::ComputeJointLosses(in.pred_joints_h36m, in.truth_s24);
  e.mpjpe_mm = jl.mpjpe_mm;
  e.rec_mm = jl.rec_mm;
  e.yaw_difference_deg = YawDifferenceDeg(in.pred_rotmat[0].cast<double>(), in.truth_rotmat[0].cast<double>());
  double best = std::numeric_limits<double>::infinity();
  for (const auto& [legs, arms] : {std::pair{true, false}, std::pair{false, true}, std::pair{true, true}}) {
    const double m = metrics::ComputeJointLosses(Swapped(in.pred_joints_h36m, legs, arms), in.truth_s24).mpjpe_mm;
    if (std::isfinite(m)) best = std::min(best, m);
  }
  if (std::isfinite(best)) e.swapped_mpjpe_mm = best;
  e.pred_articulation_deg = Articulation(in.pred_rotmat, in.reference);
  e.truth_articulation_deg = Articulation(in.truth_rotmat, in.reference);

  if (e.yaw_difference_deg > o.turned_min_yaw_deg) {
    out.failure_class = FailureClass::kTurned;
  } else if (e.mpjpe_mm >= o.swap_min_mpjpe_mm && e.swapped_mpjpe_mm > 0.0 &&
             e.mpjpe_mm >= o.swap_min_gain * e.swapped_mpjpe_mm) {
    out.failure_class = FailureClass::kLeftRightSwap;
  } else if (e.truth_articulation_deg >= o.collapse_min_truth_articulation_deg && e.mpjpe_mm >= o.collapse_min_mpjpe_mm &&
             e.pred_articulation_deg <= o.collapse_max_articulation_ratio * e.truth_articulation_deg) {
    out.failure_class = FailureClass::kCollapsedPose;
  } else if (e.mask_iou < o.camera_max_iou && e.mpjpe_mm <= o.camera_max_mpjpe_mm && e.rec_mm <= o.camera_max_rec_mm) {
    out.failure_class = FailureClass::kMisplacedCamera;
  }
  return out;
}

body::RotationSet MeanPose(const std::vector<body::RotationSet>& poses) {
  body::RotationSet mean = body::IdentityRotations();
  if (poses.empty()) return mean;
  for (size_t j = 0; j < 24; ++j) {
    Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
    for (const auto& p : poses) sum += p[j].cast<double>();
    mean[j] = body::ProjectToSO3(sum).cast<float>();
  }
  return mean;
}

}  // namespace posewatch::synth
