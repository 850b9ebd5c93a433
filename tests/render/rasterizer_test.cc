#include "posewatch/render/rasterizer.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <thread>
#include <vector>

#include "posewatch/base/rng.h"
#include "render/test_meshes.h"

namespace posewatch::render {
namespace {

using geometry::Faces;
using geometry::Points3f;

// ---------------------------------------------------------------------------------------------------------
// Brute-force reference: the documented rule executed literally for every pixel of the image and every
// face, with each edge function evaluated directly (no bounding box, no incremental stepping, no spans).
// ---------------------------------------------------------------------------------------------------------
struct SoupMesh {
  std::vector<float> xy;     // [V,2]
  std::vector<float> depth;  // [V]
  std::vector<int32_t> faces;
  ScreenMesh View() const {
    return ScreenMesh{xy.data(), depth.data(), static_cast<int64_t>(depth.size()), faces.data(),
                      static_cast<int64_t>(faces.size() / 3)};
  }
  int AddVertex(double x, double y, double z) {
    xy.push_back(static_cast<float>(x));
    xy.push_back(static_cast<float>(y));
    depth.push_back(static_cast<float>(z));
    return static_cast<int>(depth.size()) - 1;
  }
  void AddTriangle(double x0, double y0, double x1, double y1, double x2, double y2, double z0 = 1.0,
                   double z1 = 1.0, double z2 = 1.0) {
    const int a = AddVertex(x0, y0, z0), b = AddVertex(x1, y1, z1), c = AddVertex(x2, y2, z2);
    faces.insert(faces.end(), {a, b, c});
  }
};

constexpr double kGuard = 2097152.0;

// Calls fn(r, c, z) for each pixel the face covers under the rule; z is the (float-rounded) depth.
template <class Fn>
void ReferenceFace(const SoupMesh& m, int f, int width, int height, const RasterOptions& opt, Fn fn) {
  int idx[3] = {m.faces[3 * f], m.faces[3 * f + 1], m.faces[3 * f + 2]};
  double z[3], x[3], y[3];
  bool in_range = true, guard = false;
  for (int k = 0; k < 3; ++k) {
    x[k] = m.xy[2 * idx[k]];
    y[k] = m.xy[2 * idx[k] + 1];
    z[k] = m.depth[idx[k]];
    if (!(z[k] > 0.0)) return;
    if (!(z[k] > opt.z_near_m && z[k] < opt.z_far_m)) in_range = false;
    if (!(std::abs(x[k]) <= kGuard && std::abs(y[k]) <= kGuard)) guard = true;
  }
  float iz[3] = {static_cast<float>(1.0 / z[0]), static_cast<float>(1.0 / z[1]), static_cast<float>(1.0 / z[2])};
  const double zmax = std::max({float(z[0]), float(z[1]), float(z[2])});
  const double zmin = std::min({float(z[0]), float(z[1]), float(z[2])});
  if (!in_range && (zmax <= opt.z_near_m || zmin >= opt.z_far_m)) return;
  if (guard) {
    double area = (x[1] - x[0]) * (y[2] - y[0]) - (y[1] - y[0]) * (x[2] - x[0]);
    if (!std::isfinite(area) || area == 0) return;
    if (area < 0) {
      std::swap(x[1], x[2]);
      std::swap(y[1], y[2]);
      std::swap(iz[1], iz[2]);
      area = -area;
    }
    for (int r = 0; r < height; ++r) {
      for (int c = 0; c < width; ++c) {
        const double px = c + 0.5, py = r + 0.5;
        const double e0 = (x[2] - x[1]) * (py - y[1]) - (y[2] - y[1]) * (px - x[1]);
        const double e1 = (x[0] - x[2]) * (py - y[2]) - (y[0] - y[2]) * (px - x[2]);
        const double e2 = (x[1] - x[0]) * (py - y[0]) - (y[1] - y[0]) * (px - x[0]);
        if (e0 >= 0 && e1 >= 0 && e2 >= 0) {
          const double zz = 1.0 / ((e0 * iz[0] + e1 * iz[1] + e2 * iz[2]) * (1.0 / area));
          if (zz > opt.z_near_m && zz < opt.z_far_m) fn(r, c, static_cast<float>(zz));
        }
      }
    }
    return;
  }
  int64_t X[3], Y[3];
  for (int k = 0; k < 3; ++k) {
    X[k] = static_cast<int64_t>(std::nearbyint(x[k] * 256.0));
    Y[k] = static_cast<int64_t>(std::nearbyint(y[k] * 256.0));
  }
  int64_t area = (X[1] - X[0]) * (Y[2] - Y[0]) - (Y[1] - Y[0]) * (X[2] - X[0]);
  if (area == 0) return;
  if (area < 0) {
    std::swap(X[1], X[2]);
    std::swap(Y[1], Y[2]);
    std::swap(iz[1], iz[2]);
    area = -area;
  }
  for (int r = 0; r < height; ++r) {
    for (int c = 0; c < width; ++c) {
      const int64_t px = 256 * c + 128, py = 256 * r + 128;
      const int64_t e0 = (X[2] - X[1]) * (py - Y[1]) - (Y[2] - Y[1]) * (px - X[1]);
      const int64_t e1 = (X[0] - X[2]) * (py - Y[2]) - (Y[0] - Y[2]) * (px - X[2]);
      const int64_t e2 = (X[1] - X[0]) * (py - Y[0]) - (Y[1] - Y[0]) * (px - X[0]);
      if (e0 < 0 || e1 < 0 || e2 < 0) continue;
      const double zz = 1.0 / ((double(e0) * iz[0] + double(e1) * iz[1] + double(e2) * iz[2]) * (1.0 / double(area)));
      if (in_range || (zz > opt.z_near_m && zz < opt.z_far_m)) fn(r, c, static_cast<float>(zz));
    }
  }
}

cv::Mat ReferenceSilhouette(const SoupMesh& m, int width, int height, const RasterOptions& opt = {}) {
  cv::Mat mask(height, width, CV_8UC1, cv::Scalar(0));
  for (size_t f = 0; f < m.faces.size() / 3; ++f) {
    ReferenceFace(m, static_cast<int>(f), width, height, opt, [&](int r, int c, float) { mask.at<uint8_t>(r, c) = 255; });
  }
  return mask;
}

FaceIdBuffer ReferenceFaceIds(const SoupMesh& m, int width, int height, const RasterOptions& opt = {}) {
  FaceIdBuffer b = FaceIdBuffer::Cleared(width, height);
  for (size_t f = 0; f < m.faces.size() / 3; ++f) {
    ReferenceFace(m, static_cast<int>(f), width, height, opt, [&](int r, int c, float z) {
      if (z < b.depth_m.at<float>(r, c)) {
        b.depth_m.at<float>(r, c) = z;
        b.face_id.at<int32_t>(r, c) = static_cast<int32_t>(f);
      }
    });
  }
  return b;
}

cv::Mat Rasterize(const SoupMesh& m, int width, int height, const RasterOptions& opt = {}) {
  cv::Mat mask(height, width, CV_8UC1, cv::Scalar(0));
  const base::Status s = RasterizeSilhouette(m.View(), opt, &mask);
  EXPECT_TRUE(s.ok()) << s.ToString();
  return mask;
}

int64_t CountDiff(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat d;
  cv::compare(a, b, d, cv::CMP_NE);
  return cv::countNonZero(d);
}

// A random soup of every kind of triangle the rasterizer must get right.
SoupMesh RandomSoup(uint64_t seed, int n, int width, int height, bool with_depth) {
  base::Rng rng(seed);
  SoupMesh m;
  auto depth = [&]() { return with_depth ? rng.Uniform(0.5, 20.0) : 1.0; };
  for (int i = 0; i < n; ++i) {
    const int kind = static_cast<int>(rng.UniformInt(8));
    const double cx = rng.Uniform(-40.0, width + 40.0), cy = rng.Uniform(-40.0, height + 40.0);
    switch (kind) {
      case 0: {  // tiny, 1-20 px^2 (the common case of a body mesh)
        const double s = rng.Uniform(0.5, 6.0);
        m.AddTriangle(cx, cy, cx + rng.Uniform(-s, s), cy + rng.Uniform(-s, s), cx + rng.Uniform(-s, s),
                      cy + rng.Uniform(-s, s), depth(), depth(), depth());
        break;
      }
      case 1: {  // sliver: long and thin
        const double len = rng.Uniform(10.0, 200.0), ang = rng.Uniform(0, 2 * M_PI), w = rng.Uniform(0.0, 0.8);
        const double dx = std::cos(ang), dy = std::sin(ang);
        m.AddTriangle(cx, cy, cx + len * dx, cy + len * dy, cx + 0.5 * len * dx - w * dy, cy + 0.5 * len * dy + w * dx,
                      depth(), depth(), depth());
        break;
      }
      case 2:  // big, often partly outside the image
        m.AddTriangle(rng.Uniform(-300, width + 300), rng.Uniform(-300, height + 300), rng.Uniform(-300, width + 300),
                      rng.Uniform(-300, height + 300), rng.Uniform(-300, width + 300),
                      rng.Uniform(-300, height + 300), depth(), depth(), depth());
        break;
      case 3:  // entirely off-image
        m.AddTriangle(-50 - rng.Uniform(0, 30), cy, -20, cy + 10, -30, cy - 15);
        break;
      case 4: {  // degenerate: collinear, exactly on pixel-centre lines, or repeated vertex
        const double t = rng.Uniform(1, 30);
        const double x0 = std::floor(cx) + 0.5, y0 = std::floor(cy) + 0.5;
        if (rng.Bernoulli(0.5)) {
          m.AddTriangle(x0, y0, x0 + t, y0 + t, x0 + 2 * t, y0 + 2 * t);
        } else {
          m.AddTriangle(x0, y0, x0, y0, x0 + t, y0 + 3);
        }
        break;
      }
      case 5: {  // vertices on the pixel-centre lattice and on pixel corners (exact ties with the rule)
        auto snap = [&](double v) { return std::floor(v) + (rng.Bernoulli(0.5) ? 0.5 : 0.0); };
        const double s = rng.Uniform(1.0, 25.0);
        m.AddTriangle(snap(cx), snap(cy), snap(cx + s), snap(cy), snap(cx), snap(cy + s), depth(), depth(), depth());
        break;
      }
      case 6: {  // medium, either winding
        const double s = rng.Uniform(5.0, 60.0);
        m.AddTriangle(cx, cy, cx + rng.Uniform(-s, s), cy + rng.Uniform(-s, s), cx + rng.Uniform(-s, s),
                      cy + rng.Uniform(-s, s), depth(), depth(), depth());
        break;
      }
      default: {  // wide and short: the row-span path
        const double w = rng.Uniform(12.0, 150.0), h = rng.Uniform(0.3, 6.0);
        m.AddTriangle(cx, cy, cx + w, cy + rng.Uniform(-h, h), cx + rng.Uniform(0, w), cy + h, depth(), depth(),
                      depth());
        break;
      }
    }
  }
  return m;
}

// ------------------------------------------------------------------------------------------------ options

TEST(RasterOptions, DefaultsAreValidAndMatchGraphCmr) {
  RasterOptions o;
  EXPECT_TRUE(o.Validate().ok());
  EXPECT_DOUBLE_EQ(o.z_near_m, 0.1);
  EXPECT_DOUBLE_EQ(o.z_far_m, 100.0);
}

TEST(RasterOptions, RejectsNonPositiveOrNaNNear) {
  for (double near : {0.0, -1.0, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    RasterOptions o;
    o.z_near_m = near;
    EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument) << near;
  }
}

TEST(RasterOptions, RejectsFarNotBeyondNear) {
  RasterOptions o;
  o.z_far_m = 0.1;
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
  o.z_far_m = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
  o.z_far_m = std::numeric_limits<double>::infinity();
  EXPECT_TRUE(o.Validate().ok());
}

// ------------------------------------------------------------------------------- exactness vs reference

TEST(RasterizeSilhouette, EqualsBruteForceReferenceOnRandomSoups) {
  for (uint64_t seed = 1; seed <= 6; ++seed) {
    const int width = 160 + 17 * static_cast<int>(seed), height = 120 + 9 * static_cast<int>(seed);
    const SoupMesh m = RandomSoup(seed, 400, width, height, /*with_depth=*/false);
    EXPECT_EQ(CountDiff(Rasterize(m, width, height), ReferenceSilhouette(m, width, height)), 0) << "seed " << seed;
  }
}

TEST(RasterizeSilhouette, EqualsBruteForceReferenceWithDepthClipping) {
  RasterOptions opt;
  opt.z_near_m = 2.0;
  opt.z_far_m = 12.0;  // the soup's depths span 0.5..20: many triangles straddle a plane
  for (uint64_t seed = 10; seed <= 13; ++seed) {
    const SoupMesh m = RandomSoup(seed, 400, 200, 150, /*with_depth=*/true);
    const cv::Mat got = Rasterize(m, 200, 150, opt);
    EXPECT_EQ(CountDiff(got, ReferenceSilhouette(m, 200, 150, opt)), 0) << "seed " << seed;
    EXPECT_GT(cv::countNonZero(got), 0);
  }
}

TEST(RasterizeSilhouette, DiffersFromUnroundedRuleOnlyWithinRoundingOfAnEdge) {
  // The 1/256 px vertex rounding may flip a pixel only if its centre lies within ~1/256 px of an edge.
  const SoupMesh m = RandomSoup(21, 400, 224, 224, false);
  const cv::Mat got = Rasterize(m, 224, 224);
  cv::Mat exact(224, 224, CV_8UC1, cv::Scalar(0)), near_edge(224, 224, CV_8UC1, cv::Scalar(0));
  for (size_t f = 0; f < m.faces.size() / 3; ++f) {
    double x[3], y[3];
    for (int k = 0; k < 3; ++k) {
      x[k] = m.xy[2 * m.faces[3 * f + k]];
      y[k] = m.xy[2 * m.faces[3 * f + k] + 1];
    }
    const double area = (x[1] - x[0]) * (y[2] - y[0]) - (y[1] - y[0]) * (x[2] - x[0]);
    for (int r = 0; r < 224; ++r) {
      for (int c = 0; c < 224; ++c) {
        const double px = c + 0.5, py = r + 0.5;
        bool inside = area != 0, close = false;
        for (int k = 0; k < 3; ++k) {
          const int a = k, b = (k + 1) % 3;
          const double e = (x[b] - x[a]) * (py - y[a]) - (y[b] - y[a]) * (px - x[a]);
          const double len = std::hypot(x[b] - x[a], y[b] - y[a]);
          if (area != 0 && e * area < 0) inside = false;
          if (len > 0 && std::abs(e) / len < 0.02) close = true;
          if (len == 0 && std::hypot(px - x[a], py - y[a]) < 0.02) close = true;
        }
        if (inside) exact.at<uint8_t>(r, c) = 255;
        if (close || std::abs(area) < 0.05) near_edge.at<uint8_t>(r, c) = 255;
      }
    }
  }
  int64_t diff_far_from_edges = 0;
  for (int r = 0; r < 224; ++r) {
    for (int c = 0; c < 224; ++c) {
      if (got.at<uint8_t>(r, c) != exact.at<uint8_t>(r, c) && near_edge.at<uint8_t>(r, c) == 0) {
        ++diff_far_from_edges;
      }
    }
  }
  EXPECT_EQ(diff_far_from_edges, 0);
  EXPECT_GT(cv::countNonZero(exact), 1000);
}

TEST(RasterizeSilhouette, GuardBandTrianglesFollowTheFloat64Rule) {
  SoupMesh m;
  m.AddTriangle(-3.0e6, 40.0, 90.0, 10.0, 100.0, 120.0);  // one vertex far beyond the 2^21 px guard band
  m.AddTriangle(50.0, -1e9, 60.0, 200.0, 10.0, 150.0);
  const cv::Mat got = Rasterize(m, 128, 128);
  EXPECT_EQ(CountDiff(got, ReferenceSilhouette(m, 128, 128)), 0);
  EXPECT_GT(cv::countNonZero(got), 1000);
}

// ------------------------------------------------------------------------------------------ hand cases

TEST(RasterizeSilhouette, SquareOfTwoTrianglesCoversExactlyItsPixelCentres) {
  SoupMesh m;
  m.AddTriangle(1, 1, 5, 1, 5, 5);
  m.AddTriangle(1, 1, 5, 5, 1, 5);
  const cv::Mat got = Rasterize(m, 8, 8);
  cv::Mat expected(8, 8, CV_8UC1, cv::Scalar(0));
  expected(cv::Rect(1, 1, 4, 4)).setTo(255);  // centres 1.5 .. 4.5 lie in [1, 5]
  EXPECT_EQ(CountDiff(got, expected), 0);
}

TEST(RasterizeSilhouette, EdgesThroughPixelCentresAreInclusiveForBothWindings) {
  for (bool flip : {false, true}) {
    SoupMesh m;
    if (flip) {
      m.AddTriangle(0.5, 0.5, 0.5, 3.5, 3.5, 0.5);
    } else {
      m.AddTriangle(0.5, 0.5, 3.5, 0.5, 0.5, 3.5);
    }
    const cv::Mat got = Rasterize(m, 6, 6);
    cv::Mat expected(6, 6, CV_8UC1, cv::Scalar(0));
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c + r <= 3; ++c) expected.at<uint8_t>(r, c) = 255;  // the hypotenuse c + r = 3 included
    }
    EXPECT_EQ(CountDiff(got, expected), 0) << "flip " << flip;
    EXPECT_EQ(cv::countNonZero(got), 10);
  }
}

