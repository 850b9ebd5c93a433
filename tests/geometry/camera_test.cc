#include "posewatch/geometry/camera.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "posewatch/base/rng.h"

namespace posewatch::geometry {
namespace {

constexpr double kTight = 1e-9;

Points3f RandomPoints(base::Rng& rng, int n, double spread_m = 0.5) {
  Points3f X(n, 3);
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) X(i, k) = static_cast<float>(rng.Uniform(-spread_m, spread_m));
  }
  return X;
}

TEST(WeakPerspectiveCamera, ProjectMatchesGraphCmrFormula) {
  const WeakPerspectiveCamera cam{0.8, 0.1, -0.2};
  const Eigen::Vector2d uv = cam.Project(Eigen::Vector3d(0.3, 0.5, 7.0));
  EXPECT_NEAR(uv.x(), 112.0 * (1.0 + 0.8 * (0.3 + 0.1)), kTight);
  EXPECT_NEAR(uv.y(), 112.0 * (1.0 + 0.8 * (0.5 - 0.2)), kTight);
  const Eigen::Vector2d uv256 = cam.Project(Eigen::Vector3d(0.3, 0.5, 0.0), 256);
  EXPECT_NEAR(uv256.x(), 128.0 * (1.0 + 0.8 * 0.4), kTight);
}

TEST(WeakPerspectiveCamera, BatchProjectAgreesWithSinglePoint) {
  base::Rng rng(1);
  const Points3f X = RandomPoints(rng, 20);
  const WeakPerspectiveCamera cam{1.1, -0.05, 0.2};
  const Points2f uv = cam.Project(X);
  ASSERT_EQ(uv.rows(), 20);
  for (int i = 0; i < 20; ++i) {
    const Eigen::Vector2d p = cam.Project(Eigen::Vector3d(X.row(i).cast<double>().transpose()));
    EXPECT_NEAR(uv(i, 0), p.x(), 1e-4);
    EXPECT_NEAR(uv(i, 1), p.y(), 1e-4);
  }
}

TEST(WeakPerspectiveCamera, IsUsableRequiresFinitePositiveScale) {
  EXPECT_TRUE((WeakPerspectiveCamera{0.5, 0, 0}).IsUsable());
  EXPECT_FALSE((WeakPerspectiveCamera{0.0, 0, 0}).IsUsable());
  EXPECT_FALSE((WeakPerspectiveCamera{-0.5, 0, 0}).IsUsable());
  EXPECT_TRUE((WeakPerspectiveCamera{-0.5, 0, 0}).IsFinite());
  EXPECT_FALSE((WeakPerspectiveCamera{NAN, 0, 0}).IsUsable());
  EXPECT_FALSE((WeakPerspectiveCamera{0.5, INFINITY, 0}).IsUsable());
  EXPECT_FALSE((WeakPerspectiveCamera{0.5, 0, NAN}).IsFinite());
}

TEST(WeakPerspectiveCamera, ToPerspectiveUsesGraphCmrTranslation) {
  const WeakPerspectiveCamera cam{0.9, 0.05, -0.1};
  const PinholeCamera pin = cam.ToPerspective();
  EXPECT_DOUBLE_EQ(pin.fx, 5000.0);
  EXPECT_DOUBLE_EQ(pin.fy, 5000.0);
  EXPECT_DOUBLE_EQ(pin.cx, 112.0);
  EXPECT_DOUBLE_EQ(pin.cy, 112.0);
  EXPECT_TRUE(pin.R.isIdentity());
  EXPECT_DOUBLE_EQ(pin.t.x(), 0.05);
  EXPECT_DOUBLE_EQ(pin.t.y(), -0.1);
  EXPECT_NEAR(pin.t.z(), 2.0 * 5000.0 / (224.0 * 0.9), kTight);
  EXPECT_TRUE(pin.IsValid());
}

