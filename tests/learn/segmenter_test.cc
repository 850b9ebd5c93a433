// Tests of the built-in person segmenter and the torch-based segmentation sources (learn/segmenter_model.h, segmenter_training.h, segmentation_sources.h).
#include "posewatch/learn/segmentation_sources.h"
#include "posewatch/learn/segmenter_model.h"
#include "posewatch/learn/segmenter_training.h"

#include <gtest/gtest.h>
#include <torch/script.h>

#include <filesystem>
#include <fstream>

#include "learn/tiny_split.h"
#include "posewatch/base/file.h"
#include "posewatch/learn/atom_model.h"
#include "posewatch/monitors/frame_prep.h"
#include "posewatch/monitors/registry.h"
#include "posewatch/learn/registry.h"

namespace posewatch::learn {
namespace {

namespace fs = std::filesystem;
using base::StatusCode;
using testing::TinySplit;

std::string TempPath(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("posewatch_seg_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return (dir / name).string();
}

SegmenterArchitecture TinyArch() {
  SegmenterArchitecture a;
  a.input_size = 32;
  a.base_width = 4;
  return a;
}

cv::Mat RandomRgb(int side, uint64_t seed) {
  cv::Mat m(side, side, CV_8UC3);
  cv::theRNG().state = seed;
  cv::randu(m, 0, 255);
  return m;
}

monitors::PreparedFrame PrepareSample(int64_t i, monitors::Frame* frame) {
  const data::Dataset& ds = TinySplit();
  auto pred = ds.prediction(i);
  auto image = ds.LoadImage(i);
  EXPECT_TRUE(pred.ok() && image.ok());
  frame->image = *image;
  frame->crop = ds.sample(i).crop;
  frame->pred_vertices = pred->vertices;
  frame->pred_camera = pred->camera;
  auto prep = monitors::FramePreparer::Create(ds.body_model(), {});
  EXPECT_TRUE(prep.ok());
  return prep->Prepare(*frame);
}

TEST(SegmenterArchitecture, DefaultsValidAndRangesChecked) {
  EXPECT_TRUE(SegmenterArchitecture{}.Validate().ok());
  SegmenterArchitecture a;
  a.input_size = 100;
  EXPECT_EQ(a.Validate().code(), StatusCode::kInvalidArgument);
  a = SegmenterArchitecture{};
  a.base_width = 6;
  EXPECT_EQ(a.Validate().code(), StatusCode::kInvalidArgument);
}

TEST(SegmenterTrainOptions, DefaultsValidAndRangesChecked) {
  EXPECT_TRUE(SegmenterTrainOptions{}.Validate().ok());
  SegmenterTrainOptions o;
  o.heldout_fraction = 0.0;
  EXPECT_EQ(o.Validate().code(), StatusCode::kInvalidArgument);
  o = SegmenterTrainOptions{};
  o.batch_size = 1;
  EXPECT_EQ(o.Validate().code(), StatusCode::kInvalidArgument);
  o = SegmenterTrainOptions{};
  o.colour_jitter = 2.0;
  EXPECT_EQ(o.Validate().code(), StatusCode::kInvalidArgument);
}

TEST(SegmenterModel, ProbabilityMapsHaveTheCropsSizeAndRange) {
  auto model = SegmenterModel::Create(TinyArch(), 1);
  ASSERT_TRUE(model.ok());
  auto p = model->PersonProbability({RandomRgb(224, 1), RandomRgb(32, 2)});
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  ASSERT_EQ(p->size(), 2u);
  EXPECT_EQ((*p)[0].size(), cv::Size(224, 224));
  EXPECT_EQ((*p)[1].size(), cv::Size(32, 32));
  double lo, hi;
  cv::minMaxLoc((*p)[0], &lo, &hi);
  EXPECT_GE(lo, 0.0);
  EXPECT_LE(hi, 1.0);
  auto bad = model->PersonProbability({cv::Mat(64, 48, CV_8UC3)});
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument);
}

TEST(SegmenterModel, SaveLoadGivesIdenticalProbabilities) {
  auto model = SegmenterModel::Create(TinyArch(), 2);
  ASSERT_TRUE(model.ok());
  model->mutable_info().heldout_iou["studio"] = 0.9;
  const std::string path = TempPath("seg.pt");
  ASSERT_TRUE(model->Save(path).ok());
  auto loaded = SegmenterModel::Load(path);
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  EXPECT_EQ(loaded->info().ToJson(), model->info().ToJson());
  const cv::Mat img = RandomRgb(64, 3);
  auto a = model->PersonProbability({img});
  auto b = loaded->PersonProbability({img});
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(cv::norm((*a)[0], (*b)[0], cv::NORM_INF), 0.0);
}

TEST(SegmenterModel, LoadingAnAtomModelOrGarbageIsDataLoss) {
  AtomArchitecture arch;
  arch.input_size = 32;
  arch.base_width = 8;
  auto atom = AtomModel::Create(arch, 1);
  ASSERT_TRUE(atom.ok());
  const std::string atom_path = TempPath("atom_for_seg.pt");
  ASSERT_TRUE(atom->Save(atom_path).ok());
  EXPECT_EQ(SegmenterModel::Load(atom_path).status().code(), StatusCode::kDataLoss);
  const std::string garbage = TempPath("garbage_seg.pt");
  ASSERT_TRUE(base::WriteFileAtomically(garbage, "not a model").ok());
  EXPECT_EQ(SegmenterModel::Load(garbage).status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(SegmenterModel::Load(TempPath("missing.pt")).status().code(), StatusCode::kNotFound);
}

TEST(TrainSegmenter, LowersTheLossAndReportsHeldOutIoUPerDomain) {
  SegmenterTrainOptions o;
  o.architecture = TinyArch();
  o.epochs = 3;
  o.batch_size = 4;
  o.learning_rate = 5e-3;
  o.heldout_fraction = 0.25;
  auto r = TrainSegmenter({&TinySplit()}, o);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_EQ(r->summary.epochs.size(), 3u);
  EXPECT_LT(r->summary.epochs.back().train_loss, r->summary.epochs.front().train_loss);
  ASSERT_EQ(r->summary.heldout_iou.count("studio"), 1u);
  const double iou = r->summary.heldout_iou.at("studio");
  EXPECT_GE(iou, 0.0);
  EXPECT_LE(iou, 1.0);
  EXPECT_EQ(r->summary.heldout_images.at("studio") + r->summary.train_images.at("studio"), TinySplit().size());
  EXPECT_EQ(r->model.info().heldout_iou.at("studio"), iou);
  EXPECT_NE(r->summary.FullReport().find("iou_studio"), std::string::npos);
}

TEST(TrainSegmenter, NoDatasetsIsInvalidArgument) {
  EXPECT_EQ(TrainSegmenter({}, SegmenterTrainOptions{}).status().code(), StatusCode::kInvalidArgument);
}

TEST(BuiltinSegmentationSource, SegmentsThePreparedCropIntoOneCropLayer) {
  auto model = SegmenterModel::Create(TinyArch(), 4);
  ASSERT_TRUE(model.ok());
  auto src = BuiltinSegmentationSource::Create(std::make_shared<SegmenterModel>(std::move(model).value()));
  ASSERT_TRUE(src.ok());
  monitors::Frame frame;
  const monitors::PreparedFrame pf = PrepareSample(0, &frame);
  auto masks = (*src)->Segment(pf);
  ASSERT_TRUE(masks.ok()) << masks.status().ToString();
  EXPECT_EQ(masks->space, monitors::MaskSpace::kCrop);
  for (const cv::Mat& layer : masks->layers) EXPECT_EQ(layer.size(), cv::Size(224, 224));
  monitors::PreparedFrame empty;
  EXPECT_EQ((*src)->Segment(empty).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(BuiltinSegmentationSource::Create(nullptr).status().code(), StatusCode::kInvalidArgument);
}

// TorchScript modules written in TorchScript itself (no Python needed): known answers by construction.
std::string SaveScript(const std::string& name, const std::string& forward) {
  torch::jit::Module m("M");
  m.define(forward);
  const std::string path = TempPath(name);
  m.save(path);
  return path;
}

TEST(TorchScriptSegmentationSource, OneChannelLogitsAreSigmoided) {
  // Person logit = +10 where the red channel (normalised) is above the mean, -10 elsewhere.
  const std::string path = SaveScript("red.pt", R"(
def forward(self, x):
    return (x[:, 0:1] > 0.0).float() * 20.0 - 10.0
)");
  TorchScriptSegmentationSource::Options o;
  o.path = path;
  auto src = TorchScriptSegmentationSource::Create(o);
  ASSERT_TRUE(src.ok()) << src.status().ToString();
  cv::Mat rgb(64, 64, CV_8UC3, cv::Scalar(0, 0, 0));
  rgb(cv::Rect(0, 0, 32, 64)).setTo(cv::Scalar(255, 0, 0));  // left half red (RGB order)
  auto p = (*src)->PersonProbability(rgb);
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  EXPECT_GT(p->at<float>(10, 5), 0.99f);
  EXPECT_LT(p->at<float>(10, 60), 0.01f);
}

TEST(TorchScriptSegmentationSource, TwoChannelOutputUsesThePersonChannelAndResizes) {
  // A [1,2,h/2,w/2] output: background logit 0, person logit 5 everywhere -> softmax person ~0.993.
  const std::string path = SaveScript("two.pt", R"(
def forward(self, x):
    small = x[:, 0:2, ::2, ::2] * 0.0
    return torch.cat([small[:, 0:1], small[:, 1:2] + 5.0], 1)
)");
  TorchScriptSegmentationSource::Options o;
  o.path = path;
  auto src = TorchScriptSegmentationSource::Create(o);
  ASSERT_TRUE(src.ok()) << src.status().ToString();
  monitors::Frame frame;
  const monitors::PreparedFrame pf = PrepareSample(1, &frame);
  auto masks = (*src)->Segment(pf);
  ASSERT_TRUE(masks.ok()) << masks.status().ToString();
  ASSERT_EQ(masks->layers.size(), 1u);
  EXPECT_EQ(masks->layers[0].size(), cv::Size(224, 224));
  EXPECT_EQ(cv::countNonZero(masks->layers[0]), 224 * 224);
}

TEST(TorchScriptSegmentationSource, WrongOutputShapeIsInvalidArgumentAtCreate) {
  const std::string path = SaveScript("three.pt", R"(
def forward(self, x):
    return x
)");
  TorchScriptSegmentationSource::Options o;
  o.path = path;
  auto src = TorchScriptSegmentationSource::Create(o);
  EXPECT_EQ(src.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(src.status().message().find("[1, 3,"), std::string::npos) << src.status().message();
}

TEST(TorchScriptSegmentationSource, NotTorchScriptIsDataLossAndMissingIsNotFound) {
  const std::string garbage = TempPath("garbage.ts");
  ASSERT_TRUE(base::WriteFileAtomically(garbage, "garbage").ok());
  TorchScriptSegmentationSource::Options o;
  o.path = garbage;
  EXPECT_EQ(TorchScriptSegmentationSource::Create(o).status().code(), StatusCode::kDataLoss);
  o.path = TempPath("missing.ts");
  EXPECT_EQ(TorchScriptSegmentationSource::Create(o).status().code(), StatusCode::kNotFound);
  o.path = "";
  EXPECT_EQ(TorchScriptSegmentationSource::Create(o).status().code(), StatusCode::kInvalidArgument);
}

TEST(OpenSegmentationModel, DispatchesOnTheFileKind) {
  auto model = SegmenterModel::Create(TinyArch(), 5);
  ASSERT_TRUE(model.ok());
  const std::string seg_path = TempPath("dispatch_seg.pt");
  ASSERT_TRUE(model->Save(seg_path).ok());
  auto a = OpenSegmentationModel(seg_path);
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  EXPECT_EQ((*a)->name().rfind("segmenter:", 0), 0u) << (*a)->name();
  const std::string ts_path = SaveScript("dispatch_ts.pt", R"(
def forward(self, x):
    return x[:, 0:1]
)");
  auto b = OpenSegmentationModel(ts_path);
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  EXPECT_EQ((*b)->name().rfind("torchscript:", 0), 0u) << (*b)->name();
  // Through the registry, as `posewatch score --seg-model FILE` does.
  ASSERT_TRUE(RegisterLearnFactories());
  monitors::FactoryArgs args;
  args.model_path = seg_path;
  auto c = monitors::MakeRegisteredSegmentation("model", args);
  ASSERT_TRUE(c.ok()) << c.status().ToString();
}

}  // namespace
}  // namespace posewatch::learn
