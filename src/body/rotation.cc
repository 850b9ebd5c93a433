// Elementary rotations and rotation sets of SMPL poses (the scalar templates live in the header).
#include "posewatch/body/rotation.h"

#include <cmath>

namespace posewatch::body {

Eigen::Matrix3d Rx(double angle_rad) {
  const double c = std::cos(angle_rad), s = std::sin(angle_rad);
  Eigen::Matrix3d r;
  r << 1, 0, 0, 0, c, -s, 0, s, c;
  return r;
}

Eigen::Matrix3d Ry(double angle_rad) {
  const double c = std::cos(angle_rad), s = std::sin(angle_rad);
  Eigen::Matrix3d r;
  r << c, 0, s, 0, 1, 0, -s, 0, c;
  return r;
}

Eigen::Matrix3d Rz(double angle_rad) {
  const double c = std::cos(angle_rad), s = std::sin(angle_rad);
  Eigen::Matrix3d r;
  r << c, -s, 0, s, c, 0, 0, 0, 1;
  return r;
}

RotationSet IdentityRotations() {
  RotationSet r;
  for (auto& m : r) m.setIdentity();
  return r;
}

RotationSet PoseToRotations(const float* pose72) {
  RotationSet r;
  for (int k = 0; k < 24; ++k) {
    const Eigen::Vector3d aa(pose72[3 * k], pose72[3 * k + 1], pose72[3 * k + 2]);
    r[static_cast<size_t>(k)] = AxisAngleToMatrix(aa).cast<float>();
  }
  return r;
}

void RotationsToPose(const RotationSet& rotations, float* pose72) {
  for (int k = 0; k < 24; ++k) {
    const Eigen::Matrix3d R = ProjectToSO3(rotations[static_cast<size_t>(k)].cast<double>());
    const Eigen::Vector3d aa = MatrixToAxisAngle(R);
    for (int c = 0; c < 3; ++c) pose72[3 * k + c] = static_cast<float>(aa(c));
  }
}

}  // namespace posewatch::body