TEST(WeakPerspectiveCamera, PerspectiveEquivalentProjectsLikeWeakNearZeroDepth) {
  const WeakPerspectiveCamera cam{0.9, 0.05, -0.1};
  const PinholeCamera pin = cam.ToPerspective();
  base::Rng rng(2);
  for (int i = 0; i < 50; ++i) {
    const Eigen::Vector3d X(rng.Uniform(-0.8, 0.8), rng.Uniform(-0.8, 0.8), rng.Uniform(-0.3, 0.3));
    const Eigen::Vector2d weak = cam.Project(X);
    const Eigen::Vector2d persp = pin.Project(X);
    // Relative difference is Z / tz; with tz ~ 49.6 m and |Z| <= 0.3 m the offset from the centre differs
    // by at most 0.61 %.
    const double r = (weak - Eigen::Vector2d(112, 112)).norm();
    EXPECT_LE((weak - persp).norm(), 0.0062 * r + 1e-9);
    // At Z = 0 they agree exactly.
    const Eigen::Vector3d X0(X.x(), X.y(), 0.0);
    EXPECT_NEAR((cam.Project(X0) - pin.Project(X0)).norm(), 0.0, 1e-9);
  }
}

TEST(WeakPerspectiveCamera, ZeroScaleGivesInfiniteDepth) {
  const PinholeCamera pin = WeakPerspectiveCamera{0.0, 0.0, 0.0}.ToPerspective();
  EXPECT_TRUE(std::isinf(pin.t.z()));
  EXPECT_LT((WeakPerspectiveCamera{-1.0, 0.0, 0.0}).ToPerspective().t.z(), 0.0);
}

TEST(PinholeCamera, ProjectAppliesExtrinsicsAndIntrinsics) {
  PinholeCamera cam;
  cam.fx = 500;
  cam.fy = 400;
  cam.cx = 320;
  cam.cy = 240;
  cam.R = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();  // x -> y
  cam.t = Eigen::Vector3d(0.0, 0.0, 2.0);
  const Eigen::Vector2d uv = cam.Project(Eigen::Vector3d(1.0, 0.0, 0.0));  // camera point (0, 1, 2)
  EXPECT_NEAR(uv.x(), 320.0, kTight);
  EXPECT_NEAR(uv.y(), 240.0 + 400.0 * 0.5, kTight);

  Points3f X(2, 3);
  X << 1, 0, 0, 0, 0, 2;
  Eigen::VectorXf depth;
  const Points2f uv2 = cam.Project(X, &depth);
  ASSERT_EQ(depth.size(), 2);
  EXPECT_FLOAT_EQ(depth(0), 2.0f);
  EXPECT_FLOAT_EQ(depth(1), 4.0f);
  EXPECT_NEAR(uv2(0, 1), 440.0, 1e-3);
  EXPECT_NEAR(uv2(1, 0), 320.0, 1e-3);
}

TEST(PinholeCamera, IsValidRejectsZeroFocalAndNaN) {
  PinholeCamera cam;
  EXPECT_FALSE(cam.IsValid());
  cam.fx = cam.fy = 100;
  EXPECT_TRUE(cam.IsValid());
  cam.t.z() = NAN;
  EXPECT_FALSE(cam.IsValid());
}

TEST(CropWindow, ToCropMapsBoxOntoCrop) {
  const CropWindow win{{300.0, 200.0}, 1.5};  // h = 300
  EXPECT_DOUBLE_EQ(win.size_px(), 300.0);
  EXPECT_TRUE(win.ToCrop({300.0, 200.0}).isApprox(Eigen::Vector2d(112, 112)));
  EXPECT_NEAR((win.ToCrop({150.0, 50.0}) - Eigen::Vector2d(0, 0)).norm(), 0.0, kTight);
  EXPECT_NEAR((win.ToCrop({450.0, 350.0}) - Eigen::Vector2d(224, 224)).norm(), 0.0, kTight);
}

TEST(CropWindow, ToOriginalInvertsToCrop) {
  base::Rng rng(3);
  for (int i = 0; i < 100; ++i) {
    const CropWindow win{{rng.Uniform(-100, 1000), rng.Uniform(-100, 1000)}, rng.Uniform(0.1, 5.0)};
    const Eigen::Vector2d p(rng.Uniform(-500, 1500), rng.Uniform(-500, 1500));
    EXPECT_NEAR((win.ToOriginal(win.ToCrop(p)) - p).norm(), 0.0, 1e-9);
    EXPECT_NEAR((win.ToOriginal(win.ToCrop(p, 256), 256) - p).norm(), 0.0, 1e-9);
  }
}

