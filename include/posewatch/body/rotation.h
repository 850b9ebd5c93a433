// posewatch/body/rotation.h — rotation parameterisations used by SMPL-style body models.
//
// Axis-angle (Rodrigues) vectors, 3x3 rotation matrices, the continuous 6-D representation of Zhou et al.
// (CVPR 2019: the first two columns of R), projection of an arbitrary 3x3 matrix onto SO(3), and the
// elementary rotations about the coordinate axes (Rx, Ry, Rz) with the library's one definition of pi (kPi).
// Every function is a template over the scalar (float or double) and takes any Eigen expression:
//
//   Eigen::Matrix3d R = body::AxisAngleToMatrix(Eigen::Vector3d(0.0, 0.0, M_PI / 2));
//   Eigen::Vector3d aa = body::MatrixToAxisAngle(R);                // (0, 0, pi/2)
//   body::RotationSet rot = body::PoseToRotations(pose72.data());   // SMPL pose -> 24 local rotations
//   Eigen::Matrix3d T = body::Ry(body::kPi) * body::Rx(-0.1);          // turn around, then pitch
//
// Conventions: an axis-angle vector aa = theta * axis (radians, |axis| = 1) rotates counter-clockwise about
// `axis` (right-hand rule); R acts on column vectors (x' = R x). Angles from MatrixToAxisAngle are in [0, pi].
// Numerics: AxisAngleToMatrix uses a Taylor expansion below theta = 1e-4 (float: 3e-3), so it is smooth at
// theta = 0; MatrixToAxisAngle is accurate to ~1e-7 rad (double) over the whole range including theta -> pi,
// where the axis is recovered from the symmetric part of R.
// Thread-safety: all functions are pure.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <array>
#include <cmath>
#include <type_traits>

