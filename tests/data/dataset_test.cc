// Reading the GraphCMR/SPIN dataset and prediction layouts: the fixtures of tests/fixtures/data/ (written by
// make_real_fixtures.py with numpy) reproduce each format's key names, dtypes and quirks.
#include "posewatch/data/dataset.h"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <filesystem>
#include <fstream>

#include "data/test_util.h"
#include "posewatch/base/file.h"
#include "posewatch/io/image_header.h"
#include "posewatch/io/npy.h"

namespace posewatch::data {
namespace {
using base::StatusCode;
using testing::Real;
using testing::TempDir;
namespace fs = std::filesystem;

bool Contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

io::NpzReader OpenNpz(const std::string& path) {
  auto r = io::NpzReader::Open(path);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  return std::move(*r);
}

// ---- The fixtures really carry the quirks the readers must handle (so a regenerated fixture cannot lose them).
TEST(RealFixtures, CarryTheFormatQuirksOfTheRealFiles) {
  auto h36m = OpenNpz(Real("h36m_p2.npz"));
  auto names = h36m.Read("imgname");
  ASSERT_TRUE(names.ok());
  EXPECT_EQ(names->dtype(), io::DType::kBytes);
  EXPECT_EQ(names->item_size(), 17);  // |S17
  auto lsp = OpenNpz(Real("lsp_test.npz"));
  auto lsp_names = lsp.Read("imgname");
  ASSERT_TRUE(lsp_names.ok());
  EXPECT_EQ(lsp_names->dtype(), io::DType::kUnicode);
  EXPECT_EQ(lsp_names->item_size(), 4 * 17);  // <U17
  auto center = lsp.Read("center");
  ASSERT_TRUE(center.ok());
  EXPECT_EQ(center->dtype(), io::DType::kInt64);
  auto reg = io::ReadNpy(Real("body/J_regressor_h36m.npy"));
  ASSERT_TRUE(reg.ok());
  EXPECT_TRUE(reg->was_fortran_order());
  EXPECT_EQ(reg->shape(), (std::vector<int64_t>{17, 115}));
  auto smpl = OpenNpz(Real("body/smpl_neutral.npz"));
  auto kintree = smpl.Read("kintree_table");
  ASSERT_TRUE(kintree.ok());
  EXPECT_EQ(kintree->dtype(), io::DType::kUInt32);
  auto posedirs = smpl.GetFloat32("posedirs", {115, 3, 207});
  ASSERT_TRUE(posedirs.ok());
  int64_t nonzero = 0;
  for (float v : posedirs->data) nonzero += v != 0.0f;
  EXPECT_GT(nonzero, 1000);
  EXPECT_FALSE(OpenNpz(Real("body/smpl_male.npz")).Has("posedirs"));  // optional key absent
}

// ---- Dataset readers, one per format.
TEST(DatasetOpen, ReadsHuman36mWithBytesNamesStrippedOfNulPadding) {
  auto ds = Dataset::Open(Real("h36m_p2.json"));
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  ASSERT_EQ(ds->size(), 24);
  EXPECT_EQ(ds->spec().name, "h36m-p2");
  EXPECT_EQ(ds->sample(0).imgname, "images/s9_00.png");    // 16 of 17 bytes: one NUL stripped
  EXPECT_EQ(ds->sample(12).imgname, "images/s11_12.png");  // all 17
  const Sample& s = ds->sample(3);
  EXPECT_TRUE(s.has_joints3d);
  EXPECT_FALSE(s.has_joints2d);
  EXPECT_FALSE(s.has_smpl);
  EXPECT_TRUE(s.maskname.empty());
  auto S = OpenNpz(Real("h36m_p2.npz")).GetFloat64("S", {24, 24, 4});
  ASSERT_TRUE(S.ok());
  for (int j = 0; j < 24; ++j) {
    for (int c = 0; c < 4; ++c) EXPECT_FLOAT_EQ(s.joints3d(j, c), S->data[static_cast<size_t>((3 * 24 + j) * 4 + c)]);
  }
  EXPECT_EQ(s.joints3d(0, 3), 0.0f);  // a missing joint keeps confidence 0
  EXPECT_EQ(ds->sample(5).joints3d.col(3).sum(), 0.0f);
  EXPECT_TRUE(ds->has_predictions());
  EXPECT_EQ(ds->mesh_source(), MeshSource::kPredVertices);
  EXPECT_EQ(ds->body_model().num_vertices(), 115);
  EXPECT_TRUE(ds->body_model().HasRegressor("h36m"));
}

TEST(DatasetOpen, ReadsLspWithUnicodeNamesIntegerCentresMasksAndParts) {
  auto ds = Dataset::Open(Real("lsp.json"));
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  ASSERT_EQ(ds->size(), 24);
  const Sample& s = ds->sample(1);
  EXPECT_EQ(s.imgname, "images/im1002.png");
  EXPECT_EQ(s.maskname, "masks/im1002_segmentation.png");
  EXPECT_EQ(s.partname, "parts/im1002_part.png");
  auto center = OpenNpz(Real("lsp_test.npz")).GetInt64("center", {24, 2});
  ASSERT_TRUE(center.ok());
  EXPECT_EQ(s.crop.center_px.x(), static_cast<double>(center->data[2]));
  EXPECT_EQ(s.crop.center_px.y(), static_cast<double>(center->data[3]));
  EXPECT_TRUE(s.crop.IsValid());
  EXPECT_TRUE(s.has_joints2d);
  EXPECT_FALSE(s.has_joints3d);
  EXPECT_FALSE(s.has_smpl);
  EXPECT_EQ(ds->spec().mask_root, fs::path(Real("lsp/upi-s1h")).lexically_normal().string());

  auto image = ds->LoadImage(1);
  ASSERT_TRUE(image.ok()) << image.status().ToString();
  EXPECT_EQ(image->type(), CV_8UC3);
  EXPECT_EQ(image->cols, 64);
  EXPECT_EQ(image->rows, 48);
  auto mask = ds->LoadMask(1);
  ASSERT_TRUE(mask.ok()) << mask.status().ToString();
  EXPECT_EQ(mask->type(), CV_8UC1);
  EXPECT_EQ(mask->size(), image->size());
  EXPECT_GT(cv::countNonZero(*mask), 20);
  auto parts = ds->LoadPartMask(1);
  ASSERT_TRUE(parts.ok()) << parts.status().ToString();
  double lo = 0, hi = 0;
  cv::minMaxLoc(*parts, &lo, &hi);
  EXPECT_EQ(lo, 0.0);
  EXPECT_EQ(hi, 2.0);
  EXPECT_EQ(cv::countNonZero(*parts), cv::countNonZero(*mask));  // labelled exactly on the person
}

TEST(DatasetOpen, ReadsUp3dPoseShapeAndPartWithSpinParametricPredictions) {
  auto ds = Dataset::Open(Real("up3d.json"));
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  const Sample& s = ds->sample(2);
  EXPECT_TRUE(s.has_smpl);
  EXPECT_TRUE(s.has_joints2d);
  EXPECT_FALSE(s.has_joints3d);
  EXPECT_EQ(s.betas.size(), 10u);
  auto pose = OpenNpz(Real("up3d_test.npz")).GetFloat64("pose", {24, 72});
  ASSERT_TRUE(pose.ok());
  EXPECT_FLOAT_EQ(s.pose[5], pose->data[2 * 72 + 5]);
  // SPIN's result file has no meshes: the mesh is the body model at the predicted (axis-angle) parameters.
  EXPECT_EQ(ds->mesh_source(), MeshSource::kParameters);
  auto pred = ds->prediction(2);
  ASSERT_TRUE(pred.ok()) << pred.status().ToString();
  auto spin = OpenNpz(Real("up3d_spin_results.npz"));
  auto pp = spin.GetFloat32("pose", {24, 72});
  auto pb = spin.GetFloat32("betas", {24, 10});
  auto pc = spin.GetFloat32("camera", {24, 3});
  ASSERT_TRUE(pp.ok() && pb.ok() && pc.ok());
  auto expected = ds->body_model().ForwardAxisAngle(
      std::vector<float>(pp->data.begin() + 2 * 72, pp->data.begin() + 3 * 72),
      std::vector<float>(pb->data.begin() + 20, pb->data.begin() + 30));
  ASSERT_TRUE(expected.ok());
  EXPECT_LT((pred->vertices - expected->vertices).cwiseAbs().maxCoeff(), 1e-5f);
  EXPECT_FLOAT_EQ(static_cast<float>(pred->camera.s), pc->data[6]);
  ASSERT_TRUE(pred->rotmat.has_value());
  ASSERT_TRUE(pred->betas.has_value());
}

TEST(DatasetOpen, Reads3dpwGenderAndPicksTheGenderedGroundTruthModel) {
  auto ds = Dataset::Open(Real("3dpw.json"));
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  EXPECT_FALSE(ds->spec().in_distribution);
  auto male = body::BodyModel::LoadNpz(Real("body/smpl_male.npz"));
  auto female = body::BodyModel::LoadNpz(Real("body/smpl_female.npz"));
  ASSERT_TRUE(male.ok() && female.ok());
  int seen_m = 0, seen_f = 0;
  for (const Sample& s : ds->samples()) {
    ASSERT_TRUE(s.gender == "m" || s.gender == "f") << s.gender;
    const body::BodyModel& gt = ds->ground_truth_model(s);
    const body::BodyModel& want = s.gender == "m" ? *male : *female;
    EXPECT_TRUE(gt.data().v_template.isApprox(want.data().v_template));
    EXPECT_TRUE(gt.HasRegressor("h36m"));  // --regressor reaches the gendered models too
    (s.gender == "m" ? seen_m : seen_f)++;
  }
  EXPECT_GT(seen_m, 0);
  EXPECT_GT(seen_f, 0);
  // Without gendered models the neutral one is used.
  auto spec = LoadDatasetSpec(Real("3dpw.json"));
  ASSERT_TRUE(spec.ok());
  spec->body_model_male.clear();
  spec->body_model_female.clear();
  auto neutral = Dataset::Open(*spec);
  ASSERT_TRUE(neutral.ok());
  EXPECT_EQ(&neutral->ground_truth_model(neutral->sample(0)), &neutral->body_model());
}

TEST(DatasetOpen, ReadsMpiInf3dhpPartAndS) {
  auto ds = Dataset::Open(Real("mpi_inf_3dhp.json"));
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  const Sample& s = ds->sample(2);
  EXPECT_TRUE(s.has_joints3d);
  EXPECT_TRUE(s.has_joints2d);
  EXPECT_FALSE(s.has_smpl);
  EXPECT_EQ(s.imgname, "mpi_inf_3dhp_test_set/TS3/imageSequence/img_000075.jpg");
  EXPECT_EQ(s.joints3d(1, 3), 0.0f);
  EXPECT_EQ(s.joints3d(0, 3), 1.0f);
}

// ---- Predictions.
TEST(DatasetPredictions, FolderOfBatchesIsConcatenatedInNaturalNameOrder) {
  auto ds = Dataset::Open(Real("lsp.json"));
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  EXPECT_EQ(ds->num_prediction_files(), 12);
  // batch_10.npz holds samples 20 and 21; a lexical order would have put it third (samples 4, 5).
  for (int b : {0, 1, 2, 10, 11}) {
    auto npz = OpenNpz(Real("lsp_predictions/batch_" + std::to_string(b) + ".npz"));
    auto cam = npz.GetFloat32("pred_camera", {2, 3});
    auto verts = npz.GetFloat32("pred_vertices", {2, 115, 3});
    ASSERT_TRUE(cam.ok() && verts.ok());
    for (int r = 0; r < 2; ++r) {
      auto pred = ds->prediction(2 * b + r);
      ASSERT_TRUE(pred.ok()) << pred.status().ToString();
      const double s = cam->data[static_cast<size_t>(3 * r)];
      if (std::isnan(s)) {
        EXPECT_TRUE(std::isnan(pred->camera.s));
      } else {
        EXPECT_EQ(pred->camera.s, s) << "sample " << 2 * b + r;
      }
      EXPECT_EQ(pred->vertices(7, 1), verts->data[static_cast<size_t>((r * 115 + 7) * 3 + 1)]);
      EXPECT_FALSE(pred->rotmat.has_value());  // the batches carry no rotations
      ASSERT_TRUE(pred->betas.has_value());
    }
  }
}

TEST(DatasetPredictions, MeshChoiceSelectsGraphCmrSmplVertices) {
  DatasetOverrides o;
  o.mesh = "pred_vertices_smpl";
  auto ds = Dataset::Open(Real("h36m_p2.json"), o);
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  EXPECT_EQ(ds->mesh_source(), MeshSource::kPredVerticesSmpl);
  auto smpl = OpenNpz(Real("h36m_p2_predictions.npz")).GetFloat32("pred_vertices_smpl", {24, 115, 3});
  ASSERT_TRUE(smpl.ok());
  auto pred = ds->prediction(4);
  ASSERT_TRUE(pred.ok());
  EXPECT_EQ(pred->vertices(10, 2), smpl->data[(4 * 115 + 10) * 3 + 2]);
  ASSERT_TRUE(pred->rotmat.has_value());
  auto rot = OpenNpz(Real("h36m_p2_predictions.npz")).GetFloat32("pred_rotmat", {24, 24, 3, 3});
  ASSERT_TRUE(rot.ok());
  EXPECT_EQ((*pred->rotmat)[3](1, 2), rot->data[((4 * 24 + 3) * 3 + 1) * 3 + 2]);
}

TEST(DatasetPredictions, ParametersMeshIsTheBodyModelAtThePredictedRotations) {
  DatasetOverrides o;
  o.mesh = "parameters";
  auto ds = Dataset::Open(Real("h36m_p2.json"), o);
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  auto pred = ds->prediction(6);
  ASSERT_TRUE(pred.ok());
  // The fixture's pred_vertices_smpl is the numpy LBS of the same parameters.
  auto smpl = OpenNpz(Real("h36m_p2_predictions.npz")).GetFloat32("pred_vertices_smpl", {24, 115, 3});
  ASSERT_TRUE(smpl.ok());
  Eigen::Map<const geometry::Points3f> want(smpl->data.data() + 6 * 115 * 3, 115, 3);
  EXPECT_LT((pred->vertices - want).cwiseAbs().maxCoeff(), 2e-5f);
}

TEST(DatasetPredictions, LaterBatchIsValidatedWhenFirstReadAndNamesTheFile) {
  const std::string dir = TempDir("preds");
  for (int b = 0; b < 12; ++b) {
    fs::copy_file(Real("lsp_predictions/batch_" + std::to_string(b) + ".npz"),
                  dir + "/batch_" + std::to_string(b) + ".npz");
  }
  // batch_5: right sample count, wrong vertex count.
  io::NpzWriter w;
  std::vector<float> cams(6, 0.9f), verts(2 * 50 * 3, 0.0f);
  w.Add("pred_camera", io::NpyArray::FromFloat32({2, 3}, cams.data()));
  w.Add("pred_vertices", io::NpyArray::FromFloat32({2, 50, 3}, verts.data()));
  ASSERT_TRUE(w.Write(dir + "/batch_5.npz").ok());
  DatasetOverrides o;
  o.predictions = dir;
  auto ds = Dataset::Open(Real("lsp.json"), o);
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();  // only batch_0 is read in full at Open
  EXPECT_TRUE(ds->prediction(9).ok());
  auto bad = ds->prediction(10);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(bad.status().message(), "batch_5.npz")) << bad.status().message();
  EXPECT_TRUE(Contains(bad.status().message(), "50 vertices")) << bad.status().message();
  EXPECT_TRUE(ds->prediction(23).ok());
}

TEST(DatasetPredictions, WithoutPredictionsIsFailedPrecondition) {
  auto ds = Dataset::Open(Real("h36m_p2.npz"));  // a bare dataset file: no predictions
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  EXPECT_FALSE(ds->has_predictions());
  EXPECT_EQ(ds->prediction(0).status().code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(ds->num_prediction_files(), 0);
}

// ---- Descriptions: JSON, bare npz + flags.
TEST(DatasetSpecTest, BareNpzWithOverridesEqualsTheJsonDescription) {
  DatasetOverrides o;
  o.predictions = Real("h36m_p2_predictions.npz");
  o.body_model = Real("body/smpl_neutral.npz");
  o.regressor = Real("body/J_regressor_h36m.npy");
  o.image_root = Real("h36m");
  o.name = "flags";
  auto a = Dataset::Open(Real("h36m_p2.npz"), o);
  auto b = Dataset::Open(Real("h36m_p2.json"));
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  ASSERT_TRUE(b.ok());
  EXPECT_EQ(a->spec().name, "flags");
  EXPECT_EQ(a->spec().mask_root, Real("h36m"));  // the mask root follows an overridden image root
  ASSERT_EQ(a->size(), b->size());
  auto pa = a->prediction(7);
  auto pb = b->prediction(7);
  ASSERT_TRUE(pa.ok() && pb.ok());
  EXPECT_EQ(pa->vertices, pb->vertices);
  EXPECT_TRUE(a->LoadImage(7).ok());
}

TEST(DatasetSpecTest, JsonPathsAreRelativeToTheJsonFolder) {
  auto spec = LoadDatasetSpec(Real("lsp.json"));
  ASSERT_TRUE(spec.ok()) << spec.status().ToString();
  EXPECT_EQ(spec->dataset_npz, fs::path(Real("lsp_test.npz")).lexically_normal().string());
  EXPECT_EQ(spec->predictions, fs::path(Real("lsp_predictions")).lexically_normal().string());
  EXPECT_EQ(spec->regressor, "");
  EXPECT_EQ(spec->mesh, MeshSource::kAuto);
}

TEST(DatasetSpecTest, UnknownJsonKeyIsInvalidArgumentNamingTheKey) {
  const std::string dir = TempDir("json");
  ASSERT_TRUE(base::WriteFileAtomically(dir + "/p.json", R"({"dataset": "x.npz", "image_roots": "img"})").ok());
  auto spec = LoadDatasetSpec(dir + "/p.json");
  ASSERT_FALSE(spec.ok());
  EXPECT_EQ(spec.status().code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(spec.status().message(), "'image_roots'")) << spec.status().message();
}

TEST(DatasetSpecTest, MissingDatasetKeyIsInvalidArgument) {
  const std::string dir = TempDir("json");
  ASSERT_TRUE(base::WriteFileAtomically(dir + "/p.json", R"({"name": "x"})").ok());
  auto spec = LoadDatasetSpec(dir + "/p.json");
  ASSERT_FALSE(spec.ok());
  EXPECT_EQ(spec.status().code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(spec.status().message(), "'dataset'"));
}

TEST(DatasetSpecTest, NonStringValueIsInvalidArgumentNamingKeyAndType) {
  const std::string dir = TempDir("json");
  ASSERT_TRUE(base::WriteFileAtomically(dir + "/p.json", R"({"dataset": "x.npz", "regressor": 3})").ok());
  auto spec = LoadDatasetSpec(dir + "/p.json");
  ASSERT_FALSE(spec.ok());
  EXPECT_EQ(spec.status().code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(spec.status().message(), "'regressor'")) << spec.status().message();
  EXPECT_TRUE(Contains(spec.status().message(), "number")) << spec.status().message();
}

TEST(DatasetSpecTest, MalformedJsonIsDataLoss) {
  const std::string dir = TempDir("json");
  ASSERT_TRUE(base::WriteFileAtomically(dir + "/p.json", "{\"dataset\": ").ok());
  EXPECT_EQ(LoadDatasetSpec(dir + "/p.json").status().code(), StatusCode::kDataLoss);
}

TEST(DatasetSpecTest, BadMeshNameIsInvalidArgument) {
  DatasetOverrides o;
  o.mesh = "pred_vertex";
  auto ds = Dataset::Open(Real("h36m_p2.json"), o);
  ASSERT_FALSE(ds.ok());
  EXPECT_EQ(ds.status().code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(ds.status().message(), "pred_vertex"));
}

TEST(DatasetSpecTest, MissingPathIsNotFound) {
  EXPECT_EQ(Dataset::Open(Real("no_such.json")).status().code(), StatusCode::kNotFound);
  EXPECT_EQ(Dataset::Open(TempDir("empty")).status().code(), StatusCode::kNotFound);
}

TEST(MeshSourceTest, NamesRoundTrip) {
  for (MeshSource m : {MeshSource::kAuto, MeshSource::kPredVertices, MeshSource::kPredVerticesSmpl,
                       MeshSource::kParameters}) {
    auto back = MeshSourceFromString(ToString(m));
    ASSERT_TRUE(back.ok());
    EXPECT_EQ(*back, m);
  }
  EXPECT_EQ(MeshSourceFromString("smpl").status().code(), StatusCode::kInvalidArgument);
}

TEST(DatasetOverridesTest, EmptyWhenNothingIsSet) {
  DatasetOverrides o;
  EXPECT_TRUE(o.empty());
  o.regressor = "r.npy";
  EXPECT_FALSE(o.empty());
}

// ---- The errors the issue asks for, each with its code and a message a user can act on.
TEST(DatasetErrors, PredictionCountDifferentFromDatasetIsInvalidArgument) {
  DatasetOverrides o;
  o.predictions = Real("h36m_p2_predictions_23.npz");
  auto ds = Dataset::Open(Real("h36m_p2.json"), o);
  ASSERT_FALSE(ds.ok());
  EXPECT_EQ(ds.status().code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(ds.status().message(), "h36m_p2_predictions_23.npz")) << ds.status().message();
  EXPECT_TRUE(Contains(ds.status().message(), "holds 23 samples")) << ds.status().message();
  EXPECT_TRUE(Contains(ds.status().message(), "has 24")) << ds.status().message();
}

TEST(DatasetErrors, BatchFolderWithTooFewSamplesIsInvalidArgument) {
  const std::string dir = TempDir("preds");
  for (int b = 0; b < 11; ++b) {
    fs::copy_file(Real("lsp_predictions/batch_" + std::to_string(b) + ".npz"),
                  dir + "/batch_" + std::to_string(b) + ".npz");
  }
  DatasetOverrides o;
  o.predictions = dir;
  auto ds = Dataset::Open(Real("lsp.json"), o);
  ASSERT_FALSE(ds.ok());
  EXPECT_EQ(ds.status().code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(ds.status().message(), "11 prediction files hold 22 samples")) << ds.status().message();
}

TEST(DatasetErrors, BodyModelVertexCountDifferentFromPredictionsIsInvalidArgument) {
  DatasetOverrides o;
  o.body_model = "builtin";
  o.regressor = "";
  auto spec = LoadDatasetSpec(Real("h36m_p2.json"));
  ASSERT_TRUE(spec.ok());
  spec->regressor.clear();
  ASSERT_TRUE(o.ApplyTo(&*spec).ok());
  auto ds = Dataset::Open(*spec);
  ASSERT_FALSE(ds.ok());
  EXPECT_EQ(ds.status().code(), StatusCode::kInvalidArgument);
  const std::string& m = ds.status().message();
  EXPECT_TRUE(Contains(m, "'pred_vertices' has 115 vertices")) << m;
  EXPECT_TRUE(Contains(m, std::to_string(body::BodyModel::Builtin().num_vertices()))) << m;
  EXPECT_TRUE(Contains(m, "--body-model")) << m;
}

TEST(DatasetErrors, RegressorOfTheWrongWidthIsInvalidArgumentNamingTheFile) {
  DatasetOverrides o;
  o.regressor = Real("body/J_regressor_h36m_wide.npy");
  auto ds = Dataset::Open(Real("h36m_p2.json"), o);
  ASSERT_FALSE(ds.ok());
  EXPECT_EQ(ds.status().code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(ds.status().message(), "J_regressor_h36m_wide.npy")) << ds.status().message();
  EXPECT_TRUE(Contains(ds.status().message(), "118")) << ds.status().message();
}

TEST(DatasetErrors, ImageRootMissingImagesReportsTheFirstMissingPathAndHowMany) {
  DatasetOverrides o;
  o.image_root = Real("partial_root");
  auto ds = Dataset::Open(Real("h36m_p2.json"), o);
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();  // images are not touched at Open
  const base::Status st = ds->CheckImagesExist();
  EXPECT_EQ(st.code(), StatusCode::kNotFound);
  EXPECT_TRUE(Contains(st.message(), "21 of 24 images")) << st.message();
  EXPECT_TRUE(Contains(st.message(), "first missing: " + Real("partial_root") + "/images/s9_03.png")) << st.message();
  EXPECT_TRUE(ds->LoadImage(2).ok());
  EXPECT_EQ(ds->LoadImage(3).status().code(), StatusCode::kNotFound);
  auto full = Dataset::Open(Real("h36m_p2.json"));
  ASSERT_TRUE(full.ok());
  EXPECT_TRUE(full->CheckImagesExist().ok());
}

TEST(DatasetErrors, MaskRootMissingMasksReportsTheFirstMissingPathAndHowMany) {
  DatasetOverrides o;
  o.mask_root = Real("lsp");
  auto ds = Dataset::Open(Real("lsp.json"), o);
  ASSERT_TRUE(ds.ok());
  const base::Status st = ds->CheckMasksExist();
  EXPECT_EQ(st.code(), StatusCode::kNotFound);
  EXPECT_TRUE(Contains(st.message(), "24 of 24 masks")) << st.message();
  EXPECT_TRUE(Contains(st.message(), "masks/im1001_segmentation.png")) << st.message();
  EXPECT_EQ(ds->LoadMask(0).status().code(), StatusCode::kNotFound);
}

TEST(DatasetErrors, SampleWithoutMaskIsNotFound) {
  auto ds = Dataset::Open(Real("h36m_p2.json"));
  ASSERT_TRUE(ds.ok());
  EXPECT_EQ(ds->LoadMask(0).status().code(), StatusCode::kNotFound);
  EXPECT_EQ(ds->LoadPartMask(0).status().code(), StatusCode::kNotFound);
  EXPECT_TRUE(ds->CheckMasksExist().ok());  // nothing listed, nothing missing
}

TEST(DatasetErrors, RequestedMeshMissingFromThePredictionsIsNotFound) {
  DatasetOverrides o;
  o.mesh = "pred_vertices_smpl";
  auto ds = Dataset::Open(Real("3dpw.json"), o);
  ASSERT_FALSE(ds.ok());
  EXPECT_EQ(ds.status().code(), StatusCode::kNotFound);
  EXPECT_TRUE(Contains(ds.status().message(), "'pred_vertices_smpl'")) << ds.status().message();
}

TEST(DatasetErrors, GenderedModelWithAnotherVertexCountIsInvalidArgument) {
  auto spec = LoadDatasetSpec(Real("3dpw.json"));
  ASSERT_TRUE(spec.ok());
  spec->regressor.clear();  // the fixture regressor would fail first against the built-in model's width
  spec->body_model_male = "builtin";
  auto ds = Dataset::Open(*spec);
  ASSERT_FALSE(ds.ok());
  EXPECT_EQ(ds.status().code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(ds.status().message(), "male body model")) << ds.status().message();
}

TEST(DatasetErrors, PoseWithoutShapeIsInvalidArgument) {
  const std::string dir = TempDir("npz");
  io::NpzWriter w;
  std::vector<double> center = {10, 10, 20, 20}, scale = {1, 1}, pose(144, 0.0);
  w.Add("imgname", io::NpyArray::FromStrings({"a.png", "b.png"}, false));
  w.Add("center", io::NpyArray::FromFloat64({2, 2}, center.data()));
  w.Add("scale", io::NpyArray::FromFloat64({2}, scale.data()));
  w.Add("pose", io::NpyArray::FromFloat64({2, 72}, pose.data()));
  ASSERT_TRUE(w.Write(dir + "/d.npz").ok());
  auto ds = Dataset::Open(dir + "/d.npz");
  ASSERT_FALSE(ds.ok());
  EXPECT_EQ(ds.status().code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(ds.status().message(), "'pose' and 'shape'"));
}

TEST(DatasetErrors, WrongShapeOfSIsInvalidArgumentNamingTheKey) {
  const std::string dir = TempDir("npz");
  io::NpzWriter w;
  std::vector<double> center = {10, 10}, scale = {1}, s(17 * 4, 0.0);
  w.Add("imgname", io::NpyArray::FromStrings({"a.png"}));
  w.Add("center", io::NpyArray::FromFloat64({1, 2}, center.data()));
  w.Add("scale", io::NpyArray::FromFloat64({1}, scale.data()));
  w.Add("S", io::NpyArray::FromFloat64({1, 17, 4}, s.data()));
  ASSERT_TRUE(w.Write(dir + "/d.npz").ok());
  auto ds = Dataset::Open(dir + "/d.npz");
  ASSERT_FALSE(ds.ok());
  EXPECT_EQ(ds.status().code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(ds.status().message(), "'S'")) << ds.status().message();
}

// ---- Sequences and splits (the synthetic layout).
class SyntheticDir : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = TempDir("synthetic");
    const std::vector<int64_t> seq = {2, 2, 1, 1, 1, 3, 3, 0, 0, 0};
    const std::vector<int64_t> frame = {1, 0, 2, 0, 1, 0, 1, 1, 0, 2};
    const int64_t n = 10;
    std::vector<std::string> names;
    for (int i = 0; i < n; ++i) names.push_back("images/" + std::to_string(i) + ".png");
    std::vector<double> center(2 * n, 50.0), scale(n, 0.5), total(n);
    for (int i = 0; i < n; ++i) total[static_cast<size_t>(i)] = 0.1 * i;
    io::NpzWriter w;
    w.Add("imgname", io::NpyArray::FromStrings(names));
    w.Add("center", io::NpyArray::FromFloat64({n, 2}, center.data()));
    w.Add("scale", io::NpyArray::FromFloat64({n}, scale.data()));
    w.Add("seq_id", io::NpyArray::FromInt64({n}, seq.data()));
    w.Add("frame", io::NpyArray::FromInt64({n}, frame.data()));
    w.Add("difficulty_total", io::NpyArray::FromFloat64({n}, total.data()));
    w.Add("failure_mode", io::NpyArray::FromStrings(std::vector<std::string>(n, "none")));
    ASSERT_TRUE(w.Write(dir_ + "/dataset.npz").ok());
    ASSERT_TRUE(base::WriteFileAtomically(dir_ + "/meta.json", R"({"domain": "street"})").ok());
  }
  std::string dir_;
};

