#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

#include "posewatch/body/joint_sets.h"
#include "posewatch/body/rotation.h"
#include "posewatch/render/crop_image.h"
#include "posewatch/render/rasterizer.h"
#include "posewatch/synth/estimator.h"
#include "posewatch/synth/scene.h"
#include "synth_test_util.h"

namespace posewatch::synth {
namespace {

const body::BodyModel& Model() { return body::BodyModel::Builtin(); }

SequenceScene MakeScene(Domain domain, uint64_t seed, int frames, const BackgroundLibrary& bg) {
  auto s = SequenceScene::Create(Model(), bg, SceneOptions::ForDomain(domain), frames, base::Rng(seed));
  if (!s.ok()) throw std::runtime_error(s.status().ToString());
  return std::move(s).value();
}

TEST(SceneOptions, DomainDefaultsAreValidAndEachConstraintIsChecked) {
  EXPECT_TRUE(SceneOptions::Studio().Validate().ok());
  EXPECT_TRUE(SceneOptions::Street().Validate().ok());
  EXPECT_EQ(SceneOptions::Street().image_width, 768);
  EXPECT_EQ(SceneOptions::Street().image_height, 576);
  auto bad = [](auto mutate) {
    SceneOptions o = SceneOptions::Studio();
    mutate(o);
    return o.Validate().code();
  };
  const auto kInvalid = base::StatusCode::kInvalidArgument;
  EXPECT_EQ(bad([](SceneOptions& o) { o.image_width = 10; }), kInvalid);
  EXPECT_EQ(bad([](SceneOptions& o) { o.min_person_height_px = 500; }), kInvalid);
  EXPECT_EQ(bad([](SceneOptions& o) { o.min_focal_fraction = 0; }), kInvalid);
  EXPECT_EQ(bad([](SceneOptions& o) { o.max_pitch_deg = 90; }), kInvalid);
  EXPECT_EQ(bad([](SceneOptions& o) { o.occluder_probability = -0.1; }), kInvalid);
  EXPECT_EQ(bad([](SceneOptions& o) { o.max_occluder_height_fraction = 0; }), kInvalid);
  EXPECT_EQ(bad([](SceneOptions& o) { o.truncation_probability = 2; }), kInvalid);
  EXPECT_EQ(bad([](SceneOptions& o) { o.min_blur_px = 3; }), kInvalid);
  EXPECT_EQ(bad([](SceneOptions& o) { o.max_haze = 1.0; }), kInvalid);
  EXPECT_EQ(bad([](SceneOptions& o) { o.betas_stddev = -1; }), kInvalid);
  EXPECT_EQ(bad([](SceneOptions& o) { o.raster.z_near_m = 0; }), kInvalid);
  EXPECT_EQ(DomainFromString("beach").status().code(), kInvalid);
  EXPECT_EQ(*DomainFromString("street"), Domain::kStreet);
}

TEST(SceneCreate, RejectsZeroFramesAndModelsWithoutH36mRegressor) {
  const BackgroundLibrary bg = testing::ProceduralBackgrounds();
  EXPECT_EQ(SequenceScene::Create(Model(), bg, SceneOptions::Studio(), 0, base::Rng(1)).status().code(),
            base::StatusCode::kInvalidArgument);
  body::BodyModelData data = Model().data();
  data.regressors.erase("h36m");
  auto model = body::BodyModel::FromData(data);
  ASSERT_TRUE(model.ok());
  EXPECT_EQ(SequenceScene::Create(*model, bg, SceneOptions::Studio(), 3, base::Rng(1)).status().code(),
            base::StatusCode::kFailedPrecondition);
}

// The stored (pose, shape) regenerate exactly the mesh whose silhouette is the mask.
TEST(SceneRender, MaskEqualsTheRasterizedGroundTruthMesh) {
  const BackgroundLibrary bg = testing::ProceduralBackgrounds();
  for (Domain domain : {Domain::kStudio, Domain::kStreet}) {
    for (uint64_t seed = 0; seed < 6; ++seed) {
      const SequenceScene scene = MakeScene(domain, seed, 4, bg);
      for (int f : {0, 3}) {
        auto fr = scene.Render(f);
        ASSERT_TRUE(fr.ok()) << fr.status().ToString();
        const FrameTruth& t = fr->truth;
        auto gt = Model().ForwardAxisAngle(std::vector<float>(t.pose.begin(), t.pose.end()), t.betas);
        ASSERT_TRUE(gt.ok());
        EXPECT_TRUE(gt->vertices.isApprox(t.vertices_m, 1e-6f));
        auto sil = render::RenderSilhouette(gt->vertices, Model().faces(), t.camera, t.image_width, t.image_height);
        ASSERT_TRUE(sil.ok());
        ASSERT_EQ(fr->mask.size(), sil->size());
        EXPECT_EQ(cv::countNonZero(fr->mask != *sil), 0) << ToString(domain) << " seed " << seed << " frame " << f;
        EXPECT_GT(cv::countNonZero(fr->mask), 100);
        EXPECT_EQ(fr->image.type(), CV_8UC3);
        EXPECT_EQ(fr->image.size(), fr->mask.size());
      }
    }
  }
}

TEST(SceneRender, JointsAreTheModelsRegressedJointsCentredOnThePelvis) {
  const BackgroundLibrary bg = testing::ProceduralBackgrounds();
  const SequenceScene scene = MakeScene(Domain::kStudio, 21, 2, bg);
  auto fr = scene.Render(1);
  ASSERT_TRUE(fr.ok());
  const FrameTruth& t = fr->truth;
  const geometry::Points3f j17 = Model().Regress("h36m", t.vertices_m).value();
  const geometry::Points3f j14 = Model().Regress("lsp14", t.vertices_m).value();
  const Eigen::RowVector3f pelvis = j17.row(0);
  for (int k = 0; k < 17; ++k) {
    const int slot = body::kH36mToGt24[static_cast<size_t>(k)];
    const Eigen::RowVector3f s_row = t.S.block<1, 3>(slot, 0);
    EXPECT_LT((s_row - (j17.row(k) - pelvis)).norm(), 1e-6f) << "h36m joint " << k;
    EXPECT_EQ(t.S(slot, 3), 1.f);
  }
  const Eigen::RowVector3f head_top = t.S.block<1, 3>(13, 0), pelvis_slot = t.S.block<1, 3>(14, 0);
  EXPECT_LT((head_top - (j14.row(13) - pelvis)).norm(), 1e-6f) << "LSP head top";
  EXPECT_EQ(pelvis_slot.norm(), 0.f) << "pelvis slot is the origin";
  for (int slot = 19; slot < 24; ++slot) EXPECT_EQ(t.S.row(slot).norm(), 0.f) << "slot " << slot << " unfilled";
  // part = the same joints (uncentred) projected by the scene camera.
  for (int k = 0; k < 17; ++k) {
    const int slot = body::kH36mToGt24[static_cast<size_t>(k)];
    const Eigen::Vector2d p = t.camera.Project(Eigen::Vector3d(j17.row(k).transpose().cast<double>()));
    EXPECT_NEAR(t.part(slot, 0), p.x(), 1e-3);
    EXPECT_NEAR(t.part(slot, 1), p.y(), 1e-3);
  }
}

TEST(SceneRender, CropBoxIsTheSquareAroundTheMeshWithTwentyPercentMargin) {
  const BackgroundLibrary bg = testing::ProceduralBackgrounds();
  const SequenceScene scene = MakeScene(Domain::kStreet, 5, 1, bg);
  auto fr = scene.Render(0);
  ASSERT_TRUE(fr.ok());
  const FrameTruth& t = fr->truth;
  const geometry::Points2f uv = t.camera.Project(t.vertices_m);
  const double w = uv.col(0).maxCoeff() - uv.col(0).minCoeff(), h = uv.col(1).maxCoeff() - uv.col(1).minCoeff();
  EXPECT_NEAR(t.crop.scale, 1.2 * std::max(w, h) / 200.0, 1e-4);
  EXPECT_NEAR(t.crop.center_px.x(), 0.5 * (uv.col(0).maxCoeff() + uv.col(0).minCoeff()), 1e-3);
  EXPECT_NEAR(fr->factors.height_px, h, 1e-3);
}

TEST(SceneRender, FramesDoNotDependOnRenderOrder) {
  const BackgroundLibrary bg = testing::ProceduralBackgrounds();
  const SequenceScene a = MakeScene(Domain::kStreet, 8, 5, bg), b = MakeScene(Domain::kStreet, 8, 5, bg);
  auto a3 = a.Render(3);
  auto b1 = b.Render(1);
  auto b3 = b.Render(3);
  ASSERT_TRUE(a3.ok() && b1.ok() && b3.ok());
  EXPECT_EQ(cv::norm(a3->image, b3->image, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(a3->mask, b3->mask, cv::NORM_INF), 0.0);
  EXPECT_EQ(a3->truth.pose, b3->truth.pose);
  EXPECT_EQ(a.Render(9).status().code(), base::StatusCode::kOutOfRange);
}

TEST(SceneRender, DomainsProduceTheirPersonSizesAndFactorRanges) {
  const BackgroundLibrary bg = testing::ProceduralBackgrounds();
  for (Domain domain : {Domain::kStudio, Domain::kStreet}) {
    const SceneOptions opt = SceneOptions::ForDomain(domain);
    int checked = 0;
    for (uint64_t seed = 0; seed < 24; ++seed) {
      const SequenceScene scene = MakeScene(domain, 100 + seed, 1, bg);
      auto fr = scene.Render(0);
      ASSERT_TRUE(fr.ok());
      const HiddenFactors& f = fr->factors;
      EXPECT_GE(f.occlusion, 0.0);
      EXPECT_LE(f.occlusion, 1.0);
      EXPECT_GE(f.truncation, 0.0);
      EXPECT_LE(f.truncation, 1.0);
      EXPECT_GE(f.contrast, 0.0);
      EXPECT_LE(f.contrast, 1.0);
      EXPECT_GE(f.clutter, 0.0);
      EXPECT_GE(f.blur_px, 0.0);
      if (scene.info().starts_truncated) continue;
      ++checked;
      // Sizes are sampled for an upright pose; bent poses and perspective move them a little.
      EXPECT_GT(f.height_px, 0.7 * opt.min_person_height_px) << ToString(domain) << " seed " << seed;
      EXPECT_LT(f.height_px, 1.3 * opt.max_person_height_px) << ToString(domain) << " seed " << seed;
      EXPECT_LT(f.truncation, 0.15);
    }
    EXPECT_GT(checked, 12);
  }
}

// A perfect estimator's weak-perspective silhouette (fitted to the true projection) matches the GT mask.
TEST(SceneRender, PerfectEstimatorSilhouetteMatchesTheMask) {
  const BackgroundLibrary bg = testing::ProceduralBackgrounds();
  auto est = SimGraphCmr::Create(Model(), testing::PerfectEstimator());
  ASSERT_TRUE(est.ok());
  std::vector<double> ious;
  for (uint64_t seed = 0; seed < 12; ++seed) {
    const SequenceScene scene = MakeScene(Domain::kStudio, 300 + seed, 1, bg);
    auto fr = scene.Render(0);
    ASSERT_TRUE(fr.ok());
    base::Rng rng(seed);
    auto state = (*est)->NewSequence(rng);
    auto pred = (*est)->Predict(fr->truth, fr->factors, state.get(), rng);
    ASSERT_TRUE(pred.ok());
    EXPECT_TRUE(pred->vertices.isApprox(fr->truth.vertices_m, 1e-5f));
    auto sil = render::RenderSilhouetteWeak(pred->vertices, Model().faces(), pred->camera);
    ASSERT_TRUE(sil.ok());
    const cv::Mat full = render::UncropMask(*sil, fr->truth.crop, fr->mask.cols, fr->mask.rows);
    const double inter = cv::countNonZero(full & fr->mask), uni = cv::countNonZero(full | fr->mask);
    ious.push_back(inter / uni);
  }
  std::sort(ious.begin(), ious.end());
  EXPECT_GT(ious[ious.size() / 2], 0.88) << "median IoU of a perfect estimator";
  EXPECT_GT(ious[1], 0.75);
}

}  // namespace
}  // namespace posewatch::synth

#include "posewatch/base/threads.h"

namespace posewatch::synth {
namespace {

TEST(SceneRender, ConcurrentRenderingGivesTheSerialResults) {
  const BackgroundLibrary bg = testing::ProceduralBackgrounds();
  auto scene = SequenceScene::Create(body::BodyModel::Builtin(), bg, SceneOptions::Street(), 6, base::Rng(41));
  ASSERT_TRUE(scene.ok());
  std::vector<cv::Mat> serial(6), parallel(6);
  for (int f = 0; f < 6; ++f) serial[static_cast<size_t>(f)] = scene->Render(f).value().image;
  base::ParallelFor(6, [&](int64_t f) { parallel[static_cast<size_t>(f)] = scene->Render(static_cast<int>(f)).value().image; }, 3);
  for (int f = 0; f < 6; ++f) {
    EXPECT_EQ(cv::norm(serial[static_cast<size_t>(f)], parallel[static_cast<size_t>(f)], cv::NORM_INF), 0.0) << f;
  }
}

}  // namespace
}  // namespace posewatch::synth