namespace posewatch::body {

/// Pi to double precision: the one definition posewatch uses (M_PI is POSIX, not ISO C++).
inline constexpr double kPi = 3.14159265358979323846;

/// Rotation by `angle_rad` (radians, any finite value) about the x, y or z axis, counter-clockwise seen from
/// the positive axis (right-hand rule), acting on column vectors:
///   Rx = [1 0 0; 0 c -s; 0 s c],  Ry = [c 0 s; 0 1 0; -s 0 c],  Rz = [c -s 0; s c 0; 0 0 1]
/// with c = cos(angle_rad), s = sin(angle_rad). The entries are exactly std::cos / std::sin of the angle (not
/// the Rodrigues form of AxisAngleToMatrix, which can differ in the last bit), so code that draws scenes from
/// seeds gets the same matrices wherever it builds them.
Eigen::Matrix3d Rx(double angle_rad);
Eigen::Matrix3d Ry(double angle_rad);
Eigen::Matrix3d Rz(double angle_rad);

/// Rotation matrix of an axis-angle vector `aa` ([3] float or double, radians). Any finite input is valid.
template <typename Derived>
Eigen::Matrix<typename Derived::Scalar, 3, 3> AxisAngleToMatrix(const Eigen::MatrixBase<Derived>& aa);

/// Axis-angle vector (theta in [0, pi]) of a rotation matrix `R`. `R` must be a rotation to the accuracy of
/// its scalar type; for arbitrary matrices call ProjectToSO3 first. At theta = pi either sign of the axis is
/// a correct answer; within round-off of pi the one returned has its largest-magnitude component positive.
template <typename Derived>
Eigen::Matrix<typename Derived::Scalar, 3, 1> MatrixToAxisAngle(const Eigen::MatrixBase<Derived>& R);

/// Rotation from the 6-D representation `six` = [first column of R; second column of R] (Zhou et al. 2019,
/// column convention as in GraphCMR/SPIN's rot6d): Gram–Schmidt of the two columns, third = cross product.
/// Degenerate input (a zero or parallel column pair) returns a rotation nonetheless (never NaN for finite
/// input): a zero first column is replaced by e_x, a second column parallel to the first by the most
/// orthogonal basis vector.
template <typename Derived>
Eigen::Matrix<typename Derived::Scalar, 3, 3> SixDToMatrix(const Eigen::MatrixBase<Derived>& six);

/// The 6-D representation of `R`: its first two columns stacked ([6]).
template <typename Derived>
Eigen::Matrix<typename Derived::Scalar, 6, 1> MatrixToSixD(const Eigen::MatrixBase<Derived>& R);

/// The rotation nearest to `M` in the Frobenius norm (SVD, U diag(1,1,det(UV^T)) V^T). For M with
/// det(M) < 0 this is still a proper rotation (det = +1).
template <typename Derived>
Eigen::Matrix<typename Derived::Scalar, 3, 3> ProjectToSO3(const Eigen::MatrixBase<Derived>& M);

/// Per-joint local rotations of a 24-joint SMPL-tree model, in SMPL joint order (joint_sets.h);
/// element 0 is the global orientation.
using RotationSet = std::array<Eigen::Matrix3f, 24>;

/// An identity RotationSet (the rest pose).
RotationSet IdentityRotations();

/// Rotations of an SMPL pose vector: `pose72` points to 72 floats, joint-major axis-angle (joint k at
/// pose72[3k .. 3k+2]), radians. Computed in double, returned as float.
RotationSet PoseToRotations(const float* pose72);

/// The inverse of PoseToRotations: writes 72 floats. Each matrix is projected onto SO(3) first, so slightly
/// non-orthogonal input (e.g. float round-off) is accepted.
void RotationsToPose(const RotationSet& rotations, float* pose72);

// ---------------------------------------------------------------------------------------------------------
// Implementation.
namespace internal {
template <typename T>
struct RotationEps {
  /// Below this angle the Taylor series is used in AxisAngleToMatrix.
  static constexpr T kSmallAngle = std::is_same<T, float>::value ? T(3e-3) : T(1e-4);
  /// Below this sin(theta) (theta within it of pi) the axis sign is not taken from the antisymmetric part:
  /// about ten times the round-off of a rotation matrix's entries.
  static constexpr T kSinPiSign = std::is_same<T, float>::value ? T(1e-6) : T(1e-14);
};
}  // namespace internal

template <typename Derived>
Eigen::Matrix<typename Derived::Scalar, 3, 3> AxisAngleToMatrix(const Eigen::MatrixBase<Derived>& aa_in) {
  using T = typename Derived::Scalar;
  EIGEN_STATIC_ASSERT_VECTOR_SPECIFIC_SIZE(Derived, 3);
  const Eigen::Matrix<T, 3, 1> aa = aa_in;
  const T theta2 = aa.squaredNorm();
  const T theta = std::sqrt(theta2);
  Eigen::Matrix<T, 3, 3> K;
  K << T(0), -aa.z(), aa.y(), aa.z(), T(0), -aa.x(), -aa.y(), aa.x(), T(0);
  T a, b;  // R = I + a K + b K^2 with K = [aa]_x (not normalised)
  if (theta < internal::RotationEps<T>::kSmallAngle) {
    a = T(1) - theta2 / T(6);
    b = T(0.5) - theta2 / T(24);
  } else {
    a = std::sin(theta) / theta;
    b = (T(1) - std::cos(theta)) / theta2;
  }
  return Eigen::Matrix<T, 3, 3>::Identity() + a * K + b * (K * K);
}

template <typename Derived>
Eigen::Matrix<typename Derived::Scalar, 3, 1> MatrixToAxisAngle(const Eigen::MatrixBase<Derived>& R_in) {
  using T = typename Derived::Scalar;
  EIGEN_STATIC_ASSERT_MATRIX_SPECIFIC_SIZE(Derived, 3, 3);
  const Eigen::Matrix<T, 3, 3> R = R_in;
  // sin(theta) * axis from the antisymmetric part, cos(theta) from the trace; atan2 is accurate everywhere
  // except that the axis direction is lost as sin -> 0 near pi, handled below.
  const Eigen::Matrix<T, 3, 1> w(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));
  const T s = T(0.5) * w.norm();
  const T c = std::max(T(-1), std::min(T(1), T(0.5) * (R.trace() - T(1))));
  const T theta = std::atan2(s, c);
  if (c > T(-0.5)) {
    // theta < 2pi/3: the antisymmetric part is well conditioned.
    if (s < T(1e-12)) return T(0.5) * w;  // theta ~ 0: first-order
    return (theta / s) * (T(0.5) * w);
  }
  // theta >= 2pi/3: R + R^T - 2 c I = 2 (1 - c) axis axis^T. Take the column with the largest diagonal.
  Eigen::Matrix<T, 3, 3> B = T(0.5) * (R + R.transpose()) - c * Eigen::Matrix<T, 3, 3>::Identity();
  int k = 0;
  B.diagonal().maxCoeff(&k);
  Eigen::Matrix<T, 3, 1> axis = B.col(k);
  const T n = axis.norm();
  if (!(n > T(0))) return Eigen::Matrix<T, 3, 1>::Zero();  // not a rotation; nothing sensible to return
  axis /= n;
  // The sign comes from the antisymmetric part w = 2 sin(theta) axis while |w| stands clear of the round-off
  // in R's entries; closer to pi both signs give the same rotation to that accuracy, and the largest
  // component is made positive so that the result is deterministic.
  if (s > internal::RotationEps<T>::kSinPiSign) {
    if (axis.dot(w) < T(0)) axis = -axis;
  } else {
    int m = 0;
    axis.cwiseAbs().maxCoeff(&m);
    if (axis(m) < T(0)) axis = -axis;
  }
  return theta * axis;
}

