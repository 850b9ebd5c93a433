#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "posewatch/base/file.h"
#include "posewatch/data/dataset.h"
#include "posewatch/data/true_losses.h"
#include "posewatch/io/npy.h"
#include "posewatch/synth/generate.h"
#include "synth_test_util.h"

namespace posewatch::synth {
namespace {
namespace fs = std::filesystem;
using testing::FreshTempDir;
using testing::SmallSplit;

std::string Bytes(const std::string& path) { return base::ReadFileToString(path).value(); }

std::string SplitDir(const std::string& tag, const SynthOptions& o) {
  const std::string dir = FreshTempDir(tag);
  auto s = GenerateSplit(o, dir);
  if (!s.ok()) throw std::runtime_error(s.status().ToString());
  return dir;
}

TEST(SynthOptions, DefaultsAreValidAndEachConstraintIsChecked) {
  EXPECT_TRUE(SynthOptions{}.Validate().ok());
  auto code = [](auto mutate) {
    SynthOptions o;
    mutate(o);
    return o.Validate().code();
  };
  const auto kInvalid = base::StatusCode::kInvalidArgument;
  EXPECT_EQ(code([](SynthOptions& o) { o.sequences = 0; }), kInvalid);
  EXPECT_EQ(code([](SynthOptions& o) { o.frames = 0; }), kInvalid);
  EXPECT_EQ(code([](SynthOptions& o) { o.samples = -1; }), kInvalid);
  EXPECT_EQ(code([](SynthOptions& o) { o.image_width = -5; }), kInvalid);
  EXPECT_EQ(code([](SynthOptions& o) { o.image_width = 20; }), kInvalid);  // below the scene minimum
  EXPECT_EQ(code([](SynthOptions& o) { o.threads = -1; }), kInvalid);
  EXPECT_EQ(code([](SynthOptions& o) { o.body_model = ""; }), kInvalid);
  EXPECT_EQ(code([](SynthOptions& o) { o.scene = SceneOptions::Street(); }), kInvalid);  // domain mismatch
  EXPECT_EQ(code([](SynthOptions& o) { o.estimator.max_hazard = 2; }), kInvalid);
  EXPECT_EQ(code([](SynthOptions& o) { o.backgrounds.plain_wall_probability = -1; }), kInvalid);
  SynthOptions s;
  s.samples = 25;
  s.frames = 10;
  EXPECT_EQ(s.NumSequences(), 3);
  EXPECT_EQ(s.NumSamples(), 25);
}

TEST(GenerateSplit, WritesTheDatasetContract) {
  const SynthOptions o = SmallSplit(Domain::kStreet, 2, 3, 4);
  const std::string dir = SplitDir("contract", o);
  const int64_t n = 6;
  auto ds = io::NpzReader::Open(dir + "/dataset.npz").value();
  struct Key {
    const char* name;
    io::DType dtype;
    std::vector<int64_t> shape;
  };
  const std::vector<Key> keys = {
      {"center", io::DType::kFloat64, {n, 2}},   {"scale", io::DType::kFloat64, {n}},
      {"S", io::DType::kFloat64, {n, 24, 4}},    {"part", io::DType::kFloat64, {n, 24, 3}},
      {"pose", io::DType::kFloat64, {n, 72}},    {"shape", io::DType::kFloat64, {n, 10}},
      {"has_smpl", io::DType::kFloat64, {n}},    {"seq_id", io::DType::kInt64, {n}},
      {"frame", io::DType::kInt64, {n}},         {"difficulty_total", io::DType::kFloat64, {n}},
  };
  for (const Key& k : keys) {
    auto a = ds.Read(k.name);
    ASSERT_TRUE(a.ok()) << k.name;
    EXPECT_EQ(a->dtype(), k.dtype) << k.name;
    EXPECT_EQ(a->shape(), k.shape) << k.name;
  }
  for (const char* f : kHiddenFactorNames) {
    auto a = ds.Read(std::string("difficulty_") + f);
    ASSERT_TRUE(a.ok()) << f;
    EXPECT_EQ(a->shape(), std::vector<int64_t>{n});
  }
  const auto imgname = ds.GetStrings("imgname", {n}).value();
  const auto maskname = ds.GetStrings("maskname", {n}).value();
  const auto failure = ds.GetStrings("failure_mode", {n}).value();
  const auto seq = ds.GetInt64("seq_id", {n}).value();
  const auto frame = ds.GetInt64("frame", {n}).value();
  for (int64_t i = 0; i < n; ++i) {
    EXPECT_EQ(seq.data[static_cast<size_t>(i)], i / 3);
    EXPECT_EQ(frame.data[static_cast<size_t>(i)], i % 3);
    EXPECT_TRUE(FailureModeFromString(failure[static_cast<size_t>(i)]).ok());
    const cv::Mat img = cv::imread(dir + "/" + imgname[static_cast<size_t>(i)], cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(img.empty()) << imgname[static_cast<size_t>(i)];
    EXPECT_EQ(img.type(), CV_8UC3);
    EXPECT_EQ(img.size(), cv::Size(768, 576));
    const cv::Mat mask = cv::imread(dir + "/" + maskname[static_cast<size_t>(i)], cv::IMREAD_GRAYSCALE);
    ASSERT_EQ(mask.size(), img.size());
    EXPECT_EQ(cv::countNonZero((mask != 0) & (mask != 255)), 0) << "masks are 0/255";
  }
  auto pr = io::NpzReader::Open(dir + "/predictions.npz").value();
  const int64_t V = body::BodyModel::Builtin().num_vertices();
  const std::vector<Key> pred_keys = {
      {"pred_vertices", io::DType::kFloat32, {n, V, 3}}, {"pred_camera", io::DType::kFloat32, {n, 3}},
      {"pred_rotmat", io::DType::kFloat32, {n, 24, 3, 3}}, {"pred_betas", io::DType::kFloat32, {n, 10}},
      {"pred_pose", io::DType::kFloat32, {n, 72}}};
  for (const Key& k : pred_keys) {
    auto a = pr.Read(k.name);
    ASSERT_TRUE(a.ok()) << k.name;
    EXPECT_EQ(a->dtype(), k.dtype) << k.name;
    EXPECT_EQ(a->shape(), k.shape) << k.name;
  }
  const auto meta = nlohmann::json::parse(Bytes(dir + "/meta.json"));
  EXPECT_EQ(meta["domain"], "street");
  EXPECT_EQ(meta["in_distribution"], false);
  EXPECT_EQ(meta["estimator"], "sim-graphcmr");
  EXPECT_EQ(meta["body_model"], "builtin");
  EXPECT_EQ(meta["samples"], n);
  EXPECT_EQ(meta["bg_pool"], "eval");
}

TEST(GenerateSplit, TheDataModuleReadsItLikeRealData) {
  const std::string dir = SplitDir("reader", SmallSplit(Domain::kStudio, 2, 3, 9));
  auto ds = data::Dataset::Open(dir);
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  EXPECT_EQ(ds->size(), 6);
  EXPECT_TRUE(ds->has_predictions());
  EXPECT_TRUE(ds->spec().synthetic);
  EXPECT_EQ(ds->spec().domain, "studio");
  EXPECT_TRUE(ds->spec().in_distribution);
  EXPECT_EQ(ds->hidden_factors().size(), kHiddenFactorNames.size() + 1);
  EXPECT_EQ(ds->failure_modes().size(), 6u);
  EXPECT_TRUE(ds->CheckImagesExist().ok());
  const data::Sample& s = ds->sample(4);
  EXPECT_TRUE(s.has_joints3d && s.has_joints2d && s.has_smpl);
  EXPECT_EQ(s.seq_id, 1);
  EXPECT_EQ(s.frame, 1);
  auto img = ds->LoadImage(4);
  auto mask = ds->LoadMask(4);
  ASSERT_TRUE(img.ok() && mask.ok());
  auto pred = ds->prediction(4);
  ASSERT_TRUE(pred.ok());
  EXPECT_EQ(pred->vertices.rows(), body::BodyModel::Builtin().num_vertices());
  // The GT mesh from (pose, shape) and the true losses are computable.
  auto lc = data::LossComputer::Create(ds->body_model());
  ASSERT_TRUE(lc.ok());
  auto losses = lc->Compute(s, pred->vertices, pred->camera, *mask);
  ASSERT_TRUE(losses.ok()) << losses.status().ToString();
  EXPECT_TRUE(std::isfinite(losses->mpjpe_mm));
  EXPECT_TRUE(std::isfinite(losses->mask_iou));
  EXPECT_TRUE(std::isfinite(losses->shape_mm));
}

TEST(GenerateSplit, SameSeedGivesIdenticalBytesWhateverTheThreadCount) {
  SynthOptions a = SmallSplit(Domain::kStreet, 3, 3, 17);
  a.threads = 1;
  SynthOptions b = a;
  b.threads = 2;
  const std::string da = SplitDir("det_a", a), db = SplitDir("det_b", b);
  for (const char* f : {"dataset.npz", "predictions.npz", "meta.json"}) {
    EXPECT_EQ(Bytes(da + "/" + f), Bytes(db + "/" + f)) << f;
  }
  for (const char* sub : {"images", "masks"}) {
    int files = 0;
    for (const auto& e : fs::directory_iterator(fs::path(da) / sub)) {
      EXPECT_EQ(Bytes(e.path().string()), Bytes((fs::path(db) / sub / e.path().filename()).string())) << e.path();
      ++files;
    }
    EXPECT_EQ(files, 9);
  }
}

TEST(GenerateSplit, DifferentSeedsAndDomainsGiveDifferentData) {
  const std::string a = SplitDir("seed_a", SmallSplit(Domain::kStudio, 1, 2, 1));
  const std::string b = SplitDir("seed_b", SmallSplit(Domain::kStudio, 1, 2, 2));
  EXPECT_NE(Bytes(a + "/dataset.npz"), Bytes(b + "/dataset.npz"));
  EXPECT_NE(Bytes(a + "/predictions.npz"), Bytes(b + "/predictions.npz"));
  EXPECT_NE(Bytes(a + "/images/s00000_f000.png"), Bytes(b + "/images/s00000_f000.png"));
}

TEST(GenerateSplit, RefusesANonEmptyDirectoryUnlessForcedAndKeepsForeignFiles) {
  const std::string dir = FreshTempDir("force");
  ASSERT_TRUE(base::WriteFileAtomically(dir + "/notes.txt", "mine").ok());
  SynthOptions o = SmallSplit(Domain::kStudio, 1, 2, 3);
  auto refused = GenerateSplit(o, dir);
  EXPECT_EQ(refused.status().code(), base::StatusCode::kAlreadyExists);
  EXPECT_FALSE(fs::exists(dir + "/dataset.npz"));
  o.force = true;
  ASSERT_TRUE(GenerateSplit(o, dir).ok());
  o.frames = 1;  // a smaller split over the old one: no stale images remain
  ASSERT_TRUE(GenerateSplit(o, dir).ok());
  EXPECT_EQ(Bytes(dir + "/notes.txt"), "mine");
  EXPECT_FALSE(fs::exists(dir + "/images/s00000_f001.png"));
  EXPECT_TRUE(fs::exists(dir + "/images/s00000_f000.png"));
}

TEST(GenerateSplit, CancellingLeavesNoDatasetAndNoImages) {
  SynthOptions o = SmallSplit(Domain::kStudio, 3, 4, 5);
  int calls = 0;
  o.progress = [&](const base::ProgressUpdate& u) {
    EXPECT_EQ(u.total, 12);
    return ++calls < 3;
  };
  const std::string dir = FreshTempDir("cancel");
  auto s = GenerateSplit(o, dir);
  EXPECT_EQ(s.status().code(), base::StatusCode::kCancelled);
  EXPECT_FALSE(fs::exists(dir + "/dataset.npz"));
  EXPECT_FALSE(fs::exists(dir + "/predictions.npz"));
  EXPECT_FALSE(fs::exists(dir + "/images"));
}

TEST(GenerateSplit, SamplesShortcutGivesExactlyThatManySamples) {
  SynthOptions o = SmallSplit(Domain::kStudio, 99, 3, 6);
  o.samples = 7;
  const std::string dir = SplitDir("samples", o);
  auto ds = io::NpzReader::Open(dir + "/dataset.npz").value();
  const auto frame = ds.GetInt64("frame", {7}).value();
  EXPECT_EQ(frame.data.back(), 0);  // the third sequence has one frame
  EXPECT_EQ(std::distance(fs::directory_iterator(dir + "/images"), fs::directory_iterator()), 7);
}

TEST(GenerateSplit, ReportsCountsThatMatchTheFiles) {
  SynthOptions o = SmallSplit(Domain::kStreet, 2, 4, 8);
  const std::string dir = FreshTempDir("summary");
  auto s = GenerateSplit(o, dir);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->samples, 8);
  int64_t total = 0;
  for (const auto& [name, count] : s->failure_counts) total += count;
  EXPECT_EQ(total, 8);
  EXPECT_NE(s->BriefReport().find("8 samples"), std::string::npos);
  EXPECT_NE(s->FullReport().find("failure modes"), std::string::npos);
  EXPECT_FALSE(s->real_backgrounds);
}

TEST(ContactSheet, ShowsTheRequestedSamplesInRowsOfPanels) {
  const std::string dir = SplitDir("sheet", SmallSplit(Domain::kStudio, 2, 2, 10));
  ContactSheetOptions o;
  o.max_samples = 3;
  o.samples_per_row = 2;
  o.panel_height = 90;
  auto sheet = DrawContactSheet(dir, o);
  ASSERT_TRUE(sheet.ok()) << sheet.status().ToString();
  const int panel_w = static_cast<int>(std::lround(640.0 * 90 / 480));
  EXPECT_EQ(sheet->cols, 2 * (panel_w + 2 * 90 + 4 + 6));
  EXPECT_EQ(sheet->rows, 24 + 2 * (90 + 22 + 4));
  EXPECT_EQ(DrawContactSheet(FreshTempDir("empty")).status().code(), base::StatusCode::kNotFound);
  o.panel_height = 4;
  EXPECT_EQ(DrawContactSheet(dir, o).status().code(), base::StatusCode::kInvalidArgument);
  const std::string png = FreshTempDir("sheetpng") + "/sheet.png";
  ASSERT_TRUE(WriteContactSheet(dir, png).ok());
  EXPECT_FALSE(cv::imread(png).empty());
}

}  // namespace
}  // namespace posewatch::synth

