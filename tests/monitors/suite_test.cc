// MonitorSuite: configuration checks, decisions, pluggable monitors, and the robustness contract — every
// bad-frame kind comes back as a verdict with reasons, never an exception.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>

#include "monitors/monitors_test_util.h"
#include "posewatch/base/threads.h"
#include "posewatch/monitors/suite.h"

namespace posewatch::monitors {
namespace {

using testing::SquareFrame;
using testing::SquareModel;

/// Masks that match the square frame's silhouette exactly.
class SquareMasks : public SegmentationSource {
 public:
  std::string name() const override { return "square"; }
  base::StatusOr<PersonMasks> Segment(const PreparedFrame&) const override {
    cv::Mat m = cv::Mat::zeros(224, 224, CV_8UC1);
    m(cv::Rect(56, 56, 112, 112)).setTo(255);
    return PersonMasks{MaskSpace::kOriginal, {m}};
  }
};

/// An extra monitor (as ATOM will be) that predicts losses from the silhouette area.
class AreaMonitor : public Monitor {
 public:
  std::string name() const override { return "atom"; }
  MonitorOutput Evaluate(const PreparedFrame& f, StreamState*) const noexcept override {
    MonitorOutput o;
    o.valid = f.silhouette_ok;
    o.reason = o.valid ? "" : "no silhouette";
    o.score = o.badness = o.valid ? 1.0 / static_cast<double>(f.silhouette_area) : kNaN;
    o.predicted.mpjpe_mm = 42.0;
    return o;
  }
};

/// An extra monitor that cannot judge and forgets to set badness to NaN.
class InvalidMonitor : public Monitor {
 public:
  std::string name() const override { return "broken"; }
  MonitorOutput Evaluate(const PreparedFrame&, StreamState*) const noexcept override {
    MonitorOutput o;
    o.monitor = "broken";
    o.reason = "returned invalid on purpose";
    o.badness = 0.5;
    return o;
  }
};

MonitorSuite::Options AllBuiltins() {
  MonitorSuite::Options o;
  o.body_model = SquareModel();
  o.monitors = {"feature", "canny", "time", "seg"};
  o.segmentation = std::make_shared<SquareMasks>();
  return o;
}

MonitorSuite MakeSuite(MonitorSuite::Options o) {
  auto s = MonitorSuite::Create(std::move(o));
  if (!s.ok()) throw std::logic_error(s.status().ToString());
  return std::move(s).value();
}

TEST(MonitorSuite, ValidFrameIsJudgedByEveryMonitor) {
  MonitorSuite::Options o = AllBuiltins();
  o.extra_monitors.push_back(std::make_shared<AreaMonitor>());
  MonitorSuite suite = MakeSuite(o);
  EXPECT_EQ(suite.monitor_names(), (std::vector<std::string>{"feature", "canny", "time", "seg", "atom"}));
  StreamState stream;
  Frame f = SquareFrame();
  FrameVerdict v = suite.Evaluate(f, &stream);
  EXPECT_TRUE(v.frame_valid) << v.frame_reason;
  ASSERT_EQ(v.outputs.size(), 5u);
  for (const MonitorOutput& out : v.outputs) {
    EXPECT_TRUE(out.valid) << out.monitor << ": " << out.reason;
    EXPECT_TRUE(std::isfinite(out.badness)) << out.monitor;
    EXPECT_GE(out.time_ms, 0.0);
  }
  EXPECT_GT(v.Find("canny")->score, 0.99);                 // the square is drawn exactly under the silhouette
  EXPECT_DOUBLE_EQ(v.Find("seg")->score, 1.0);
  EXPECT_EQ(v.Find("time")->score, 0.0);                   // first sighting
  EXPECT_DOUBLE_EQ(v.Find("atom")->predicted.mpjpe_mm, 42.0);
  EXPECT_EQ(v.Find("nope"), nullptr);
  EXPECT_EQ(v.decision, Decision::kNoThreshold);
  EXPECT_GE(v.total_ms, v.prepare_ms);
}

TEST(MonitorSuite, EveryBadFrameKindGivesAReasonedVerdict) {
  struct Case {
    const char* name;
    void (*mutate)(Frame&);
    // Which of feature, canny, time, seg must be invalid.
    bool invalid[4];
  };
  const Case cases[] = {
      {"empty silhouette (s below the far plane)", [](Frame& f) { f.pred_camera.s = 0.3; }, {1, 1, 0, 1}},
      {"off-image silhouette", [](Frame& f) { f.pred_camera.tx = 5.0; }, {1, 1, 0, 1}},
      {"NaN camera", [](Frame& f) { f.pred_camera.s = NAN; }, {1, 1, 0, 1}},
      {"negative camera", [](Frame& f) { f.pred_camera.s = -0.8; }, {1, 1, 0, 1}},
      {"NaN vertices", [](Frame& f) { f.pred_vertices(0, 0) = NAN; }, {1, 1, 1, 1}},
      {"vertex count of another model", [](Frame& f) { f.pred_vertices = geometry::Points3f::Zero(6890, 3); },
       {1, 1, 1, 1}},
      {"crop window off the image", [](Frame& f) { f.crop.center_px = Eigen::Vector2d(-900, 50); }, {1, 1, 0, 1}},
      {"NaN crop window", [](Frame& f) { f.crop.scale = NAN; }, {1, 1, 0, 1}},
      {"no image", [](Frame& f) { f.image = cv::Mat(); }, {1, 1, 0, 0}},
      {"image of unexpected size", [](Frame& f) { f.image = cv::Mat::zeros(100, 150, CV_8UC3); }, {1, 1, 0, 1}},
      {"16-bit image", [](Frame& f) { f.image = cv::Mat::zeros(224, 224, CV_16UC3); }, {1, 1, 0, 0}},
      {"unknown person id", [](Frame& f) { f.person_id = -1; }, {0, 0, 1, 0}},
      {"no betas", [](Frame& f) { f.pred_betas.reset(); }, {0, 0, 1, 0}},
  };
  MonitorSuite::Options o = AllBuiltins();
  o.prepare.expected_image_size = cv::Size(224, 224);
  MonitorSuite suite = MakeSuite(o);
  const char* names[] = {"feature", "canny", "time", "seg"};
  for (const Case& c : cases) {
    StreamState stream;
    Frame f = SquareFrame();
    c.mutate(f);
    FrameVerdict v;
    EXPECT_NO_THROW(v = suite.Evaluate(f, &stream)) << c.name;
    ASSERT_EQ(v.outputs.size(), 4u) << c.name;
    for (int k = 0; k < 4; ++k) {
      const MonitorOutput& out = v.outputs[static_cast<size_t>(k)];
      EXPECT_EQ(out.monitor, names[k]);
      if (c.invalid[k]) {
        EXPECT_FALSE(out.valid) << c.name << " / " << names[k];
        EXPECT_FALSE(out.reason.empty()) << c.name << " / " << names[k];
        EXPECT_TRUE(std::isnan(out.badness)) << c.name << " / " << names[k];
      } else {
        EXPECT_TRUE(out.valid) << c.name << " / " << names[k] << ": " << out.reason;
      }
    }
    const bool frame_checks_fail = std::string(c.name) != "unknown person id" && std::string(c.name) != "no betas";
    EXPECT_EQ(v.frame_valid, !frame_checks_fail) << c.name;
    EXPECT_EQ(v.frame_reason.empty(), !frame_checks_fail) << c.name << ": " << v.frame_reason;
  }
}

TEST(MonitorSuite, ReasonsNameTheFailedInput) {
  MonitorSuite suite = MakeSuite(AllBuiltins());
  StreamState stream;
  Frame f = SquareFrame();
  f.pred_camera.s = -0.8;
  FrameVerdict v = suite.Evaluate(f, &stream);
  EXPECT_NE(v.Find("canny")->reason.find("s=-0.8"), std::string::npos) << v.Find("canny")->reason;
  EXPECT_NE(v.frame_reason.find("s=-0.8 <= 0"), std::string::npos) << v.frame_reason;
}

TEST(MonitorSuite, InvalidExtraMonitorOutputGetsNaNBadness) {
  MonitorSuite::Options o;
  o.body_model = SquareModel();
  o.monitors = {};
  o.extra_monitors = {std::make_shared<InvalidMonitor>()};
  MonitorSuite suite = MakeSuite(o);
  Frame f = SquareFrame();
  FrameVerdict v = suite.Evaluate(f, nullptr);
  ASSERT_EQ(v.outputs.size(), 1u);
  EXPECT_FALSE(v.outputs[0].valid);
  EXPECT_TRUE(std::isnan(v.outputs[0].badness));
}

TEST(MonitorSuite, RejectsAboveThresholdAndExplainsWhy) {
  MonitorSuite::Options o;
  o.body_model = SquareModel();
  o.monitors = {"canny"};
  o.reject.push_back({"canny", 0.5, true});
  MonitorSuite suite = MakeSuite(o);
  Frame good = SquareFrame();
  EXPECT_EQ(suite.Evaluate(good, nullptr).decision, Decision::kAccept);
  Frame bad = SquareFrame();
  bad.image.setTo(cv::Scalar(40, 40, 40));
  cv::rectangle(bad.image, cv::Rect(10, 10, 60, 60), cv::Scalar(200, 200, 200), cv::FILLED);
  FrameVerdict v = suite.Evaluate(bad, nullptr);
  EXPECT_EQ(v.decision, Decision::kReject);
  EXPECT_NE(v.decision_reason.find("canny badness"), std::string::npos) << v.decision_reason;
}

TEST(MonitorSuite, InvalidOutputRejectsOnlyWhenTheRuleSaysSo) {
  MonitorSuite::Options o;
  o.body_model = SquareModel();
  o.monitors = {"time"};
  o.reject.push_back({"time", 1.0, true});
  Frame f = SquareFrame();
  f.person_id = -1;
  StreamState s1, s2;
  FrameVerdict v = MakeSuite(o).Evaluate(f, &s1);
  EXPECT_EQ(v.decision, Decision::kReject);
  EXPECT_NE(v.decision_reason.find("time invalid"), std::string::npos) << v.decision_reason;
  o.reject[0].reject_if_invalid = false;
  EXPECT_EQ(MakeSuite(o).Evaluate(f, &s2).decision, Decision::kAccept);
}

TEST(MonitorSuite, StatefulMonitorWithoutStateIsInvalid) {
  MonitorSuite suite = MakeSuite(AllBuiltins());
  Frame f = SquareFrame();
  FrameVerdict v = suite.Evaluate(f, nullptr);
  EXPECT_FALSE(v.Find("time")->valid);
  EXPECT_TRUE(v.Find("canny")->valid);
}

TEST(MonitorSuite, TimeSeesTheStreamsHistory) {
  MonitorSuite suite = MakeSuite(AllBuiltins());
  StreamState stream;
  Frame f = SquareFrame();
  EXPECT_EQ(suite.Evaluate(f, &stream).Find("time")->score, 0.0);
  f.pred_betas = std::vector<float>{1.1f, -0.2f};  // shape changed by 1 -> L_sc = 1
  EXPECT_NEAR(suite.Evaluate(f, &stream).Find("time")->score, 1.0, 1e-6);
}

TEST(MonitorSuite, ConcurrentStreamsGiveTheSameResultsAsSequential) {
  MonitorSuite suite = MakeSuite(AllBuiltins());
  constexpr int kStreams = 4, kFrames = 6;
  auto frame_of = [](int stream, int t) {
    Frame f = SquareFrame();
    f.pred_camera.tx = 0.02 * t - 0.01 * stream;
    f.pred_betas = std::vector<float>{0.1f * t, 0.05f * stream};
    return f;
  };
  std::vector<double> sequential, parallel(kStreams * kFrames * 4, -1.0);
  for (int s = 0; s < kStreams; ++s) {
    StreamState state;
    for (int t = 0; t < kFrames; ++t) {
      Frame f = frame_of(s, t);
      for (const MonitorOutput& o : suite.Evaluate(f, &state).outputs) sequential.push_back(o.badness);
    }
  }
  base::ParallelFor(
      kStreams,
      [&](int64_t s) {
        StreamState state;
        for (int t = 0; t < kFrames; ++t) {
          Frame f = frame_of(static_cast<int>(s), t);
          const FrameVerdict v = suite.Evaluate(f, &state);
          for (int k = 0; k < 4; ++k) parallel[static_cast<size_t>((s * kFrames + t) * 4 + k)] = v.outputs[k].badness;
        }
      },
      kStreams);
  EXPECT_EQ(parallel, sequential);
}

TEST(MonitorSuiteOptions, RejectsBadConfigurations) {
  using C = base::StatusCode;
  auto code = [](auto mutate) {
    MonitorSuite::Options o = AllBuiltins();
    mutate(o);
    return MonitorSuite::Create(o).status().code();
  };
  EXPECT_TRUE(MonitorSuite::Create(AllBuiltins()).ok());
  EXPECT_EQ(code([](auto& o) { o.body_model.reset(); }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.monitors.push_back("atom"); }), C::kInvalidArgument);  // not built-in
  EXPECT_EQ(code([](auto& o) { o.monitors.push_back("canny"); }), C::kInvalidArgument);  // duplicate
  EXPECT_EQ(code([](auto& o) { o.segmentation.reset(); }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.extra_monitors.push_back(nullptr); }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.extra_monitors.push_back(std::make_shared<AreaMonitor>()); o.canny.name = "atom"; }),
            C::kInvalidArgument);  // name clash
  EXPECT_EQ(code([](auto& o) { o.reject.push_back({"atom", 0.5, true}); }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.reject.push_back({"canny", NAN, true}); }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.time.history = 0; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.feature.ratio = 3; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.canny.dilation_px = 2; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.prepare.crop_size = 1; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.prepare.regressor = "missing"; }), C::kInvalidArgument);
  // Options of monitors that are not listed are not checked.
  MonitorSuite::Options o = AllBuiltins();
  o.monitors = {"canny"};
  o.segmentation.reset();
  o.time.history = 0;
  EXPECT_TRUE(MonitorSuite::Create(o).ok());
}