template <typename Derived>
Eigen::Matrix<typename Derived::Scalar, 3, 3> SixDToMatrix(const Eigen::MatrixBase<Derived>& six_in) {
  using T = typename Derived::Scalar;
  EIGEN_STATIC_ASSERT_VECTOR_SPECIFIC_SIZE(Derived, 6);
  const Eigen::Matrix<T, 6, 1> six = six_in;
  Eigen::Matrix<T, 3, 1> a1 = six.template head<3>();
  Eigen::Matrix<T, 3, 1> a2 = six.template tail<3>();
  T n1 = a1.norm();
  if (!(n1 > T(0))) {
    a1 = Eigen::Matrix<T, 3, 1>::UnitX();
    n1 = T(1);
  }
  const Eigen::Matrix<T, 3, 1> b1 = a1 / n1;
  Eigen::Matrix<T, 3, 1> u2 = a2 - b1.dot(a2) * b1;
  T n2 = u2.norm();
  if (!(n2 > T(1e-6) * std::max(T(1), a2.norm()))) {
    int m = 0;
    b1.cwiseAbs().minCoeff(&m);
    const Eigen::Matrix<T, 3, 1> e = Eigen::Matrix<T, 3, 1>::Unit(m);
    u2 = e - b1.dot(e) * b1;
    n2 = u2.norm();
  }
  const Eigen::Matrix<T, 3, 1> b2 = u2 / n2;
  Eigen::Matrix<T, 3, 3> R;
  R.col(0) = b1;
  R.col(1) = b2;
  R.col(2) = b1.cross(b2);
  return R;
}

template <typename Derived>
Eigen::Matrix<typename Derived::Scalar, 6, 1> MatrixToSixD(const Eigen::MatrixBase<Derived>& R) {
  EIGEN_STATIC_ASSERT_MATRIX_SPECIFIC_SIZE(Derived, 3, 3);
  Eigen::Matrix<typename Derived::Scalar, 6, 1> six;
  six << R.col(0), R.col(1);
  return six;
}

template <typename Derived>
Eigen::Matrix<typename Derived::Scalar, 3, 3> ProjectToSO3(const Eigen::MatrixBase<Derived>& M_in) {
  using T = typename Derived::Scalar;
  EIGEN_STATIC_ASSERT_MATRIX_SPECIFIC_SIZE(Derived, 3, 3);
  const Eigen::Matrix<T, 3, 3> M = M_in;
  Eigen::JacobiSVD<Eigen::Matrix<T, 3, 3>> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix<T, 3, 3> U = svd.matrixU();
  const Eigen::Matrix<T, 3, 3> V = svd.matrixV();
  Eigen::Matrix<T, 3, 1> d(T(1), T(1), (U * V.transpose()).determinant() < T(0) ? T(-1) : T(1));
  return U * d.asDiagonal() * V.transpose();
}

}  // namespace posewatch::body
