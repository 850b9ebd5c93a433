#include "posewatch/monitors/time_monitor.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <iterator>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <vector>

#include "monitors/monitor_util.h"
#include "posewatch/base/range_check.h"

namespace posewatch::monitors {
namespace {

constexpr int kJoints = 17;
constexpr int kJointValues = kJoints * 3;

/// Memory of one person id.
struct Track {
  std::vector<double> beta_avg;  // empty until a frame with betas arrived
  int64_t beta_frames = 0;       // frames that contributed to beta_avg
  std::vector<double> history;   // ring buffer of `history` joint sets, kJointValues each, scaled
  int history_count = 0;
  int history_head = 0;          // slot the next joint set goes to
  int64_t last_tick = 0;
};

class TimeState : public MonitorState {
 public:
  std::unordered_map<int64_t, Track> tracks;
  int64_t tick = 0;  // Evaluate calls on this stream
};

TimeState& StateOf(StreamState& stream, const std::string& slot) {
  return stream.Get<TimeState>(slot, [] { return std::make_unique<TimeState>(); });
}

// The steps of TimeMonitor::Evaluate, in the order it runs them.

/// The frame's betas, or null when it has none (an empty vector counts as none).
const std::vector<float>* UsableBetas(const Frame& src) {
  const std::vector<float>* betas = src.pred_betas ? &*src.pred_betas : nullptr;
  if (betas != nullptr && betas->empty()) betas = nullptr;
  return betas;
}

/// Why the betas cannot be used ("" when they can): required unless the option says otherwise; finite.
std::string BetasProblem(const std::vector<float>* betas, bool require_betas) {
  if (betas == nullptr && require_betas) return "no pred_betas (TimeM's shape term needs them)";
  if (betas != nullptr) {
    for (size_t k = 0; k < betas->size(); ++k) {
      if (!std::isfinite((*betas)[k])) return "pred_betas[" + std::to_string(k) + "] is not finite";
    }
  }
  return "";
}

/// Forgets the track of person_id when it idled longer than max_idle_frames (0 = never).
void ForgetIfIdle(int64_t person_id, int64_t tick, int64_t max_idle_frames, TimeState* state) {
  auto it = state->tracks.find(person_id);
  if (it != state->tracks.end() && max_idle_frames > 0 && tick - it->second.last_tick > max_idle_frames) {
    state->tracks.erase(it);
  }
}

/// Why a known track cannot take these betas ("" when it can): their length must not change.
std::string BetasLengthChange(const std::vector<float>* betas, const Track& track, int64_t person_id) {
  if (betas != nullptr && !track.beta_avg.empty() && track.beta_avg.size() != betas->size()) {
    return "pred_betas length changed for person id " + std::to_string(person_id) + ": expected " +
           std::to_string(track.beta_avg.size()) + ", found " + std::to_string(betas->size());
  }
  return "";
}

/// A new, empty track for person_id; when the stream is full it first drops idle ids, then the least recently
/// seen one.
Track& NewTrack(int64_t person_id, int64_t tick, const TimeMonitor::Options& options, TimeState* state) {
  auto& tracks = state->tracks;
  if (static_cast<int64_t>(tracks.size()) >= options.max_ids) {
    if (options.max_idle_frames > 0) {
      for (auto t = tracks.begin(); t != tracks.end();) {
        t = tick - t->second.last_tick > options.max_idle_frames ? tracks.erase(t) : std::next(t);
      }
    }
    if (static_cast<int64_t>(tracks.size()) >= options.max_ids) {
      auto oldest = std::min_element(tracks.begin(), tracks.end(), [](const auto& a, const auto& b) {
        return a.second.last_tick < b.second.last_tick;
      });
      tracks.erase(oldest);
    }
  }
  Track& track = tracks.emplace(person_id, Track{}).first->second;
  track.history.assign(static_cast<size_t>(options.history) * kJointValues, 0.0);
  return track;
}

/// The frame's joints, scaled, as kJointValues values.
std::array<double, kJointValues> ScaledJoints(const geometry::Points3f& joints_h36m, double joint_scale) {
  std::array<double, kJointValues> joints{};
  for (int j = 0; j < kJoints; ++j) {
    for (int c = 0; c < 3; ++c) joints[j * 3 + c] = joint_scale * joints_h36m(j, c);
  }
  return joints;
}

/// Squared distance of the betas to the track's average (0 without either).
double ShapeTerm(const std::vector<float>* betas, const Track& track) {
  double shape_term = 0.0;
  if (betas != nullptr && !track.beta_avg.empty()) {
    for (size_t k = 0; k < betas->size(); ++k) {
      const double d = (*betas)[k] - track.beta_avg[k];
      shape_term += d * d;
    }
  }
  return shape_term;
}

/// Weighted squared distance of the joints to the nearest joint set of the track's history (0 for no history).
double PoseTerm(const Track& track, const std::array<double, kJointValues>& joints,
                const std::array<double, kJoints>& joint_weights) {
  double pose_term = std::numeric_limits<double>::infinity();
  for (int h = 0; h < track.history_count; ++h) {
    const double* past = track.history.data() + static_cast<size_t>(h) * kJointValues;
    double d = 0.0;
    for (int j = 0; j < kJoints; ++j) {
      const double dx = past[j * 3] - joints[j * 3], dy = past[j * 3 + 1] - joints[j * 3 + 1],
                   dz = past[j * 3 + 2] - joints[j * 3 + 2];
      d += joint_weights[j] * (dx * dx + dy * dy + dz * dz);
    }
    pose_term = std::min(pose_term, d);
  }
  if (track.history_count == 0) pose_term = 0.0;
  return pose_term;
}

/// Updates the track's memory with this frame (good or bad, as the paper does).
void Remember(const std::vector<float>* betas, const std::array<double, kJointValues>& joints, int64_t tick,
              const TimeMonitor::Options& options, Track* track) {
  if (betas != nullptr) {
    if (track->beta_avg.empty()) {
      track->beta_avg.assign(betas->begin(), betas->end());
    } else if (options.shape_average == ShapeAverage::kPaperHalf) {
      for (size_t k = 0; k < betas->size(); ++k) track->beta_avg[k] = 0.5 * (track->beta_avg[k] + (*betas)[k]);
    } else {
      const double n = static_cast<double>(track->beta_frames) + 1.0;
      for (size_t k = 0; k < betas->size(); ++k) track->beta_avg[k] += ((*betas)[k] - track->beta_avg[k]) / n;
    }
    ++track->beta_frames;
  }
  std::copy(joints.begin(), joints.end(),
            track->history.begin() + static_cast<std::ptrdiff_t>(track->history_head) * kJointValues);
  track->history_head = (track->history_head + 1) % options.history;
  track->history_count = std::min(track->history_count + 1, options.history);
  track->last_tick = tick;
}

}  // namespace

std::string_view ToString(ShapeAverage mode) {
  switch (mode) {
    case ShapeAverage::kPaperHalf:
      return "paper_half";
    case ShapeAverage::kCumulativeMean:
      return "cumulative_mean";
  }
  return "?";
}

base::StatusOr<ShapeAverage> ShapeAverageFromString(std::string_view name) {
  if (name == "paper_half") return ShapeAverage::kPaperHalf;
  if (name == "cumulative_mean") return ShapeAverage::kCumulativeMean;
  return base::InvalidArgumentError("shape average '" + std::string(name) +
                                    "': expected one of paper_half, cumulative_mean");
}

std::array<int, 17> H36mHopsFromPelvis() {
  // H36M-17 order: 0 pelvis, 1 L hip, 2 L knee, 3 L ankle, 4 R hip, 5 R knee, 6 R ankle, 7 spine, 8 thorax,
  // 9 neck/nose, 10 head, 11 L shoulder, 12 L elbow, 13 L wrist, 14 R shoulder, 15 R elbow, 16 R wrist.
  return {0, 1, 2, 3, 1, 2, 3, 1, 2, 3, 4, 3, 4, 5, 3, 4, 5};
}

std::array<double, 17> DefaultTimeJointWeights() {
  std::array<double, 17> w{};
  const std::array<int, 17> hops = H36mHopsFromPelvis();
  for (int j = 0; j < kJoints; ++j) w[j] = 1.0 / (1.0 + hops[j]);
  return w;
}

base::Status TimeMonitor::Options::Validate() const {
  constexpr const char* o = "TimeMonitor::Options";
  constexpr double kInf = std::numeric_limits<double>::infinity();
  POSEWATCH_RETURN_IF_ERROR(base::CheckIntRange(o, "history", history, 1, 1000));
  for (int j = 0; j < kJoints; ++j) {
    POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "joint_weights[" + std::to_string(j) + "]", joint_weights[j], 0.0,
                                               kInf, base::Bounds::kOpenHigh));
  }
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "joint_scale", joint_scale, 0.0, 1e6, base::Bounds::kOpenLow));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "shape_weight", shape_weight, 0.0, 1e9));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "pose_weight", pose_weight, 0.0, 1e9));
  POSEWATCH_RETURN_IF_ERROR(base::CheckIntRange(o, "max_ids", max_ids, 1, 1000000));
  POSEWATCH_RETURN_IF_ERROR(base::CheckIntRange(o, "max_idle_frames (0 = never)", max_idle_frames, 0,
                                                std::numeric_limits<int64_t>::max()));
  if (name.empty()) return base::InvalidArgumentError("TimeMonitor::Options.name: expected a non-empty name");
  return base::Status::Ok();
}

