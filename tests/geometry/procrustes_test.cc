#include "posewatch/geometry/procrustes.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <stdexcept>

#include "geometry/procrustes_fixture.h"
#include "posewatch/base/rng.h"

namespace posewatch::geometry {
namespace {

Points3d RandomCloud(base::Rng& rng, int n) {
  Points3d P(n, 3);
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) P(i, k) = rng.Normal(0.0, 0.3);
  }
  return P;
}

Eigen::Matrix3d RandomRotation(base::Rng& rng) {
  Eigen::Quaterniond q(rng.Normal(), rng.Normal(), rng.Normal(), rng.Normal());
  return q.normalized().toRotationMatrix();
}

TEST(SimilarityProcrustes, RecoversKnownSimilarityTransform) {
  base::Rng rng(11);
  for (int trial = 0; trial < 20; ++trial) {
    const Points3d P = RandomCloud(rng, 14);
    Similarity truth;
    truth.scale = rng.Uniform(0.3, 3.0);
    truth.R = RandomRotation(rng);
    truth.t = Eigen::Vector3d(rng.Normal(), rng.Normal(), rng.Normal());
    const Points3d G = truth.Apply(P);
    Points3d aligned;
    const Similarity fit = SimilarityProcrustes(P, G, &aligned);
    EXPECT_NEAR(fit.scale, truth.scale, 1e-10);
    EXPECT_LT((fit.R - truth.R).norm(), 1e-10);
    EXPECT_LT((fit.t - truth.t).norm(), 1e-10);
    EXPECT_LT((aligned - G).norm(), 1e-10);
  }
}

TEST(SimilarityProcrustes, NeverReturnsAReflection) {
  base::Rng rng(12);
  const Points3d P = RandomCloud(rng, 14);
  Points3d G = P;
  G.col(0) *= -1.0;  // a mirror image: the best orthogonal map has det -1
  const Similarity fit = SimilarityProcrustes(P, G);
  EXPECT_NEAR(fit.R.determinant(), 1.0, 1e-12);
  EXPECT_LT((fit.R * fit.R.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  // A reflection would fit with zero error and scale 1; the proper rotation must do worse.
  Points3d aligned;
  SimilarityProcrustes(P, G, &aligned);
  EXPECT_GT((aligned - G).norm(), 1e-3);
  EXPECT_LT(fit.scale, 1.0);
}

TEST(SimilarityProcrustes, MatchesIndependentNumpyReference) {
  const auto cases = testing::LoadProcrustesCases();
  ASSERT_EQ(cases.size(), 6u) << "tests/fixtures/metrics/procrustes_reference.txt missing or malformed";
  for (const auto& c : cases) {
    const Similarity fit = SimilarityProcrustes(c.P, c.G);
    EXPECT_NEAR(fit.scale, c.scale, 1e-10);
    EXPECT_LT((fit.R - c.R).norm(), 1e-9);
    EXPECT_LT((fit.t - c.t).norm(), 1e-9);
  }
}

TEST(SimilarityProcrustes, DegenerateSourceMapsToTargetCentroid) {
  Points3d P(4, 3);
  P.rowwise() = Eigen::RowVector3d(1.0, 2.0, 3.0);
  base::Rng rng(13);
  const Points3d G = RandomCloud(rng, 4);
  Points3d aligned;
  const Similarity fit = SimilarityProcrustes(P, G, &aligned);
  EXPECT_EQ(fit.scale, 0.0);
  EXPECT_LT((fit.t - G.colwise().mean().transpose()).norm(), 1e-12);
  for (int i = 0; i < 4; ++i) EXPECT_LT((aligned.row(i) - G.colwise().mean()).norm(), 1e-12);
}

TEST(SimilarityProcrustes, ThrowsOnMismatchedRows) {
  Points3d P(3, 3), G(4, 3);
  P.setZero();
  G.setZero();
  EXPECT_THROW(SimilarityProcrustes(P, G), std::invalid_argument);
  Points3d E(0, 3);
  EXPECT_THROW(SimilarityProcrustes(E, E), std::invalid_argument);
}

}  // namespace
}  // namespace posewatch::geometry
