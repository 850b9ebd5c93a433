// SegIoU: the paper's Dice score, best over people, on hand-made masks; the precomputed mask sources.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <filesystem>

#include "posewatch/io/npy.h"
#include "posewatch/monitors/seg_monitor.h"
#include "posewatch/monitors/segmentation.h"

namespace posewatch::monitors {
namespace {

namespace fs = std::filesystem;

cv::Mat Rect(cv::Size size, cv::Rect r, uint8_t value = 255) {
  cv::Mat m = cv::Mat::zeros(size, CV_8UC1);
  m(r).setTo(value);
  return m;
}

/// The identity crop window for a 224 x 224 image.
geometry::CropWindow IdentityWindow() {
  geometry::CropWindow w;
  w.center_px = Eigen::Vector2d(112, 112);
  w.scale = 224.0 / 200.0;
  return w;
}

std::string TempDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("posewatch_monitors_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

TEST(DiceCoefficient, MatchesTheHandCount) {
  // a: 10x10 = 100 px; b: 10x5 = 50 px overlapping a in 10x5 = 50 px -> 2*50 / 150.
  cv::Mat a = Rect({20, 20}, {0, 0, 10, 10}), b = Rect({20, 20}, {0, 5, 10, 5});
  EXPECT_DOUBLE_EQ(DiceCoefficient(a, b), 100.0 / 150.0);
  EXPECT_DOUBLE_EQ(DiceCoefficient(a, a), 1.0);
  EXPECT_DOUBLE_EQ(DiceCoefficient(a, Rect({20, 20}, {12, 12, 5, 5})), 0.0);
  EXPECT_TRUE(std::isnan(DiceCoefficient(cv::Mat::zeros(5, 5, CV_8UC1), cv::Mat::zeros(5, 5, CV_8UC1))));
}

TEST(DiceToIoU, IsTheIoUOfSetsWithThatDice) {
  cv::Mat a = Rect({20, 20}, {0, 0, 10, 10}), b = Rect({20, 20}, {0, 5, 10, 5});
  // |a ∩ b| = 50, |a ∪ b| = 100.
  EXPECT_NEAR(DiceToIoU(DiceCoefficient(a, b)), 0.5, 1e-12);
  EXPECT_DOUBLE_EQ(DiceToIoU(1.0), 1.0);
  EXPECT_DOUBLE_EQ(DiceToIoU(0.0), 0.0);
  EXPECT_TRUE(std::isnan(DiceToIoU(NAN)));
}

TEST(BestPersonDice, TakesTheBestOfSeveralPeopleInOneLabelImage) {
  const cv::Size crop(224, 224);
  cv::Mat sil = Rect(crop, {50, 50, 40, 100});
  cv::Mat labels = cv::Mat::zeros(crop, CV_16UC1);
  labels(cv::Rect(150, 50, 40, 100)).setTo(3);  // someone else, no overlap
  labels(cv::Rect(50, 70, 40, 80)).setTo(9);    // our person, 3200 px inside the 4000-px silhouette
  PersonMasks masks{MaskSpace::kCrop, {labels}};
  auto d = BestPersonDice(sil, masks, IdentityWindow(), true);
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  EXPECT_DOUBLE_EQ(*d, 2.0 * 3200 / (4000 + 3200));
}

TEST(BestPersonDice, TakesTheBestOverLayersOfBinaryMasks) {
  const cv::Size crop(224, 224);
  cv::Mat sil = Rect(crop, {50, 50, 40, 100});
  PersonMasks masks{MaskSpace::kCrop,
                    {Rect(crop, {60, 50, 40, 100}),     // shifted by 10: 30*100 overlap
                     Rect(crop, {50, 50, 40, 100}),     // exact
                     Rect(crop, {0, 0, 224, 224})}};    // everything
  auto d = BestPersonDice(sil, masks, IdentityWindow(), true);
  ASSERT_TRUE(d.ok());
  EXPECT_DOUBLE_EQ(*d, 1.0);
  masks.layers.erase(masks.layers.begin() + 1);
  d = BestPersonDice(sil, masks, IdentityWindow(), true);
  ASSERT_TRUE(d.ok());
  EXPECT_DOUBLE_EQ(*d, 2.0 * 3000 / 8000);
}

TEST(BestPersonDice, NobodyFoundGivesZero) {
  cv::Mat sil = Rect({224, 224}, {50, 50, 40, 100});
  EXPECT_EQ(*BestPersonDice(sil, PersonMasks{}, IdentityWindow(), true), 0.0);
  PersonMasks empty{MaskSpace::kCrop, {cv::Mat::zeros(224, 224, CV_8UC1)}};
  EXPECT_EQ(*BestPersonDice(sil, empty, IdentityWindow(), true), 0.0);
}

TEST(BestPersonDice, MapsOriginalImageMasksThroughTheCropWindow) {
  // A 448 x 448 image whose crop window is the whole image: the crop is the image at half resolution.
  geometry::CropWindow window;
  window.center_px = Eigen::Vector2d(224, 224);
  window.scale = 448.0 / 200.0;
  ASSERT_EQ(window.PixelBounds(224).x0, 0);
  ASSERT_EQ(window.PixelBounds(224).x1, 448);
  cv::Mat sil = Rect({224, 224}, {50, 50, 40, 100});
  PersonMasks masks{MaskSpace::kOriginal, {Rect({448, 448}, {100, 100, 80, 200})}};
  auto d = BestPersonDice(sil, masks, window, true);
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  EXPECT_DOUBLE_EQ(*d, 1.0);
}

TEST(BestPersonDice, CountsPersonPixelsOutsideTheCropWhenAsked) {
  // Crop window = the left half of a 448 x 224 image (columns [0,224)), so the crop is the image's left half 1:1.
  geometry::CropWindow window = IdentityWindow();
  cv::Mat sil = Rect({224, 224}, {150, 50, 74, 100});  // 7400 px, touching the crop's right border
  // The person continues 50 px beyond the crop: 124 x 100 px in the image, 74 x 100 of them inside the crop.
  PersonMasks masks{MaskSpace::kOriginal, {Rect({448, 224}, {150, 50, 124, 100})}};
  auto inside = BestPersonDice(sil, masks, window, false);
  auto whole = BestPersonDice(sil, masks, window, true);
  ASSERT_TRUE(inside.ok() && whole.ok());
  EXPECT_DOUBLE_EQ(*inside, 1.0);
  EXPECT_DOUBLE_EQ(*whole, 2.0 * 7400 / (7400 + 12400));
}

TEST(BestPersonDice, IgnoresCropPixelsOutsideTheImage) {
  // The window [88, 312) x [0, 224) runs past the right border of a 224 x 224 image: crop column c samples
  // image column 88 + c, so columns c >= 136 are GraphCMR's zero padding.
  geometry::CropWindow window;
  window.center_px = Eigen::Vector2d(200, 112);
  window.scale = 224.0 / 200.0;
  ASSERT_EQ(window.PixelBounds(224).x0, 88);
  cv::Mat sil = Rect({224, 224}, {100, 50, 80, 100});  // crop columns 100..179, 44 of them in the padding
  // The person's mask is exactly the in-image part of the silhouette: image columns 188..223.
  PersonMasks masks{MaskSpace::kOriginal, {Rect({224, 224}, {188, 50, 36, 100})}};
  auto d = BestPersonDice(sil, masks, window, true);
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  EXPECT_DOUBLE_EQ(*d, 1.0);
  // Crop-space masks: the padding is known only when the image size is given.
  cv::Mat crop_mask = Rect({224, 224}, {100, 50, 36, 100});
  PersonMasks crop_masks{MaskSpace::kCrop, {crop_mask}};
  EXPECT_DOUBLE_EQ(*BestPersonDice(sil, crop_masks, window, true, cv::Size(224, 224)), 1.0);
  EXPECT_DOUBLE_EQ(*BestPersonDice(sil, crop_masks, window, true), 2.0 * 3600 / (8000 + 3600));
}

TEST(BestPersonDice, RejectsMalformedLayers) {
  cv::Mat sil = Rect({224, 224}, {50, 50, 40, 100});
  PersonMasks wrong_type{MaskSpace::kCrop, {cv::Mat::zeros(224, 224, CV_32FC1)}};
  EXPECT_EQ(BestPersonDice(sil, wrong_type, IdentityWindow(), true).status().code(),
            base::StatusCode::kInvalidArgument);
  PersonMasks wrong_size{MaskSpace::kCrop, {cv::Mat::zeros(100, 100, CV_8UC1)}};
  EXPECT_EQ(BestPersonDice(sil, wrong_size, IdentityWindow(), true).status().code(),
            base::StatusCode::kInvalidArgument);
  PersonMasks mixed{MaskSpace::kOriginal, {cv::Mat::zeros(224, 224, CV_8UC1), cv::Mat::zeros(200, 224, CV_8UC1)}};
  EXPECT_EQ(BestPersonDice(sil, mixed, IdentityWindow(), true).status().code(), base::StatusCode::kInvalidArgument);
}

TEST(PersonMasksFromProbability, ThresholdsIntoOnePerson) {
  cv::Mat p = cv::Mat::zeros(4, 4, CV_32FC1);
  p.at<float>(1, 1) = 0.7f;
  p.at<float>(2, 2) = 0.5f;
  p.at<float>(3, 3) = 0.49f;
  PersonMasks m = PersonMasksFromProbability(p, 0.5, MaskSpace::kCrop);
  ASSERT_EQ(m.layers.size(), 1u);
  EXPECT_EQ(cv::countNonZero(m.layers[0]), 2);
}

TEST(PersonMasksFromProbability, GivesOneLayerPerInstance) {
  cv::Mat a = cv::Mat::zeros(224, 224, CV_32FC1), b = cv::Mat::zeros(224, 224, CV_32FC1);
  a(cv::Rect(50, 50, 40, 100)).setTo(0.9f);
  b(cv::Rect(60, 50, 40, 100)).setTo(0.8f);  // overlaps a: two layers keep both people
  PersonMasks m = PersonMasksFromProbability(std::vector<cv::Mat>{a, cv::Mat(), b}, 0.5, MaskSpace::kCrop);
  ASSERT_EQ(m.layers.size(), 2u);
  cv::Mat sil = Rect({224, 224}, {60, 50, 40, 100});
  EXPECT_DOUBLE_EQ(*BestPersonDice(sil, m, IdentityWindow(), true), 1.0);
}

// ---------------------------------------------------------------------------------------------------------
// SegIouMonitor with a fixed source.

class FixedSource : public SegmentationSource {
 public:
  explicit FixedSource(base::StatusOr<PersonMasks> r) : result_(std::move(r)) {}
  std::string name() const override { return "fixed"; }
  base::StatusOr<PersonMasks> Segment(const PreparedFrame&) const override { return result_; }

 private:
  base::StatusOr<PersonMasks> result_;
};

struct SegFrame {
  Frame frame;
  PreparedFrame prepared;
  SegFrame() {
    frame.image = cv::Mat::zeros(224, 224, CV_8UC3);
    frame.crop = IdentityWindow();
    prepared.frame = &frame;
    prepared.silhouette = Rect({224, 224}, {50, 50, 40, 100});
    prepared.silhouette_area = 4000;
    prepared.has_image = prepared.mesh_ok = prepared.camera_ok = prepared.crop_ok = prepared.silhouette_ok = true;
  }
};

TEST(SegIouMonitor, ReportsDiceAsScoreAndItsIoU) {
  PersonMasks masks{MaskSpace::kOriginal, {Rect({224, 224}, {50, 100, 40, 50})}};  // half the silhouette
  SegIouMonitor seg(std::make_shared<FixedSource>(masks), {});
  SegFrame f;
  MonitorOutput out = seg.Evaluate(f.prepared, nullptr);
  ASSERT_TRUE(out.valid) << out.reason;
  EXPECT_EQ(out.monitor, "seg");
  EXPECT_DOUBLE_EQ(out.score, 2.0 * 2000 / 6000);
  EXPECT_DOUBLE_EQ(out.badness, 1.0 - out.score);
  EXPECT_NEAR(out.predicted.mask_iou, 0.5, 1e-12);  // |∩| 2000 / |∪| 4000
  EXPECT_TRUE(std::isnan(out.predicted.mpjpe_mm));
}

TEST(SegIouMonitor, SourceErrorIsAnInvalidOutputWithItsMessage) {
  SegIouMonitor seg(std::make_shared<FixedSource>(base::NotFoundError("no mask file /x/y.png")), {});
  SegFrame f;
  MonitorOutput out = seg.Evaluate(f.prepared, nullptr);
  EXPECT_FALSE(out.valid);
  EXPECT_TRUE(std::isnan(out.badness));
  EXPECT_NE(out.reason.find("/x/y.png"), std::string::npos) << out.reason;
}

TEST(SegIouMonitor, MaskOfAnotherSizeThanTheImageIsInvalid) {
  PersonMasks masks{MaskSpace::kOriginal, {cv::Mat::zeros(100, 100, CV_8UC1)}};
  SegIouMonitor seg(std::make_shared<FixedSource>(masks), {});
  SegFrame f;
  MonitorOutput out = seg.Evaluate(f.prepared, nullptr);
  EXPECT_FALSE(out.valid);
  EXPECT_NE(out.reason.find("100x100"), std::string::npos) << out.reason;
}

TEST(SegIouMonitor, EmptySilhouetteIsInvalid) {
  SegIouMonitor seg(std::make_shared<FixedSource>(PersonMasks{}), {});
  SegFrame f;
  f.prepared.silhouette.setTo(0);
  f.prepared.silhouette_ok = false;
  MonitorOutput out = seg.Evaluate(f.prepared, nullptr);
  EXPECT_FALSE(out.valid);
  EXPECT_NE(out.reason.find("silhouette"), std::string::npos) << out.reason;
}

TEST(SegIouMonitor, NullSourceIsRejected) {
  EXPECT_EQ(SegIouMonitor::Create(nullptr, {}).status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_THROW(SegIouMonitor(nullptr, {}), std::invalid_argument);
  SegIouMonitor::Options unnamed;
  unnamed.name = "";
  EXPECT_EQ(SegIouMonitor::Create(std::make_shared<FixedSource>(PersonMasks{}), unnamed).status().code(),
            base::StatusCode::kInvalidArgument);
}

// ---------------------------------------------------------------------------------------------------------
// Precomputed sources.

TEST(PngMaskSource, ReadsInstanceLabelledPngByImageName) {
  const std::string dir = TempDir("png_labels");
  fs::create_directories(dir + "/images");
  cv::Mat labels = cv::Mat::zeros(224, 224, CV_8UC1);
  labels(cv::Rect(150, 50, 40, 100)).setTo(1);
  labels(cv::Rect(50, 50, 40, 100)).setTo(2);
  ASSERT_TRUE(cv::imwrite(dir + "/images/000003.png", labels));
  PngMaskSource::Options o;
  o.dir = dir;
  auto source = PngMaskSource::Create(o);
  ASSERT_TRUE(source.ok()) << source.status().ToString();
  SegFrame f;
  f.frame.image_name = "images/000003.jpg";
  EXPECT_EQ((*source)->PathFor(f.frame), dir + "/images/000003.png");
  auto masks = (*source)->Segment(f.prepared);
  ASSERT_TRUE(masks.ok()) << masks.status().ToString();
  ASSERT_EQ(masks->layers.size(), 1u);
  EXPECT_DOUBLE_EQ(*BestPersonDice(f.prepared.silhouette, *masks, f.frame.crop, true), 1.0);
  fs::remove_all(dir);
}

TEST(PngMaskSource, FallsBackToTheFileNameAndToIndexNames) {
  const std::string dir = TempDir("png_names");
  ASSERT_TRUE(cv::imwrite(dir + "/im0042.png", Rect({224, 224}, {0, 0, 10, 10})));
  ASSERT_TRUE(cv::imwrite(dir + "/000042.png", Rect({224, 224}, {0, 0, 20, 20})));
  PngMaskSource::Options o;
  o.dir = dir;
  auto by_name = PngMaskSource::Create(o);
  ASSERT_TRUE(by_name.ok());
  SegFrame f;
  f.frame.image_name = "lsp/images/im0042.jpg";  // not mirrored in the mask dir: file-name fallback
  f.frame.index = 42;
  auto m = (*by_name)->Segment(f.prepared);
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_EQ(cv::countNonZero(m->layers[0]), 100);
  o.naming = PngMaskSource::Naming::kIndex;
  auto by_index = PngMaskSource::Create(o);
  ASSERT_TRUE(by_index.ok());
  m = (*by_index)->Segment(f.prepared);
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_EQ(cv::countNonZero(m->layers[0]), 400);
  fs::remove_all(dir);
}

TEST(PngMaskSource, BinaryKindThresholdsColourMasks) {
  const std::string dir = TempDir("png_binary");
  cv::Mat colour = cv::Mat::zeros(224, 224, CV_8UC3);
  colour(cv::Rect(50, 50, 40, 100)).setTo(cv::Scalar(255, 255, 255));
  colour(cv::Rect(0, 0, 10, 10)).setTo(cv::Scalar(60, 60, 60));  // below the threshold
  ASSERT_TRUE(cv::imwrite(dir + "/a.png", colour));
  PngMaskSource::Options o;
  o.dir = dir;
  auto labels = PngMaskSource::Create(o);
  SegFrame f;
  f.frame.image_name = "a.jpg";
  EXPECT_EQ((*labels)->Segment(f.prepared).status().code(), base::StatusCode::kInvalidArgument);
  o.kind = PngMaskSource::Kind::kBinary;
  auto binary = PngMaskSource::Create(o);
  auto m = (*binary)->Segment(f.prepared);
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_EQ(cv::countNonZero(m->layers[0]), 4000);
  fs::remove_all(dir);
}

TEST(PngMaskSource, MissingFileIsNotFoundNamingThePath) {
  const std::string dir = TempDir("png_missing");
  PngMaskSource::Options o;
  o.dir = dir;
  auto source = PngMaskSource::Create(o);
  SegFrame f;
  f.frame.image_name = "nobody.jpg";
  auto m = (*source)->Segment(f.prepared);
  EXPECT_EQ(m.status().code(), base::StatusCode::kNotFound);
  EXPECT_NE(m.status().message().find("nobody.png"), std::string::npos) << m.status().message();
  fs::remove_all(dir);
}

TEST(PngMaskSource, MaskOfWrongSizeIsInvalidArgument) {
  const std::string dir = TempDir("png_size");
  ASSERT_TRUE(cv::imwrite(dir + "/a.png", Rect({100, 80}, {0, 0, 10, 10})));
  PngMaskSource::Options o;
  o.dir = dir;
  auto source = PngMaskSource::Create(o);
  SegFrame f;
  f.frame.image_name = "a.png";
  auto m = (*source)->Segment(f.prepared);
  EXPECT_EQ(m.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(m.status().message().find("100x80"), std::string::npos) << m.status().message();
  fs::remove_all(dir);
}

TEST(PngMaskSourceOptions, ValidatesEachField) {
  PngMaskSource::Options o;
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);  // dir is required
  o.dir = "/tmp";
  EXPECT_TRUE(o.Validate().ok());
  o.index_digits = 0;
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
  o.index_digits = 6;
  o.binary_threshold = 0;
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
  o.binary_threshold = 128;
  o.dir = "/nonexistent/posewatch/masks";
  EXPECT_EQ(PngMaskSource::Create(o).status().code(), base::StatusCode::kNotFound);
}

TEST(NpzMaskSource, SlicesByIndexKeyGiveSeveralPeoplePerSample) {
  const std::string dir = TempDir("npz_index");
  // Three slices: two for sample 5 (one exact, one elsewhere), one for sample 2.
  std::vector<uint8_t> masks(3 * 224 * 224, 0);
  auto fill = [&](int k, cv::Rect r) {
    cv::Mat slice(224, 224, CV_8UC1, masks.data() + static_cast<size_t>(k) * 224 * 224);
    slice(r).setTo(1);
  };
  fill(0, {150, 50, 40, 100});
  fill(1, {50, 50, 40, 100});
  fill(2, {0, 0, 5, 5});
  const int64_t index[] = {5, 5, 2};
  io::NpzWriter w;
  w.Add("masks", io::NpyArray::FromUInt8({3, 224, 224}, masks.data()));
  w.Add("index", io::NpyArray::FromInt64({3}, index));
  ASSERT_TRUE(w.Write(dir + "/masks.npz").ok());
  auto source = OpenPrecomputedMasks(dir + "/masks.npz");
  ASSERT_TRUE(source.ok()) << source.status().ToString();
  SegFrame f;
  f.frame.index = 5;
  auto m = (*source)->Segment(f.prepared);
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_EQ(m->layers.size(), 2u);
  EXPECT_DOUBLE_EQ(*BestPersonDice(f.prepared.silhouette, *m, f.frame.crop, true), 1.0);
  f.frame.index = 7;  // no slice: nobody detected
  m = (*source)->Segment(f.prepared);
  ASSERT_TRUE(m.ok());
  EXPECT_TRUE(m->layers.empty());
  fs::remove_all(dir);
}

TEST(NpzMaskSource, WithoutIndexSliceKIsSampleK) {
  const std::string dir = TempDir("npz_position");
  std::vector<uint8_t> masks(2 * 224 * 224, 0);
  cv::Mat(224, 224, CV_8UC1, masks.data() + 224 * 224)(cv::Rect(50, 50, 40, 100)).setTo(255);
  io::NpzWriter w;
  w.Add("masks", io::NpyArray::FromUInt8({2, 224, 224}, masks.data()));
  ASSERT_TRUE(w.Write(dir + "/m.npz").ok());
  auto source = NpzMaskSource::Open(dir + "/m.npz");
  ASSERT_TRUE(source.ok()) << source.status().ToString();
  EXPECT_EQ((*source)->num_slices(), 2);
  SegFrame f;
  f.frame.index = 1;
  auto m = (*source)->Segment(f.prepared);
  ASSERT_TRUE(m.ok());
  EXPECT_DOUBLE_EQ(*BestPersonDice(f.prepared.silhouette, *m, f.frame.crop, true), 1.0);
  f.frame.index = 2;
  EXPECT_EQ((*source)->Segment(f.prepared).status().code(), base::StatusCode::kNotFound);
  f.frame.index = -1;
  EXPECT_EQ((*source)->Segment(f.prepared).status().code(), base::StatusCode::kInvalidArgument);
  fs::remove_all(dir);
}

TEST(NpzMaskSource, RejectsWrongShapesAndDtypes) {
  const std::string dir = TempDir("npz_bad");
  const float f[4] = {0, 1, 0, 1};
  io::NpzWriter w;
  w.Add("masks", io::NpyArray::FromFloat32({1, 2, 2}, f));
  ASSERT_TRUE(w.Write(dir + "/float.npz").ok());
  EXPECT_EQ(NpzMaskSource::Open(dir + "/float.npz").status().code(), base::StatusCode::kInvalidArgument);
  const uint8_t u[4] = {0, 1, 0, 1};
  io::NpzWriter w2;
  w2.Add("masks", io::NpyArray::FromUInt8({4}, u));
  ASSERT_TRUE(w2.Write(dir + "/flat.npz").ok());
  EXPECT_EQ(NpzMaskSource::Open(dir + "/flat.npz").status().code(), base::StatusCode::kInvalidArgument);
  io::NpzWriter w3;
  const int64_t idx[2] = {0, 1};
  w3.Add("masks", io::NpyArray::FromUInt8({1, 2, 2}, u));
  w3.Add("index", io::NpyArray::FromInt64({2}, idx));
  ASSERT_TRUE(w3.Write(dir + "/index.npz").ok());
  EXPECT_EQ(NpzMaskSource::Open(dir + "/index.npz").status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(NpzMaskSource::Open(dir + "/none.npz").status().code(), base::StatusCode::kNotFound);
  fs::remove_all(dir);
}

TEST(OpenPrecomputedMasks, PicksTheSourceByPathKind) {
  const std::string dir = TempDir("open");
  auto png = OpenPrecomputedMasks(dir);
  ASSERT_TRUE(png.ok());
  EXPECT_EQ((*png)->name(), "png:" + dir);
  EXPECT_EQ(OpenPrecomputedMasks(dir + "/missing").status().code(), base::StatusCode::kNotFound);
  ASSERT_TRUE(base::Status().ok());
  {
    std::FILE* f = std::fopen((dir + "/x.txt").c_str(), "w");
    std::fclose(f);
  }
  EXPECT_EQ(OpenPrecomputedMasks(dir + "/x.txt").status().code(), base::StatusCode::kInvalidArgument);
  fs::remove_all(dir);
}

TEST(MaskSpace, RoundTripsThroughStrings) {
  for (MaskSpace s : {MaskSpace::kOriginal, MaskSpace::kCrop}) EXPECT_EQ(*MaskSpaceFromString(ToString(s)), s);
  EXPECT_EQ(MaskSpaceFromString("full").status().code(), base::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace posewatch::monitors
