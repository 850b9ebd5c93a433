// src/learn/atom/target_losses.h (private) — a learned monitor's four regressed losses as the suite reports them.
//
//   out.predicted = internal::PredictedLossesOf(prediction);   // ATOM and the probes alike
#pragma once

#include "posewatch/learn/atom_model.h"
#include "posewatch/monitors/monitor.h"

namespace posewatch::learn::internal {

/// The TargetVector of a network (ATOM or a probe: both regress the same four losses in Target order) as the
/// MonitorOutput's predicted losses, so that every learned monitor reports them in the same fields.
inline monitors::PredictedLosses PredictedLossesOf(const TargetVector& p) {
  monitors::PredictedLosses out;
  out.mask_iou = p[static_cast<int>(Target::kMaskIou)];
  out.mpjpe_mm = p[static_cast<int>(Target::kMpjpe)];
  out.rec_mm = p[static_cast<int>(Target::kRec)];
  out.shape_mm = p[static_cast<int>(Target::kShape)];
  return out;
}

}  // namespace posewatch::learn::internal
