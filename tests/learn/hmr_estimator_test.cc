// Tests of posewatch-hmr's building blocks: the 6-D conversion, the LibTorch body model against the C++
// forward pass, the network's outputs and the model file.
#include <gtest/gtest.h>

#include <torch/torch.h>

#include <filesystem>
#include <fstream>
#include <unistd.h>

#include "learn/hmr/hmr_net.h"
#include "learn/nn/torch_body.h"
#include "posewatch/base/rng.h"
#include "posewatch/body/body_model.h"
#include "posewatch/body/rotation.h"
#include "posewatch/learn/atom_model.h"
#include "posewatch/learn/hmr_estimator.h"
#include "posewatch/learn/torch_runtime.h"
#include "scoped_dir.h"

namespace posewatch::learn {
namespace {

namespace fs = std::filesystem;

using testing::ScopedDir;

std::shared_ptr<const body::BodyModel> Builtin() {
  return std::shared_ptr<const body::BodyModel>(&body::BodyModel::Builtin(), [](const body::BodyModel*) {});
}

body::RotationSet RandomRotations(base::Rng& rng, double sigma) {
  body::RotationSet R;
  for (auto& r : R) {
    const Eigen::Vector3f aa(static_cast<float>(rng.Normal(0, sigma)), static_cast<float>(rng.Normal(0, sigma)),
                             static_cast<float>(rng.Normal(0, sigma)));
    r = body::AxisAngleToMatrix(aa);
  }
  return R;
}

torch::Tensor ToTensor(const std::vector<body::RotationSet>& rs) {
  torch::Tensor t = torch::empty({static_cast<int64_t>(rs.size()), 24, 3, 3});
  float* p = t.data_ptr<float>();
  for (size_t i = 0; i < rs.size(); ++i)
    for (int j = 0; j < 24; ++j)
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) *p++ = rs[i][static_cast<size_t>(j)](r, c);
  return t;
}

double MaxForwardDifference(const body::BodyModel& model, uint64_t seed) {
  base::Rng rng(seed);
  const int n = 3;
  const int nb = model.num_betas();
  std::vector<body::RotationSet> rs;
  std::vector<float> betas;
  for (int i = 0; i < n; ++i) {
    rs.push_back(RandomRotations(rng, 0.5));
    for (int b = 0; b < nb; ++b) betas.push_back(static_cast<float>(rng.Normal(0, 1.0)));
  }
  internal::TorchBody tb(model);
  const torch::Tensor bt = torch::from_blob(betas.data(), {n, nb}, torch::kFloat32).clone();
  const internal::TorchBodyOutput out = tb.Forward(ToTensor(rs), bt);
  double worst = 0.0;
  for (int i = 0; i < n; ++i) {
    body::BodyOutput ref;
    EXPECT_TRUE(model.Forward(rs[static_cast<size_t>(i)], betas.data() + i * nb, nb, &ref).ok());
    const torch::Tensor v = out.vertices[i].contiguous();
    const float* p = v.data_ptr<float>();
    for (int64_t k = 0; k < ref.vertices.size(); ++k) worst = std::max(worst, std::abs(double(p[k]) - ref.vertices.data()[k]));
    const torch::Tensor j = out.joints[i].contiguous();
    for (int64_t k = 0; k < 72; ++k) worst = std::max(worst, std::abs(double(j.data_ptr<float>()[k]) - ref.joints.data()[k]));
  }
  return worst;
}

TEST(HmrSixD, GramSchmidtEqualsTheCxxConversion) {
  base::Rng rng(3);
  torch::Tensor six = torch::randn({5, 24, 6});
  const torch::Tensor R = internal::SixDToRotmat(six).contiguous();
  ASSERT_EQ(R.sizes(), (std::vector<int64_t>{5, 24, 3, 3}));
  const float* s = six.contiguous().data_ptr<float>();
  const float* r = R.data_ptr<float>();
  for (int64_t k = 0; k < 5 * 24; ++k) {
    Eigen::Matrix<float, 6, 1> v;
    for (int q = 0; q < 6; ++q) v(q) = s[6 * k + q];
    const Eigen::Matrix3f ref = body::SixDToMatrix(v);
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) EXPECT_NEAR(r[9 * k + 3 * a + b], ref(a, b), 1e-5);
  }
}