TEST(RasterizeSilhouette, OverlappingTrianglesUnionWithoutCancellation) {
  SoupMesh a, b, both;
  a.AddTriangle(2, 2, 30, 4, 10, 28);
  b.AddTriangle(5, 25, 8, 3, 31, 20);
  both = a;
  both.AddTriangle(5, 25, 8, 3, 31, 20);
  const cv::Mat ma = Rasterize(a, 32, 32), mb = Rasterize(b, 32, 32), mab = Rasterize(both, 32, 32);
  cv::Mat expected;
  cv::bitwise_or(ma, mb, expected);
  EXPECT_EQ(CountDiff(mab, expected), 0);
  cv::Mat overlap;
  cv::bitwise_and(ma, mb, overlap);
  EXPECT_GT(cv::countNonZero(overlap), 50);  // the overlap exists and is filled
}

TEST(RasterizeSilhouette, TriangleStraddlingTheBorderIsClippedToTheImage) {
  SoupMesh m;
  m.AddTriangle(-100, -100, 300, 50, 50, 300);
  const cv::Mat got = Rasterize(m, 64, 48);
  EXPECT_EQ(CountDiff(got, ReferenceSilhouette(m, 64, 48)), 0);
  EXPECT_EQ(got.at<uint8_t>(0, 0), 255);
  EXPECT_EQ(got.at<uint8_t>(47, 63), 255);  // the whole image lies inside
  EXPECT_EQ(cv::countNonZero(got), 64 * 48);
}

