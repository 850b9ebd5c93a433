#include "posewatch/eval/loss_kind.h"

#include <cctype>
#include <cmath>

namespace posewatch::eval {

std::string_view ToString(LossKind kind) {
  switch (kind) {
    case LossKind::kMaskIoU: return "mask_iou";
    case LossKind::kMpjpe: return "mpjpe";
    case LossKind::kRec: return "rec";
    case LossKind::kShape: return "shape";
  }
  return "unknown";
}

std::string_view DisplayName(LossKind kind) {
  switch (kind) {
    case LossKind::kMaskIoU: return "Mask IoU";
    case LossKind::kMpjpe: return "MPJPE";
    case LossKind::kRec: return "REC";
    case LossKind::kShape: return "Shape";
  }
  return "unknown";
}

std::string_view Unit(LossKind kind) { return kind == LossKind::kMaskIoU ? "" : "mm"; }

base::StatusOr<LossKind> LossKindFromString(std::string_view name) {
  std::string norm;
  for (char c : name) {
    if (c == '-' || c == ' ') c = '_';
    norm.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(c))));
  }
  for (LossKind k : kAllLossKinds) {
    if (norm == ToString(k)) return k;
  }
  if (norm == "maskiou" || norm == "iou") return LossKind::kMaskIoU;
  return base::InvalidArgumentError("unknown loss '" + std::string(name) +
                                    "'; expected one of mask_iou, mpjpe, rec, shape");
}

bool HigherIsWorse(LossKind kind) { return kind != LossKind::kMaskIoU; }

double Oriented(LossKind kind, double value) { return HigherIsWorse(kind) ? value : -value; }

double ToRisk(LossKind kind, double value) { return HigherIsWorse(kind) ? value : 1.0 - value; }

bool IsFailure(LossKind kind, double value, double threshold) {
  if (std::isnan(value) || std::isnan(threshold)) return false;
  return HigherIsWorse(kind) ? value > threshold : value < threshold;
}

}  // namespace posewatch::eval
