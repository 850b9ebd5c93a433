#include <gtest/gtest.h>

#include <cmath>

#include "posewatch/synth/motion.h"

namespace posewatch::synth {
namespace {

constexpr double kPi = 3.14159265358979323846;

bool WithinLimits(const PoseAngles& a) {
  for (size_t j = 0; j < 24; ++j) {
    const JointLimit& l = kJointLimits[j];
    const double eps = 1e-12;
    if (a[j].flexion < l.flexion_min - eps || a[j].flexion > l.flexion_max + eps) return false;
    if (a[j].abduction < l.abduction_min - eps || a[j].abduction > l.abduction_max + eps) return false;
    if (a[j].twist < l.twist_min - eps || a[j].twist > l.twist_max + eps) return false;
  }
  return true;
}

TEST(Motion, TypeNamesRoundTripAndUnknownIsInvalidArgument) {
  for (int i = 0; i < kNumMotionTypes; ++i) {
    const auto t = static_cast<MotionType>(i);
    auto back = MotionTypeFromString(ToString(t));
    ASSERT_TRUE(back.ok());
    EXPECT_EQ(*back, t);
  }
  auto bad = MotionTypeFromString("moonwalk");
  EXPECT_EQ(bad.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("moonwalk"), std::string::npos);
}

TEST(Motion, EveryActivityStaysWithinJointLimitsEvenWithAtypicalPostures) {
  for (int i = 0; i < kNumMotionTypes; ++i) {
    for (uint64_t seed = 0; seed < 20; ++seed) {
      base::Rng rng(seed * 31 + static_cast<uint64_t>(i));
      const MotionParams p = SampleMotion(static_cast<MotionType>(i), rng, /*atypical_probability=*/1.0);
      for (double t = 0.0; t < 2.0; t += 0.1) {
        const MotionFrame f = EvaluateMotion(p, t);
        ASSERT_TRUE(WithinLimits(f.angles)) << ToString(static_cast<MotionType>(i)) << " seed " << seed << " t " << t;
      }
    }
  }
}

TEST(Motion, ClampCountsAndFixesOutOfRangeAngles) {
  PoseAngles a{};
  a[4].flexion = -0.5;   // knee hyperextension
  a[18].flexion = 3.5;   // elbow beyond 145 deg
  a[12].twist = 2.0;     // neck turned too far
  EXPECT_EQ(ClampToJointLimits(&a), 3);
  EXPECT_DOUBLE_EQ(a[4].flexion, kJointLimits[4].flexion_min);
  EXPECT_DOUBLE_EQ(a[18].flexion, kJointLimits[18].flexion_max);
  EXPECT_DOUBLE_EQ(a[12].twist, kJointLimits[12].twist_max);
  EXPECT_EQ(ClampToJointLimits(&a), 0);
}

TEST(Motion, AnatomicalAnglesMoveBonesInTheDocumentedDirections) {
  PoseAngles a{};
  // Shoulder abduction 0: the left arm (rest bone +x) hangs down (-y); the right arm (-x) too.
  body::RotationSet r = AnglesToRotations(a);
  const Eigen::Vector3f left = r[16] * Eigen::Vector3f::UnitX(), right = r[17] * -Eigen::Vector3f::UnitX();
  EXPECT_NEAR(left.y(), -1.f, 1e-6f);
  EXPECT_NEAR(right.y(), -1.f, 1e-6f);
  // Hip flexion swings the thigh (rest bone -y) forwards (+z); knee flexion bends the shin backwards (-z).
  a[1].flexion = 0.5;
  a[4].flexion = 0.5;
  a[16].flexion = 0.5;  // arm forwards
  r = AnglesToRotations(a);
  EXPECT_GT((r[1] * -Eigen::Vector3f::UnitY()).z(), 0.4f);
  EXPECT_LT((r[4] * -Eigen::Vector3f::UnitY()).z(), -0.4f);
  EXPECT_GT((r[16] * Eigen::Vector3f::UnitX()).z(), 0.4f);
  // Spine flexion bends the upper body (+y) forwards.
  a[3].flexion = 0.3;
  r = AnglesToRotations(a);
  EXPECT_GT((r[3] * Eigen::Vector3f::UnitY()).z(), 0.25f);
}

TEST(Motion, RightSideIsTheMirrorImageOfTheLeft) {
  PoseAngles a{};
  a[1] = {0.4, 0.2, 0.1};
  a[2] = a[1];
  a[16] = {0.3, 0.5, -0.4};
  a[17] = a[16];
  const body::RotationSet r = AnglesToRotations(a);
  const Eigen::Matrix3f m = Eigen::Vector3f(-1, 1, 1).asDiagonal();
  EXPECT_TRUE((r[2]).isApprox(m * r[1] * m, 1e-6f));
  EXPECT_TRUE((r[17]).isApprox(m * r[16] * m, 1e-6f));
}

TEST(Motion, StraightWalkCoversSpeedTimesTimeAlongTheHeading) {
  base::Rng rng(5);
  MotionParams p = SampleMotion(MotionType::kWalk, rng, 0.0);
  p.turn_rate_rps = 0.0;
  const MotionFrame f = EvaluateMotion(p, 2.0);
  EXPECT_NEAR(f.ground_xz_m.x(), -p.speed_mps * 2.0 * std::sin(p.heading0_rad), 1e-9);
  EXPECT_NEAR(f.ground_xz_m.y(), -p.speed_mps * 2.0 * std::cos(p.heading0_rad), 1e-9);
  EXPECT_GT(p.speed_mps, 0.8);
  EXPECT_LT(p.speed_mps, 2.0);
}

TEST(Motion, TurningPathMatchesNumericalIntegration) {
  base::Rng rng(11);
  MotionParams p = SampleMotion(MotionType::kTurn, rng, 0.0);
  p.speed_mps = 0.8;
  ASSERT_NE(p.turn_rate_rps, 0.0);
  Eigen::Vector2d x = Eigen::Vector2d::Zero();
  const int steps = 20000;
  const double T = 1.5, dt = T / steps;
  for (int i = 0; i < steps; ++i) {
    const double h = p.heading0_rad + p.turn_rate_rps * (i + 0.5) * dt;
    x += p.speed_mps * dt * Eigen::Vector2d(-std::sin(h), -std::cos(h));
  }
  const MotionFrame f = EvaluateMotion(p, T);
  EXPECT_NEAR((f.ground_xz_m - x).norm(), 0.0, 1e-6);
  EXPECT_NEAR(f.heading_rad, p.heading0_rad + p.turn_rate_rps * T, 1e-12);
}

TEST(Motion, GaitRepeatsAfterOneCycle) {
  base::Rng rng(3);
  MotionParams p = SampleMotion(MotionType::kRun, rng, 0.0);
  p.sway_amplitude_rad = 0.0;  // sway has its own period
  const double period = 1.0 / p.cadence_hz;
  const MotionFrame a = EvaluateMotion(p, 0.37), b = EvaluateMotion(p, 0.37 + period);
  for (size_t j = 0; j < 24; ++j) EXPECT_TRUE(a.rotations[j].isApprox(b.rotations[j], 1e-5f)) << "joint " << j;
  // ... and half a cycle later the legs have swapped roles.
  const MotionFrame c = EvaluateMotion(p, 0.37 + 0.5 * period);
  EXPECT_NEAR(a.angles[1].flexion - p.style_offsets[1].flexion, c.angles[2].flexion - p.style_offsets[2].flexion, 1e-9);
}

TEST(Motion, AtypicalityRanksNeutralWalkingAndRaisedArms) {
  PoseAngles neutral{};
  neutral[16].abduction = neutral[17].abduction = 0.12;
  neutral[18].flexion = neutral[19].flexion = 0.15;
  EXPECT_NEAR(PoseAtypicality(neutral), 0.0, 1e-6);
  base::Rng rng(1);
  MotionParams walk = SampleMotion(MotionType::kWalk, rng, 0.0);
  const double walking = PoseAtypicality(EvaluateMotion(walk, 0.25).angles);
  PoseAngles hands_up = neutral;
  hands_up[16].abduction = hands_up[17].abduction = 2.6;
  const double raised = PoseAtypicality(hands_up);
  EXPECT_GT(walking, 0.05);
  EXPECT_GT(raised, walking);
  EXPECT_GT(raised, 0.8);
}

TEST(Motion, SameRngStateGivesTheSameMotion) {
  base::Rng a(99), b(99);
  const MotionParams pa = SampleMotion(MotionType::kWave, a), pb = SampleMotion(MotionType::kWave, b);
  const MotionFrame fa = EvaluateMotion(pa, 0.7), fb = EvaluateMotion(pb, 0.7);
  for (size_t j = 0; j < 24; ++j) EXPECT_EQ(fa.rotations[j], fb.rotations[j]);
}

}  // namespace
}  // namespace posewatch::synth
