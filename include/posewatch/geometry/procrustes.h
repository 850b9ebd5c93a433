// posewatch/geometry/procrustes.h — similarity Procrustes alignment exactly as GraphCMR's evaluation computes it
// (conventions §5, `compute_similarity_transform`), the basis of the reconstruction error (PA-MPJPE).
//
//   geometry::Points3d aligned;
//   geometry::Similarity T = geometry::SimilarityProcrustes(pred, gt, &aligned);   // aligned = T.Apply(pred)
//
// Thread-safety: pure functions on values; thread-safe.
#pragma once

#include <Eigen/Core>

#include "posewatch/geometry/types.h"

namespace posewatch::geometry {

/// y = scale * R * x + t.
struct Similarity {
  double scale = 1.0;                               ///< dimensionless
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  ///< proper rotation (det = +1)
  Eigen::Vector3d t = Eigen::Vector3d::Zero();      ///< same unit as the points

  /// Applies the transform to each row of P ([N,3]).
  Points3d Apply(const Points3d& P) const;
};

/// The similarity transform that maps P onto G in the least-squares sense, computed as GraphCMR does:
/// centre both (means mu_P, mu_G); X = (P - mu_P)^T, Y = (G - mu_G)^T (3 x N); K = X Y^T; SVD K = U S V^T;
/// Z = I with Z33 = sign(det(U V^T)); R = V Z U^T (so a reflection is never returned: det R = +1);
/// scale = trace(R K) / ||X||_F^2; t = mu_G - scale * R * mu_P.
/// P, G: [N,3] (same N >= 1, any unit). If `aligned` is given it receives Apply(P).
/// Degenerate P (all points equal, ||X|| = 0): GraphCMR's formula divides 0/0 (NaN); this returns the
/// least-squares limit instead: scale = 0, R = I, t = mu_G (every point maps to G's centroid).
/// Throws std::invalid_argument if the row counts differ or are 0 (a caller bug, not a data error).
Similarity SimilarityProcrustes(const Points3d& P, const Points3d& G, Points3d* aligned = nullptr);

}  // namespace posewatch::geometry