TEST(HmrSixD, RoundTripOfRotationsIsExact) {
  base::Rng rng(4);
  std::vector<body::RotationSet> rs = {RandomRotations(rng, 1.5), RandomRotations(rng, 1.5)};
  const torch::Tensor R = ToTensor(rs);
  const torch::Tensor back = internal::SixDToRotmat(internal::RotmatToSixD(R));
  EXPECT_LT((back - R).abs().max().item<double>(), 1e-5);
}

TEST(TorchBody, EqualsCxxForwardOnTheBuiltinModel) {
  EXPECT_LT(MaxForwardDifference(body::BodyModel::Builtin(), 11), 1e-5);
}

TEST(TorchBody, EqualsCxxForwardWithDensePoseBlendShapes) {
  body::BodyModelData d = body::BodyModel::Builtin().data();
  base::Rng rng(12);
  d.posedirs.resize(3 * d.v_template.rows(), body::kNumPoseFeatures);
  for (int64_t k = 0; k < d.posedirs.size(); ++k) d.posedirs.data()[k] = static_cast<float>(rng.Normal(0, 0.002));
  base::StatusOr<body::BodyModel> m = body::BodyModel::FromData(d);
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  ASSERT_FALSE(m->posedirs_are_zero());
  EXPECT_LT(MaxForwardDifference(*m, 13), 1e-5);
}

TEST(TorchBody, H36mRegressionEqualsCxxRegress) {
  const body::BodyModel& model = body::BodyModel::Builtin();
  base::Rng rng(14);
  const body::RotationSet R = RandomRotations(rng, 0.4);
  body::BodyOutput ref;
  ASSERT_TRUE(model.Forward(R, nullptr, 0, &ref).ok());
  base::StatusOr<geometry::Points3f> j = model.Regress("h36m", ref.vertices);
  ASSERT_TRUE(j.ok());
  internal::TorchBody tb(model);
  const torch::Tensor v = torch::from_blob(ref.vertices.data(), {1, ref.vertices.rows(), 3}, torch::kFloat32);
  const torch::Tensor t = tb.RegressH36m(v).contiguous();
  for (int k = 0; k < 51; ++k) EXPECT_NEAR(t.data_ptr<float>()[k], j->data()[k], 1e-5);
}

// Weights [V,J] with `per_row` non-zeros per row summing to 1 (as a body model's), the rest exactly zero.
torch::Tensor SparseRandomWeights(int64_t V, int64_t J, int per_row, uint64_t seed) {
  base::Rng rng(seed);
  torch::Tensor w = torch::zeros({V, J});
  for (int64_t v = 0; v < V; ++v) {
    double sum = 0.0;
    std::vector<double> vals(static_cast<size_t>(per_row));
    for (double& x : vals) sum += (x = rng.Uniform(0.05, 1.0));
    for (int q = 0; q < per_row; ++q) {
      w[v][static_cast<int64_t>(rng.UniformInt(static_cast<uint64_t>(J)))] += static_cast<float>(vals[q] / sum);
    }
  }
  return w;
}

TEST(TorchBody, SparseSkinningGivesTheDenseValuesAndGradients) {
  torch::manual_seed(21);
  const int64_t n = 3, V = 257, J = 24;
  const torch::Tensor weights = SparseRandomWeights(V, J, 4, 22);
  const internal::SkinningRows rows = internal::CompressSkinningWeights(weights);
  EXPECT_LE(rows.joints.numel(), 4 * V);
  const torch::Tensor A0 = torch::randn({n, J, 12});
  const torch::Tensor x0 = torch::randn({n, V, 3});
  const torch::Tensor upstream = torch::randn({n, V, 3});
  torch::Tensor A_s = A0.clone().requires_grad_(true), x_s = x0.clone().requires_grad_(true);
  torch::Tensor A_d = A0.clone().requires_grad_(true), x_d = x0.clone().requires_grad_(true);
  const torch::Tensor sparse = internal::SparseSkinning(rows, A_s, x_s);
  const torch::Tensor dense = internal::DenseSkinning(weights, A_d, x_d);
  EXPECT_LT((sparse - dense).abs().max().item<double>(), 1e-5);
  (sparse * upstream).sum().backward();
  (dense * upstream).sum().backward();
  EXPECT_LT((A_s.grad() - A_d.grad()).abs().max().item<double>(), 1e-4);
  EXPECT_LT((x_s.grad() - x_d.grad()).abs().max().item<double>(), 1e-5);
  EXPECT_GT(A_s.grad().abs().sum().item<double>(), 0.0);
}

