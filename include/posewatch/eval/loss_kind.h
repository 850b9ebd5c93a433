// posewatch/eval/loss_kind.h — the four ground-truth losses a monitor is judged against.
//
// The evaluation treats every loss through two properties: its direction (Mask IoU: higher is better; MPJPE,
// REC, shape error: higher is worse) and its "risk" form, a per-sample value where higher is worse and 0 is
// perfect (errors as they are, in mm; Mask IoU as 1 - IoU). Every metric of this module is oriented with these
// so that, in every table cell, a higher correlation means a better monitor.
//
//   eval::LossKind k = eval::LossKind::kMaskIoU;
//   eval::HigherIsWorse(k);            // false
//   eval::ToRisk(k, 0.8);              // 0.2
//   POSEWATCH_ASSIGN_OR_RETURN(k, eval::LossKindFromString("mpjpe"));
//
// Thread-safety: pure functions.
#pragma once

#include <array>
#include <string>
#include <string_view>

#include "posewatch/base/status.h"

namespace posewatch::eval {

/// The losses of graphcmr-conventions.md §5. Order = the order of kAllLossKinds and of every report.
enum class LossKind {
  kMaskIoU = 0,  ///< silhouette IoU in [0, 1]; higher is better
  kMpjpe = 1,    ///< mean per-joint position error over 14 joints, mm; higher is worse
  kRec = 2,      ///< reconstruction error (PA-MPJPE), mm; higher is worse
  kShape = 3,    ///< mean per-vertex error without alignment, mm; higher is worse
};

inline constexpr std::array<LossKind, 4> kAllLossKinds = {LossKind::kMaskIoU, LossKind::kMpjpe, LossKind::kRec,
                                                          LossKind::kShape};

/// Machine name used in JSON keys and CLI flags: "mask_iou", "mpjpe", "rec", "shape".
std::string_view ToString(LossKind kind);
/// Human name used in tables and plots: "Mask IoU", "MPJPE", "REC", "Shape".
std::string_view DisplayName(LossKind kind);
/// Unit for display: "" for Mask IoU, "mm" for the others.
std::string_view Unit(LossKind kind);
/// Parses a machine or display name, case-insensitive, with '-' and ' ' read as '_' ("mask_iou", "Mask IoU",
/// "mask-iou", "MPJPE"; also "iou"). Errors: kInvalidArgument naming the text and the accepted names.
base::StatusOr<LossKind> LossKindFromString(std::string_view name);

/// True for MPJPE, REC and shape (errors); false for Mask IoU.
bool HigherIsWorse(LossKind kind);

/// The value oriented so that higher = worse while keeping correlations unchanged in magnitude:
/// `value` for errors, `-value` for Mask IoU. NaN stays NaN.
double Oriented(LossKind kind, double value);

/// The per-sample risk used by risk-coverage and sparsification: `value` (mm) for errors, `1 - value` for
/// Mask IoU. Higher is worse, 0 is a perfect output. NaN stays NaN.
double ToRisk(LossKind kind, double value);

/// True when `value` counts as a failure at `threshold`: value > threshold for errors, value < threshold for
/// Mask IoU. False when either is NaN.
bool IsFailure(LossKind kind, double value, double threshold);

}  // namespace posewatch::eval
