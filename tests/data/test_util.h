// Shared helpers of the data module's tests: fixture paths and the expected losses written by
// tests/fixtures/data/make_real_fixtures.py.
#pragma once

#include "testing/temp_dir.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "posewatch/io/csv.h"

namespace posewatch::data::testing {

inline std::string RealDir() { return std::string(POSEWATCH_TEST_DATA) + "/data"; }
inline std::string Real(const std::string& rel) { return RealDir() + "/" + rel; }

/// A fresh empty folder under the system temp dir, unique per test.
/// A fresh folder named for the current test, removed when the test program ends (tests/testing/temp_dir.h).
inline std::string TempDir(const std::string& name) {
  const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
  return posewatch::testing::FreshTempDir(std::string(info->test_suite_name()) + "_" + info->name() + "_" + name);
}

struct ExpectedRow {
  double mask_iou, mpjpe_mm, rec_mm, shape_mm;
};

/// Rows of expected_losses.csv for one dataset and mesh, in sample order.
inline std::vector<ExpectedRow> ReadExpected(const std::string& dataset, const std::string& mesh) {
  auto table = io::ReadCsv(Real("expected_losses.csv"));
  EXPECT_TRUE(table.ok()) << table.status().ToString();
  std::vector<ExpectedRow> out;
  if (!table.ok()) return out;
  auto idx = [&](const char* name) { return *table->ColumnIndex(name); };
  for (int64_t r = 0; r < table->num_rows(); ++r) {
    const auto& row = table->row(r);
    if (row[static_cast<size_t>(idx("dataset"))] != dataset || row[static_cast<size_t>(idx("mesh"))] != mesh) continue;
    ExpectedRow e{};
    double* fields[] = {&e.mask_iou, &e.mpjpe_mm, &e.rec_mm, &e.shape_mm};
    const char* names[] = {"mask_iou", "mpjpe_mm", "rec_mm", "shape_mm"};
    for (int k = 0; k < 4; ++k) {
      EXPECT_TRUE(io::ParseCsvDouble(row[static_cast<size_t>(idx(names[k]))], fields[k]));
    }
    out.push_back(e);
  }
  return out;
}

/// Both NaN, or both finite within tol.
inline ::testing::AssertionResult NearOrBothNan(double expected, double found, double tol) {
  if (std::isnan(expected) && std::isnan(found)) return ::testing::AssertionSuccess();
  if (std::isnan(expected) != std::isnan(found) || std::abs(expected - found) > tol) {
    return ::testing::AssertionFailure() << "expected " << expected << ", found " << found << " (tol " << tol << ")";
  }
  return ::testing::AssertionSuccess();
}

}  // namespace posewatch::data::testing
