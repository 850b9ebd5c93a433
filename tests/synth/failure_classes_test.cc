// The post-hoc failure classifier on constructed cases: the truth itself, a 180 deg turn, a left/right swap, a
// pose collapsed onto the reference, a misplaced camera, precedence, and the options' constraints.
#include "posewatch/synth/failure_classes.h"

#include <gtest/gtest.h>

#include <cmath>

#include "posewatch/body/body_model.h"
#include "posewatch/body/joint_sets.h"

namespace posewatch::synth {
namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Matrix3f Rot(const Eigen::Vector3f& aa) { return body::AxisAngleToMatrix(aa); }

// A clearly articulated walking pose seen by a camera (GraphCMR's 180 deg flip about x, a 30 deg yaw).
body::RotationSet TruthPose() {
  body::RotationSet r = body::IdentityRotations();
  r[0] = Rot(Eigen::Vector3f(static_cast<float>(kPi), 0.f, 0.f)) * Rot(Eigen::Vector3f(0.f, 0.52f, 0.f));
  r[1] = Rot(Eigen::Vector3f(-0.6f, 0.f, 0.f));   // left hip forward
  r[2] = Rot(Eigen::Vector3f(0.5f, 0.f, 0.f));    // right hip back
  r[4] = Rot(Eigen::Vector3f(0.4f, 0.f, 0.f));    // knees bent
  r[5] = Rot(Eigen::Vector3f(0.7f, 0.f, 0.f));
  r[16] = Rot(Eigen::Vector3f(0.f, 0.f, -1.2f));  // arms down from the T-pose
  r[17] = Rot(Eigen::Vector3f(0.f, 0.f, 1.2f));
  r[18] = Rot(Eigen::Vector3f(0.f, -0.5f, 0.f));  // elbows bent
  r[19] = Rot(Eigen::Vector3f(0.f, 0.5f, 0.f));
  return r;
}

geometry::Points3f H36m(const body::RotationSet& pose) {
  const body::BodyModel& m = body::BodyModel::Builtin();
  body::BodyOutput out;
  EXPECT_TRUE(m.Forward(pose, nullptr, 0, &out).ok());
  auto j = m.Regress("h36m", out.vertices);
  EXPECT_TRUE(j.ok());
  return *j;
}

// The input of a prediction `pred` (rotations; joints from the mesh unless given) against TruthPose().
FailureInput Input(const body::RotationSet& pred, double iou = 0.9) {
  FailureInput in;
  in.truth_rotmat = TruthPose();
  const geometry::Points3f t = H36m(in.truth_rotmat);
  for (int k = 0; k < 17; ++k) {
    const int slot = body::kH36mToGt24[static_cast<size_t>(k)];
    in.truth_s24.block<1, 3>(slot, 0) = t.row(k) - t.row(body::kH36mPelvis);
    in.truth_s24(slot, 3) = 1.f;
  }
  in.pred_rotmat = pred;
  in.pred_joints_h36m = H36m(pred);
  in.mask_iou = iou;
  return in;
}

TEST(FailureClass, NamesRoundTripAndUnknownIsInvalidArgument) {
  for (int i = 0; i < kNumFailureClasses; ++i) {
    const auto c = static_cast<FailureClass>(i);
    auto back = FailureClassFromString(ToString(c));
    ASSERT_TRUE(back.ok());
    EXPECT_EQ(*back, c);
  }
  auto bad = FailureClassFromString("flip_yaw");
  EXPECT_EQ(bad.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("left_right_swap"), std::string::npos);
}

TEST(FailureClassOptions, DefaultsAreValidAndEachConstraintIsChecked) {
  EXPECT_TRUE(FailureClassOptions{}.Validate().ok());
  auto expect_bad = [](auto set, const char* field) {
    FailureClassOptions o;
    set(o);
    const base::Status s = o.Validate();
    EXPECT_EQ(s.code(), base::StatusCode::kInvalidArgument) << field;
    EXPECT_NE(s.message().find(field), std::string::npos) << s.message();
  };
  expect_bad([](auto& o) { o.turned_min_yaw_deg = 0; }, "turned_min_yaw_deg");
  expect_bad([](auto& o) { o.turned_min_yaw_deg = 181; }, "turned_min_yaw_deg");
  expect_bad([](auto& o) { o.swap_min_gain = 1.0; }, "swap_min_gain");
  expect_bad([](auto& o) { o.swap_min_mpjpe_mm = -1; }, "swap_min_mpjpe_mm");
  expect_bad([](auto& o) { o.collapse_max_articulation_ratio = 1.0; }, "collapse_max_articulation_ratio");
  expect_bad([](auto& o) { o.collapse_min_truth_articulation_deg = 0; }, "collapse_min_truth_articulation_deg");
  expect_bad([](auto& o) { o.collapse_min_mpjpe_mm = std::nan(""); }, "collapse_min_mpjpe_mm");
  expect_bad([](auto& o) { o.camera_max_iou = 0; }, "camera_max_iou");
  expect_bad([](auto& o) { o.camera_max_mpjpe_mm = 0; }, "camera_max_mpjpe_mm");
  expect_bad([](auto& o) { o.camera_max_rec_mm = -5; }, "camera_max_rec_mm");
}

TEST(ClassifyPrediction, TheTruthItselfIsNone) {
  const FailureClassification c = ClassifyPrediction(Input(TruthPose()), {});
  EXPECT_EQ(c.failure_class, FailureClass::kNone) << c.evidence.ToString();
  EXPECT_NEAR(c.evidence.mpjpe_mm, 0.0, 1e-3);
  EXPECT_NEAR(c.evidence.yaw_difference_deg, 0.0, 0.1);
  EXPECT_NEAR(c.evidence.pred_articulation_deg, c.evidence.truth_articulation_deg, 1e-3);
}

TEST(ClassifyPrediction, BodyTurnedBy180DegreesAboutItsVerticalAxisIsTurned) {
  body::RotationSet p = TruthPose();
  const Eigen::Vector3f up = p[0].col(1);
  p[0] = Rot(up * static_cast<float>(kPi * 175.0 / 180.0)) * p[0];
  const FailureClassification c = ClassifyPrediction(Input(p, /*iou=*/0.3), {});
  EXPECT_EQ(c.failure_class, FailureClass::kTurned) << c.evidence.ToString();
  EXPECT_NEAR(c.evidence.yaw_difference_deg, 175.0, 0.5);
}

TEST(ClassifyPrediction, NinetyDegreeTurnIsNotTurned) {
  body::RotationSet p = TruthPose();
  p[0] = Rot(p[0].col(1) * static_cast<float>(kPi / 2)) * p[0];
  const FailureClassification c = ClassifyPrediction(Input(p), {});
  EXPECT_NE(c.failure_class, FailureClass::kTurned);
  EXPECT_NEAR(c.evidence.yaw_difference_deg, 90.0, 0.5);
  FailureClassOptions lenient;
  lenient.turned_min_yaw_deg = 80.0;
  EXPECT_EQ(ClassifyPrediction(Input(p), lenient).failure_class, FailureClass::kTurned);
}

TEST(ClassifyPrediction, SwappedLegsAreALeftRightSwap) {
  FailureInput in = Input(TruthPose());
  for (const auto& [l, r] : {std::pair{1, 4}, std::pair{2, 5}, std::pair{3, 6}}) {
    const Eigen::RowVector3f tmp = in.pred_joints_h36m.row(l);
    in.pred_joints_h36m.row(l) = in.pred_joints_h36m.row(r);
    in.pred_joints_h36m.row(r) = tmp;
  }
  const FailureClassification c = ClassifyPrediction(in, {});
  EXPECT_EQ(c.failure_class, FailureClass::kLeftRightSwap) << c.evidence.ToString();
  EXPECT_GT(c.evidence.mpjpe_mm, 50.0);
  EXPECT_NEAR(c.evidence.swapped_mpjpe_mm, 0.0, 1e-3);
}

TEST(ClassifyPrediction, LimbsFoldedOntoTheReferencePoseAreCollapsed) {
  body::RotationSet p = TruthPose();
  for (int j : kArticulationJoints) p[static_cast<size_t>(j)] = Eigen::Matrix3f::Identity();  // the rest pose
  const FailureClassification c = ClassifyPrediction(Input(p), {});
  EXPECT_EQ(c.failure_class, FailureClass::kCollapsedPose) << c.evidence.ToString();
  EXPECT_NEAR(c.evidence.pred_articulation_deg, 0.0, 1e-2);
  EXPECT_GT(c.evidence.truth_articulation_deg, 12.0);
  // Relative to a reference equal to the truth, the truth has no articulation: collapse cannot be judged.
  FailureInput in = Input(p);
  in.reference = TruthPose();
  EXPECT_NE(ClassifyPrediction(in, {}).failure_class, FailureClass::kCollapsedPose);
}

TEST(ClassifyPrediction, LowIouWithAGoodPoseIsAMisplacedCamera) {
  EXPECT_EQ(ClassifyPrediction(Input(TruthPose(), 0.2), {}).failure_class, FailureClass::kMisplacedCamera);
  EXPECT_EQ(ClassifyPrediction(Input(TruthPose(), 0.8), {}).failure_class, FailureClass::kNone);
  EXPECT_EQ(ClassifyPrediction(Input(TruthPose(), std::nan("")), {}).failure_class, FailureClass::kNone);
}

TEST(ClassifyPrediction, NonFinitePredictionIsNoneWithNaNEvidence) {
  FailureInput in = Input(TruthPose(), 0.0);
  in.pred_joints_h36m.setConstant(std::nanf(""));
  const FailureClassification c = ClassifyPrediction(in, {});
  EXPECT_EQ(c.failure_class, FailureClass::kNone);
  EXPECT_TRUE(std::isnan(c.evidence.mpjpe_mm));
  in.pred_joints_h36m.resize(3, 3);
  EXPECT_THROW(ClassifyPrediction(in, {}), std::invalid_argument);
}

TEST(MeanPose, IsTheRotationItselfForCopiesAndIdentityForOpposites) {
  const body::RotationSet t = TruthPose();
  const body::RotationSet same = MeanPose({t, t, t});
  for (size_t j = 0; j < 24; ++j) EXPECT_TRUE(same[j].isApprox(t[j], 1e-5f)) << j;
  body::RotationSet a = body::IdentityRotations(), b = body::IdentityRotations();
  a[3] = Rot(Eigen::Vector3f(0.4f, 0.f, 0.f));
  b[3] = Rot(Eigen::Vector3f(-0.4f, 0.f, 0.f));
  EXPECT_TRUE(MeanPose({a, b})[3].isApprox(Eigen::Matrix3f::Identity(), 1e-5f));
  EXPECT_TRUE(MeanPose({})[7].isApprox(Eigen::Matrix3f::Identity()));
}

}  // namespace
}  // namespace posewatch::synth
