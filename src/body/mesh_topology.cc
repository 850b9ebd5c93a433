// Closed-manifold checks of triangle meshes (edge incidence, orientation, vertex fans, components).
#include "posewatch/body/mesh_topology.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <numeric>
#include <sstream>
#include <unordered_map>
#include <utility>
#include <vector>

namespace posewatch::body {
namespace {

int64_t FindRoot(std::vector<int64_t>& parent, int64_t x) {
  while (parent[static_cast<size_t>(x)] != x) {
    parent[static_cast<size_t>(x)] = parent[static_cast<size_t>(parent[static_cast<size_t>(x)])];
    x = parent[static_cast<size_t>(x)];
  }
  return x;
}

void Unite(std::vector<int64_t>& parent, int64_t a, int64_t b) {
  a = FindRoot(parent, a);
  b = FindRoot(parent, b);
  if (a != b) parent[static_cast<size_t>(std::max(a, b))] = std::min(a, b);
}

}  // namespace

bool MeshTopology::IsTopologicalSphere() const {
  return num_faces > 0 && num_boundary_edges == 0 && num_nonmanifold_edges == 0 && num_misoriented_edges == 0 &&
         num_nonmanifold_vertices == 0 && num_degenerate_faces == 0 && num_invalid_indices == 0 &&
         num_unreferenced_vertices == 0 && num_components == 1 && euler_characteristic == 2;
}

std::string MeshTopology::Summary() const {
  std::ostringstream s;
  s << "V=" << num_vertices << " E=" << num_edges << " F=" << num_faces << " chi=" << euler_characteristic
    << " components=" << num_components << " boundary_edges=" << num_boundary_edges
    << " nonmanifold_edges=" << num_nonmanifold_edges << " misoriented_edges=" << num_misoriented_edges
    << " nonmanifold_vertices=" << num_nonmanifold_vertices << " degenerate_faces=" << num_degenerate_faces
    << " invalid_indices=" << num_invalid_indices << " unreferenced_vertices=" << num_unreferenced_vertices;
  return s.str();
}

namespace {

// The steps of AnalyzeTopology, in the order it runs them; each counts its part of `t`.

// The faces with valid, distinct indices; marks the vertices they use.
std::vector<int64_t> ValidFaces(const geometry::Faces& faces, int64_t V, std::vector<char>* used, MeshTopology* t) {
  std::vector<int64_t> valid_faces;
  valid_faces.reserve(static_cast<size_t>(faces.rows()));
  for (int64_t f = 0; f < faces.rows(); ++f) {
    bool ok = true;
    for (int c = 0; c < 3; ++c) {
      if (faces(f, c) < 0 || faces(f, c) >= V) {
        ++t->num_invalid_indices;
        ok = false;
      }
    }
    if (!ok) continue;
    if (faces(f, 0) == faces(f, 1) || faces(f, 1) == faces(f, 2) || faces(f, 0) == faces(f, 2)) {
      ++t->num_degenerate_faces;
      continue;
    }
    valid_faces.push_back(f);
    for (int c = 0; c < 3; ++c) (*used)[static_cast<size_t>(faces(f, c))] = 1;
  }
  return valid_faces;
}

// Directed half-edges keyed by (min,max); count uses per direction.
void CountEdges(const geometry::Faces& faces, const std::vector<int64_t>& valid_faces, MeshTopology* t) {
  struct EdgeUse {
    int32_t forward = 0;   // traversed min -> max
    int32_t backward = 0;  // traversed max -> min
  };
  std::unordered_map<uint64_t, EdgeUse> edges;
  edges.reserve(valid_faces.size() * 2);
  auto key = [](int64_t a, int64_t b) { return (static_cast<uint64_t>(a) << 32) | static_cast<uint64_t>(b); };
  for (int64_t f : valid_faces) {
    for (int c = 0; c < 3; ++c) {
      const int64_t a = faces(f, c), b = faces(f, (c + 1) % 3);
      EdgeUse& e = edges[key(std::min(a, b), std::max(a, b))];
      if (a < b) ++e.forward; else ++e.backward;
    }
  }
  t->num_edges = static_cast<int64_t>(edges.size());
  for (const auto& [k, e] : edges) {
    const int n = e.forward + e.backward;
    if (n == 1) ++t->num_boundary_edges;
    else if (n > 2) ++t->num_nonmanifold_edges;
    else if (e.forward != 1) ++t->num_misoriented_edges;
  }
}

// Components through shared vertices.
void CountComponents(const geometry::Faces& faces, const std::vector<int64_t>& valid_faces,
                     const std::vector<char>& used, MeshTopology* t) {
  const int64_t V = static_cast<int64_t>(used.size());
  std::vector<int64_t> parent(static_cast<size_t>(V));
  std::iota(parent.begin(), parent.end(), 0);
  for (int64_t f : valid_faces) {
    Unite(parent, faces(f, 0), faces(f, 1));
    Unite(parent, faces(f, 0), faces(f, 2));
  }
  for (int64_t v = 0; v < V; ++v) {
    if (used[static_cast<size_t>(v)] && FindRoot(parent, v) == v) ++t->num_components;
  }
}

// Whether the faces vf around v (two or more), linked through shared edges (v, w), form one connected fan.
bool IsOneFan(const geometry::Faces& faces, int64_t v, const std::vector<int64_t>& vf) {
  // Union faces that share an edge (v, w).
  std::vector<int64_t> fan_parent(vf.size());
  std::iota(fan_parent.begin(), fan_parent.end(), 0);
  std::unordered_map<int64_t, size_t> first_face_with_neighbour;
  for (size_t i = 0; i < vf.size(); ++i) {
    const int64_t f = vf[i];
    for (int c = 0; c < 3; ++c) {
      const int64_t w = faces(f, c);
      if (w == v) continue;
      auto [it, inserted] = first_face_with_neighbour.emplace(w, i);
      if (!inserted) Unite(fan_parent, static_cast<int64_t>(it->second), static_cast<int64_t>(i));
    }
  }
  int64_t roots = 0;
  for (size_t i = 0; i < vf.size(); ++i) {
    if (FindRoot(fan_parent, static_cast<int64_t>(i)) == static_cast<int64_t>(i)) ++roots;
  }
  return roots == 1;
}

// Vertex fans: the faces around v must form one connected fan.
void CountNonManifoldVertices(const geometry::Faces& faces, const std::vector<int64_t>& valid_faces, int64_t V,
                              MeshTopology* t) {
  std::vector<std::vector<int64_t>> vertex_faces(static_cast<size_t>(V));
  for (int64_t f : valid_faces) {
    for (int c = 0; c < 3; ++c) vertex_faces[static_cast<size_t>(faces(f, c))].push_back(f);
  }
  for (int64_t v = 0; v < V; ++v) {
    const auto& vf = vertex_faces[static_cast<size_t>(v)];
    if (vf.size() < 2) {
      if (!vf.empty()) ++t->num_nonmanifold_vertices;  // a lone face cannot close around v
      continue;
    }
    if (!IsOneFan(faces, v, vf)) ++t->num_nonmanifold_vertices;
  }
}

}  // namespace

MeshTopology AnalyzeTopology(const geometry::Faces& faces, int64_t num_vertices) {
  MeshTopology t;
  t.num_faces = faces.rows();
  const int64_t V = std::max<int64_t>(num_vertices, 0);
  std::vector<char> used(static_cast<size_t>(V), 0);
  const std::vector<int64_t> valid_faces = ValidFaces(faces, V, &used, &t);
  for (int64_t v = 0; v < V; ++v) {
    if (used[static_cast<size_t>(v)]) ++t.num_vertices;
  }
  t.num_unreferenced_vertices = V - t.num_vertices;
  CountEdges(faces, valid_faces, &t);
  CountComponents(faces, valid_faces, used, &t);
  CountNonManifoldVertices(faces, valid_faces, V, &t);
  t.euler_characteristic = t.num_vertices - t.num_edges + static_cast<int64_t>(valid_faces.size());
  return t;
}

double SignedVolume(const geometry::Points3f& vertices, const geometry::Faces& faces) {
  double volume = 0.0;
  for (int64_t f = 0; f < faces.rows(); ++f) {
    const Eigen::Vector3d a = vertices.row(faces(f, 0)).cast<double>().transpose();
    const Eigen::Vector3d b = vertices.row(faces(f, 1)).cast<double>().transpose();
    const Eigen::Vector3d c = vertices.row(faces(f, 2)).cast<double>().transpose();
    volume += a.dot(b.cross(c));
  }
  return volume / 6.0;
}

}  // namespace posewatch::body
