#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <map>
#include <set>

#include "posewatch/video/foreground_masks.h"
#include "posewatch/video/person_detector.h"
#include "posewatch/video/tracker.h"
#include "video/video_test_util.h"

namespace posewatch::video {
namespace {

using testing::ScopedTempDir;
using testing::SyntheticStreet;

TEST(ForegroundModelOptions, DefaultsAreValidAndEachConstraintIsChecked) {
  EXPECT_TRUE(ForegroundModel::Options{}.Validate().ok());
  auto bad = [](auto mutate) {
    ForegroundModel::Options o;
    mutate(o);
    return o.Validate().code();
  };
  EXPECT_EQ(bad([](auto& o) { o.history = 0; }), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](auto& o) { o.var_threshold = 0; }), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](auto& o) { o.downscale = 0; }), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](auto& o) { o.open_px = 40; }), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](auto& o) { o.close_px = -1; }), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](auto& o) { o.learning_rate = 2; }), base::StatusCode::kInvalidArgument);
}

TEST(DetectorOptions, DefaultsAreValidAndConstraintsAreChecked) {
  EXPECT_TRUE(BackgroundSubtractionDetector::Options{}.Validate().ok());
  EXPECT_TRUE(HogOptions{}.Validate().ok());
  EXPECT_TRUE(MotBoxesDetector::Options{}.Validate().ok());
  BackgroundSubtractionDetector::Options o;
  o.min_aspect = 0;
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
  o = {};
  o.warmup_frames = -1;
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
  HogOptions h;
  h.scale_step = 1.0;
  EXPECT_EQ(h.Validate().code(), base::StatusCode::kInvalidArgument);
  h = {};
  h.upscale = 5;
  EXPECT_EQ(h.Validate().code(), base::StatusCode::kInvalidArgument);
}

TEST(BackgroundSubtractionDetector, FindsBothPeopleOfTheSyntheticStreetWhenTheyAreApart) {
  SyntheticStreet street;
  auto det = BackgroundSubtractionDetector::Create({}).value();
  int truths = 0, found = 0;
  for (int t = 0; t < SyntheticStreet::kFrames; ++t) {
    const auto boxes = det->Detect(street.Frame(t), t);
    ASSERT_TRUE(boxes.ok()) << boxes.status().ToString();
    EXPECT_EQ(det->foreground().size(), cv::Size(SyntheticStreet::kWidth, SyntheticStreet::kHeight));
    if (t < 15 || !SyntheticStreet::Apart(t)) continue;
    for (int p = 0; p < 2; ++p) {
      ++truths;
      for (const Box& b : *boxes) {
        if (BoxIoU(b, SyntheticStreet::TrueBox(p, t)) >= 0.5) {
          ++found;
          break;
        }
      }
    }
  }
  ASSERT_GT(truths, 40);
  EXPECT_GE(static_cast<double>(found) / truths, 0.9) << found << " of " << truths;
}

TEST(BackgroundSubtractionDetector, ReportsNobodyDuringWarmupAndRejectsAnEmptyFrame) {
  auto det = BackgroundSubtractionDetector::Create({}).value();
  SyntheticStreet street;
  EXPECT_TRUE(det->Detect(street.Frame(0), 0).value().empty());
  EXPECT_EQ(det->Detect(cv::Mat(), 1).status().code(), base::StatusCode::kInvalidArgument);
}

TEST(DetectorAndTracker, KeepTheIdsOfTheTwoPeopleThroughTheirCrossing) {
  SyntheticStreet street;
  auto det = BackgroundSubtractionDetector::Create({}).value();
  auto tracker = IouTracker::Create({}).value();
  std::map<int, std::set<int64_t>> ids;  // person -> ids it was given while apart
  for (int t = 0; t < SyntheticStreet::kFrames; ++t) {
    const auto people = tracker->Update(det->Detect(street.Frame(t), t).value());
    if (!SyntheticStreet::Apart(t)) continue;
    for (const TrackedBox& tb : people) {
      for (int p = 0; p < 2; ++p) {
        if (BoxIoU(tb.box, SyntheticStreet::TrueBox(p, t)) >= 0.5) ids[p].insert(tb.track_id);
      }
    }
  }
  ASSERT_EQ(ids.size(), 2u);
  EXPECT_EQ(ids[0].size(), 1u) << "person 0 changed id";
  EXPECT_EQ(ids[1].size(), 1u) << "person 1 changed id";
  EXPECT_NE(*ids[0].begin(), *ids[1].begin());
}

