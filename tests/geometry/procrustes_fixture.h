// Reader for tests/fixtures/metrics/procrustes_reference.txt (made by make_procrustes_reference.py), shared by the
// geometry and metrics tests.
#pragma once

#include <Eigen/Core>

#include <fstream>
#include <string>
#include <vector>

#include "posewatch/geometry/types.h"

namespace posewatch::testing {

struct ProcrustesCase {
  geometry::Points3d P, G;
  double scale = 0;
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  double rec_mm = 0, mpjpe_mm = 0;
};

/// Returns an empty vector if the file is missing or malformed.
inline std::vector<ProcrustesCase> LoadProcrustesCases() {
  std::ifstream in(std::string(POSEWATCH_TEST_DATA) + "/metrics/procrustes_reference.txt");
  std::vector<ProcrustesCase> cases;
  std::string tag;
  int k = 0;
  if (!(in >> tag >> k) || tag != "cases") return {};
  for (int c = 0; c < k; ++c) {
    ProcrustesCase pc;
    int n = 0;
    if (!(in >> tag >> n) || tag != "n") return {};
    pc.P.resize(n, 3);
    pc.G.resize(n, 3);
    for (int i = 0; i < n; ++i) in >> pc.P(i, 0) >> pc.P(i, 1) >> pc.P(i, 2);
    for (int i = 0; i < n; ++i) in >> pc.G(i, 0) >> pc.G(i, 1) >> pc.G(i, 2);
    in >> tag >> pc.scale;
    for (int i = 0; i < 3; ++i) in >> pc.R(i, 0) >> pc.R(i, 1) >> pc.R(i, 2);
    in >> tag >> pc.t(0) >> pc.t(1) >> pc.t(2);
    in >> tag >> pc.rec_mm >> tag >> pc.mpjpe_mm;
    if (!in) return {};
    cases.push_back(pc);
  }
  return cases;
}

}  // namespace posewatch::testing