TEST(CropWindow, IsValidRequiresPositiveFiniteScale) {
  EXPECT_TRUE((CropWindow{{1.0, 2.0}, 0.5}).IsValid());
  EXPECT_FALSE((CropWindow{{1.0, 2.0}, 0.0}).IsValid());
  EXPECT_FALSE((CropWindow{{1.0, 2.0}, -1.0}).IsValid());
  EXPECT_FALSE((CropWindow{{NAN, 2.0}, 1.0}).IsValid());
  EXPECT_FALSE((CropWindow{}).IsValid());
}

TEST(CropWindow, PixelBoundsTruncatesTowardZero) {
  // c - h/2 = -10.7 -> -10 (not floor's -11); c + h/2 = 189.3 -> 189.
  const CropWindow::Bounds b = CropWindow{{89.3, 89.3}, 1.0}.PixelBounds();
  EXPECT_EQ(b.x0, -10);
  EXPECT_EQ(b.y0, -10);
  EXPECT_EQ(b.x1, 189);
  EXPECT_EQ(b.y1, 189);
  EXPECT_EQ(b.width(), 199);
}

TEST(CropWindow, PixelBoundsMatchGraphCmrNumpyReference) {
  std::ifstream in(std::string(POSEWATCH_TEST_DATA) + "/geometry/crop_windows.txt");
  ASSERT_TRUE(in.good()) << "missing tests/fixtures/geometry/crop_windows.txt";
  std::string line;
  int n = 0, direct_differs = 0;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    double cx, cy, scale;
    int res, x0, y0, x1, y1, differs;
    ASSERT_TRUE(ss >> cx >> cy >> scale >> res >> x0 >> y0 >> x1 >> y1 >> differs) << line;
    const CropWindow::Bounds b = CropWindow{{cx, cy}, scale}.PixelBounds(res);
    EXPECT_EQ(b.x0, x0) << line;
    EXPECT_EQ(b.y0, y0) << line;
    EXPECT_EQ(b.x1, x1) << line;
    EXPECT_EQ(b.y1, y1) << line;
    ++n;
    direct_differs += differs;
  }
  EXPECT_GT(n, 200);
  // The fixture must contain the cases where rounding matters, or this test would not check it.
  EXPECT_GT(direct_differs, 10);
}

TEST(FitWeakPerspective, RecoversKnownCameraExactly) {
  base::Rng rng(4);
  const Points3f X = RandomPoints(rng, 30);
  const WeakPerspectiveCamera truth{0.93, 0.07, -0.12};
  const Points2f uv = truth.Project(X);
  auto fit = FitWeakPerspective(X, uv);
  ASSERT_TRUE(fit.ok()) << fit.status().ToString();
  EXPECT_NEAR(fit->s, truth.s, 1e-5);
  EXPECT_NEAR(fit->tx, truth.tx, 1e-5);
  EXPECT_NEAR(fit->ty, truth.ty, 1e-5);
}

TEST(FitWeakPerspective, ZeroWeightIgnoresOutliers) {
  base::Rng rng(5);
  const Points3f X = RandomPoints(rng, 12);
  const WeakPerspectiveCamera truth{1.2, -0.03, 0.2};
  Points2f uv = truth.Project(X);
  std::vector<float> w(12, 1.0f);
  uv(3, 0) += 80.0f;
  uv(7, 1) -= 50.0f;
  w[3] = 0.0f;
  w[7] = 0.0f;
  auto fit = FitWeakPerspective(X, uv, &w, 224);
  ASSERT_TRUE(fit.ok());
  EXPECT_NEAR(fit->s, truth.s, 1e-5);
  EXPECT_NEAR(fit->tx, truth.tx, 1e-5);
  EXPECT_NEAR(fit->ty, truth.ty, 1e-5);
  // Without the weights the outliers pull the fit away.
  auto unweighted = FitWeakPerspective(X, uv);
  ASSERT_TRUE(unweighted.ok());
  EXPECT_GT(std::abs(unweighted->tx - truth.tx) + std::abs(unweighted->ty - truth.ty), 1e-3);
}

