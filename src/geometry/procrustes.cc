#include "posewatch/geometry/procrustes.h"

#include <Eigen/LU>
#include <Eigen/SVD>

#include <stdexcept>
#include <string>

namespace posewatch::geometry {

Points3d Similarity::Apply(const Points3d& P) const {
  Points3d out(P.rows(), 3);
  const Eigen::Matrix3d sR = scale * R;
  for (Eigen::Index i = 0; i < P.rows(); ++i) out.row(i) = (sR * P.row(i).transpose() + t).transpose();
  return out;
}

Similarity SimilarityProcrustes(const Points3d& P, const Points3d& G, Points3d* aligned) {
  if (P.rows() != G.rows() || P.rows() == 0) {
    throw std::invalid_argument("SimilarityProcrustes: P has " + std::to_string(P.rows()) + " rows, G has " +
                                std::to_string(G.rows()) + " (need equal and >= 1)");
  }
  const Eigen::RowVector3d mu_p = P.colwise().mean();
  const Eigen::RowVector3d mu_g = G.colwise().mean();
  // X, Y are 3 x N in GraphCMR's notation; here rows are points, so K = X Y^T = (P - mu_P)^T (G - mu_G).
  const Points3d Xc = P.rowwise() - mu_p;
  const Points3d Yc = G.rowwise() - mu_g;
  const double var_x = Xc.squaredNorm();
  Similarity out;
  if (!(var_x > 0.0)) {
    out.scale = 0.0;
    out.R.setIdentity();
    out.t = mu_g.transpose();
  } else {
    const Eigen::Matrix3d K = Xc.transpose() * Yc;
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(K, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const Eigen::Matrix3d& U = svd.matrixU();
    const Eigen::Matrix3d& V = svd.matrixV();
    Eigen::Matrix3d Z = Eigen::Matrix3d::Identity();
    const double det = (U * V.transpose()).determinant();
    Z(2, 2) = det < 0.0 ? -1.0 : 1.0;
    out.R = V * Z * U.transpose();
    out.scale = (out.R * K).trace() / var_x;
    out.t = mu_g.transpose() - out.scale * out.R * mu_p.transpose();
  }
  if (aligned != nullptr) *aligned = out.Apply(P);
  return out;
}

}  // namespace posewatch::geometry