TEST(IsBuiltinMonitor, KnowsExactlyTheBuiltinNames) {
  for (std::string_view n : kBuiltinMonitorNames) EXPECT_TRUE(IsBuiltinMonitor(n)) << n;
  EXPECT_FALSE(IsBuiltinMonitor("atom"));
  EXPECT_FALSE(IsBuiltinMonitor("Canny"));
  EXPECT_FALSE(IsBuiltinMonitor(""));
}

TEST(RenamedMonitor, DelegatesAndRenamesTheOutput) {
  MonitorSuite::Options o;
  o.body_model = SquareModel();
  o.monitors = {};
  o.extra_monitors = {std::make_shared<RenamedMonitor>(std::make_shared<AreaMonitor>(), "atom_noaug")};
  MonitorSuite suite = MakeSuite(std::move(o));
  ASSERT_EQ(suite.monitor_names(), std::vector<std::string>{"atom_noaug"});
  StreamState stream;
  const FrameVerdict v = suite.Evaluate(SquareFrame(), &stream);
  ASSERT_EQ(v.outputs.size(), 1u);
  EXPECT_EQ(v.outputs[0].monitor, "atom_noaug");
  EXPECT_TRUE(v.outputs[0].valid);
  EXPECT_EQ(v.outputs[0].predicted.mpjpe_mm, 42.0) << "the inner monitor's outputs pass through";
}

