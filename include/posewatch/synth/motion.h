// posewatch/synth/motion.h — procedural human motion for the synthetic pedestrian benchmark.
//
// A sequence is one person with a fixed identity doing one activity: walking or running gait cycles (speed,
// stride, cadence, arm swing), standing with sway, turning on the spot, waving, looking around, crossing the
// street. The generator produces, for any time t, the SMPL-tree local joint rotations (24 joints, SMPL order)
// and the person's heading and position on the ground plane.
//
//   base::Rng rng(seed);
//   synth::MotionParams params = synth::SampleMotion(synth::MotionType::kWalk, rng);
//   synth::MotionFrame f = synth::EvaluateMotion(params, /*t_s=*/0.3);
//   body::RotationSet local = f.rotations;   // element 0 is the pelvis wobble, body frame
//
// Frames.
//   body frame:   SMPL's model frame (y up, the body facing +z, its left towards +x).
//   ground frame: the level world frame of scene.h (x right, y down, z away from the camera, metres); the
//                 person moves in its x-z plane. heading 0 = facing the camera (body +z along world -z);
//                 the body orientation in the world is Ry(heading) * Rx(pi) * pelvis_wobble, so the walking
//                 direction at heading h is (-sin h, 0, -cos h): h = +pi/2 walks towards image left.
// Joint angles are anatomical (flexion / abduction / twist) per joint, defined for the left side and mirrored
// for the right (mirror through the sagittal plane: axis-angle (x, y, z) -> (x, -y, -z)). Every angle is
// clamped to the documented limits in kJointLimits, so every generated pose is anatomically plausible.
//
// Thread-safety: all functions are pure (SampleMotion advances only the Rng it is given).
#pragma once

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

#include "posewatch/base/rng.h"
#include "posewatch/base/status.h"
#include "posewatch/body/rotation.h"

