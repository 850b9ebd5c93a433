// posewatch/body/mesh_topology.h — is a triangle mesh a closed, oriented, connected surface?
//
// Used to check the built-in body model (and any user model) before rendering silhouettes from it:
//
//   body::MeshTopology topo = body::AnalyzeTopology(model.faces(), model.num_vertices());
//   if (!topo.IsTopologicalSphere()) POSEWATCH_LOG(kWarning) << topo.Summary();
//
// Thread-safety: pure function.
#pragma once

#include <cstdint>
#include <string>

#include "posewatch/geometry/types.h"

namespace posewatch::body {

struct MeshTopology {
  int64_t num_vertices = 0;              ///< vertices referenced by at least one face
  int64_t num_unreferenced_vertices = 0; ///< vertices in [0,V) used by no face
  int64_t num_faces = 0;
  int64_t num_edges = 0;                 ///< distinct undirected edges
  int64_t num_boundary_edges = 0;        ///< edges used by exactly one face (holes)
  int64_t num_nonmanifold_edges = 0;     ///< edges used by three or more faces
  int64_t num_misoriented_edges = 0;     ///< two-face edges traversed in the same direction by both faces
  int64_t num_nonmanifold_vertices = 0;  ///< vertices whose faces do not form a single fan (pinch points)
  int64_t num_degenerate_faces = 0;      ///< faces repeating a vertex index
  int64_t num_invalid_indices = 0;       ///< face indices outside [0, V)
  int64_t num_components = 0;            ///< connected components of the face graph (via shared vertices)
  int64_t euler_characteristic = 0;      ///< V - E + F over referenced vertices
  /// True when the mesh is a single closed, consistently oriented 2-manifold of genus 0 (a topological sphere):
  /// every edge shared by exactly two faces traversing it in opposite directions, no pinch vertices, one
  /// component, Euler characteristic 2, no degenerate faces, no invalid indices, no unreferenced vertices.
  bool IsTopologicalSphere() const;
  /// One line listing the counts.
  std::string Summary() const;
};

/// Counts the above for `faces` [F,3] over `num_vertices` vertices. Never fails; invalid indices are counted
/// and skipped.
MeshTopology AnalyzeTopology(const geometry::Faces& faces, int64_t num_vertices);

/// Signed volume enclosed by a closed mesh, m^3 (positive when faces are counter-clockwise seen from outside).
double SignedVolume(const geometry::Points3f& vertices, const geometry::Faces& faces);

}  // namespace posewatch::body