TEST(Decision, HasStableNames) {
  EXPECT_EQ(ToString(Decision::kAccept), "accept");
  EXPECT_EQ(ToString(Decision::kReject), "reject");
  EXPECT_EQ(ToString(Decision::kNoThreshold), "no_threshold");
}


// --- EvaluateBatch: the persons of one image at once ------------------------------------------------

/// A monitor that batches, as ATOM does: EvaluateBatch judges all frames in one call (and counts the calls);
/// Evaluate gives the same outputs one at a time.
class BatchAreaMonitor : public Monitor {
 public:
  std::string name() const override { return "atom"; }
  bool batches() const override { return true; }
  MonitorOutput Evaluate(const PreparedFrame& f, StreamState*) const noexcept override {
    ++single_calls;
    return Judge(f);
  }
  std::vector<MonitorOutput> EvaluateBatch(const std::vector<const PreparedFrame*>& frames,
                                           const std::vector<StreamState*>&) const noexcept override {
    ++batch_calls;
    std::vector<MonitorOutput> outs;
    for (const PreparedFrame* f : frames) outs.push_back(Judge(*f));
    return outs;
  }
  mutable std::atomic<int> single_calls{0}, batch_calls{0};

 private:
  static MonitorOutput Judge(const PreparedFrame& f) {
    MonitorOutput o;
    o.valid = f.silhouette_ok && f.frame->pred_camera.tx < 0.5;
    o.reason = o.valid ? "" : "no silhouette or tx >= 0.5";
    o.badness = o.score = o.valid ? 1000.0 / static_cast<double>(f.silhouette_area) + f.frame->pred_camera.tx : kNaN;
    o.predicted.mask_iou = o.valid ? 0.5 + f.frame->pred_camera.ty : kNaN;
    return o;
  }
};

