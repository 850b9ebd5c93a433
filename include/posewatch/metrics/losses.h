// posewatch/metrics/losses.h — the per-sample losses a monitor predicts, with GraphCMR's evaluation
// definitions (conventions §5): MPJPE and reconstruction error (PA-MPJPE) over the 14 evaluation joints,
// shape error over the mesh vertices, mask IoU / Dice, and the dataset-level mask accuracy / F1 of GraphCMR's
// LSP evaluation.
//
//   metrics::JointLosses j = metrics::ComputeJointLosses(pred_j17, sample.joints3d);
//   if (j.has_ground_truth()) Report(j.mpjpe_mm, j.rec_mm);
//   double iou = metrics::MaskIoU(pred.ptr<uint8_t>(), gt.ptr<uint8_t>(), pred.total());
//   metrics::MaskConfusion c;  for (...) c.Add(pred, gt, n);   double f1 = c.MeanF1();
//
// Units: metres in, millimetres out. Missing ground truth gives NaN, never an invented 0.
// Masks are raw uint8 buffers: nonzero = person, 0 = background.
// Thread-safety: pure functions are thread-safe; a MaskConfusion is a value (not safe for concurrent Add).
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <limits>

#include "posewatch/geometry/types.h"

namespace posewatch::metrics {

/// The 24-slot ground-truth joints of a sample (dataset key `S`): [24,4] (X, Y, Z, confidence), metres,
/// pelvis-centred, camera frame.
using GtJoints24 = Eigen::Matrix<float, 24, 4, Eigen::RowMajor>;

struct JointLosses {
  double mpjpe_mm = std::numeric_limits<double>::quiet_NaN();  ///< NaN when no joint has ground truth
  double rec_mm = std::numeric_limits<double>::quiet_NaN();    ///< NaN when fewer than 3 joints have it
  int joints_used = 0;                                          ///< evaluation joints with ground truth, 0..14

  bool has_ground_truth() const { return joints_used > 0; }
};

/// GraphCMR's joint losses of one sample. pred_h36m17: [17,3] float32 metres, J_regressor_h36m applied to the
/// predicted vertices (not centred; this subtracts its row 0, the pelvis). The 14 evaluation joints are
/// pred[kH36mToJ14] - pelvis against gt_s24[kGt24ToJ14, 0:3] as stored (already pelvis-centred; not
/// re-centred, as GraphCMR does not). A joint is used iff its ground-truth confidence is > 0 and its X, Y, Z
/// are finite (GraphCMR does not filter; its Human3.6M data has all 14 with confidence 1, where this is
/// identical). MPJPE needs >= 1 used joint; REC (similarity Procrustes on the used joints, then MPJPE) needs
/// >= 3, since fewer points do not constrain a similarity transform. A non-finite prediction gives NaN.
/// Throws std::invalid_argument if pred_h36m17 does not have 17 rows (a caller bug).
JointLosses ComputeJointLosses(const geometry::Points3f& pred_h36m17, const GtJoints24& gt_s24);

/// Mean Euclidean distance between corresponding rows, metres in -> millimetres out. NaN for 0 rows.
/// Throws std::invalid_argument if the row counts differ.
double MpjpeMm(const geometry::Points3d& pred, const geometry::Points3d& gt);

/// MPJPE after aligning pred to gt with geometry::SimilarityProcrustes (PA-MPJPE), mm. NaN for 0 rows.
/// Throws std::invalid_argument if the row counts differ.
double ReconstructionErrorMm(const geometry::Points3d& pred, const geometry::Points3d& gt);

/// Shape error: mean per-vertex Euclidean distance, no alignment of any kind, mm (accumulated in float64).
/// NaN for 0 rows. Throws std::invalid_argument if the row counts differ.
double ShapeErrorMm(const geometry::Points3f& pred_vertices, const geometry::Points3f& gt_vertices);

/// |A ∩ B| / |A ∪ B| over num_pixels bytes (nonzero = set). Both masks empty: NaN (the ratio is 0/0; a
/// caller that wants "both empty = perfect" decides that itself). num_pixels <= 0: NaN.
double MaskIoU(const uint8_t* a, const uint8_t* b, int64_t num_pixels);

/// Dice coefficient 2|A ∩ B| / (|A| + |B|) (the paper's MRcnnM score, conventions §5). Both empty: NaN.
double MaskDice(const uint8_t* a, const uint8_t* b, int64_t num_pixels);

/// Pixel confusion counts summed over a dataset (GraphCMR's LSP evaluation sums over all images at original
/// resolution before dividing). Positive class = person (nonzero).
struct MaskConfusion {
  int64_t tp = 0;  ///< pred person, gt person
  int64_t fp = 0;  ///< pred person, gt background
  int64_t fn = 0;  ///< pred background, gt person
  int64_t tn = 0;  ///< pred background, gt background

  /// Adds n pixels of one image.
  void Add(const uint8_t* pred, const uint8_t* gt, int64_t n);
  /// Adds another set of counts (e.g. from another thread).
  void Merge(const MaskConfusion& other);
  int64_t total() const { return tp + fp + fn + tn; }
  /// (tp + tn) / total; NaN when total = 0.
  double Accuracy() const;
  /// F1 of the person class, 2tp / (2tp + fp + fn); NaN when its denominator is 0.
  double PersonF1() const;
  /// F1 of the background class, 2tn / (2tn + fn + fp); NaN when its denominator is 0.
  double BackgroundF1() const;
  /// Mean of the two class F1 scores, as GraphCMR reports "F1" for LSP; NaN if either is NaN.
  double MeanF1() const;
};

}  // namespace posewatch::metrics