TEST(RasterizeSilhouette, TriangleFullyOutsideDrawsNothing) {
  SoupMesh m;
  m.AddTriangle(-10, -10, -1, -10, -5, -1);
  m.AddTriangle(70, 10, 90, 10, 80, 30);
  EXPECT_EQ(cv::countNonZero(Rasterize(m, 64, 48)), 0);
}

TEST(RasterizeSilhouette, ZeroAreaTrianglesCoverNothing) {
  SoupMesh m;
  m.AddTriangle(0.5, 0.5, 5.5, 5.5, 10.5, 10.5);  // collinear, through pixel centres
  m.AddTriangle(3.5, 3.5, 3.5, 3.5, 9.5, 1.5);    // repeated vertex
  m.AddTriangle(2.5, 2.5, 2.5, 2.5, 2.5, 2.5);    // a point on a pixel centre
  EXPECT_EQ(cv::countNonZero(Rasterize(m, 16, 16)), 0);
}

TEST(RasterizeSilhouette, SliverAlongPixelCentresCoversItsEdge) {
  SoupMesh m;
  m.AddTriangle(0.5, 0.5, 10.5, 0.5, 10.5, 0.5 + 1.0 / 256.0);  // area > 0 after rounding
  const cv::Mat got = Rasterize(m, 16, 4);
  EXPECT_EQ(cv::countNonZero(got.row(0)), 11);
  EXPECT_EQ(cv::countNonZero(got), 11);
}

