// MotionM: the predicted facing against the direction the track moves, known answers built from boxes.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "posewatch/body/rotation.h"
#include "posewatch/monitors/motion_monitor.h"
#include "posewatch/monitors/suite.h"

namespace posewatch::monitors {
namespace {

// A track whose box centre moves by dx px and whose side grows by the factor g per frame; the mesh's global
// orientation is R for every frame. Returns the outputs frame by frame.
std::vector<MonitorOutput> Track(const MotionMonitor& m, const Eigen::Matrix3f& R, double dx, double g, int frames,
                               int64_t id = 3) {
  StreamState state;
  std::vector<MonitorOutput> outs;
  double cx = 320.0, side = 200.0;
  for (int t = 0; t < frames; ++t) {
    Frame f;
    f.person_id = id;
    f.crop.center_px = Eigen::Vector2d(cx, 240.0);
    f.crop.scale = side / 200.0;
    body::RotationSet r{};
    for (auto& q : r) q.setIdentity();
    r[0] = R;
    f.pred_rotmat = r;
    PreparedFrame pf;
    pf.frame = &f;
    outs.push_back(m.Evaluate(pf, &state));
    cx += dx;
    side *= g;
  }
  return outs;
}

MotionMonitor Make() {
  MotionMonitor::Options o;
  o.focal_px = 1000.0;
  auto m = MotionMonitor::Create(o);
  EXPECT_TRUE(m.ok());
  return std::move(m).value();
}

const Eigen::Matrix3f kFacingRight = body::Ry(body::kPi / 2).cast<float>();   // body +z -> camera +x
const Eigen::Matrix3f kFacingLeft = body::Ry(-body::kPi / 2).cast<float>();
const Eigen::Matrix3f kFacingCamera = body::Rx(body::kPi).cast<float>();      // body +z -> camera -z
const Eigen::Matrix3f kFacingAway = Eigen::Matrix3f::Identity();

TEST(MotionMonitor, WalkingTheWayTheMeshFacesIsGoodAndTheOtherWayIsBad) {
  const MotionMonitor m = Make();
  const auto right = Track(m, kFacingRight, 10.0, 1.0, 8);
  const auto turned = Track(m, kFacingLeft, 10.0, 1.0, 8);
  EXPECT_NEAR(right.back().badness, 0.0, 1e-6);
  EXPECT_NEAR(right.back().score, 1.0, 1e-6);
  EXPECT_NEAR(turned.back().badness, 1.0, 1e-6);
}

TEST(MotionMonitor, AGrowingBoxApproachesSoTheMeshMustFaceTheCamera) {
  const MotionMonitor m = Make();
  // 2 % growth per frame at f = 1000 px, h = 200 px: v_z = -0.0198 * 5 = -0.1 heights per frame.
  EXPECT_NEAR(Track(m, kFacingCamera, 0.0, 1.02, 8).back().badness, 0.0, 1e-6);
  EXPECT_NEAR(Track(m, kFacingAway, 0.0, 1.02, 8).back().badness, 1.0, 1e-6);
  // Walking away: the box shrinks, the back faces the camera.
  EXPECT_NEAR(Track(m, kFacingAway, 0.0, 1.0 / 1.02, 8).back().badness, 0.0, 1e-6);
}

TEST(MotionMonitor, StandingStillOrAShortTrackIsNeutral) {
  const MotionMonitor m = Make();
  const auto still = Track(m, kFacingLeft, 0.0, 1.0, 8);
  EXPECT_TRUE(still.back().valid);
  EXPECT_DOUBLE_EQ(still.back().badness, 0.5);
  EXPECT_TRUE(std::isnan(still.back().score));
  const auto moving = Track(m, kFacingLeft, 10.0, 1.0, 8);
  for (int t = 0; t < m.options().min_frames - 1; ++t) EXPECT_DOUBLE_EQ(moving[static_cast<size_t>(t)].badness, 0.5);
  EXPECT_GT(moving[static_cast<size_t>(m.options().min_frames - 1)].badness, 0.9);
}

TEST(MotionMonitor, AFramesValueDoesNotDependOnLaterFrames) {
  const MotionMonitor m = Make();
  const auto a = Track(m, kFacingRight, 10.0, 1.0, 6);
  const auto b = Track(m, kFacingRight, 10.0, 1.0, 9);
  for (size_t t = 0; t < a.size(); ++t) EXPECT_DOUBLE_EQ(a[t].badness, b[t].badness) << t;
}

TEST(MotionMonitor, WithoutATrackOrRotationsItCannotJudge) {
  const MotionMonitor m = Make();
  EXPECT_FALSE(Track(m, kFacingRight, 10.0, 1.0, 2, /*id=*/-1).back().valid);
  Frame f;
  f.person_id = 1;
  f.crop.center_px = Eigen::Vector2d(10, 10);
  f.crop.scale = 1.0;
  PreparedFrame pf;
  pf.frame = &f;
  StreamState s;
  const MonitorOutput out = m.Evaluate(pf, &s);
  EXPECT_FALSE(out.valid);
  EXPECT_NE(out.reason.find("pred_rotmat"), std::string::npos) << out.reason;
  EXPECT_FALSE(m.Evaluate(pf, nullptr).valid);
}

TEST(MotionMonitor, TwoRenamedCopiesInOneStreamEachSeeEveryFrameOnce) {
  // Two monitors of one kind under new names (what `score --atom a=F --atom b=G` builds) share a stream's state;
  // their factory gave both the same slot name, so each must keep its memory under its new name.
  auto inner = std::make_shared<MotionMonitor>(Make());
  const RenamedMonitor a(inner, "a"), b(inner, "b");
  const MotionMonitor alone = Make();
  StreamState shared, own;
  double cx = 320.0;
  for (int t = 0; t < 8; ++t) {
    Frame f;
    f.person_id = 3;
    f.crop.center_px = Eigen::Vector2d(cx, 240.0);
    f.crop.scale = 1.0;
    body::RotationSet r{};
    for (auto& q : r) q.setIdentity();
    r[0] = kFacingLeft;
    f.pred_rotmat = r;
    PreparedFrame pf;
    pf.frame = &f;
    const MonitorOutput ref = alone.Evaluate(pf, &own);
    const MonitorOutput oa = a.Evaluate(pf, &shared), ob = b.Evaluate(pf, &shared);
    EXPECT_EQ(oa.monitor, "a");
    ASSERT_EQ(oa.valid, ref.valid) << "frame " << t;
    if (ref.valid) {
      EXPECT_DOUBLE_EQ(oa.badness, ref.badness) << "frame " << t;
      EXPECT_DOUBLE_EQ(ob.badness, ref.badness) << "frame " << t;
    }
    cx += 10.0;
  }
}

TEST(MotionMonitor, OptionsValidate) {
  MotionMonitor::Options o;
  EXPECT_TRUE(o.Validate().ok());
  o.min_frames = o.window + 1;
  EXPECT_FALSE(o.Validate().ok());
  o = {};
  o.window = 1;
  EXPECT_FALSE(o.Validate().ok());
  o = {};
  o.min_speed = -1;
  EXPECT_FALSE(o.Validate().ok());
  o = {};
  o.name = "";
  EXPECT_FALSE(o.Validate().ok());
}

}  // namespace
}  // namespace posewatch::monitors