TEST_F(SyntheticDir, OpensWithHiddenFactorsAndStreetIsOutOfDistribution) {
  auto ds = Dataset::Open(dir_);
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  EXPECT_TRUE(ds->spec().synthetic);
  EXPECT_EQ(ds->spec().domain, "street");
  EXPECT_FALSE(ds->spec().in_distribution);
  ASSERT_EQ(ds->hidden_factors().count("total"), 1u);
  EXPECT_DOUBLE_EQ(ds->hidden_factors().at("total")[3], 0.3);
  EXPECT_EQ(ds->failure_modes().size(), 10u);
  EXPECT_EQ(ds->spec().image_root, dir_);
}

TEST_F(SyntheticDir, SequenceOrderSortsBySequenceThenFrame) {
  auto ds = Dataset::Open(dir_);
  ASSERT_TRUE(ds.ok());
  EXPECT_EQ(ds->SequenceOrder(), (std::vector<int64_t>{8, 7, 9, 3, 4, 2, 1, 0, 5, 6}));
}

TEST_F(SyntheticDir, SplitBySequenceNeverCutsASequence) {
  auto ds = Dataset::Open(dir_);
  ASSERT_TRUE(ds.ok());
  SplitOptions o;
  o.train_fraction = 0.3;
  o.validation_fraction = 0.3;
  const std::vector<Split> split = SplitBySequence(*ds, o);
  // Sequences in order of first appearance: 2 (2 samples, starts at 0), 1 (3, starts at 2), 3 (2, at 5),
  // 0 (3, at 7). Train ends at 3, validation at 6: a sequence goes where its first sample falls.
  const std::vector<Split> want = {Split::kTrain,      Split::kTrain,      Split::kTrain, Split::kTrain,
                                   Split::kTrain,      Split::kValidation, Split::kValidation,
                                   Split::kTest,       Split::kTest,       Split::kTest};
  EXPECT_EQ(split, want);
}

