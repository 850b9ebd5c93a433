// Tests of the eval module: the paper-style Markdown tables.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <string>
#include <vector>

#include "eval/eval_test_util.h"
#include "posewatch/base/file.h"
#include "posewatch/base/rng.h"
#include "posewatch/eval/correlation.h"
#include "posewatch/eval/evaluate.h"
#include "posewatch/eval/failure_detection.h"
#include "posewatch/eval/loss_kind.h"
#include "posewatch/eval/results.h"
#include "posewatch/eval/selective.h"
#include "posewatch/eval/table.h"
#include "posewatch/eval/thresholds.h"

namespace posewatch::eval {
namespace {

using base::StatusCode;

TEST(Table, BestCellsHonourDirectionTiesNaNAndReferenceRows) {
  Table t;
  t.columns = {{"", "", "r", Better::kHigher}, {"", "", "time", Better::kLower}, {"", "", "note", Better::kNone}};
  t.rows = {{"a", {NumberCell(0.461, 2), NumberCell(5, 1), TextCell("x")}, true},
            {"b", {NumberCell(0.459, 2), NumberCell(kNaN, 1), TextCell("y")}, true},
            {"c", {NumberCell(0.30, 2), NumberCell(2, 1), TextCell("z")}, true},
            {"oracle", {NumberCell(1.0, 2), NumberCell(0.1, 1), TextCell("")}, false}};
  ASSERT_TRUE(t.Validate().ok());
  const auto best = t.BestCells();
  EXPECT_TRUE(best[0][0]);   // 0.46
  EXPECT_TRUE(best[1][0]);   // 0.46 at display precision: a tie, both bold
  EXPECT_FALSE(best[2][0]);
  EXPECT_FALSE(best[3][0]);  // the oracle never competes
  EXPECT_TRUE(best[2][1]);   // lower time is better; NaN never best
  EXPECT_FALSE(best[1][1]);
  EXPECT_FALSE(best[0][2]);
}

TEST(Table, ValidateRejectsRaggedRowsAndMarkdownEscapesPipes) {
  Table t;
  t.title = "T";
  t.columns = {{"g", "", "a|b", Better::kHigher}};
  t.rows = {{"x|y", {NumberCell(1.0, 1)}, true}};
  ASSERT_TRUE(t.Validate().ok());
  const std::string md = t.ToMarkdown();
  EXPECT_NE(md.find("| x\\|y | **1.0** |"), std::string::npos) << md;
  EXPECT_NE(md.find("g: a\\|b"), std::string::npos);
  t.rows.push_back({"short", {}, true});
  EXPECT_EQ(t.Validate().code(), StatusCode::kInvalidArgument);
  EXPECT_THROW(t.ToMarkdown(), std::invalid_argument);
}

TEST(Table, FormattingPrintsNaAndNoNegativeZero) {
  EXPECT_EQ(FormatNumber(kNaN, 2), "n/a");
  EXPECT_EQ(FormatNumber(-0.001, 2), "0.00");
  EXPECT_EQ(FormatNumber(-0.5, 1), "-0.5");
  EXPECT_EQ(NumberCell(12.345, 1, "%").text, "12.3%");
  EXPECT_DOUBLE_EQ(NumberCell(12.345, 1).value, 12.3);
  EXPECT_EQ(IntervalCell(0.612, 0.55, 0.661, 2).text, "0.61 [0.55, 0.66]");
  EXPECT_EQ(IntervalCell(0.612, kNaN, kNaN, 2).text, "0.61");
}

}  // namespace
}  // namespace posewatch::eval
