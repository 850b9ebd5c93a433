#include "posewatch/monitors/temporal_monitor.h"

#include <cmath>
#include <cstdint>
#include <unordered_map>

#include "posewatch/base/range_check.h"

namespace posewatch::monitors {
namespace {

struct Average {
  double badness = kNaN;
  PredictedLosses predicted;
  uint64_t last_seen = 0;
};

class TemporalState : public MonitorState {
 public:
  std::unordered_map<int64_t, Average> tracks;
  uint64_t clock = 0;
  // The wrapped monitor's own memory, apart from the stream's: the same monitor may also run unwrapped in the
  // suite, and a stateful one must not see each frame twice.
  StreamState inner;
};

TemporalState* StateOf(StreamState* state, const std::string& name) {
  if (state == nullptr) return nullptr;
  return &state->Get<TemporalState>(name, [] { return std::make_unique<TemporalState>(); });
}

double Mix(double alpha, double x, double ema) {
  if (!std::isfinite(x)) return ema;
  return std::isfinite(ema) ? alpha * x + (1.0 - alpha) * ema : x;
}

}  // namespace

base::Status TemporalMonitor::Options::Validate() const {
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange("TemporalMonitor::Options", "alpha", alpha, 0.0, 1.0,
                                             base::Bounds::kOpenLow));
  return base::CheckIntRange("TemporalMonitor::Options", "max_tracks", max_tracks, 1, 1 << 20);
}

TemporalMonitor::TemporalMonitor(std::shared_ptr<const Monitor> inner, Options options)
    : inner_(std::move(inner)), options_(std::move(options)) {
  name_ = options_.name.empty() ? inner_->name() + "_ema" : options_.name;
}

base::StatusOr<std::shared_ptr<const TemporalMonitor>> TemporalMonitor::Create(std::shared_ptr<const Monitor> inner,
                                                                               Options options) {
  if (inner == nullptr) return base::InvalidArgumentError("TemporalMonitor::Create: the wrapped monitor is null");
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  return std::shared_ptr<const TemporalMonitor>(new TemporalMonitor(std::move(inner), std::move(options)));
}

MonitorOutput TemporalMonitor::Smooth(const PreparedFrame& frame, MonitorOutput raw, StreamState* state) const
    noexcept {
  raw.monitor = name_;
  const int64_t id = frame.frame != nullptr ? frame.frame->person_id : -1;
  if (!raw.valid || state == nullptr || id < 0) return raw;
  try {
    TemporalState& s = *StateOf(state, name_);
    ++s.clock;
    auto it = s.tracks.find(id);
    if (it == s.tracks.end()) {
      if (static_cast<int>(s.tracks.size()) >= options_.max_tracks) {
        auto oldest = s.tracks.begin();
        for (auto t = s.tracks.begin(); t != s.tracks.end(); ++t) {
          if (t->second.last_seen < oldest->second.last_seen) oldest = t;
        }
        s.tracks.erase(oldest);
      }
      it = s.tracks.emplace(id, Average{}).first;
    }
    Average& a = it->second;
    const double w = options_.alpha;
    a.badness = Mix(w, raw.badness, a.badness);
    a.predicted.mask_iou = Mix(w, raw.predicted.mask_iou, a.predicted.mask_iou);
    a.predicted.mpjpe_mm = Mix(w, raw.predicted.mpjpe_mm, a.predicted.mpjpe_mm);
    a.predicted.rec_mm = Mix(w, raw.predicted.rec_mm, a.predicted.rec_mm);
    a.predicted.shape_mm = Mix(w, raw.predicted.shape_mm, a.predicted.shape_mm);
    a.last_seen = s.clock;
    raw.badness = a.badness;
    raw.predicted = a.predicted;
  } catch (...) {
    raw.valid = false;
    raw.reason = "internal error: temporal average";
    raw.badness = kNaN;
  }
  return raw;
}

MonitorOutput TemporalMonitor::Evaluate(const PreparedFrame& frame, StreamState* state) const noexcept {
  StreamState* inner = nullptr;
  try {
    TemporalState* s = StateOf(state, name_);
    inner = s != nullptr ? &s->inner : nullptr;
  } catch (...) {
    MonitorOutput out;
    out.monitor = name_;
    out.reason = "internal error: temporal state";
    return out;
  }
  return Smooth(frame, inner_->Evaluate(frame, inner), state);
}

std::vector<MonitorOutput> TemporalMonitor::EvaluateBatch(const std::vector<const PreparedFrame*>& frames,
                                                          const std::vector<StreamState*>& states) const noexcept {
  std::vector<StreamState*> inner(states.size(), nullptr);
  try {
    for (size_t i = 0; i < states.size(); ++i) {
      TemporalState* s = StateOf(states[i], name_);
      inner[i] = s != nullptr ? &s->inner : nullptr;
    }
  } catch (...) {
    std::vector<MonitorOutput> outs(frames.size());
    for (MonitorOutput& o : outs) {
      o.monitor = name_;
      o.reason = "internal error: temporal state";
    }
    return outs;
  }
  std::vector<MonitorOutput> outs = inner_->EvaluateBatch(frames, inner);
  for (size_t i = 0; i < outs.size(); ++i) {
    if (i < frames.size() && frames[i] != nullptr && states.size() == frames.size()) {
      outs[i] = Smooth(*frames[i], std::move(outs[i]), states[i]);
    } else {
      outs[i].monitor = name_;
    }
  }
  return outs;
}

}  // namespace posewatch::monitors
