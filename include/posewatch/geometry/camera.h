// posewatch/geometry/camera.h — GraphCMR's weak-perspective camera, its perspective equivalent, the person
// crop window, and a least-squares weak-perspective fit (../shared/reference/graphcmr-conventions.md §2, §3).
//
// Pixel convention used everywhere in posewatch: continuous image coordinates (u = x = column direction,
// v = y = row direction, origin at the top-left corner of the image), so the centre of pixel (row r, column c)
// is (c + 0.5, r + 0.5). This is the convention of GraphCMR's renderer and of its crop transform.
//
//   geometry::WeakPerspectiveCamera cam{0.9, 0.02, 0.15};      // network output [s, tx, ty]
//   Eigen::Vector2d uv = cam.Project(Eigen::Vector3d(0.1, -0.3, 0.0));    // crop pixels
//   geometry::PinholeCamera pin = cam.ToPerspective();          // f = 5000 px, pp = (112, 112), R = I
//   geometry::CropWindow win{{320.0, 240.0}, 1.2};             // dataset `center`, `scale`
//   Eigen::Vector2d p = win.ToOriginal(uv);                    // back to original-image pixels
//   POSEWATCH_ASSIGN_OR_RETURN(auto fit, geometry::FitWeakPerspective(joints_m, joints_uv));
//
// Thread-safety: all types are plain values; all functions are pure and thread-safe.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/geometry/types.h"

namespace posewatch::geometry {

/// GraphCMR's crop side in pixels (the network input is kDefaultCropSize x kDefaultCropSize).
inline constexpr int kDefaultCropSize = 224;
/// Focal length, in pixels of the 224 crop, of the perspective camera GraphCMR renders silhouettes with.
inline constexpr double kGraphCmrFocalPx = 5000.0;

/// A pinhole camera: x_cam = R * X + t (metres, camera frame x right, y down, z forward);
/// pixel = (fx * x/z + cx, fy * y/z + cy) in the continuous pixel convention above. No distortion.
/// All fields are plain; a default-constructed camera has fx = fy = 0 and is not usable (IsValid() false).
struct PinholeCamera {
  double fx = 0.0;  ///< focal length along x, px
  double fy = 0.0;  ///< focal length along y, px
  double cx = 0.0;  ///< principal point x, px (continuous coordinates: 112 for the centre of a 224 crop)
  double cy = 0.0;  ///< principal point y, px
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  ///< world/model -> camera rotation
  Eigen::Vector3d t = Eigen::Vector3d::Zero();      ///< world/model -> camera translation, m

  /// All fields finite and fx, fy non-zero.
  bool IsValid() const;
  /// Camera-frame point R * X + t, metres.
  Eigen::Vector3d ToCamera(const Eigen::Vector3d& X) const { return R * X + t; }
  /// Pixel of a model-frame point. A point with camera depth z <= 0 still gets the formula's value (mirrored
  /// or infinite); callers that care check the depth (ToCamera(X).z()).
  Eigen::Vector2d Project(const Eigen::Vector3d& X) const;
  /// Projects [N,3] float32 model-frame points (metres) to [N,2] float32 pixels (arithmetic in float64).
  /// If depth_m is given it receives the [N] camera-frame depths z, metres. Non-finite inputs give non-finite
  /// outputs (no error).
  Points2f Project(const Points3f& X, Eigen::VectorXf* depth_m = nullptr) const;
};

/// GraphCMR's weak-perspective camera `pred_camera` = [s, tx, ty] in the crop_size crop (conventions §3):
///   u = crop/2 * (1 + s * (X + tx)),  v = crop/2 * (1 + s * (Y + ty))     (Z is ignored).
/// The network does not enforce s > 0; a non-positive or non-finite s is a real failure mode (the
/// perspective equivalent puts the mesh behind the camera or at infinity), not an error of this type.
struct WeakPerspectiveCamera {
  double s = 0.0;   ///< scale, in units of crop half-widths per metre
  double tx = 0.0;  ///< x translation, metres (added before scaling)
  double ty = 0.0;  ///< y translation, metres

