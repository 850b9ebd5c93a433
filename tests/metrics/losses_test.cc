#include "posewatch/metrics/losses.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <vector>

#include "geometry/procrustes_fixture.h"
#include "posewatch/base/rng.h"
#include "posewatch/body/joint_sets.h"

namespace posewatch::metrics {
namespace {

using geometry::Points3d;
using geometry::Points3f;

Points3d RandomCloud(base::Rng& rng, int n) {
  Points3d P(n, 3);
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) P(i, k) = rng.Normal(0.0, 0.3);
  }
  return P;
}

// Ground truth S [24,4] with the 14 evaluation joints set from `j14` (confidence 1), other slots zero.
GtJoints24 MakeGt(const Points3d& j14) {
  GtJoints24 gt = GtJoints24::Zero();
  for (int j = 0; j < 14; ++j) {
    gt.row(body::kGt24ToJ14[j]) << float(j14(j, 0)), float(j14(j, 1)), float(j14(j, 2)), 1.0f;
  }
  return gt;
}

// H36M-17 prediction whose evaluation joints, after pelvis-centring, equal `j14`; pelvis placed at `pelvis`.
Points3f MakePred(const Points3d& j14, const Eigen::Vector3d& pelvis) {
  Points3f pred = Points3f::Constant(17, 3, 9.0f);  // unused joints hold junk
  pred.row(body::kH36mPelvis) = pelvis.transpose().cast<float>();
  for (int j = 0; j < 14; ++j) {
    pred.row(body::kH36mToJ14[j]) = (j14.row(j) + pelvis.transpose()).cast<float>();
  }
  return pred;
}

TEST(MpjpeMm, ConstantOffsetGivesItsLength) {
  base::Rng rng(1);
  const Points3d gt = RandomCloud(rng, 14);
  Points3d pred = gt;
  pred.col(0).array() += 0.03;
  pred.col(2).array() -= 0.04;
  EXPECT_NEAR(MpjpeMm(pred, gt), 50.0, 1e-9);
  EXPECT_TRUE(std::isnan(MpjpeMm(Points3d(0, 3), Points3d(0, 3))));
  EXPECT_THROW(MpjpeMm(Points3d(3, 3), Points3d(4, 3)), std::invalid_argument);
}

TEST(ReconstructionErrorMm, SimilarityCopyHasLargeMpjpeAndZeroRec) {
  base::Rng rng(2);
  const Points3d gt = RandomCloud(rng, 14);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  Points3d pred(14, 3);
  for (int i = 0; i < 14; ++i) pred.row(i) = (1.3 * R * gt.row(i).transpose() + Eigen::Vector3d(0.1, -0.2, 0.05)).transpose();
  EXPECT_GT(MpjpeMm(pred, gt), 50.0);
  EXPECT_LT(ReconstructionErrorMm(pred, gt), 1e-9);
}

TEST(ReconstructionErrorMm, MatchesIndependentNumpyReference) {
  const auto cases = testing::LoadProcrustesCases();
  ASSERT_EQ(cases.size(), 6u) << "tests/fixtures/metrics/procrustes_reference.txt missing or malformed";
  for (const auto& c : cases) {
    EXPECT_NEAR(ReconstructionErrorMm(c.P, c.G), c.rec_mm, 1e-9);
    EXPECT_NEAR(MpjpeMm(c.P, c.G), c.mpjpe_mm, 1e-9);
  }
  EXPECT_LT(cases[0].rec_mm, 1e-9);  // the exact-copy case really is exact
  EXPECT_GT(cases[1].rec_mm, 10.0);  // the mirrored case cannot be fixed by a rotation
}

TEST(ComputeJointLosses, PelvisCentresThePredictionAndSelectsTheEvaluationJoints) {
  base::Rng rng(3);
  const Points3d j14 = RandomCloud(rng, 14);
  const GtJoints24 gt = MakeGt(j14);
  // Perfect up to pelvis translation: zero error whatever the pelvis position.
  const JointLosses perfect = ComputeJointLosses(MakePred(j14, {0.5, -0.3, 4.0}), gt);
  EXPECT_EQ(perfect.joints_used, 14);
  EXPECT_TRUE(perfect.has_ground_truth());
  EXPECT_NEAR(perfect.mpjpe_mm, 0.0, 1e-3);  // float32 storage of the inputs
  EXPECT_NEAR(perfect.rec_mm, 0.0, 1e-3);
  // A 20 mm shift of the evaluation joints relative to the pelvis.
  Points3d shifted = j14;
  shifted.col(1).array() += 0.02;
  const JointLosses off = ComputeJointLosses(MakePred(shifted, {0.0, 0.0, 3.0}), gt);
  EXPECT_NEAR(off.mpjpe_mm, 20.0, 1e-3);
  EXPECT_NEAR(off.rec_mm, 0.0, 1e-3);  // a translation is removed by the alignment
}