/// A batching monitor that breaks its contract by returning one output too few.
class ShortBatchMonitor : public BatchAreaMonitor {
 public:
  std::string name() const override { return "short"; }
  std::vector<MonitorOutput> EvaluateBatch(const std::vector<const PreparedFrame*>& frames,
                                           const std::vector<StreamState*>& states) const noexcept override {
    std::vector<MonitorOutput> outs = BatchAreaMonitor::EvaluateBatch(frames, states);
    if (!outs.empty()) outs.pop_back();
    return outs;
  }
};

/// Person p at time t of a street scene: each moves and changes shape a little; p = 2 loses its camera at t = 2
/// and p = 3 has no image at t = 1, so invalid frames are in the batch.
Frame PersonAt(int p, int t) {
  Frame f = SquareFrame();
  f.person_id = 10 + p;
  f.pred_camera.tx = 0.03 * t - 0.05 * p + (p == 1 && t == 3 ? 0.6 : 0.0);  // p 1, t 3: the batch monitor says invalid
  f.pred_camera.ty = 0.01 * p;
  f.pred_camera.s = 1.0 + 0.05 * p;
  f.pred_betas = std::vector<float>{0.1f * t, -0.05f * p};
  if (p == 2 && t == 2) f.pred_camera.s = NAN;
  if (p == 3 && t == 1) f.image = cv::Mat();
  // Texture so that FeatureM has keypoints and the scores differ per person.
  if (!f.image.empty()) {
    cv::Mat noise(f.image.size(), CV_8UC3);
    cv::theRNG().state = 100 + 7 * p + t;
    cv::randu(noise, cv::Scalar::all(0), cv::Scalar::all(60));
    cv::Mat base = SquareFrame().image;
    cv::add(base, noise, f.image);
  }
  return f;
}

