// A tiny SMPL-tree body model built in code, for known-answer tests of the forward pass and the loader.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "posewatch/body/body_model.h"
#include "posewatch/body/joint_sets.h"

namespace posewatch::body::testing {

/// V = 50 vertices:
///   0..23   one at each joint, weight 1 on that joint (J_regressor = identity on them, so J_k = v_k);
///   24..47  joint k + a small offset, weight 1 on joint k - 24;
///   48      weight 0.5 on the left shoulder (16) and 0.5 on the left elbow (18);
///   49      weight 0.25 on the pelvis (0) and 0.75 on spine1 (3).
/// B = 2 shape components: 0 moves everything by +0.1 m in y per unit; 1 is a fixed pseudo-random field.
/// posedirs all zero (0x0). 48 faces (vertex triples; topology is irrelevant here).
inline BodyModelData TinyModelData() {
  constexpr int V = 50;
  BodyModelData d;
  d.name = "tiny";
  d.parents = kSmplParents;
  Eigen::Matrix<float, 24, 3, Eigen::RowMajor> J;
  J.row(0) << 0.f, 0.f, 0.f;
  for (int k = 1; k < 24; ++k) {
    const float fk = static_cast<float>(k);
    J.row(k) = J.row(kSmplParents[static_cast<size_t>(k)]) +
               Eigen::RowVector3f(0.1f * std::sin(fk), 0.1f * std::cos(fk), 0.05f * static_cast<float>(k % 3 - 1));
  }
  d.v_template.resize(V, 3);
  d.weights = geometry::MatrixXfR::Zero(V, 24);
  for (int k = 0; k < 24; ++k) {
    d.v_template.row(k) = J.row(k);
    d.weights(k, k) = 1.f;
    d.v_template.row(24 + k) = J.row(k) + Eigen::RowVector3f(0.02f, 0.03f * static_cast<float>(k % 2), -0.01f);
    d.weights(24 + k, k) = 1.f;
  }
  d.v_template.row(48) = 0.5f * (J.row(16) + J.row(18)) + Eigen::RowVector3f(0.f, 0.01f, 0.f);
  d.weights(48, 16) = 0.5f;
  d.weights(48, 18) = 0.5f;
  d.v_template.row(49) = 0.5f * (J.row(0) + J.row(3)) + Eigen::RowVector3f(0.f, 0.f, 0.02f);
  d.weights(49, 0) = 0.25f;
  d.weights(49, 3) = 0.75f;
  d.j_regressor = geometry::MatrixXfR::Zero(24, V);
  for (int k = 0; k < 24; ++k) d.j_regressor(k, k) = 1.f;
  d.shapedirs = geometry::MatrixXfR::Zero(3 * V, 2);
  for (int v = 0; v < V; ++v) {
    d.shapedirs(3 * v + 1, 0) = 0.1f;
    for (int c = 0; c < 3; ++c) d.shapedirs(3 * v + c, 1) = 0.01f * std::sin(static_cast<float>(7 * v + 3 * c));
  }
  d.faces.resize(48, 3);
  for (int f = 0; f < 48; ++f) d.faces.row(f) << f, f + 1, f + 2;
  d.regressors["pair"] = geometry::MatrixXfR::Zero(2, V);
  d.regressors["pair"](0, 24) = 0.5f;  // midpoint of vertices 24 and 25
  d.regressors["pair"](0, 25) = 0.5f;
  d.regressors["pair"](1, 49) = 1.f;
  return d;
}

inline BodyModel TinyModel() {
  base::StatusOr<BodyModel> m = BodyModel::FromData(TinyModelData());
  if (!m.ok()) throw std::logic_error("tiny model invalid: " + m.status().ToString());
  return std::move(m).value();
}

/// A per-test file path under the gtest temporary directory.
inline std::string TempPath(const std::string& name) {
  const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string id = std::string(info->test_suite_name()) + "_" + info->name();
  std::replace(id.begin(), id.end(), '/', '_');  // parameterised tests have '/' in their names
  return ::testing::TempDir() + "/posewatch_body_" + id + "_" + name;
}

}  // namespace posewatch::body::testing