TEST(RasterizeSilhouette, LeavesExistingMaskPixelsSet) {
  cv::Mat mask(8, 8, CV_8UC1, cv::Scalar(0));
  mask.at<uint8_t>(7, 7) = 255;
  SoupMesh m;
  m.AddTriangle(0, 0, 3, 0, 0, 3);
  ASSERT_TRUE(RasterizeSilhouette(m.View(), {}, &mask).ok());
  EXPECT_EQ(mask.at<uint8_t>(7, 7), 255);
  EXPECT_EQ(mask.at<uint8_t>(0, 0), 255);
}

// --------------------------------------------------------------------------------------------- depth rule

TEST(RasterizeSilhouette, TrianglesBeyondFarOrBeforeNearVanish) {
  SoupMesh m;
  m.AddTriangle(0, 0, 20, 0, 0, 20, 100.0, 150.0, 120.0);  // all >= far (100 exactly is excluded too)
  m.AddTriangle(0, 0, 20, 0, 0, 20, 0.05, 0.1, 0.02);      // all <= near
  m.AddTriangle(0, 0, 20, 0, 0, 20, -1.0, 5.0, 5.0);       // a vertex behind the camera: dropped whole
  EXPECT_EQ(cv::countNonZero(Rasterize(m, 32, 32)), 0);
}

