// tests/eval/eval_test_util.h — small helpers shared by the eval module's tests.
#pragma once

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdint>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "posewatch/base/rng.h"
#include "posewatch/eval/evaluate.h"
#include "posewatch/eval/loss_kind.h"

namespace posewatch::eval::testing {

/// n values start, start + step, ...
inline std::vector<double> Iota(int n, double start = 1.0, double step = 1.0) {
  std::vector<double> v(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) v[static_cast<size_t>(i)] = start + step * i;
  return v;
}

/// Every value negated.
inline std::vector<double> Negated(std::vector<double> v) {
  for (double& x : v) x = -x;
  return v;
}

/// Tolerance of the known-answer tests.
inline constexpr double kTol = 1e-12;

/// One case of the scipy fixture tests/fixtures/eval/rank_fixture.json (made by tests/fixtures/eval/make_rank_fixture.py).
struct FixtureCase {
  std::string name;
  std::vector<double> x, y;
  nlohmann::json j;
};

inline std::vector<FixtureCase> LoadFixture() {
  std::ifstream f(std::string(POSEWATCH_TEST_DATA) + "/eval/rank_fixture.json");
  EXPECT_TRUE(f.good()) << "missing tests/fixtures/eval/rank_fixture.json";
  nlohmann::json j;
  f >> j;
  std::vector<FixtureCase> cases;
  for (const auto& c : j.at("cases")) {
    FixtureCase fc;
    fc.name = c.at("name").get<std::string>();
    for (const auto& v : c.at("x")) fc.x.push_back(v.is_null() ? std::numeric_limits<double>::quiet_NaN() : v.get<double>());
    for (const auto& v : c.at("y")) fc.y.push_back(v.is_null() ? std::numeric_limits<double>::quiet_NaN() : v.get<double>());
    fc.j = c;
    cases.push_back(std::move(fc));
  }
  return cases;
}

/// n samples with MPJPE uniform in [40, 240] mm and a mask IoU falling with it (plus noise), from `seed`.
inline LossArrays MakeTruth(int n, uint64_t seed) {
  base::Rng rng(seed);
  LossArrays t;
  auto& mpjpe = t.values[LossKind::kMpjpe];
  auto& iou = t.values[LossKind::kMaskIoU];
  for (int i = 0; i < n; ++i) {
    const double e = 40.0 + 200.0 * rng.Uniform();
    mpjpe.push_back(e);
    iou.push_back(std::clamp(1.0 - e / 300.0 + rng.Normal(0, 0.05), 0.0, 1.0));
  }
  return t;
}

/// Evaluation options that run fast in tests: 100 bootstrap replicates, one thread.
inline EvaluateOptions FastOptions() {
  EvaluateOptions o;
  o.bootstrap_replicates = 100;
  o.threads = 1;
  return o;
}

}  // namespace posewatch::eval::testing
