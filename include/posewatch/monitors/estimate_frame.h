// posewatch/monitors/estimate_frame.h — an ImageEstimator's output as the monitors' Frame: the glue of the online
// loop (frame in -> estimate -> monitors -> verdict).
//
//   estimator::EstimateRequest req{image, box};
//   estimator::Estimate e = est.EstimateOne(req);
//   monitors::Frame f = monitors::ToMonitorFrame(req, e, track_id, t_s);
//   monitors::FrameVerdict v = suite.Evaluate(f, &stream);
//   if (!e.valid) log(e.reason);   // the verdict's outputs are then all invalid, see below
//
// Contract: the Frame shares the request's image (no copy) and box, and copies the estimate's mesh, camera,
// rotations and betas. An invalid estimate (valid = false) becomes a Frame with no mesh and a NaN camera, so
// every monitor returns valid = false (the preparation's reason names the missing mesh and the camera) and a
// suite with reject rules rejects it (RejectRule::reject_if_invalid) — an output that could not be produced is
// never judged good. The estimate's own reason is not in the Frame; the caller reports it.
//
// Thread-safety: pure function.
#pragma once

#include <cstdint>

#include "posewatch/estimator/image_estimator.h"
#include "posewatch/monitors/monitor.h"

namespace posewatch::monitors {

/// The monitors' view of one estimate. `person_id`: the track id (TimeM keeps one history per id; -1 = unknown).
/// `timestamp_s`: frame time in seconds (NaN = unknown). `index`: the sample's row in its dataset (-1 online).
Frame ToMonitorFrame(const estimator::EstimateRequest& request, const estimator::Estimate& estimate,
                     int64_t person_id, double timestamp_s = kNaN, int64_t index = -1);

}  // namespace posewatch::monitors
