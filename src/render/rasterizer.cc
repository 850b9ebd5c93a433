// Exact fixed-point triangle rasterizer (see the rule in include/posewatch/render/rasterizer.h).
//
// Pipeline: one pass over the vertices (project, classify, snap to 1/256 px), then one pass over the faces.
// Each triangle is oriented to positive area, its bounding box of pixel centres is clipped to the image, and
// its three edge functions are evaluated incrementally in int64 (exact). Narrow boxes are scanned pixel by
// pixel; wide ones compute each row's covered span from the edges with exact integer division and fill it.
// Triangles whose vertices are all strictly inside (near, far) skip the per-pixel depth test.
#include "posewatch/render/rasterizer.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

namespace posewatch::render {
namespace {

using base::Status;
using base::StatusOr;

constexpr int kSubBits = 8;
constexpr int64_t kSub = int64_t{1} << kSubBits;  // fixed-point units per pixel
constexpr int64_t kHalf = kSub / 2;                 // pixel-centre offset
constexpr double kGuardPx = 2097152.0;              // 2^21 px: int64 edge functions cannot overflow inside
constexpr int kMaxSide = 32767;
// Bounding boxes at least this many pixels wide use row spans (3 integer divisions per row) instead of
// testing every pixel of the box.
constexpr int64_t kSpanMinWidth = 10;

// Per-vertex classification bits.
constexpr uint8_t kCodeClipZ = 1;   // in front (z > 0) but not strictly inside (near, far)
constexpr uint8_t kCodeBehind = 2;  // z <= 0: projection undefined, any triangle using it is dropped
constexpr uint8_t kCodeGuard = 4;   // |x| or |y| beyond the guard band (or infinite): float64 path

struct Scratch {
  std::vector<int32_t> fixed_xy;  // [V,2] snapped coordinates, 1/256 px
  std::vector<uint8_t> code;      // [V]
  std::vector<float> depth;       // [V] camera z, m
  std::vector<float> inv_z;       // [V] 1/z
  void Reserve(int64_t n) {
    if (static_cast<int64_t>(code.size()) < n) {
      fixed_xy.resize(2 * n);
      code.resize(n);
      depth.resize(n);
      inv_z.resize(n);
    }
  }
};

Scratch& ThreadScratch() {
  thread_local Scratch scratch;
  return scratch;
}

struct Limits {
  int width = 0;
  int height = 0;
  double z_near = 0.1;
  double z_far = 100.0;
};

inline int64_t FloorDiv(int64_t n, int64_t d) {  // d > 0
  return n >= 0 ? n / d : -((-n + d - 1) / d);
}
inline int64_t CeilDiv(int64_t n, int64_t d) {  // d > 0
  return n >= 0 ? (n + d - 1) / d : -((-n) / d);
}

// Round to nearest, ties to even (exactly std::nearbyint in the default rounding mode) for |v| < 2^51,
// without the libm call that baseline x86-64 makes for nearbyint.
inline double RoundHalfEven(double v) {
  constexpr double kMagic = 6755399441055744.0;  // 1.5 * 2^52
  return (v + kMagic) - kMagic;
}

// Classifies and snaps one vertex; inv_z is 1/z (computed by the caller, who usually needs it anyway).
// Returns false for NaN input.
inline bool PrepareVertex(double x, double y, double z, double inv_z, const Limits& lim, int64_t i, Scratch& s) {
  if (std::isnan(x) || std::isnan(y) || std::isnan(z)) return false;
  uint8_t code = 0;
  int32_t fx = 0, fy = 0;
  if (!(z > 0.0)) {
    code = kCodeBehind;
  } else {
    if (!(z > lim.z_near && z < lim.z_far)) code |= kCodeClipZ;
    if (std::abs(x) <= kGuardPx && std::abs(y) <= kGuardPx) {
      fx = static_cast<int32_t>(RoundHalfEven(x * kSub));
      fy = static_cast<int32_t>(RoundHalfEven(y * kSub));
    } else {
      code |= kCodeGuard;
    }
  }
  s.fixed_xy[2 * i] = fx;
  s.fixed_xy[2 * i + 1] = fy;
  s.code[i] = code;
  s.depth[i] = static_cast<float>(z);
  s.inv_z[i] = static_cast<float>(inv_z);
  return true;
}

// ---- Writers: where covered pixels go. ----
struct MaskWriter {
  static constexpr bool kDepth = false;
  uint8_t* data;
  size_t step;
  uint8_t* row = nullptr;
  void BeginRow(int64_t r) { row = data + static_cast<size_t>(r) * step; }
  void Set(int64_t c, float /*z*/) { row[c] = 255; }
  void Or(int64_t c, uint8_t m) { row[c] |= m; }
  void Fill(int64_t c0, int64_t n) { std::memset(row + c0, 255, static_cast<size_t>(n)); }
  void SetFace(int32_t) {}
};

struct FaceWriter {
  static constexpr bool kDepth = true;
  int32_t* ids;
  size_t id_step;  // in elements
  float* depth;
  size_t depth_step;
  int32_t face = -1;
  int32_t* id_row = nullptr;
  float* depth_row = nullptr;
  void BeginRow(int64_t r) {
    id_row = ids + static_cast<size_t>(r) * id_step;
    depth_row = depth + static_cast<size_t>(r) * depth_step;
  }
  void Set(int64_t c, float z) {
    if (z < depth_row[c]) {
      depth_row[c] = z;
      id_row[c] = face;
    }
  }
  void Fill(int64_t, int64_t) {}
  void Or(int64_t, uint8_t) {}
  void SetFace(int32_t f) { face = f; }
};

inline int64_t Min3(int64_t a, int64_t b, int64_t c) {
  const int64_t m = a < b ? a : b;
  return m < c ? m : c;
}
inline int64_t Max3(int64_t a, int64_t b, int64_t c) {
  const int64_t m = a > b ? a : b;
  return m > c ? m : c;
}

// Depth at a pixel from its exact edge values (barycentric numerators); identical whatever the scan strategy.
inline double DepthAt(int64_t e0, int64_t e1, int64_t e2, float iz0, float iz1, float iz2, double inv_area) {
  const double inv_z = (static_cast<double>(e0) * iz0 + static_cast<double>(e1) * iz1 +
                        static_cast<double>(e2) * iz2) * inv_area;
  return 1.0 / inv_z;
}

// The exact path. kClip: apply the per-pixel (near, far) test.
// Inlined into the face loop: a call per face costs a prologue/epilogue of register spills that is a
// measurable share of a 1-pixel triangle.
#if defined(__GNUC__)
#define POSEWATCH_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define POSEWATCH_ALWAYS_INLINE inline
#endif
// Long on purpose: the rasterizer's innermost kernel, inlined into the face loop; its setup and its two scan
// loops (per pixel for narrow triangles, per row span for wide ones) share a dozen edge values and increments
// that a split would pass back and forth through the hottest code of the renderer.
template <bool kClip, class Writer>
POSEWATCH_ALWAYS_INLINE void RasterFixed(int64_t x0, int64_t y0, int64_t x1, int64_t y1, int64_t x2, int64_t y2,
                                         float iz0, float iz1, float iz2, const Limits& lim, Writer& w) {
  const int64_t min_x = Min3(x0, x1, x2), max_x = Max3(x0, x1, x2);
  const int64_t min_y = Min3(y0, y1, y2), max_y = Max3(y0, y1, y2);
  // Pixel c has its centre at c*256 + 128; keep the centres inside [min, max]. >> floors (two's complement).
  int64_t c_lo = (min_x - kHalf + kSub - 1) >> kSubBits;
  int64_t c_hi = (max_x - kHalf) >> kSubBits;
  int64_t r_lo = (min_y - kHalf + kSub - 1) >> kSubBits;
  int64_t r_hi = (max_y - kHalf) >> kSubBits;
  c_lo = std::max<int64_t>(c_lo, 0);
  r_lo = std::max<int64_t>(r_lo, 0);
  c_hi = std::min<int64_t>(c_hi, lim.width - 1);
  r_hi = std::min<int64_t>(r_hi, lim.height - 1);
  if (c_lo > c_hi || r_lo > r_hi) return;

  int64_t area = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0);
  if (area == 0) return;
  {  // two-sided: orient every triangle to positive area (conditional moves: the winding is unpredictable)
    const bool neg = area < 0;
    const int64_t tx1 = x1, ty1 = y1;
    const float tz1 = iz1;
    x1 = neg ? x2 : x1;
    y1 = neg ? y2 : y1;
    iz1 = neg ? iz2 : iz1;
    x2 = neg ? tx1 : x2;
    y2 = neg ? ty1 : y2;
    iz2 = neg ? tz1 : iz2;
    area = neg ? -area : area;
  }

