// posewatch/monitors/suite.h — the online entry point: all monitors of a configuration, run on one frame.
//
// A MonitorSuite is created once from Options (which built-in monitors, their parameters, the body model, a
// segmentation source, extra monitors such as ATOM, reject thresholds) and is immutable afterwards. Each
// camera stream owns a StreamState (TimeM's memory). Evaluate prepares the frame once (FramePreparer), runs
// every monitor in order and returns a FrameVerdict.
//
//   monitors::MonitorSuite::Options o;
//   o.body_model = dataset.body_model_ptr();
//   o.monitors = {"canny", "time"};
//   o.reject.push_back({"canny", 0.8});                     // reject when canny badness > 0.8
//   // or calibrated rules with a guarantee (`posewatch calibrate`, reject_rules.h):
//   POSEWATCH_ASSIGN_OR_RETURN(o.reject, monitors::ReadRejectRules("rules.json"));
//   POSEWATCH_ASSIGN_OR_RETURN(monitors::MonitorSuite suite, monitors::MonitorSuite::Create(o));
//   monitors::StreamState stream;
//   monitors::FrameVerdict v = suite.Evaluate(frame, &stream);
//   if (v.decision == monitors::Decision::kReject) drop(frame);   // v.decision_reason says why
//
// EvaluateBatch does the same for all persons of one image (each with its own StreamState): batch-capable monitors
// (ATOM) run once over the whole image, the others per person in parallel — what `posewatch watch` calls per frame.
//
//   std::vector<monitors::FrameVerdict> vs = suite.EvaluateBatch(persons, states);   // vs[i] for persons[i]
//
// Evaluate never throws: an empty or off-image silhouette, a NaN or negative camera, an image of unexpected
// size, an unknown person id all come back as outputs with valid = false and a reason.
//
// Thread-safety: a MonitorSuite is immutable; Evaluate and EvaluateBatch are const and may be called concurrently
// from several threads provided each call has its own StreamStates (one per stream; frames of one stream in order, from one
// thread at a time). Copies of a suite share its monitors (shared_ptr<const Monitor>).
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/body/body_model.h"
#include "posewatch/monitors/canny_monitor.h"
#include "posewatch/monitors/feature_monitor.h"
#include "posewatch/monitors/frame_prep.h"
#include "posewatch/monitors/monitor.h"
#include "posewatch/monitors/seg_monitor.h"
#include "posewatch/monitors/segmentation.h"
#include "posewatch/monitors/motion_monitor.h"
#include "posewatch/monitors/time_monitor.h"

namespace posewatch::monitors {

/// Names of the built-in monitors, in the suite's default order.
inline constexpr std::string_view kBuiltinMonitorNames[] = {"feature", "canny", "time", "seg", "motion"};
/// Whether `name` is one of kBuiltinMonitorNames.
bool IsBuiltinMonitor(std::string_view name);

/// A monitor under another name: lets one factory (e.g. ATOM's) provide several monitors of a suite ("atom",
/// "atom_noaug", ...) — what `score --atom NAME=FILE` and Python's atom={NAME: FILE} build. Evaluate delegates and
/// renames the outputs (EvaluateBatch too). The wrapped monitor keeps its stream memory in a slot of the new
/// name: two renamed copies of one kind of stateful monitor (two probes with a motion cue, say) would otherwise
/// share the slot their factory named, and each would see every frame of the track twice.
class RenamedMonitor : public Monitor {
 public:
  RenamedMonitor(std::shared_ptr<const Monitor> inner, std::string name)
      : inner_(std::move(inner)), name_(std::move(name)) {}
  std::string name() const override { return name_; }
  MonitorOutput Evaluate(const PreparedFrame& frame, StreamState* state) const noexcept override;
  bool batches() const override { return inner_->batches(); }
  bool reads_estimator_features() const override { return inner_->reads_estimator_features(); }
  std::vector<MonitorOutput> EvaluateBatch(const std::vector<const PreparedFrame*>& frames,
                                           const std::vector<StreamState*>& states) const noexcept override;

 private:
  StreamState* InnerState(StreamState* state) const;

