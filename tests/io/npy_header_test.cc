// Unit tests of the private .npy header layer: the dict parser, the descr parser, sizes and the prefix.
#include <gtest/gtest.h>

#include <string>

#include "io/npy_header.h"

namespace posewatch::io::internal {
namespace {

using base::StatusCode;

constexpr bool kLittle = __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__;

base::StatusOr<NpyHeader> Parse(const std::string& text, const NpyLimits& limits = {}) {
  return ParseHeaderDict(text, "t.npy", limits);
}

TEST(ParseHeaderDict, ReadsTheDictNumpyWrites) {
  auto h = Parse("{'descr': '<f4', 'fortran_order': False, 'shape': (3, 4), }                    \n");
  ASSERT_TRUE(h.ok()) << h.status().ToString();
  EXPECT_EQ(h->descr.dtype, DType::kFloat32);
  EXPECT_EQ(h->descr.item_size, 4);
  EXPECT_EQ(h->descr.swap_bytes, !kLittle);
  EXPECT_FALSE(h->fortran_order);
  EXPECT_EQ(h->shape, (std::vector<int64_t>{3, 4}));
}

TEST(ParseHeaderDict, ToleratesWhitespaceKeyOrderQuotesAndTrailingCommas) {
  auto h = Parse("{ \"shape\" :(2,5 ,7,),\n\t'fortran_order':True , \"descr\":'>i8'}");
  ASSERT_TRUE(h.ok()) << h.status().ToString();
  EXPECT_EQ(h->descr.dtype, DType::kInt64);
  EXPECT_EQ(h->descr.swap_bytes, kLittle);
  EXPECT_TRUE(h->fortran_order);
  EXPECT_EQ(h->shape, (std::vector<int64_t>{2, 5, 7}));
}

TEST(ParseHeaderDict, AcceptsEmptyAndOneElementTuples) {
  auto zero_d = Parse("{'descr': '<f8', 'fortran_order': False, 'shape': (), }");
  ASSERT_TRUE(zero_d.ok());
  EXPECT_TRUE(zero_d->shape.empty());
  auto one_d = Parse("{'descr': '<f8', 'fortran_order': False, 'shape': (9,), }");
  ASSERT_TRUE(one_d.ok());
  EXPECT_EQ(one_d->shape, (std::vector<int64_t>{9}));
}

TEST(ParseHeaderDict, AcceptsPython2LongSuffixes) {
  auto h = Parse("{'descr': '<f4', 'fortran_order': False, 'shape': (3L, 4L), }");
  ASSERT_TRUE(h.ok()) << h.status().ToString();
  EXPECT_EQ(h->shape, (std::vector<int64_t>{3, 4}));
}

TEST(ParseHeaderDict, RejectsParenthesisedIntWithoutCommaBecauseItIsNotATuple) {
  auto h = Parse("{'descr': '<f4', 'fortran_order': False, 'shape': (3), }");
  EXPECT_EQ(h.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(h.status().message().find("shape must be a tuple"), std::string::npos) << h.status().message();
}

TEST(ParseHeaderDict, RejectsWrongValueTypes) {
  struct Case {
    const char* text;
    const char* message_part;
  };
  const Case cases[] = {
      {"{'descr': '<f4', 'fortran_order': False, 'shape': [3, 4], }", "shape must be a tuple"},
      {"{'descr': '<f4', 'fortran_order': False, 'shape': (True,), }", "shape[0] must be an integer"},
      {"{'descr': '<f4', 'fortran_order': False, 'shape': ('3',), }", "shape[0] must be an integer"},
      {"{'descr': '<f4', 'fortran_order': None, 'shape': (3,), }", "fortran_order must be True or False"},
      {"{'descr': '<f4', 'fortran_order': 1, 'shape': (3,), }", "fortran_order must be True or False"},
      {"{'descr': 4, 'fortran_order': False, 'shape': (3,), }", "descr must be a string"},
      {"{'descr': '<f4', 'fortran_order': False, 'shape': (-2,), }", "shape[0] is negative"},
  };
  for (const Case& c : cases) {
    auto h = Parse(c.text);
    EXPECT_EQ(h.status().code(), StatusCode::kDataLoss) << c.text;
    EXPECT_NE(h.status().message().find(c.message_part), std::string::npos) << h.status().message();
    EXPECT_EQ(h.status().message().rfind("t.npy: ", 0), 0u) << h.status().message();
  }
}

TEST(ParseHeaderDict, RejectsSyntaxErrors) {
  const char* cases[] = {
      "",
      "   \n",
      "[1, 2]",
      "{'descr': '<f4', 'fortran_order': False, 'shape': (3,), ",  // unterminated dict
      "{'descr': '<f4, 'fortran_order': False, 'shape': (3,), }",  // quote mismatch
      "{'descr': '<f4' 'fortran_order': False, 'shape': (3,), }",  // missing comma
      "{'descr': '<f4', 'fortran_order': False, 'shape': (3,), } x",  // trailing text
      "{'descr': '<f4', 'fortran_order': Flase, 'shape': (3,), }",  // unknown name
      "{'descr': '<f4', 'fortran_order': False, 'shape': (3,4.5), }",  // float extent
      "{descr: '<f4', 'fortran_order': False, 'shape': (3,), }",  // unquoted key
      "{'descr': '<f4', 'descr': '<f4', 'fortran_order': False, 'shape': (3,), }",  // duplicate key
      "{'descr': '<f4', 'fortran_order': False, 'shape': (3,) 'x'}",
      "{'descr': '<f4', 'fortran_order': False, 'shape': (((((((((((((((((((1,),),),),),),),),),),),),),),),),),),), }",
  };
  for (const char* text : cases) {
    auto h = Parse(text);
    EXPECT_EQ(h.status().code(), StatusCode::kDataLoss) << "'" << text << "' -> " << h.status().ToString();
  }
}

TEST(ParseHeaderDict, RejectsMissingAndExtraKeys) {
  auto missing = Parse("{'descr': '<f4', 'shape': (3,), }");
  EXPECT_EQ(missing.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(missing.status().message().find("missing key 'fortran_order'"), std::string::npos);
  auto extra = Parse("{'descr': '<f4', 'fortran_order': False, 'shape': (3,), 'x': 1}");
  EXPECT_EQ(extra.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(extra.status().message().find("unexpected key 'x'"), std::string::npos);
}

TEST(ParseHeaderDict, ReportsStructuredDescrAsUnimplemented) {
  auto h = Parse("{'descr': [('x', '<f4'), ('y', '<i4')], 'fortran_order': False, 'shape': (3,), }");
  EXPECT_EQ(h.status().code(), StatusCode::kUnimplemented);
  EXPECT_NE(h.status().message().find("structured"), std::string::npos);
}

TEST(ParseHeaderDict, ReportsSizesBeyondLimitsAsOutOfRange) {
  auto huge = Parse("{'descr': '<f4', 'fortran_order': False, 'shape': (99999999999999999999,), }");
  EXPECT_EQ(huge.status().code(), StatusCode::kOutOfRange);
  NpyLimits limits;
  limits.max_ndim = 2;
  auto deep = Parse("{'descr': '<f4', 'fortran_order': False, 'shape': (1, 1, 1), }", limits);
  EXPECT_EQ(deep.status().code(), StatusCode::kOutOfRange);
}

// bench_io's shape-tuple row: a header of ~350 000 extents was parsed into as many values (~36 MB)
// before its dimension count was checked. Sequences and dicts now stop at max(1024, max_ndim) items.
TEST(ParseHeaderDict, StopsAtATupleLongerThanTheItemCapWithOutOfRange) {
  std::string text = "{'descr': '<f4', 'fortran_order': False, 'shape': (";
  for (int i = 0; i < 300000; ++i) text += "1, ";
  text += "), }";
  auto h = Parse(text);
  ASSERT_EQ(h.status().code(), StatusCode::kOutOfRange);
  EXPECT_NE(h.status().message().find("more than 1024 items"), std::string::npos) << h.status().message();
  // Stopped at the cap: the offset in the message is near item 1024, not at the end of the text.
  EXPECT_NE(h.status().message().find("at offset " + std::to_string(text.find('(') + 1 + 1024 * 3)),
            std::string::npos) << h.status().message();
  // Up to the dimension limit (33 extents, 2 000 with a raised limit) the dimension check still speaks.
  std::string dims33 = "{'descr': '<f4', 'fortran_order': False, 'shape': (";
  for (int i = 0; i < 33; ++i) dims33 += "1, ";
  auto d = Parse(dims33 + "), }");
  EXPECT_EQ(d.status().code(), StatusCode::kOutOfRange);
  EXPECT_NE(d.status().message().find("33 dimensions"), std::string::npos) << d.status().message();
  NpyLimits limits;
  limits.max_ndim = 2000;
  std::string dims2000 = "{'descr': '<f4', 'fortran_order': False, 'shape': (";
  for (int i = 0; i < 2000; ++i) dims2000 += "1, ";
  auto ok = Parse(dims2000 + "), }", limits);
  ASSERT_TRUE(ok.ok()) << ok.status().ToString();
  EXPECT_EQ(ok->shape.size(), 2000u);
}

TEST(ParseHeaderDict, StopsAtADictLongerThanTheItemCapWithDataLoss) {
  std::string text = "{";
  for (int i = 0; i < 5000; ++i) text += "'k" + std::to_string(i) + "': 0, ";
  auto h = Parse(text + "}");
  ASSERT_EQ(h.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(h.status().message().find("dict has more than 1024 keys"), std::string::npos) << h.status().message();
}

TEST(ParseDescr, MapsEveryNumpyTypeString) {
  struct Case {
    const char* descr;
    DType dtype;
    int64_t item_size;
    bool swaps_on_little_host;
  };
  const Case cases[] = {
      {"|b1", DType::kBool, 1, false},      {"|i1", DType::kInt8, 1, false},
      {"|u1", DType::kUInt8, 1, false},     {"<i2", DType::kInt16, 2, false},
      {">u2", DType::kUInt16, 2, true},     {"<i4", DType::kInt32, 4, false},
      {">u4", DType::kUInt32, 4, true},     {">i8", DType::kInt64, 8, true},
      {"<u8", DType::kUInt64, 8, false},    {">f2", DType::kFloat16, 2, true},
      {"<f4", DType::kFloat32, 4, false},   {">f8", DType::kFloat64, 8, true},
      {"|S12", DType::kBytes, 12, false},   {">S3", DType::kBytes, 3, false},
      {"<U5", DType::kUnicode, 20, false},  {">U5", DType::kUnicode, 20, true},
      {"=f8", DType::kFloat64, 8, false},   {"f4", DType::kFloat32, 4, false},
      {"|a4", DType::kBytes, 4, false},
  };
  for (const Case& c : cases) {
    auto d = ParseDescr(c.descr, "t.npy", {});
    ASSERT_TRUE(d.ok()) << c.descr << ": " << d.status().ToString();
    EXPECT_EQ(d->dtype, c.dtype) << c.descr;
    EXPECT_EQ(d->item_size, c.item_size) << c.descr;
    if (kLittle) EXPECT_EQ(d->swap_bytes, c.swaps_on_little_host) << c.descr;
  }
}

TEST(ParseDescr, ReportsUnsupportedKindsAsUnimplemented) {
  for (const char* descr : {"|O", "<c8", "<c16", "<M8[ns]", "<m8[s]", "|V16", "<f16", "<f12"}) {
    EXPECT_EQ(ParseDescr(descr, "t.npy", {}).status().code(), StatusCode::kUnimplemented) << descr;
  }
}

TEST(ParseDescr, RejectsStringsNumpyNeverWrites) {
  for (const char* descr : {"", "<", "<x4", "<i3", "<f", "|b2", "|S0", "<U0", "<f4x", "<i-4"}) {
    EXPECT_EQ(ParseDescr(descr, "t.npy", {}).status().code(), StatusCode::kDataLoss) << descr;
  }
}

TEST(ParseDescr, ReportsAbsurdStringWidthAsOutOfRange) {
  EXPECT_EQ(ParseDescr("|S99999999999", "t.npy", {}).status().code(), StatusCode::kOutOfRange);
  EXPECT_EQ(ParseDescr("<U4611686018427387904", "t.npy", {}).status().code(), StatusCode::kOutOfRange);
  EXPECT_EQ(ParseDescr("|S99999999999999999999999", "t.npy", {}).status().code(), StatusCode::kOutOfRange);
}

TEST(ParseDescr, ShortensALongDescrInItsErrorMessage) {
  const std::string descr = "<" + std::string(100000, 'f');
  auto d = ParseDescr(descr, "t.npy", NpyLimits{});
  ASSERT_EQ(d.status().code(), StatusCode::kDataLoss);
  EXPECT_LT(d.status().message().size(), 200u) << d.status().message().substr(0, 300);
  EXPECT_NE(d.status().message().find("(100001 characters)"), std::string::npos) << d.status().message();
}

TEST(PayloadBytes, MultipliesShapeByItemSize) {
  EXPECT_EQ(PayloadBytes({2, 3, 4}, 8, "t", {}).value(), 192);
  EXPECT_EQ(PayloadBytes({}, 8, "t", {}).value(), 8);  // 0-d: one element
  EXPECT_EQ(PayloadBytes({0, 3}, 4, "t", {}).value(), 0);
}

TEST(PayloadBytes, HugeExtentsBesideAZeroExtentAreOutOfRange) {
  // The zero used to win (0 bytes), and NpyArray's element count then threw. numpy itself refuses
  // such a shape ("array is too big"), so no numpy file holds one.
  for (const std::vector<int64_t>& shape : std::vector<std::vector<int64_t>>{
           {int64_t{1} << 62, int64_t{1} << 62, 0}, {0, int64_t{1} << 40, int64_t{1} << 40}, {int64_t{1} << 61, 0}}) {
    EXPECT_EQ(PayloadBytes(shape, 8, "t", {}).status().code(), StatusCode::kOutOfRange) << ShapeToString(shape);
  }
  EXPECT_EQ(PayloadBytes({int64_t{1} << 40, 0, int64_t{1} << 20}, 4, "t", {}).value(), 0);
}

TEST(PayloadBytes, ReportsOverflowAndLimitAsOutOfRange) {
  EXPECT_EQ(PayloadBytes({int64_t{1} << 32, int64_t{1} << 32}, 4, "t", {}).status().code(),
            StatusCode::kOutOfRange);
  NpyLimits limits;
  limits.max_bytes = 100;
  EXPECT_EQ(PayloadBytes({26}, 4, "t", limits).status().code(), StatusCode::kOutOfRange);
  EXPECT_EQ(PayloadBytes({25}, 4, "t", limits).value(), 100);
}

TEST(FormatNpyPrefix, AlignsTo64BytesAndParsesBack) {
  for (const auto& shape : std::vector<std::vector<int64_t>>{{}, {0, 3}, {7}, {2, 3, 4}, {123456789012, 5}}) {
    const std::string prefix = FormatNpyPrefix(DType::kUInt16, 2, shape);
    EXPECT_EQ(prefix.size() % 64, 0u);
    EXPECT_EQ(prefix.substr(0, 8), std::string("\x93NUMPY\x01\x00", 8));
    EXPECT_EQ(prefix.back(), '\n');
    const size_t declared = static_cast<unsigned char>(prefix[8]) | (static_cast<unsigned char>(prefix[9]) << 8);
    EXPECT_EQ(declared, prefix.size() - 10);
    auto h = ParseHeaderDict(prefix.substr(10), "t", {});
    ASSERT_TRUE(h.ok()) << h.status().ToString();
    EXPECT_EQ(h->shape, shape);
    EXPECT_EQ(h->descr.dtype, DType::kUInt16);
  }
}

TEST(FormatNpyPrefix, MatchesNumpyTextForA2dArray) {
  // numpy 1.24: np.save(f, np.zeros((3, 4), '<f4')) -> 128 bytes of prefix, growth padding after the dict.
  const std::string dict = "{'descr': '<f4', 'fortran_order': False, 'shape': (3, 4), }";
  const std::string expected = std::string("\x93NUMPY\x01\x00\x76\x00", 10) + dict + std::string(20, ' ') +
                               std::string(128 - 10 - dict.size() - 20 - 1, ' ') + "\n";
  EXPECT_EQ(FormatNpyPrefix(DType::kFloat32, 4, {3, 4}), expected);
}

TEST(FormatNpyPrefix, SwitchesToVersion2WhenTheHeaderExceeds64KiB) {
  const std::vector<int64_t> shape(23000, 1);
  const std::string prefix = FormatNpyPrefix(DType::kFloat32, 4, shape);
  EXPECT_EQ(prefix[6], '\x02');
  EXPECT_EQ(prefix.size() % 64, 0u);
  NpyLimits limits;
  limits.max_ndim = 100000;
  auto h = ParseHeaderDict(prefix.substr(12), "t", limits);
  ASSERT_TRUE(h.ok()) << h.status().ToString();
  EXPECT_EQ(h->shape.size(), shape.size());
}

}  // namespace
}  // namespace posewatch::io::internal