TEST(MotBoxesDetector, ReadsBoxesPerOneBasedFrame) {
  ScopedTempDir dir("mot");
  std::ofstream(dir.File("det.txt")) << "# comment\n1,-1,10,20,30,60,0.9,-1,-1,-1\n1,-1,100,20,30,60,0.2\n\n"
                                        "3,5,1.5,2.5,10,20,1\n";
  MotBoxesDetector::Options o;
  o.min_score = 0.5;
  auto det = MotBoxesDetector::Open(dir.File("det.txt"), o).value();
  EXPECT_EQ(det->num_boxes(), 2);
  const cv::Mat frame(10, 10, CV_8UC3, cv::Scalar::all(0));
  const auto f0 = det->Detect(frame, 0).value();
  ASSERT_EQ(f0.size(), 1u);
  EXPECT_EQ(f0[0].x, 10);
  EXPECT_EQ(f0[0].height, 60);
  EXPECT_TRUE(det->Detect(frame, 1).value().empty());
  EXPECT_EQ(det->Detect(frame, 2).value().at(0).x, 1.5);
}

TEST(MotBoxesDetector, FailsNamingFileAndLineForAMalformedLine) {
  ScopedTempDir dir("mot_bad");
  std::ofstream(dir.File("det.txt")) << "1,-1,10,20,30,60,0.9\n2,-1,ten,20,30,60,0.9\n";
  const auto det = MotBoxesDetector::Open(dir.File("det.txt"), {});
  ASSERT_EQ(det.status().code(), base::StatusCode::kDataLoss);
  EXPECT_NE(det.status().message().find("det.txt:2"), std::string::npos) << det.status().message();
  std::ofstream(dir.File("short.txt")) << "1,-1,10,20\n";
  EXPECT_EQ(MotBoxesDetector::Open(dir.File("short.txt"), {}).status().code(), base::StatusCode::kDataLoss);
  std::ofstream(dir.File("zero.txt")) << "1,-1,10,20,0,60,1\n";
  EXPECT_EQ(MotBoxesDetector::Open(dir.File("zero.txt"), {}).status().code(), base::StatusCode::kDataLoss);
  EXPECT_EQ(MotBoxesDetector::Open(dir.File("missing.txt"), {}).status().code(), base::StatusCode::kNotFound);
}

TEST(MotBoxesDetector, RefusesNulBytesAndValuesBeyondAnyVideoWithBoundedMessages) {
  ScopedTempDir dir("mot_hostile");
  {
    std::ofstream out(dir.File("nul.txt"), std::ios::binary);
    out << "1,-1,12" << std::string("\0\0", 2) << std::string(100000, '7') << ",20,30,60,0.9\n";
  }
  const auto nul = MotBoxesDetector::Open(dir.File("nul.txt"), {});
  ASSERT_EQ(nul.status().code(), base::StatusCode::kDataLoss);
  // strtod stops at the NUL: the field was read as 12 before.
  EXPECT_NE(nul.status().message().find("field 3: expected a number, found '12\\x00\\x00777"), std::string::npos)
      << nul.status().message().substr(0, 300);
  EXPECT_LT(nul.status().message().size(), 400u);
  std::ofstream(dir.File("frame.txt")) << "1e300,-1,10,20,30,60,0.9\n";
  const auto frame = MotBoxesDetector::Open(dir.File("frame.txt"), {});
  EXPECT_EQ(frame.status().code(), base::StatusCode::kDataLoss);
  EXPECT_NE(frame.status().message().find("frame: expected an integer in [1, 1e9]"), std::string::npos);
  EXPECT_LT(frame.status().message().size(), 400u);
  std::ofstream(dir.File("left.txt")) << "1,-1,-1e300,20,30,60,0.9\n";
  const auto left = MotBoxesDetector::Open(dir.File("left.txt"), {});
  EXPECT_EQ(left.status().code(), base::StatusCode::kDataLoss);
  EXPECT_NE(left.status().message().find("left: expected a value in [-1e6, 1e6] px"), std::string::npos);
  std::ofstream(dir.File("wide.txt")) << "1,-1,10,20,2e6,60,0.9\n";
  EXPECT_EQ(MotBoxesDetector::Open(dir.File("wide.txt"), {}).status().code(), base::StatusCode::kDataLoss);
}

