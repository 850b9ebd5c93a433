#include <gtest/gtest.h>

#include <filesystem>
#include <set>

#include "posewatch/synth/background.h"
#include "synth_test_util.h"

namespace posewatch::synth {
namespace {

using testing::ProceduralBackgrounds;
using testing::RealBackgroundsInstalled;

TEST(BackgroundPools, ShareNoPhotoAndNoVideoFrame) {
  std::set<std::string> train;
  for (const auto& g : StudioPhotoGroups(BackgroundPool::kTrain)) train.insert(g.begin(), g.end());
  size_t eval_count = 0;
  for (const auto& g : StudioPhotoGroups(BackgroundPool::kEval)) {
    for (const auto& name : g) {
      EXPECT_EQ(train.count(name), 0u) << name << " is in both pools";
      ++eval_count;
    }
  }
  EXPECT_GE(train.size(), 8u);
  EXPECT_GE(eval_count, 8u);
  const FrameRange t = StreetFramePool(BackgroundPool::kTrain), e = StreetFramePool(BackgroundPool::kEval);
  EXPECT_TRUE(t.end <= e.begin || e.end <= t.begin);
  EXPECT_GE(e.begin - t.end, 30) << "at least 3 s between the pools";
  EXPECT_GE(t.size(), 300);
  EXPECT_GE(e.size(), 300);
}

TEST(BackgroundPools, NamesRoundTripAndUnknownIsInvalidArgument) {
  EXPECT_EQ(*BackgroundPoolFromString("train"), BackgroundPool::kTrain);
  EXPECT_EQ(*BackgroundPoolFromString(ToString(BackgroundPool::kEval)), BackgroundPool::kEval);
  EXPECT_EQ(BackgroundPoolFromString("test").status().code(), base::StatusCode::kInvalidArgument);
}

TEST(BackgroundOptions, DefaultsAreValidAndEachConstraintIsChecked) {
  EXPECT_TRUE(BackgroundOptions{}.Validate().ok());
  BackgroundOptions o;
  o.plain_wall_probability = 1.5;
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
  o = {};
  o.min_crop_fraction = 0.0;
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
  o = {};
  o.min_crop_fraction = 0.9;
  o.max_crop_fraction = 0.5;
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
  o = {};
  o.max_crop_fraction = 1.2;
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
}

TEST(BackgroundLibrary, MissingSourcesFailWithInstallHintWhenFallbackIsOff) {
  BackgroundOptions o;
  o.data_dir = testing::FreshTempDir("nobg");
  o.allow_procedural_fallback = false;
  auto lib = BackgroundLibrary::Create(o, BackgroundPool::kEval);
  ASSERT_FALSE(lib.ok());
  EXPECT_EQ(lib.status().code(), base::StatusCode::kUnavailable);
  EXPECT_NE(lib.status().message().find("opencv-doc"), std::string::npos);
  o.allow_procedural_fallback = true;
  base::SetLogLevel(base::LogLevel::kError);
  auto fallback = BackgroundLibrary::Create(o, BackgroundPool::kEval);
  ASSERT_TRUE(fallback.ok());
  EXPECT_EQ(fallback->studio_source(), BackgroundSource::kProcedural);
  EXPECT_EQ(fallback->street_source(), BackgroundSource::kProcedural);
  EXPECT_NE(fallback->Describe().find("procedural"), std::string::npos);
}

TEST(BackgroundLibrary, ProceduralBackgroundsAreDeterministicAndVaried) {
  const BackgroundLibrary lib = ProceduralBackgrounds();
  base::Rng a(7), b(7), c(8);
  const cv::Mat x = lib.StudioBackground(320, 240, a), y = lib.StudioBackground(320, 240, b),
                z = lib.StudioBackground(320, 240, c);
  ASSERT_EQ(x.type(), CV_8UC3);
  ASSERT_EQ(x.size(), cv::Size(320, 240));
  EXPECT_EQ(cv::norm(x, y, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(x, z, cv::NORM_L1), 0.0);
}

TEST(BackgroundLibrary, StreetClipsMoveFromFrameToFrame) {
  const BackgroundLibrary lib = ProceduralBackgrounds();
  base::Rng rng(3);
  const int start = lib.SampleStreetStart(6, rng);
  const FrameRange pool = StreetFramePool(BackgroundPool::kEval);
  EXPECT_GE(start, pool.begin);
  EXPECT_LE(start + 6, pool.end);
  base::Rng r1(4);
  auto frames = lib.StreetFrames(start, 6, 256, 192, r1);
  ASSERT_TRUE(frames.ok());
  ASSERT_EQ(frames->size(), 6u);
  EXPECT_GT(cv::norm((*frames)[0], (*frames)[5], cv::NORM_L1), 0.0) << "figures should move";
}

TEST(BackgroundLibrary, RealPhotosOfEveryGroupLoad) {
  if (!RealBackgroundsInstalled()) GTEST_SKIP() << "opencv-doc not installed";
  for (BackgroundPool pool : {BackgroundPool::kTrain, BackgroundPool::kEval}) {
    BackgroundOptions o;
    o.allow_procedural_fallback = false;
    auto lib = BackgroundLibrary::Create(o, pool);
    ASSERT_TRUE(lib.ok()) << lib.status().ToString();
    EXPECT_EQ(lib->studio_source(), BackgroundSource::kReal);
    EXPECT_EQ(lib->street_source(), BackgroundSource::kReal);
    base::Rng rng(1);
    const cv::Mat bg = lib->StudioBackground(640, 480, rng);
    EXPECT_EQ(bg.size(), cv::Size(640, 480));
  }
}

TEST(BackgroundLibrary, VideoFramesAreTheSameWhateverTheReadOrder) {
  if (!RealBackgroundsInstalled()) GTEST_SKIP() << "opencv-doc not installed";
  auto lib = BackgroundLibrary::Create({}, BackgroundPool::kEval);
  ASSERT_TRUE(lib.ok());
  base::Rng unused(0);
  const int start = StreetFramePool(BackgroundPool::kEval).begin + 40;
  // Forwards, overlapping (cache hits), then backwards (reopen and seek): the pixels must agree.
  auto a = lib->StreetFrames(start, 5, 768, 576, unused);
  auto b = lib->StreetFrames(start + 2, 5, 768, 576, unused);
  auto c = lib->StreetFrames(start - 30, 2, 768, 576, unused);
  auto d = lib->StreetFrames(start + 2, 3, 768, 576, unused);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok() && d.ok());
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(cv::norm((*a)[static_cast<size_t>(k + 2)], (*b)[static_cast<size_t>(k)], cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm((*a)[static_cast<size_t>(k + 2)], (*d)[static_cast<size_t>(k)], cv::NORM_INF), 0.0);
  }
  // Real pedestrians walk through the background.
  EXPECT_GT(cv::norm((*a)[0], (*a)[4], cv::NORM_L1), 0.0);
}

}  // namespace
}  // namespace posewatch::synth
