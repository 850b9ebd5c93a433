// posewatch/monitors/monitor.h — the monitor interface: one frame in, one verdict per monitor out.
//
// The online loop has, per frame, the image, the person's crop window and the estimator's output (a `Frame`).
// A shared preparation step (`FramePreparer`) computes once what every monitor reuses: the 224x224 crop (RGB and
// grey), the predicted silhouette in that crop (GraphCMR's camera and coverage rule), the predicted H36M-17 joints
// (pelvis-centred) and validity flags. Each `Monitor` then turns a `PreparedFrame` into a `MonitorOutput`.
//
//   monitors::FramePreparer prep(body::BodyModel::Builtin(), {});
//   monitors::StreamState state;                       // one per camera stream (TimeM's memory)
//   monitors::PreparedFrame pf = prep.Prepare(frame);
//   monitors::MonitorOutput out = canny.Evaluate(pf, &state);
//   if (!out.valid) log(out.reason); else if (out.badness > threshold) drop(frame);
//
// Contract: Evaluate never throws and never aborts. A frame a monitor cannot judge (empty or off-image
// silhouette, NaN or negative camera, image of unexpected size, unknown id) returns valid = false with a reason;
// badness is then NaN.
//
// Thread-safety: Monitor objects are immutable after construction; Evaluate is const and may be called
// concurrently from several threads as long as each thread passes its own StreamState (or nullptr for
// stateless monitors). A StreamState is not thread-safe.
#pragma once

#include <opencv2/core.hpp>

#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/body/rotation.h"
#include "posewatch/geometry/camera.h"
#include "posewatch/geometry/types.h"
#include "posewatch/monitors/edges.h"

namespace posewatch::monitors {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
inline constexpr double kInf = std::numeric_limits<double>::infinity();

/// What the online loop has for one person in one image.
struct Frame {
  /// Full original image, 8-bit BGR (CV_8UC3, as cv::imread gives it) or grey (CV_8UC1). May be empty: monitors
  /// that need pixels then return valid = false.
  cv::Mat image;
  /// The person's crop window in original-image pixels (GraphCMR/SPIN center and scale).
  geometry::CropWindow crop;
  /// The estimator's mesh [V,3], metres, camera frame without translation (GraphCMR `pred_vertices`).
  geometry::Points3f pred_vertices;
  /// The estimator's weak-perspective camera [s, tx, ty] in the 224 crop (raw, sign not enforced).
  geometry::WeakPerspectiveCamera pred_camera;
  /// Optional parametric outputs (GraphCMR `pred_rotmat`, `pred_betas`); TimeM's shape term needs betas.
  std::optional<body::RotationSet> pred_rotmat;
  std::optional<std::vector<float>> pred_betas;
  /// Optional estimator internals (Estimate::features, the predictions file's `pred_features`) for white-box
  /// learned monitors; the others ignore it.
  std::optional<std::vector<float>> pred_features;
  /// Track id of the person (TimeM keeps one history per id); -1 = unknown (TimeM then cannot judge).
  int64_t person_id = -1;
  /// Time of the frame in seconds (monotonic within a stream); NaN = unknown. Frame order is what matters.
  double timestamp_s = kNaN;
  /// Index of the sample in its dataset, -1 online. Precomputed segmentation sources look masks up by it.
  int64_t index = -1;
  /// Image path relative to the dataset root ("" online). Precomputed segmentation sources may use it.
  std::string image_name;
};

/// Per-frame work shared by all monitors, computed once by FramePreparer.
struct PreparedFrame {
  const Frame* frame = nullptr;
  int crop_size = 224;
  cv::Mat crop_rgb;    ///< [crop,crop] CV_8UC3 RGB (empty if the frame has no image)
  cv::Mat crop_grey;   ///< [crop,crop] CV_8UC1
  cv::Mat silhouette;  ///< [crop,crop] CV_8UC1, 255 = covered by the predicted mesh, 0 = not
  /// Predicted H36M-17 joints [17,3] m, pelvis-centred, from the body model's "h36m" regressor.
  geometry::Points3f joints_h36m;
  /// Silhouette area in pixels.
  int64_t silhouette_area = 0;
  /// Canny edges of crop_grey and of the silhouette, when FramePreparer::Options::edges asked for them and the
  /// frame has a crop (edges.canny unset otherwise). CannyM and FeatureM reuse them (see edges.h).
  EdgeImages edges;
  bool has_image = false;        ///< the frame had a usable image
  bool mesh_ok = false;          ///< vertex count matches the body model and all values are finite
  bool camera_ok = false;        ///< camera finite and s > 0
  bool crop_ok = false;          ///< crop window finite, scale > 0, and overlapping the image
  bool silhouette_ok = false;    ///< silhouette not empty
  /// Everything above holds. Monitors that need only part of it check the flags they need.
  bool valid() const { return has_image && mesh_ok && camera_ok && crop_ok && silhouette_ok; }
  /// Why the frame is not fully valid ("" when valid), e.g. "camera scale s=-0.3 <= 0".
  std::string reason;
  double prepare_ms = 0.0;
};

/// The four losses a monitor may predict (NaN = not predicted). Units: IoU in [0,1], errors in mm.
struct PredictedLosses {
  double mask_iou = kNaN;
  double mpjpe_mm = kNaN;
  double rec_mm = kNaN;
  double shape_mm = kNaN;
};

/// One monitor's judgement of one frame.
struct MonitorOutput {
  std::string monitor;         ///< "feature", "canny", "time", "seg", "atom", ...
  double badness = kNaN;       ///< higher = worse; used for ranking and rejection. NaN when !valid.
  double score = kNaN;         ///< the monitor's raw score as the paper defines it (e.g. CannyM overlap fraction)
  PredictedLosses predicted;   ///< losses the monitor predicts, NaN where it does not
  bool valid = false;          ///< false: the monitor could not judge this frame
  std::string reason;          ///< why not valid ("" when valid)
  double time_ms = 0.0;        ///< wall time of Evaluate, excluding shared preparation
};

/// Per-monitor memory of one stream (e.g. TimeM's histories). Monitors subclass it.
class MonitorState {
 public:
  virtual ~MonitorState() = default;
};

/// Memory of one camera stream for all stateful monitors of a suite. Not thread-safe.
class StreamState {
 public:
  /// The state slot of monitor `name`, created by `make` on first use.
  template <typename T, typename Make>
  T& Get(const std::string& name, Make make) {
    auto it = states_.find(name);
    if (it == states_.end()) it = states_.emplace(name, make()).first;
    return static_cast<T&>(*it->second);
  }
  void Reset() { states_.clear(); }

