// The one JSON reader for outside JSON (base/json_reader.h): depth and size caps at parse time, bounded messages.
#include <gtest/gtest.h>

#include <fstream>
#include <string>

#include "posewatch/base/json_reader.h"
#include "testing/temp_dir.h"

namespace posewatch::base {
namespace {

std::string Nested(int depth) { return std::string(static_cast<size_t>(depth), '[') + std::string(static_cast<size_t>(depth), ']'); }

TEST(ParseJson, ReadsAValidDocument) {
  const StatusOr<nlohmann::json> j = ParseJson(R"({"rules": [{"monitor": "canny", "max_badness": 0.9}]})", "r.json");
  ASSERT_TRUE(j.ok()) << j.status().ToString();
  EXPECT_EQ((*j)["rules"][0]["monitor"], "canny");
}

TEST(ParseJson, NestingBeyondTheCapIsDataLossNamingTheSourceAndTheDepth) {
  // A million levels: nlohmann parses it, and the first dump() or copy of the result overflows the stack.
  const StatusOr<nlohmann::json> deep = ParseJson(Nested(1000000), "rules.json");
  EXPECT_EQ(deep.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(deep.status().message().find("rules.json: JSON nested deeper than 64 levels (at byte 64)"),
            std::string::npos)
      << deep.status().message();
  EXPECT_TRUE(ParseJson(Nested(64), "x").ok());
  EXPECT_EQ(ParseJson(Nested(65), "x").status().code(), StatusCode::kDataLoss);
  JsonLimits shallow;
  shallow.max_depth = 2;
  EXPECT_EQ(ParseJson(R"({"a": {"b": [1]}})", "x", shallow).status().code(), StatusCode::kDataLoss);
}

TEST(ParseJson, BracketsInsideStringsDoNotCountAsNesting) {
  const std::string text = "[\"" + std::string(1000, '[') + "\\\"" + std::string(1000, '{') + "\"]";
  const StatusOr<nlohmann::json> j = ParseJson(text, "x");
  ASSERT_TRUE(j.ok()) << j.status().ToString();
  EXPECT_EQ(JsonNestingDepth(text, 64), 1);
}

TEST(ParseJson, TextBeyondTheSizeCapIsOutOfRangeBeforeParsing) {
  JsonLimits small;
  small.max_bytes = 100;
  const StatusOr<nlohmann::json> j = ParseJson("[" + std::string(200, ' ') + "]", "shard.csv: line 1", small);
  EXPECT_EQ(j.status().code(), StatusCode::kOutOfRange);
  EXPECT_NE(j.status().message().find("shard.csv: line 1: 202 bytes of JSON, more than the limit of 100"),
            std::string::npos)
      << j.status().message();
}

TEST(ParseJson, InvalidJsonMessageIsBoundedWhateverTheTokenLength) {
  // nlohmann's message quotes the last token read: here a 1 MiB string cut by a raw control byte.
  const std::string text = "[\"" + std::string(1 << 20, 'a') + std::string(1, '\x01') + "\"]";
  const StatusOr<nlohmann::json> j = ParseJson(text, "m.pt: metadata");
  EXPECT_EQ(j.status().code(), StatusCode::kDataLoss);
  EXPECT_LT(j.status().message().size(), 400u) << j.status().message().size();
  EXPECT_EQ(j.status().message().rfind("m.pt: metadata: not valid JSON (", 0), 0u) << j.status().message();
}

TEST(ReadJsonFile, RefusesAFileBeyondTheCapAndAnEndlessOneWithoutReadingThemWhole) {
  posewatch::testing::ScopedTempDir dir("json_reader");
  const std::string big = dir.path() + "/big.json";
  std::ofstream(big) << "[" << std::string(5000, ' ') << "]";
  JsonLimits small;
  small.max_bytes = 1000;
  const StatusOr<nlohmann::json> j = ReadJsonFile(big, small);
  EXPECT_EQ(j.status().code(), StatusCode::kOutOfRange);
  EXPECT_NE(j.status().message().find(big), std::string::npos) << j.status().message();
  // A character device never ends: read up to the cap plus one byte, then refused.
  EXPECT_EQ(ReadJsonFile("/dev/zero", small).status().code(), StatusCode::kOutOfRange);
  EXPECT_EQ(ReadJsonFile(dir.path() + "/missing.json").status().code(), StatusCode::kNotFound);
}

TEST(JsonForMessage, RendersAValueInBoundedSize) {
  EXPECT_EQ(JsonForMessage(nlohmann::json("canny")), "\"canny\"");
  EXPECT_EQ(JsonForMessage(nlohmann::json(5)), "5");
  const std::string text = JsonForMessage(nlohmann::json(std::string(1 << 20, 'z')), 20);
  EXPECT_EQ(text, "\"zzzzzzzzzzzzzzzzzzz... (1048578 bytes, first 20 shown)");
}

TEST(JsonLimits, DefaultsAreValidAndEachConstraintIsChecked) {
  EXPECT_TRUE(JsonLimits{}.Validate().ok());
  JsonLimits l;
  l.max_depth = 0;
  EXPECT_EQ(l.Validate().code(), StatusCode::kInvalidArgument);
  l = JsonLimits{};
  l.max_bytes = 0;
  EXPECT_EQ(l.Validate().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace posewatch::base