  const int64_t px = c_lo * kSub + kHalf;
  const int64_t py = r_lo * kSub + kHalf;
  // E_k is the edge opposite vertex k (its barycentric numerator); >= 0 on the inside and on the edge.
  int64_t e0_row = (x2 - x1) * (py - y1) - (y2 - y1) * (px - x1);
  int64_t e1_row = (x0 - x2) * (py - y2) - (y0 - y2) * (px - x2);
  int64_t e2_row = (x1 - x0) * (py - y0) - (y1 - y0) * (px - x0);
  const int64_t a0 = -(y2 - y1) * kSub, b0 = (x2 - x1) * kSub;
  const int64_t a1 = -(y0 - y2) * kSub, b1 = (x0 - x2) * kSub;
  const int64_t a2 = -(y1 - y0) * kSub, b2 = (x1 - x0) * kSub;
  constexpr bool kNeedDepth = kClip || Writer::kDepth;
  const double inv_area = kNeedDepth ? 1.0 / static_cast<double>(area) : 0.0;

  const int64_t width = c_hi - c_lo + 1;
  if (width < kSpanMinWidth) {
    for (int64_t r = r_lo; r <= r_hi; ++r) {
      int64_t e0 = e0_row, e1 = e1_row, e2 = e2_row;
      w.BeginRow(r);
      for (int64_t c = c_lo; c <= c_hi; ++c) {
        if constexpr (kNeedDepth) {
          if ((e0 | e1 | e2) >= 0) {
            const double z = DepthAt(e0, e1, e2, iz0, iz1, iz2, inv_area);
            if (!kClip || (z > lim.z_near && z < lim.z_far)) w.Set(c, static_cast<float>(z));
          }
        } else {
          w.Or(c, static_cast<uint8_t>(~((e0 | e1 | e2) >> 63)));  // 0xff inside, 0 outside: no branch
        }
        e0 += a0;
        e1 += a1;
        e2 += a2;
      }
      e0_row += b0;
      e1_row += b1;
      e2_row += b2;
    }
    return;
  }
  // Row spans: within a row E_k(c_lo + k) = e + a*k; solve e + a*k >= 0 for the integer k range exactly.
  for (int64_t r = r_lo; r <= r_hi; ++r) {
    int64_t lo = 0, hi = width - 1;
    bool empty = false;
    const int64_t es[3] = {e0_row, e1_row, e2_row};
    const int64_t as[3] = {a0, a1, a2};
    for (int k = 0; k < 3; ++k) {
      if (as[k] > 0) {
        lo = std::max(lo, CeilDiv(-es[k], as[k]));
      } else if (as[k] < 0) {
        hi = std::min(hi, FloorDiv(es[k], -as[k]));
      } else if (es[k] < 0) {
        empty = true;
      }
    }
    if (!empty && lo <= hi) {
      w.BeginRow(r);
      if constexpr (kNeedDepth) {
        int64_t e0 = e0_row + a0 * lo, e1 = e1_row + a1 * lo, e2 = e2_row + a2 * lo;
        for (int64_t k = lo; k <= hi; ++k) {
          const double z = DepthAt(e0, e1, e2, iz0, iz1, iz2, inv_area);
          if (!kClip || (z > lim.z_near && z < lim.z_far)) w.Set(c_lo + k, static_cast<float>(z));
          e0 += a0;
          e1 += a1;
          e2 += a2;
        }
      } else {
        w.Fill(c_lo + lo, hi - lo + 1);
      }
    }
    e0_row += b0;
    e1_row += b1;
    e2_row += b2;
  }
}

// Float64 path for triangles reaching beyond the guard band: same inclusive rule on unrounded coordinates,
// always with the per-pixel depth test.
template <class Writer>
void RasterDouble(double x0, double y0, double x1, double y1, double x2, double y2, float iz0, float iz1,
                  float iz2, const Limits& lim, Writer& w) {
  double area = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0);
  if (!std::isfinite(area) || area == 0.0) return;
  if (area < 0) {
    std::swap(x1, x2);
    std::swap(y1, y2);
    std::swap(iz1, iz2);
    area = -area;
  }
  const double min_x = std::min(x0, std::min(x1, x2)), max_x = std::max(x0, std::max(x1, x2));
  const double min_y = std::min(y0, std::min(y1, y2)), max_y = std::max(y0, std::max(y1, y2));
  const double c_lo = std::max(0.0, std::ceil(min_x - 0.5));
  const double c_hi = std::min(lim.width - 1.0, std::floor(max_x - 0.5));
  const double r_lo = std::max(0.0, std::ceil(min_y - 0.5));
  const double r_hi = std::min(lim.height - 1.0, std::floor(max_y - 0.5));
  if (!(c_lo <= c_hi) || !(r_lo <= r_hi)) return;
  const double inv_area = 1.0 / area;
  for (int64_t r = static_cast<int64_t>(r_lo); r <= static_cast<int64_t>(r_hi); ++r) {
    const double py = r + 0.5;
    w.BeginRow(r);
    for (int64_t c = static_cast<int64_t>(c_lo); c <= static_cast<int64_t>(c_hi); ++c) {
      const double px = c + 0.5;
      const double e0 = (x2 - x1) * (py - y1) - (y2 - y1) * (px - x1);
      const double e1 = (x0 - x2) * (py - y2) - (y0 - y2) * (px - x2);
      const double e2 = (x1 - x0) * (py - y0) - (y1 - y0) * (px - x0);
      if (e0 >= 0.0 && e1 >= 0.0 && e2 >= 0.0) {
        const double z = 1.0 / ((e0 * iz0 + e1 * iz1 + e2 * iz2) * inv_area);
        if (z > lim.z_near && z < lim.z_far) w.Set(c, static_cast<float>(z));
      }
    }
  }
}