namespace posewatch::synth {
namespace {

TEST(SynthOptions, SmallerImagesKeepTheDomainsPersonProportions) {
  SynthOptions o;
  o.image_width = 320;
  o.image_height = 240;
  const SceneOptions s = o.EffectiveScene();
  EXPECT_EQ(s.image_width, 320);
  EXPECT_EQ(s.image_height, 240);
  EXPECT_DOUBLE_EQ(s.min_person_height_px, 90.0);
  EXPECT_DOUBLE_EQ(s.max_person_height_px, 200.0);
  o.scene = SceneOptions::Studio();  // an explicit scene is taken as it is
  EXPECT_DOUBLE_EQ(o.EffectiveScene().max_person_height_px, 400.0);
}

}  // namespace
}  // namespace posewatch::synth

namespace posewatch::synth {
namespace {

TEST(GenerateSplit, TakesAnSmplLayoutModelFileAndRecordsItsAbsolutePath) {
  const std::string model_dir = testing::FreshTempDir("model");
  const std::string model_path = model_dir + "/body.npz";
  ASSERT_TRUE(body::BodyModel::Builtin().SaveNpz(model_path).ok());
  SynthOptions o = testing::SmallSplit(Domain::kStudio, 1, 2, 12);
  o.body_model = model_path;
  const std::string dir = testing::FreshTempDir("model_split");
  ASSERT_TRUE(GenerateSplit(o, dir).ok());
  const auto meta = nlohmann::json::parse(base::ReadFileToString(dir + "/meta.json").value());
  EXPECT_EQ(meta["body_model"], std::filesystem::absolute(model_path).lexically_normal().string());
  auto ds = data::Dataset::Open(dir);
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  EXPECT_EQ(ds->body_model().num_vertices(), body::BodyModel::Builtin().num_vertices());
  o.body_model = model_dir + "/missing.npz";
  EXPECT_EQ(GenerateSplit(o, testing::FreshTempDir("model_missing")).status().code(), base::StatusCode::kNotFound);
}

}  // namespace
}  // namespace posewatch::synth