  /// s, tx, ty finite and s > 0.
  bool IsUsable() const;
  /// s, tx, ty finite (s may be <= 0).
  bool IsFinite() const;
  /// Crop pixel of a point (metres, camera frame without translation). crop_size > 0.
  Eigen::Vector2d Project(const Eigen::Vector3d& X, int crop_size = kDefaultCropSize) const;
  /// [N,3] float32 -> [N,2] float32 crop pixels (arithmetic in float64).
  Points2f Project(const Points3f& X, int crop_size = kDefaultCropSize) const;
  /// The perspective camera GraphCMR renders with (conventions §3): fx = fy = focal_px, cx = cy = crop/2,
  /// R = I, t = (tx, ty, 2 * focal_px / (crop * s)). For points near Z = 0 it projects like this camera
  /// (exactly in the limit focal_px -> inf). s = 0 gives tz = +inf, s < 0 a negative tz (mesh behind the
  /// camera); both render empty.
  PinholeCamera ToPerspective(double focal_px = kGraphCmrFocalPx, int crop_size = kDefaultCropSize) const;
};

/// The person box of a dataset sample (dataset keys `center`, `scale`; conventions §2): a square of side
/// h = 200 * scale original-image pixels centred at center_px, which GraphCMR crops and resizes to
/// crop_size x crop_size.
struct CropWindow {
  Eigen::Vector2d center_px = Eigen::Vector2d::Zero();  ///< box centre (x, y), original-image pixels
  double scale = 0.0;                                   ///< box side / 200 (> 0 for a usable window)

  /// Integer pixel bounds of the crop window, half-open: columns [x0, x1), rows [y0, y1).
  struct Bounds {
    int x0 = 0;
    int y0 = 0;
    int x1 = 0;
    int y1 = 0;
    int width() const { return x1 - x0; }
    int height() const { return y1 - y0; }
  };

  /// center and scale finite, scale > 0.
  bool IsValid() const;
  /// h = 200 * scale, original pixels.
  double size_px() const { return 200.0 * scale; }
  /// Continuous forward map (conventions §2): q = (crop/h) * (p - c) + crop/2. Requires IsValid().
  /// (SPIN's training-time keypoint transform additionally truncates q to integers; evaluation does not.)
  Eigen::Vector2d ToCrop(const Eigen::Vector2d& p_orig, int crop_size = kDefaultCropSize) const;
  /// Inverse of ToCrop: p = (h/crop) * (q - crop/2) + c.
  Eigen::Vector2d ToOriginal(const Eigen::Vector2d& q_crop, int crop_size = kDefaultCropSize) const;
  /// The window GraphCMR/SPIN cut out of the original image (utils/imutils.py `crop`/`uncrop`), reproduced to
  /// the bit: with a = crop/h, b_x = crop * (0.5 - c_x/h) and r = 1/a (numpy's inverse of the 3x3 crop
  /// transform computes -b*r, not -b/a),
  ///   x0 = trunc(-(b_x * r)),  x1 = trunc(r * crop + (-(b_x * r)))        (likewise y with c_y),
  /// truncation toward zero (numpy astype(int)). Mathematically x0 = trunc(c_x - h/2), x1 = trunc(c_x + h/2),
  /// but the float64 rounding of GraphCMR's path differs from that direct formula in about 20 % of real boxes
  /// (e.g. when c_x - h/2 is an integer), which moves the window by one pixel. Width and height may differ
  /// from each other and from h by one pixel. The crop_size matters only through this rounding.
  /// Requires IsValid(); a window of any size or position is allowed (it may lie partly or fully outside).
  Bounds PixelBounds(int crop_size = kDefaultCropSize) const;
};

/// Least-squares weak-perspective camera for 2D-3D correspondences: minimises
///   sum_i w_i * ||uv_i - Project(X_i)||^2  over (s, tx, ty)
/// exactly (closed form: linear in (s, s*tx, s*ty)). X: [N,3] metres (Z unused); uv_crop: [N,2] crop pixels;
/// weights: optional [N], >= 0 (e.g. 2D keypoint confidences); crop_size > 0.
/// A point is used iff its X, uv and weight are finite and its weight > 0.
/// Errors (kInvalidArgument): row counts differ, weights size differs from N, a negative weight,
/// crop_size <= 0, fewer than 2 usable points, degenerate geometry (all usable points at one (X, Y), or the
/// fitted s is 0 so tx, ty are undefined). A negative fitted s (mirrored correspondences) is returned as is
/// (IsUsable() false). Thread-safe.
base::StatusOr<WeakPerspectiveCamera> FitWeakPerspective(const Points3f& X, const Points2f& uv_crop,
                                                         const std::vector<float>* weights = nullptr,
                                                         int crop_size = kDefaultCropSize);

}  // namespace posewatch::geometry