  std::shared_ptr<const Monitor> inner_;
  std::string name_;
};

/// The frames a rule applies to: all, a range of the person's box height, or one domain (Mondrian bins of a
/// calibration, each with its own threshold; see eval/conformal.h). Only run-time-observable features.
struct RuleBin {
  enum class Feature : uint8_t { kAll, kBoxHeightPx, kDomain };
  Feature feature = Feature::kAll;
  /// kBoxHeightPx: the rule applies when min_px <= box height < max_px, box height = 200 · crop.scale px (the
  /// GraphCMR/SPIN box side in original-image pixels). max_px may be +inf. Valid: 0 <= min_px < max_px.
  double min_px = 0.0;
  double max_px = kInf;
  /// kDomain: the rule applies when MonitorSuite::Options::domain equals this (non-empty).
  std::string domain;

  /// Whether a frame with this box height (px; NaN never matches a height bin) in `suite_domain` is in the bin.
  bool Contains(double box_height_px, std::string_view suite_domain) const;
  /// "all frames", "box height [80, 150) px", "domain street".
  std::string Describe() const;
  base::Status Validate() const;
};
/// "all", "box_height_px", "domain". FromString errors: kInvalidArgument naming the text and the accepted names.
std::string_view ToString(RuleBin::Feature feature);
base::StatusOr<RuleBin::Feature> RuleBinFeatureFromString(std::string_view name);

/// A rejection rule: a frame in `bin` is rejected when monitor `monitor`'s badness exceeds `max_badness`.
struct RejectRule {
  /// Name of a monitor of the suite (built-in or extra).
  std::string monitor;
  /// Largest accepted badness (strict: badness > max_badness rejects). Not NaN; -inf rejects every frame of
  /// the bin (a calibration's fallback where the data could not justify a threshold), +inf none.
  double max_badness = 0.0;
  /// A frame this monitor cannot judge (valid = false) is rejected when true. Default true: a safety
  /// filter that cannot check an output should not pass it (calibrated guarantees assume it).
  bool reject_if_invalid = true;
  /// Frames the rule applies to. Default all. When some rule of a suite has a bin other than kAll, a frame
  /// that no rule's bin contains is rejected ("no calibrated rule covers it").
  RuleBin bin;
  /// What the rule promises, in words (from `posewatch calibrate`); appended to the verdict's reason. May be "".
  std::string guarantee;
};

enum class Decision : uint8_t {
  kNoThreshold,  ///< no reject rule configured
  kAccept,
  kReject,
};
std::string_view ToString(Decision decision);

/// Everything the suite says about one frame.
struct FrameVerdict {
  /// One output per monitor, in suite order (built-ins in Options::monitors order, then extra monitors).
  std::vector<MonitorOutput> outputs;
  /// The shared preparation's checks: PreparedFrame::valid() and its reason ("" when valid).
  bool frame_valid = false;
  std::string frame_reason;
  double prepare_ms = 0.0;
  /// Preparation plus all monitors, wall time.
  double total_ms = 0.0;
  Decision decision = Decision::kNoThreshold;
  /// Which rules rejected the frame, e.g. "canny badness 0.91 > 0.8; time invalid (unknown person id ...)",
  /// with each rule's bin and guarantee when it has one; for an accepted frame, the guarantees of the rules
  /// that accepted it ("" when no rule has a guarantee).
  std::string decision_reason;

  /// The output of monitor `name`, or nullptr.
  const MonitorOutput* Find(std::string_view name) const;
};

class MonitorSuite {
 public:
  struct Options {
    /// The body model of the monitored estimator (faces for the silhouette, the "h36m" regressor). Required.
    std::shared_ptr<const body::BodyModel> body_model;
    /// Built-in monitors to run, from kBuiltinMonitorNames, in this order, no duplicates. May be empty (only
    /// extra monitors). Default {"feature", "canny", "time"} ("seg" needs a segmentation source).
    std::vector<std::string> monitors = {"feature", "canny", "time"};
    FramePreparer::Options prepare;
    FeatureMonitor::Options feature;
    CannyMonitor::Options canny;
    TimeMonitor::Options time;
    SegIouMonitor::Options seg;
    MotionMonitor::Options motion;
    /// Where SegIoU's person masks come from; required when "seg" is listed.
    std::shared_ptr<const SegmentationSource> segmentation;
    /// Monitors built elsewhere (ATOM from the learn module, user monitors), run after the built-ins. Names
    /// must be unique across the suite.
    std::vector<std::shared_ptr<const Monitor>> extra_monitors;
    /// Reject rules; empty = every verdict is kNoThreshold. Each must name a monitor of the suite. Several
    /// rules: reject when any rule whose bin contains the frame rejects it.
    std::vector<RejectRule> reject;
    /// The deployment's domain ("studio", "street", ...) for rules binned by domain. Default "": such rules
    /// then apply to no frame.
    std::string domain;
    /// Validates everything except the body model's regressor (checked by Create).
    base::Status Validate() const;
  };