TEST(ComputeJointLosses, UsesTheH36mHeadSlotNotTheLspHeadTop) {
  base::Rng rng(4);
  const Points3d j14 = RandomCloud(rng, 14);
  GtJoints24 gt = MakeGt(j14);
  gt.row(13) << 5.0f, 5.0f, 5.0f, 1.0f;  // LSP head top: must be ignored
  EXPECT_NEAR(ComputeJointLosses(MakePred(j14, {0, 0, 0}), gt).mpjpe_mm, 0.0, 1e-3);
}

TEST(ComputeJointLosses, ConfidenceZeroJointsAreExcluded) {
  base::Rng rng(5);
  const Points3d j14 = RandomCloud(rng, 14);
  GtJoints24 gt = MakeGt(j14);
  Points3d pred = j14;
  pred.row(4) += Eigen::RowVector3d(1.0, 0, 0);  // a 1 m error on evaluation joint 4 ...
  gt(body::kGt24ToJ14[4], 3) = 0.0f;             // ... whose ground truth is missing
  gt(body::kGt24ToJ14[9], 3) = 0.0f;
  const JointLosses l = ComputeJointLosses(MakePred(pred, {0, 0, 0}), gt);
  EXPECT_EQ(l.joints_used, 12);
  EXPECT_NEAR(l.mpjpe_mm, 0.0, 1e-3);
  // With joint 4 present (13 used) the same prediction has 1000/13 mm MPJPE.
  gt(body::kGt24ToJ14[4], 3) = 1.0f;
  EXPECT_NEAR(ComputeJointLosses(MakePred(pred, {0, 0, 0}), gt).mpjpe_mm, 1000.0 / 13.0, 1e-2);
}

TEST(ComputeJointLosses, MissingGroundTruthGivesNaNNotZero) {
  base::Rng rng(6);
  const Points3d j14 = RandomCloud(rng, 14);
  const JointLosses none = ComputeJointLosses(MakePred(j14, {0, 0, 0}), GtJoints24::Zero());
  EXPECT_EQ(none.joints_used, 0);
  EXPECT_FALSE(none.has_ground_truth());
  EXPECT_TRUE(std::isnan(none.mpjpe_mm));
  EXPECT_TRUE(std::isnan(none.rec_mm));
  // Two joints: MPJPE defined, REC (a similarity on 2 points) not.
  GtJoints24 two = GtJoints24::Zero();
  two.row(body::kGt24ToJ14[0]) << 0.1f, 0.2f, 0.3f, 1.0f;
  two.row(body::kGt24ToJ14[1]) << -0.1f, 0.2f, 0.3f, 1.0f;
  const JointLosses l = ComputeJointLosses(MakePred(j14, {0, 0, 0}), two);
  EXPECT_EQ(l.joints_used, 2);
  EXPECT_FALSE(std::isnan(l.mpjpe_mm));
  EXPECT_TRUE(std::isnan(l.rec_mm));
}

TEST(ComputeJointLosses, NonFinitePredictionGivesNaN) {
  base::Rng rng(7);
  const Points3d j14 = RandomCloud(rng, 14);
  Points3f pred = MakePred(j14, {0, 0, 0});
  pred(body::kH36mToJ14[2], 0) = NAN;
  const JointLosses l = ComputeJointLosses(pred, MakeGt(j14));
  EXPECT_EQ(l.joints_used, 14);
  EXPECT_TRUE(std::isnan(l.mpjpe_mm));
  EXPECT_TRUE(std::isnan(l.rec_mm));
}

TEST(ComputeJointLosses, ThrowsOnWrongJointCount) {
  EXPECT_THROW(ComputeJointLosses(Points3f::Zero(24, 3), GtJoints24::Zero()), std::invalid_argument);
}