// Unsnapped screen coordinates of a vertex, for the float64 path.
struct ScreenSource {
  const float* xy;
  void Get(int64_t i, double* x, double* y) const {
    *x = xy[2 * i];
    *y = xy[2 * i + 1];
  }
};
struct CameraSource {
  const geometry::Points3f* vertices;
  const geometry::PinholeCamera* camera;
  void Get(int64_t i, double* x, double* y) const {
    const Eigen::Vector2d p = camera->Project(Eigen::Vector3d(vertices->row(i).transpose().cast<double>()));
    *x = p.x();
    *y = p.y();
  }
};

// One vectorisable pass (unsigned compare catches negatives too), then the message for the first bad face.
Status CheckFaceIndices(const int32_t* faces, int64_t num_faces, int64_t num_vertices) {
  const uint32_t nv = static_cast<uint32_t>(std::min<int64_t>(num_vertices, INT32_MAX));
  uint32_t bad = 0;
  for (int64_t k = 0; k < 3 * num_faces; ++k) bad |= static_cast<uint32_t>(static_cast<uint32_t>(faces[k]) >= nv);
  if (bad == 0) return Status::Ok();
  for (int64_t f = 0; f < num_faces; ++f) {
    const int32_t* t = faces + 3 * f;
    if (static_cast<uint32_t>(t[0]) >= nv || static_cast<uint32_t>(t[1]) >= nv || static_cast<uint32_t>(t[2]) >= nv) {
      return base::InvalidArgumentError("face " + std::to_string(f) + " = (" + std::to_string(t[0]) + ", " +
                                        std::to_string(t[1]) + ", " + std::to_string(t[2]) +
                                        ") has a vertex index outside [0, " + std::to_string(num_vertices) + ")");
    }
  }
  return Status::Ok();
}

