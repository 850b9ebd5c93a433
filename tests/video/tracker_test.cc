#include <gtest/gtest.h>

#include <map>

#include "posewatch/video/tracker.h"

namespace posewatch::video {
namespace {

TEST(IouTrackerOptions, DefaultsAreValidAndEachConstraintIsChecked) {
  EXPECT_TRUE(IouTracker::Options{}.Validate().ok());
  auto bad = [](auto mutate) {
    IouTracker::Options o;
    mutate(o);
    return o.Validate().code();
  };
  EXPECT_EQ(bad([](auto& o) { o.min_iou = 1.5; }), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](auto& o) { o.max_center_distance = -1; }), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](auto& o) { o.min_hits = 0; }), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](auto& o) { o.max_missed = -1; }), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](auto& o) { o.velocity_smoothing = 0; }), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](auto& o) { o.size_smoothing = 2; }), base::StatusCode::kInvalidArgument);
}

TEST(IouTracker, ReportsATrackOnlyFromItsMinHitsthMatch) {
  IouTracker::Options o;
  o.min_hits = 3;
  auto t = IouTracker::Create(o).value();
  EXPECT_TRUE(t->Update({{0, 0, 20, 60}}).empty());
  EXPECT_TRUE(t->Update({{2, 0, 20, 60}}).empty());
  const auto third = t->Update({{4, 0, 20, 60}});
  ASSERT_EQ(third.size(), 1u);
  EXPECT_EQ(third[0].track_id, 1);
  EXPECT_EQ(third[0].hits, 3);
}

TEST(IouTracker, AOneFrameFalseDetectionNeverBecomesATrack) {
  auto t = IouTracker::Create({}).value();
  t->Update({{100, 100, 20, 60}});
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(t->Update({}).empty());
  EXPECT_EQ(t->num_live_tracks(), 0);
}

TEST(IouTracker, EndsATrackAfterMaxMissedFrames) {
  IouTracker::Options o;
  o.min_hits = 1;
  o.max_missed = 2;
  auto t = IouTracker::Create(o).value();
  t->Update({{0, 0, 20, 60}});
  t->Update({});
  t->Update({});
  EXPECT_EQ(t->num_live_tracks(), 1);
  t->Update({});
  EXPECT_EQ(t->num_live_tracks(), 0);
  // A detection there now is a new person.
  EXPECT_EQ(t->Update({{0, 0, 20, 60}}).at(0).track_id, 2);
}

// Two people walk toward each other along one row; while they overlap only one merged box is detected; after
// they separate each must have its id back.
TEST(IouTracker, KeepsBothIdsThroughACrossingWithAMergedDetection) {
  auto t = IouTracker::Create({}).value();
  auto box = [](int p, int f) {
    const double cx = p == 0 ? 30.0 + 4.0 * f : 290.0 - 4.0 * f;
    return Box{cx - 11, 100, 22, 64, 1.0};
  };
  std::map<int, int64_t> id_before, id_after;  // person -> id
  for (int f = 0; f < 70; ++f) {
    const Box a = box(0, f), b = box(1, f);
    std::vector<Box> dets;
    const bool merged = std::abs(a.center_x() - b.center_x()) < 26;
    if (merged) {
      const double x0 = std::min(a.x, b.x), x1 = std::max(a.x + a.width, b.x + b.width);
      dets.push_back({x0, 100, x1 - x0, 64, 1.0});
    } else {
      dets = {a, b};
    }
    for (const TrackedBox& tb : t->Update(dets)) {
      if (merged) continue;
      const int person = BoxIoU(tb.box, a) > 0.5 ? 0 : 1;
      auto& ids = f < 32 ? id_before : id_after;
      if (ids.count(person)) {
        EXPECT_EQ(ids[person], tb.track_id) << "frame " << f << " person " << person;
      }
      ids[person] = tb.track_id;
    }
  }
  ASSERT_EQ(id_before.size(), 2u);
  ASSERT_EQ(id_after.size(), 2u);
  EXPECT_EQ(id_before[0], id_after[0]);
  EXPECT_EQ(id_before[1], id_after[1]);
}

}  // namespace
}  // namespace posewatch::video
