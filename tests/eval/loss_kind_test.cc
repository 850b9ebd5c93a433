// Tests of the eval module: LossKind names and parsing.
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
#include "posewatch/eval/loss_kind.h"

namespace posewatch::eval {
namespace {

using base::StatusCode;

TEST(LossKind, NamesRoundTripAndDisplayNamesParse) {
  for (LossKind k : kAllLossKinds) {
    auto parsed = LossKindFromString(ToString(k));
    ASSERT_TRUE(parsed.ok());
    EXPECT_EQ(*parsed, k);
    auto display = LossKindFromString(DisplayName(k));
    ASSERT_TRUE(display.ok()) << DisplayName(k);
    EXPECT_EQ(*display, k);
  }
  EXPECT_EQ(*LossKindFromString("mask-iou"), LossKind::kMaskIoU);
}

TEST(LossKind, FromStringRejectsUnknownNamesWithInvalidArgument) {
  auto bad = LossKindFromString("pck");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("pck"), std::string::npos);
}

TEST(LossKind, DirectionRiskAndFailureFollowTheLossSemantics) {
  EXPECT_FALSE(HigherIsWorse(LossKind::kMaskIoU));
  EXPECT_TRUE(HigherIsWorse(LossKind::kMpjpe));
  EXPECT_DOUBLE_EQ(ToRisk(LossKind::kMaskIoU, 0.8), 0.2);
  EXPECT_DOUBLE_EQ(ToRisk(LossKind::kRec, 42.0), 42.0);
  EXPECT_DOUBLE_EQ(Oriented(LossKind::kMaskIoU, 0.8), -0.8);
  EXPECT_TRUE(IsFailure(LossKind::kMpjpe, 151.0, 150.0));
  EXPECT_FALSE(IsFailure(LossKind::kMpjpe, 150.0, 150.0));
  EXPECT_TRUE(IsFailure(LossKind::kMaskIoU, 0.4, 0.5));
  EXPECT_FALSE(IsFailure(LossKind::kMaskIoU, kNaN, 0.5));
  EXPECT_FALSE(IsFailure(LossKind::kMpjpe, 200.0, kNaN));
}

}  // namespace
}  // namespace posewatch::eval
