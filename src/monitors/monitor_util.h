// src/monitors/monitor_util.h — private helpers shared by the built-in monitors (timing, invalid outputs,
// exception fences). Not installed.
#pragma once

#include <chrono>
#include <exception>
#include <string>
#include <utility>

#include "posewatch/monitors/monitor.h"

namespace posewatch::monitors::internal {

/// Wall-clock stopwatch in milliseconds (steady clock).
class Stopwatch {
 public:
  Stopwatch() : start_(std::chrono::steady_clock::now()) {}
  double ElapsedMs() const {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_).count();
  }

 private:
  std::chrono::steady_clock::time_point start_;
};

/// An output that says the monitor could not judge the frame: badness and score NaN, valid = false.
inline MonitorOutput InvalidOutput(const std::string& monitor, std::string reason) {
  MonitorOutput out;
  out.monitor = monitor;
  out.valid = false;
  out.reason = std::move(reason);
  return out;
}

/// Why `frame` lacks what a monitor needs ("" when it has it). `need_image`: crop pixels; `need_silhouette`:
/// a non-empty predicted silhouette (implies mesh and camera); `need_joints`: finite predicted joints;
/// `need_crop`: a usable crop window (for mapping original-image data into the crop).
std::string MissingInputs(const PreparedFrame& frame, bool need_image, bool need_silhouette, bool need_joints,
                          bool need_crop);

/// Runs `body` (returning MonitorOutput) and fences every exception into an invalid output; stamps the
/// monitor name and the elapsed time. The noexcept boundary of every built-in Evaluate.
template <typename Body>
MonitorOutput Fenced(const std::string& monitor, Body&& body) noexcept {
  Stopwatch watch;
  MonitorOutput out;
  try {
    out = body();
  } catch (const std::exception& e) {
    out = InvalidOutput(monitor, std::string("internal error: ") + e.what());
  } catch (...) {
    out = InvalidOutput(monitor, "internal error: unknown exception");
  }
  out.monitor = monitor;
  if (!out.valid) {
    out.badness = kNaN;
    out.score = kNaN;
  }
  out.time_ms = watch.ElapsedMs();
  return out;
}

}  // namespace posewatch::monitors::internal
