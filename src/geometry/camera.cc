#include "posewatch/geometry/camera.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace posewatch::geometry {
namespace {

bool Finite3(double a, double b, double c) { return std::isfinite(a) && std::isfinite(b) && std::isfinite(c); }

// numpy's astype(int) on a float64: truncation toward zero. Values beyond int range saturate (a window that
// large cannot be cut out of any image anyway).
int TruncToInt(double v) {
  constexpr double kMax = 2147483647.0;
  constexpr double kMin = -2147483648.0;
  if (!(v < kMax)) return 2147483647;
  if (!(v > kMin)) return -2147483647 - 1;
  return static_cast<int>(v);  // C++ conversion truncates toward zero
}

}  // namespace

bool PinholeCamera::IsValid() const {
  return Finite3(fx, fy, cx) && std::isfinite(cy) && fx != 0.0 && fy != 0.0 && R.allFinite() && t.allFinite();
}

Eigen::Vector2d PinholeCamera::Project(const Eigen::Vector3d& X) const {
  const Eigen::Vector3d x = R * X + t;
  return {fx * x.x() / x.z() + cx, fy * x.y() / x.z() + cy};
}

Points2f PinholeCamera::Project(const Points3f& X, Eigen::VectorXf* depth_m) const {
  Points2f uv(X.rows(), 2);
  if (depth_m != nullptr) depth_m->resize(X.rows());
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    const Eigen::Vector3d x = R * X.row(i).transpose().cast<double>() + t;
    uv(i, 0) = static_cast<float>(fx * x.x() / x.z() + cx);
    uv(i, 1) = static_cast<float>(fy * x.y() / x.z() + cy);
    if (depth_m != nullptr) (*depth_m)(i) = static_cast<float>(x.z());
  }
  return uv;
}

bool WeakPerspectiveCamera::IsFinite() const { return Finite3(s, tx, ty); }

bool WeakPerspectiveCamera::IsUsable() const { return IsFinite() && s > 0.0; }

Eigen::Vector2d WeakPerspectiveCamera::Project(const Eigen::Vector3d& X, int crop_size) const {
  const double half = 0.5 * crop_size;
  return {half * (1.0 + s * (X.x() + tx)), half * (1.0 + s * (X.y() + ty))};
}

Points2f WeakPerspectiveCamera::Project(const Points3f& X, int crop_size) const {
  Points2f uv(X.rows(), 2);
  const double half = 0.5 * crop_size;
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    uv(i, 0) = static_cast<float>(half * (1.0 + s * (double(X(i, 0)) + tx)));
    uv(i, 1) = static_cast<float>(half * (1.0 + s * (double(X(i, 1)) + ty)));
  }
  return uv;
}

PinholeCamera WeakPerspectiveCamera::ToPerspective(double focal_px, int crop_size) const {
  PinholeCamera cam;
  cam.fx = focal_px;
  cam.fy = focal_px;
  cam.cx = 0.5 * crop_size;
  cam.cy = 0.5 * crop_size;
  cam.R = Eigen::Matrix3d::Identity();
  // s = 0 divides to +inf (or -inf for -0.0): the mesh is at infinite depth and renders empty.
  cam.t = Eigen::Vector3d(tx, ty, 2.0 * focal_px / (crop_size * s));
  return cam;
}

bool CropWindow::IsValid() const { return center_px.allFinite() && std::isfinite(scale) && scale > 0.0; }

Eigen::Vector2d CropWindow::ToCrop(const Eigen::Vector2d& p_orig, int crop_size) const {
  const double h = size_px();
  return (crop_size / h) * (p_orig - center_px) + Eigen::Vector2d::Constant(0.5 * crop_size);
}

Eigen::Vector2d CropWindow::ToOriginal(const Eigen::Vector2d& q_crop, int crop_size) const {
  const double h = size_px();
  return (h / crop_size) * (q_crop - Eigen::Vector2d::Constant(0.5 * crop_size)) + center_px;
}