void ExpectSameOutput(const MonitorOutput& a, const MonitorOutput& b, const std::string& where) {
  EXPECT_EQ(a.monitor, b.monitor) << where;
  EXPECT_EQ(a.valid, b.valid) << where;
  EXPECT_EQ(a.reason, b.reason) << where;
  auto same = [](double x, double y) { return (std::isnan(x) && std::isnan(y)) || x == y; };
  EXPECT_TRUE(same(a.badness, b.badness)) << where << ": " << a.badness << " vs " << b.badness;
  EXPECT_TRUE(same(a.score, b.score)) << where;
  EXPECT_TRUE(same(a.predicted.mask_iou, b.predicted.mask_iou)) << where;
}

void ExpectSameVerdict(const FrameVerdict& a, const FrameVerdict& b, const std::string& where) {
  EXPECT_EQ(a.frame_valid, b.frame_valid) << where;
  EXPECT_EQ(a.frame_reason, b.frame_reason) << where;
  EXPECT_EQ(a.decision, b.decision) << where;
  EXPECT_EQ(a.decision_reason, b.decision_reason) << where;
  ASSERT_EQ(a.outputs.size(), b.outputs.size()) << where;
  for (size_t m = 0; m < a.outputs.size(); ++m) ExpectSameOutput(a.outputs[m], b.outputs[m], where + " " + a.outputs[m].monitor);
}

