#include "posewatch/monitors/suite.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <set>
#include <sstream>

#include "monitors/monitor_util.h"
#include "posewatch/base/quote.h"
#include "posewatch/base/threads.h"

namespace posewatch::monitors {
namespace {

/// Scratch buffers kept in a stream's state so that Evaluate does not reallocate images per frame.
class ScratchState : public MonitorState {
 public:
  PreparedFrame prepared;
};
constexpr const char* kScratchSlot = "__suite_scratch";

/// A renamed monitor's own stream memory (see RenamedMonitor).
class RenamedState : public MonitorState {
 public:
  StreamState inner;
};

std::string FormatBadness(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

}  // namespace

StreamState* RenamedMonitor::InnerState(StreamState* state) const {
  if (state == nullptr) return nullptr;
  return &state->Get<RenamedState>("__renamed/" + name_, [] { return std::make_unique<RenamedState>(); }).inner;
}

MonitorOutput RenamedMonitor::Evaluate(const PreparedFrame& frame, StreamState* state) const noexcept {
  MonitorOutput out;
  try {
    out = inner_->Evaluate(frame, InnerState(state));
  } catch (const std::exception& e) {  // only the slot's allocation can throw; the inner monitor never does
    out = internal::InvalidOutput(name_, std::string("internal error: ") + e.what());
  }
  out.monitor = name_;
  return out;
}

std::vector<MonitorOutput> RenamedMonitor::EvaluateBatch(const std::vector<const PreparedFrame*>& frames,
                                                         const std::vector<StreamState*>& states) const noexcept {
  std::vector<MonitorOutput> outs;
  try {
    std::vector<StreamState*> inner_states(states.size(), nullptr);
    for (size_t i = 0; i < states.size(); ++i) inner_states[i] = InnerState(states[i]);
    outs = inner_->EvaluateBatch(frames, inner_states);
  } catch (const std::exception& e) {
    outs.assign(frames.size(), internal::InvalidOutput(name_, std::string("internal error: ") + e.what()));
  }
  for (MonitorOutput& o : outs) o.monitor = name_;
  return outs;
}

bool IsBuiltinMonitor(std::string_view name) {
  return std::find(std::begin(kBuiltinMonitorNames), std::end(kBuiltinMonitorNames), name) !=
         std::end(kBuiltinMonitorNames);
}

std::string_view ToString(Decision decision) {
  switch (decision) {
    case Decision::kNoThreshold:
      return "no_threshold";
    case Decision::kAccept:
      return "accept";
    case Decision::kReject:
      return "reject";
  }
  return "?";
}

std::string_view ToString(RuleBin::Feature feature) {
  switch (feature) {
    case RuleBin::Feature::kAll:
      return "all";
    case RuleBin::Feature::kBoxHeightPx:
      return "box_height_px";
    case RuleBin::Feature::kDomain:
      return "domain";
  }
  return "?";
}

base::StatusOr<RuleBin::Feature> RuleBinFeatureFromString(std::string_view name) {
  for (RuleBin::Feature f : {RuleBin::Feature::kAll, RuleBin::Feature::kBoxHeightPx, RuleBin::Feature::kDomain}) {
    if (name == ToString(f)) return f;
  }
  return base::InvalidArgumentError("unknown bin feature " + base::QuoteForMessage(name) +
                                    "; expected all, box_height_px or domain");
}

bool RuleBin::Contains(double box_height_px, std::string_view suite_domain) const {
  switch (feature) {
    case Feature::kAll:
      return true;
    case Feature::kBoxHeightPx:
      return box_height_px >= min_px && box_height_px < max_px;
    case Feature::kDomain:
      return !domain.empty() && suite_domain == domain;
  }
  return false;
}

std::string RuleBin::Describe() const {
  std::ostringstream os;
  switch (feature) {
    case Feature::kAll:
      return "all frames";
    case Feature::kBoxHeightPx:
      os << "box height [" << min_px << ", " << max_px << ") px";
      return os.str();
    case Feature::kDomain:
      return "domain " + domain;
  }
  return "?";
}

base::Status RuleBin::Validate() const {
  if (feature == Feature::kBoxHeightPx && !(min_px >= 0.0 && min_px < max_px && !std::isnan(max_px))) {
    std::ostringstream msg;
    msg << "RuleBin: box height bin needs 0 <= min_px < max_px, found [" << min_px << ", " << max_px << ")";
    return base::InvalidArgumentError(msg.str());
  }
  if (feature == Feature::kDomain && domain.empty()) {
    return base::InvalidArgumentError("RuleBin: a domain bin needs a non-empty domain");
  }
  return base::Status::Ok();
}

const MonitorOutput* FrameVerdict::Find(std::string_view name) const {
  for (const MonitorOutput& o : outputs) {
    if (o.monitor == name) return &o;
  }
  return nullptr;
}

base::Status MonitorSuite::Options::Validate() const {
  if (body_model == nullptr) return base::InvalidArgumentError("MonitorSuite::Options.body_model: is null");
  std::set<std::string> names;
  for (const std::string& m : monitors) {
    if (!IsBuiltinMonitor(m)) {
      return base::InvalidArgumentError("MonitorSuite::Options.monitors: unknown monitor '" + m +
                                        "' (built-in: feature, canny, time, seg; others go in extra_monitors)");
    }
    if (!names.insert(m).second) {
      return base::InvalidArgumentError("MonitorSuite::Options.monitors: '" + m + "' is listed twice");
    }
  }
  POSEWATCH_RETURN_IF_ERROR(prepare.Validate().WithContext("MonitorSuite::Options.prepare"));
  auto listed = [&](const char* m) { return names.count(m) > 0; };
  if (listed("feature")) POSEWATCH_RETURN_IF_ERROR(feature.Validate().WithContext("MonitorSuite::Options.feature"));
  if (listed("canny")) POSEWATCH_RETURN_IF_ERROR(canny.Validate().WithContext("MonitorSuite::Options.canny"));
  if (listed("time")) POSEWATCH_RETURN_IF_ERROR(time.Validate().WithContext("MonitorSuite::Options.time"));
  if (listed("motion")) POSEWATCH_RETURN_IF_ERROR(motion.Validate().WithContext("MonitorSuite::Options.motion"));
  if (listed("seg")) {
    POSEWATCH_RETURN_IF_ERROR(seg.Validate().WithContext("MonitorSuite::Options.seg"));
    if (segmentation == nullptr) {
      return base::InvalidArgumentError(
          "MonitorSuite::Options.segmentation: monitor 'seg' is listed but no segmentation source is given");
    }
  }
  // Output names: the built-ins' configured names, then the extras'.
  std::set<std::string> out_names;
  for (const std::string& m : monitors) {
    const std::string n = m == "feature" ? feature.name
                          : m == "canny" ? canny.name
                          : m == "time"  ? time.name
                          : m == "motion" ? motion.name
                                          : seg.name;
    if (!out_names.insert(n).second) {
      return base::InvalidArgumentError("MonitorSuite::Options: two monitors are named '" + n + "'");
    }
  }
  for (size_t i = 0; i < extra_monitors.size(); ++i) {
    if (extra_monitors[i] == nullptr) {
      return base::InvalidArgumentError("MonitorSuite::Options.extra_monitors[" + std::to_string(i) + "]: is null");
    }
    const std::string n = extra_monitors[i]->name();
    if (n.empty() || !out_names.insert(n).second) {
      return base::InvalidArgumentError("MonitorSuite::Options.extra_monitors[" + std::to_string(i) +
                                        "]: name '" + n + "' is empty or already used");
    }
  }
  for (size_t i = 0; i < reject.size(); ++i) {
    const RejectRule& r = reject[i];
    if (out_names.count(r.monitor) == 0) {
      std::string running;
      for (const std::string& n : out_names) running += (running.empty() ? "" : ", ") + n;
      return base::InvalidArgumentError("MonitorSuite::Options.reject[" + std::to_string(i) + "]: monitor " +
                                        base::QuoteForMessage(r.monitor) + " is not in the suite (running: " +
                                        running + ")");
    }
    if (std::isnan(r.max_badness)) {
      return base::InvalidArgumentError("MonitorSuite::Options.reject[" + std::to_string(i) +
                                        "].max_badness: expected a number (or +-inf), found NaN");
    }
    POSEWATCH_RETURN_IF_ERROR(r.bin.Validate().WithContext("MonitorSuite::Options.reject[" + std::to_string(i) + "]"));
  }
  return base::Status::Ok();
}

base::StatusOr<MonitorSuite> MonitorSuite::Create(Options options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  // CannyM and FeatureM share one pair of edge images per frame (edges.h), made with FeatureM's parameters and
  // padding when it is listed, else CannyM's. A monitor whose parameters differ computes its own.
  FramePreparer::Options prepare = options.prepare;
  const auto listed = [&](const char* m) {
    return std::find(options.monitors.begin(), options.monitors.end(), m) != options.monitors.end();
  };
  if (!prepare.edges) {
    if (listed("feature")) {
      prepare.edges = options.feature.canny;
      prepare.edge_border_px = options.feature.border_pad_px;
    } else if (listed("canny")) {
      prepare.edges = options.canny.canny;
      prepare.edge_border_px = 0;
    }
  }
  POSEWATCH_ASSIGN_OR_RETURN(FramePreparer preparer, FramePreparer::Create(options.body_model, prepare));
  std::vector<std::shared_ptr<const Monitor>> monitors;
  for (const std::string& m : options.monitors) {
    if (m == "feature") {
      POSEWATCH_ASSIGN_OR_RETURN(FeatureMonitor f, FeatureMonitor::Create(options.feature));
      monitors.push_back(std::make_shared<const FeatureMonitor>(std::move(f)));
    } else if (m == "canny") {
      POSEWATCH_ASSIGN_OR_RETURN(CannyMonitor c, CannyMonitor::Create(options.canny));
      monitors.push_back(std::make_shared<const CannyMonitor>(std::move(c)));
    } else if (m == "time") {
      POSEWATCH_ASSIGN_OR_RETURN(TimeMonitor t, TimeMonitor::Create(options.time));
      monitors.push_back(std::make_shared<const TimeMonitor>(std::move(t)));
    } else if (m == "seg") {
      POSEWATCH_ASSIGN_OR_RETURN(SegIouMonitor s, SegIouMonitor::Create(options.segmentation, options.seg));
      monitors.push_back(std::make_shared<const SegIouMonitor>(std::move(s)));
    } else if (m == "motion") {
      POSEWATCH_ASSIGN_OR_RETURN(MotionMonitor mm, MotionMonitor::Create(options.motion));
      monitors.push_back(std::make_shared<const MotionMonitor>(std::move(mm)));
    }
  }
  for (const auto& extra : options.extra_monitors) monitors.push_back(extra);
  return MonitorSuite(std::move(options), std::move(preparer), std::move(monitors));
}

std::vector<std::string> MonitorSuite::monitor_names() const {
  std::vector<std::string> names;
  names.reserve(monitors_.size());
  for (const auto& m : monitors_) names.push_back(m->name());
  return names;
}

FrameVerdict MonitorSuite::Evaluate(const Frame& frame, StreamState* state) const noexcept {
  if (state != nullptr) {
    try {
      ScratchState& scratch =
          state->Get<ScratchState>(kScratchSlot, [] { return std::make_unique<ScratchState>(); });
      return Evaluate(frame, state, &scratch.prepared);
    } catch (...) {
      // Fall through to a local buffer (allocation failure of the slot).
    }
  }
  PreparedFrame prepared;
  return Evaluate(frame, state, &prepared);
}

FrameVerdict MonitorSuite::Evaluate(const Frame& frame, StreamState* state, PreparedFrame* prepared) const noexcept {
  internal::Stopwatch watch;
  FrameVerdict verdict;
  try {
    preparer_.Prepare(frame, prepared);
    verdict.frame_valid = prepared->valid();
    verdict.frame_reason = prepared->reason;
    verdict.prepare_ms = prepared->prepare_ms;
    verdict.outputs.reserve(monitors_.size());
    for (size_t m = 0; m < monitors_.size(); ++m) verdict.outputs.push_back(RunOne(m, *prepared, state));
    Decide(frame, &verdict);
  } catch (const std::exception& e) {
    verdict.frame_valid = false;
    verdict.frame_reason = std::string("internal error: ") + e.what();
  } catch (...) {
    verdict.frame_valid = false;
    verdict.frame_reason = "internal error";
  }
  verdict.total_ms = watch.ElapsedMs();
  return verdict;
}

MonitorOutput MonitorSuite::RunOne(size_t m, const PreparedFrame& prepared, StreamState* state) const noexcept {
  const auto& monitor = monitors_[m];
  MonitorOutput out;
  try {
    out = monitor->Evaluate(prepared, state);
  } catch (const std::exception& e) {  // an extra monitor that broke its noexcept promise
    out = internal::InvalidOutput(monitor->name(), std::string("internal error: ") + e.what());
  } catch (...) {
    out = internal::InvalidOutput(monitor->name(), "internal error: unknown exception");
  }
  if (out.monitor.empty()) out.monitor = monitor->name();
  if (!out.valid) out.badness = kNaN;
  return out;
}

std::vector<double> MonitorSuite::PrepareAndRunPerPerson(const std::vector<Frame>& frames,
                                                         const std::vector<StreamState*>& states,
                                                         const std::vector<size_t>& per_person,
                                                         std::vector<PreparedFrame>* prepared, int threads,
                                                         std::vector<FrameVerdict>* verdicts) const {
  const size_t n = frames.size();
  std::vector<double> own_ms(n, 0.0);
  base::ParallelFor(
      static_cast<int64_t>(n),
      [&](int64_t k) {
        const size_t i = static_cast<size_t>(k);
        internal::Stopwatch watch;
        FrameVerdict& v = (*verdicts)[i];
        PreparedFrame& pf = (*prepared)[i];
        preparer_.Prepare(frames[i], &pf);
        v.frame_valid = pf.valid();
        v.frame_reason = pf.reason;
        v.prepare_ms = pf.prepare_ms;
        v.outputs.resize(monitors_.size());
        for (size_t m : per_person) v.outputs[m] = RunOne(m, pf, states[i]);
        own_ms[i] = watch.ElapsedMs();
      },
      threads);
  return own_ms;
}

void MonitorSuite::RunBatched(size_t m, const std::vector<const PreparedFrame*>& prepared,
                              const std::vector<StreamState*>& states, std::vector<FrameVerdict>* verdicts) const {
  const size_t n = prepared.size();
  const auto& monitor = monitors_[m];
  std::vector<MonitorOutput> outs;
  try {
    outs = monitor->EvaluateBatch(prepared, states);
  } catch (...) {  // an extra monitor that broke its noexcept promise
    outs.clear();
  }
  for (size_t i = 0; i < n; ++i) {
    MonitorOutput out = i < outs.size() ? std::move(outs[i])
                                        : internal::InvalidOutput(monitor->name(),
                                                                  "internal error: EvaluateBatch returned " +
                                                                      std::to_string(outs.size()) + " outputs for " +
                                                                      std::to_string(n) + " frames");
    if (out.monitor.empty()) out.monitor = monitor->name();
    if (!out.valid) out.badness = kNaN;
    (*verdicts)[i].outputs[m] = std::move(out);
  }
}

std::vector<FrameVerdict> MonitorSuite::EvaluateBatch(const std::vector<Frame>& frames,
                                                      const std::vector<StreamState*>& states,
                                                      std::vector<PreparedFrame>* prepared, int threads) const noexcept {
  const size_t n = frames.size();
  std::vector<FrameVerdict> verdicts(n);
  try {
    if (states.size() != n) {
      for (FrameVerdict& v : verdicts) {
        v.frame_reason = "EvaluateBatch: " + std::to_string(n) + " frames but " + std::to_string(states.size()) +
                         " stream states (expected one per frame)";
      }
      return verdicts;
    }
    if (n == 0) return verdicts;  // no persons: no monitor runs (a batching monitor is not called with nothing)
    std::vector<PreparedFrame> local;
    if (prepared == nullptr) prepared = &local;
    prepared->resize(n);
    // A state shared by two persons: TimeM would see both in one history, and in parallel the state would race.
    // Evaluate person by person, in order, which is what the contract promises anyway.
    std::set<StreamState*> distinct;
    bool shared = false;
    for (StreamState* s : states) shared = shared || (s != nullptr && !distinct.insert(s).second);
    if (shared) {
      for (size_t i = 0; i < n; ++i) verdicts[i] = Evaluate(frames[i], states[i], &(*prepared)[i]);
      return verdicts;
    }
    std::vector<size_t> per_person, batched;
    for (size_t m = 0; m < monitors_.size(); ++m) (monitors_[m]->batches() ? batched : per_person).push_back(m);

    // 1. Per person, in parallel: preparation and the monitors that do not batch.
    const std::vector<double> own_ms = PrepareAndRunPerPerson(frames, states, per_person, prepared, threads, &verdicts);
    // 2. Each batching monitor once over all persons.
    std::vector<const PreparedFrame*> pfs(n);
    for (size_t i = 0; i < n; ++i) pfs[i] = &(*prepared)[i];
    for (size_t m : batched) RunBatched(m, pfs, states, &verdicts);
    // 3. Decisions.
    for (size_t i = 0; i < n; ++i) {
      FrameVerdict& v = verdicts[i];
      v.total_ms = own_ms[i];
      for (size_t m : batched) v.total_ms += v.outputs[m].time_ms;
      Decide(frames[i], &v);
    }
  } catch (const std::exception& e) {
    for (FrameVerdict& v : verdicts) {
      v.frame_valid = false;
      v.frame_reason = std::string("internal error: ") + e.what();
    }
  } catch (...) {
    for (FrameVerdict& v : verdicts) {
      v.frame_valid = false;
      v.frame_reason = "internal error";
    }
  }
  return verdicts;
}

void MonitorSuite::Decide(const Frame& frame, FrameVerdict* verdict) const {
  if (options_.reject.empty()) {
    verdict->decision = Decision::kNoThreshold;
    return;
  }
  verdict->decision = Decision::kAccept;
  const double height_px = 200.0 * frame.crop.scale;
  bool binned = false, covered = false;
  std::string accepted_by;
  for (const RejectRule& rule : options_.reject) {
    binned = binned || rule.bin.feature != RuleBin::Feature::kAll;
    if (!rule.bin.Contains(height_px, options_.domain)) continue;
    covered = true;
    const MonitorOutput* out = verdict->Find(rule.monitor);
    if (out == nullptr) continue;  // cannot happen: Validate checked the names
    const std::string where = rule.bin.feature == RuleBin::Feature::kAll ? "" : " [" + rule.bin.Describe() + "]";
    const std::string promise = rule.guarantee.empty() ? "" : " (" + rule.guarantee + ")";
    std::ostringstream why;
    if (!out->valid) {
      if (!rule.reject_if_invalid) continue;
      why << rule.monitor << " invalid (" << out->reason << ")" << where << promise;
    } else if (std::isnan(out->badness)) {
      // A monitor that says valid but returns no number has not judged the frame either (the calibration
      // counts NaN badness as invalid: rejected).
      if (!rule.reject_if_invalid) continue;
      why << rule.monitor << " badness NaN (not judged)" << where << promise;
    } else if (out->badness > rule.max_badness) {
      why << rule.monitor << " badness " << out->badness << " > " << rule.max_badness << where << promise;
    } else {
      if (!rule.guarantee.empty()) {
        if (!accepted_by.empty()) accepted_by += "; ";
        accepted_by += rule.monitor + " badness " + FormatBadness(out->badness) + " <= " +
                       FormatBadness(rule.max_badness) + where + promise;
      }
      continue;
    }
    verdict->decision = Decision::kReject;
    if (!verdict->decision_reason.empty()) verdict->decision_reason += "; ";
    verdict->decision_reason += why.str();
  }
  if (binned && !covered) {
    std::ostringstream why;
    why << "no reject rule's bin covers this frame (box height " << height_px << " px, domain '" << options_.domain
        << "')";
    verdict->decision = Decision::kReject;
    verdict->decision_reason = why.str();
  } else if (verdict->decision == Decision::kAccept) {
    verdict->decision_reason = accepted_by;
  }
}

}  // namespace posewatch::monitors