namespace posewatch::synth {

/// Activities of a sequence.
enum class MotionType : uint8_t {
  kWalk = 0,     ///< walking along a random heading, 0.9-1.7 m/s
  kRun,          ///< running, 2.2-3.8 m/s, forward lean, bent elbows, long flight-free strides
  kStand,        ///< standing with postural sway and weight shifts
  kTurn,         ///< stepping on the spot while turning at 40-110 deg/s
  kWave,         ///< standing (or stepping slowly) and waving one raised hand
  kLookAround,   ///< standing or strolling while turning head and torso to look around
  kCross,        ///< walking briskly across the camera's view (heading near +-90 deg), glancing at the camera
};
inline constexpr int kNumMotionTypes = 7;
/// "walk", "run", "stand", "turn", "wave", "look_around", "cross".
std::string_view ToString(MotionType type);
/// Inverse of ToString. Errors: kInvalidArgument naming the value and listing the valid ones.
base::StatusOr<MotionType> MotionTypeFromString(std::string_view name);

/// Anatomical angles of one joint, radians, left-side convention (the right side is mirrored). Local rotation:
///   hips, ankles, feet:        R = Rx(-flexion) Rz(abduction) Ry(twist)   flexion > 0 swings the thigh forward /
///                                                                        lifts the toes; abduction > 0 outwards
///   knees:                     R = Rx(flexion) Ry(twist)                  flexion > 0 bends the shin backwards
///   pelvis, spine, neck, head: R = Rx(flexion) Rz(-abduction) Ry(twist)   forward bend, bend to the body's left,
///                                                                        turn to the body's left
///   collars:                   R = Ry(-flexion) Rz(abduction) Rx(twist)   protraction, shoulder shrug
///   shoulders:                 R = Rx(-flexion) Rz(abduction - pi/2) Rx(twist)   abduction 0 = arm hanging at the
///                              side, pi/2 = T-pose; flexion > 0 swings the arm forward; twist = about the bone
///   elbows:                    R = Ry(-flexion) Rx(twist)                 flexion > 0 bends the forearm forwards
///   wrists, hands:             R = Ry(-flexion) Rz(abduction) Rx(twist)
struct JointAngles {
  double flexion = 0.0;
  double abduction = 0.0;
  double twist = 0.0;
};

/// Anatomical range of each joint in SMPL order (radians; left-side convention, the right mirrors it).
struct JointLimit {
  double flexion_min, flexion_max;
  double abduction_min, abduction_max;
  double twist_min, twist_max;
};
/// Limits in SMPL joint order. Joint 0 (pelvis) limits the wobble added to the global orientation.
/// Values from standard clinical ranges of motion (hip flexion -20..120 deg, knee 0..150 deg, shoulder
/// flexion -50..170 deg, elbow 0..145 deg, neck rotation +-80 deg), narrowed where a pedestrian never goes.
extern const std::array<JointLimit, 24> kJointLimits;

/// The anatomical angles of all 24 joints (SMPL order).
using PoseAngles = std::array<JointAngles, 24>;

/// Clamps every angle into kJointLimits. Returns the number of angles that had to be changed.
int ClampToJointLimits(PoseAngles* angles);

/// Local rotation matrices of the angles (mirrored for the right side), SMPL order; element 0 is the pelvis
/// wobble in the body frame (the caller composes it with the heading and the camera, see scene.h).
body::RotationSet AnglesToRotations(const PoseAngles& angles);

/// Parameters of one sequence's motion, sampled once per sequence (the person's gait "signature").
struct MotionParams {
  MotionType type = MotionType::kWalk;
  double speed_mps = 1.3;          ///< ground speed along the heading, m/s (0 when standing)
  double cadence_hz = 0.95;        ///< gait cycles (two steps) per second
  double phase0_rad = 0.0;         ///< gait phase at t = 0
  double hip_amplitude_rad = 0.3;  ///< half range of the hip flexion swing
  double knee_amplitude_rad = 1.0; ///< peak knee flexion during swing
  double arm_swing_rad = 0.35;     ///< half range of the shoulder flexion swing
  double elbow_bend_rad = 0.25;    ///< mean elbow flexion
  double trunk_lean_rad = 0.05;    ///< forward lean of the spine (summed over the three spine joints)
  double arm_abduction_rad = 0.15; ///< arms away from the body
  double heading0_rad = 0.0;       ///< initial heading on the ground (0 = facing the camera)
  double turn_rate_rps = 0.0;      ///< heading change rate, rad/s
  double sway_amplitude_rad = 0.02;///< postural sway (standing)
  double sway_hz = 0.3;            ///< sway frequency
  double look_amplitude_rad = 0.0; ///< head / torso yaw amplitude (look around, crossing glances)
  double look_hz = 0.25;
  double look_phase_rad = 0.0;
  bool wave_right_hand = true;     ///< which hand waves (kWave)
  double wave_hz = 2.0;            ///< forearm oscillation frequency (kWave)
  double wave_amplitude_rad = 0.4; ///< forearm oscillation half range (kWave)
  /// Per-sequence posture offsets added to every frame (a person's idiosyncrasies; atypical poses such as
  /// hands on hips or a crouch come from large offsets). Clamped with the pose.
  PoseAngles style_offsets{};
};

/// Samples the parameters of one sequence of `type`. `atypical_probability` in [0,1] is the chance of a
/// strongly atypical posture (large style offsets); default 0.1.
MotionParams SampleMotion(MotionType type, base::Rng& rng, double atypical_probability = 0.1);
/// Samples a motion type with the benchmark's default mix (walk 30 %, run 10 %, stand 15 %, turn 10 %,
/// wave 10 %, look around 10 %, cross 15 %).
MotionType SampleMotionType(base::Rng& rng);

/// The person at one instant.
struct MotionFrame {
  PoseAngles angles{};           ///< after clamping
  body::RotationSet rotations{}; ///< local rotations (AnglesToRotations(angles))
  double heading_rad = 0.0;      ///< heading on the ground plane
  Eigen::Vector2d ground_xz_m = Eigen::Vector2d::Zero();  ///< displacement from the start, ground frame
};

/// The person at time t_s (seconds since the first frame). Deterministic in (params, t_s).
MotionFrame EvaluateMotion(const MotionParams& params, double t_s);

/// Pose atypicality in [0, ~1.5]: the RMS (over the 23 body joints) of each joint's rotation angle away from
/// the neutral standing pose (arms at the sides), in radians, divided by 0.35. Standing ~0.05-0.2, walking
/// ~0.25-0.4, running and waving ~0.5-0.9, strongly atypical postures above 0.8.
double PoseAtypicality(const PoseAngles& angles);

}  // namespace posewatch::synth
