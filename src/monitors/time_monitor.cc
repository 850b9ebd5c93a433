#include "posewatch/monitors/time_monitor.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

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

    // Betas: required unless the option says otherwise; must be finite.
    const std::vector<float>* betas = src.pred_betas ? &*src.pred_betas : nullptr;
    if (betas != nullptr && betas->empty()) betas = nullptr;
    if (betas == nullptr && options_.require_betas) {
      return internal::InvalidOutput(name, "no pred_betas (TimeM's shape term needs them)");
    }
    if (betas != nullptr) {
      for (size_t k = 0; k < betas->size(); ++k) {
        if (!std::isfinite((*betas)[k])) {
          return internal::InvalidOutput(name, "pred_betas[" + std::to_string(k) + "] is not finite");
        }
      }
    }

    // Find or create the track; forget it if it idled too long.
    auto it = state.tracks.find(src.person_id);
    if (it != state.tracks.end() && options_.max_idle_frames > 0 &&
        tick - it->second.last_tick > options_.max_idle_frames) {
      state.tracks.erase(it);
      it = state.tracks.end();
    }
    if (it != state.tracks.end() && betas != nullptr && !it->second.beta_avg.empty() &&
        it->second.beta_avg.size() != betas->size()) {
      return internal::InvalidOutput(name, "pred_betas length changed for person id " +
                                               std::to_string(src.person_id) + ": expected " +
                                               std::to_string(it->second.beta_avg.size()) + ", found " +
                                               std::to_string(betas->size()));
    }
    const bool first_sighting = it == state.tracks.end();
    if (first_sighting) {
      if (static_cast<int64_t>(state.tracks.size()) >= options_.max_ids) {
        // Make room: drop idle ids, then the least recently seen one if still full.
        if (options_.max_idle_frames > 0) {
          for (auto t = state.tracks.begin(); t != state.tracks.end();) {
            t = tick - t->second.last_tick > options_.max_idle_frames ? state.tracks.erase(t) : std::next(t);
          }
        }
        if (static_cast<int64_t>(state.tracks.size()) >= options_.max_ids) {
          auto oldest = std::min_element(state.tracks.begin(), state.tracks.end(), [](const auto& a, const auto& b) {
            return a.second.last_tick < b.second.last_tick;
          });
          state.tracks.erase(oldest);
        }
      }
      it = state.tracks.emplace(src.person_id, Track{}).first;
      it->second.history.assign(static_cast<size_t>(options_.history) * kJointValues, 0.0);
    }
    Track& track = it->second;

    // The current joints, scaled.
    std::array<double, kJointValues> joints{};
    for (int j = 0; j < kJoints; ++j) {
      for (int c = 0; c < 3; ++c) joints[j * 3 + c] = options_.joint_scale * frame.joints_h36m(j, c);
    }

    double shape_term = 0.0, pose_term = 0.0;
    if (!first_sighting) {
      if (betas != nullptr && !track.beta_avg.empty()) {
        for (size_t k = 0; k < betas->size(); ++k) {
          const double d = (*betas)[k] - track.beta_avg[k];
          shape_term += d * d;
        }
      }
      pose_term = std::numeric_limits<double>::infinity();
      for (int h = 0; h < track.history_count; ++h) {
        const double* past = track.history.data() + static_cast<size_t>(h) * kJointValues;
        double d = 0.0;
        for (int j = 0; j < kJoints; ++j) {
          const double dx = past[j * 3] - joints[j * 3], dy = past[j * 3 + 1] - joints[j * 3 + 1],
                       dz = past[j * 3 + 2] - joints[j * 3 + 2];
          d += options_.joint_weights[j] * (dx * dx + dy * dy + dz * dz);
        }
        pose_term = std::min(pose_term, d);
      }
      if (track.history_count == 0) pose_term = 0.0;
    }

    // Update the memory with this frame (good or bad, as the paper does).
    if (betas != nullptr) {
      if (track.beta_avg.empty()) {
        track.beta_avg.assign(betas->begin(), betas->end());
      } else if (options_.shape_average == ShapeAverage::kPaperHalf) {
        for (size_t k = 0; k < betas->size(); ++k) track.beta_avg[k] = 0.5 * (track.beta_avg[k] + (*betas)[k]);
      } else {
        const double n = static_cast<double>(track.beta_frames) + 1.0;
        for (size_t k = 0; k < betas->size(); ++k) track.beta_avg[k] += ((*betas)[k] - track.beta_avg[k]) / n;
      }
      ++track.beta_frames;
    }
    std::copy(joints.begin(), joints.end(),
              track.history.begin() + static_cast<std::ptrdiff_t>(track.history_head) * kJointValues);
    track.history_head = (track.history_head + 1) % options_.history;
    track.history_count = std::min(track.history_count + 1, options_.history);
    track.last_tick = tick;

    MonitorOutput out;
    out.valid = true;
    out.score = options_.shape_weight * shape_term + options_.pose_weight * pose_term;
    out.badness = out.score;
    return out;
  });
}

}  // namespace posewatch::monitors