TEST(RasterizeSilhouette, StraddlingTriangleIsClippedPerPixel) {
  SoupMesh m;
  m.AddTriangle(0, 0, 64, 0, 0, 64, 50.0, 150.0, 50.0);  // depth grows with x across the far plane
  const cv::Mat got = Rasterize(m, 64, 64);
  EXPECT_EQ(CountDiff(got, ReferenceSilhouette(m, 64, 64)), 0);
  const int n = cv::countNonZero(got);
  EXPECT_GT(n, 100);
  EXPECT_LT(n, 64 * 65 / 2 - 100);
  // Along row 0: 1/z is linear in x, 1/z = 1/50 + (x/64)(1/150 - 1/50): z < 100 iff x < 48.
  EXPECT_EQ(got.at<uint8_t>(0, 46), 255);
  EXPECT_EQ(got.at<uint8_t>(0, 48), 0);
}

// ------------------------------------------------------------------------------------------- face ids

TEST(RasterizeFaceIds, EqualsBruteForceReferenceOnRandomSoups) {
  RasterOptions opt;
  opt.z_near_m = 1.0;
  opt.z_far_m = 15.0;
  for (uint64_t seed = 30; seed <= 33; ++seed) {
    const SoupMesh m = RandomSoup(seed, 300, 150, 110, true);
    FaceIdBuffer got = FaceIdBuffer::Cleared(150, 110);
    ASSERT_TRUE(RasterizeFaceIds(m.View(), opt, &got).ok());
    const FaceIdBuffer ref = ReferenceFaceIds(m, 150, 110, opt);
    cv::Mat d;
    cv::compare(got.face_id, ref.face_id, d, cv::CMP_NE);
    EXPECT_EQ(cv::countNonZero(d), 0) << "seed " << seed;
    cv::Mat covered = got.face_id >= 0;
    EXPECT_GT(cv::countNonZero(covered), 0);
    for (int r = 0; r < 110; ++r) {
      for (int c = 0; c < 150; ++c) {
        EXPECT_EQ(got.depth_m.at<float>(r, c), ref.depth_m.at<float>(r, c));
      }
    }
  }
}

