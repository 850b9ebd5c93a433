// Private: polygonisation of an implicit surface on a regular grid (naive surface nets) and small mesh helpers
// used by the built-in model generator.
#pragma once

#include <Eigen/Core>
#include <array>
#include <functional>
#include <vector>

namespace posewatch::body::internal {

/// A regular grid of nodes origin + h * (i, j, k), 0 <= i < nx, ...
struct GridSpec {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  double h = 0.02;
  int nx = 0, ny = 0, nz = 0;
};

/// A quad mesh; each quad is counter-clockwise seen from outside (outside = where the field is positive).
struct QuadMesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<std::array<int, 4>> quads;
};

/// Naive surface nets of the zero level set of `field` (negative inside) sampled at the grid nodes: one vertex
/// per cell with a sign change (at the mean of its edge crossings), one quad per grid edge with a sign change.
/// The field must be positive on the grid's boundary nodes, so the result is closed. Node values that are
/// exactly zero are treated as positive. Deterministic: vertices in cell order (i fastest, then j, then k).
QuadMesh SurfaceNets(const std::function<double(const Eigen::Vector3d&)>& field, const GridSpec& grid);

/// Undirected neighbour lists of a polygon mesh (sorted, no duplicates).
template <size_t N>
std::vector<std::vector<int>> NeighbourLists(int num_vertices, const std::vector<std::array<int, N>>& polygons);

}  // namespace posewatch::body::internal