TEST(FitWeakPerspective, WeightedFitMinimisesWeightedResidual) {
  base::Rng rng(6);
  const Points3f X = RandomPoints(rng, 15);
  Points2f uv = WeakPerspectiveCamera{0.8, 0.1, 0.0}.Project(X);
  std::vector<float> w(15);
  for (int i = 0; i < 15; ++i) {
    uv(i, 0) += static_cast<float>(rng.Normal(0.0, 3.0));
    uv(i, 1) += static_cast<float>(rng.Normal(0.0, 3.0));
    w[i] = static_cast<float>(rng.Uniform(0.1, 2.0));
  }
  auto fit = FitWeakPerspective(X, uv, &w);
  ASSERT_TRUE(fit.ok());
  auto cost = [&](const WeakPerspectiveCamera& c) {
    const Points2f p = c.Project(X);
    double sum = 0;
    for (int i = 0; i < 15; ++i) sum += w[i] * (p.row(i) - uv.row(i)).cast<double>().squaredNorm();
    return sum;
  };
  const double best = cost(*fit);
  // Any perturbation of the optimum increases the cost (first-order optimality, by construction).
  for (int k = 0; k < 3; ++k) {
    for (double d : {-1e-3, 1e-3}) {
      WeakPerspectiveCamera c = *fit;
      (k == 0 ? c.s : k == 1 ? c.tx : c.ty) += d;
      EXPECT_GT(cost(c), best);
    }
  }
}

TEST(FitWeakPerspective, NonFinitePointsAreSkipped) {
  base::Rng rng(7);
  Points3f X = RandomPoints(rng, 10);
  const WeakPerspectiveCamera truth{0.7, 0.0, 0.1};
  Points2f uv = truth.Project(X);
  X(2, 0) = NAN;
  uv(5, 1) = INFINITY;
  auto fit = FitWeakPerspective(X, uv);
  ASSERT_TRUE(fit.ok());
  EXPECT_NEAR(fit->s, truth.s, 1e-5);
}

TEST(FitWeakPerspective, FailsWithFewerThanTwoUsablePoints) {
  Points3f X(3, 3);
  X << 0, 0, 0, 1, 1, 0, 2, 0, 0;
  const Points2f uv = WeakPerspectiveCamera{1, 0, 0}.Project(X);
  std::vector<float> w = {1.0f, 0.0f, 0.0f};
  auto fit = FitWeakPerspective(X, uv, &w);
  ASSERT_FALSE(fit.ok());
  EXPECT_EQ(fit.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(fit.status().message().find("at least 2"), std::string::npos);
}

TEST(FitWeakPerspective, FailsOnDegenerateGeometry) {
  Points3f X(4, 3);
  X << 0.2, 0.1, 0.0, 0.2, 0.1, 0.5, 0.2, 0.1, -0.3, 0.2, 0.1, 1.0;  // same (X, Y), different Z
  Points2f uv(4, 2);
  uv << 100, 100, 110, 90, 120, 95, 90, 130;
  auto fit = FitWeakPerspective(X, uv);
  ASSERT_FALSE(fit.ok());
  EXPECT_EQ(fit.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(fit.status().message().find("degenerate"), std::string::npos);
}

TEST(FitWeakPerspective, FailsOnMismatchedOrInvalidInput) {
  Points3f X(3, 3);
  X.setRandom();
  Points2f uv(2, 2);
  uv.setZero();
  EXPECT_EQ(FitWeakPerspective(X, uv).status().code(), base::StatusCode::kInvalidArgument);
  Points2f uv3(3, 2);
  uv3.setZero();
  std::vector<float> w2 = {1, 1};
  EXPECT_EQ(FitWeakPerspective(X, uv3, &w2).status().code(), base::StatusCode::kInvalidArgument);
  std::vector<float> wneg = {1, -1, 1};
  EXPECT_EQ(FitWeakPerspective(X, uv3, &wneg).status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(FitWeakPerspective(X, uv3, nullptr, 0).status().code(), base::StatusCode::kInvalidArgument);
}

TEST(FitWeakPerspective, ReturnsNegativeScaleForMirroredCorrespondences) {
  base::Rng rng(8);
  const Points3f X = RandomPoints(rng, 10);
  const WeakPerspectiveCamera truth{-0.6, 0.1, 0.1};
  auto fit = FitWeakPerspective(X, truth.Project(X));
  ASSERT_TRUE(fit.ok());
  EXPECT_NEAR(fit->s, -0.6, 1e-5);
  EXPECT_FALSE(fit->IsUsable());
}

}  // namespace
}  // namespace posewatch::geometry
