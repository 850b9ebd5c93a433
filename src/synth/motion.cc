#include "posewatch/synth/motion.h"

#include <algorithm>
#include <cmath>

#include "posewatch/body/rotation.h"

namespace posewatch::synth {
namespace {

using body::kPi;
using body::Rx;
using body::Ry;
using body::Rz;

// How the three anatomical angles of a joint become its local rotation (left-side convention).
enum class JointGroup { kLeg, kKnee, kTrunk, kCollar, kShoulder, kElbow, kWrist };

constexpr std::array<JointGroup, 24> kJointGroup = {
    JointGroup::kTrunk,    JointGroup::kLeg,      JointGroup::kLeg,      JointGroup::kTrunk,  // 0-3
    JointGroup::kKnee,     JointGroup::kKnee,     JointGroup::kTrunk,    JointGroup::kLeg,    // 4-7
    JointGroup::kLeg,      JointGroup::kTrunk,    JointGroup::kLeg,      JointGroup::kLeg,    // 8-11
    JointGroup::kTrunk,    JointGroup::kCollar,   JointGroup::kCollar,   JointGroup::kTrunk,  // 12-15
    JointGroup::kShoulder, JointGroup::kShoulder, JointGroup::kElbow,    JointGroup::kElbow,  // 16-19
    JointGroup::kWrist,    JointGroup::kWrist,    JointGroup::kWrist,    JointGroup::kWrist,  // 20-23
};

// Right-side joints (mirrored from the left-side angles), SMPL order.
constexpr std::array<bool, 24> kIsRight = {false, false, true,  false, false, true,  false, false,
                                           true,  false, false, true,  false, false, true,  false,
                                           false, true,  false, true,  false, true,  false, true};

Eigen::Matrix3d LeftRotation(JointGroup group, const JointAngles& a) {
  switch (group) {
    case JointGroup::kLeg:
      return Rx(-a.flexion) * Rz(a.abduction) * Ry(a.twist);
    case JointGroup::kKnee:
      return Rx(a.flexion) * Ry(a.twist);
    case JointGroup::kTrunk:
      return Rx(a.flexion) * Rz(-a.abduction) * Ry(a.twist);
    case JointGroup::kCollar:
      return Ry(-a.flexion) * Rz(a.abduction) * Rx(a.twist);
    case JointGroup::kShoulder:
      return Rx(-a.flexion) * Rz(a.abduction - kPi / 2) * Rx(a.twist);
    case JointGroup::kElbow:
      return Ry(-a.flexion) * Rx(a.twist);
    case JointGroup::kWrist:
      return Ry(-a.flexion) * Rz(a.abduction) * Rx(a.twist);
  }
  return Eigen::Matrix3d::Identity();
}

// Neutral standing posture: arms hanging slightly away from the body, elbows slightly bent.
PoseAngles NeutralAngles() {
  PoseAngles n{};
  n[16].abduction = n[17].abduction = 0.12;
  n[18].flexion = n[19].flexion = 0.15;
  return n;
}

double Clamp(double x, double lo, double hi) { return std::min(hi, std::max(lo, x)); }
double Smooth01(double x) { return x <= 0 ? 0 : (x >= 1 ? 1 : x * x * (3 - 2 * x)); }

}  // namespace

std::string_view ToString(MotionType type) {
  switch (type) {
    case MotionType::kWalk: return "walk";
    case MotionType::kRun: return "run";
    case MotionType::kStand: return "stand";
    case MotionType::kTurn: return "turn";
    case MotionType::kWave: return "wave";
    case MotionType::kLookAround: return "look_around";
    case MotionType::kCross: return "cross";
  }
  return "unknown";
}

base::StatusOr<MotionType> MotionTypeFromString(std::string_view name) {
  for (int i = 0; i < kNumMotionTypes; ++i) {
    const auto t = static_cast<MotionType>(i);
    if (name == ToString(t)) return t;
  }
  return base::InvalidArgumentError("unknown motion type '" + std::string(name) +
                                    "'; expected one of walk, run, stand, turn, wave, look_around, cross");
}

// Left-side convention, radians. {flex_min, flex_max, abd_min, abd_max, twist_min, twist_max}
const std::array<JointLimit, 24> kJointLimits = {{
    {-0.30, 0.30, -0.20, 0.20, -0.35, 0.35},  // 0 pelvis (wobble added to the global orientation)
    {-0.35, 2.00, -0.30, 0.60, -0.50, 0.60},  // 1 left hip
    {-0.35, 2.00, -0.30, 0.60, -0.50, 0.60},  // 2 right hip
    {-0.30, 0.60, -0.30, 0.30, -0.35, 0.35},  // 3 spine1
    {0.00, 2.40, 0.00, 0.00, -0.10, 0.10},    // 4 left knee
    {0.00, 2.40, 0.00, 0.00, -0.10, 0.10},    // 5 right knee
    {-0.30, 0.60, -0.30, 0.30, -0.35, 0.35},  // 6 spine2
    {-0.70, 0.40, -0.30, 0.30, -0.20, 0.20},  // 7 left ankle
    {-0.70, 0.40, -0.30, 0.30, -0.20, 0.20},  // 8 right ankle
    {-0.30, 0.60, -0.30, 0.30, -0.35, 0.35},  // 9 spine3
    {-0.30, 0.60, -0.10, 0.10, -0.10, 0.10},  // 10 left foot
    {-0.30, 0.60, -0.10, 0.10, -0.10, 0.10},  // 11 right foot
    {-0.50, 0.70, -0.50, 0.50, -0.80, 0.80},  // 12 neck
    {-0.30, 0.30, -0.20, 0.40, -0.20, 0.20},  // 13 left collar
    {-0.30, 0.30, -0.20, 0.40, -0.20, 0.20},  // 14 right collar
    {-0.50, 0.60, -0.40, 0.40, -0.70, 0.70},  // 15 head
    {-0.90, 2.90, -0.20, 2.90, -1.70, 1.20},  // 16 left shoulder
    {-0.90, 2.90, -0.20, 2.90, -1.70, 1.20},  // 17 right shoulder
    {0.00, 2.50, 0.00, 0.00, -1.00, 1.50},    // 18 left elbow
    {0.00, 2.50, 0.00, 0.00, -1.00, 1.50},    // 19 right elbow
    {-1.00, 1.00, -0.40, 0.50, -0.30, 0.30},  // 20 left wrist
    {-1.00, 1.00, -0.40, 0.50, -0.30, 0.30},  // 21 right wrist
    {-0.30, 1.20, -0.10, 0.10, -0.10, 0.10},  // 22 left hand
    {-0.30, 1.20, -0.10, 0.10, -0.10, 0.10},  // 23 right hand
}};

int ClampToJointLimits(PoseAngles* angles) {
  int changed = 0;
  for (int j = 0; j < 24; ++j) {
    JointAngles& a = (*angles)[static_cast<size_t>(j)];
    const JointLimit& l = kJointLimits[static_cast<size_t>(j)];
    const JointAngles before = a;
    a.flexion = Clamp(a.flexion, l.flexion_min, l.flexion_max);
    a.abduction = Clamp(a.abduction, l.abduction_min, l.abduction_max);
    a.twist = Clamp(a.twist, l.twist_min, l.twist_max);
    changed += (a.flexion != before.flexion) + (a.abduction != before.abduction) + (a.twist != before.twist);
  }
  return changed;
}

body::RotationSet AnglesToRotations(const PoseAngles& angles) {
  body::RotationSet out;
  const Eigen::Matrix3d mirror = Eigen::Vector3d(-1, 1, 1).asDiagonal();
  for (int j = 0; j < 24; ++j) {
    Eigen::Matrix3d r = LeftRotation(kJointGroup[static_cast<size_t>(j)], angles[static_cast<size_t>(j)]);
    if (kIsRight[static_cast<size_t>(j)]) r = mirror * r * mirror;
    out[static_cast<size_t>(j)] = r.cast<float>();
  }
  return out;
}

double PoseAtypicality(const PoseAngles& angles) {
  static const body::RotationSet neutral = AnglesToRotations(NeutralAngles());
  const body::RotationSet r = AnglesToRotations(angles);
  double sum = 0.0;
  for (size_t j = 1; j < 24; ++j) {
    const Eigen::Matrix3d d = r[j].cast<double>() * neutral[j].cast<double>().transpose();
    const double c = Clamp(0.5 * (d.trace() - 1.0), -1.0, 1.0);
    const double angle = std::acos(c);
    sum += angle * angle;
  }
  return std::sqrt(sum / 23.0) / 0.35;
}

MotionType SampleMotionType(base::Rng& rng) {
  const double u = rng.Uniform();
  if (u < 0.30) return MotionType::kWalk;
  if (u < 0.40) return MotionType::kRun;
  if (u < 0.55) return MotionType::kStand;
  if (u < 0.65) return MotionType::kTurn;
  if (u < 0.75) return MotionType::kWave;
  if (u < 0.85) return MotionType::kLookAround;
  return MotionType::kCross;
}

namespace {

// Strongly atypical postures a pedestrian model rarely sees in training: added as style offsets.
void AddAtypicalPosture(MotionParams* p, base::Rng& rng, bool legs_free) {
  PoseAngles& o = p->style_offsets;
  const int kind = static_cast<int>(rng.UniformInt(legs_free ? 7 : 5));
  switch (kind) {
    case 0: {  // both hands up
      const double abd = rng.Uniform(2.0, 2.7);
      o[16].abduction += abd;
      o[17].abduction += abd + rng.Normal(0, 0.15);
      o[18].flexion += rng.Uniform(0.0, 0.6);
      o[19].flexion += rng.Uniform(0.0, 0.6);
      break;
    }
    case 1: {  // holding something / arms folded in front
      o[16].flexion += rng.Uniform(0.3, 0.7);
      o[17].flexion += rng.Uniform(0.3, 0.7);
      o[18].flexion += rng.Uniform(1.5, 2.1);
      o[19].flexion += rng.Uniform(1.5, 2.1);
      o[16].twist += rng.Uniform(0.3, 0.8);
      o[17].twist += rng.Uniform(0.3, 0.8);
      break;
    }
    case 2: {  // phone at the ear (one side)
      const int s = rng.Bernoulli(0.5) ? 16 : 17;
      o[s].flexion += rng.Uniform(0.2, 0.5);
      o[s].abduction += rng.Uniform(0.3, 0.6);
      o[s + 2].flexion += rng.Uniform(2.1, 2.45);
      o[s].twist += rng.Uniform(0.2, 0.6);
      o[12].abduction += (s == 16 ? 1 : -1) * rng.Uniform(0.05, 0.2);
      break;
    }
    case 3: {  // hands behind the head
      for (int s : {16, 17}) {
        o[s].abduction += rng.Uniform(1.7, 2.2);
        o[s].twist += rng.Uniform(-1.6, -1.2);
        o[s + 2].flexion += rng.Uniform(1.9, 2.4);
      }
      break;
    }
    case 4: {  // leaning sideways / bowing
      const double side = rng.Bernoulli(0.5) ? 1.0 : -1.0;
      for (int j : {3, 6, 9}) {
        o[static_cast<size_t>(j)].abduction += side * rng.Uniform(0.08, 0.18);
        o[static_cast<size_t>(j)].flexion += rng.Uniform(0.05, 0.2);
      }
      o[12].flexion += rng.Uniform(0.1, 0.4);
      break;
    }
    case 5: {  // crouching
      const double k = rng.Uniform(0.8, 1.6);
      o[1].flexion += 0.6 * k;
      o[2].flexion += 0.6 * k;
      o[4].flexion += k;
      o[5].flexion += k;
      o[7].flexion += 0.35 * k;
      o[8].flexion += 0.35 * k;
      for (int j : {3, 6, 9}) o[static_cast<size_t>(j)].flexion += 0.1 * k;
      o[16].flexion += 0.4 * k;
      o[17].flexion += 0.4 * k;
      break;
    }
    default: {  // standing on one leg / lunge
      const int s = rng.Bernoulli(0.5) ? 1 : 2;
      o[static_cast<size_t>(s)].flexion += rng.Uniform(0.6, 1.2);
      o[static_cast<size_t>(s + 3)].flexion += rng.Uniform(0.8, 1.6);
      o[16].abduction += rng.Uniform(0.2, 0.6);
      o[17].abduction += rng.Uniform(0.2, 0.6);
      break;
    }
  }
}

// The steps of SampleMotion, in the order it runs them (and so in the order they draw from the generator).

// What every motion has: its phases, heading, arm and trunk carriage, sway, gaze, and a person's
// idiosyncrasies.
void SampleCommonTraits(base::Rng& rng, MotionParams* p) {
  p->phase0_rad = rng.Uniform(0.0, 2 * kPi);
  p->heading0_rad = rng.Uniform(-kPi, kPi);
  p->arm_abduction_rad = rng.Uniform(0.06, 0.25);
  p->elbow_bend_rad = rng.Uniform(0.1, 0.45);
  p->trunk_lean_rad = rng.Uniform(-0.02, 0.1);
  p->sway_amplitude_rad = rng.Uniform(0.01, 0.04);
  p->sway_hz = rng.Uniform(0.15, 0.45);
  p->look_phase_rad = rng.Uniform(0.0, 2 * kPi);
  p->look_hz = rng.Uniform(0.15, 0.35);
  // A person's idiosyncrasies: small offsets everywhere.
  for (size_t j = 1; j < 24; ++j) {
    p->style_offsets[j].flexion = rng.Normal(0.0, 0.04);
    p->style_offsets[j].abduction = rng.Normal(0.0, 0.03);
    p->style_offsets[j].twist = rng.Normal(0.0, 0.04);
  }
}

// The parameters of the motion type; returns whether it is a gait (the legs swing).
bool SampleTypeTraits(MotionType type, base::Rng& rng, MotionParams* p) {
  bool gait = false;
  switch (type) {
    case MotionType::kWalk:
    case MotionType::kCross: {
      gait = true;
      p->cadence_hz = rng.Uniform(0.8, 1.05);
      const double stride_m = rng.Uniform(1.15, 1.65);
      p->speed_mps = p->cadence_hz * stride_m;
      p->hip_amplitude_rad = rng.Uniform(0.22, 0.36);
      p->knee_amplitude_rad = rng.Uniform(0.9, 1.15);
      p->arm_swing_rad = rng.Uniform(0.12, 0.45);
      if (type == MotionType::kCross) {
        p->heading0_rad = (rng.Bernoulli(0.5) ? 1.0 : -1.0) * rng.Uniform(1.3, 1.85);
        p->speed_mps *= rng.Uniform(1.0, 1.2);
        p->look_amplitude_rad = rng.Uniform(0.3, 0.8);
      }
      break;
    }
    case MotionType::kRun: {
      gait = true;
      p->cadence_hz = rng.Uniform(1.3, 1.55);
      const double stride_m = rng.Uniform(1.7, 2.5);
      p->speed_mps = p->cadence_hz * stride_m;
      p->hip_amplitude_rad = rng.Uniform(0.45, 0.65);
      p->knee_amplitude_rad = rng.Uniform(1.4, 1.9);
      p->arm_swing_rad = rng.Uniform(0.45, 0.75);
      p->elbow_bend_rad = rng.Uniform(1.2, 1.65);
      p->trunk_lean_rad = rng.Uniform(0.12, 0.28);
      break;
    }
    case MotionType::kStand:
      p->speed_mps = 0.0;
      break;
    case MotionType::kTurn: {
      gait = true;
      p->cadence_hz = rng.Uniform(0.8, 1.1);
      p->speed_mps = rng.Uniform(0.0, 0.3);
      p->hip_amplitude_rad = rng.Uniform(0.08, 0.16);
      p->knee_amplitude_rad = rng.Uniform(0.4, 0.7);
      p->arm_swing_rad = rng.Uniform(0.05, 0.15);
      p->turn_rate_rps = (rng.Bernoulli(0.5) ? 1.0 : -1.0) * rng.Uniform(0.7, 1.9);
      break;
    }
    case MotionType::kWave: {
      p->wave_right_hand = rng.Bernoulli(0.7);
      p->wave_hz = rng.Uniform(1.5, 2.6);
      p->wave_amplitude_rad = rng.Uniform(0.25, 0.5);
      break;
    }
    case MotionType::kLookAround: {
      p->look_amplitude_rad = rng.Uniform(0.6, 1.2);
      if (rng.Bernoulli(0.5)) {  // strolling while looking around
        gait = true;
        p->cadence_hz = rng.Uniform(0.7, 0.9);
        p->speed_mps = p->cadence_hz * rng.Uniform(0.8, 1.2);
        p->hip_amplitude_rad = rng.Uniform(0.15, 0.25);
        p->knee_amplitude_rad = rng.Uniform(0.7, 0.95);
        p->arm_swing_rad = rng.Uniform(0.08, 0.25);
      }
      break;
    }
  }
  return gait;
}

// Without a gait: no leg swing, and a standing stance.
void SampleStance(base::Rng& rng, MotionParams* p) {
  p->cadence_hz = 0.0;
  p->hip_amplitude_rad = 0.0;
  p->knee_amplitude_rad = 0.0;
  p->arm_swing_rad = 0.0;
  // Standing stance: feet apart, knees soft, weight on one leg.
  p->style_offsets[1].abduction += rng.Uniform(0.0, 0.12);
  p->style_offsets[2].abduction += rng.Uniform(0.0, 0.12);
  p->style_offsets[4].flexion += rng.Uniform(0.0, 0.15);
  p->style_offsets[5].flexion += rng.Uniform(0.0, 0.15);
}

}  // namespace

MotionParams SampleMotion(MotionType type, base::Rng& rng, double atypical_probability) {
  MotionParams p;
  p.type = type;
  SampleCommonTraits(rng, &p);
  const bool gait = SampleTypeTraits(type, rng, &p);
  if (!gait) SampleStance(rng, &p);
  if (rng.Bernoulli(atypical_probability)) AddAtypicalPosture(&p, rng, /*legs_free=*/!gait);
  return p;
}

MotionFrame EvaluateMotion(const MotionParams& p, double t) {
  MotionFrame f;
  PoseAngles a = NeutralAngles();
  a[16].abduction = a[17].abduction = p.arm_abduction_rad;
  a[18].flexion = a[19].flexion = p.elbow_bend_rad;
  for (int j : {3, 6, 9}) a[static_cast<size_t>(j)].flexion += p.trunk_lean_rad / 3.0;

  const double phase = p.phase0_rad + 2 * kPi * p.cadence_hz * t;
  if (p.cadence_hz > 0.0) {
    // Gait: left leg at `phase`, right leg half a cycle later; arms swing against the opposite leg.
    const bool run = p.type == MotionType::kRun;
    const double hip_mean = run ? 0.25 : 0.12;
    for (int side = 0; side < 2; ++side) {
      const double ph = phase + side * kPi;
      const size_t hip = side == 0 ? 1 : 2, knee = side == 0 ? 4 : 5, ankle = side == 0 ? 7 : 8;
      const size_t shoulder = side == 0 ? 16 : 17, elbow = side == 0 ? 18 : 19;
      a[hip].flexion += hip_mean * (p.hip_amplitude_rad / 0.3) + p.hip_amplitude_rad * std::sin(ph);
      // Swing phase (thigh moving forward, cos > 0): the knee flexes, peaking early in the swing.
      const double swing = std::max(0.0, std::cos(ph - 0.35));
      const double stance = std::max(0.0, std::cos(ph + kPi - 0.6));
      a[knee].flexion += 0.05 + p.knee_amplitude_rad * swing * swing + 0.15 * p.knee_amplitude_rad * std::pow(stance, 4);
      a[ankle].flexion += 0.12 * std::cos(ph) - (run ? 0.2 : 0.05) * std::pow(std::max(0.0, -std::sin(ph)), 2);
      const double arm_phase = ph + kPi;
      a[shoulder].flexion += p.arm_swing_rad * std::sin(arm_phase) + (run ? 0.2 : 0.03);
      a[elbow].flexion += 0.35 * p.arm_swing_rad * (1.0 + std::sin(arm_phase));
    }
    // Pelvis rotates with the forward leg; the thorax counter-rotates; lateral tilt at step frequency.
    a[0].twist += 0.25 * p.hip_amplitude_rad * std::sin(phase);
    a[0].abduction += 0.04 * (p.hip_amplitude_rad / 0.3) * std::sin(2 * phase);
    a[6].twist -= 0.12 * p.hip_amplitude_rad * std::sin(phase);
    a[9].twist -= 0.12 * p.hip_amplitude_rad * std::sin(phase);
  }
  // Postural sway (always present, dominant when standing).
  const double sway = p.sway_amplitude_rad * std::sin(2 * kPi * p.sway_hz * t + p.phase0_rad);
  a[0].abduction += sway;
  a[3].abduction -= 0.5 * sway;
  a[1].abduction += 0.5 * sway;
  a[2].abduction -= 0.5 * sway;
  a[12].abduction -= 0.5 * sway;

  if (p.look_amplitude_rad > 0.0) {
    double look = p.look_amplitude_rad * std::sin(2 * kPi * p.look_hz * t + p.look_phase_rad);
    if (p.type == MotionType::kCross) {
      // Glances towards the camera: the body's left faces the camera for positive headings.
      const double towards = p.heading0_rad > 0 ? 1.0 : -1.0;
      look = towards * p.look_amplitude_rad * Smooth01(0.5 + std::sin(2 * kPi * p.look_hz * t + p.look_phase_rad));
    }
    a[12].twist += 0.45 * look;
    a[15].twist += 0.4 * look;
    a[9].twist += 0.1 * look;
    a[6].twist += 0.05 * look;
  }
  if (p.type == MotionType::kWave) {
    const size_t shoulder = p.wave_right_hand ? 17 : 16, elbow = p.wave_right_hand ? 19 : 18;
    a[shoulder].abduction = 1.75;
    a[shoulder].flexion = 0.3;
    a[shoulder].twist = -1.5;
    a[elbow].flexion = 1.35 + p.wave_amplitude_rad * std::sin(2 * kPi * p.wave_hz * t + p.phase0_rad);
    a[elbow].twist = 0.0;
  }
  for (size_t j = 0; j < 24; ++j) {
    a[j].flexion += p.style_offsets[j].flexion;
    a[j].abduction += p.style_offsets[j].abduction;
    a[j].twist += p.style_offsets[j].twist;
  }
  ClampToJointLimits(&a);
  f.angles = a;
  f.rotations = AnglesToRotations(a);
  f.heading_rad = p.heading0_rad + p.turn_rate_rps * t;
  // Ground displacement: integral of speed * (-sin h, -cos h) with h(t) = h0 + w t.
  if (std::abs(p.turn_rate_rps) < 1e-9) {
    f.ground_xz_m = p.speed_mps * t * Eigen::Vector2d(-std::sin(p.heading0_rad), -std::cos(p.heading0_rad));
  } else {
    const double w = p.turn_rate_rps, h0 = p.heading0_rad, h1 = h0 + w * t;
    f.ground_xz_m = p.speed_mps / w * Eigen::Vector2d(std::cos(h1) - std::cos(h0), -(std::sin(h1) - std::sin(h0)));
  }
  return f;
}

}  // namespace posewatch::synth
