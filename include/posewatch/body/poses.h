// posewatch/body/poses.h — a few named SMPL poses (axis-angle, 72 floats) for tests, sheets and examples.
//
//   POSEWATCH_ASSIGN_OR_RETURN(std::vector<float> pose, body::NamedPose("walk"));
//   POSEWATCH_ASSIGN_OR_RETURN(body::BodyOutput out, model.ForwardAxisAngle(pose, {}));
//
// The poses follow SMPL's axis conventions (model frame: y up, facing +z, body's left towards +x) and have a
// zero global orientation, so the body stands upright facing +z. They are meant to be recognisable, not
// anatomically precise.
// Thread-safety: pure functions.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "posewatch/base/status.h"

namespace posewatch::body {

/// "t" (all zero: SMPL's rest pose), "a" (arms 45 degrees down), "relaxed" (arms hanging), "walk" (mid-stride,
/// left leg forward, arms swinging), "run" (long stride, knees and elbows bent, leaning forward), "sit" (hips
/// and knees at 90 degrees, hands forward), "wave" (right hand raised, head turned).
std::vector<std::string> NamedPoseNames();

/// The pose `name` as 72 floats (joint-major axis-angle, radians). Errors: kInvalidArgument naming the
/// unknown name and listing the known ones.
base::StatusOr<std::vector<float>> NamedPose(std::string_view name);

}  // namespace posewatch::body
