// Naive surface nets (Gibson 1998): a dual polygonisation that gives regular quads on smooth surfaces.
#include "body/surface_nets.h"

#include <algorithm>
#include <cstdint>
#include <vector>

namespace posewatch::body::internal {

namespace {

// The steps of SurfaceNets, in the order it runs them, over one grid's indexing.
struct GridIndex {
  const GridSpec& g;
  int64_t nx, ny, nz;
  int64_t cx, cy, cz;  // cells are indexed like their lowest node; (nx-1) x (ny-1) x (nz-1) of them

  explicit GridIndex(const GridSpec& grid)
      : g(grid), nx(grid.nx), ny(grid.ny), nz(grid.nz), cx(grid.nx - 1), cy(grid.ny - 1), cz(grid.nz - 1) {}
  int64_t Node(int64_t i, int64_t j, int64_t k) const { return (k * ny + j) * nx + i; }
  int64_t Cell(int64_t i, int64_t j, int64_t k) const { return (k * cy + j) * cx + i; }
  Eigen::Vector3d Position(int64_t i, int64_t j, int64_t k) const {
    return Eigen::Vector3d(g.origin.x() + g.h * static_cast<double>(i), g.origin.y() + g.h * static_cast<double>(j),
                           g.origin.z() + g.h * static_cast<double>(k));
  }
};

// The field at every node; exact zeros nudged off the surface.
std::vector<double> SampleField(const std::function<double(const Eigen::Vector3d&)>& field, const GridIndex& grid) {
  std::vector<double> value(static_cast<size_t>(grid.nx * grid.ny * grid.nz));
  for (int64_t k = 0; k < grid.nz; ++k) {
    for (int64_t j = 0; j < grid.ny; ++j) {
      for (int64_t i = 0; i < grid.nx; ++i) {
        double f = field(grid.Position(i, j, k));
        if (f == 0.0) f = 1e-12;  // exact zeros would make degenerate crossings
        value[static_cast<size_t>(grid.Node(i, j, k))] = f;
      }
    }
  }
  return value;
}

// One vertex per cell the surface crosses, at the mean of its edges' crossings; returns each cell's vertex
// (-1 for none).
std::vector<int> PlaceCellVertices(const std::vector<double>& value, const GridIndex& grid, QuadMesh* mesh) {
  std::vector<int> cell_vertex(static_cast<size_t>(std::max<int64_t>(grid.cx * grid.cy * grid.cz, 0)), -1);
  static const int kCorner[8][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0},
                                    {0, 0, 1}, {1, 0, 1}, {0, 1, 1}, {1, 1, 1}};
  static const int kEdge[12][2] = {{0, 1}, {2, 3}, {4, 5}, {6, 7}, {0, 2}, {1, 3},
                                   {4, 6}, {5, 7}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
  for (int64_t k = 0; k < grid.cz; ++k) {
    for (int64_t j = 0; j < grid.cy; ++j) {
      for (int64_t i = 0; i < grid.cx; ++i) {
        double f[8];
        int num_inside = 0;
        for (int c = 0; c < 8; ++c) {
          f[c] = value[static_cast<size_t>(grid.Node(i + kCorner[c][0], j + kCorner[c][1], k + kCorner[c][2]))];
          if (f[c] < 0.0) ++num_inside;
        }
        if (num_inside == 0 || num_inside == 8) continue;
        Eigen::Vector3d sum = Eigen::Vector3d::Zero();
        int count = 0;
        for (const auto& e : kEdge) {
          const double f0 = f[e[0]], f1 = f[e[1]];
          if ((f0 < 0.0) == (f1 < 0.0)) continue;
          const double t = f0 / (f0 - f1);
          const Eigen::Vector3d p0(kCorner[e[0]][0], kCorner[e[0]][1], kCorner[e[0]][2]);
          const Eigen::Vector3d p1(kCorner[e[1]][0], kCorner[e[1]][1], kCorner[e[1]][2]);
          sum += p0 + t * (p1 - p0);
          ++count;
        }
        const Eigen::Vector3d local = sum / static_cast<double>(count);
        cell_vertex[static_cast<size_t>(grid.Cell(i, j, k))] = static_cast<int>(mesh->vertices.size());
        mesh->vertices.push_back(grid.Position(i, j, k) + grid.g.h * local);
      }
    }
  }
  return cell_vertex;
}

// One quad per sign-changing grid edge, around the edge, oriented so that its normal points from the inside
// node to the outside node.
void EmitQuads(const std::vector<double>& value, const GridIndex& grid, const std::vector<int>& cell_vertex,
               QuadMesh* mesh) {
  const int64_t nx = grid.nx, ny = grid.ny, nz = grid.nz;
  auto inside = [&](int64_t i, int64_t j, int64_t k) { return value[static_cast<size_t>(grid.Node(i, j, k))] < 0.0; };
  auto cv = [&](int64_t i, int64_t j, int64_t k) { return cell_vertex[static_cast<size_t>(grid.Cell(i, j, k))]; };
  auto emit = [&](bool lower_inside, int a, int b, int c, int d) {
    // (a,b,c,d) has its normal along +axis; flip when the inside node is the upper one.
    if (lower_inside) mesh->quads.push_back({a, b, c, d});
    else mesh->quads.push_back({a, d, c, b});
  };
  for (int64_t k = 1; k < nz - 1; ++k) {
    for (int64_t j = 1; j < ny - 1; ++j) {
      for (int64_t i = 1; i < nx - 1; ++i) {
        const bool in0 = inside(i, j, k);
        // x edge (i,j,k)-(i+1,j,k): cells (i, j-1..j, k-1..k); order with normal +x: y then z.
        if (i + 1 < nx && in0 != inside(i + 1, j, k)) {
          emit(in0, cv(i, j - 1, k - 1), cv(i, j, k - 1), cv(i, j, k), cv(i, j - 1, k));
        }
        // y edge: cells (i-1..i, j, k-1..k); normal +y: z then x.
        if (j + 1 < ny && in0 != inside(i, j + 1, k)) {
          emit(in0, cv(i - 1, j, k - 1), cv(i - 1, j, k), cv(i, j, k), cv(i, j, k - 1));
        }
        // z edge: cells (i-1..i, j-1..j, k); normal +z: x then y.
        if (k + 1 < nz && in0 != inside(i, j, k + 1)) {
          emit(in0, cv(i - 1, j - 1, k), cv(i, j - 1, k), cv(i, j, k), cv(i - 1, j, k));
        }
      }
    }
  }
}

}  // namespace

QuadMesh SurfaceNets(const std::function<double(const Eigen::Vector3d&)>& field, const GridSpec& g) {
  const GridIndex grid(g);
  const std::vector<double> value = SampleField(field, grid);
  QuadMesh mesh;
  const std::vector<int> cell_vertex = PlaceCellVertices(value, grid, &mesh);
  EmitQuads(value, grid, cell_vertex, &mesh);
  return mesh;
}

template <size_t N>
std::vector<std::vector<int>> NeighbourLists(int num_vertices, const std::vector<std::array<int, N>>& polygons) {
  std::vector<std::vector<int>> nb(static_cast<size_t>(num_vertices));
  for (const auto& p : polygons) {
    for (size_t c = 0; c < N; ++c) {
      const int a = p[c], b = p[(c + 1) % N];
      nb[static_cast<size_t>(a)].push_back(b);
      nb[static_cast<size_t>(b)].push_back(a);
    }
  }
  for (auto& l : nb) {
    std::sort(l.begin(), l.end());
    l.erase(std::unique(l.begin(), l.end()), l.end());
  }
  return nb;
}

template std::vector<std::vector<int>> NeighbourLists<3>(int, const std::vector<std::array<int, 3>>&);
template std::vector<std::vector<int>> NeighbourLists<4>(int, const std::vector<std::array<int, 4>>&);

}  // namespace posewatch::body::internal
