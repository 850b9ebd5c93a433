// ToMonitorFrame: an estimate becomes the monitors' Frame; an invalid estimate is judged by no monitor and
// rejected by a suite with reject rules.
#include "posewatch/monitors/estimate_frame.h"

#include <gtest/gtest.h>

#include <cmath>

#include "monitors/monitors_test_util.h"
#include "posewatch/monitors/suite.h"

namespace posewatch::monitors {
namespace {

using testing::SquareFrame;
using testing::SquareModel;

estimator::Estimate SquareEstimate() {
  const Frame f = SquareFrame();
  estimator::Estimate e;
  e.valid = true;
  e.vertices = f.pred_vertices;
  e.camera = f.pred_camera;
  e.rotmat = body::IdentityRotations();
  e.betas = {0.1f, -0.2f};
  return e;
}

MonitorSuite MakeSuite() {
  MonitorSuite::Options o;
  o.body_model = SquareModel();
  o.monitors = {"feature", "canny", "time"};
  o.reject.push_back({"canny", 10.0});
  auto s = MonitorSuite::Create(o);
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  return std::move(*s);
}

TEST(ToMonitorFrame, CopiesTheEstimateAndSharesTheImage) {
  const Frame square = SquareFrame();
  const estimator::EstimateRequest req{square.image, square.crop};
  const estimator::Estimate e = SquareEstimate();
  const Frame f = ToMonitorFrame(req, e, 7, 0.3, 12);
  EXPECT_EQ(f.image.data, square.image.data);  // shared, not copied
  EXPECT_EQ(f.crop.center_px, square.crop.center_px);
  EXPECT_EQ(f.crop.scale, square.crop.scale);
  EXPECT_TRUE(f.pred_vertices.isApprox(e.vertices));
  EXPECT_EQ(f.pred_camera.s, 1.0);
  ASSERT_TRUE(f.pred_betas.has_value());
  EXPECT_EQ(*f.pred_betas, e.betas);
  ASSERT_TRUE(f.pred_rotmat.has_value());
  EXPECT_EQ(f.person_id, 7);
  EXPECT_EQ(f.timestamp_s, 0.3);
  EXPECT_EQ(f.index, 12);
}

TEST(ToMonitorFrame, ValidEstimateIsJudgedLikeTheEquivalentFrame) {
  const MonitorSuite suite = MakeSuite();
  const Frame square = SquareFrame();
  StreamState s1, s2;
  const FrameVerdict direct = suite.Evaluate(square, &s1);
  const FrameVerdict via = suite.Evaluate(ToMonitorFrame({square.image, square.crop}, SquareEstimate(), 7), &s2);
  ASSERT_TRUE(via.frame_valid) << via.frame_reason;
  ASSERT_EQ(direct.outputs.size(), via.outputs.size());
  for (size_t k = 0; k < via.outputs.size(); ++k) {
    EXPECT_EQ(direct.outputs[k].valid, via.outputs[k].valid) << via.outputs[k].monitor;
    if (direct.outputs[k].valid) EXPECT_DOUBLE_EQ(direct.outputs[k].badness, via.outputs[k].badness);
  }
}

TEST(ToMonitorFrame, InvalidEstimateIsJudgedByNoMonitorAndRejected) {
  const MonitorSuite suite = MakeSuite();
  const Frame square = SquareFrame();
  estimator::Estimate bad = SquareEstimate();  // stale values that must not leak into the frame
  bad.valid = false;
  bad.reason = "image: unreadable";
  const Frame f = ToMonitorFrame({square.image, square.crop}, bad, 7);
  EXPECT_EQ(f.pred_vertices.rows(), 0);
  EXPECT_TRUE(std::isnan(f.pred_camera.s));
  EXPECT_FALSE(f.pred_betas.has_value());
  StreamState state;
  const FrameVerdict v = suite.Evaluate(f, &state);
  EXPECT_FALSE(v.frame_valid);
  EXPECT_NE(v.frame_reason.find("pred_vertices"), std::string::npos) << v.frame_reason;
  for (const MonitorOutput& o : v.outputs) {
    EXPECT_FALSE(o.valid) << o.monitor;
    EXPECT_TRUE(std::isnan(o.badness)) << o.monitor;
  }
  EXPECT_EQ(v.decision, Decision::kReject);
}

}  // namespace
}  // namespace posewatch::monitors