TEST(TorchBody, SparseSkinningOfTransformsAloneLeavesTheVerticesWithoutGradient) {
  torch::manual_seed(23);
  const torch::Tensor weights = SparseRandomWeights(40, 24, 3, 24);
  const internal::SkinningRows rows = internal::CompressSkinningWeights(weights);
  torch::Tensor A = torch::randn({2, 24, 12}).requires_grad_(true);
  const torch::Tensor x = torch::randn({2, 40, 3});
  internal::SparseSkinning(rows, A, x).sum().backward();
  torch::Tensor A_d = A.detach().clone().requires_grad_(true);
  internal::DenseSkinning(weights, A_d, x).sum().backward();
  EXPECT_LT((A.grad() - A_d.grad()).abs().max().item<double>(), 1e-4);
}

TEST(TorchBody, SparseSkinningRejectsMismatchedShapesAndTypes) {
  const internal::SkinningRows rows = internal::CompressSkinningWeights(SparseRandomWeights(10, 24, 3, 25));
  EXPECT_THROW(internal::SparseSkinning(rows, torch::zeros({1, 24, 12}), torch::zeros({1, 11, 3})),
               std::invalid_argument);
  EXPECT_THROW(internal::SparseSkinning(rows, torch::zeros({1, 23, 12}), torch::zeros({1, 10, 3})),
               std::invalid_argument);
  EXPECT_THROW(internal::SparseSkinning(rows, torch::zeros({1, 24, 12}, torch::kFloat64), torch::zeros({1, 10, 3})),
               std::invalid_argument);
  EXPECT_THROW(internal::CompressSkinningWeights(torch::zeros({10, 24}, torch::kFloat64)), std::invalid_argument);
}

TEST(TorchBody, FusedKinematicChainGivesTheValuesAndGradientsOfTensorOperations) {
  torch::manual_seed(26);
  const std::array<int, 24> parents = body::BodyModel::Builtin().data().parents;
  const int64_t n = 5;
  // Any matrices, not only rotations: the gradient formulas must not lean on orthogonality.
  const torch::Tensor R0 = torch::randn({n, 24, 3, 3});
  const torch::Tensor J0 = torch::randn({n, 24, 3});
  const torch::Tensor up_a = torch::randn({n, 24, 12});
  const torch::Tensor up_j = torch::randn({n, 24, 3});
  torch::Tensor R_f = R0.clone().requires_grad_(true), J_f = J0.clone().requires_grad_(true);
  torch::Tensor R_o = R0.clone().requires_grad_(true), J_o = J0.clone().requires_grad_(true);
  const internal::ChainOutput fused = internal::KinematicChain(parents, R_f, J_f);
  const internal::ChainOutput ops = internal::KinematicChainByOps(parents, R_o, J_o);
  const double scale = ops.transforms.abs().max().item<double>();
  EXPECT_LT((fused.transforms - ops.transforms).abs().max().item<double>(), 1e-5 * scale);
  EXPECT_LT((fused.joints - ops.joints).abs().max().item<double>(), 1e-5 * scale);
  ((fused.transforms * up_a).sum() + (fused.joints * up_j).sum()).backward();
  ((ops.transforms * up_a).sum() + (ops.joints * up_j).sum()).backward();
  const double gscale = R_o.grad().abs().max().item<double>();
  EXPECT_GT(gscale, 0.0);
  EXPECT_LT((R_f.grad() - R_o.grad()).abs().max().item<double>(), 1e-5 * gscale);
  EXPECT_LT((J_f.grad() - J_o.grad()).abs().max().item<double>(), 1e-5 * J_o.grad().abs().max().item<double>());
}

TEST(TorchBody, FusedKinematicChainWithOnlyTheJointsUsedHasTheirGradient) {
  torch::manual_seed(27);
  const std::array<int, 24> parents = body::BodyModel::Builtin().data().parents;
  torch::Tensor R = torch::randn({2, 24, 3, 3}).requires_grad_(true);
  const torch::Tensor J = torch::randn({2, 24, 3});
  internal::KinematicChain(parents, R, J).joints.pow(2).sum().backward();
  torch::Tensor R_o = R.detach().clone().requires_grad_(true);
  internal::KinematicChainByOps(parents, R_o, J).joints.pow(2).sum().backward();
  EXPECT_LT((R.grad() - R_o.grad()).abs().max().item<double>(), 1e-4 * R_o.grad().abs().max().item<double>());
}