TEST(MotBoxesDetector, NamesTheBoxesBeyondTheEndOfTheVideo) {
  ScopedTempDir dir("mot_beyond");
  std::ofstream(dir.File("det.txt")) << "1,-1,10,20,30,60,1\n12,-1,10,20,30,60,1\n40,-1,10,20,30,60,1\n"
                                        "40,-1,50,20,30,60,1\n";
  auto det = MotBoxesDetector::Open(dir.File("det.txt"), {}).value();
  EXPECT_EQ(det->InputBeyondVideo(40), "");
  const std::string note = det->InputBeyondVideo(10);
  EXPECT_NE(note.find("3 box(es) name frames 12 to 40 (1-based), beyond the video's 10 frames"), std::string::npos)
      << note;
  EXPECT_NE(note.find(dir.File("det.txt")), std::string::npos) << note;
}

TEST(RealMaskIoU, IsOneForASilhouetteEqualToTheForegroundAndNaNWithoutForeground) {
  // A window whose 224 crop maps 1:1 onto image pixels [0, 224): centre 112, scale 224 / 200.
  geometry::CropWindow w;
  w.center_px = {112.0, 112.0};
  w.scale = 224.0 / 200.0;
  cv::Mat fg = cv::Mat::zeros(224, 224, CV_8UC1);
  cv::rectangle(fg, cv::Rect(80, 40, 60, 150), cv::Scalar(255), cv::FILLED);
  const cv::Mat silhouette = fg.clone();
  EXPECT_NEAR(RealMaskIoU(silhouette, fg, Box{70, 30, 80, 170}, w), 1.0, 1e-9);
  cv::Mat half = cv::Mat::zeros(224, 224, CV_8UC1);
  cv::rectangle(half, cv::Rect(80, 40, 30, 150), cv::Scalar(255), cv::FILLED);
  EXPECT_NEAR(RealMaskIoU(half, fg, Box{70, 30, 80, 170}, w), 0.5, 1e-9);
  // Foreground outside the person's box is not the person.
  EXPECT_TRUE(std::isnan(RealMaskIoU(silhouette, fg, Box{0, 0, 20, 20}, w)));
}

TEST(ForegroundSegmentation, GivesOneLayerOfComponentsForTheFrameSetAndNotFoundForAnother) {
  ForegroundSegmentation seg;
  cv::Mat fg = cv::Mat::zeros(50, 50, CV_8UC1);
  cv::rectangle(fg, cv::Rect(5, 5, 10, 10), cv::Scalar(255), cv::FILLED);
  cv::rectangle(fg, cv::Rect(30, 30, 10, 10), cv::Scalar(255), cv::FILLED);
  ASSERT_TRUE(seg.SetFrame(7, fg).ok());
  monitors::Frame f;
  f.index = 7;
  monitors::PreparedFrame pf;
  pf.frame = &f;
  const auto masks = seg.Segment(pf);
  ASSERT_TRUE(masks.ok());
  ASSERT_EQ(masks->layers.size(), 1u);
  double max_label = 0;
  cv::minMaxLoc(masks->layers[0], nullptr, &max_label);
  EXPECT_EQ(max_label, 2.0);
  f.index = 8;
  EXPECT_EQ(seg.Segment(pf).status().code(), base::StatusCode::kNotFound);
  EXPECT_EQ(seg.SetFrame(9, cv::Mat(5, 5, CV_32F)).code(), base::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace posewatch::video
