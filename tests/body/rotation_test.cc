#include "posewatch/body/rotation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "posewatch/base/rng.h"
#include "posewatch/body/poses.h"

namespace posewatch::body {
namespace {

Eigen::Vector3d RandomUnit(base::Rng& rng) {
  Eigen::Vector3d v(rng.Normal(), rng.Normal(), rng.Normal());
  return v.normalized();
}

// Rotation about a unit axis by the textbook formula, evaluated independently of AxisAngleToMatrix.
Eigen::Matrix3d ReferenceRotation(const Eigen::Vector3d& axis, double theta) {
  const double c = std::cos(theta), s = std::sin(theta), C = 1.0 - c;
  const double x = axis.x(), y = axis.y(), z = axis.z();
  Eigen::Matrix3d R;
  R << c + x * x * C, x * y * C - z * s, x * z * C + y * s,  //
      y * x * C + z * s, c + y * y * C, y * z * C - x * s,   //
      z * x * C - y * s, z * y * C + x * s, c + z * z * C;
  return R;
}

// Angles drawn so that the hard regions get many samples: near 0, near pi, and uniform in between.
double DrawAngle(base::Rng& rng, int i) {
  switch (i % 4) {
    case 0: return std::pow(10.0, rng.Uniform(-12.0, -1.0));          // 1e-12 .. 0.1 rad
    case 1: return kPi - std::pow(10.0, rng.Uniform(-12.0, -1.0));   // pi - (1e-12 .. 0.1)
    default: return rng.Uniform(0.0, kPi);
  }
}

TEST(Rotation, AxisAngleToMatrixMatchesReferenceFormula) {
  base::Rng rng(1);
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d axis = RandomUnit(rng);
    const double theta = DrawAngle(rng, i);
    const Eigen::Matrix3d R = AxisAngleToMatrix(Eigen::Vector3d(theta * axis));
    EXPECT_LT((R - ReferenceRotation(axis, theta)).cwiseAbs().maxCoeff(), 1e-14) << "theta " << theta;
  }
}

TEST(Rotation, AxisAngleToMatrixIsIdentityAtZeroAndAccurateOnBothSidesOfTheSeriesSwitch) {
  EXPECT_EQ(AxisAngleToMatrix(Eigen::Vector3d::Zero()), Eigen::Matrix3d::Identity());
  EXPECT_EQ(AxisAngleToMatrix(Eigen::Vector3f::Zero()), Eigen::Matrix3f::Identity());
  const Eigen::Vector3d axis = Eigen::Vector3d(1.0, -2.0, 0.5).normalized();
  for (double t : {1e-9, 9.9e-5, 1.01e-4, 1e-3, 2.9e-3, 3.1e-3}) {
    const Eigen::Matrix3d R = AxisAngleToMatrix(Eigen::Vector3d(t * axis));
    EXPECT_LT((R - ReferenceRotation(axis, t)).cwiseAbs().maxCoeff(), 1e-16) << t;
    EXPECT_LT((R * R.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-15) << t;
    const Eigen::Matrix3f Rf = AxisAngleToMatrix(Eigen::Vector3f((t * axis).cast<float>()));
    EXPECT_LT((Rf - ReferenceRotation(axis, t).cast<float>()).cwiseAbs().maxCoeff(), 1e-7f) << t;
  }
}

TEST(Rotation, RodriguesRoundTripIsAccurateOverTheWholeRangeIncludingZeroAndPi) {
  base::Rng rng(2);
  double worst_matrix = 0.0, worst_vector = 0.0;
  for (int i = 0; i < 10000; ++i) {
    const Eigen::Vector3d axis = RandomUnit(rng);
    const double theta = DrawAngle(rng, i);
    const Eigen::Vector3d aa = theta * axis;
    const Eigen::Matrix3d R = AxisAngleToMatrix(aa);
    const Eigen::Vector3d back = MatrixToAxisAngle(R);
    ASSERT_TRUE(back.allFinite()) << "theta " << theta;
    EXPECT_LE(back.norm(), kPi + 1e-12);
    // The rotation must be reproduced exactly; the vector too, except that at theta = pi +axis and -axis are
    // the same rotation.
    worst_matrix = std::max(worst_matrix, (AxisAngleToMatrix(back) - R).cwiseAbs().maxCoeff());
    double dv = (back - aa).norm();
    if (theta > kPi - 1e-6) dv = std::min(dv, (back + aa).norm());
    worst_vector = std::max(worst_vector, dv);
  }
  EXPECT_LT(worst_matrix, 1e-12);
  EXPECT_LT(worst_vector, 1e-7);
}

TEST(Rotation, RodriguesRoundTripInFloatIsAccurateToFloatPrecision) {
  base::Rng rng(3);
  for (int i = 0; i < 10000; ++i) {
    const Eigen::Vector3d axis = RandomUnit(rng);
    const double theta = DrawAngle(rng, i);
    const Eigen::Vector3f aa = (theta * axis).cast<float>();
    const Eigen::Matrix3f R = AxisAngleToMatrix(aa);
    EXPECT_LT((R - ReferenceRotation(axis, theta).cast<float>()).cwiseAbs().maxCoeff(), 2e-6f) << theta;
    const Eigen::Vector3f back = MatrixToAxisAngle(R);
    ASSERT_TRUE(back.allFinite());
    EXPECT_LT((AxisAngleToMatrix(back) - R).cwiseAbs().maxCoeff(), 2e-5f) << "theta " << theta;
  }
}

TEST(Rotation, MatrixToAxisAngleAtExactlyPiPicksThePositiveLargestComponent) {
  for (const Eigen::Vector3d axis : {Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, -1, 0),
                                     Eigen::Vector3d(0.6, 0.0, -0.8), Eigen::Vector3d(-1, -1, -1).normalized()}) {
    const Eigen::Matrix3d R = ReferenceRotation(axis, kPi);
    const Eigen::Vector3d aa = MatrixToAxisAngle(R);
    EXPECT_NEAR(aa.norm(), kPi, 1e-9);
    int m = 0;
    aa.cwiseAbs().maxCoeff(&m);
    EXPECT_GT(aa(m), 0.0);
    EXPECT_LT((AxisAngleToMatrix(aa) - R).cwiseAbs().maxCoeff(), 1e-12);
  }
}

TEST(Rotation, SixDRoundTripReproducesTheRotation) {
  base::Rng rng(4);
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Matrix3d R = AxisAngleToMatrix(Eigen::Vector3d(DrawAngle(rng, i) * RandomUnit(rng)));
    const Eigen::Matrix<double, 6, 1> six = MatrixToSixD(R);
    EXPECT_EQ(six.head<3>(), R.col(0));
    EXPECT_EQ(six.tail<3>(), R.col(1));
    EXPECT_LT((SixDToMatrix(six) - R).cwiseAbs().maxCoeff(), 1e-14);
  }
}

