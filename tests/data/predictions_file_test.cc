// The predictions file: keys, dtypes, shapes, row order, NaN rows for invalid estimates, and the data module
// reading it back through the --predictions override.
#include "posewatch/data/predictions_file.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "data/fake_estimator.h"
#include "posewatch/data/dataset.h"
#include "posewatch/data/estimate_dataset.h"
#include "posewatch/data/true_losses.h"
#include "posewatch/io/npy.h"

namespace posewatch::data {
namespace {

using estimator::Estimate;

using testing::FakeImageEstimator;
using testing::FreshTempDir;
using testing::TinySplit;

// A valid estimate whose every value encodes its row, so that a row permutation would show.
Estimate RowEstimate(int row, int V, int B) {
  Estimate e;
  e.valid = true;
  e.vertices = geometry::Points3f::Constant(V, 3, 0.f);
  for (int v = 0; v < V; ++v) e.vertices.row(v) << row, v, -row;
  e.camera = {1.0 + row, 0.1 * row, -0.1 * row};
  e.rotmat = body::IdentityRotations();
  e.rotmat[5](0, 1) = static_cast<float>(row);
  for (int k = 0; k < 72; ++k) e.pose[static_cast<size_t>(k)] = static_cast<float>(row * 100 + k);
  e.betas.assign(static_cast<size_t>(B), static_cast<float>(row));
  return e;
}

TEST(WritePredictionsNpz, WritesGraphCmrKeysDtypesShapesInRowOrder) {
  const std::string path = FreshTempDir("contract") + "/pred.npz";
  const int V = 7, B = 4;
  std::vector<Estimate> es = {RowEstimate(0, V, B), RowEstimate(1, V, B), RowEstimate(2, V, B)};
  ASSERT_TRUE(WritePredictionsNpz(path, es).ok());
  auto npz = io::NpzReader::Open(path);
  ASSERT_TRUE(npz.ok());
  EXPECT_EQ(npz->keys(), (std::vector<std::string>{"pred_vertices", "pred_camera", "pred_rotmat", "pred_betas",
                                                    "pred_pose"}));
  const std::vector<std::pair<std::string, std::vector<int64_t>>> shapes = {
      {"pred_vertices", {3, V, 3}}, {"pred_camera", {3, 3}}, {"pred_rotmat", {3, 24, 3, 3}},
      {"pred_betas", {3, B}},       {"pred_pose", {3, 72}}};
  for (const auto& [key, shape] : shapes) {
    auto a = npz->Read(key);
    ASSERT_TRUE(a.ok()) << key;
    EXPECT_EQ(a->dtype(), io::DType::kFloat32) << key;
    EXPECT_EQ(a->shape(), shape) << key;
  }
  auto verts = npz->GetFloat32("pred_vertices", {3, V, 3});
  auto cams = npz->GetFloat32("pred_camera", {3, 3});
  auto rot = npz->GetFloat32("pred_rotmat", {3, 24, 3, 3});
  auto betas = npz->GetFloat32("pred_betas", {3, B});
  auto pose = npz->GetFloat32("pred_pose", {3, 72});
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(verts->data[static_cast<size_t>((i * V + 6) * 3 + 0)], static_cast<float>(i));
    EXPECT_EQ(verts->data[static_cast<size_t>((i * V + 6) * 3 + 1)], 6.f);
    EXPECT_FLOAT_EQ(cams->data[static_cast<size_t>(i * 3)], 1.f + i);
    EXPECT_FLOAT_EQ(cams->data[static_cast<size_t>(i * 3 + 1)], 0.1f * i);
    EXPECT_EQ(rot->data[static_cast<size_t>(i * 216 + 5 * 9 + 1)], static_cast<float>(i));  // [i,5,0,1]
    EXPECT_EQ(rot->data[static_cast<size_t>(i * 216 + 5 * 9 + 0)], 1.f);
    EXPECT_EQ(betas->data[static_cast<size_t>(i * B + B - 1)], static_cast<float>(i));
    EXPECT_EQ(pose->data[static_cast<size_t>(i * 72 + 71)], static_cast<float>(i * 100 + 71));
  }
}

TEST(WritePredictionsNpz, InvalidEstimateIsARowOfNaNNeverZeros) {
  const std::string path = FreshTempDir("nan") + "/pred.npz";
  std::vector<Estimate> es = {RowEstimate(0, 5, 2), Estimate{}, RowEstimate(2, 5, 2)};
  es[1].reason = "image: unreadable";
  ASSERT_TRUE(WritePredictionsNpz(path, es).ok());
  auto npz = io::NpzReader::Open(path);
  ASSERT_TRUE(npz.ok());
  for (const std::string key : {"pred_vertices", "pred_camera", "pred_rotmat", "pred_betas", "pred_pose"}) {
    auto a = npz->GetFloat32(key, std::vector<int64_t>(npz->Read(key)->shape().size(), -1));
    ASSERT_TRUE(a.ok()) << key;
    const int64_t row = a->size() / 3;
    for (int64_t k = 0; k < row; ++k) {
      EXPECT_TRUE(std::isnan(a->data[static_cast<size_t>(row + k)])) << key << " element " << k;
      EXPECT_FALSE(std::isnan(a->data[static_cast<size_t>(k)])) << key;
      EXPECT_FALSE(std::isnan(a->data[static_cast<size_t>(2 * row + k)])) << key;
    }
  }
}

TEST(WritePredictionsNpz, AllInvalidNeedsAnExplicitShape) {
  const std::string dir = FreshTempDir("all_invalid");
  std::vector<Estimate> es(2);
  base::Status s = WritePredictionsNpz(dir + "/a.npz", es);
  EXPECT_EQ(s.code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("none of the 2"), std::string::npos);
  ASSERT_TRUE(WritePredictionsNpz(dir + "/b.npz", es, {6, 3}).ok());
  auto npz = io::NpzReader::Open(dir + "/b.npz");
  auto cams = npz->GetFloat32("pred_camera", {2, 3});
  ASSERT_TRUE(cams.ok());
  for (float c : cams->data) EXPECT_TRUE(std::isnan(c));
  EXPECT_TRUE(npz->GetFloat32("pred_vertices", {2, 6, 3}).ok());
}

TEST(WritePredictionsNpz, MismatchedExtentsAreInvalidArgumentNamingTheRow) {
  const std::string dir = FreshTempDir("mismatch");
  std::vector<Estimate> es = {RowEstimate(0, 5, 2), RowEstimate(1, 6, 2)};
  base::Status s = WritePredictionsNpz(dir + "/a.npz", es);
  EXPECT_EQ(s.code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("estimate 1 has V=6"), std::string::npos) << s.message();
  s = WritePredictionsNpz(dir + "/b.npz", {RowEstimate(0, 5, 2)}, {5, 3});
  EXPECT_EQ(s.code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("estimate 0: expected V=5, B=3, F=0, found V=5, B=2, F=0"), std::string::npos) << s.message();
  EXPECT_EQ(WritePredictionsNpz(dir + "/c.npz", {}, {0, 3}).code(), base::StatusCode::kInvalidArgument);
  EXPECT_FALSE(std::filesystem::exists(dir + "/a.npz"));
  EXPECT_EQ(WritePredictionsNpz(dir + "/no/such/dir/d.npz", {RowEstimate(0, 5, 2)}).code(),
            base::StatusCode::kNotFound);
}

TEST(WritePredictionsNpz, ReadsBackThroughThePredictionsOverrideWithNaNRowsAsNoOutput) {
  const std::string dir = TinySplit("readback", 1, 3);
  auto ds = data::Dataset::Open(dir);
  ASSERT_TRUE(ds.ok());
  FakeImageEstimator fake;
  auto r = EstimateDataset(*ds, fake);
  ASSERT_TRUE(r.ok());
  r->estimates[2] = Estimate{};  // as if its image had been unreadable
  const std::string path = dir + "/fake_pred.npz";
  ASSERT_TRUE(WritePredictionsNpz(path, r->estimates).ok());
  data::DatasetOverrides ov;
  ov.predictions = path;
  auto back = data::Dataset::Open(dir, ov);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  for (int64_t i = 0; i < 2; ++i) {
    auto p = back->prediction(i);
    ASSERT_TRUE(p.ok());
    EXPECT_TRUE(p->vertices.isApprox(r->estimates[i].vertices));
    EXPECT_FLOAT_EQ(static_cast<float>(p->camera.s), static_cast<float>(r->estimates[i].camera.s));
  }
  auto p2 = back->prediction(2);
  ASSERT_TRUE(p2.ok());
  EXPECT_TRUE(std::isnan(p2->camera.s));
  EXPECT_FALSE(p2->camera.IsUsable());
  auto losses = data::ComputeDatasetLosses(*back, {});
  ASSERT_TRUE(losses.ok()) << losses.status().ToString();
  EXPECT_TRUE(std::isfinite(losses->per_sample[0].mpjpe_mm));
  EXPECT_TRUE(std::isnan(losses->per_sample[2].mpjpe_mm));
  EXPECT_TRUE(std::isnan(losses->per_sample[2].rec_mm));
  EXPECT_EQ(losses->per_sample[2].mask_iou, 0.0);
}

}  // namespace
}  // namespace posewatch::data

namespace posewatch::data {
namespace {

using estimator::Estimate;

TEST(WritePredictionsNpz, WritesFeaturesWhenTheEstimatesCarryThemWithNaNRowsForInvalid) {
  const std::string path = FreshTempDir("features") + "/pred.npz";
  std::vector<Estimate> es = {RowEstimate(0, 5, 2), Estimate{}, RowEstimate(2, 5, 2)};
  es[0].features = {1.f, 2.f, 3.f};
  es[2].features = {4.f, 5.f, 6.f};
  ASSERT_TRUE(WritePredictionsNpz(path, es).ok());
  auto npz = io::NpzReader::Open(path);
  ASSERT_TRUE(npz.ok());
  auto f = npz->GetFloat32("pred_features", {3, 3});
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  EXPECT_EQ(f->data[0], 1.f);
  EXPECT_TRUE(std::isnan(f->data[3]));
  EXPECT_EQ(f->data[8], 6.f);
  // Two valid estimates with different feature lengths cannot share one array.
  es[2].features = {4.f};
  auto s = WritePredictionsNpz(path, es);
  EXPECT_EQ(s.code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("F=1"), std::string::npos) << s.message();
}

}  // namespace
}  // namespace posewatch::data