TEST(TorchBody, FusedKinematicChainRejectsAParentAfterItsChild) {
  std::array<int, 24> parents = body::BodyModel::Builtin().data().parents;
  parents[1] = 5;
  EXPECT_THROW(internal::KinematicChain(parents, torch::zeros({1, 24, 3, 3}), torch::zeros({1, 24, 3})),
               std::invalid_argument);
}

// The training loss's body-model terms (H36M joints, vertices against a ground truth's) and their gradients to the
// network's outputs, through `body`.
struct BodyLossGradients {
  torch::Tensor loss, six, betas;
};
BodyLossGradients BodyLoss(const internal::TorchBody& body, const torch::Tensor& six0, const torch::Tensor& betas0,
                           const torch::Tensor& gt_rot, const torch::Tensor& gt_betas) {
  torch::Tensor six = six0.clone().requires_grad_(true), betas = betas0.clone().requires_grad_(true);
  const internal::TorchBodyOutput out = body.Forward(internal::SixDToRotmat(six), betas);
  torch::Tensor gt;
  {
    torch::NoGradGuard no_grad;
    gt = body.Forward(gt_rot, gt_betas).vertices;
  }
  const torch::Tensor j17 = body.RegressH36m(out.vertices);
  const torch::Tensor loss = (j17 - j17.narrow(1, 0, 1)).norm(2, -1).mean() + (out.vertices - gt).abs().mean() +
                             out.joints.pow(2).mean();
  loss.backward();
  return {loss.detach(), six.grad(), betas.grad()};
}

TEST(TorchBody, HandWrittenNodesGiveTheTrainingLossAndGradientsOfTensorOperations) {
  const body::BodyModel& model = body::BodyModel::Builtin();
  const internal::TorchBody fast(model);
  const internal::TorchBody reference(model, /*tensor_operations_only=*/true);
  torch::manual_seed(28);
  const int64_t n = 6;
  const torch::Tensor six = torch::randn({n, 24, 6});
  const torch::Tensor betas = torch::randn({n, 10});
  const torch::Tensor gt_rot = internal::SixDToRotmat(torch::randn({n, 24, 6}));
  const torch::Tensor gt_betas = torch::randn({n, 10});
  const BodyLossGradients a = BodyLoss(fast, six, betas, gt_rot, gt_betas);
  const BodyLossGradients b = BodyLoss(reference, six, betas, gt_rot, gt_betas);
  EXPECT_NEAR(a.loss.item<double>(), b.loss.item<double>(), 1e-6 * b.loss.abs().item<double>());
  const double gs = b.six.abs().max().item<double>(), gb = b.betas.abs().max().item<double>();
  ASSERT_GT(gs, 0.0);
  ASSERT_GT(gb, 0.0);
  EXPECT_LT((a.six - b.six).abs().max().item<double>(), 1e-4 * gs);
  EXPECT_LT((a.betas - b.betas).abs().max().item<double>(), 1e-4 * gb);
}

TEST(TorchBody, GradientsReachRotationsAndBetas) {
  internal::TorchBody tb(body::BodyModel::Builtin());
  torch::Tensor six = internal::RotmatToSixD(torch::eye(3).expand({1, 24, 3, 3})).clone().requires_grad_(true);
  torch::Tensor betas = torch::zeros({1, 10}, torch::requires_grad());
  const torch::Tensor v = tb.Forward(internal::SixDToRotmat(six), betas).vertices;
  v.pow(2).sum().backward();
  EXPECT_GT(six.grad().abs().sum().item<double>(), 0.0);
  EXPECT_GT(betas.grad().abs().sum().item<double>(), 0.0);
}

HmrModelInfo TinyInfo() {
  HmrModelInfo info;
  info.architecture.base_width = 8;
  info.architecture.input_size = 32;
  info.architecture.regressor_hidden = 32;
  for (int j = 0; j < 24; ++j) {
    const Eigen::Matrix<float, 6, 1> six = body::MatrixToSixD(Eigen::Matrix3f::Identity().eval());
    for (int q = 0; q < 6; ++q) info.mean.rot6d[static_cast<size_t>(6 * j + q)] = six(q);
  }
  // A rest pose upside down in the camera frame (SMPL's y is up, the camera's down), as people are.
  const Eigen::Matrix<float, 6, 1> flip = body::MatrixToSixD(
      (Eigen::Matrix3f() << 1, 0, 0, 0, -1, 0, 0, 0, -1).finished());
  for (int q = 0; q < 6; ++q) info.mean.rot6d[static_cast<size_t>(q)] = flip(q);
  return info;
}

