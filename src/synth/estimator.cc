#include "posewatch/synth/estimator.h"

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <utility>
#include <cmath>
#include <limits>

#include "posewatch/body/joint_sets.h"

namespace posewatch::synth {
namespace {

using body::kPi;

// How strongly each SMPL joint's local rotation is perturbed (distal joints more; GraphCMR's per-joint errors
// grow along the kinematic chain). Index = SMPL joint; 0 (global) uses global_rotation_sigma_rad.
constexpr std::array<double, 24> kDistalWeight = {0.0, 0.8, 0.8, 0.5, 1.0, 1.0, 0.4, 1.2, 1.2, 0.4, 0.6, 0.6,
                                                  0.6, 0.5, 0.5, 0.8, 0.9, 0.9, 1.2, 1.2, 1.3, 1.3, 0.8, 0.8};

// Left/right pairs of the SMPL tree.
constexpr std::array<std::array<int, 2>, 4> kLegPairs = {{{1, 2}, {4, 5}, {7, 8}, {10, 11}}};
constexpr std::array<std::array<int, 2>, 5> kArmPairs = {{{13, 14}, {16, 17}, {18, 19}, {20, 21}, {22, 23}}};

Eigen::Matrix3d Exp(const Eigen::Vector3d& w) { return body::AxisAngleToMatrix(w); }

Eigen::Vector3d NormalVec(base::Rng& rng) { return Eigen::Vector3d(rng.Normal(), rng.Normal(), rng.Normal()); }

// Rotation taking unit vector a to unit vector b (shortest arc).
Eigen::Matrix3d RotationBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d axis = a.cross(b);
  const double s = axis.norm(), c = a.dot(b);
  if (s < 1e-9) return Eigen::Matrix3d::Identity();  // parallel (anti-parallel cannot arise: z mirror keeps x,y)
  return Exp(axis / s * std::atan2(s, c));
}

struct Burst {
  FailureMode mode = FailureMode::kNone;
  int remaining = 0;
  // Parameters kept for the burst's duration.
  double yaw = kPi;
  int swap = 0;      // 0 legs, 1 arms, 2 both
  int limb = 1;      // depth_flip: 1/2 hips, 16/17 shoulders
  double blend = 1.0;
  double scale_log = 0.0;
  Eigen::Vector2d shift = Eigen::Vector2d::Zero();
  std::vector<double> beta_offset;
};

class SimState : public EstimatorState {
 public:
  double sequence_multiplier = 1.0;
  bool started = false;
  std::array<Eigen::Vector3d, 24> rot_ar{};
  std::vector<double> beta_ar;
  Eigen::Vector3d cam_ar = Eigen::Vector3d::Zero();
  Burst burst;
  FailureMode last_mode = FailureMode::kNone;  // mode of the previous burst in this sequence
};

// One AR(1) step of a unit-variance process.
double ArStep(double x, double rho, base::Rng& rng) { return rho * x + std::sqrt(1.0 - rho * rho) * rng.Normal(); }

}  // namespace

std::string_view ToString(FailureMode mode) {
  switch (mode) {
    case FailureMode::kNone: return "none";
    case FailureMode::kFlipYaw: return "flip_yaw";
    case FailureMode::kLimbSwap: return "limb_swap";
    case FailureMode::kDepthFlip: return "depth_flip";
    case FailureMode::kMeanPose: return "mean_pose";
    case FailureMode::kMisalign: return "misalign";
    case FailureMode::kWrongShape: return "wrong_shape";
  }
  return "unknown";
}

base::StatusOr<FailureMode> FailureModeFromString(std::string_view name) {
  for (int i = 0; i < kNumFailureModes; ++i) {
    const auto m = static_cast<FailureMode>(i);
    if (name == ToString(m)) return m;
  }
  return base::InvalidArgumentError("unknown failure mode '" + std::string(name) +
                                    "'; expected one of none, flip_yaw, limb_swap, depth_flip, mean_pose, misalign, "
                                    "wrong_shape");
}