TEST(RasterizeFaceIds, NearestFaceWinsWhateverTheOrder) {
  for (bool near_first : {false, true}) {
    SoupMesh m;
    const double z_a = near_first ? 2.0 : 5.0, z_b = near_first ? 5.0 : 2.0;
    m.AddTriangle(0, 0, 20, 0, 0, 20, z_a, z_a, z_a);  // face 0
    m.AddTriangle(0, 0, 20, 0, 20, 20, z_b, z_b, z_b);  // face 1
    FaceIdBuffer b = FaceIdBuffer::Cleared(24, 24);
    ASSERT_TRUE(RasterizeFaceIds(m.View(), {}, &b).ok());
    EXPECT_EQ(b.face_id.at<int32_t>(2, 10), near_first ? 0 : 1);  // overlap
    EXPECT_FLOAT_EQ(b.depth_m.at<float>(2, 10), 2.0f);
    EXPECT_EQ(b.face_id.at<int32_t>(15, 2), 0);  // only face 0
    EXPECT_EQ(b.face_id.at<int32_t>(15, 18), 1);  // only face 1
    EXPECT_EQ(b.face_id.at<int32_t>(23, 23), -1);
    EXPECT_TRUE(std::isinf(b.depth_m.at<float>(23, 23)));
  }
}

TEST(RasterizeFaceIds, EqualDepthGoesToLowerFaceIndex) {
  SoupMesh m;
  m.AddTriangle(0, 0, 20, 0, 0, 20, 3.0, 3.0, 3.0);
  m.AddTriangle(0, 0, 20, 0, 20, 20, 3.0, 3.0, 3.0);
  FaceIdBuffer b = FaceIdBuffer::Cleared(24, 24);
  ASSERT_TRUE(RasterizeFaceIds(m.View(), {}, &b).ok());
  EXPECT_EQ(b.face_id.at<int32_t>(2, 10), 0);
}

TEST(RenderFaceIds, DepthIsPerspectiveCorrectOnATiltedPlane) {
  // Plane Z = 2 + 0.5 X (model = camera frame), a quad spanning X, Y in [-0.5, 0.5].
  Points3f V(4, 3);
  auto zed = [](double x) { return 2.0 + 0.5 * x; };
  V << -0.5f, -0.5f, float(zed(-0.5)), 0.5f, -0.5f, float(zed(0.5)), 0.5f, 0.5f, float(zed(0.5)), -0.5f, 0.5f,
      float(zed(-0.5));
  Faces F(2, 3);
  F << 0, 1, 2, 0, 2, 3;
  geometry::PinholeCamera cam;
  cam.fx = cam.fy = 100.0;
  cam.cx = cam.cy = 50.0;
  auto b = RenderFaceIds(V, F, cam, 100, 100);
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  int checked = 0;
  for (int r = 0; r < 100; ++r) {
    for (int c = 0; c < 100; ++c) {
      if (b->face_id.at<int32_t>(r, c) < 0) continue;
      // Ray through the pixel centre: X = z (u - cx) / f, so z = 2 / (1 - 0.5 (u - cx) / f).
      const double u = c + 0.5;
      const double z = 2.0 / (1.0 - 0.5 * (u - 50.0) / 100.0);
      EXPECT_NEAR(b->depth_m.at<float>(r, c), z, 2e-5 * z) << r << "," << c;
      ++checked;
    }
  }
  EXPECT_GT(checked, 1000);
}