cv::Mat TestImage(int w, int h, uint64_t seed) {
  cv::Mat img(h, w, CV_8UC3);
  cv::RNG r(seed);
  r.fill(img, cv::RNG::UNIFORM, 0, 255);
  return img;
}

estimator::EstimateRequest Request(const cv::Mat& img, double cx, double cy, double scale) {
  estimator::EstimateRequest r;
  r.image = img;
  r.box.center_px = Eigen::Vector2d(cx, cy);
  r.box.scale = scale;
  return r;
}

TEST(HmrEstimator, OutputsHaveGraphCmrShapesAndProperRotations) {
  ConfigureTorchThreads(1);
  auto est = HmrEstimator::Create(TinyInfo(), Builtin(), 1);
  ASSERT_TRUE(est.ok()) << est.status().ToString();
  EXPECT_EQ((*est)->name(), "posewatch-hmr");
  const cv::Mat img = TestImage(160, 120, 1);
  const auto out = (*est)->EstimateBatch({Request(img, 80, 60, 0.5), Request(img, 60, 50, 0.4)});
  ASSERT_EQ(out.size(), 2u);
  for (const auto& e : out) {
    ASSERT_TRUE(e.valid) << e.reason;
    EXPECT_EQ(e.vertices.rows(), body::BodyModel::Builtin().num_vertices());
    EXPECT_EQ(e.betas.size(), 10u);
    for (const auto& R : e.rotmat) {
      EXPECT_NEAR((R * R.transpose() - Eigen::Matrix3f::Identity()).norm(), 0.0, 1e-5);
      EXPECT_NEAR(R.determinant(), 1.0, 1e-5);
    }
    EXPECT_TRUE(std::isfinite(e.camera.s) && std::isfinite(e.camera.tx) && std::isfinite(e.camera.ty));
    // pred_pose is the axis-angle of pred_rotmat.
    const body::RotationSet back = body::PoseToRotations(e.pose.data());
    EXPECT_LT((back[5] - e.rotmat[5]).norm(), 1e-4);
    // The vertices are the body model at (rotmat, betas).
    body::BodyOutput ref;
    ASSERT_TRUE(body::BodyModel::Builtin().Forward(e.rotmat, e.betas.data(), 10, &ref).ok());
    EXPECT_LT((ref.vertices - e.vertices).cwiseAbs().maxCoeff(), 1e-6);
  }
}

TEST(HmrEstimator, InvalidRequestsGetReasonsAndLeaveOthersAlone) {
  ConfigureTorchThreads(1);
  auto est = HmrEstimator::Create(TinyInfo(), Builtin(), 1);
  ASSERT_TRUE(est.ok());
  const cv::Mat img = TestImage(160, 120, 2);
  const auto alone = (*est)->EstimateOne(Request(img, 80, 60, 0.5));
  const auto out = (*est)->EstimateBatch({Request(cv::Mat(), 80, 60, 0.5), Request(img, 80, 60, 0.5),
                                          Request(img, 80, 60, -1.0), Request(cv::Mat(10, 10, CV_8UC1), 5, 5, 0.1)});
  ASSERT_EQ(out.size(), 4u);
  EXPECT_FALSE(out[0].valid);
  EXPECT_NE(out[0].reason.find("empty image"), std::string::npos);
  EXPECT_FALSE(out[2].valid);
  EXPECT_NE(out[2].reason.find("box"), std::string::npos);
  EXPECT_FALSE(out[3].valid);
  EXPECT_NE(out[3].reason.find("CV_8UC3"), std::string::npos);
  ASSERT_TRUE(out[1].valid);
  EXPECT_LT((out[1].vertices - alone.vertices).cwiseAbs().maxCoeff(), 1e-5);
}

TEST(HmrEstimator, SaveLoadGivesIdenticalOutputs) {
  ConfigureTorchThreads(1);
  ScopedDir dir("hmr");
  auto est = HmrEstimator::Create(TinyInfo(), Builtin(), 7);
  ASSERT_TRUE(est.ok());
  ASSERT_TRUE((*est)->Save(dir.file("est.pt")).ok());
  auto loaded = HmrEstimator::Load(dir.file("est.pt"));
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  EXPECT_TRUE((*loaded)->info().architecture == (*est)->info().architecture);
  const cv::Mat img = TestImage(100, 100, 3);
  const auto a = (*est)->EstimateOne(Request(img, 50, 50, 0.4));
  const auto b = (*loaded)->EstimateOne(Request(img, 50, 50, 0.4));
  ASSERT_TRUE(a.valid && b.valid);
  EXPECT_EQ(a.camera.s, b.camera.s);
  EXPECT_EQ((a.vertices - b.vertices).cwiseAbs().maxCoeff(), 0.0f);
}