CropWindow::Bounds CropWindow::PixelBounds(int crop_size) const {
  // GraphCMR: t = [[a, 0, bx], [0, a, by], [0, 0, 1]] with a = res/h, b = res * (-c/h + 0.5); numpy's inverse
  // holds r = 1/a on the diagonal and -(b * r) in the last column. ul = inv(t) @ [0, 0, 1] truncated,
  // br = inv(t) @ [res, res, 1] truncated (the +1/-1 of utils/imutils.py `transform` cancel).
  const double h = 200.0 * scale;
  const double res = static_cast<double>(crop_size);
  const double a = res / h;
  const double r = 1.0 / a;
  const double bx = res * (-center_px.x() / h + 0.5);
  const double by = res * (-center_px.y() / h + 0.5);
  const double ox = -(bx * r);
  const double oy = -(by * r);
  Bounds b;
  b.x0 = TruncToInt(ox);
  b.y0 = TruncToInt(oy);
  b.x1 = TruncToInt(r * res + ox);
  b.y1 = TruncToInt(r * res + oy);
  return b;
}

base::StatusOr<WeakPerspectiveCamera> FitWeakPerspective(const Points3f& X, const Points2f& uv_crop,
                                                         const std::vector<float>* weights, int crop_size) {
  const Eigen::Index n = X.rows();
  if (uv_crop.rows() != n) {
    return base::InvalidArgumentError("FitWeakPerspective: X has " + std::to_string(n) + " rows but uv_crop has " +
                                      std::to_string(uv_crop.rows()));
  }
  if (weights != nullptr && static_cast<Eigen::Index>(weights->size()) != n) {
    return base::InvalidArgumentError("FitWeakPerspective: expected " + std::to_string(n) + " weights, found " +
                                      std::to_string(weights->size()));
  }
  if (crop_size <= 0) {
    return base::InvalidArgumentError("FitWeakPerspective: crop_size must be > 0, found " +
                                      std::to_string(crop_size));
  }
  // In normalised crop coordinates u' = 2u/crop - 1 = s*X + s*tx, the model is linear in (s, b, d) =
  // (s, s*tx, s*ty); the map (s, tx, ty) <-> (s, b, d) is a bijection for s != 0 with identical residuals,
  // so the linear least-squares solution is the exact minimiser. Weighted means, then the pooled slope.
  const double to_norm = 2.0 / crop_size;
  double sw = 0, sx = 0, sy = 0, su = 0, sv = 0;
  int usable = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const double w = weights != nullptr ? static_cast<double>((*weights)[i]) : 1.0;
    if (w < 0.0) {
      return base::InvalidArgumentError("FitWeakPerspective: weight " + std::to_string(i) +
                                        " must be >= 0, found " + std::to_string(w));
    }
    if (!(w > 0.0) || !std::isfinite(w) || !X.row(i).allFinite() || !uv_crop.row(i).allFinite()) continue;
    ++usable;
    sw += w;
    sx += w * X(i, 0);
    sy += w * X(i, 1);
    su += w * (to_norm * uv_crop(i, 0) - 1.0);
    sv += w * (to_norm * uv_crop(i, 1) - 1.0);
  }
  if (usable < 2) {
    return base::InvalidArgumentError("FitWeakPerspective: need at least 2 usable correspondences (finite, weight > 0), found " +
                                      std::to_string(usable));
  }
  const double mx = sx / sw, my = sy / sw, mu = su / sw, mv = sv / sw;
  double num = 0, den = 0, spread = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const double w = weights != nullptr ? static_cast<double>((*weights)[i]) : 1.0;
    if (!(w > 0.0) || !std::isfinite(w) || !X.row(i).allFinite() || !uv_crop.row(i).allFinite()) continue;
    const double dx = X(i, 0) - mx, dy = X(i, 1) - my;
    const double du = (to_norm * uv_crop(i, 0) - 1.0) - mu, dv = (to_norm * uv_crop(i, 1) - 1.0) - mv;
    num += w * (dx * du + dy * dv);
    den += w * (dx * dx + dy * dy);
    spread = std::max(spread, std::abs(dx) + std::abs(dy));
  }
  // Degenerate when every usable point has (almost) the same (X, Y): the scale is then unobservable.
  const double extent = std::max(1.0, std::abs(mx) + std::abs(my));
  if (!(den > 0.0) || spread <= 1e-9 * extent) {
    return base::InvalidArgumentError(
        "FitWeakPerspective: degenerate geometry: all usable 3D points project to the same (X, Y), the scale is "
        "undefined");
  }
  const double s = num / den;
  if (!std::isfinite(s) || s == 0.0) {
    return base::InvalidArgumentError("FitWeakPerspective: fitted scale is " + std::to_string(s) +
                                      "; tx, ty are undefined");
  }
  WeakPerspectiveCamera cam;
  cam.s = s;
  cam.tx = (mu - s * mx) / s;
  cam.ty = (mv - s * my) / s;
  return cam;
}

}  // namespace posewatch::geometry