// --------------------------------------------------------------------------------- 3D entry points

TEST(RenderSilhouette, MatchesScreenSpaceRasterizationOfProjectedVertices) {
  Points3f V;
  Faces F;
  testing::MakeEllipsoid(24, 16, 0.3, 0.8, 0.2, &V, &F);
  geometry::PinholeCamera cam;
  cam.fx = cam.fy = 150.0;
  cam.cx = 80.0;
  cam.cy = 60.0;
  cam.R = Eigen::Matrix3d::Identity();
  cam.t = Eigen::Vector3d(0.1, 0.0, 2.5);
  auto sil = RenderSilhouette(V, F, cam, 160, 120);
  ASSERT_TRUE(sil.ok());
  Eigen::VectorXf depth;
  const geometry::Points2f uv = cam.Project(V, &depth);
  cv::Mat mask(120, 160, CV_8UC1, cv::Scalar(0));
  ScreenMesh sm{uv.data(), depth.data(), V.rows(), F.data(), F.rows()};
  ASSERT_TRUE(RasterizeSilhouette(sm, {}, &mask).ok());
  // Same rule; only the float rounding of the projected coordinates differs.
  EXPECT_LE(CountDiff(*sil, mask), 3);
  EXPECT_GT(cv::countNonZero(mask), 2000);
}

TEST(RenderSilhouetteWeak, AgreesWithWeakProjectionOfTheVertices) {
  Points3f V;
  Faces F;
  testing::MakeEllipsoid(84, 83, 0.25, 0.85, 0.15, &V, &F);
  ASSERT_EQ(V.rows(), 6890);
  ASSERT_EQ(F.rows(), 13776);
  const geometry::WeakPerspectiveCamera cam{0.9, 0.05, -0.02};
  auto sil = RenderSilhouetteWeak(V, F, cam);
  ASSERT_TRUE(sil.ok());
  ASSERT_EQ(sil->rows, 224);
  ASSERT_EQ(sil->cols, 224);
  const geometry::Points2f uv = cam.Project(V);
  const std::vector<float> ones(V.rows(), 1.0f);
  cv::Mat weak(224, 224, CV_8UC1, cv::Scalar(0));
  ASSERT_TRUE(RasterizeSilhouette(ScreenMesh{uv.data(), ones.data(), V.rows(), F.data(), F.rows()}, {}, &weak).ok());
  cv::Mat inter, uni;
  cv::bitwise_and(*sil, weak, inter);
  cv::bitwise_or(*sil, weak, uni);
  const double iou = double(cv::countNonZero(inter)) / cv::countNonZero(uni);
  EXPECT_GT(iou, 0.97);
  EXPECT_GT(cv::countNonZero(uni), 5000);
}

TEST(RenderSilhouetteWeak, SmallScaleFallsBeyondTheFarPlane) {
  Points3f V;
  Faces F;
  testing::MakeEllipsoid(24, 16, 0.2, 0.6, 0.05, &V, &F);
  // tz = 2 * 5000 / (224 s): s = 0.46 -> 97.0 m (inside), s = 0.44 -> 101.5 m (beyond 100 m).
  auto visible = RenderSilhouetteWeak(V, F, geometry::WeakPerspectiveCamera{0.46, 0, 0});
  ASSERT_TRUE(visible.ok());
  EXPECT_GT(cv::countNonZero(*visible), 100);
  for (double s : {0.44, 0.0, -0.9}) {
    auto empty = RenderSilhouetteWeak(V, F, geometry::WeakPerspectiveCamera{s, 0, 0});
    ASSERT_TRUE(empty.ok()) << s;
    EXPECT_EQ(cv::countNonZero(*empty), 0) << s;
  }
}

TEST(RenderSilhouetteWeak, NonFiniteCameraIsInvalidArgument) {
  Points3f V;
  Faces F;
  testing::MakeEllipsoid(8, 6, 0.2, 0.6, 0.05, &V, &F);
  auto r = RenderSilhouetteWeak(V, F, geometry::WeakPerspectiveCamera{NAN, 0, 0});
  EXPECT_EQ(r.status().code(), base::StatusCode::kInvalidArgument);
}

// -------------------------------------------------------------------------------------------- errors

TEST(RenderSilhouette, NaNVertexIsInvalidArgument) {
  Points3f V;
  Faces F;
  testing::MakeEllipsoid(8, 6, 0.2, 0.6, 0.05, &V, &F);
  V(5, 1) = NAN;
  auto r = RenderSilhouetteWeak(V, F, geometry::WeakPerspectiveCamera{0.9, 0, 0});
  ASSERT_EQ(r.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("vertex 5"), std::string::npos);
  V(5, 1) = INFINITY;
  EXPECT_EQ(RenderSilhouetteWeak(V, F, geometry::WeakPerspectiveCamera{0.9, 0, 0}).status().code(),
            base::StatusCode::kInvalidArgument);
}

