// Small meshes built in code for the render tests (no model files).
#pragma once

#include <cmath>

#include "posewatch/geometry/types.h"

namespace posewatch::testing {

/// A closed UV sphere of radii (rx, ry, rz) centred at the origin: n_lon segments, n_lat - 1 rings between the
/// poles, V = n_lon * (n_lat - 1) + 2, F = 2 * n_lon * (n_lat - 1). n_lon = 84, n_lat = 83 gives SMPL's
/// 6 890 vertices and 13 776 faces. y is the long (vertical, downward image) axis.
inline void MakeEllipsoid(int n_lon, int n_lat, double rx, double ry, double rz, geometry::Points3f* vertices,
                          geometry::Faces* faces) {
  const int rings = n_lat - 1;
  vertices->resize(n_lon * rings + 2, 3);
  int v = 0;
  (*vertices).row(v++) << 0.0f, static_cast<float>(-ry), 0.0f;
  for (int i = 1; i <= rings; ++i) {
    const double theta = M_PI * i / n_lat;
    for (int j = 0; j < n_lon; ++j) {
      const double phi = 2.0 * M_PI * j / n_lon;
      (*vertices).row(v++) << static_cast<float>(rx * std::sin(theta) * std::cos(phi)),
          static_cast<float>(-ry * std::cos(theta)), static_cast<float>(rz * std::sin(theta) * std::sin(phi));
    }
  }
  (*vertices).row(v++) << 0.0f, static_cast<float>(ry), 0.0f;
  const int south = v - 1;
  faces->resize(2 * n_lon * rings, 3);
  int f = 0;
  auto ring = [&](int i, int j) { return 1 + (i - 1) * n_lon + (j % n_lon); };
  for (int j = 0; j < n_lon; ++j) (*faces).row(f++) << 0, ring(1, j + 1), ring(1, j);
  for (int i = 1; i < rings; ++i) {
    for (int j = 0; j < n_lon; ++j) {
      (*faces).row(f++) << ring(i, j), ring(i, j + 1), ring(i + 1, j + 1);
      (*faces).row(f++) << ring(i, j), ring(i + 1, j + 1), ring(i + 1, j);
    }
  }
  for (int j = 0; j < n_lon; ++j) (*faces).row(f++) << south, ring(rings, j), ring(rings, j + 1);
}

}  // namespace posewatch::testing