 private:
  std::map<std::string, std::unique_ptr<MonitorState>> states_;
};

class Monitor {
 public:
  virtual ~Monitor() = default;
  /// Short name used in CSV columns: "feature", "canny", "time", "seg", "atom".
  virtual std::string name() const = 0;
  /// Judges one prepared frame. Never throws. `state` may be nullptr for stateless monitors; a stateful
  /// monitor given nullptr returns valid = false.
  virtual MonitorOutput Evaluate(const PreparedFrame& frame, StreamState* state) const noexcept = 0;

  /// Whether EvaluateBatch does better than Evaluate in a loop (ATOM: one batch-N forward pass instead of N
  /// batch-1 passes). MonitorSuite::EvaluateBatch runs such a monitor once per image over all its persons and
  /// every other monitor person by person. Default false.
  virtual bool batches() const { return false; }
  /// Whether the monitor reads the estimator's internals (Frame::pred_features: a white-box probe), so that an
  /// online loop asks its estimator to compute them (for posewatch-hmr they double its work). Default false.
  virtual bool reads_estimator_features() const { return false; }
  /// Judges the persons of one image at once: result[i] judges frames[i] with states[i] (frames and states of
  /// equal length; a state may be nullptr; non-null states distinct). Contract: the same outputs as Evaluate on
  /// each person in order, up to floating-point reassociation that the overriding monitor documents; time_ms of
  /// each output is its share of the batch. Never throws (an output that cannot be made is invalid with a
  /// reason). Default: Evaluate in a loop.
  virtual std::vector<MonitorOutput> EvaluateBatch(const std::vector<const PreparedFrame*>& frames,
                                                   const std::vector<StreamState*>& states) const noexcept;
};

}  // namespace posewatch::monitors