MonitorSuite::Options BatchSuiteOptions(std::shared_ptr<const Monitor> batching) {
  MonitorSuite::Options o = AllBuiltins();
  o.extra_monitors = {std::make_shared<AreaMonitor>(), std::move(batching)};
  o.extra_monitors[0] = std::make_shared<RenamedMonitor>(o.extra_monitors[0], "area");
  o.reject = {{"canny", 0.3, true}, {"atom", 0.1, true}, {"time", 0.5, false}};
  return o;
}

TEST(MonitorSuite, EvaluateBatchGivesTheSameVerdictsAsEvaluatePerPerson) {
  auto batching = std::make_shared<BatchAreaMonitor>();
  MonitorSuite suite = MakeSuite(BatchSuiteOptions(batching));
  constexpr int kPersons = 4, kFrames = 5;
  std::vector<StreamState> one_by_one(kPersons), batched(kPersons);
  std::vector<PreparedFrame> prepared;
  int valid_atom = 0, rejected = 0;
  for (int t = 0; t < kFrames; ++t) {
    std::vector<Frame> frames;
    std::vector<StreamState*> states;
    for (int p = 0; p < kPersons; ++p) {
      frames.push_back(PersonAt(p, t));
      states.push_back(&batched[static_cast<size_t>(p)]);
    }
    const std::vector<FrameVerdict> vs = suite.EvaluateBatch(frames, states, &prepared, 3);
    ASSERT_EQ(vs.size(), static_cast<size_t>(kPersons));
    ASSERT_EQ(prepared.size(), static_cast<size_t>(kPersons));
    for (int p = 0; p < kPersons; ++p) {
      const FrameVerdict want = suite.Evaluate(frames[static_cast<size_t>(p)], &one_by_one[static_cast<size_t>(p)]);
      ExpectSameVerdict(vs[static_cast<size_t>(p)], want, "person " + std::to_string(p) + " frame " + std::to_string(t));
      EXPECT_EQ(prepared[static_cast<size_t>(p)].frame, &frames[static_cast<size_t>(p)]);
      valid_atom += vs[static_cast<size_t>(p)].Find("atom")->valid;
      rejected += vs[static_cast<size_t>(p)].decision == Decision::kReject;
    }
  }
  // The comparison covered valid and invalid outputs of the batching monitor, and both decisions.
  EXPECT_GT(valid_atom, 0);
  EXPECT_LT(valid_atom, kPersons * kFrames);
  EXPECT_GT(rejected, 0);
  EXPECT_LT(rejected, kPersons * kFrames);
}

TEST(MonitorSuite, EvaluateBatchRunsABatchingMonitorOncePerCall) {
  auto batching = std::make_shared<BatchAreaMonitor>();
  MonitorSuite::Options o = BatchSuiteOptions(std::make_shared<RenamedMonitor>(batching, "atom"));
  MonitorSuite suite = MakeSuite(o);
  std::vector<Frame> frames = {PersonAt(0, 0), PersonAt(1, 0), PersonAt(2, 0)};
  std::vector<StreamState> streams(3);
  const std::vector<FrameVerdict> vs = suite.EvaluateBatch(frames, {&streams[0], &streams[1], &streams[2]});
  EXPECT_EQ(batching->batch_calls.load(), 1) << "through RenamedMonitor too";
  EXPECT_EQ(batching->single_calls.load(), 0);
  for (const FrameVerdict& v : vs) {
    EXPECT_EQ(v.Find("atom")->monitor, "atom");
    EXPECT_TRUE(v.Find("time")->valid) << "each person has its own stream state";
    EXPECT_GE(v.total_ms, v.prepare_ms);
  }
  EXPECT_TRUE(suite.EvaluateBatch({}, {}).empty());
  EXPECT_EQ(batching->batch_calls.load(), 1) << "no persons, no call";
}

TEST(MonitorSuite, EvaluateBatchWithMismatchedStatesGivesReasonedVerdicts) {
  MonitorSuite suite = MakeSuite(AllBuiltins());
  StreamState a;
  const std::vector<FrameVerdict> vs = suite.EvaluateBatch({PersonAt(0, 0), PersonAt(1, 0)}, {&a});
  ASSERT_EQ(vs.size(), 2u);
  for (const FrameVerdict& v : vs) {
    EXPECT_FALSE(v.frame_valid);
    EXPECT_NE(v.frame_reason.find("2 frames but 1 stream states"), std::string::npos) << v.frame_reason;
  }
}

