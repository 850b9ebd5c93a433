#include "posewatch/metrics/losses.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include "posewatch/body/joint_sets.h"
#include "posewatch/geometry/procrustes.h"

namespace posewatch::metrics {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

void CheckSameRows(const char* fn, Eigen::Index a, Eigen::Index b) {
  if (a != b) {
    throw std::invalid_argument(std::string(fn) + ": prediction has " + std::to_string(a) +
                                " rows, ground truth has " + std::to_string(b));
  }
}

double Ratio(int64_t num, int64_t den) {
  return den == 0 ? kNaN : static_cast<double>(num) / static_cast<double>(den);
}

}  // namespace

JointLosses ComputeJointLosses(const geometry::Points3f& pred_h36m17, const GtJoints24& gt_s24) {
  if (pred_h36m17.rows() != body::kNumH36mJoints) {
    throw std::invalid_argument("ComputeJointLosses: pred_h36m17 must have 17 rows (H36M regressor order), found " +
                                std::to_string(pred_h36m17.rows()));
  }
  const Eigen::RowVector3d pelvis = pred_h36m17.row(body::kH36mPelvis).cast<double>();
  geometry::Points3d pred(14, 3), gt(14, 3);
  int used = 0;
  for (int j = 0; j < 14; ++j) {
    const auto g = gt_s24.row(body::kGt24ToJ14[j]);
    const bool has_gt = g(3) > 0.0f && std::isfinite(g(0)) && std::isfinite(g(1)) && std::isfinite(g(2));
    if (!has_gt) continue;
    pred.row(used) = pred_h36m17.row(body::kH36mToJ14[j]).cast<double>() - pelvis;
    gt.row(used) = g.head<3>().cast<double>();
    ++used;
  }
  JointLosses out;
  out.joints_used = used;
  if (used == 0) return out;
  const geometry::Points3d p = pred.topRows(used), q = gt.topRows(used);
  out.mpjpe_mm = MpjpeMm(p, q);
  if (used >= 3) {
    out.rec_mm = p.allFinite() ? ReconstructionErrorMm(p, q) : kNaN;
  }
  return out;
}

double MpjpeMm(const geometry::Points3d& pred, const geometry::Points3d& gt) {
  CheckSameRows("MpjpeMm", pred.rows(), gt.rows());
  if (pred.rows() == 0) return kNaN;
  return 1000.0 * (pred - gt).rowwise().norm().mean();
}

double ReconstructionErrorMm(const geometry::Points3d& pred, const geometry::Points3d& gt) {
  CheckSameRows("ReconstructionErrorMm", pred.rows(), gt.rows());
  if (pred.rows() == 0) return kNaN;
  if (!pred.allFinite() || !gt.allFinite()) return kNaN;
  geometry::Points3d aligned;
  geometry::SimilarityProcrustes(pred, gt, &aligned);
  return MpjpeMm(aligned, gt);
}

double ShapeErrorMm(const geometry::Points3f& pred_vertices, const geometry::Points3f& gt_vertices) {
  CheckSameRows("ShapeErrorMm", pred_vertices.rows(), gt_vertices.rows());
  const Eigen::Index n = pred_vertices.rows();
  if (n == 0) return kNaN;
  double sum = 0.0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const double dx = double(pred_vertices(i, 0)) - gt_vertices(i, 0);
    const double dy = double(pred_vertices(i, 1)) - gt_vertices(i, 1);
    const double dz = double(pred_vertices(i, 2)) - gt_vertices(i, 2);
    sum += std::sqrt(dx * dx + dy * dy + dz * dz);
  }
  return 1000.0 * sum / static_cast<double>(n);
}

double MaskIoU(const uint8_t* a, const uint8_t* b, int64_t num_pixels) {
  if (num_pixels <= 0) return kNaN;
  int64_t inter = 0, uni = 0;
  for (int64_t i = 0; i < num_pixels; ++i) {
    const bool x = a[i] != 0, y = b[i] != 0;
    inter += x & y;
    uni += x | y;
  }
  return Ratio(inter, uni);
}

double MaskDice(const uint8_t* a, const uint8_t* b, int64_t num_pixels) {
  if (num_pixels <= 0) return kNaN;
  int64_t inter = 0, sum = 0;
  for (int64_t i = 0; i < num_pixels; ++i) {
    const bool x = a[i] != 0, y = b[i] != 0;
    inter += x & y;
    sum += int64_t(x) + int64_t(y);
  }
  return Ratio(2 * inter, sum);
}

void MaskConfusion::Add(const uint8_t* pred, const uint8_t* gt, int64_t n) {
  int64_t a = 0, b = 0, c = 0, d = 0;
  for (int64_t i = 0; i < n; ++i) {
    const bool p = pred[i] != 0, g = gt[i] != 0;
    a += p & g;
    b += p & !g;
    c += !p & g;
    d += !p & !g;
  }
  tp += a;
  fp += b;
  fn += c;
  tn += d;
}

void MaskConfusion::Merge(const MaskConfusion& other) {
  tp += other.tp;
  fp += other.fp;
  fn += other.fn;
  tn += other.tn;
}

double MaskConfusion::Accuracy() const { return Ratio(tp + tn, total()); }
double MaskConfusion::PersonF1() const { return Ratio(2 * tp, 2 * tp + fp + fn); }
double MaskConfusion::BackgroundF1() const { return Ratio(2 * tn, 2 * tn + fn + fp); }
double MaskConfusion::MeanF1() const { return 0.5 * (PersonF1() + BackgroundF1()); }

}  // namespace posewatch::metrics
