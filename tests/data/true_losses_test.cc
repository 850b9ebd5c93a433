// The true losses on the real-data fixtures against values computed independently in numpy by
// tests/fixtures/data/make_real_fixtures.py (its own LBS, Procrustes, and integer re-implementation of GraphCMR's
// silhouette coverage rule with GraphCMR's uncrop), plus LossComputer's contract.
#include "posewatch/data/true_losses.h"

#include <gtest/gtest.h>

#include <cmath>

#include "data/test_util.h"
#include "posewatch/io/csv.h"

namespace posewatch::data {
namespace {
using base::StatusCode;
using testing::NearOrBothNan;
using testing::ReadExpected;
using testing::Real;

// Float32 forward passes and regressions against float64 numpy: a few micrometres.
constexpr double kJointTolMm = 5e-3;
constexpr double kShapeTolMm = 1e-2;
// Same integer coverage rule and the same uncrop: the masks agree pixel for pixel.
constexpr double kIouTol = 1e-12;

bool Contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

void ExpectMatches(const std::string& json, const DatasetOverrides& overrides, const std::string& dataset,
                   const std::string& mesh, int expect_mpjpe, int expect_shape, int expect_iou) {
  auto ds = Dataset::Open(Real(json), overrides);
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  auto losses = ComputeDatasetLosses(*ds);
  ASSERT_TRUE(losses.ok()) << losses.status().ToString();
  const auto expected = ReadExpected(dataset, mesh);
  ASSERT_EQ(expected.size(), losses->per_sample.size());
  int mpjpe = 0, shape = 0, iou = 0;
  for (size_t i = 0; i < expected.size(); ++i) {
    const TrueLosses& l = losses->per_sample[i];
    EXPECT_TRUE(NearOrBothNan(expected[i].mpjpe_mm, l.mpjpe_mm, kJointTolMm)) << dataset << " sample " << i << " mpjpe";
    EXPECT_TRUE(NearOrBothNan(expected[i].rec_mm, l.rec_mm, kJointTolMm)) << dataset << " sample " << i << " rec";
    EXPECT_TRUE(NearOrBothNan(expected[i].shape_mm, l.shape_mm, kShapeTolMm)) << dataset << " sample " << i << " shape";
    EXPECT_TRUE(NearOrBothNan(expected[i].mask_iou, l.mask_iou, kIouTol)) << dataset << " sample " << i << " iou";
    mpjpe += std::isfinite(l.mpjpe_mm);
    shape += std::isfinite(l.shape_mm);
    iou += std::isfinite(l.mask_iou);
  }
  // The expected file itself must exercise the losses (a test comparing NaN with NaN proves nothing).
  EXPECT_EQ(mpjpe, expect_mpjpe);
  EXPECT_EQ(shape, expect_shape);
  EXPECT_EQ(iou, expect_iou);
}

TEST(TrueLossesReal, Human36mJointLossesMatchNumpyIncludingMissingJoints) {
  // Sample 5 has no joint GT (NaN), sample 7 two joints (MPJPE, no REC), sample 3 two joints missing.
  ExpectMatches("h36m_p2.json", {}, "h36m_p2", "pred_vertices", 23, 0, 0);
}

TEST(TrueLossesReal, Human36mWithGraphCmrSmplVerticesMatchesNumpy) {
  DatasetOverrides o;
  o.mesh = "pred_vertices_smpl";
  ExpectMatches("h36m_p2.json", o, "h36m_p2", "pred_vertices_smpl", 23, 0, 0);
}

TEST(TrueLossesReal, LspMaskIouMatchesNumpyRenderingAndUncrop) {
  // Samples 4 (s = 0.3, beyond the far plane), 9 (s < 0) and 13 (NaN camera) render nothing: IoU 0.
  ExpectMatches("lsp.json", {}, "lsp", "pred_vertices", 0, 0, 24);
}

TEST(TrueLossesReal, Up3dShapeErrorFromSpinParametersMatchesNumpy) {
  ExpectMatches("up3d.json", {}, "up3d", "parameters", 24, 24, 0);
}

TEST(TrueLossesReal, ThreeDpwUsesGenderedGroundTruthMeshesAndJoints) {
  ExpectMatches("3dpw.json", {}, "3dpw", "pred_vertices", 24, 24, 0);
}

TEST(TrueLossesReal, MpiInf3dhpJointLossesMatchNumpy) {
  ExpectMatches("mpi_inf_3dhp.json", {}, "mpi_inf_3dhp", "pred_vertices", 24, 0, 0);
}

TEST(TrueLossesReal, ThreeDpwWithoutGenderedModelsGivesOtherShapeErrors) {
  auto spec = LoadDatasetSpec(Real("3dpw.json"));
  ASSERT_TRUE(spec.ok());
  spec->body_model_male.clear();
  spec->body_model_female.clear();
  auto ds = Dataset::Open(*spec);
  ASSERT_TRUE(ds.ok());
  auto losses = ComputeDatasetLosses(*ds);
  ASSERT_TRUE(losses.ok());
  const auto expected = ReadExpected("3dpw", "pred_vertices");
  int differ = 0;
  for (size_t i = 0; i < expected.size(); ++i) differ += std::abs(expected[i].shape_mm - losses->per_sample[i].shape_mm) > 1.0;
  EXPECT_GT(differ, 12);  // the gendered templates are 6 % larger / smaller
}

TEST(TrueLossesReal, LspDatasetLevelAccuracyAndF1MatchGraphCmrCounts) {
  auto ds = Dataset::Open(Real("lsp.json"));
  ASSERT_TRUE(ds.ok());
  auto losses = ComputeDatasetLosses(*ds);
  ASSERT_TRUE(losses.ok()) << losses.status().ToString();
  auto table = io::ReadCsv(Real("expected_mask_summary.csv"));
  ASSERT_TRUE(table.ok());
  ASSERT_EQ(table->num_rows(), 1);
  auto col = [&](const char* name) {
    double v = 0;
    EXPECT_TRUE(io::ParseCsvDouble(table->row(0)[static_cast<size_t>(*table->ColumnIndex(name))], &v));
    return v;
  };
  const metrics::MaskConfusion& c = losses->mask_confusion;
  EXPECT_EQ(c.tp, static_cast<int64_t>(col("tp")));
  EXPECT_EQ(c.fp, static_cast<int64_t>(col("fp")));
  EXPECT_EQ(c.fn, static_cast<int64_t>(col("fn")));
  EXPECT_EQ(c.tn, static_cast<int64_t>(col("tn")));
  EXPECT_NEAR(c.Accuracy(), col("accuracy"), 1e-12);
  EXPECT_NEAR(c.MeanF1(), col("mean_f1"), 1e-12);
  EXPECT_EQ(losses->samples_with_mask, 24);
  EXPECT_EQ(c.total(), 24 * 64 * 48);
}

TEST(TrueLossesReal, ResultsDoNotDependOnTheThreadCount) {
  auto ds = Dataset::Open(Real("lsp.json"));
  ASSERT_TRUE(ds.ok());
  DatasetLossOptions one, two;
  one.threads = 1;
  two.threads = 2;
  auto a = ComputeDatasetLosses(*ds, one);
  auto b = ComputeDatasetLosses(*ds, two);
  ASSERT_TRUE(a.ok() && b.ok());
  for (size_t i = 0; i < a->per_sample.size(); ++i) EXPECT_EQ(a->per_sample[i].mask_iou, b->per_sample[i].mask_iou);
  EXPECT_EQ(a->mask_confusion.tp, b->mask_confusion.tp);
}

TEST(TrueLossesReal, JointsFromSmplGroundTruthCanBeSwitchedOff) {
  auto ds = Dataset::Open(Real("up3d.json"));
  ASSERT_TRUE(ds.ok());
  DatasetLossOptions o;
  o.losses.joints_from_smpl_gt = false;
  auto losses = ComputeDatasetLosses(*ds, o);
  ASSERT_TRUE(losses.ok());
  for (const TrueLosses& l : losses->per_sample) {
    EXPECT_TRUE(std::isnan(l.mpjpe_mm));
    EXPECT_TRUE(std::isfinite(l.shape_mm));
  }
}

// ---- Errors.
TEST(TrueLossesErrors, JointGroundTruthWithoutRegressorIsFailedPreconditionNamingTheFlag) {
  auto spec = LoadDatasetSpec(Real("h36m_p2.json"));
  ASSERT_TRUE(spec.ok());
  spec->regressor.clear();
  auto ds = Dataset::Open(*spec);
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  auto losses = ComputeDatasetLosses(*ds);
  ASSERT_FALSE(losses.ok());
  EXPECT_EQ(losses.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_TRUE(Contains(losses.status().message(), "--regressor")) << losses.status().message();
  // Per sample too.
  auto computer = LossComputer::ForDataset(*ds);
  ASSERT_TRUE(computer.ok());
  EXPECT_FALSE(computer->has_regressor());
  auto pred = ds->prediction(0);
  ASSERT_TRUE(pred.ok());
  EXPECT_EQ(computer->Compute(ds->sample(0), pred->vertices, pred->camera, cv::Mat()).status().code(),
            StatusCode::kFailedPrecondition);
}

TEST(TrueLossesErrors, MissingMasksFailBeforeAnyWork) {
  DatasetOverrides o;
  o.mask_root = Real("h36m");
  auto ds = Dataset::Open(Real("lsp.json"), o);
  ASSERT_TRUE(ds.ok());
  int calls = 0;
  DatasetLossOptions opts;
  opts.progress = [&](const base::ProgressUpdate&) { return ++calls > 0; };
  auto losses = ComputeDatasetLosses(*ds, opts);
  ASSERT_FALSE(losses.ok());
  EXPECT_EQ(losses.status().code(), StatusCode::kNotFound);
  EXPECT_TRUE(Contains(losses.status().message(), "24 of 24 masks")) << losses.status().message();
  EXPECT_EQ(calls, 0);
}

TEST(TrueLossesErrors, PredictedVertexCountDifferentFromModelIsInvalidArgumentWithBothCounts) {
  auto ds = Dataset::Open(Real("h36m_p2.json"));
  ASSERT_TRUE(ds.ok());
  auto computer = LossComputer::ForDataset(*ds);
  ASSERT_TRUE(computer.ok());
  geometry::Points3f wrong = geometry::Points3f::Zero(100, 3);
  auto r = computer->Compute(ds->sample(0), wrong, {0.9, 0, 0}, cv::Mat());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(r.status().message(), "100 vertices")) << r.status().message();
  EXPECT_TRUE(Contains(r.status().message(), "115")) << r.status().message();
}

TEST(TrueLossesErrors, WithoutPredictionsIsFailedPrecondition) {
  auto ds = Dataset::Open(Real("h36m_p2.npz"));
  ASSERT_TRUE(ds.ok());
  EXPECT_EQ(ComputeDatasetLosses(*ds).status().code(), StatusCode::kFailedPrecondition);
}

TEST(TrueLossesErrors, ProgressReturningFalseCancels) {
  auto ds = Dataset::Open(Real("mpi_inf_3dhp.json"));
  ASSERT_TRUE(ds.ok());
  DatasetLossOptions o;
  o.threads = 1;
  o.progress = [](const base::ProgressUpdate& u) { return u.done < 3; };
  EXPECT_EQ(ComputeDatasetLosses(*ds, o).status().code(), StatusCode::kCancelled);
}

TEST(LossComputerTest, RegressorWithoutSeventeenRowsIsInvalidArgument) {
  auto model = body::BodyModel::LoadNpz(Real("body/smpl_neutral.npz"));
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  ASSERT_TRUE(model->AddRegressor("h36m", geometry::MatrixXfR::Constant(5, 115, 1.0f / 115)).ok());
  auto c = LossComputer::Create(*model);
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.status().code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(c.status().message(), "5 rows"));
}

TEST(LossComputerTest, OptionsDefaultsAreValidAndEachConstraintIsChecked) {
  EXPECT_TRUE(LossComputer::Options{}.Validate().ok());
  LossComputer::Options a;
  a.crop_size = 4;
  EXPECT_EQ(a.Validate().code(), StatusCode::kInvalidArgument);
  LossComputer::Options b;
  b.regressor = "";
  EXPECT_EQ(b.Validate().code(), StatusCode::kInvalidArgument);
  LossComputer::Options c;
  c.raster.z_near_m = 200.0;
  EXPECT_EQ(c.Validate().code(), StatusCode::kInvalidArgument);
}

TEST(LossComputerTest, CropMaskIouOfKnownOverlap) {
  auto ds = Dataset::Open(Real("lsp.json"));
  ASSERT_TRUE(ds.ok());
  auto computer = LossComputer::ForDataset(*ds);
  ASSERT_TRUE(computer.ok());
  cv::Mat a = cv::Mat::zeros(224, 224, CV_8UC1), b = cv::Mat::zeros(224, 224, CV_8UC1);
  a(cv::Rect(0, 0, 100, 100)).setTo(255);  // 10 000 px
  b(cv::Rect(50, 0, 100, 100)).setTo(1);   // 10 000 px, 5 000 shared
  EXPECT_DOUBLE_EQ(computer->CropMaskIoU(a, b), 5000.0 / 15000.0);
}

TEST(LossComputerTest, GroundTruthJointsComeFromSOrFromTheGroundTruthMesh) {
  auto h36m = Dataset::Open(Real("h36m_p2.json"));
  auto up3d = Dataset::Open(Real("up3d.json"));
  ASSERT_TRUE(h36m.ok() && up3d.ok());
  auto c1 = LossComputer::ForDataset(*h36m);
  auto c2 = LossComputer::ForDataset(*up3d);
  ASSERT_TRUE(c1.ok() && c2.ok());
  auto from_s = c1->GroundTruthJoints(h36m->sample(2), nullptr);
  ASSERT_TRUE(from_s.ok() && from_s->has_value());
  EXPECT_EQ(**from_s, h36m->sample(2).joints3d);
  auto from_mesh = c2->GroundTruthJoints(up3d->sample(2), nullptr);
  ASSERT_TRUE(from_mesh.ok() && from_mesh->has_value());
  const metrics::GtJoints24& j = **from_mesh;
  EXPECT_EQ(j(14, 3), 1.0f);                            // the pelvis slot, confidence 1
  EXPECT_EQ(j.row(14).head<3>().norm(), 0.0f);          // pelvis-centred
  EXPECT_EQ(j(13, 3), 0.0f);                            // the LSP head top is not an H36M joint
  EXPECT_EQ(j.col(3).sum(), 17.0f);                     // 17 joints
  auto lsp = Dataset::Open(Real("lsp.json"));
  ASSERT_TRUE(lsp.ok());
  auto c3 = LossComputer::ForDataset(*lsp);
  ASSERT_TRUE(c3.ok());
  auto none = c3->GroundTruthJoints(lsp->sample(0), nullptr);  // 2D joints only
  ASSERT_TRUE(none.ok());
  EXPECT_FALSE(none->has_value());
}

}  // namespace
}  // namespace posewatch::data
