#include "posewatch/body/body_model.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <set>
#include <thread>

#include "body/tiny_model.h"
#include "posewatch/base/rng.h"
#include "posewatch/body/joint_sets.h"

namespace posewatch::body {
namespace {

using testing::TinyModel;
using testing::TinyModelData;

constexpr float kTol = 2e-6f;

Eigen::Vector3f Row(const geometry::Points3f& p, int i) { return p.row(i).transpose(); }

Eigen::Matrix3f Rot(double x, double y, double z) { return AxisAngleToMatrix(Eigen::Vector3d(x, y, z)).cast<float>(); }

// Descendant set of joint k in the SMPL tree (k included).
std::set<int> Descendants(int k) {
  std::set<int> d = {k};
  for (int j = k + 1; j < 24; ++j) {
    if (d.count(kSmplParents[static_cast<size_t>(j)])) d.insert(j);
  }
  return d;
}

TEST(BodyPart, ToStringAndFromStringRoundTrip) {
  for (int i = 0; i < kNumBodyParts; ++i) {
    const BodyPart p = static_cast<BodyPart>(i);
    base::StatusOr<BodyPart> back = BodyPartFromString(ToString(p));
    ASSERT_TRUE(back.ok());
    EXPECT_EQ(*back, p);
  }
  EXPECT_EQ(ToString(BodyPart::kLeftArm), "left_arm");
  EXPECT_EQ(BodyPartFromString("tail").status().code(), base::StatusCode::kInvalidArgument);
}

TEST(BodyModelForward, ZeroPoseAndZeroBetasReturnTheTemplate) {
  const BodyModel m = TinyModel();
  BodyOutput out;
  ASSERT_TRUE(m.Forward(IdentityRotations(), nullptr, 0, &out).ok());
  ASSERT_EQ(out.vertices.rows(), 50);
  // Exact up to the float round-off of the chain's (J_k - J_parent) + J_parent.
  EXPECT_LT((out.vertices - m.data().v_template).cwiseAbs().maxCoeff(), 1e-7f);
  for (int k = 0; k < 24; ++k) EXPECT_LT((Row(out.joints, k) - Row(m.data().v_template, k)).norm(), 1e-7f) << k;
}

TEST(BodyModelForward, GlobalRotationRotatesEveryVertexRigidlyAboutTheRoot) {
  const BodyModel m = TinyModel();
  RotationSet R = IdentityRotations();
  R[0] = Rot(0.3, -1.1, 2.0);
  BodyOutput out;
  ASSERT_TRUE(m.Forward(R, nullptr, 0, &out).ok());
  const Eigen::Vector3f J0 = Row(m.data().v_template, 0);
  for (int v = 0; v < m.num_vertices(); ++v) {
    const Eigen::Vector3f expected = R[0] * (Row(m.data().v_template, v) - J0) + J0;
    EXPECT_LT((Row(out.vertices, v) - expected).norm(), kTol) << v;
  }
  for (int k = 0; k < 24; ++k) {
    EXPECT_LT((Row(out.joints, k) - (R[0] * (Row(m.data().v_template, k) - J0) + J0)).norm(), kTol) << k;
  }
}

TEST(BodyModelForward, JointRotationMovesOnlyItsDescendantsBySkinningWeight) {
  const BodyModel m = TinyModel();
  const int kElbow = 18;  // descendants: 18, 20, 22
  const std::set<int> moved = Descendants(kElbow);
  ASSERT_EQ(moved, (std::set<int>{18, 20, 22}));
  RotationSet R = IdentityRotations();
  R[kElbow] = Rot(0.0, -1.3, 0.4);
  BodyOutput out;
  ASSERT_TRUE(m.Forward(R, nullptr, 0, &out).ok());
  const auto& vt = m.data().v_template;
  const Eigen::Vector3f Je = Row(vt, kElbow);
  for (int v = 0; v < m.num_vertices(); ++v) {
    const Eigen::Vector3f rest = Row(vt, v);
    const Eigen::Vector3f rigid = R[kElbow] * (rest - Je) + Je;
    double w_moved = 0.0;
    for (int k : moved) w_moved += m.data().weights(v, k);
    const Eigen::Vector3f expected = static_cast<float>(1.0 - w_moved) * rest + static_cast<float>(w_moved) * rigid;
    EXPECT_LT((Row(out.vertices, v) - expected).norm(), kTol) << "vertex " << v;
    if (w_moved == 0.0) EXPECT_LT((Row(out.vertices, v) - rest).norm(), 1e-7f) << "vertex " << v << " must not move";
  }
  // Vertex 48 is half on the (unmoved) shoulder and half on the elbow: exactly halfway.
  EXPECT_LT((Row(out.vertices, 48) - 0.5f * (Row(vt, 48) + (R[kElbow] * (Row(vt, 48) - Je) + Je))).norm(), kTol);
  for (int k = 0; k < 24; ++k) {
    const Eigen::Vector3f expected = moved.count(k) ? Eigen::Vector3f(R[kElbow] * (Row(vt, k) - Je) + Je) : Row(vt, k);
    EXPECT_LT((Row(out.joints, k) - expected).norm(), kTol) << "joint " << k;
  }
}

TEST(BodyModelForward, ChainedRotationsComposeAlongTheKinematicTree) {
  const BodyModel m = TinyModel();
  RotationSet R = IdentityRotations();
  R[16] = Rot(0.2, 0.1, -1.0);  // left shoulder
  R[18] = Rot(0.0, -0.9, 0.0);  // left elbow
  BodyOutput out;
  ASSERT_TRUE(m.Forward(R, nullptr, 0, &out).ok());
  const auto& vt = m.data().v_template;
  const Eigen::Vector3f Js = Row(vt, 16), Je = Row(vt, 18);
  // A vertex skinned to the wrist (20) follows elbow then shoulder.
  for (int v : {20, 24 + 20}) {
    const Eigen::Vector3f expected = R[16] * (R[18] * (Row(vt, v) - Je) + Je - Js) + Js;
    EXPECT_LT((Row(out.vertices, v) - expected).norm(), kTol) << v;
  }
}

TEST(BodyModelForward, BetasAddTheirBlendShapesAndMoveTheJoints) {
  const BodyModel m = TinyModel();
  const float betas[2] = {2.0f, -1.5f};
  BodyOutput out;
  ASSERT_TRUE(m.Forward(IdentityRotations(), betas, 2, &out).ok());
  const auto& d = m.data();
  for (int v = 0; v < m.num_vertices(); ++v) {
    for (int c = 0; c < 3; ++c) {
      const float expected = d.v_template(v, c) + 2.0f * d.shapedirs(3 * v + c, 0) - 1.5f * d.shapedirs(3 * v + c, 1);
      EXPECT_NEAR(out.vertices(v, c), expected, kTol);
    }
  }
  // J = J_regressor * v_shaped; J_regressor is the identity on vertices 0..23.
  for (int k = 0; k < 24; ++k) EXPECT_LT((Row(out.joints, k) - Row(out.vertices, k)).norm(), kTol);
  // Fewer betas than the model has: the rest are zero.
  BodyOutput one;
  ASSERT_TRUE(m.Forward(IdentityRotations(), betas, 1, &one).ok());
  EXPECT_NEAR(one.vertices(7, 1), d.v_template(7, 1) + 0.2f, kTol);
  const geometry::Points3f shaped = m.ShapedVertices(betas, 2);
  EXPECT_LT((shaped - out.vertices).cwiseAbs().maxCoeff(), kTol);
  EXPECT_LT((m.RestJoints(betas, 2) - out.joints).cwiseAbs().maxCoeff(), kTol);
  EXPECT_LT((m.RegressKinematicJoints(shaped) - out.joints).cwiseAbs().maxCoeff(), kTol);
}

TEST(BodyModelForward, ShapeAndGlobalRotationRotateAboutTheShapedRoot) {
  const BodyModel m = TinyModel();
  const float betas[1] = {1.0f};  // everything 0.1 m up
  RotationSet R = IdentityRotations();
  R[0] = Rot(0.0, 0.0, 0.5 * M_PI);
  BodyOutput out;
  ASSERT_TRUE(m.Forward(R, betas, 1, &out).ok());
  const Eigen::Vector3f up(0.f, 0.1f, 0.f);
  const Eigen::Vector3f J0 = Row(m.data().v_template, 0) + up;
  for (int v = 0; v < m.num_vertices(); ++v) {
    const Eigen::Vector3f expected = R[0] * (Row(m.data().v_template, v) + up - J0) + J0;
    EXPECT_LT((Row(out.vertices, v) - expected).norm(), kTol) << v;
  }
}

TEST(BodyModelForward, PoseBlendShapesAddPosedirsTimesRotationMinusIdentity) {
  BodyModelData d = TinyModelData();
  d.posedirs = geometry::MatrixXfR::Zero(3 * 50, kNumPoseFeatures);
  // Feature of joint 5 (right knee), entry (1,2) of R - I, drives vertex 0 (on the root, unrotated) along x.
  const int feature = 9 * (5 - 1) + 3 * 1 + 2;
  d.posedirs(3 * 0 + 0, feature) = 0.5f;
  base::StatusOr<BodyModel> m = BodyModel::FromData(d);
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_FALSE(m->posedirs_are_zero());
  RotationSet R = IdentityRotations();
  R[5] = Rot(0.7, 0.0, 0.0);
  BodyOutput out;
  ASSERT_TRUE(m->Forward(R, nullptr, 0, &out).ok());
  EXPECT_NEAR(out.vertices(0, 0), d.v_template(0, 0) + 0.5f * R[5](1, 2), kTol);
  EXPECT_NEAR(out.vertices(0, 1), d.v_template(0, 1), kTol);
  // At the rest pose the feature is zero, whatever posedirs holds.
  ASSERT_TRUE(m->Forward(IdentityRotations(), nullptr, 0, &out).ok());
  EXPECT_LT((out.vertices - d.v_template).cwiseAbs().maxCoeff(), 1e-7f);
}

TEST(BodyModelForward, ZeroPosedirsAreDetectedAtLoad) {
  BodyModelData d = TinyModelData();
  d.posedirs = geometry::MatrixXfR::Zero(3 * 50, kNumPoseFeatures);
  base::StatusOr<BodyModel> m = BodyModel::FromData(d);
  ASSERT_TRUE(m.ok());
  EXPECT_TRUE(m->posedirs_are_zero());
  EXPECT_TRUE(TinyModel().posedirs_are_zero());
}

TEST(BodyModelForward, OutputBuffersAreReusedWithoutReallocation) {
  const BodyModel m = TinyModel();
  BodyOutput out;
  ASSERT_TRUE(m.Forward(IdentityRotations(), nullptr, 0, &out).ok());
  const float* v = out.vertices.data();
  const float* j = out.joints.data();
  RotationSet R = IdentityRotations();
  R[3] = Rot(0.1, 0.2, 0.3);
  ASSERT_TRUE(m.Forward(R, nullptr, 0, &out).ok());
  EXPECT_EQ(out.vertices.data(), v);
  EXPECT_EQ(out.joints.data(), j);
}

TEST(BodyModelForward, RejectsTooManyBetasNonFiniteInputAndNullOutput) {
  const BodyModel m = TinyModel();
  BodyOutput out;
  const float betas[3] = {0.f, 0.f, 0.f};
  EXPECT_EQ(m.Forward(IdentityRotations(), betas, 3, &out).code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(m.Forward(IdentityRotations(), betas, -1, &out).code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(m.Forward(IdentityRotations(), nullptr, 2, &out).code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(m.Forward(IdentityRotations(), nullptr, 0, nullptr).code(), base::StatusCode::kInvalidArgument);
  const float nan_betas[2] = {0.f, std::numeric_limits<float>::quiet_NaN()};
  EXPECT_EQ(m.Forward(IdentityRotations(), nan_betas, 2, &out).code(), base::StatusCode::kInvalidArgument);
  RotationSet R = IdentityRotations();
  R[7](1, 1) = std::numeric_limits<float>::infinity();
  const base::Status s = m.Forward(R, nullptr, 0, &out);
  EXPECT_EQ(s.code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("joint 7"), std::string::npos) << s.message();
}

TEST(BodyModelForward, ForwardAxisAngleMatchesForwardAndChecksItsInput) {
  const BodyModel m = TinyModel();
  base::Rng rng(11);
  std::vector<float> pose(72);
  for (float& p : pose) p = static_cast<float>(rng.Uniform(-0.8, 0.8));
  base::StatusOr<BodyOutput> a = m.ForwardAxisAngle(pose, {0.3f});
  ASSERT_TRUE(a.ok());
  BodyOutput b;
  const float beta = 0.3f;
  ASSERT_TRUE(m.Forward(PoseToRotations(pose.data()), &beta, 1, &b).ok());
  EXPECT_EQ(a->vertices, b.vertices);
  EXPECT_EQ(m.ForwardAxisAngle(std::vector<float>(69, 0.f), {}).status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(m.ForwardAxisAngle(pose, {0.f, 0.f, 0.f}).status().code(), base::StatusCode::kInvalidArgument);
  pose[10] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(m.ForwardAxisAngle(pose, {}).status().code(), base::StatusCode::kInvalidArgument);
}

TEST(BodyModelForward, ForwardBatchMatchesForwardPerSampleWithAndWithoutPosedirs) {
  BodyModelData d = TinyModelData();
  base::Rng rng(12);
  d.posedirs.resize(3 * 50, kNumPoseFeatures);
  for (int64_t i = 0; i < d.posedirs.size(); ++i) d.posedirs.data()[i] = static_cast<float>(rng.Normal(0.0, 0.01));
  const BodyModel dense = BodyModel::FromData(d).value();
  const BodyModel sparse = TinyModel();
  const int n = 37;  // more than two blocks of 16
  std::vector<RotationSet> R(n);
  std::vector<float> betas(2 * n);
  for (int i = 0; i < n; ++i) {
    std::vector<float> pose(72);
    for (float& p : pose) p = static_cast<float>(rng.Uniform(-1.0, 1.0));
    R[static_cast<size_t>(i)] = PoseToRotations(pose.data());
    betas[static_cast<size_t>(2 * i)] = static_cast<float>(rng.Normal());
    betas[static_cast<size_t>(2 * i + 1)] = static_cast<float>(rng.Normal());
  }
  for (const BodyModel* m : {&dense, &sparse}) {
    std::vector<BodyOutput> batch(n);
    ASSERT_TRUE(m->ForwardBatch(R.data(), n, betas.data(), 2, batch.data()).ok());
    for (int i = 0; i < n; ++i) {
      BodyOutput one;
      ASSERT_TRUE(m->Forward(R[static_cast<size_t>(i)], betas.data() + 2 * i, 2, &one).ok());
      if (m->posedirs_are_zero()) {
        EXPECT_EQ(batch[static_cast<size_t>(i)].vertices, one.vertices) << i;
      } else {
        EXPECT_LT((batch[static_cast<size_t>(i)].vertices - one.vertices).cwiseAbs().maxCoeff(), 1e-6f) << i;
      }
      EXPECT_EQ(batch[static_cast<size_t>(i)].joints, one.joints) << i;
    }
  }
}

TEST(BodyModelForward, ForwardBatchRejectsAnInvalidSampleBeforeWritingAnything) {
  const BodyModel m = TinyModel();
  std::vector<RotationSet> R(5, IdentityRotations());
  R[3][2](0, 0) = std::numeric_limits<float>::quiet_NaN();
  std::vector<BodyOutput> outs(5);
  const base::Status s = m.ForwardBatch(R.data(), 5, nullptr, 0, outs.data());
  EXPECT_EQ(s.code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("sample 3"), std::string::npos) << s.message();
  EXPECT_EQ(outs[0].vertices.rows(), 0) << "nothing written";
  EXPECT_TRUE(m.ForwardBatch(nullptr, 0, nullptr, 0, nullptr).ok());
  EXPECT_EQ(m.ForwardBatch(R.data(), -1, nullptr, 0, outs.data()).code(), base::StatusCode::kInvalidArgument);
}

TEST(BodyModelRegress, AppliesTheNamedRegressorAndReportsUnknownNames) {
  BodyModel m = TinyModel();
  ASSERT_TRUE(m.HasRegressor("pair"));
  EXPECT_EQ(m.RegressorNames(), std::vector<std::string>{"pair"});
  const geometry::Points3f& vt = m.data().v_template;
  base::StatusOr<geometry::Points3f> j = m.Regress("pair", vt);
  ASSERT_TRUE(j.ok());
  ASSERT_EQ(j->rows(), 2);
  EXPECT_LT((Row(*j, 0) - 0.5f * (Row(vt, 24) + Row(vt, 25))).norm(), kTol);
  EXPECT_EQ(Row(*j, 1), Row(vt, 49));
  base::StatusOr<geometry::Points3f> missing = m.Regress("h36m", vt);
  EXPECT_EQ(missing.status().code(), base::StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("pair"), std::string::npos) << "should list the known regressors";
  EXPECT_EQ(m.Regress("pair", geometry::Points3f::Zero(3, 3)).status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_THROW(m.regressor("h36m"), std::out_of_range);
}

TEST(BodyModelRegress, AddRegressorChecksTheWidth) {
  BodyModel m = TinyModel();
  EXPECT_EQ(m.AddRegressor("bad", geometry::MatrixXfR::Zero(3, 49)).code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(m.AddRegressor("", geometry::MatrixXfR::Zero(3, 50)).code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(m.AddRegressor("empty", geometry::MatrixXfR::Zero(0, 50)).code(), base::StatusCode::kInvalidArgument);
  geometry::MatrixXfR r = geometry::MatrixXfR::Zero(1, 50);
  r(0, 3) = 1.f;
  ASSERT_TRUE(m.AddRegressor("three", r).ok());
  base::StatusOr<geometry::Points3f> j = m.Regress("three", m.data().v_template);
  ASSERT_TRUE(j.ok());
  EXPECT_EQ(Row(*j, 0), Row(m.data().v_template, 3));
}

// ---- Validation: every check has its own case and code.
struct Violation {
  const char* name;
  void (*mutate)(BodyModelData&);
  const char* field;
};

class BodyModelValidation : public ::testing::TestWithParam<Violation> {};

TEST_P(BodyModelValidation, RejectsTheViolationWithInvalidArgumentNamingTheField) {
  BodyModelData d = TinyModelData();
  GetParam().mutate(d);
  base::StatusOr<BodyModel> m = BodyModel::FromData(d);
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(m.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(m.status().message().find(GetParam().field), std::string::npos) << m.status().message();
}

INSTANTIATE_TEST_SUITE_P(
    AllChecks, BodyModelValidation,
    ::testing::Values(
        Violation{"EmptyTemplate", [](BodyModelData& d) { d.v_template.resize(0, 3); }, "v_template"},
        Violation{"NanTemplate", [](BodyModelData& d) { d.v_template(3, 1) = NAN; }, "v_template"},
        Violation{"ShapedirsRows", [](BodyModelData& d) { d.shapedirs = geometry::MatrixXfR::Zero(149, 2); }, "shapedirs"},
        Violation{"PosedirsCols", [](BodyModelData& d) { d.posedirs = geometry::MatrixXfR::Zero(150, 206); }, "posedirs"},
        Violation{"RegressorRows", [](BodyModelData& d) { d.j_regressor = geometry::MatrixXfR::Zero(23, 50); }, "J_regressor"},
        Violation{"WeightsCols", [](BodyModelData& d) { d.weights = geometry::MatrixXfR::Zero(50, 23); }, "weights"},
        Violation{"WeightsSum", [](BodyModelData& d) { d.weights(10, 10) = 0.9f; }, "weights"},
        Violation{"RootParent", [](BodyModelData& d) { d.parents[0] = 0; }, "kintree_table"},
        Violation{"ParentAfterChild", [](BodyModelData& d) { d.parents[4] = 7; }, "kintree_table"},
        Violation{"FaceIndex", [](BodyModelData& d) { d.faces(5, 2) = 50; }, "'f'"},
        Violation{"NegativeFaceIndex", [](BodyModelData& d) { d.faces(0, 0) = -1; }, "'f'"},
        Violation{"NoFaces", [](BodyModelData& d) { d.faces.resize(0, 3); }, "'f'"},
        Violation{"ExtraRegressorWidth", [](BodyModelData& d) { d.regressors["h36m"] = geometry::MatrixXfR::Zero(17, 49); },
                  "J_regressor_h36m"},
        Violation{"FacePartsLength", [](BodyModelData& d) { d.face_parts.assign(47, 0); }, "face_parts"},
        Violation{"FacePartsValue", [](BodyModelData& d) { d.face_parts.assign(48, 6); }, "face_parts"},
        Violation{"ShapeNamesLength", [](BodyModelData& d) { d.shape_component_names = {"a"}; },
                  "shape_component_names"}),
    [](const ::testing::TestParamInfo<Violation>& info) { return std::string(info.param.name); });

TEST(BodyModelValidation, AcceptsTheTinyModelAndEmptyOptionalFields) {
  BodyModelData d = TinyModelData();
  d.regressors.clear();
  d.shapedirs.resize(0, 0);  // no shape components at all
  base::StatusOr<BodyModel> m = BodyModel::FromData(d);
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_EQ(m->num_betas(), 0);
  BodyOutput out;
  EXPECT_TRUE(m->Forward(IdentityRotations(), nullptr, 0, &out).ok());
}

TEST(BodyModel, ConstMethodsAreSafeToCallFromManyThreads) {
  const BodyModel m = TinyModel();
  RotationSet R = IdentityRotations();
  R[9] = Rot(0.4, 0.1, -0.2);
  BodyOutput reference;
  ASSERT_TRUE(m.Forward(R, nullptr, 0, &reference).ok());
  std::vector<BodyOutput> outs(8);
  std::vector<std::thread> threads;
  for (size_t t = 0; t < outs.size(); ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < 200; ++i) m.Forward(R, nullptr, 0, &outs[t]).IgnoreError();
    });
  }
  for (auto& th : threads) th.join();
  for (const BodyOutput& o : outs) EXPECT_EQ(o.vertices, reference.vertices);
}

}  // namespace
}  // namespace posewatch::body
