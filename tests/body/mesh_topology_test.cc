#include "posewatch/body/mesh_topology.h"

#include <gtest/gtest.h>

#include <vector>

namespace posewatch::body {
namespace {

geometry::Faces MakeFaces(const std::vector<std::array<int, 3>>& f) {
  geometry::Faces faces(static_cast<int64_t>(f.size()), 3);
  for (size_t i = 0; i < f.size(); ++i) faces.row(static_cast<int64_t>(i)) << f[i][0], f[i][1], f[i][2];
  return faces;
}

// A tetrahedron with vertices 0..3, counter-clockwise seen from outside.
const std::vector<std::array<int, 3>> kTetra = {{0, 2, 1}, {0, 1, 3}, {1, 2, 3}, {0, 3, 2}};

geometry::Points3f TetraVertices() {
  geometry::Points3f v(4, 3);
  v << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1;
  return v;
}

TEST(MeshTopology, TetrahedronIsATopologicalSphereWithPositiveVolume) {
  const MeshTopology t = AnalyzeTopology(MakeFaces(kTetra), 4);
  EXPECT_TRUE(t.IsTopologicalSphere()) << t.Summary();
  EXPECT_EQ(t.num_edges, 6);
  EXPECT_EQ(t.euler_characteristic, 2);
  EXPECT_NEAR(SignedVolume(TetraVertices(), MakeFaces(kTetra)), 1.0 / 6.0, 1e-12);
}

TEST(MeshTopology, MissingFaceLeavesBoundaryEdges) {
  std::vector<std::array<int, 3>> open(kTetra.begin(), kTetra.end() - 1);
  const MeshTopology t = AnalyzeTopology(MakeFaces(open), 4);
  EXPECT_EQ(t.num_boundary_edges, 3);
  EXPECT_FALSE(t.IsTopologicalSphere());
}

TEST(MeshTopology, FlippedFaceIsMisoriented) {
  std::vector<std::array<int, 3>> f = kTetra;
  std::swap(f[2][0], f[2][1]);
  const MeshTopology t = AnalyzeTopology(MakeFaces(f), 4);
  EXPECT_EQ(t.num_misoriented_edges, 3);
  EXPECT_EQ(t.num_boundary_edges, 0);
  EXPECT_FALSE(t.IsTopologicalSphere());
}

TEST(MeshTopology, TwoSeparateTetrahedraAreTwoComponents) {
  std::vector<std::array<int, 3>> f = kTetra;
  for (const auto& t : kTetra) f.push_back({t[0] + 4, t[1] + 4, t[2] + 4});
  const MeshTopology t = AnalyzeTopology(MakeFaces(f), 8);
  EXPECT_EQ(t.num_components, 2);
  EXPECT_EQ(t.euler_characteristic, 4);
  EXPECT_FALSE(t.IsTopologicalSphere());
}

TEST(MeshTopology, TetrahedraSharingOneVertexMakeAPinchVertex) {
  std::vector<std::array<int, 3>> f = kTetra;
  auto remap = [](int v) { return v == 0 ? 0 : v + 3; };  // second tetrahedron on vertices 0,4,5,6
  for (const auto& t : kTetra) f.push_back({remap(t[0]), remap(t[1]), remap(t[2])});
  const MeshTopology t = AnalyzeTopology(MakeFaces(f), 7);
  EXPECT_EQ(t.num_nonmanifold_vertices, 1);
  EXPECT_EQ(t.num_components, 1);
  EXPECT_FALSE(t.IsTopologicalSphere());
}

TEST(MeshTopology, ThreeFacesOnAnEdgeAreNonManifold) {
  std::vector<std::array<int, 3>> f = kTetra;
  f.push_back({0, 1, 4});
  const MeshTopology t = AnalyzeTopology(MakeFaces(f), 5);
  EXPECT_EQ(t.num_nonmanifold_edges, 1);
  EXPECT_FALSE(t.IsTopologicalSphere());
}

TEST(MeshTopology, TorusHasEulerCharacteristicZero) {
  // A 4 x 4 quad grid with wrap-around in both directions.
  const int n = 4;
  auto id = [&](int i, int j) { return ((i + n) % n) * n + (j + n) % n; };
  std::vector<std::array<int, 3>> f;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      f.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      f.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  }
  const MeshTopology t = AnalyzeTopology(MakeFaces(f), n * n);
  EXPECT_EQ(t.euler_characteristic, 0);
  EXPECT_EQ(t.num_boundary_edges, 0);
  EXPECT_EQ(t.num_misoriented_edges, 0);
  EXPECT_FALSE(t.IsTopologicalSphere()) << "genus 1";
}

TEST(MeshTopology, InvalidDegenerateAndUnreferencedAreCounted) {
  std::vector<std::array<int, 3>> f = kTetra;
  f.push_back({0, 0, 1});
  f.push_back({0, 1, 9});
  const MeshTopology t = AnalyzeTopology(MakeFaces(f), 6);
  EXPECT_EQ(t.num_degenerate_faces, 1);
  EXPECT_EQ(t.num_invalid_indices, 1);
  EXPECT_EQ(t.num_unreferenced_vertices, 2);
  EXPECT_FALSE(t.IsTopologicalSphere());
}

}  // namespace
}  // namespace posewatch::body
