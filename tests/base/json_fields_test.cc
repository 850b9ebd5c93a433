// base::JsonFieldReader and the typed accessors (base/json_fields.h): what counts as an integer, a number and a
// string, and messages that name the source, the field, what was expected and what was found.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>

#include "posewatch/base/json_fields.h"

namespace posewatch::base {
namespace {

using nlohmann::json;

TEST(JsonIntegerValue, AcceptsIntegersAndIntegralFloatsInsideTheTypesRange) {
  int i = -1;
  EXPECT_TRUE(JsonIntegerValue(json(42), &i));
  EXPECT_EQ(i, 42);
  EXPECT_TRUE(JsonIntegerValue(json(7.0), &i));
  EXPECT_EQ(i, 7);
  EXPECT_FALSE(JsonIntegerValue(json(7.5), &i));
  EXPECT_FALSE(JsonIntegerValue(json(1e300), &i));  // a cast would be undefined behaviour
  EXPECT_FALSE(JsonIntegerValue(json(int64_t{1} << 40), &i));
  EXPECT_FALSE(JsonIntegerValue(json("42"), &i));
  EXPECT_EQ(i, 7);  // untouched by a refusal
  uint64_t u = 0;
  EXPECT_FALSE(JsonIntegerValue(json(-1), &u));
  EXPECT_TRUE(JsonIntegerValue(json(std::numeric_limits<uint64_t>::max()), &u));
  EXPECT_EQ(u, std::numeric_limits<uint64_t>::max());
}

TEST(JsonInteger, ThrowsNamingTheRangeForANumberOutsideIt) {
  try {
    JsonInteger<int>(json(1e300));
    FAIL() << "no exception";
  } catch (const std::out_of_range& e) {
    EXPECT_NE(std::string(e.what()).find("expected an integer in [-2147483648, 2147483647], found 1e+300"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW(JsonInteger<int>(json("x")), json::type_error);
  EXPECT_EQ(JsonIntegers<int>(json::parse("[1, 2.0, 3]")), (std::vector<int>{1, 2, 3}));
}

TEST(JsonOr, AMissingOrMistypedKeyGivesTheFallback) {
  const json j = json::parse(R"({"name": "studio", "n": 30, "big": 1e300, "s": "30"})");
  EXPECT_EQ(JsonStringOr(j, "name", "?"), "studio");
  EXPECT_EQ(JsonStringOr(j, "n", "?"), "?");
  EXPECT_EQ(JsonStringOr(json(5), "name", "?"), "?");
  EXPECT_EQ(JsonIntegerOr<int>(j, "n", -1), 30);
  EXPECT_EQ(JsonIntegerOr<int>(j, "big", -1), -1);
  EXPECT_EQ(JsonIntegerOr<int>(j, "s", -1), -1);
  EXPECT_EQ(JsonIntegerOr<int>(j, "missing", -1), -1);
  EXPECT_EQ(JsonFound(j, "s"), "\"30\"");
  EXPECT_EQ(JsonFound(j, "missing"), "<missing>");
}

TEST(JsonFieldReader, AMistypedFieldIsNamedWithTheSourceWhatWasExpectedAndWhatWasFound) {
  const json j = json::parse(R"({"d": {"num_samples": "many"}})");
  JsonFieldReader in("results.json");
  EXPECT_EQ(in.Integer<int64_t>(j["d"], "num_samples", "$.d"), 0);
  ASSERT_FALSE(in.ok());
  EXPECT_EQ(in.status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(in.status().message(), "results.json: $.d.num_samples: expected an integer, found string \"many\"");
}

TEST(JsonFieldReader, AMissingKeyIsFoundNothingAndAnEmptyPathSpellsTheKey) {
  JsonFieldReader in("shard.csv: line 1", StatusCode::kDataLoss);
  EXPECT_EQ(in.String(json::object(), "rule", ""), "");
  EXPECT_EQ(in.status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(in.status().message(), "shard.csv: line 1: key 'rule': expected a string, found nothing");
}

TEST(JsonFieldReader, TheFirstErrorWinsAndLaterReadsReturnEmptyValues) {
  const json j = json::parse(R"({"a": true, "b": 2, "c": [1]})");
  JsonFieldReader in;
  EXPECT_EQ(in.String(j, "a", "$"), "");
  EXPECT_EQ(in.Integer<int>(j, "b", "$"), 0);  // valid, but an error is recorded already
  EXPECT_EQ(in.Object(j, "c", "$"), nullptr);
  EXPECT_EQ(in.status().message(), "$.a: expected a string, found boolean true");
}

TEST(JsonFieldReader, NumbersReadNullAndTheNonFiniteSpellingsPosewatchWrites) {
  const json j = json::parse(R"({"x": null, "y": "inf", "z": "-inf", "w": 2.5, "v": "2.5"})");
  JsonFieldReader in;
  EXPECT_TRUE(std::isnan(in.Number(j, "x", "$")));
  EXPECT_EQ(in.Number(j, "y", "$"), std::numeric_limits<double>::infinity());
  EXPECT_EQ(in.Number(j, "z", "$"), -std::numeric_limits<double>::infinity());
  EXPECT_EQ(in.Number(j, "w", "$"), 2.5);
  EXPECT_TRUE(in.ok());
  in.Number(j, "v", "$");
  EXPECT_EQ(in.status().message(), "$.v: expected a number, null, \"inf\" or \"-inf\", found string \"2.5\"");
}

TEST(JsonFieldReader, ANonObjectIsRefusedAndHasNeverFails) {
  JsonFieldReader in("f.json");
  EXPECT_FALSE(JsonFieldReader::Has(json(3), "a"));
  EXPECT_TRUE(JsonFieldReader::Has(json::parse(R"({"a": 1})"), "a"));
  EXPECT_EQ(in.Array(json(3), "a", "$.list"), nullptr);
  EXPECT_EQ(in.status().message(), "f.json: $.list: expected an object, found number 3");
}

TEST(JsonFieldReader, CheckAddsTheFieldToAnotherReadersError) {
  JsonFieldReader in("f.json");
  EXPECT_EQ(in.Check(StatusOr<int>(InvalidArgumentError("unknown policy 'x'")), "$.invalid_policy"), 0);
  EXPECT_EQ(in.status().message(), "f.json: $.invalid_policy: unknown policy 'x'");
}

}  // namespace
}  // namespace posewatch::base
