// Named poses, built from rotation matrices about the model frame's axes (y up, facing +z, left = +x).
#include "posewatch/body/poses.h"

#include <cmath>

#include "posewatch/body/rotation.h"

namespace posewatch::body {
namespace {

constexpr double kDeg = kPi / 180.0;

// The poses below are written in degrees; rotation.h's elementary rotations take radians.
Eigen::Matrix3d RxDeg(double deg) { return Rx(deg * kDeg); }
Eigen::Matrix3d RyDeg(double deg) { return Ry(deg * kDeg); }
Eigen::Matrix3d RzDeg(double deg) { return Rz(deg * kDeg); }

void Set(std::vector<float>& pose, int joint, const Eigen::Matrix3d& R) {
  const Eigen::Vector3d aa = MatrixToAxisAngle(R);
  for (int c = 0; c < 3; ++c) pose[static_cast<size_t>(3 * joint + c)] = static_cast<float>(aa(c));
}

// Signed conventions, left side (mirror for the right by negating the y and z rotation angles):
//   hip flexion (leg forward): RxDeg(-a); knee flexion (shin back): RxDeg(+a);
//   arm down from the T-pose: left RzDeg(-a), right RzDeg(+a); arm swing forward (after lowering): RxDeg(-a);
//   elbow flexion (forearm forward in the T-pose frame): left RyDeg(-a), right RyDeg(+a);
//   torso lean forward: RxDeg(+a).
void Arms(std::vector<float>& pose, double down_deg, double left_swing_deg, double right_swing_deg,
          double left_elbow_deg, double right_elbow_deg) {
  Set(pose, 16, RxDeg(-left_swing_deg) * RzDeg(-down_deg));
  Set(pose, 17, RxDeg(-right_swing_deg) * RzDeg(down_deg));
  Set(pose, 18, RyDeg(-left_elbow_deg));
  Set(pose, 19, RyDeg(right_elbow_deg));
}

void Legs(std::vector<float>& pose, double left_hip_deg, double right_hip_deg, double left_knee_deg,
          double right_knee_deg) {
  Set(pose, 1, RxDeg(-left_hip_deg));
  Set(pose, 2, RxDeg(-right_hip_deg));
  Set(pose, 4, RxDeg(left_knee_deg));
  Set(pose, 5, RxDeg(right_knee_deg));
}

}  // namespace

std::vector<std::string> NamedPoseNames() { return {"t", "a", "relaxed", "walk", "run", "sit", "wave"}; }

base::StatusOr<std::vector<float>> NamedPose(std::string_view name) {
  std::vector<float> pose(72, 0.f);
  if (name == "t") return pose;
  if (name == "a") {
    Arms(pose, 45, 0, 0, 0, 0);
    return pose;
  }
  if (name == "relaxed") {
    Arms(pose, 75, 0, 0, 8, 8);
    return pose;
  }
  if (name == "walk") {
    Arms(pose, 72, -18, 18, 12, 20);
    Legs(pose, 22, -14, 6, 22);
    Set(pose, 7, RxDeg(-6));   // left ankle: toes up at heel strike
    Set(pose, 8, RxDeg(12));   // right ankle: push-off
    return pose;
  }
  if (name == "run") {
    Arms(pose, 70, -35, 40, 80, 85);
    Legs(pose, 45, -25, 40, 80);
    Set(pose, 3, RxDeg(10));
    Set(pose, 6, RxDeg(5));
    return pose;
  }
  if (name == "sit") {
    Arms(pose, 70, 50, 50, 20, 20);
    Legs(pose, 90, 90, 90, 90);
    return pose;
  }
  if (name == "wave") {
    Arms(pose, 75, 0, 0, 10, 0);
    Set(pose, 17, RzDeg(-35));     // right upper arm raised above the horizontal
    Set(pose, 19, RzDeg(-70));     // right forearm up
    Set(pose, 15, RyDeg(20));      // head turned to its left
    Set(pose, 0, RyDeg(-15));      // body turned a little
    return pose;
  }
  std::string known;
  for (const std::string& n : NamedPoseNames()) known += (known.empty() ? "" : ", ") + n;
  return base::InvalidArgumentError("unknown pose '" + std::string(name) + "'; known: " + known);
}

}  // namespace posewatch::body