TEST(RenderSilhouette, FaceIndexOutOfRangeIsInvalidArgument) {
  Points3f V;
  Faces F;
  testing::MakeEllipsoid(8, 6, 0.2, 0.6, 0.05, &V, &F);
  for (int bad : {static_cast<int>(V.rows()), -1}) {
    Faces G = F;
    G(3, 2) = bad;
    auto r = RenderSilhouetteWeak(V, G, geometry::WeakPerspectiveCamera{0.9, 0, 0});
    ASSERT_EQ(r.status().code(), base::StatusCode::kInvalidArgument);
    EXPECT_NE(r.status().message().find("face 3"), std::string::npos);
  }
}

TEST(RenderSilhouette, BadImageSizeIsInvalidArgument) {
  Points3f V;
  Faces F;
  testing::MakeEllipsoid(8, 6, 0.2, 0.6, 0.05, &V, &F);
  geometry::PinholeCamera cam = geometry::WeakPerspectiveCamera{0.9, 0, 0}.ToPerspective();
  EXPECT_EQ(RenderSilhouette(V, F, cam, 0, 10).status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(RenderSilhouette(V, F, cam, 10, 40000).status().code(), base::StatusCode::kInvalidArgument);
  geometry::PinholeCamera bad;  // zero focal length
  EXPECT_EQ(RenderSilhouette(V, F, bad, 10, 10).status().code(), base::StatusCode::kInvalidArgument);
  RasterOptions opt;
  opt.z_near_m = -1;
  EXPECT_EQ(RenderSilhouette(V, F, cam, 10, 10, opt).status().code(), base::StatusCode::kInvalidArgument);
}

TEST(RasterizeSilhouette, RejectsNaNScreenVertexAndWrongBuffers) {
  SoupMesh m;
  m.AddTriangle(0, 0, 5, 0, 0, 5);
  m.depth[1] = NAN;
  cv::Mat mask(8, 8, CV_8UC1, cv::Scalar(0));
  EXPECT_EQ(RasterizeSilhouette(m.View(), {}, &mask).code(), base::StatusCode::kInvalidArgument);
  m.depth[1] = 1.0f;
  m.xy[0] = NAN;
  EXPECT_EQ(RasterizeSilhouette(m.View(), {}, &mask).code(), base::StatusCode::kInvalidArgument);
  m.xy[0] = 0.0f;
  cv::Mat wrong(8, 8, CV_32FC1);
  EXPECT_EQ(RasterizeSilhouette(m.View(), {}, &wrong).code(), base::StatusCode::kInvalidArgument);
  FaceIdBuffer b;
  EXPECT_EQ(RasterizeFaceIds(m.View(), {}, &b).code(), base::StatusCode::kInvalidArgument);
  EXPECT_TRUE(RasterizeSilhouette(m.View(), {}, &mask).ok());
}

TEST(RenderSilhouette, ConcurrentCallsGiveTheSerialResults) {
  // Each thread has its own scratch; meshes of different sizes make a shared buffer visible.
  std::vector<SoupMesh> meshes;
  std::vector<cv::Mat> serial;
  for (int t = 0; t < 4; ++t) {
    meshes.push_back(RandomSoup(100 + t, 100 + 150 * t, 96, 80, true));
    serial.push_back(Rasterize(meshes.back(), 96, 80));
  }
  std::vector<int64_t> diffs(4, -1);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      int64_t d = 0;
      for (int rep = 0; rep < 20; ++rep) {
        cv::Mat mask(80, 96, CV_8UC1, cv::Scalar(0));
        if (!RasterizeSilhouette(meshes[t].View(), {}, &mask).ok()) d += 1000000;
        d += CountDiff(mask, serial[t]);
      }
      diffs[t] = d;
    });
  }
  for (auto& th : threads) th.join();
  for (int t = 0; t < 4; ++t) EXPECT_EQ(diffs[t], 0) << "thread " << t;
}

TEST(RenderSilhouette, EmptyMeshGivesEmptyMask) {
  Points3f V(0, 3);
  Faces F(0, 3);
  auto r = RenderSilhouetteWeak(V, F, geometry::WeakPerspectiveCamera{0.9, 0, 0});
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(cv::countNonZero(*r), 0);
}

}  // namespace
}  // namespace posewatch::render
