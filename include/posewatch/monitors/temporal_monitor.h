// posewatch/monitors/temporal_monitor.h — a causal moving average of any monitor's judgement along each track.
//
// A network's errors are mostly steady over a sequence (a body turned the wrong way stays turned), so a monitor's
// per-frame noise averages out along a track while its signal does not. TemporalMonitor wraps a monitor and
// reports, for each frame, the exponential moving average of the wrapped monitor's badness and predicted losses
// over the frames of the same person id seen so far:
//   ema_0 = x_0,   ema_t = alpha * x_t + (1 - alpha) * ema_{t-1}
// It is causal by construction: a frame's value depends only on that frame and the ones before it in the stream
// (online use never waits for the future), and it keeps its per-id memory in the StreamState.
//
//   auto atom = ...;                                              // any std::shared_ptr<const Monitor>
//   auto smoothed = monitors::TemporalMonitor::Create(atom, {});  // name "atom_ema", alpha 0.3
//   MonitorSuite::Options o;  o.extra_monitors = {atom, *smoothed};
//
// Contract: an invalid output of the wrapped monitor is passed on (invalid, its reason) and does not enter the
// average; a frame without a person id (-1) gets the wrapped monitor's own output (nothing to average over);
// `score` is the wrapped monitor's raw score of the frame. At most `max_tracks` ids are remembered per stream
// (the least recently seen is forgotten). A stateful wrapped monitor keeps its memory inside this monitor's slot
// of the StreamState, apart from its own slot, so the same monitor can also run unwrapped in one suite.
//
// Thread-safety: immutable; Evaluate may be called concurrently with distinct states.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/monitors/monitor.h"

namespace posewatch::monitors {

class TemporalMonitor : public Monitor {
 public:
  struct Options {
    /// Weight of the newest frame, (0, 1]. Default 0.3: about the last 3 frames carry half the weight (at 10 fps,
    /// 0.3 s) — short enough to follow a track whose error changes, long enough to average frame noise.
    double alpha = 0.3;
    /// Name of the output; "" = the wrapped monitor's name + "_ema".
    std::string name;
    /// Ids remembered per stream, [1, 1 << 20]. Default 256 (TimeM's).
    int max_tracks = 256;
    base::Status Validate() const;
  };
  /// Errors: kInvalidArgument (null monitor, options).
  static base::StatusOr<std::shared_ptr<const TemporalMonitor>> Create(std::shared_ptr<const Monitor> inner,
                                                                       Options options);

  std::string name() const override { return name_; }
  MonitorOutput Evaluate(const PreparedFrame& frame, StreamState* state) const noexcept override;
  bool batches() const override { return inner_->batches(); }
  bool reads_estimator_features() const override { return inner_->reads_estimator_features(); }
  std::vector<MonitorOutput> EvaluateBatch(const std::vector<const PreparedFrame*>& frames,
                                           const std::vector<StreamState*>& states) const noexcept override;

 private:
  TemporalMonitor(std::shared_ptr<const Monitor> inner, Options options);
  MonitorOutput Smooth(const PreparedFrame& frame, MonitorOutput raw, StreamState* state) const noexcept;
  std::shared_ptr<const Monitor> inner_;
  Options options_;
  std::string name_;
};

}  // namespace posewatch::monitors
