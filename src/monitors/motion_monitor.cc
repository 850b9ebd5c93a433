#include "posewatch/monitors/motion_monitor.h"

#include <chrono>
#include <cmath>
#include <cstdint>
#include <deque>
#include <unordered_map>

#include "posewatch/base/range_check.h"

namespace posewatch::monitors {
namespace {

struct Track {
  std::deque<double> cx, log_h;  // box centre x (px) and ln(box side px), oldest first
  uint64_t last_seen = 0;
};

class MotionState : public MonitorState {
 public:
  std::unordered_map<int64_t, Track> tracks;
  uint64_t clock = 0;
};

// Least-squares slope of y over 0..n-1.
double Slope(const std::deque<double>& y) {
  const double n = static_cast<double>(y.size());
  const double tm = (n - 1.0) / 2.0;
  double ym = 0.0;
  for (double v : y) ym += v;
  ym /= n;
  double num = 0.0, den = 0.0;
  for (size_t t = 0; t < y.size(); ++t) {
    num += (static_cast<double>(t) - tm) * (y[t] - ym);
    den += (static_cast<double>(t) - tm) * (static_cast<double>(t) - tm);
  }
  return den > 0.0 ? num / den : 0.0;
}

MonitorOutput Invalid(const std::string& name, std::string reason) {
  MonitorOutput out;
  out.monitor = name;
  out.valid = false;
  out.reason = std::move(reason);
  return out;
}

}  // namespace

base::Status MotionMonitor::Options::Validate() const {
  const char* o = "MotionMonitor::Options";
  POSEWATCH_RETURN_IF_ERROR(base::CheckIntRange(o, "window", window, 2, 1000));
  POSEWATCH_RETURN_IF_ERROR(base::CheckIntRange(o, "min_frames", min_frames, 2, window));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "min_speed", min_speed, 0.0, 10.0));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "focal_px", focal_px, 0.0, 1e6));
  POSEWATCH_RETURN_IF_ERROR(base::CheckIntRange(o, "max_ids", max_ids, 1, 1 << 20));
  if (name.empty()) return base::InvalidArgumentError("MotionMonitor::Options.name: expected a name, found ''");
  return base::Status::Ok();
}

base::StatusOr<MotionMonitor> MotionMonitor::Create(Options options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  return MotionMonitor(std::move(options));
}

base::StatusOr<MotionCue> MotionMonitor::Cue(const Frame& f, StreamState* state) const {
  if (state == nullptr) return base::InvalidArgumentError("no stream state (MotionM follows a track over time)");
  if (f.person_id < 0) return base::InvalidArgumentError("unknown person id (-1): MotionM follows a track over time");
  if (!f.pred_rotmat) {
    return base::InvalidArgumentError("the frame has no pred_rotmat (MotionM reads the global orientation)");
  }
  if (!f.crop.IsValid()) return base::InvalidArgumentError("invalid crop window (center/scale not finite or scale <= 0)");
  const Eigen::Matrix3f& R = (*f.pred_rotmat)[0];
  if (!R.allFinite()) return base::InvalidArgumentError("the global orientation is not finite");

  MotionState& s = state->Get<MotionState>(options_.name, [] { return std::make_unique<MotionState>(); });
  ++s.clock;
  auto it = s.tracks.find(f.person_id);
  if (it == s.tracks.end()) {
    if (static_cast<int>(s.tracks.size()) >= options_.max_ids) {
      auto oldest = s.tracks.begin();
      for (auto t = s.tracks.begin(); t != s.tracks.end(); ++t) {
        if (t->second.last_seen < oldest->second.last_seen) oldest = t;
      }
      s.tracks.erase(oldest);
    }
    it = s.tracks.emplace(f.person_id, Track{}).first;
  }
  Track& t = it->second;
  t.last_seen = s.clock;
  const double h_px = 200.0 * f.crop.scale;
  t.cx.push_back(f.crop.center_px.x());
  t.log_h.push_back(std::log(h_px));
  while (static_cast<int>(t.cx.size()) > options_.window) {
    t.cx.pop_front();
    t.log_h.pop_front();
  }
  MotionCue cue;
  const double focal = options_.focal_px > 0.0 ? options_.focal_px : (f.image.empty() ? 1000.0 : f.image.cols);
  const Eigen::Vector3f facing = R * Eigen::Vector3f(0.f, 0.f, 1.f);
  const double fx = facing.x(), fz = facing.z();
  const double fn = std::hypot(fx, fz);
  if (static_cast<int>(t.cx.size()) >= options_.min_frames && fn > 0.3) {
    const double vx = Slope(t.cx) / h_px;
    const double vz = -Slope(t.log_h) * focal / h_px;
    const double vn = std::hypot(vx, vz);
    if (vn >= options_.min_speed && std::isfinite(vn)) {
      cue.judged = true;
      cue.cosine = (fx * vx + fz * vz) / (fn * vn);
      cue.speed = vn;
    }
  }
  return cue;
}

MonitorOutput MotionMonitor::Evaluate(const PreparedFrame& frame, StreamState* state) const noexcept {
  const auto start = std::chrono::steady_clock::now();
  const std::string& name = options_.name;
  try {
    if (frame.frame == nullptr) return Invalid(name, "no frame");
    base::StatusOr<MotionCue> cue = Cue(*frame.frame, state);
    if (!cue.ok()) return Invalid(name, cue.status().message());
    MonitorOutput out;
    out.monitor = name;
    out.valid = true;
    out.badness = 0.5;  // neutral unless the motion says otherwise
    if (cue->judged) {
      out.score = cue->cosine;
      out.badness = (1.0 - cue->cosine) / 2.0;
    }
    out.time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    return out;
  } catch (const std::exception& e) {
    return Invalid(name, std::string("internal error: ") + e.what());
  } catch (...) {
    return Invalid(name, "internal error: unknown exception");
  }
}

}  // namespace posewatch::monitors