TEST(Rotation, SixDToMatrixOrthonormalisesScaledAndSkewedColumns) {
  base::Rng rng(5);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Matrix3d R = AxisAngleToMatrix(Eigen::Vector3d(rng.Uniform(0, kPi) * RandomUnit(rng)));
    // a1 = 3 * r1, a2 = 0.5 * r2 + 2 * r1: Gram-Schmidt must recover r1, r2 exactly.
    Eigen::Matrix<double, 6, 1> six;
    six << 3.0 * R.col(0), 0.5 * R.col(1) + 2.0 * R.col(0);
    EXPECT_LT((SixDToMatrix(six) - R).cwiseAbs().maxCoeff(), 1e-12);
  }
}

TEST(Rotation, SixDToMatrixReturnsARotationForDegenerateInput) {
  Eigen::Matrix<double, 6, 1> zero = Eigen::Matrix<double, 6, 1>::Zero();
  Eigen::Matrix<double, 6, 1> parallel;
  parallel << 1, 2, 3, 2, 4, 6;
  for (const auto& six : {zero, parallel}) {
    const Eigen::Matrix3d R = SixDToMatrix(six);
    ASSERT_TRUE(R.allFinite());
    EXPECT_LT((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 1e-12);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
  }
}

TEST(Rotation, ProjectToSO3RecoversTheRotationUnderNoise) {
  base::Rng rng(6);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Matrix3d R = AxisAngleToMatrix(Eigen::Vector3d(rng.Uniform(0, kPi) * RandomUnit(rng)));
    Eigen::Matrix3d noise;
    for (int k = 0; k < 9; ++k) noise(k / 3, k % 3) = rng.Normal(0.0, 1e-3);
    const Eigen::Matrix3d P = ProjectToSO3(Eigen::Matrix3d(R + noise));
    EXPECT_LT((P.transpose() * P - Eigen::Matrix3d::Identity()).norm(), 1e-12);
    EXPECT_NEAR(P.determinant(), 1.0, 1e-12);
    // The projection is at least as close to R + noise as R is, and within the noise level of R.
    EXPECT_LE((P - (R + noise)).norm(), (R - (R + noise)).norm() + 1e-12);
    EXPECT_LT((P - R).norm(), 1e-2);
    // An exact rotation is a fixed point.
    EXPECT_LT((ProjectToSO3(R) - R).cwiseAbs().maxCoeff(), 1e-12);
  }
}