template <class Writer, class Source>
Status RasterizeFaces(const Scratch& s, int64_t num_vertices, const int32_t* faces, int64_t num_faces,
                      const Limits& lim, const Source& source, Writer& w) {
  const int32_t* fxy = s.fixed_xy.data();
  const uint8_t* code = s.code.data();
  const float* inv_z = s.inv_z.data();
  const float* depth = s.depth.data();
  POSEWATCH_RETURN_IF_ERROR(CheckFaceIndices(faces, num_faces, num_vertices));
  for (int64_t f = 0; f < num_faces; ++f) {
    const int32_t i0 = faces[3 * f], i1 = faces[3 * f + 1], i2 = faces[3 * f + 2];
    if constexpr (Writer::kDepth) w.SetFace(static_cast<int32_t>(f));
    const uint8_t c = code[i0] | code[i1] | code[i2];
    if (c == 0) {
      RasterFixed<false>(fxy[2 * i0], fxy[2 * i0 + 1], fxy[2 * i1], fxy[2 * i1 + 1], fxy[2 * i2], fxy[2 * i2 + 1],
                         inv_z[i0], inv_z[i1], inv_z[i2], lim, w);
      continue;
    }
    if (c & kCodeBehind) continue;
    const float z0 = depth[i0], z1 = depth[i1], z2 = depth[i2];
    if (std::max(z0, std::max(z1, z2)) <= lim.z_near || std::min(z0, std::min(z1, z2)) >= lim.z_far) continue;
    if (c & kCodeGuard) {
      double x0, y0, x1, y1, x2, y2;
      source.Get(i0, &x0, &y0);
      source.Get(i1, &x1, &y1);
      source.Get(i2, &x2, &y2);
      RasterDouble(x0, y0, x1, y1, x2, y2, inv_z[i0], inv_z[i1], inv_z[i2], lim, w);
      continue;
    }
    RasterFixed<true>(fxy[2 * i0], fxy[2 * i0 + 1], fxy[2 * i1], fxy[2 * i1 + 1], fxy[2 * i2], fxy[2 * i2 + 1],
                      inv_z[i0], inv_z[i1], inv_z[i2], lim, w);
  }
  return Status::Ok();
}