TEST(SplitOptionsTest, DefaultsAreValidAndEachConstraintIsChecked) {
  EXPECT_TRUE(SplitOptions{}.Validate().ok());
  SplitOptions a;
  a.train_fraction = 0.0;
  EXPECT_EQ(a.Validate().code(), StatusCode::kInvalidArgument);
  SplitOptions b;
  b.validation_fraction = -0.1;
  EXPECT_EQ(b.Validate().code(), StatusCode::kInvalidArgument);
  SplitOptions c;
  c.train_fraction = 0.7;
  c.validation_fraction = 0.3;
  EXPECT_EQ(c.Validate().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(ToString(Split::kValidation), "val");
}

}  // namespace
}  // namespace posewatch::data

namespace posewatch::data {
namespace {

// The committed LSP fixture copied to a temp folder, with the mask of sample 1 replaced by a 2 x 2 PNG.
TEST(DatasetLoadMask, MaskOfAnotherSizeThanItsImageIsRefused) {
  namespace fs = std::filesystem;
  const std::string dir = testing::TempDir("real");
  fs::copy(testing::RealDir(), dir, fs::copy_options::recursive);
  auto ds = Dataset::Open(dir + "/lsp.json");
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  ASSERT_TRUE(ds->LoadMask(1).ok());
  const std::string mask = ds->spec().mask_root + "/" + ds->sample(1).maskname;
  ASSERT_TRUE(cv::imwrite(mask, cv::Mat(2, 2, CV_8UC1, cv::Scalar(255))));
  auto m = ds->LoadMask(1);
  EXPECT_EQ(m.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(m.status().message().find("mask is 2x2, expected the size of its image"), std::string::npos)
      << m.status().message();
  EXPECT_NE(m.status().message().find("64x48"), std::string::npos) << m.status().message();
  // Without its image there is nothing to compare with: the mask is returned as stored.
  fs::remove(ds->spec().image_root + "/" + ds->sample(1).imgname);
  auto alone = ds->LoadMask(1);
  ASSERT_TRUE(alone.ok()) << alone.status().ToString();
  EXPECT_EQ(alone->cols, 2);
  fs::remove_all(dir);
}

// The header reader against OpenCV's decoder on files OpenCV wrote.
TEST(DatasetLoadMask, ImageHeaderSizesAgreeWithTheDecoder) {
  const std::string dir = testing::TempDir("codec");
  for (const char* ext : {".png", ".jpg"}) {
    const std::string p = dir + "/img" + ext;
    ASSERT_TRUE(cv::imwrite(p, cv::Mat(37, 53, CV_8UC3, cv::Scalar(10, 20, 30))));
    auto s = io::ReadImageSize(p);
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    const cv::Mat decoded = cv::imread(p);
    EXPECT_EQ(s->width, decoded.cols) << ext;
    EXPECT_EQ(s->height, decoded.rows) << ext;
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace posewatch::data
