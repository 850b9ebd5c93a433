// TimeM: the paper's shape + pose consistency, checked against hand-computed numbers.
#include <gtest/gtest.h>

#include <cmath>

#include "posewatch/monitors/time_monitor.h"

namespace posewatch::monitors {
namespace {

constexpr double kTol = 1e-9;
constexpr int kWrist = 13;  // L wrist: 5 hops from the pelvis, default weight 1/6

/// A frame of person `id` whose joints are all zero except the left wrist at (a, 0, 0), with betas (b0, b1).
struct TimeInput {
  Frame frame;
  PreparedFrame prepared;
  TimeInput(int64_t id, float a, float b0, float b1) {
    frame.person_id = id;
    frame.pred_betas = std::vector<float>{b0, b1};
    prepared.frame = &frame;
    prepared.mesh_ok = true;
    prepared.joints_h36m = geometry::Points3f::Zero(17, 3);
    prepared.joints_h36m(kWrist, 0) = a;
  }
  TimeInput(const TimeInput&) = delete;
};

double Score(const TimeMonitor& m, StreamState* s, int64_t id, float a, float b0, float b1) {
  TimeInput in(id, a, b0, b1);
  MonitorOutput out = m.Evaluate(in.prepared, s);
  EXPECT_TRUE(out.valid) << out.reason;
  EXPECT_EQ(out.monitor, "time");
  EXPECT_EQ(out.badness, out.score);
  return out.score;
}

TimeMonitor::Options HistoryOf(int h) {
  TimeMonitor::Options o;
  o.history = h;
  return o;
}

TEST(TimeMonitor, MatchesHandComputedSequenceWithPaperAverage) {
  TimeMonitor m(HistoryOf(2));
  StreamState s;
  // t0: first sighting -> 0.
  EXPECT_NEAR(Score(m, &s, 1, 0.0f, 0.f, 0.f), 0.0, kTol);
  // t1: L_sc = |(1,0)-(0,0)|^2 = 1; L_pc = 0.6^2/6 = 0.06. avg -> (0.5, 0).
  EXPECT_NEAR(Score(m, &s, 1, 0.6f, 1.f, 0.f), 1.06, 1e-7);
  // t2: L_sc = |(0.5,2)-(0.5,0)|^2 = 4; L_pc = min(0.3^2, 0.3^2)/6 = 0.015. avg -> (0.5, 1).
  EXPECT_NEAR(Score(m, &s, 1, 0.3f, 0.5f, 2.f), 4.015, 1e-7);
  // t3: history h = 2 holds t1 (0.6) and t2 (0.3), t0 is gone: L_pc = min(0.49, 0.16)/6; L_sc = 0.
  EXPECT_NEAR(Score(m, &s, 1, -0.1f, 0.5f, 1.f), 0.16 / 6.0, 1e-7);
}

TEST(TimeMonitor, CumulativeMeanOptionAveragesAllFrames) {
  TimeMonitor::Options o = HistoryOf(2);
  o.shape_average = ShapeAverage::kCumulativeMean;
  TimeMonitor m(o);
  StreamState s;
  Score(m, &s, 1, 0.0f, 0.f, 0.f);
  EXPECT_NEAR(Score(m, &s, 1, 0.6f, 1.f, 0.f), 1.06, 1e-7);       // mean of (0,0) is (0,0)
  EXPECT_NEAR(Score(m, &s, 1, 0.3f, 0.5f, 2.f), 4.015, 1e-7);     // mean (0.5, 0)
  // mean of (0,0), (1,0), (0.5,2) = (0.5, 2/3): L_sc = (1 - 2/3)^2 = 1/9.
  EXPECT_NEAR(Score(m, &s, 1, -0.1f, 0.5f, 1.f), 1.0 / 9.0 + 0.16 / 6.0, 1e-7);
}

TEST(TimeMonitor, HistoryLongerThanSequenceUsesAllFramesSeen) {
  TimeMonitor m(HistoryOf(10));
  StreamState s;
  Score(m, &s, 1, 0.0f, 0.f, 0.f);
  Score(m, &s, 1, 0.6f, 0.f, 0.f);
  // t2 at 0.05: min over t0 (0.05^2) and t1 (0.55^2).
  EXPECT_NEAR(Score(m, &s, 1, 0.05f, 0.f, 0.f), 0.0025 / 6.0, 1e-8);
  // t3 at -0.1 with h = 10: t0 (0.1^2) is still remembered, unlike with h = 2.
  EXPECT_NEAR(Score(m, &s, 1, -0.1f, 0.f, 0.f), 0.01 / 6.0, 1e-8);
}

TEST(TimeMonitor, FirstSightingScoresZeroWhateverThePose) {
  TimeMonitor m({});
  StreamState s;
  EXPECT_EQ(Score(m, &s, 42, 5.0f, 9.f, -9.f), 0.0);
  EXPECT_EQ(m.TrackedIds(s), 1u);
}

TEST(TimeMonitor, WeightsAndScalesEnterLinearly) {
  TimeMonitor::Options o;
  o.joint_weights.fill(0.0);
  o.joint_weights[kWrist] = 2.0;
  o.joint_scale = 1000.0;  // millimetres
  o.shape_weight = 0.5;
  o.pose_weight = 0.25;
  TimeMonitor m(o);
  StreamState s;
  Score(m, &s, 1, 0.0f, 0.f, 0.f);
  // L_pc = 2 * (100 mm)^2 = 20000; L_sc = 9. score = 0.5 * 9 + 0.25 * 20000.
  EXPECT_NEAR(Score(m, &s, 1, 0.1f, 3.f, 0.f), 4.5 + 5000.0, 1e-3);
}

TEST(TimeMonitor, InterleavedIdsKeepSeparateHistories) {
  TimeMonitor m(HistoryOf(3));
  StreamState alone, mixed;
  const float a[] = {0.0f, 0.6f, 0.3f, -0.1f};
  const float b[] = {0.f, 1.f, 0.5f, 0.5f};
  for (int t = 0; t < 4; ++t) {
    const double expect = Score(m, &alone, 5, a[t], b[t], 0.f);
    // Other ids, arriving in any order, between the frames of id 5.
    Score(m, &mixed, 900 - t, 3.0f * t, 7.f, 7.f);
    Score(m, &mixed, 2, -a[t], 2.f * t, 1.f);
    EXPECT_NEAR(Score(m, &mixed, 5, a[t], b[t], 0.f), expect, kTol) << "t=" << t;
  }
}

TEST(TimeMonitor, EvictsLeastRecentlySeenIdWhenFull) {
  TimeMonitor::Options o;
  o.max_ids = 2;
  o.max_idle_frames = 0;
  TimeMonitor m(o);
  StreamState s;
  Score(m, &s, 1, 0.0f, 0.f, 0.f);
  Score(m, &s, 2, 0.0f, 0.f, 0.f);
  Score(m, &s, 1, 0.0f, 0.f, 0.f);  // id 1 is now the most recent
  Score(m, &s, 3, 0.0f, 0.f, 0.f);  // full: evicts id 2
  EXPECT_EQ(m.TrackedIds(s), 2u);
  EXPECT_GT(Score(m, &s, 1, 1.0f, 1.f, 0.f), 0.0);   // still remembered
  EXPECT_EQ(Score(m, &s, 2, 1.0f, 1.f, 0.f), 0.0);   // evicted: a first sighting again
}

TEST(TimeMonitor, ForgetsIdleIdsAfterMaxIdleFrames) {
  TimeMonitor::Options o;
  o.max_idle_frames = 3;
  TimeMonitor m(o);
  StreamState s;
  Score(m, &s, 1, 0.0f, 0.f, 0.f);  // tick 1
  Score(m, &s, 2, 0.0f, 0.f, 0.f);  // tick 2
  Score(m, &s, 2, 0.0f, 0.f, 0.f);  // tick 3
  // tick 4: idle for 3 frames, not more -> remembered.
  EXPECT_GT(Score(m, &s, 1, 1.0f, 0.f, 0.f), 0.0);
  for (int k = 0; k < 4; ++k) Score(m, &s, 2, 0.0f, 0.f, 0.f);  // ticks 5..8
  // tick 9: idle for 5 frames -> forgotten, first sighting.
  EXPECT_EQ(Score(m, &s, 1, 3.0f, 4.f, 0.f), 0.0);
}

TEST(TimeMonitor, UnknownIdIsInvalidWithReason) {
  TimeMonitor m({});
  StreamState s;
  TimeInput in(-1, 0.f, 0.f, 0.f);
  MonitorOutput out = m.Evaluate(in.prepared, &s);
  EXPECT_FALSE(out.valid);
  EXPECT_TRUE(std::isnan(out.badness));
  EXPECT_NE(out.reason.find("person id"), std::string::npos) << out.reason;
  EXPECT_EQ(m.TrackedIds(s), 0u);
}

TEST(TimeMonitor, NoStreamStateIsInvalid) {
  TimeMonitor m({});
  TimeInput in(1, 0.f, 0.f, 0.f);
  MonitorOutput out = m.Evaluate(in.prepared, nullptr);
  EXPECT_FALSE(out.valid);
  EXPECT_NE(out.reason.find("stream state"), std::string::npos) << out.reason;
}

TEST(TimeMonitor, MissingBetasAreInvalidAndLeaveStateUntouched) {
  TimeMonitor m({});
  StreamState s;
  TimeInput in(1, 0.5f, 0.f, 0.f);
  in.frame.pred_betas.reset();
  MonitorOutput out = m.Evaluate(in.prepared, &s);
  EXPECT_FALSE(out.valid);
  EXPECT_NE(out.reason.find("pred_betas"), std::string::npos) << out.reason;
  EXPECT_EQ(m.TrackedIds(s), 0u);
  EXPECT_EQ(Score(m, &s, 1, 0.0f, 0.f, 0.f), 0.0);  // still a first sighting
}

TEST(TimeMonitor, MissingBetasScorePoseOnlyWhenNotRequired) {
  TimeMonitor::Options o;
  o.require_betas = false;
  TimeMonitor m(o);
  StreamState s;
  TimeInput first(1, 0.0f, 0.f, 0.f);
  first.frame.pred_betas.reset();
  ASSERT_TRUE(m.Evaluate(first.prepared, &s).valid);
  TimeInput second(1, 0.6f, 0.f, 0.f);
  second.frame.pred_betas.reset();
  MonitorOutput out = m.Evaluate(second.prepared, &s);
  ASSERT_TRUE(out.valid) << out.reason;
  EXPECT_NEAR(out.score, 0.06, 1e-7);
}

TEST(TimeMonitor, NonFiniteBetasAreInvalid) {
  TimeMonitor m({});
  StreamState s;
  TimeInput in(1, 0.f, std::nanf(""), 0.f);
  MonitorOutput out = m.Evaluate(in.prepared, &s);
  EXPECT_FALSE(out.valid);
  EXPECT_NE(out.reason.find("not finite"), std::string::npos) << out.reason;
}

TEST(TimeMonitor, ChangedBetaLengthIsInvalid) {
  TimeMonitor m({});
  StreamState s;
  Score(m, &s, 1, 0.f, 0.f, 0.f);
  TimeInput in(1, 0.f, 0.f, 0.f);
  in.frame.pred_betas = std::vector<float>{0.f, 0.f, 0.f};
  MonitorOutput out = m.Evaluate(in.prepared, &s);
  EXPECT_FALSE(out.valid);
  EXPECT_NE(out.reason.find("length changed"), std::string::npos) << out.reason;
}

TEST(TimeMonitor, MeshNotOkIsInvalid) {
  TimeMonitor m({});
  StreamState s;
  TimeInput in(1, 0.f, 0.f, 0.f);
  in.prepared.mesh_ok = false;
  in.prepared.reason = "pred_vertices has non-finite values";
  MonitorOutput out = m.Evaluate(in.prepared, &s);
  EXPECT_FALSE(out.valid);
  EXPECT_NE(out.reason.find("non-finite"), std::string::npos) << out.reason;
}

TEST(TimeMonitor, PoseDistanceIsTheWeightedSquaredDistance) {
  TimeMonitor m({});
  geometry::Points3f a = geometry::Points3f::Zero(17, 3), b = geometry::Points3f::Zero(17, 3);
  b(1, 0) = 1.f;   // L hip, 1 hop: weight 1/2
  b(16, 2) = 2.f;  // R wrist, 5 hops: weight 1/6
  EXPECT_NEAR(m.PoseDistance(a, b), 0.5 + 4.0 / 6.0, 1e-12);
}

TEST(TimeMonitor, DefaultWeightsShrinkAlongEveryChain) {
  const std::array<double, 17> w = DefaultTimeJointWeights();
  const int chains[][4] = {{0, 1, 2, 3}, {0, 4, 5, 6}, {0, 7, 8, 9}, {8, 11, 12, 13}, {8, 14, 15, 16}};
  for (const auto& c : chains) {
    for (int k = 0; k + 1 < 4; ++k) EXPECT_GT(w[c[k]], w[c[k + 1]]) << c[k] << "->" << c[k + 1];
  }
  EXPECT_GT(w[9], w[10]);  // neck -> head
  EXPECT_DOUBLE_EQ(w[0], 1.0);
  EXPECT_DOUBLE_EQ(w[13], 1.0 / 6.0);
}

TEST(TimeMonitorOptions, DefaultsAreValid) { EXPECT_TRUE(TimeMonitor::Options{}.Validate().ok()); }

TEST(TimeMonitorOptions, RejectsEachOutOfRangeField) {
  auto code = [](auto mutate) {
    TimeMonitor::Options o;
    mutate(o);
    return o.Validate().code();
  };
  using C = base::StatusCode;
  EXPECT_EQ(code([](auto& o) { o.history = 0; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.history = 1001; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.joint_weights[3] = -1.0; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.joint_weights[3] = NAN; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.joint_scale = 0.0; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.shape_weight = NAN; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.pose_weight = -1.0; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.max_ids = 0; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.max_idle_frames = -1; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.name = ""; }), C::kInvalidArgument);
  TimeMonitor::Options bad;
  bad.history = 0;
  EXPECT_EQ(TimeMonitor::Create(bad).status().code(), C::kInvalidArgument);
  EXPECT_THROW(TimeMonitor{bad}, std::invalid_argument);
}

TEST(ShapeAverage, RoundTripsThroughStrings) {
  for (ShapeAverage m : {ShapeAverage::kPaperHalf, ShapeAverage::kCumulativeMean}) {
    auto parsed = ShapeAverageFromString(ToString(m));
    ASSERT_TRUE(parsed.ok());
    EXPECT_EQ(*parsed, m);
  }
  EXPECT_EQ(ShapeAverageFromString("mean").status().code(), base::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace posewatch::monitors
