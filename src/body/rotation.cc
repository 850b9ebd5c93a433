// Rotation sets of SMPL poses (the scalar templates live in the header).
#include "posewatch/body/rotation.h"

namespace posewatch::body {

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