TEST(ShapeErrorMm, MeanVertexDistanceWithoutAlignment) {
  Points3f gt(3, 3), pred(3, 3);
  gt << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  pred = gt;
  pred(0, 0) += 0.003f;  // 3 mm
  pred(1, 1) += 0.004f;  // 4 mm
  pred(2, 2) -= 0.005f;  // 5 mm
  EXPECT_NEAR(ShapeErrorMm(pred, gt), 4.0, 1e-4);
  Points3f moved = gt;
  moved.col(2).array() += 0.1f;  // a pure translation is an error (no alignment)
  EXPECT_NEAR(ShapeErrorMm(moved, gt), 100.0, 1e-3);
  EXPECT_TRUE(std::isnan(ShapeErrorMm(Points3f(0, 3), Points3f(0, 3))));
  EXPECT_THROW(ShapeErrorMm(Points3f(2, 3), Points3f(3, 3)), std::invalid_argument);
}

TEST(MaskIoU, HandCases) {
  const std::vector<uint8_t> a = {1, 1, 0, 0, 255, 0};
  const std::vector<uint8_t> b = {1, 0, 7, 0, 0, 0};  // any nonzero value is "person"
  EXPECT_NEAR(MaskIoU(a.data(), b.data(), 6), 1.0 / 4.0, 1e-12);  // |A∩B| = 1, |A∪B| = 4
  EXPECT_NEAR(MaskDice(a.data(), b.data(), 6), 2.0 / 5.0, 1e-12);  // 2 * 1 / (3 + 2)
  EXPECT_DOUBLE_EQ(MaskIoU(a.data(), a.data(), 6), 1.0);
  EXPECT_DOUBLE_EQ(MaskDice(a.data(), a.data(), 6), 1.0);
  const std::vector<uint8_t> empty(6, 0);
  EXPECT_DOUBLE_EQ(MaskIoU(a.data(), empty.data(), 6), 0.0);
  EXPECT_DOUBLE_EQ(MaskDice(empty.data(), a.data(), 6), 0.0);
}

TEST(MaskIoU, BothEmptyIsNaN) {
  const std::vector<uint8_t> empty(10, 0);
  EXPECT_TRUE(std::isnan(MaskIoU(empty.data(), empty.data(), 10)));
  EXPECT_TRUE(std::isnan(MaskDice(empty.data(), empty.data(), 10)));
  EXPECT_TRUE(std::isnan(MaskIoU(empty.data(), empty.data(), 0)));
}

TEST(MaskConfusion, DatasetAccuracyAndMeanF1SumOverImages) {
  MaskConfusion c;
  const std::vector<uint8_t> p1 = {1, 1, 0, 0}, g1 = {1, 0, 1, 0};  // tp 1, fp 1, fn 1, tn 1
  const std::vector<uint8_t> p2 = {1, 1, 1, 0, 0, 0}, g2 = {1, 1, 1, 1, 0, 0};  // tp 3, fn 1, tn 2
  c.Add(p1.data(), g1.data(), 4);
  c.Add(p2.data(), g2.data(), 6);
  EXPECT_EQ(c.tp, 4);
  EXPECT_EQ(c.fp, 1);
  EXPECT_EQ(c.fn, 2);
  EXPECT_EQ(c.tn, 3);
  EXPECT_EQ(c.total(), 10);
  EXPECT_DOUBLE_EQ(c.Accuracy(), 7.0 / 10.0);
  EXPECT_DOUBLE_EQ(c.PersonF1(), 8.0 / 11.0);      // 2*4 / (8 + 1 + 2)
  EXPECT_DOUBLE_EQ(c.BackgroundF1(), 6.0 / 9.0);   // 2*3 / (6 + 2 + 1)
  EXPECT_DOUBLE_EQ(c.MeanF1(), 0.5 * (8.0 / 11.0 + 6.0 / 9.0));
  MaskConfusion d;
  d.Merge(c);
  d.Merge(c);
  EXPECT_EQ(d.tp, 8);
  EXPECT_DOUBLE_EQ(d.MeanF1(), c.MeanF1());
}

TEST(MaskConfusion, EmptyCountsAreNaN) {
  MaskConfusion c;
  EXPECT_TRUE(std::isnan(c.Accuracy()));
  EXPECT_TRUE(std::isnan(c.MeanF1()));
  const std::vector<uint8_t> z(5, 0);
  c.Add(z.data(), z.data(), 5);  // no person anywhere: person F1 undefined
  EXPECT_DOUBLE_EQ(c.Accuracy(), 1.0);
  EXPECT_DOUBLE_EQ(c.BackgroundF1(), 1.0);
  EXPECT_TRUE(std::isnan(c.PersonF1()));
  EXPECT_TRUE(std::isnan(c.MeanF1()));
}

}  // namespace
}  // namespace posewatch::metrics