// Long on purpose: one check a field, in the order of the fields, so that a new field's range is added (and
// found) on one line of its own; split into groups it would read no better.
base::Status SimGraphCmrOptions::Validate() const {
  auto check = [](const char* name, double v, double lo, double hi, bool lo_open) -> base::Status {
    const bool ok = (lo_open ? v > lo : v >= lo) && v <= hi && std::isfinite(v);
    if (!ok) {
      return base::InvalidArgumentError(std::string("SimGraphCmrOptions.") + name + ": expected a value in " +
                                        (lo_open ? "(" : "[") + std::to_string(lo) + ", " + std::to_string(hi) +
                                        "], found " + std::to_string(v));
    }
    return base::Status::Ok();
  };
  const double big = 1e6;
  POSEWATCH_RETURN_IF_ERROR(check("reference_height_px", reference_height_px, 0.0, big, true));
  POSEWATCH_RETURN_IF_ERROR(check("weight_small", weight_small, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("weight_occlusion", weight_occlusion, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("weight_truncation", weight_truncation, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("reference_contrast", reference_contrast, 0.0, 1.0, true));
  POSEWATCH_RETURN_IF_ERROR(check("weight_contrast", weight_contrast, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("weight_clutter", weight_clutter, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("weight_blur", weight_blur, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("weight_atypicality", weight_atypicality, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("error_growth", error_growth, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("sequence_sigma", sequence_sigma, 0.0, 3.0, false));
  POSEWATCH_RETURN_IF_ERROR(check("joint_rotation_sigma_rad", joint_rotation_sigma_rad, 0.0, kPi, false));
  POSEWATCH_RETURN_IF_ERROR(check("global_rotation_sigma_rad", global_rotation_sigma_rad, 0.0, kPi, false));
  POSEWATCH_RETURN_IF_ERROR(check("betas_sigma", betas_sigma, 0.0, 10.0, false));
  POSEWATCH_RETURN_IF_ERROR(check("camera_scale_sigma", camera_scale_sigma, 0.0, 2.0, false));
  POSEWATCH_RETURN_IF_ERROR(check("camera_translation_sigma_m", camera_translation_sigma_m, 0.0, 2.0, false));
  POSEWATCH_RETURN_IF_ERROR(check("vertex_noise_m", vertex_noise_m, 0.0, 0.5, false));
  POSEWATCH_RETURN_IF_ERROR(check("temporal_correlation", temporal_correlation, 0.0, 0.999, false));
  POSEWATCH_RETURN_IF_ERROR(check("correlated_fraction", correlated_fraction, 0.0, 1.0, false));
  POSEWATCH_RETURN_IF_ERROR(check("failure_base_rate", failure_base_rate, 0.0, 1.0, false));
  POSEWATCH_RETURN_IF_ERROR(check("failure_growth", failure_growth, 0.0, 20.0, false));
  POSEWATCH_RETURN_IF_ERROR(check("max_hazard", max_hazard, 0.0, 1.0, false));
  POSEWATCH_RETURN_IF_ERROR(check("mean_burst_frames", mean_burst_frames, 1.0, 1000.0, false));
  POSEWATCH_RETURN_IF_ERROR(check("mode_persistence", mode_persistence, 0.0, 1.0, false));
  POSEWATCH_RETURN_IF_ERROR(check("flip_yaw_weight", flip_yaw_weight, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("flip_yaw_weight_small", flip_yaw_weight_small, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("flip_yaw_weight_contrast", flip_yaw_weight_contrast, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("limb_swap_weight", limb_swap_weight, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("limb_swap_weight_atypicality", limb_swap_weight_atypicality, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("limb_swap_weight_small", limb_swap_weight_small, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("depth_flip_weight", depth_flip_weight, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("depth_flip_weight_atypicality", depth_flip_weight_atypicality, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("mean_pose_weight", mean_pose_weight, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("mean_pose_weight_occlusion", mean_pose_weight_occlusion, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("mean_pose_weight_truncation", mean_pose_weight_truncation, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("mean_pose_weight_blur", mean_pose_weight_blur, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("misalign_weight", misalign_weight, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("misalign_weight_truncation", misalign_weight_truncation, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("misalign_weight_clutter", misalign_weight_clutter, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("misalign_weight_occlusion", misalign_weight_occlusion, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("wrong_shape_weight", wrong_shape_weight, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("wrong_shape_weight_occlusion", wrong_shape_weight_occlusion, 0.0, big, false));
  POSEWATCH_RETURN_IF_ERROR(check("wrong_shape_weight_small", wrong_shape_weight_small, 0.0, big, false));
  if (!(flip_yaw_weight + limb_swap_weight + depth_flip_weight + mean_pose_weight + misalign_weight +
        wrong_shape_weight > 0.0)) {
    return base::InvalidArgumentError(
        "SimGraphCmrOptions: the base failure-mode weights (flip_yaw_weight, limb_swap_weight, depth_flip_weight, "
        "mean_pose_weight, misalign_weight, wrong_shape_weight) are all 0; at least one must be > 0");
  }
  if (max_burst_frames < 1) {
    return base::InvalidArgumentError("SimGraphCmrOptions.max_burst_frames: expected >= 1, found " +
                                      std::to_string(max_burst_frames));
  }
  POSEWATCH_RETURN_IF_ERROR(check("flip_yaw_sigma_rad", flip_yaw_sigma_rad, 0.0, kPi, false));
  POSEWATCH_RETURN_IF_ERROR(check("flip_yaw_jitter_rad", flip_yaw_jitter_rad, 0.0, kPi, false));
  POSEWATCH_RETURN_IF_ERROR(check("limb_swap_legs_probability", limb_swap_legs_probability, 0.0, 1.0, false));
  POSEWATCH_RETURN_IF_ERROR(check("limb_swap_arms_probability", limb_swap_arms_probability, 0.0, 1.0, false));
  POSEWATCH_RETURN_IF_ERROR(check("mean_pose_min_blend", mean_pose_min_blend, 0.0, 1.0, false));
  POSEWATCH_RETURN_IF_ERROR(check("mean_pose_max_blend", mean_pose_max_blend, mean_pose_min_blend, 1.0, false));
  POSEWATCH_RETURN_IF_ERROR(check("misalign_scale_probability", misalign_scale_probability, 0.0, 1.0, false));
  POSEWATCH_RETURN_IF_ERROR(check("misalign_min_log_scale", misalign_min_log_scale, 0.0, 2.0, false));
  POSEWATCH_RETURN_IF_ERROR(
      check("misalign_max_log_scale", misalign_max_log_scale, misalign_min_log_scale, 2.0, false));
  POSEWATCH_RETURN_IF_ERROR(check("misalign_shift_probability", misalign_shift_probability, 0.0, 1.0, false));
  POSEWATCH_RETURN_IF_ERROR(check("misalign_min_shift_m", misalign_min_shift_m, 0.0, 2.0, false));
  POSEWATCH_RETURN_IF_ERROR(check("misalign_max_shift_m", misalign_max_shift_m, misalign_min_shift_m, 2.0, false));
  POSEWATCH_RETURN_IF_ERROR(check("wrong_shape_min_beta_offset", wrong_shape_min_beta_offset, 0.0, 5.0, false));
  POSEWATCH_RETURN_IF_ERROR(
      check("wrong_shape_max_beta_offset", wrong_shape_max_beta_offset, wrong_shape_min_beta_offset, 5.0, false));
  if (camera_fit_stride < 1) {
    return base::InvalidArgumentError("SimGraphCmrOptions.camera_fit_stride: expected >= 1, found " +
                                      std::to_string(camera_fit_stride));
  }
  return base::Status::Ok();
}

namespace {

// The double fields of SimGraphCmrOptions by name (declaration order); the int fields are max_burst_frames and
// camera_fit_stride.
const std::vector<std::pair<const char*, double SimGraphCmrOptions::*>>& DoubleFields() {
  static const std::vector<std::pair<const char*, double SimGraphCmrOptions::*>> kFields = {
      {"reference_height_px", &SimGraphCmrOptions::reference_height_px},
      {"weight_small", &SimGraphCmrOptions::weight_small},
      {"weight_occlusion", &SimGraphCmrOptions::weight_occlusion},
      {"weight_truncation", &SimGraphCmrOptions::weight_truncation},
      {"reference_contrast", &SimGraphCmrOptions::reference_contrast},
      {"weight_contrast", &SimGraphCmrOptions::weight_contrast},
      {"weight_clutter", &SimGraphCmrOptions::weight_clutter},
      {"weight_blur", &SimGraphCmrOptions::weight_blur},
      {"weight_atypicality", &SimGraphCmrOptions::weight_atypicality},
      {"error_growth", &SimGraphCmrOptions::error_growth},
      {"sequence_sigma", &SimGraphCmrOptions::sequence_sigma},
      {"joint_rotation_sigma_rad", &SimGraphCmrOptions::joint_rotation_sigma_rad},
      {"global_rotation_sigma_rad", &SimGraphCmrOptions::global_rotation_sigma_rad},
      {"betas_sigma", &SimGraphCmrOptions::betas_sigma},
      {"camera_scale_sigma", &SimGraphCmrOptions::camera_scale_sigma},
      {"camera_translation_sigma_m", &SimGraphCmrOptions::camera_translation_sigma_m},
      {"vertex_noise_m", &SimGraphCmrOptions::vertex_noise_m},
      {"temporal_correlation", &SimGraphCmrOptions::temporal_correlation},
      {"correlated_fraction", &SimGraphCmrOptions::correlated_fraction},
      {"failure_base_rate", &SimGraphCmrOptions::failure_base_rate},
      {"failure_growth", &SimGraphCmrOptions::failure_growth},
      {"max_hazard", &SimGraphCmrOptions::max_hazard},
      {"mean_burst_frames", &SimGraphCmrOptions::mean_burst_frames},
      {"mode_persistence", &SimGraphCmrOptions::mode_persistence},
      {"flip_yaw_weight", &SimGraphCmrOptions::flip_yaw_weight},
      {"flip_yaw_weight_small", &SimGraphCmrOptions::flip_yaw_weight_small},
      {"flip_yaw_weight_contrast", &SimGraphCmrOptions::flip_yaw_weight_contrast},
      {"limb_swap_weight", &SimGraphCmrOptions::limb_swap_weight},
      {"limb_swap_weight_atypicality", &SimGraphCmrOptions::limb_swap_weight_atypicality},
      {"limb_swap_weight_small", &SimGraphCmrOptions::limb_swap_weight_small},
      {"depth_flip_weight", &SimGraphCmrOptions::depth_flip_weight},
      {"depth_flip_weight_atypicality", &SimGraphCmrOptions::depth_flip_weight_atypicality},
      {"mean_pose_weight", &SimGraphCmrOptions::mean_pose_weight},
      {"mean_pose_weight_occlusion", &SimGraphCmrOptions::mean_pose_weight_occlusion},
      {"mean_pose_weight_truncation", &SimGraphCmrOptions::mean_pose_weight_truncation},
      {"mean_pose_weight_blur", &SimGraphCmrOptions::mean_pose_weight_blur},
      {"misalign_weight", &SimGraphCmrOptions::misalign_weight},
      {"misalign_weight_truncation", &SimGraphCmrOptions::misalign_weight_truncation},
      {"misalign_weight_clutter", &SimGraphCmrOptions::misalign_weight_clutter},
      {"misalign_weight_occlusion", &SimGraphCmrOptions::misalign_weight_occlusion},
      {"wrong_shape_weight", &SimGraphCmrOptions::wrong_shape_weight},
      {"wrong_shape_weight_occlusion", &SimGraphCmrOptions::wrong_shape_weight_occlusion},
      {"wrong_shape_weight_small", &SimGraphCmrOptions::wrong_shape_weight_small},
      {"flip_yaw_sigma_rad", &SimGraphCmrOptions::flip_yaw_sigma_rad},
      {"flip_yaw_jitter_rad", &SimGraphCmrOptions::flip_yaw_jitter_rad},
      {"limb_swap_legs_probability", &SimGraphCmrOptions::limb_swap_legs_probability},
      {"limb_swap_arms_probability", &SimGraphCmrOptions::limb_swap_arms_probability},
      {"mean_pose_min_blend", &SimGraphCmrOptions::mean_pose_min_blend},
      {"mean_pose_max_blend", &SimGraphCmrOptions::mean_pose_max_blend},
      {"misalign_scale_probability", &SimGraphCmrOptions::misalign_scale_probability},
      {"misalign_min_log_scale", &SimGraphCmrOptions::misalign_min_log_scale},
      {"misalign_max_log_scale", &SimGraphCmrOptions::misalign_max_log_scale},
      {"misalign_shift_probability", &SimGraphCmrOptions::misalign_shift_probability},
      {"misalign_min_shift_m", &SimGraphCmrOptions::misalign_min_shift_m},
      {"misalign_max_shift_m", &SimGraphCmrOptions::misalign_max_shift_m},
      {"wrong_shape_min_beta_offset", &SimGraphCmrOptions::wrong_shape_min_beta_offset},
      {"wrong_shape_max_beta_offset", &SimGraphCmrOptions::wrong_shape_max_beta_offset},
  };
  return kFields;
}

}  // namespace

std::vector<std::string> SimGraphCmrOptions::FieldNames() {
  std::vector<std::string> names;
  for (const auto& [name, member] : DoubleFields()) names.emplace_back(name);
  names.emplace_back("max_burst_frames");
  names.emplace_back("camera_fit_stride");
  names.emplace_back("forced_failure");
  return names;
}

base::Status SimGraphCmrOptions::Set(std::string_view assignment) {
  const std::string a(assignment);
  const size_t eq = a.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == a.size()) {
    return base::InvalidArgumentError("estimator option '" + a + "': expected NAME=VALUE");
  }
  const std::string name = a.substr(0, eq), value = a.substr(eq + 1);
  auto parse = [&](double* out) -> base::Status {
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(value.c_str(), &end);
    if (end == value.c_str() || *end != '\0' || errno == ERANGE || !std::isfinite(v)) {
      return base::InvalidArgumentError("estimator option '" + a + "': expected a finite number for " + name +
                                        ", found '" + value + "'");
    }
    *out = v;
    return base::Status::Ok();
  };
  for (const auto& [field, member] : DoubleFields()) {
    if (name == field) return parse(&(this->*member));
  }
  for (auto [field, member] : {std::pair<const char*, int SimGraphCmrOptions::*>{"max_burst_frames",
                                                                                &SimGraphCmrOptions::max_burst_frames},
                                {"camera_fit_stride", &SimGraphCmrOptions::camera_fit_stride}}) {
    if (name != field) continue;
    double v = 0;
    POSEWATCH_RETURN_IF_ERROR(parse(&v));
    if (v != std::floor(v) || v < 1 || v > 1e6) {
      return base::InvalidArgumentError("estimator option '" + a + "': expected an integer >= 1 for " + name);
    }
    this->*member = static_cast<int>(v);
    return base::Status::Ok();
  }
  if (name == "forced_failure") {
    if (value == "unset") {
      forced_failure.reset();
      return base::Status::Ok();
    }
    base::StatusOr<FailureMode> mode = FailureModeFromString(value);
    if (!mode.ok()) return base::InvalidArgumentError("estimator option '" + a + "': " + mode.status().message());
    forced_failure = *mode;
    return base::Status::Ok();
  }
  std::string known;
  for (const std::string& n : FieldNames()) known += (known.empty() ? "" : ", ") + n;
  return base::InvalidArgumentError("estimator option '" + a + "': unknown name '" + name + "'; known: " + known);
}

base::StatusOr<std::unique_ptr<SimGraphCmr>> SimGraphCmr::Create(const body::BodyModel& model,
                                                                  const SimGraphCmrOptions& options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  return std::unique_ptr<SimGraphCmr>(new SimGraphCmr(model, options));
}

double SimGraphCmr::Difficulty(const HiddenFactors& f) const {
  const SimGraphCmrOptions& o = options_;
  const double h = std::max(1.0, f.height_px);
  double d = o.weight_small * std::max(0.0, std::log(o.reference_height_px / h));
  d += o.weight_occlusion * f.occlusion + o.weight_truncation * f.truncation;
  d += o.weight_contrast * std::max(0.0, 1.0 - f.contrast / o.reference_contrast);
  d += o.weight_clutter * f.clutter;
  d += o.weight_blur * f.blur_px * 100.0 / h;
  d += o.weight_atypicality * f.atypicality;
  return std::max(0.0, d);
}

std::unique_ptr<EstimatorState> SimGraphCmr::NewSequence(base::Rng& rng) const {
  auto s = std::make_unique<SimState>();
  s->sequence_multiplier = std::exp(rng.Normal(0.0, options_.sequence_sigma));
  s->beta_ar.assign(static_cast<size_t>(model_->num_betas()), 0.0);
  return s;
}

namespace {

// How one frame's continuous errors are scaled: every error grows with m = 1 + error_growth * D, and a unit
// error mixes the correlated (AR) part and fresh noise with weights wc, wi (wc^2 + wi^2 = 1).
struct ErrorMix {
  double m = 1.0;
  double wc = 0.0;
  double wi = 1.0;
};

// Advances the sequence's temporal error processes by one frame (stationary start on the first frame).
void AdvanceTemporalErrors(double rho, SimState* state, base::Rng& rng) {
  if (!state->started) {
    for (auto& v : state->rot_ar) v = NormalVec(rng);
    for (double& b : state->beta_ar) b = rng.Normal();
    state->cam_ar = NormalVec(rng);
    state->started = true;
    return;
  }
  for (auto& v : state->rot_ar)
    for (int k = 0; k < 3; ++k) v[k] = ArStep(v[k], rho, rng);
  for (double& b : state->beta_ar) b = ArStep(b, rho, rng);
  for (int k = 0; k < 3; ++k) state->cam_ar[k] = ArStep(state->cam_ar[k], rho, rng);
}

// The weights of the six failure modes (kFlipYaw .. kWrongShape) for a frame's factors; the formulas of
// SimGraphCmrOptions' failure-mode weights.
std::array<double, 6> ModeWeights(const SimGraphCmrOptions& o, const HiddenFactors& f) {
  const double small = std::max(0.0, std::log(o.reference_height_px / std::max(1.0, f.height_px)));
  const double low_contrast = std::max(0.0, 1.0 - f.contrast / o.reference_contrast);
  const double blur_rel = f.blur_px * 100.0 / std::max(1.0, f.height_px);
  return {
      o.flip_yaw_weight + o.flip_yaw_weight_small * small + o.flip_yaw_weight_contrast * low_contrast,
      o.limb_swap_weight + o.limb_swap_weight_atypicality * f.atypicality + o.limb_swap_weight_small * small,
      o.depth_flip_weight + o.depth_flip_weight_atypicality * f.atypicality,
      o.mean_pose_weight + o.mean_pose_weight_occlusion * f.occlusion + o.mean_pose_weight_truncation * f.truncation +
          o.mean_pose_weight_blur * blur_rel,
      o.misalign_weight + o.misalign_weight_truncation * f.truncation + o.misalign_weight_clutter * f.clutter +
          o.misalign_weight_occlusion * f.occlusion,
      o.wrong_shape_weight + o.wrong_shape_weight_occlusion * f.occlusion + o.wrong_shape_weight_small * small,
  };
}

// A mode drawn with probability proportional to its weight (one uniform draw).
FailureMode DrawMode(const std::array<double, 6>& w, base::Rng& rng) {
  double total = 0.0;
  for (double x : w) total += x;
  double u = rng.Uniform() * total;
  int k = 0;
  while (k < 5 && u >= w[static_cast<size_t>(k)]) u -= w[static_cast<size_t>(k++)];
  return static_cast<FailureMode>(k + 1);
}

// The length and the parameters of a new burst. Every parameter is drawn whatever the mode, so that a
// sequence's later random draws do not depend on which mode it drew.
void DrawBurstShape(const SimGraphCmrOptions& o, int nb, Burst* burst, base::Rng& rng) {
  // Length 1 + Geometric with mean mean_burst_frames, at most max_burst_frames.
  const double p_end = 1.0 / o.mean_burst_frames;
  int len = 1;
  while (len < o.max_burst_frames && !rng.Bernoulli(p_end)) ++len;
  burst->remaining = len - 1;
  burst->yaw = kPi + rng.Normal(0.0, o.flip_yaw_sigma_rad);
  burst->swap = rng.Bernoulli(o.limb_swap_legs_probability) ? 0 : (rng.Bernoulli(o.limb_swap_arms_probability) ? 1 : 2);
  burst->blend = rng.Uniform(o.mean_pose_min_blend, o.mean_pose_max_blend);
  burst->scale_log = (rng.Bernoulli(0.5) ? 1.0 : -1.0) * rng.Uniform(o.misalign_min_log_scale, o.misalign_max_log_scale) *
                     (rng.Bernoulli(o.misalign_scale_probability) ? 1.0 : 0.0);
  const double ang = rng.Uniform(0.0, 2 * kPi), mag = rng.Uniform(o.misalign_min_shift_m, o.misalign_max_shift_m);
  burst->shift = burst->scale_log == 0.0 || rng.Bernoulli(o.misalign_shift_probability)
                     ? Eigen::Vector2d(mag * std::cos(ang), mag * std::sin(ang))
                     : Eigen::Vector2d::Zero();
  burst->beta_offset.assign(static_cast<size_t>(nb), 0.0);
  const int changed = static_cast<int>(rng.UniformInt(1, 3));
  for (int c = 0; c < changed && nb > 0; ++c) {
    const int idx = c == 0 ? static_cast<int>(rng.UniformInt(static_cast<uint64_t>(std::min(nb, 2))))
                           : static_cast<int>(rng.UniformInt(static_cast<uint64_t>(nb)));
    burst->beta_offset[static_cast<size_t>(idx)] +=
        (rng.Bernoulli(0.5) ? 1.0 : -1.0) * rng.Uniform(o.wrong_shape_min_beta_offset, o.wrong_shape_max_beta_offset);
  }
  burst->limb = -1;  // depth_flip: chosen on the burst's first frame (the limb with the most depth)
}

// Continues the running burst, or ends it and perhaps starts a new one (hazard, mode, persistence, shape).
void UpdateBurst(const SimGraphCmrOptions& o, const HiddenFactors& f, double difficulty, int nb, SimState* state,
                 base::Rng& rng) {
  Burst& burst = state->burst;
  const bool forced = o.forced_failure.has_value();
  if (burst.remaining > 0 && !forced) {
    --burst.remaining;
    return;
  }
  burst.mode = FailureMode::kNone;
  const double hazard = std::min(o.max_hazard, o.failure_base_rate * std::exp(o.failure_growth * difficulty));
  if (!(forced ? *o.forced_failure != FailureMode::kNone : rng.Bernoulli(hazard))) return;
  const FailureMode drawn = DrawMode(ModeWeights(o, f), rng);
  burst.mode = forced ? *o.forced_failure : drawn;
  if (!forced && state->last_mode != FailureMode::kNone && rng.Bernoulli(o.mode_persistence)) {
    burst.mode = state->last_mode;
  }
  state->last_mode = burst.mode;
  DrawBurstShape(o, nb, &burst, rng);
}

// The continuous errors: per-joint and global rotation noise, shape noise.
void AddContinuousErrors(const SimGraphCmrOptions& o, const ErrorMix& mix, const SimState& state,
                         body::RotationSet* rot, std::vector<float>* betas, base::Rng& rng) {
  for (int j = 0; j < 24; ++j) {
    const double sigma =
        (j == 0 ? o.global_rotation_sigma_rad : o.joint_rotation_sigma_rad * kDistalWeight[static_cast<size_t>(j)]) *
        mix.m;
    const Eigen::Vector3d e = sigma * (mix.wc * state.rot_ar[static_cast<size_t>(j)] + mix.wi * NormalVec(rng));
    (*rot)[static_cast<size_t>(j)] = (Exp(e) * (*rot)[static_cast<size_t>(j)].cast<double>()).cast<float>();
  }
  for (size_t k = 0; k < betas->size(); ++k) {
    (*betas)[k] += static_cast<float>(o.betas_sigma * mix.m * (mix.wc * state.beta_ar[k] + mix.wi * rng.Normal()));
  }
}

// limb_swap: exchanges the left and right joints of each pair, mirrored about the body's sagittal plane.
template <size_t N>
void SwapPairs(const std::array<std::array<int, 2>, N>& pairs, body::RotationSet* rot) {
  const Eigen::Matrix3d mirror = Eigen::Vector3d(-1, 1, 1).asDiagonal();
  for (const auto& p : pairs) {
    const Eigen::Matrix3d l = (*rot)[static_cast<size_t>(p[0])].template cast<double>();
    const Eigen::Matrix3d r = (*rot)[static_cast<size_t>(p[1])].template cast<double>();
    (*rot)[static_cast<size_t>(p[0])] = (mirror * r * mirror).cast<float>();
    (*rot)[static_cast<size_t>(p[1])] = (mirror * l * mirror).cast<float>();
  }
}

// depth_flip: mirrors one limb (hip -> knee or shoulder -> elbow) in depth about its root joint; the burst's
// first frame picks the limb with the most depth and later frames keep it.
void FlipLimbInDepth(const body::BodyModel& model, const std::vector<float>& truth_betas, Burst* burst,
                     body::RotationSet* rot_ptr) {
  body::RotationSet& rot = *rot_ptr;
  // Global rotations of the chain and the rest bones of the shaped model.
  const geometry::Points3f rest = model.RestJoints(truth_betas.data(), static_cast<int>(truth_betas.size()));
  std::array<Eigen::Matrix3d, 24> g;
  const auto& parents = model.data().parents;
  for (int j = 0; j < 24; ++j) {
    const int p = parents[static_cast<size_t>(j)];
    g[static_cast<size_t>(j)] = p < 0 ? rot[0].cast<double>()
                                      : Eigen::Matrix3d(g[static_cast<size_t>(p)] * rot[static_cast<size_t>(j)].cast<double>());
  }
  // Limb roots and their child joints: hips -> knees, shoulders -> elbows.
  const std::array<std::array<int, 2>, 4> limbs = {{{1, 4}, {2, 5}, {16, 18}, {17, 19}}};
  int best = 0;
  double best_z = -1.0;
  std::array<Eigen::Vector3d, 4> bones;
  for (int k = 0; k < 4; ++k) {
    const int j = limbs[static_cast<size_t>(k)][0], c = limbs[static_cast<size_t>(k)][1];
    const Eigen::Vector3d bone = (rest.row(c) - rest.row(j)).transpose().cast<double>();
    bones[static_cast<size_t>(k)] = g[static_cast<size_t>(j)] * bone;
    const double z = std::abs(bones[static_cast<size_t>(k)].normalized().z());
    if (burst->limb == j || (burst->limb < 0 && z > best_z)) {
      best = k;
      best_z = burst->limb == j ? 2.0 : z;
    }
  }
  const int j = limbs[static_cast<size_t>(best)][0];
  burst->limb = j;
  Eigen::Vector3d b = bones[static_cast<size_t>(best)].normalized();
  Eigen::Vector3d b2(b.x(), b.y(), -b.z());
  if (std::abs(b.z()) < 0.35) {  // little depth to flip: swing the limb through depth instead
    b2 = Eigen::Vector3d(b.x(), b.y(), b.z() >= 0 ? -0.6 : 0.6).normalized();
  }
  const Eigen::Matrix3d q = RotationBetween(b, b2.normalized());
  const Eigen::Matrix3d gp = g[static_cast<size_t>(parents[static_cast<size_t>(j)])];
  rot[static_cast<size_t>(j)] = (gp.transpose() * q * gp * rot[static_cast<size_t>(j)].cast<double>()).cast<float>();
}

// mean_pose: moves the body joints the burst's share of the way to a mean standing pose, and the betas to 0.
void CollapseToMeanPose(double blend, body::RotationSet* rot, std::vector<float>* betas) {
  PoseAngles mean{};
  mean[16].abduction = mean[17].abduction = 0.25;
  mean[18].flexion = mean[19].flexion = 0.3;
  mean[4].flexion = mean[5].flexion = 0.1;
  const body::RotationSet mr = AnglesToRotations(mean);
  for (size_t j = 1; j < 24; ++j) {
    const Eigen::Matrix3d r = (*rot)[j].cast<double>();
    const Eigen::Vector3d w = body::MatrixToAxisAngle(Eigen::Matrix3d(mr[j].cast<double>() * r.transpose()));
    (*rot)[j] = (Exp(blend * w) * r).cast<float>();
  }
  for (float& b : *betas) b *= static_cast<float>(1.0 - blend);
}

// The burst's failure applied to the (noisy) rotations and betas; misalign acts on the camera instead.
void ApplyFailure(const SimGraphCmrOptions& o, const body::BodyModel& model, const FrameTruth& truth, Burst* burst,
                  body::RotationSet* rot, std::vector<float>* betas, base::Rng& rng) {
  switch (burst->mode) {
    case FailureMode::kNone:
    case FailureMode::kMisalign:
      break;
    case FailureMode::kFlipYaw: {
      const Eigen::Matrix3d r0 = (*rot)[0].cast<double>();
      const Eigen::Vector3d up = r0.col(1);  // the body's vertical axis in the camera frame
      (*rot)[0] = (Exp(up * (burst->yaw + rng.Normal(0.0, o.flip_yaw_jitter_rad))) * r0).cast<float>();
      break;
    }
    case FailureMode::kLimbSwap:
      if (burst->swap != 1) SwapPairs(kLegPairs, rot);
      if (burst->swap != 0) SwapPairs(kArmPairs, rot);
      break;
    case FailureMode::kDepthFlip:
      FlipLimbInDepth(model, truth.betas, burst, rot);
      break;
    case FailureMode::kMeanPose:
      CollapseToMeanPose(burst->blend, rot, betas);
      break;
    case FailureMode::kWrongShape:
      for (size_t k = 0; k < betas->size(); ++k) (*betas)[k] += static_cast<float>(burst->beta_offset[k]);
      break;
  }
}

// pred_camera: the weak-perspective camera fitted to the predicted mesh as the true scene camera sees it in
// crop coordinates, then perturbed by the continuous camera error and a misalign burst.
base::StatusOr<geometry::WeakPerspectiveCamera> PredictedCamera(const SimGraphCmrOptions& o, const ErrorMix& mix,
                                                                const FrameTruth& truth,
                                                                const geometry::Points3f& vertices,
                                                                const SimState& state, base::Rng& rng) {
  const int stride = o.camera_fit_stride;
  const int n_fit = (static_cast<int>(vertices.rows()) + stride - 1) / stride;
  geometry::Points3f X(n_fit, 3);
  for (int i = 0; i < n_fit; ++i) X.row(i) = vertices.row(i * stride);
  const geometry::Points2f uv = truth.camera.Project(X);
  geometry::Points2f uv_crop(n_fit, 2);
  for (int i = 0; i < n_fit; ++i) {
    const Eigen::Vector2d q = truth.crop.ToCrop(Eigen::Vector2d(uv(i, 0), uv(i, 1)));
    uv_crop(i, 0) = static_cast<float>(q.x());
    uv_crop(i, 1) = static_cast<float>(q.y());
  }
  POSEWATCH_ASSIGN_OR_RETURN(geometry::WeakPerspectiveCamera cam, geometry::FitWeakPerspective(X, uv_crop));
  const Eigen::Vector3d e_cam = mix.wc * state.cam_ar + mix.wi * NormalVec(rng);
  cam.s *= std::exp(o.camera_scale_sigma * mix.m * e_cam.x());
  cam.tx += o.camera_translation_sigma_m * mix.m * e_cam.y();
  cam.ty += o.camera_translation_sigma_m * mix.m * e_cam.z();
  if (state.burst.mode == FailureMode::kMisalign) {
    cam.s *= std::exp(state.burst.scale_log);
    cam.tx += state.burst.shift.x();
    cam.ty += state.burst.shift.y();
  }
  return cam;
}

}  // namespace

base::StatusOr<EstimatorOutput> SimGraphCmr::Predict(const FrameTruth& truth, const HiddenFactors& f,
                                                     EstimatorState* state_base, base::Rng& rng) const {
  auto* state = dynamic_cast<SimState*>(state_base);
  if (state == nullptr) {
    return base::InvalidArgumentError("SimGraphCmr::Predict: state is null or was created by another estimator");
  }
  if (truth.vertices_m.rows() != model_->num_vertices()) {
    return base::InvalidArgumentError("SimGraphCmr::Predict: truth has " + std::to_string(truth.vertices_m.rows()) +
                                      " vertices, the body model " + std::to_string(model_->num_vertices()));
  }
  const SimGraphCmrOptions& o = options_;
  EstimatorOutput out;
  out.difficulty = Difficulty(f) * state->sequence_multiplier;
  const ErrorMix mix{1.0 + o.error_growth * out.difficulty, std::sqrt(o.correlated_fraction),
                     std::sqrt(1.0 - o.correlated_fraction)};
  const int nb = static_cast<int>(truth.betas.size());

  // The random draws come in this order: temporal processes, burst, continuous errors, failure, vertex noise,
  // camera error (a seeded split's predictions depend on it).
  AdvanceTemporalErrors(o.temporal_correlation, state, rng);
  UpdateBurst(o, f, out.difficulty, nb, state, rng);
  out.failure = state->burst.mode;
  body::RotationSet rot = truth.rotations;
  std::vector<float> betas(truth.betas);
  AddContinuousErrors(o, mix, *state, &rot, &betas, rng);
  ApplyFailure(o, *model_, truth, &state->burst, &rot, &betas, rng);
  for (float& b : betas) b = std::max(-5.f, std::min(5.f, b));

  // Re-orthonormalise through axis-angle (pred_pose is the axis-angle of pred_rotmat exactly).
  body::RotationsToPose(rot, out.pose.data());
  out.rotmat = body::PoseToRotations(out.pose.data());
  out.betas = betas;
  body::BodyOutput bo;
  POSEWATCH_RETURN_IF_ERROR(model_->Forward(out.rotmat, out.betas.data(), nb, &bo));
  out.vertices = std::move(bo.vertices);
  if (o.vertex_noise_m > 0.0) {
    const float s = static_cast<float>(o.vertex_noise_m);
    for (int v = 0; v < out.vertices.rows(); ++v)
      for (int k = 0; k < 3; ++k) out.vertices(v, k) += s * static_cast<float>(rng.Normal());
  }
  POSEWATCH_ASSIGN_OR_RETURN(out.camera, PredictedCamera(o, mix, truth, out.vertices, *state, rng));
  return out;
}

}  // namespace posewatch::synth