TEST(HmrEstimator, SameSeedSameWeightsOtherSeedOtherWeights) {
  ConfigureTorchThreads(1);
  const cv::Mat img = TestImage(100, 100, 4);
  auto a = HmrEstimator::Create(TinyInfo(), Builtin(), 5);
  auto b = HmrEstimator::Create(TinyInfo(), Builtin(), 5);
  auto c = HmrEstimator::Create(TinyInfo(), Builtin(), 6);
  const auto ea = (*a)->EstimateOne(Request(img, 50, 50, 0.4));
  const auto eb = (*b)->EstimateOne(Request(img, 50, 50, 0.4));
  const auto ec = (*c)->EstimateOne(Request(img, 50, 50, 0.4));
  EXPECT_EQ(ea.camera.s, eb.camera.s);
  EXPECT_NE(ea.camera.s, ec.camera.s);
}

TEST(HmrEstimator, LoadRejectsAnAtomModelAndGarbage) {
  ScopedDir dir("hmr");
  AtomArchitecture arch;
  arch.base_width = 8;
  arch.input_size = 32;
  auto atom = AtomModel::Create(arch, 1);
  ASSERT_TRUE(atom.ok());
  ASSERT_TRUE(atom->Save(dir.file("atom.pt")).ok());
  auto r = HmrEstimator::Load(dir.file("atom.pt"));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), base::StatusCode::kDataLoss);
  EXPECT_NE(r.status().message().find("not a posewatch-hmr estimator"), std::string::npos) << r.status().ToString();
  {
    std::ofstream f(dir.file("junk.pt"));
    f << "not a model";
  }
  r = HmrEstimator::Load(dir.file("junk.pt"));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), base::StatusCode::kDataLoss);
  r = HmrEstimator::Load(dir.file("missing.pt"));
  EXPECT_EQ(r.status().code(), base::StatusCode::kNotFound);
}

TEST(HmrArchitecture, DefaultsAreValidAndEachConstraintIsChecked) {
  EXPECT_TRUE(HmrArchitecture{}.Validate().ok());
  HmrArchitecture a;
  a.input_size = 100;
  EXPECT_EQ(a.Validate().code(), base::StatusCode::kInvalidArgument);
  a = {};
  a.base_width = 12;
  EXPECT_EQ(a.Validate().code(), base::StatusCode::kInvalidArgument);
  a = {};
  a.iterations = 0;
  EXPECT_EQ(a.Validate().code(), base::StatusCode::kInvalidArgument);
  a = {};
  a.regressor_hidden = 4;
  EXPECT_EQ(a.Validate().code(), base::StatusCode::kInvalidArgument);
  a = {};
  a.num_betas = 0;
  EXPECT_EQ(a.Validate().code(), base::StatusCode::kInvalidArgument);
  HmrModelInfo info = TinyInfo();
  info.architecture.num_betas = 11;  // the built-in model has 10
  EXPECT_EQ(HmrEstimator::Create(info, Builtin(), 0).status().code(), base::StatusCode::kInvalidArgument);
}

TEST(HmrModelInfo, JsonRoundTripKeepsEveryField) {
  HmrModelInfo info = TinyInfo();
  info.mean.betas = std::vector<float>(10, 0.25f);
  info.mean.camera = {0.8f, 0.01f, -0.02f};
  info.body_model_vertices = 5260;
  info.training_options_json = R"({"epochs":3})";
  auto back = HmrModelInfo::FromJson(info.ToJson());
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_TRUE(back->architecture == info.architecture);
  EXPECT_EQ(back->mean.betas, info.mean.betas);
  EXPECT_EQ(back->mean.camera, info.mean.camera);
  EXPECT_EQ(back->mean.rot6d, info.mean.rot6d);
  EXPECT_EQ(back->body_model_vertices, 5260);
  EXPECT_EQ(back->training_options_json, R"({"epochs":3})");
  EXPECT_EQ(HmrModelInfo::FromJson("{}").status().code(), base::StatusCode::kDataLoss);
}

}  // namespace
}  // namespace posewatch::learn