TEST(MonitorSuite, EvaluateBatchWithAStateSharedByTwoPersonsMatchesEvaluateInOrder) {
  MonitorSuite suite = MakeSuite(AllBuiltins());
  StreamState shared, reference;
  for (int t = 0; t < 3; ++t) {
    std::vector<Frame> frames = {PersonAt(0, t), PersonAt(1, t), PersonAt(0, t + 10)};
    const std::vector<FrameVerdict> vs = suite.EvaluateBatch(frames, {&shared, &shared, &shared});
    for (size_t i = 0; i < frames.size(); ++i) {
      ExpectSameVerdict(vs[i], suite.Evaluate(frames[i], &reference), "person " + std::to_string(i));
    }
  }
  // Null states are not shared: TimeM is invalid for each, the others judge.
  const std::vector<FrameVerdict> vs = suite.EvaluateBatch({PersonAt(0, 0), PersonAt(1, 0)}, {nullptr, nullptr});
  for (const FrameVerdict& v : vs) {
    EXPECT_FALSE(v.Find("time")->valid);
    EXPECT_TRUE(v.Find("canny")->valid);
  }
}

TEST(MonitorSuite, EvaluateBatchTurnsAShortBatchIntoInvalidOutputs) {
  MonitorSuite::Options o = AllBuiltins();
  o.extra_monitors = {std::make_shared<ShortBatchMonitor>()};
  MonitorSuite suite = MakeSuite(o);
  std::vector<StreamState> streams(2);
  const std::vector<FrameVerdict> vs = suite.EvaluateBatch({PersonAt(0, 0), PersonAt(1, 0)}, {&streams[0], &streams[1]});
  EXPECT_TRUE(vs[0].Find("short")->valid);
  EXPECT_FALSE(vs[1].Find("short")->valid);
  EXPECT_TRUE(std::isnan(vs[1].Find("short")->badness));
  EXPECT_NE(vs[1].Find("short")->reason.find("1 outputs for 2 frames"), std::string::npos) << vs[1].Find("short")->reason;
}

TEST(Monitor, DefaultEvaluateBatchIsEvaluateOnEachFrame) {
  AreaMonitor area;
  EXPECT_FALSE(area.batches());
  FramePreparer prep(*SquareModel(), {});
  Frame a = PersonAt(0, 0), b = PersonAt(2, 2);  // b: NaN camera, no silhouette
  const PreparedFrame pa = prep.Prepare(a), pb = prep.Prepare(b);
  const std::vector<MonitorOutput> outs = area.EvaluateBatch({&pa, &pb}, {nullptr, nullptr});
  ASSERT_EQ(outs.size(), 2u);
  ExpectSameOutput(outs[0], area.Evaluate(pa, nullptr), "a");
  ExpectSameOutput(outs[1], area.Evaluate(pb, nullptr), "b");
  const std::vector<MonitorOutput> bad = area.EvaluateBatch({&pa, &pb}, {nullptr});
  ASSERT_EQ(bad.size(), 2u);
  EXPECT_FALSE(bad[0].valid);
  EXPECT_NE(bad[0].reason.find("2 frames but 1 states"), std::string::npos) << bad[0].reason;
}

TEST(MonitorSuite, SharesOnePairOfEdgeImagesBetweenFeatureAndCanny) {
  MonitorSuite suite = MakeSuite(AllBuiltins());
  EXPECT_TRUE(suite.preparer().options().edges.has_value());
  EXPECT_EQ(suite.preparer().options().edge_border_px, suite.options().feature.border_pad_px);
  StreamState stream;
  PreparedFrame pf;
  const Frame f = PersonAt(0, 0);
  suite.Evaluate(f, &stream, &pf);
  EXPECT_TRUE(pf.edges.Has(suite.options().feature.canny));
  MonitorSuite::Options o = AllBuiltins();
  o.monitors = {"time"};
  o.segmentation.reset();
  EXPECT_FALSE(MakeSuite(o).preparer().options().edges.has_value()) << "no edge monitor, no edges";
}

}  // namespace
}  // namespace posewatch::monitors