Status CheckSize(int width, int height) {
  if (width < 1 || width > kMaxSide || height < 1 || height > kMaxSide) {
    return base::InvalidArgumentError("image size must be in [1, " + std::to_string(kMaxSide) + "] per side, found " +
                                      std::to_string(width) + " x " + std::to_string(height));
  }
  return Status::Ok();
}

// Projects and snaps the vertices of a 3D mesh into the thread's scratch.
Status PrepareFromCamera(const geometry::Points3f& vertices_m, const geometry::PinholeCamera& camera,
                         const Limits& lim, Scratch& s) {
  if (!camera.IsValid()) {
    return base::InvalidArgumentError("pinhole camera has non-finite fields or a zero focal length (fx = " +
                                      std::to_string(camera.fx) + ", fy = " + std::to_string(camera.fy) + ")");
  }
  const int64_t n = vertices_m.rows();
  s.Reserve(n);
  const Eigen::Matrix3d& R = camera.R;
  const double r00 = R(0, 0), r01 = R(0, 1), r02 = R(0, 2);
  const double r10 = R(1, 0), r11 = R(1, 1), r12 = R(1, 2);
  const double r20 = R(2, 0), r21 = R(2, 1), r22 = R(2, 2);
  const double tx = camera.t.x(), ty = camera.t.y(), tz = camera.t.z();
  const float* v = vertices_m.data();
  for (int64_t i = 0; i < n; ++i) {
    const double X = v[3 * i], Y = v[3 * i + 1], Z = v[3 * i + 2];
    if (!std::isfinite(X) || !std::isfinite(Y) || !std::isfinite(Z)) {
      return base::InvalidArgumentError("vertex " + std::to_string(i) + " is not finite (" + std::to_string(X) +
                                        ", " + std::to_string(Y) + ", " + std::to_string(Z) + ")");
    }
    const double xc = r00 * X + r01 * Y + r02 * Z + tx;
    const double yc = r10 * X + r11 * Y + r12 * Z + ty;
    const double zc = r20 * X + r21 * Y + r22 * Z + tz;
    const double iz = 1.0 / zc;
    double x = 0.0, y = 0.0;
    if (zc > 0.0) {
      x = camera.fx * xc * iz + camera.cx;
      y = camera.fy * yc * iz + camera.cy;
    }
    if (!PrepareVertex(x, y, zc, iz, lim, i, s)) {
      return base::InvalidArgumentError("vertex " + std::to_string(i) + " projects to NaN");
    }
  }
  return Status::Ok();
}