TEST(Rotation, ProjectToSO3OfAReflectionIsAProperRotation) {
  const Eigen::Matrix3d M = Eigen::Vector3d(1.0, 1.0, -1.0).asDiagonal();
  const Eigen::Matrix3d P = ProjectToSO3(M);
  EXPECT_NEAR(P.determinant(), 1.0, 1e-12);
  EXPECT_LT((P.transpose() * P - Eigen::Matrix3d::Identity()).norm(), 1e-12);
}

TEST(Rotation, PoseToRotationsAndBackRoundTripsAnSmplPose) {
  base::Rng rng(7);
  std::vector<float> pose(72), back(72);
  for (float& p : pose) p = static_cast<float>(rng.Uniform(-1.2, 1.2));
  const RotationSet R = PoseToRotations(pose.data());
  for (int k = 0; k < 24; ++k) {
    const Eigen::Vector3d aa(pose[3 * k], pose[3 * k + 1], pose[3 * k + 2]);
    EXPECT_LT((R[static_cast<size_t>(k)].cast<double>() - AxisAngleToMatrix(aa)).cwiseAbs().maxCoeff(), 1e-7);
  }
  RotationsToPose(R, back.data());
  for (int i = 0; i < 72; ++i) EXPECT_NEAR(back[static_cast<size_t>(i)], pose[static_cast<size_t>(i)], 1e-5) << i;
}

TEST(Rotation, IdentityRotationsAreTheRestPose) {
  const RotationSet R = IdentityRotations();
  std::vector<float> pose(72, 1.f);
  RotationsToPose(R, pose.data());
  for (float p : pose) EXPECT_EQ(p, 0.f);
}

TEST(Rotation, KPiIsPiToDoublePrecision) {
  EXPECT_EQ(kPi, std::acos(-1.0));
  EXPECT_EQ(std::sin(kPi / 2), 1.0);
}

TEST(Rotation, AxisRotationsTurnTheOtherAxesCounterClockwise) {
  // Known answers by construction: a quarter turn about each axis takes the next axis to the one after it.
  const double q = kPi / 2, tol = 1e-15;
  const Eigen::Vector3d ex = Eigen::Vector3d::UnitX(), ey = Eigen::Vector3d::UnitY(), ez = Eigen::Vector3d::UnitZ();
  EXPECT_LT((Rx(q) * ey - ez).norm(), tol);
  EXPECT_LT((Ry(q) * ez - ex).norm(), tol);
  EXPECT_LT((Rz(q) * ex - ey).norm(), tol);
  EXPECT_EQ(Rx(0.3) * ex, ex);  // the axis itself is fixed exactly
  EXPECT_EQ(Ry(0.3) * ey, ey);
  EXPECT_EQ(Rz(0.3) * ez, ez);
}

TEST(Rotation, AxisRotationsAgreeWithAxisAngleAndAreExactlyCosAndSin) {
  base::Rng rng(17);
  for (int trial = 0; trial < 100; ++trial) {
    const double a = rng.Uniform(-2.0 * kPi, 2.0 * kPi);
    const double c = std::cos(a), s = std::sin(a);
    const Eigen::Matrix3d rx = Rx(a), ry = Ry(a), rz = Rz(a);
    EXPECT_LT((rx - AxisAngleToMatrix(Eigen::Vector3d(a, 0.0, 0.0))).norm(), 1e-14);
    EXPECT_LT((ry - AxisAngleToMatrix(Eigen::Vector3d(0.0, a, 0.0))).norm(), 1e-14);
    EXPECT_LT((rz - AxisAngleToMatrix(Eigen::Vector3d(0.0, 0.0, a))).norm(), 1e-14);
    // Bit-exact entries: seeded scenes built from these matrices must not depend on where they are built.
    EXPECT_EQ(rx(1, 1), c);
    EXPECT_EQ(rx(2, 1), s);
    EXPECT_EQ(ry(0, 2), s);
    EXPECT_EQ(ry(2, 0), -s);
    EXPECT_EQ(rz(0, 0), c);
    EXPECT_EQ(rz(0, 1), -s);
    EXPECT_NEAR(rx.determinant(), 1.0, 1e-14);
    EXPECT_LT((ry.transpose() * ry - Eigen::Matrix3d::Identity()).norm(), 1e-14);
  }
}

TEST(NamedPose, EveryNameGivesSeventyTwoFiniteValuesAndUnknownNamesFail) {
  for (const std::string& name : NamedPoseNames()) {
    base::StatusOr<std::vector<float>> pose = NamedPose(name);
    ASSERT_TRUE(pose.ok()) << name;
    ASSERT_EQ(pose->size(), 72u);
    for (float v : *pose) EXPECT_TRUE(std::isfinite(v));
  }
  EXPECT_EQ(NamedPose("t")->at(50), 0.f);
  base::StatusOr<std::vector<float>> bad = NamedPose("moonwalk");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("moonwalk"), std::string::npos);
}

}  // namespace
}  // namespace posewatch::body