  /// Errors: kInvalidArgument naming the field (unknown or duplicate monitor name, "seg" without a
  /// segmentation source, null body model or extra monitor, reject rule naming no monitor or with a
  /// non-finite threshold, any sub-Options' error, the body model lacking the regressor).
  static base::StatusOr<MonitorSuite> Create(Options options);

  /// Prepares the frame and runs every monitor. `state` may be nullptr (stateful monitors then return
  /// valid = false). Never throws.
  FrameVerdict Evaluate(const Frame& frame, StreamState* state) const noexcept;
  /// As above, also returning the prepared frame in `prepared` (reused buffers; must not be null).
  FrameVerdict Evaluate(const Frame& frame, StreamState* state, PreparedFrame* prepared) const noexcept;

  /// The persons of one image at once: result[i] judges frames[i] with states[i] (one StreamState per person,
  /// e.g. per track; a state may be nullptr). Monitors that batch (Monitor::batches(): ATOM) run once over all
  /// persons; the others run person by person, the persons in parallel on up to `threads` threads (0 =
  /// base::NumThreads()). `prepared` (may be nullptr) receives each person's prepared frame (resized to
  /// frames.size(), buffers reused across calls).
  /// Contract: the same verdicts as calling Evaluate on each person in order (batched monitors agree with their
  /// one-by-one outputs to the tolerance they document, see learn::AtomMonitor), except for times: a person's
  /// total_ms is its preparation plus its own monitors plus its share (time_ms) of each batched monitor. A
  /// non-null state given to two persons makes the call run them one after another through Evaluate. Never
  /// throws: frames and states of different lengths give every person a verdict with frame_valid = false and a
  /// reason.
  std::vector<FrameVerdict> EvaluateBatch(const std::vector<Frame>& frames, const std::vector<StreamState*>& states,
                                          std::vector<PreparedFrame>* prepared = nullptr, int threads = 0) const noexcept;

  /// Monitor names in output order.
  std::vector<std::string> monitor_names() const;
  const std::vector<std::shared_ptr<const Monitor>>& monitors() const { return monitors_; }
  const FramePreparer& preparer() const { return preparer_; }
  const Options& options() const { return options_; }

 private:
  MonitorSuite(Options options, FramePreparer preparer, std::vector<std::shared_ptr<const Monitor>> monitors)
      : options_(std::move(options)), preparer_(std::move(preparer)), monitors_(std::move(monitors)) {}
  void Decide(const Frame& frame, FrameVerdict* verdict) const;
  /// Runs monitors_[m] on a prepared frame, fencing exceptions of extra monitors; the output's name and NaN rule.
  MonitorOutput RunOne(size_t m, const PreparedFrame& prepared, StreamState* state) const noexcept;
  /// EvaluateBatch's first step: per person, in parallel, preparation and the monitors `per_person` (indices of
  /// monitors_). Fills each verdict's frame fields and those outputs; returns each person's time, ms.
  std::vector<double> PrepareAndRunPerPerson(const std::vector<Frame>& frames, const std::vector<StreamState*>& states,
                                             const std::vector<size_t>& per_person,
                                             std::vector<PreparedFrame>* prepared, int threads,
                                             std::vector<FrameVerdict>* verdicts) const;
  /// EvaluateBatch's second step: the batching monitor monitors_[m] once over all persons, fencing exceptions and
  /// a wrong number of outputs; the output's name and NaN rule as RunOne.
  void RunBatched(size_t m, const std::vector<const PreparedFrame*>& prepared, const std::vector<StreamState*>& states,
                  std::vector<FrameVerdict>* verdicts) const;

  Options options_;
  FramePreparer preparer_;
  std::vector<std::shared_ptr<const Monitor>> monitors_;
};

}  // namespace posewatch::monitors