TimeMonitor::TimeMonitor(Options options) : options_(std::move(options)) {
  const base::Status s = options_.Validate();
  if (!s.ok()) throw std::invalid_argument(s.ToString());
}

base::StatusOr<TimeMonitor> TimeMonitor::Create(Options options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  return TimeMonitor(std::move(options));
}

double TimeMonitor::PoseDistance(const geometry::Points3f& a, const geometry::Points3f& b) const {
  if (a.rows() != kJoints || b.rows() != kJoints) {
    throw std::invalid_argument("TimeMonitor::PoseDistance: expected [17,3] joint sets");
  }
  const double s2 = options_.joint_scale * options_.joint_scale;
  double sum = 0.0;
  for (int j = 0; j < kJoints; ++j) {
    const double dx = double(a(j, 0)) - b(j, 0), dy = double(a(j, 1)) - b(j, 1), dz = double(a(j, 2)) - b(j, 2);
    sum += options_.joint_weights[j] * (dx * dx + dy * dy + dz * dz);
  }
  return sum * s2;
}

size_t TimeMonitor::TrackedIds(StreamState& state) const { return StateOf(state, options_.name).tracks.size(); }

MonitorOutput TimeMonitor::Evaluate(const PreparedFrame& frame, StreamState* stream) const noexcept {
  return internal::Fenced(options_.name, [&]() -> MonitorOutput {
    const std::string& name = options_.name;
    if (stream == nullptr) return internal::InvalidOutput(name, "no stream state (TimeM is stateful)");
    TimeState& state = StateOf(*stream, name);
    const int64_t tick = ++state.tick;
    if (frame.frame == nullptr) return internal::InvalidOutput(name, "prepared frame has no source frame");
    const Frame& src = *frame.frame;
    if (src.person_id < 0) return internal::InvalidOutput(name, "unknown person id (person_id < 0)");
    const std::string missing = internal::MissingInputs(frame, false, false, true, false);
    if (!missing.empty()) return internal::InvalidOutput(name, missing);

    const std::vector<float>* betas = UsableBetas(src);
    const std::string betas_problem = BetasProblem(betas, options_.require_betas);
    if (!betas_problem.empty()) return internal::InvalidOutput(name, betas_problem);

    ForgetIfIdle(src.person_id, tick, options_.max_idle_frames, &state);
    auto it = state.tracks.find(src.person_id);
    if (it != state.tracks.end()) {
      const std::string changed = BetasLengthChange(betas, it->second, src.person_id);
      if (!changed.empty()) return internal::InvalidOutput(name, changed);
    }
    const bool first_sighting = it == state.tracks.end();
    Track& track = first_sighting ? NewTrack(src.person_id, tick, options_, &state) : it->second;

    const std::array<double, kJointValues> joints = ScaledJoints(frame.joints_h36m, options_.joint_scale);
    double shape_term = 0.0, pose_term = 0.0;
    if (!first_sighting) {
      shape_term = ShapeTerm(betas, track);
      pose_term = PoseTerm(track, joints, options_.joint_weights);
    }
    Remember(betas, joints, tick, options_, &track);

    MonitorOutput out;
    out.valid = true;
    out.score = options_.shape_weight * shape_term + options_.pose_weight * pose_term;
    out.badness = out.score;
    return out;
  });
}

}  // namespace posewatch::monitors