Status PrepareFromScreen(const ScreenMesh& mesh, const Limits& lim, Scratch& s) {
  if (mesh.num_vertices < 0 || mesh.num_faces < 0 || (mesh.num_vertices > 0 && (!mesh.xy_px || !mesh.depth_m)) ||
      (mesh.num_faces > 0 && !mesh.faces)) {
    return base::InvalidArgumentError("ScreenMesh: null array or negative count (V = " +
                                      std::to_string(mesh.num_vertices) + ", F = " + std::to_string(mesh.num_faces) +
                                      ")");
  }
  s.Reserve(mesh.num_vertices);
  for (int64_t i = 0; i < mesh.num_vertices; ++i) {
    const double x = mesh.xy_px[2 * i], y = mesh.xy_px[2 * i + 1], z = mesh.depth_m[i];
    if (!PrepareVertex(x, y, z, 1.0 / z, lim, i, s)) {
      return base::InvalidArgumentError("ScreenMesh: vertex " + std::to_string(i) + " has a NaN coordinate (x = " +
                                        std::to_string(x) + ", y = " + std::to_string(y) +
                                        ", depth = " + std::to_string(z) + ")");
    }
  }
  return Status::Ok();
}

Limits MakeLimits(int width, int height, const RasterOptions& options) {
  Limits lim;
  lim.width = width;
  lim.height = height;
  lim.z_near = options.z_near_m;
  lim.z_far = options.z_far_m;
  return lim;
}

Status CheckMask(const cv::Mat* mask) {
  if (mask == nullptr || mask->empty() || mask->type() != CV_8UC1) {
    return base::InvalidArgumentError("RasterizeSilhouette: mask must be a non-empty CV_8UC1 image");
  }
  return CheckSize(mask->cols, mask->rows);
}

Status CheckBuffer(const FaceIdBuffer* buffer) {
  if (buffer == nullptr || buffer->face_id.empty() || buffer->face_id.type() != CV_32SC1 ||
      buffer->depth_m.type() != CV_32FC1 || buffer->face_id.size() != buffer->depth_m.size()) {
    return base::InvalidArgumentError(
        "RasterizeFaceIds: buffer needs face_id CV_32SC1 and depth_m CV_32FC1 of the same non-empty size");
  }
  return CheckSize(buffer->face_id.cols, buffer->face_id.rows);
}

MaskWriter MakeMaskWriter(cv::Mat& mask) { return MaskWriter{mask.ptr<uint8_t>(), mask.step1()}; }

FaceWriter MakeFaceWriter(FaceIdBuffer& b) {
  return FaceWriter{b.face_id.ptr<int32_t>(), b.face_id.step1(), b.depth_m.ptr<float>(), b.depth_m.step1()};
}

}  // namespace

Status RasterOptions::Validate() const {
  if (!(std::isfinite(z_near_m) && z_near_m > 0.0)) {
    return base::InvalidArgumentError("RasterOptions.z_near_m must be finite and > 0, found " +
                                      std::to_string(z_near_m));
  }
  if (!(z_far_m > z_near_m)) {
    return base::InvalidArgumentError("RasterOptions.z_far_m must be > z_near_m = " + std::to_string(z_near_m) +
                                      ", found " + std::to_string(z_far_m));
  }
  return Status::Ok();
}

FaceIdBuffer FaceIdBuffer::Cleared(int width, int height) {
  FaceIdBuffer b;
  b.face_id.create(height, width, CV_32SC1);
  b.depth_m.create(height, width, CV_32FC1);
  // cv::Mat's Scalar fill is a slow generic loop; these are plain continuous buffers.
  std::fill_n(b.face_id.ptr<int32_t>(), b.face_id.total(), -1);
  std::fill_n(b.depth_m.ptr<float>(), b.depth_m.total(), std::numeric_limits<float>::infinity());
  return b;
}

