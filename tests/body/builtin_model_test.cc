// The built-in posewatch-body model: determinism, topology, weights, regressors, shape space, frame.
#include "posewatch/body/builtin_model.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "body/tiny_model.h"
#include "posewatch/base/file.h"
#include "posewatch/base/rng.h"
#include "posewatch/body/joint_sets.h"
#include "posewatch/body/mesh_topology.h"
#include "posewatch/body/poses.h"

namespace posewatch::body {
namespace {

const BodyModel& Model() { return BodyModel::Builtin(); }

float Height(const geometry::Points3f& v) { return v.col(1).maxCoeff() - v.col(1).minCoeff(); }

TEST(BuiltinModelOptions, DefaultsAreValidAndEachRangeIsChecked) {
  EXPECT_TRUE(BuiltinModelOptions{}.Validate().ok());
  BuiltinModelOptions o;
  o.grid_spacing_m = 0.005;
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
  o.grid_spacing_m = 0.2;
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
  o = {};
  o.grid_spacing_m = std::nan("");
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
  o = {};
  o.relax_iterations = -1;
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
  o.relax_iterations = 101;
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
  o = {};
  o.weight_diffusion_iterations = -1;
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
  o.weight_diffusion_iterations = 501;
  const base::Status s = o.Validate();
  EXPECT_EQ(s.code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("weight_diffusion_iterations"), std::string::npos);
  EXPECT_EQ(GenerateBuiltinModelData(o).status().code(), base::StatusCode::kInvalidArgument);
}

TEST(BuiltinModel, GeneratorIsDeterministicAndExportWritesTheSameBytesTwice) {
  const BodyModelData a = GenerateBuiltinModelData().value();
  const BodyModelData& b = Model().data();
  EXPECT_EQ(a.v_template, b.v_template);
  EXPECT_EQ(a.shapedirs, b.shapedirs);
  EXPECT_EQ(a.weights, b.weights);
  EXPECT_EQ(a.j_regressor, b.j_regressor);
  EXPECT_EQ(a.faces, b.faces);
  EXPECT_EQ(a.face_parts, b.face_parts);
  const std::string p1 = testing::TempPath("one.npz"), p2 = testing::TempPath("two.npz");
  ASSERT_TRUE(BodyModel::FromData(a).value().SaveNpz(p1).ok());
  ASSERT_TRUE(Model().SaveNpz(p2).ok());
  EXPECT_EQ(base::ReadFileToString(p1).value(), base::ReadFileToString(p2).value());
}

TEST(BuiltinModel, ExportedFileLoadsBackAsTheSameModel) {
  const std::string path = testing::TempPath("builtin.npz");
  ASSERT_TRUE(Model().SaveNpz(path).ok());
  base::StatusOr<BodyModel> m = BodyModel::Load(path);
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_EQ(m->name(), kBuiltinModelName);
  EXPECT_EQ(m->data().v_template, Model().data().v_template);
  EXPECT_EQ(m->data().shapedirs, Model().data().shapedirs);
  EXPECT_EQ(m->RegressorNames(), (std::vector<std::string>{"h36m", "lsp14"}));
  EXPECT_EQ(m->data().shape_component_names, Model().data().shape_component_names);
  base::StatusOr<BodyModel> b = BodyModel::Load("builtin");
  ASSERT_TRUE(b.ok());
  EXPECT_EQ(b->data().faces, Model().faces());
  EXPECT_EQ(&BodyModel::Builtin(), &Model()) << "Builtin() is one shared instance";
}

TEST(BuiltinModel, HasSmplLayoutSizesAndMetadata) {
  const BodyModel& m = Model();
  EXPECT_GE(m.num_vertices(), 2000);
  EXPECT_LE(m.num_vertices(), 7000);
  EXPECT_EQ(m.num_betas(), kBuiltinNumBetas);
  EXPECT_EQ(m.data().parents, kSmplParents);
  EXPECT_TRUE(m.posedirs_are_zero());
  ASSERT_EQ(m.data().shape_component_names.size(), 10u);
  for (int k = 0; k < 10; ++k) EXPECT_EQ(m.data().shape_component_names[static_cast<size_t>(k)], kBuiltinShapeComponents[static_cast<size_t>(k)].name);
  EXPECT_EQ(m.regressor("h36m").rows(), kNumH36mJoints);
  EXPECT_EQ(m.regressor("lsp14").rows(), kNumLspJoints);
  ASSERT_EQ(static_cast<int>(m.data().face_parts.size()), m.num_faces());
}

TEST(BuiltinModel, SurfaceIsOneClosedConsistentlyOrientedGenusZeroManifold) {
  const MeshTopology t = AnalyzeTopology(Model().faces(), Model().num_vertices());
  EXPECT_TRUE(t.IsTopologicalSphere()) << t.Summary();
  EXPECT_EQ(t.num_boundary_edges, 0);
  EXPECT_EQ(t.num_nonmanifold_edges, 0);
  EXPECT_EQ(t.num_misoriented_edges, 0);
  EXPECT_EQ(t.num_components, 1);
  EXPECT_EQ(t.euler_characteristic, 2);
  // Outward orientation (counter-clockwise from outside) gives a positive volume, that of an adult (~60 l).
  const double volume = SignedVolume(Model().data().v_template, Model().faces());
  EXPECT_GT(volume, 0.05);
  EXPECT_LT(volume, 0.08);
}

TEST(BuiltinModel, SurfaceStaysClosedAtOtherGridSpacings) {
  for (double h : {0.018, 0.025}) {
    BuiltinModelOptions o;
    o.grid_spacing_m = h;
    base::StatusOr<BodyModelData> d = GenerateBuiltinModelData(o);
    ASSERT_TRUE(d.ok()) << h << ": " << d.status().ToString();
    EXPECT_TRUE(AnalyzeTopology(d->faces, d->v_template.rows()).IsTopologicalSphere()) << h;
  }
}

TEST(BuiltinModel, TrianglesAreNotDegenerate) {
  const auto& v = Model().data().v_template;
  const auto& f = Model().faces();
  double min_edge = 1e9, max_edge = 0.0;
  for (int64_t i = 0; i < f.rows(); ++i) {
    for (int c = 0; c < 3; ++c) {
      const double e = (v.row(f(i, c)) - v.row(f(i, (c + 1) % 3))).norm();
      min_edge = std::min(min_edge, e);
      max_edge = std::max(max_edge, e);
    }
  }
  EXPECT_GT(min_edge, 1e-3);   // no collapsed edges
  EXPECT_LT(max_edge, 0.06);   // no long slivers
}

TEST(BuiltinModel, SkinningWeightsSumToOneWithAtMostThreeNonNegativeInfluences) {
  const auto& w = Model().data().weights;
  for (int64_t v = 0; v < w.rows(); ++v) {
    int nnz = 0;
    for (int k = 0; k < 24; ++k) {
      EXPECT_GE(w(v, k), 0.f);
      if (w(v, k) != 0.f) ++nnz;
    }
    EXPECT_LE(nnz, 3) << v;
    EXPECT_NEAR(w.row(v).sum(), 1.f, 1e-5f) << v;
  }
  // Every joint drives some skin.
  for (int k = 0; k < 24; ++k) EXPECT_GT(w.col(k).maxCoeff(), 0.3f) << kSmplJointNames[static_cast<size_t>(k)];
}

void ExpectRegressorReproduces(const geometry::MatrixXfR& r, const geometry::Points3f& joints,
                               const geometry::Points3f& targets, const char* what) {
  ASSERT_EQ(joints.rows(), targets.rows());
  for (int64_t j = 0; j < r.rows(); ++j) {
    EXPECT_NEAR(r.row(j).sum(), 1.f, 1e-5f) << what << " row " << j;
    EXPECT_GE(r.row(j).minCoeff(), 0.f) << what << " row " << j;
    EXPECT_GE((r.row(j).array() > 0.f).count(), 4) << what << " row " << j << " uses a ring, not one vertex";
    EXPECT_LT((joints.row(j) - targets.row(j)).norm(), 1e-4f) << what << " joint " << j;
  }
}

TEST(BuiltinModel, RegressorsReproduceTheSkeletonAndTheJointTargets) {
  const BodyModel& m = Model();
  const BuiltinReferencePoints ref = BuiltinReference();
  const auto& vt = m.data().v_template;
  ExpectRegressorReproduces(m.data().j_regressor, m.RegressKinematicJoints(vt), ref.smpl_joints, "J_regressor");
  ExpectRegressorReproduces(m.regressor("h36m"), m.Regress("h36m", vt).value(), ref.h36m_joints, "h36m");
  ExpectRegressorReproduces(m.regressor("lsp14"), m.Regress("lsp14", vt).value(), ref.lsp14_joints, "lsp14");
}

TEST(BuiltinModel, StandsInSmplsFrameFacingPlusZWithItsLeftTowardsPlusX) {
  const BodyModel& m = Model();
  const auto& vt = m.data().v_template;
  const geometry::Points3f J = m.RestJoints(nullptr, 0);
  EXPECT_NEAR(J(0, 0), 0.f, 1e-5f);
  EXPECT_NEAR(J(0, 1), -0.2f, 1e-4f);
  EXPECT_NEAR(J(0, 2), 0.f, 1e-4f);
  EXPECT_NEAR(vt.col(1).minCoeff(), -1.15f, 0.01f);  // soles
  EXPECT_NEAR(Height(vt), 1.70f, 0.01f);
  EXPECT_NEAR(BuiltinReference().stature_m, 1.70f, 1e-6f);
  EXPECT_GT(J(1, 0), 0.f) << "left hip at +x";
  EXPECT_GT(J(16, 0), 0.f) << "left shoulder at +x";
  EXPECT_GT(J(10, 2), J(7, 2)) << "toes point to +z";
  // The nose is the frontmost point of the head.
  double head_front = -1.0;
  for (int64_t v = 0; v < vt.rows(); ++v) {
    if (vt(v, 1) > J(15, 1)) head_front = std::max<double>(head_front, vt(v, 2));
  }
  EXPECT_GT(head_front, 0.1);
  // Arms in a T-pose: the fingertips are the widest points, at about +-0.87 m.
  EXPECT_NEAR(vt.col(0).maxCoeff(), 0.87f, 0.02f);
  EXPECT_NEAR(vt.col(0).minCoeff(), -0.87f, 0.02f);
}

TEST(BuiltinModel, FacePartsCoverEveryPartOnTheRightSide) {
  const BodyModel& m = Model();
  const auto& vt = m.data().v_template;
  std::array<int, kNumBodyParts> count{};
  std::array<double, kNumBodyParts> mean_x{};
  for (int64_t f = 0; f < m.num_faces(); ++f) {
    const int p = m.data().face_parts[static_cast<size_t>(f)];
    ++count[static_cast<size_t>(p)];
    mean_x[static_cast<size_t>(p)] += vt(m.faces()(f, 0), 0);
  }
  for (int p = 0; p < kNumBodyParts; ++p) {
    ASSERT_GT(count[static_cast<size_t>(p)], 200) << ToString(static_cast<BodyPart>(p));
    mean_x[static_cast<size_t>(p)] /= count[static_cast<size_t>(p)];
  }
  EXPECT_GT(mean_x[static_cast<size_t>(BodyPart::kLeftArm)], 0.3);
  EXPECT_LT(mean_x[static_cast<size_t>(BodyPart::kRightArm)], -0.3);
  EXPECT_GT(mean_x[static_cast<size_t>(BodyPart::kLeftLeg)], 0.03);
  EXPECT_LT(mean_x[static_cast<size_t>(BodyPart::kRightLeg)], -0.03);
  // Mirror symmetry of the construction: left and right parts are about the same size.
  EXPECT_NEAR(count[2], count[3], 0.05 * count[2]);
  EXPECT_NEAR(count[4], count[5], 0.05 * count[4]);
}

TEST(BuiltinModel, StatureComponentSpansPlausibleAdultHeights) {
  const BodyModel& m = Model();
  std::vector<float> b(10, 0.f);
  b[0] = -3.f;
  const float short_m = Height(m.ShapedVertices(b.data(), 10));
  b[0] = 3.f;
  const float tall_m = Height(m.ShapedVertices(b.data(), 10));
  EXPECT_NEAR(short_m, 1.475f, 0.01f);
  EXPECT_NEAR(tall_m, 1.925f, 0.01f);
  // The other components change stature by at most a few centimetres at +-3 sigma.
  for (int k = 1; k < 10; ++k) {
    for (float s : {-3.f, 3.f}) {
      std::vector<float> bk(10, 0.f);
      bk[static_cast<size_t>(k)] = s;
      EXPECT_NEAR(Height(m.ShapedVertices(bk.data(), 10)), 1.70f, 0.035f) << kBuiltinShapeComponents[static_cast<size_t>(k)].name << " " << s;
    }
  }
}

TEST(BuiltinModel, RandomShapesAreAllPlausibleAdults) {
  const BodyModel& m = Model();
  base::Rng rng(21);
  double sum = 0.0, sum2 = 0.0;
  const int n = 300;
  for (int i = 0; i < n; ++i) {
    std::vector<float> b(10);
    for (float& x : b) x = static_cast<float>(rng.Normal());
    const geometry::Points3f v = m.ShapedVertices(b.data(), 10);
    const double h = Height(v);
    sum += h;
    sum2 += h * h;
    EXPECT_GT(h, 1.35);
    EXPECT_LT(h, 2.05);
    const double volume = SignedVolume(v, m.faces());
    EXPECT_GT(volume, 0.025) << "a body, not a stick";
    EXPECT_LT(volume, 0.16);
  }
  const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
  EXPECT_NEAR(mean, 1.70, 0.02);
  EXPECT_NEAR(sd, 0.077, 0.015);
}

TEST(BuiltinModel, ShapeComponentsDoWhatTheirNamesSay) {
  const BodyModel& m = Model();
  const auto& names = m.data().shape_component_names;
  auto index = [&](const char* n) { return static_cast<int>(std::find(names.begin(), names.end(), n) - names.begin()); };
  auto joints = [&](int k, float s) {
    std::vector<float> b(10, 0.f);
    b[static_cast<size_t>(k)] = s;
    return m.RestJoints(b.data(), 10);
  };
  const geometry::Points3f J0 = joints(0, 0.f);
  // Shoulder width: shoulder joints move out by about 2 cm.
  const geometry::Points3f Js = joints(index("shoulder_width"), 1.f);
  EXPECT_NEAR(Js(16, 0) - J0(16, 0), 0.02f, 0.004f);
  EXPECT_NEAR(Js(17, 0) - J0(17, 0), -0.02f, 0.004f);
  // Hip width: hip joints out by about 0.8 cm, the pelvis 1.6 cm wider per side.
  const geometry::Points3f Jh = joints(index("hip_width"), 1.f);
  EXPECT_NEAR(Jh(1, 0) - J0(1, 0), 0.008f, 0.002f);
  EXPECT_NEAR(Jh(2, 0) - J0(2, 0), -0.008f, 0.002f);
  // Leg proportion: ankles 2.5 cm lower, the head joint lower too.
  const geometry::Points3f Jl = joints(index("leg_proportion"), 1.f);
  EXPECT_NEAR(Jl(7, 1) - J0(7, 1), -0.025f, 0.004f);
  EXPECT_LT(Jl(15, 1), J0(15, 1));
  // Arm length: wrists 2 cm further out.
  const geometry::Points3f Ja = joints(index("arm_length"), 1.f);
  EXPECT_NEAR(Ja(20, 0) - J0(20, 0), 0.021f, 0.004f);
  // Girth and muscularity add volume; belly adds a little, in front.
  std::vector<float> b(10, 0.f);
  const double v0 = SignedVolume(m.data().v_template, m.faces());
  for (const char* n : {"girth", "muscularity", "belly", "chest_depth", "head_size"}) {
    std::fill(b.begin(), b.end(), 0.f);
    b[static_cast<size_t>(index(n))] = 1.f;
    EXPECT_GT(SignedVolume(m.ShapedVertices(b.data(), 10), m.faces()), v0 + 2e-4) << n << ": at least 0.2 l more";
  }
}

TEST(BuiltinModel, RegressedJointsFollowShapeChanges) {
  // Regressors are linear and their rows sum to 1, so a uniform scaling (stature) scales the joints exactly.
  const BodyModel& m = Model();
  std::vector<float> b(10, 0.f);
  b[0] = 2.f;
  const float s = 1.f + 2.f * 0.044f;
  const geometry::Points3f v = m.ShapedVertices(b.data(), 10);
  const geometry::Points3f J = m.RestJoints(b.data(), 10);
  const geometry::Points3f J0 = m.RestJoints(nullptr, 0);
  for (int k = 0; k < 24; ++k) {
    EXPECT_LT((J.row(k) - (J0.row(0) + s * (J0.row(k) - J0.row(0)))).norm(), 1e-4f) << k;
  }
  const geometry::Points3f h = m.Regress("h36m", v).value();
  const geometry::Points3f h0 = m.Regress("h36m", m.data().v_template).value();
  for (int k = 0; k < 17; ++k) {
    EXPECT_LT((h.row(k) - (J0.row(0) + s * (h0.row(k) - J0.row(0)))).norm(), 1e-4f) << k;
  }
}

TEST(BuiltinModel, BendingAnElbowAndAKneeStretchesNoEdgeMuch) {
  const BodyModel& m = Model();
  std::vector<float> pose(72, 0.f);
  pose[18 * 3 + 1] = -1.57f;  // left elbow 90 degrees
  pose[4 * 3 + 0] = 1.57f;    // left knee 90 degrees
  pose[16 * 3 + 2] = -1.2f;   // left arm down
  const BodyOutput out = m.ForwardAxisAngle(pose, {}).value();
  const auto& v0 = m.data().v_template;
  const auto& f = m.faces();
  double worst = 0.0;
  for (int64_t i = 0; i < f.rows(); ++i) {
    for (int c = 0; c < 3; ++c) {
      const int a = f(i, c), b = f(i, (c + 1) % 3);
      worst = std::max(worst, static_cast<double>((out.vertices.row(a) - out.vertices.row(b)).norm() /
                                                  (v0.row(a) - v0.row(b)).norm()));
    }
  }
  EXPECT_LT(worst, 2.5) << "skin tears at the bent joints";
}

TEST(BuiltinModel, RotatingAJointMovesOnlySkinWeightedToItsSubtree) {
  const BodyModel& m = Model();
  std::vector<float> pose(72, 0.f);
  pose[5 * 3 + 0] = 0.8f;  // right knee
  const BodyOutput out = m.ForwardAxisAngle(pose, {}).value();
  const auto& w = m.data().weights;
  int moved = 0;
  for (int64_t v = 0; v < m.num_vertices(); ++v) {
    const float subtree = w(v, 5) + w(v, 8) + w(v, 11);
    const float d = (out.vertices.row(v) - m.data().v_template.row(v)).norm();
    if (subtree == 0.f) {
      EXPECT_LT(d, 1e-6f) << v;
    } else if (subtree > 0.5f) {
      ++moved;
    }
  }
  EXPECT_GT(moved, 100);
}

TEST(BuiltinModel, GlobalRotationOfTheBuiltinIsRigid) {
  const BodyModel& m = Model();
  std::vector<float> pose(72, 0.f);
  pose[0] = static_cast<float>(M_PI);  // GraphCMR-style flip into the camera frame
  const BodyOutput out = m.ForwardAxisAngle(pose, {}).value();
  const Eigen::RowVector3f J0 = m.RestJoints(nullptr, 0).row(0);
  for (int64_t v = 0; v < m.num_vertices(); v += 7) {
    const Eigen::RowVector3f q = m.data().v_template.row(v) - J0;
    EXPECT_LT((out.vertices.row(v) - (J0 + Eigen::RowVector3f(q.x(), -q.y(), -q.z()))).norm(), 1e-5f) << v;
  }
}

TEST(BuiltinModel, EveryNamedPoseGivesFiniteVertices) {
  for (const std::string& name : NamedPoseNames()) {
    const BodyOutput out = Model().ForwardAxisAngle(NamedPose(name).value(), {0.5f, -0.5f}).value();
    EXPECT_TRUE(out.vertices.allFinite()) << name;
    EXPECT_LT(out.vertices.cwiseAbs().maxCoeff(), 2.f) << name;
  }
}

}  // namespace
}  // namespace posewatch::body
