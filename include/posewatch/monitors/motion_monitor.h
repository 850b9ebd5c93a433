// posewatch/monitors/motion_monitor.h — MotionM: does the mesh face the way the person walks?
//
// A body turned by ~180° (front and back confused) is the dominant failure of posewatch-hmr, and its silhouette
// is nearly that of the right answer, so no silhouette or edge monitor sees it. Its motion does: pedestrians walk
// forwards. MotionM keeps, per person id, the last `window` boxes of the track, estimates the person's motion in
// the camera's ground directions from them — sideways from the box centre's horizontal velocity, towards or away
// from the camera from the rate of change of the box size (a box that grows approaches) — and compares that
// direction with the direction the predicted mesh faces:
//
//   v_x = (dc_x/dt) / h_px,     v_z = -(d ln h_px / dt) * f_px / h_px        (units: person heights per frame)
//   facing = R_0 * (0, 0, 1)    (the body's forward axis in the camera frame; R_0 = pred_rotmat[0])
//   score = cos(angle between (facing_x, facing_z) and (v_x, v_z)),   badness = (1 - score) / 2  in [0, 1]
//
// with h_px = 200 * scale the box side, slopes fitted by least squares over the window, f_px the focal length
// (Options; default the image width, a ~53° horizontal field of view). A person who barely moves, a track shorter
// than `min_frames` or a mesh facing up or down gives the neutral badness 0.5 (valid, score NaN): the monitor
// cannot tell, so it neither clears nor blames the frame. It only looks back, so it runs online.
//
//   MonitorSuite::Options o;  o.monitors = {"canny", "motion"};
//
// Assumptions (say when they break): a static camera; people move forwards (walking backwards, being carried or
// standing on a moving platform read as a facing error); the box follows the whole person (an occluded or
// truncated box changes size without moving in depth).
//
// Thread-safety: immutable; Evaluate is const and may be called concurrently with distinct StreamStates.
#pragma once

#include <string>

#include "posewatch/base/status.h"
#include "posewatch/monitors/monitor.h"

namespace posewatch::monitors {

/// What the track's motion says about one frame (MotionMonitor::Cue): judged = the track moved fast enough, long
/// enough and the mesh does not face up or down; then cosine = the score above and speed in person heights per
/// frame. Learned monitors read it as an input (learn/probe_model.h).
struct MotionCue {
  bool judged = false;
  double cosine = 0.0;
  double speed = 0.0;
};

class MotionMonitor : public Monitor {
 public:
  struct Options {
    /// Frames of a track the motion is fitted over (the newest included), [2, 1000]. Default 8 (0.8 s at 10 fps:
    /// long enough to average the gait's bounce of the box, short enough to follow a turn).
    int window = 8;
    /// Frames a track needs before it is judged, [2, window]. Default 4.
    int min_frames = 4;
    /// Slowest motion that is judged, person heights per frame, [0, 10]. Default 0.02 (0.3 m/s at 10 fps for a
    /// 1.7 m person: a slow walk; standing sway stays below it).
    double min_speed = 0.02;
    /// Focal length in pixels; 0 = the frame's image width (no image: 1000). Range [0, 1e6].
    double focal_px = 0.0;
    /// Most ids remembered per stream (the least recently seen is forgotten), [1, 1 << 20]. Default 256.
    int max_ids = 256;
    /// Name of the monitor (state slot and CSV prefix). Default "motion".
    std::string name = "motion";
    base::Status Validate() const;
  };
  static base::StatusOr<MotionMonitor> Create(Options options);

  std::string name() const override { return options_.name; }
  /// Needs Frame::pred_rotmat, a usable crop window, a StreamState and a person id >= 0 (else valid = false with
  /// the reason). Predicts no loss.
  MonitorOutput Evaluate(const PreparedFrame& frame, StreamState* state) const noexcept override;
  /// Adds the frame to its track (state slot options().name) and returns the cue. Errors: kInvalidArgument with
  /// Evaluate's reasons (no state, no id, no rotations, invalid crop window).
  base::StatusOr<MotionCue> Cue(const Frame& frame, StreamState* state) const;
  const Options& options() const { return options_; }

 private:
  explicit MotionMonitor(Options options) : options_(std::move(options)) {}
  Options options_;
};

}  // namespace posewatch::monitors
