// TemporalMonitor: the causal per-track moving average of another monitor's judgement.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <vector>

#include "posewatch/monitors/temporal_monitor.h"

namespace posewatch::monitors {
namespace {

// A stateless monitor whose badness (and predicted MPJPE) is the frame's timestamp; NaN timestamps are invalid.
class EchoMonitor : public Monitor {
 public:
  std::string name() const override { return "echo"; }
  MonitorOutput Evaluate(const PreparedFrame& frame, StreamState*) const noexcept override {
    MonitorOutput out;
    out.monitor = "echo";
    const double x = frame.frame->timestamp_s;
    out.valid = std::isfinite(x);
    if (!out.valid) out.reason = "no value";
    out.badness = out.score = out.predicted.mpjpe_mm = x;
    return out;
  }
};

struct Stream {
  std::vector<Frame> frames;
  std::vector<double> Run(const TemporalMonitor& m) const {
    StreamState state;
    std::vector<double> out;
    for (const Frame& f : frames) {
      PreparedFrame pf;
      pf.frame = &f;
      out.push_back(m.Evaluate(pf, &state).badness);
    }
    return out;
  }
};

Frame At(int64_t id, double x) {
  Frame f;
  f.person_id = id;
  f.timestamp_s = x;
  return f;
}

std::shared_ptr<const TemporalMonitor> Make(double alpha) {
  TemporalMonitor::Options o;
  o.alpha = alpha;
  auto m = TemporalMonitor::Create(std::make_shared<EchoMonitor>(), o);
  EXPECT_TRUE(m.ok());
  return *m;
}

TEST(TemporalMonitor, IsTheExponentialMovingAveragePerTrack) {
  auto m = Make(0.5);
  EXPECT_EQ(m->name(), "echo_ema");
  Stream s{{At(1, 10), At(2, 100), At(1, 20), At(1, 40), At(2, 0)}};
  const std::vector<double> v = s.Run(*m);
  EXPECT_DOUBLE_EQ(v[0], 10);
  EXPECT_DOUBLE_EQ(v[1], 100);
  EXPECT_DOUBLE_EQ(v[2], 15);    // 0.5 * 20 + 0.5 * 10
  EXPECT_DOUBLE_EQ(v[3], 27.5);  // 0.5 * 40 + 0.5 * 15
  EXPECT_DOUBLE_EQ(v[4], 50);    // track 2: 0.5 * 0 + 0.5 * 100
}

TEST(TemporalMonitor, ChangingFutureFramesDoesNotChangeAFramesValue) {
  auto m = Make(0.3);
  Stream a{{At(1, 5), At(1, 7), At(1, 9), At(1, 11), At(1, 13)}};
  Stream b = a;
  b.frames[3] = At(1, 1000);
  b.frames[4] = At(1, -50);
  b.frames.push_back(At(1, 3));
  const std::vector<double> va = a.Run(*m), vb = b.Run(*m);
  for (int t = 0; t < 3; ++t) EXPECT_DOUBLE_EQ(va[t], vb[t]) << "frame " << t;
  EXPECT_NE(va[3], vb[3]);
}

TEST(TemporalMonitor, InvalidFramesPassThroughAndDoNotEnterTheAverage) {
  auto m = Make(0.5);
  Stream s{{At(1, 10), At(1, NAN), At(1, 30)}};
  StreamState state;
  std::vector<MonitorOutput> outs;
  for (const Frame& f : s.frames) {
    PreparedFrame pf;
    pf.frame = &f;
    outs.push_back(m->Evaluate(pf, &state));
  }
  EXPECT_FALSE(outs[1].valid);
  EXPECT_EQ(outs[1].reason, "no value");
  EXPECT_DOUBLE_EQ(outs[2].badness, 20);  // 0.5 * 30 + 0.5 * 10: the invalid frame left no trace
  EXPECT_DOUBLE_EQ(outs[2].predicted.mpjpe_mm, 20);
  EXPECT_DOUBLE_EQ(outs[2].score, 30);    // the raw score of the frame
}

TEST(TemporalMonitor, UnknownIdGetsTheRawOutput) {
  auto m = Make(0.5);
  Stream s{{At(-1, 10), At(-1, 30)}};
  const std::vector<double> v = s.Run(*m);
  EXPECT_DOUBLE_EQ(v[1], 30);
}

TEST(TemporalMonitor, ForgetsTheLeastRecentlySeenTrack) {
  TemporalMonitor::Options o;
  o.alpha = 0.5;
  o.max_tracks = 2;
  auto m = TemporalMonitor::Create(std::make_shared<EchoMonitor>(), o);
  ASSERT_TRUE(m.ok());
  Stream s{{At(1, 10), At(2, 20), At(3, 30), At(1, 50)}};
  const std::vector<double> v = s.Run(**m);
  EXPECT_DOUBLE_EQ(v[3], 50);  // track 1 was forgotten when track 3 arrived
}

// A stateful monitor: its badness counts the frames it has seen in this StreamState.
class CountingMonitor : public Monitor {
 public:
  struct Count : MonitorState {
    int n = 0;
  };
  std::string name() const override { return "count"; }
  MonitorOutput Evaluate(const PreparedFrame&, StreamState* state) const noexcept override {
    MonitorOutput out;
    out.monitor = "count";
    out.valid = state != nullptr;
    if (state != nullptr) out.badness = ++state->Get<Count>("count", [] { return std::make_unique<Count>(); }).n;
    return out;
  }
};

TEST(TemporalMonitor, AStatefulMonitorRunningAlsoUnwrappedSeesEachFrameOnce) {
  auto inner = std::make_shared<CountingMonitor>();
  TemporalMonitor::Options o;
  o.alpha = 1.0;  // no averaging: the wrapper shows what the wrapped monitor said
  auto wrapped = TemporalMonitor::Create(inner, o);
  ASSERT_TRUE(wrapped.ok());
  StreamState state;
  const Frame f = At(1, 0);
  PreparedFrame pf;
  pf.frame = &f;
  for (int t = 1; t <= 3; ++t) {
    EXPECT_DOUBLE_EQ(inner->Evaluate(pf, &state).badness, t);
    EXPECT_DOUBLE_EQ((*wrapped)->Evaluate(pf, &state).badness, t);
  }
}

TEST(TemporalMonitor, OptionsValidate) {
  TemporalMonitor::Options o;
  EXPECT_TRUE(o.Validate().ok());
  o.alpha = 0.0;
  EXPECT_FALSE(o.Validate().ok());
  o.alpha = 1.5;
  EXPECT_FALSE(o.Validate().ok());
  o = {};
  o.max_tracks = 0;
  EXPECT_FALSE(o.Validate().ok());
  EXPECT_FALSE(TemporalMonitor::Create(nullptr, {}).ok());
}

}  // namespace
}  // namespace posewatch::monitors
