#include <gtest/gtest.h>
#include <opencv2/videoio.hpp>

#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include "testing/cli_runner.h"
#include "posewatch/io/csv.h"
#include "posewatch/monitors/suite.h"
#include "posewatch/video/watch.h"
#include "video/video_test_util.h"

namespace posewatch::video {
namespace {

using testing::RestPoseEstimator;
using testing::ScopedTempDir;
using testing::SyntheticStreet;

struct WatchRun {
  base::StatusOr<WatchSummary> summary = base::InternalError("not run");
  std::string out;
};

WatchRun WatchSynthetic(const ScopedTempDir& dir, const RestPoseEstimator& est, bool with_rules) {
  WatchRun r;
  SyntheticStreet street;
  const std::string video = dir.File("street.avi");
  if (!street.Write(video)) {
    r.summary = base::UnavailableError("OpenCV cannot write MJPG here");
    return r;
  }
  auto fg = std::make_shared<ForegroundSegmentation>();
  monitors::MonitorSuite::Options so;
  so.body_model = std::make_shared<body::BodyModel>(body::BodyModel::Builtin());
  so.monitors = {"feature", "canny", "time", "seg"};
  so.segmentation = fg;
  if (with_rules) so.reject.push_back({"canny", 0.9});
  auto suite = monitors::MonitorSuite::Create(so).value();
  auto det = BackgroundSubtractionDetector::Create({}).value();
  auto tracker = IouTracker::Create({}).value();
  WatchOptions o;
  o.video_path = video;
  o.out_dir = r.out = dir.File("out");
  o.segmentation = fg;
  o.bootstrap_replicates = 50;
  r.summary = WatchVideo(o, *det, *tracker, est, suite);
  return r;
}

TEST(WatchVideo, WritesACsvWithTheDocumentedColumnsAndOneRowPerTrackedPerson) {
  ScopedTempDir dir("watch_csv");
  RestPoseEstimator est;
  const WatchRun r = WatchSynthetic(dir, est, /*with_rules=*/true);
  ASSERT_TRUE(r.summary.ok()) << r.summary.status().ToString();
  const auto csv = io::ReadCsv(r.out + "/persons.csv").value();
  EXPECT_EQ(csv.columns(), PersonCsvColumns({"feature", "canny", "time", "seg"}));
  EXPECT_EQ(csv.num_rows(), r.summary->person_frames);
  // Both people, tracked most of the time they are apart (minus warm-up and confirmation).
  EXPECT_GT(csv.num_rows(), 80);
  const auto decision = csv.GetColumn("decision").value();
  for (const std::string& d : decision) EXPECT_TRUE(d == "accept" || d == "reject") << d;
  const auto est_valid = csv.GetColumnDouble("est_valid").value();
  for (double v : est_valid) EXPECT_EQ(v, 1.0);
  // Every person has a foreground reference on a static camera with moving people.
  const auto iou = csv.GetColumnDouble("real_mask_iou").value();
  int finite = 0;
  for (double v : iou) finite += std::isfinite(v) && v >= 0.0 && v <= 1.0;
  EXPECT_GT(finite, csv.num_rows() * 8 / 10);
  // One batch per frame with people, never one call per person.
  EXPECT_LE(est.batches(), SyntheticStreet::kFrames);
  EXPECT_TRUE(std::filesystem::exists(r.out + "/index.html"));
  EXPECT_TRUE(std::filesystem::exists(r.out + "/summary.json"));
  ASSERT_EQ(r.summary->correlations.size(), 4u);
  EXPECT_EQ(r.summary->correlations[1].monitor, "canny");
}

TEST(WatchVideo, TheTwoPeopleKeepTheirTrackIdsThroughTheCrossing) {
  ScopedTempDir dir("watch_ids");
  RestPoseEstimator est;
  const WatchRun r = WatchSynthetic(dir, est, /*with_rules=*/false);
  ASSERT_TRUE(r.summary.ok()) << r.summary.status().ToString();
  const auto csv = io::ReadCsv(r.out + "/persons.csv").value();
  const auto frame = csv.GetColumnDouble("frame").value(), id = csv.GetColumnDouble("track_id").value();
  const auto x = csv.GetColumnDouble("box_x").value(), w = csv.GetColumnDouble("box_w").value();
  const auto y = csv.GetColumnDouble("box_y").value(), h = csv.GetColumnDouble("box_h").value();
  std::map<int, std::set<int>> ids;
  for (int64_t i = 0; i < csv.num_rows(); ++i) {
    const int t = static_cast<int>(frame[i]);
    if (!SyntheticStreet::Apart(t)) continue;
    const Box b{x[i], y[i], w[i], h[i], 1.0};
    for (int person = 0; person < 2; ++person) {
      if (BoxIoU(b, SyntheticStreet::TrueBox(person, t)) >= 0.5) ids[person].insert(static_cast<int>(id[i]));
    }
  }
  EXPECT_EQ(ids[0].size(), 1u);
  EXPECT_EQ(ids[1].size(), 1u);
  ASSERT_EQ(ids.size(), 2u);
  EXPECT_NE(*ids[0].begin(), *ids[1].begin());
}

TEST(WatchVideo, TheAnnotatedVideoHasEveryFrameOfTheInput) {
  ScopedTempDir dir("watch_frames");
  RestPoseEstimator est;
  const WatchRun r = WatchSynthetic(dir, est, /*with_rules=*/true);
  ASSERT_TRUE(r.summary.ok()) << r.summary.status().ToString();
  EXPECT_EQ(r.summary->frames, SyntheticStreet::kFrames);
  cv::VideoCapture cap(r.out + "/annotated.avi");
  ASSERT_TRUE(cap.isOpened());
  int n = 0;
  cv::Mat f;
  while (cap.read(f)) {
    ++n;
    EXPECT_EQ(f.size(), cv::Size(SyntheticStreet::kWidth, SyntheticStreet::kHeight));
  }
  EXPECT_EQ(n, SyntheticStreet::kFrames);
}

TEST(WatchVideo, FailsWithNotFoundForAMissingVideoAndDataLossForAnUnreadableOne) {
  ScopedTempDir dir("watch_bad");
  EXPECT_EQ(ProbeVideo(dir.File("missing.avi")).status().code(), base::StatusCode::kNotFound);
  std::ofstream(dir.File("garbage.avi")) << "this is not a video, just text that pretends to be one\n";
  const auto bad = ProbeVideo(dir.File("garbage.avi"));
  EXPECT_EQ(bad.status().code(), base::StatusCode::kDataLoss);
  EXPECT_NE(bad.status().message().find("garbage.avi"), std::string::npos);
  EXPECT_EQ(ProbeVideo(dir.path()).status().code(), base::StatusCode::kInvalidArgument);
}

TEST(WatchVideo, OptionsDefaultsNeedOnlyThePathsAndConstraintsAreChecked) {
  WatchOptions o;
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
  o.video_path = "v.avi";
  o.out_dir = "out";
  EXPECT_TRUE(o.Validate().ok());
  o.end_frame = 0;
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
  o.end_frame = -1;
  o.gallery_size = 100;
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
  o.gallery_size = 8;
  o.box_expand = 0.5;
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
}

TEST(WatchCommand, ExitsOneNamingTheFileForAMissingOrUnreadableVideo) {
#ifndef POSEWATCH_CLI_HAS_WATCH
  GTEST_SKIP() << "posewatch watch is built only with the learn module (LibTorch)";
#endif
  ScopedTempDir dir("watch_cli");
  const auto missing = posewatch::testing::RunCli("watch --video " + dir.File("nope.avi") +
                                                  " --estimator " + dir.File("est.pt") + " --out " + dir.File("out"));
  EXPECT_EQ(missing.code, 1) << missing.out;
  EXPECT_NE(missing.out.find("nope.avi"), std::string::npos) << missing.out;
  std::ofstream(dir.File("text.avi")) << "not a video\n";
  const auto unreadable = posewatch::testing::RunCli("watch --video " + dir.File("text.avi") + " --estimator " +
                                                     dir.File("est.pt") + " --out " + dir.File("out"));
  EXPECT_EQ(unreadable.code, 1) << unreadable.out;
  EXPECT_NE(unreadable.out.find("text.avi"), std::string::npos) << unreadable.out;
  const auto usage = posewatch::testing::RunCli("watch --estimator x.pt --out o");
  EXPECT_EQ(usage.code, 2) << usage.out;
}

}  // namespace
}  // namespace posewatch::video
