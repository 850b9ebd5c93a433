// posewatch/monitors/time_monitor.h — TimeM: shape and pose consistency of one person over time (paper §III-D).
//
// For each person id, TimeM remembers a running average of the predicted shape (betas) and the last h
// predicted H36M-17 joint sets. A new frame of that id scores
//
//   L_sc = ||beta_t - beta_avg||^2                                        (paper eq. shapeScore)
//   L_pc = min_{i=1..h'} (J_{t-i} - J_t)^T W (J_{t-i} - J_t)               (paper eq. poseScore)
//   score = shape_weight * L_sc + pose_weight * L_pc,     badness = score
//
// where h' = min(h, frames of this id remembered so far). The paper writes the minimum over 0 <= i <= h,
// but i = 0 compares J_t with itself and would always give 0, so the minimum starts at i = 1. "t - i" counts
// the frames of this id in arrival order: frames of other ids in between and skipped frame numbers do not
// matter. The first sighting of an id (or the first after it was evicted) scores 0 (paper) and is valid.
//
//   monitors::TimeMonitor time({});
//   monitors::StreamState stream;                     // one per camera stream
//   for (...) out = time.Evaluate(prepared_frame, &stream);
//
// Memory is bounded: at most `max_ids` ids per stream (the least recently seen id is evicted to make room)
// and an id not seen for `max_idle_frames` frames of the stream is forgotten. Ids may arrive interleaved, in
// any order, and skip frames.
//
// Thread-safety: TimeMonitor is immutable; Evaluate is const and may be called concurrently with distinct
// StreamStates. A StreamState must not be used by two threads at once.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/monitors/monitor.h"

namespace posewatch::monitors {

/// How the per-id average shape is updated after each frame.
enum class ShapeAverage : uint8_t {
  /// beta_avg <- (beta_t + beta_avg) / 2 — the paper's wording ("averaging the new detection body shape
  /// with the current average"): an exponential average with weight 1/2 on the newest frame.
  kPaperHalf,
  /// beta_avg <- mean of all frames of the id so far (cumulative mean).
  kCumulativeMean,
};
std::string_view ToString(ShapeAverage mode);
/// Parses "paper_half" / "cumulative_mean". Errors: kInvalidArgument naming the accepted values.
base::StatusOr<ShapeAverage> ShapeAverageFromString(std::string_view name);

/// Kinematic distance (edges of the H36M-17 skeleton) of each H36M joint from the pelvis:
/// pelvis 0; hips and spine 1; knees and thorax 2; ankles, neck/nose and shoulders 3; head and elbows 4;
/// wrists 5. The skeleton is pelvis-{hips, spine}, hip-knee-ankle, spine-thorax-neck-head,
/// thorax-shoulder-elbow-wrist.
std::array<int, 17> H36mHopsFromPelvis();

/// TimeM's default pose weights W (diagonal, one weight per H36M-17 joint, shared by x, y, z):
/// w_j = 1 / (1 + d_j) with d_j = H36mHopsFromPelvis()[j]. So pelvis 1, hips/spine 1/2, knees/thorax 1/3,
/// ankles/neck/shoulders 1/4, head/elbows 1/5, wrists 1/6: distal joints, which move fastest, count least
/// (the paper: "an elbow cannot move as quickly as a hand"; it gives no formula). Joints are
/// pelvis-centred, so the pelvis term is always 0 whatever its weight.
std::array<double, 17> DefaultTimeJointWeights();

class TimeMonitor : public Monitor {
 public:
  struct Options {
    /// History length h (frames of the same id compared against). Default 5. Range [1, 1000].
    /// The paper does not give h; 5 frames (~0.17 s at 30 fps) lets one bad frame be skipped over.
    int history = 5;
    /// Shape average update rule. Default kPaperHalf (the paper's wording).
    ShapeAverage shape_average = ShapeAverage::kPaperHalf;
    /// Per-joint weights W for the 17 H36M joints, >= 0 and finite. Default DefaultTimeJointWeights().
    std::array<double, 17> joint_weights = DefaultTimeJointWeights();
    /// Multiplies the joints before the pose term: 1 = metres (the estimator's unit, so L_pc is in m^2),
    /// 1000 = millimetres. Default 1 (the paper states no unit). Range (0, 1e6].
    double joint_scale = 1.0;
    /// Weight of L_sc in the score. Default 1 (the paper's plain sum). Range [0, 1e9].
    double shape_weight = 1.0;
    /// Weight of L_pc in the score. Default 1 (the paper's plain sum). Range [0, 1e9].
    double pose_weight = 1.0;
    /// Without pred_betas: true = the frame is not judged (valid = false, state untouched); false = the
    /// shape term is taken as 0. Default true: the score is the paper's sum only when both terms exist.
    bool require_betas = true;
    /// Most ids remembered per stream; a new id beyond this evicts the least recently seen id. Default 256.
    /// Range [1, 1e6].
    int max_ids = 256;
    /// An id not seen during this many frames of the stream (Evaluate calls on the same StreamState, any id)
    /// is forgotten; its next frame is a first sighting. 0 = never by idleness. Default 300 (10 s at 30 fps).
    int64_t max_idle_frames = 300;
    /// Name of the monitor (state slot and CSV prefix). Default "time".
    std::string name = "time";

    base::Status Validate() const;
  };

  /// Throws std::invalid_argument when options.Validate() fails; use Create for a Status.
  explicit TimeMonitor(Options options);
  static base::StatusOr<TimeMonitor> Create(Options options);

  std::string name() const override { return options_.name; }
  /// Needs frame.joints_h36m (mesh_ok) and, unless require_betas is false, finite pred_betas of a constant
  /// length per id; needs a StreamState and a person_id >= 0. Invalid frames leave the state untouched.
  /// score = badness = the weighted sum above (>= 0); predicts no loss.
  MonitorOutput Evaluate(const PreparedFrame& frame, StreamState* state) const noexcept override;

  /// The pose term between two joint sets [17,3] (after joint_scale): sum_j w_j |a_j - b_j|^2.
  double PoseDistance(const geometry::Points3f& a, const geometry::Points3f& b) const;

  /// Number of ids remembered in `state` (0 when the state has no TimeM slot yet). For tests and monitoring.
  size_t TrackedIds(StreamState& state) const;

  const Options& options() const { return options_; }

 private:
  Options options_;
};

}  // namespace posewatch::monitors