Status RasterizeSilhouette(const ScreenMesh& mesh, const RasterOptions& options, cv::Mat* mask) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  POSEWATCH_RETURN_IF_ERROR(CheckMask(mask));
  const Limits lim = MakeLimits(mask->cols, mask->rows, options);
  Scratch& s = ThreadScratch();
  POSEWATCH_RETURN_IF_ERROR(PrepareFromScreen(mesh, lim, s));
  MaskWriter w = MakeMaskWriter(*mask);
  return RasterizeFaces(s, mesh.num_vertices, mesh.faces, mesh.num_faces, lim, ScreenSource{mesh.xy_px}, w);
}

Status RasterizeFaceIds(const ScreenMesh& mesh, const RasterOptions& options, FaceIdBuffer* buffer) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  POSEWATCH_RETURN_IF_ERROR(CheckBuffer(buffer));
  const Limits lim = MakeLimits(buffer->face_id.cols, buffer->face_id.rows, options);
  Scratch& s = ThreadScratch();
  POSEWATCH_RETURN_IF_ERROR(PrepareFromScreen(mesh, lim, s));
  FaceWriter w = MakeFaceWriter(*buffer);
  return RasterizeFaces(s, mesh.num_vertices, mesh.faces, mesh.num_faces, lim, ScreenSource{mesh.xy_px}, w);
}

StatusOr<cv::Mat> RenderSilhouette(const geometry::Points3f& vertices_m, const geometry::Faces& faces,
                                   const geometry::PinholeCamera& camera, int width, int height,
                                   const RasterOptions& options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  POSEWATCH_RETURN_IF_ERROR(CheckSize(width, height));
  const Limits lim = MakeLimits(width, height, options);
  Scratch& s = ThreadScratch();
  POSEWATCH_RETURN_IF_ERROR(PrepareFromCamera(vertices_m, camera, lim, s));
  cv::Mat mask(height, width, CV_8UC1, cv::Scalar(0));
  MaskWriter w = MakeMaskWriter(mask);
  POSEWATCH_RETURN_IF_ERROR(RasterizeFaces(s, vertices_m.rows(), faces.data(), faces.rows(), lim,
                                           CameraSource{&vertices_m, &camera}, w));
  return mask;
}

StatusOr<cv::Mat> RenderSilhouetteWeak(const geometry::Points3f& vertices_m, const geometry::Faces& faces,
                                       const geometry::WeakPerspectiveCamera& camera, int crop_size,
                                       const RasterOptions& options) {
  if (!camera.IsFinite()) {
    return base::InvalidArgumentError("weak-perspective camera is not finite (s = " + std::to_string(camera.s) +
                                      ", tx = " + std::to_string(camera.tx) + ", ty = " + std::to_string(camera.ty) +
                                      ")");
  }
  POSEWATCH_RETURN_IF_ERROR(CheckSize(crop_size, crop_size));
  if (camera.s == 0.0) {  // the perspective equivalent sits at infinite depth: beyond any far plane
    POSEWATCH_RETURN_IF_ERROR(options.Validate());
    for (Eigen::Index i = 0; i < vertices_m.rows(); ++i) {
      if (!vertices_m.row(i).allFinite()) {
        return base::InvalidArgumentError("vertex " + std::to_string(i) + " is not finite");
      }
    }
    return cv::Mat(crop_size, crop_size, CV_8UC1, cv::Scalar(0));
  }
  return RenderSilhouette(vertices_m, faces, camera.ToPerspective(geometry::kGraphCmrFocalPx, crop_size), crop_size,
                          crop_size, options);
}

StatusOr<FaceIdBuffer> RenderFaceIds(const geometry::Points3f& vertices_m, const geometry::Faces& faces,
                                     const geometry::PinholeCamera& camera, int width, int height,
                                     const RasterOptions& options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  POSEWATCH_RETURN_IF_ERROR(CheckSize(width, height));
  const Limits lim = MakeLimits(width, height, options);
  Scratch& s = ThreadScratch();
  POSEWATCH_RETURN_IF_ERROR(PrepareFromCamera(vertices_m, camera, lim, s));
  FaceIdBuffer buffer = FaceIdBuffer::Cleared(width, height);
  FaceWriter w = MakeFaceWriter(buffer);
  POSEWATCH_RETURN_IF_ERROR(RasterizeFaces(s, vertices_m.rows(), faces.data(), faces.rows(), lim,
                                           CameraSource{&vertices_m, &camera}, w));
  return buffer;
}

}  // namespace posewatch::render
