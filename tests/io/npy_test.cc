// Tests of .npy reading and writing against numpy-written fixtures (tests/fixtures/io/make_fixtures.py).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>

#include "io/fixture_values.h"
#include "io/float16.h"
#include "io/raw_files.h"
#include "testing/temp_dir.h"
#include "posewatch/base/file.h"
#include "posewatch/io/npy.h"

namespace posewatch::io {
namespace {

using base::StatusCode;
using testing::DataPath;
using testing::ExpectedNumeric;
using testing::FixtureFloat;
using testing::kFixtureShape;
namespace fs = std::filesystem;

const DType kAllNumeric[] = {DType::kBool,   DType::kInt8,   DType::kUInt8,   DType::kInt16,
                             DType::kUInt16, DType::kInt32,  DType::kUInt32,  DType::kInt64,
                             DType::kUInt64, DType::kFloat16, DType::kFloat32, DType::kFloat64};

bool IsSingleByte(DType d) { return d == DType::kBool || d == DType::kInt8 || d == DType::kUInt8; }

std::string FixtureName(DType d, const std::string& suffix) {
  return "num_" + std::string(ToString(d)) + "_" + suffix + ".npy";
}

// One folder per test program, removed when its tests end (tests/testing/temp_dir.h).
std::string TempDir() {
  static const std::string dir = posewatch::testing::FreshTempDir("io_npy");
  std::filesystem::create_directories(dir);  // a test may have removed it
  return dir;
}

// Compares an array read from a fixture with the formula, element by element.
void ExpectMatchesFormula(const NpyArray& a, DType dtype, const std::vector<int64_t>& shape, const std::string& what) {
  ASSERT_EQ(a.dtype(), dtype) << what;
  ASSERT_EQ(a.shape(), shape) << what;
  if (dtype == DType::kFloat16) {
    auto values = a.ToFloat64();
    ASSERT_TRUE(values.ok());
    for (int64_t i = 0; i < a.size(); ++i) {
      EXPECT_EQ((*values)[static_cast<size_t>(i)], FixtureFloat(dtype, i)) << what << " element " << i;
    }
    return;
  }
  const NpyArray expected = ExpectedNumeric(dtype, shape);
  ASSERT_EQ(a.num_bytes(), expected.num_bytes()) << what;
  for (int64_t i = 0; i < a.size(); ++i) {
    const int64_t k = a.item_size();
    EXPECT_EQ(std::memcmp(a.data() + i * k, expected.data() + i * k, static_cast<size_t>(k)), 0)
        << what << " element " << i;
  }
}

TEST(DType, ToStringAndDTypeFromStringRoundTrip) {
  for (DType d : kAllNumeric) EXPECT_EQ(DTypeFromString(ToString(d)).value(), d);
  EXPECT_EQ(DTypeFromString("unicode").value(), DType::kUnicode);
  EXPECT_EQ(DTypeFromString("bytes").value(), DType::kBytes);
  EXPECT_EQ(DTypeFromString("float").status().code(), StatusCode::kInvalidArgument);
}

TEST(DType, IsNumericIsFalseOnlyForStrings) {
  for (DType d : kAllNumeric) EXPECT_TRUE(IsNumeric(d)) << ToString(d);
  EXPECT_FALSE(IsNumeric(DType::kBytes));
  EXPECT_FALSE(IsNumeric(DType::kUnicode));
}

TEST(NpyArray, ConstructorZeroFillsAndSizesFromTheShape) {
  NpyArray a(DType::kFloat64, {2, 5});
  EXPECT_EQ(a.size(), 10);
  EXPECT_EQ(a.item_size(), 8);
  EXPECT_EQ(a.num_bytes(), 80);
  EXPECT_EQ(a.ndim(), 2);
  for (int64_t i = 0; i < a.num_bytes(); ++i) EXPECT_EQ(a.data()[i], 0);
  NpyArray scalar(DType::kInt32, {});
  EXPECT_EQ(scalar.size(), 1);
  EXPECT_EQ(scalar.num_bytes(), 4);
  NpyArray empty(DType::kInt32, {0, 7});
  EXPECT_EQ(empty.size(), 0);
}

TEST(NpyArray, ConstructorThrowsOnProgrammingErrors) {
  EXPECT_THROW(NpyArray(DType::kBytes, {3}), std::invalid_argument);          // no item size
  EXPECT_THROW(NpyArray(DType::kUnicode, {3}, 6), std::invalid_argument);     // not a multiple of 4
  EXPECT_THROW(NpyArray(DType::kFloat32, {3}, 8), std::invalid_argument);     // contradicts the dtype
  EXPECT_THROW(NpyArray(DType::kFloat32, {-1, 3}), std::invalid_argument);    // negative extent
  EXPECT_THROW(NpyArray::FromRaw(DType::kFloat32, {3}, 4, std::vector<uint8_t>(11), false), std::invalid_argument);
}

TEST(ReadNpy, EveryNumericDtypeLittleEndianMatchesTheFormula) {
  for (DType d : kAllNumeric) {
    const std::string name = FixtureName(d, "le");
    auto a = ReadNpy(DataPath(name));
    ASSERT_TRUE(a.ok()) << a.status().ToString();
    ExpectMatchesFormula(*a, d, kFixtureShape, name);
    EXPECT_FALSE(a->was_fortran_order());
  }
}

TEST(ReadNpy, BigEndianFilesReadInNativeOrder) {
  for (DType d : kAllNumeric) {
    if (IsSingleByte(d)) continue;
    const std::string name = FixtureName(d, "be");
    auto a = ReadNpy(DataPath(name));
    ASSERT_TRUE(a.ok()) << a.status().ToString();
    ExpectMatchesFormula(*a, d, kFixtureShape, name);
  }
}

TEST(ReadNpy, FortranOrderReadsWithTheSameLogicalIndexing) {
  for (DType d : kAllNumeric) {
    const std::string name = FixtureName(d, "f");
    auto a = ReadNpy(DataPath(name));
    ASSERT_TRUE(a.ok()) << a.status().ToString();
    ExpectMatchesFormula(*a, d, kFixtureShape, name);
    EXPECT_TRUE(a->was_fortran_order()) << name;
  }
}

TEST(ReadNpy, FortranBigEndianAndTwoDimensionalFortran) {
  auto be_f = ReadNpy(DataPath("num_float64_be_f.npy"));
  ASSERT_TRUE(be_f.ok()) << be_f.status().ToString();
  ExpectMatchesFormula(*be_f, DType::kFloat64, kFixtureShape, "num_float64_be_f.npy");
  auto f2d = ReadNpy(DataPath("num_int32_f2d.npy"));
  ASSERT_TRUE(f2d.ok()) << f2d.status().ToString();
  ExpectMatchesFormula(*f2d, DType::kInt32, {4, 6}, "num_int32_f2d.npy");
  // Spot check: element (1, 2) of the [4,6] array is C index 8.
  auto values = f2d->ToInt64();
  ASSERT_TRUE(values.ok());
  EXPECT_EQ((*values)[1 * 6 + 2], testing::FixtureSigned(DType::kInt32, 8));
}

TEST(ReadNpy, FormatVersions2And3ReadLikeVersion1) {
  for (const char* name : {"v2_float32.npy", "v3_float32.npy"}) {
    auto a = ReadNpy(DataPath(name));
    ASSERT_TRUE(a.ok()) << a.status().ToString();
    ExpectMatchesFormula(*a, DType::kFloat32, kFixtureShape, name);
  }
}

TEST(ReadNpy, ZeroDimensionalAndEmptyArrays) {
  auto scalar = ReadNpy(DataPath("zero_d.npy"));
  ASSERT_TRUE(scalar.ok()) << scalar.status().ToString();
  EXPECT_EQ(scalar->ndim(), 0);
  EXPECT_EQ(scalar->size(), 1);
  EXPECT_EQ(scalar->ToFloat64().value(), std::vector<double>{3.5});
  auto empty = ReadNpy(DataPath("empty_0x3.npy"));
  ASSERT_TRUE(empty.ok()) << empty.status().ToString();
  EXPECT_EQ(empty->shape(), (std::vector<int64_t>{0, 3}));
  EXPECT_EQ(empty->num_bytes(), 0);
  EXPECT_TRUE(empty->ToFloat32().value().empty());
}

TEST(ReadNpy, FixedWidthBytesStripTrailingNulPadding) {
  auto a = ReadNpy(DataPath("bytes_2x3.npy"));
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  EXPECT_EQ(a->dtype(), DType::kBytes);
  EXPECT_EQ(a->item_size(), 7);
  EXPECT_EQ(a->shape(), (std::vector<int64_t>{2, 3}));
  EXPECT_EQ(a->ToStrings().value(), testing::BytesWords(6));
}

TEST(ReadNpy, UnicodeInEveryByteOrderAndLayoutDecodesToUtf8) {
  for (const char* name : {"unicode_le.npy", "unicode_be.npy", "unicode_f.npy"}) {
    auto a = ReadNpy(DataPath(name));
    ASSERT_TRUE(a.ok()) << a.status().ToString();
    EXPECT_EQ(a->dtype(), DType::kUnicode) << name;
    EXPECT_EQ(a->item_size(), 24) << name;
    EXPECT_EQ(a->shape(), (std::vector<int64_t>{2, 3})) << name;
    EXPECT_EQ(a->ToStrings().value(), testing::kUnicodeWords) << name;
  }
}

TEST(SerializeNpy, BytesEqualNumpysForEveryCOrderedLittleEndianFixture) {
  std::vector<std::string> names = {"bytes_2x3.npy", "unicode_le.npy", "zero_d.npy", "empty_0x3.npy"};
  for (DType d : kAllNumeric) names.push_back(FixtureName(d, "le"));
  for (const std::string& name : names) {
    auto bytes = base::ReadFileToString(DataPath(name));
    ASSERT_TRUE(bytes.ok());
    auto a = ParseNpy(*bytes, name);
    ASSERT_TRUE(a.ok()) << a.status().ToString();
    EXPECT_EQ(SerializeNpy(*a), *bytes) << name;
  }
}

TEST(SerializeNpy, BigEndianAndFortranInputsWriteNumpysCOrderedLittleEndianBytes) {
  // numpy writes the C-ordered little-endian copy of these arrays as num_<dtype>_le.npy.
  for (DType d : kAllNumeric) {
    for (const char* layout : {"be", "f"}) {
      if (IsSingleByte(d) && std::string(layout) == "be") continue;
      auto a = ReadNpy(DataPath(FixtureName(d, layout)));
      ASSERT_TRUE(a.ok());
      auto reference = base::ReadFileToString(DataPath(FixtureName(d, "le")));
      ASSERT_TRUE(reference.ok());
      EXPECT_EQ(SerializeNpy(*a), *reference) << FixtureName(d, layout);
    }
  }
}

TEST(WriteNpy, RoundTripsThroughTheFileSystem) {
  const std::string path = TempDir() + "/round_trip.npy";
  for (DType d : kAllNumeric) {
    auto a = ReadNpy(DataPath(FixtureName(d, "le")));
    ASSERT_TRUE(a.ok());
    ASSERT_TRUE(WriteNpy(path, *a).ok());
    auto b = ReadNpy(path);
    ASSERT_TRUE(b.ok()) << b.status().ToString();
    ExpectMatchesFormula(*b, d, kFixtureShape, "round trip " + std::string(ToString(d)));
  }
  auto words = NpyArray::FromStrings(testing::kUnicodeWords);
  ASSERT_TRUE(WriteNpy(path, words).ok());
  EXPECT_EQ(ReadNpy(path).value().ToStrings().value(), testing::kUnicodeWords);
}

TEST(WriteNpy, MissingDirectoryIsNotFound) {
  auto a = NpyArray(DType::kFloat32, {2});
  EXPECT_EQ(WriteNpy(TempDir() + "/no/such/dir/a.npy", a).code(), StatusCode::kNotFound);
}

struct MalformedCase {
  const char* file;
  StatusCode code;
  const char* message_part;
};

TEST(ReadNpy, EveryMalformedFixtureGivesItsSpecificCode) {
  const MalformedCase cases[] = {
      {"bad_empty.npy", StatusCode::kDataLoss, "empty file"},
      {"bad_magic.npy", StatusCode::kDataLoss, "bad magic"},
      {"bad_truncated_header.npy", StatusCode::kDataLoss, "truncated"},
      {"bad_truncated_data.npy", StatusCode::kDataLoss, "(truncated)"},
      {"bad_shape_lies.npy", StatusCode::kDataLoss, "(trailing bytes)"},
      {"bad_version.npy", StatusCode::kUnimplemented, "version 4.0"},
      {"bad_object.npy", StatusCode::kUnimplemented, "object arrays"},
      {"bad_structured.npy", StatusCode::kUnimplemented, "structured dtype"},
      {"bad_complex.npy", StatusCode::kUnimplemented, "complex"},
      {"bad_datetime.npy", StatusCode::kUnimplemented, "datetime"},
      {"bad_dict_syntax.npy", StatusCode::kDataLoss, "expected ',' or '}'"},
      {"bad_not_a_dict.npy", StatusCode::kDataLoss, "does not start with '{'"},
      {"bad_missing_key.npy", StatusCode::kDataLoss, "missing key 'fortran_order'"},
      {"bad_extra_key.npy", StatusCode::kDataLoss, "unexpected key 'order'"},
      {"bad_fortran_type.npy", StatusCode::kDataLoss, "fortran_order must be True or False"},
      {"bad_negative_dim.npy", StatusCode::kDataLoss, "negative"},
      {"bad_zero_width.npy", StatusCode::kDataLoss, "zero-width"},
      {"bad_v3_utf8.npy", StatusCode::kDataLoss, "UTF-8"},
      {"bad_shape_overflow.npy", StatusCode::kOutOfRange, "overflows"},
      {"bad_absurd_size.npy", StatusCode::kOutOfRange, "above the limit"},
      {"bad_header_len.npy", StatusCode::kOutOfRange, "header length"},
      {"bad_too_many_dims.npy", StatusCode::kOutOfRange, "33 dimensions"},
  };
  for (const MalformedCase& c : cases) {
    const std::string path = DataPath(c.file);
    auto a = ReadNpy(path);
    EXPECT_EQ(a.status().code(), c.code) << c.file << ": " << a.status().ToString();
    EXPECT_EQ(a.status().message().rfind(path + ": ", 0), 0u) << a.status().message();
    EXPECT_NE(a.status().message().find(c.message_part), std::string::npos) << a.status().message();
    // The same bytes through the in-memory parser give the same code.
    auto bytes = base::ReadFileToString(path);
    ASSERT_TRUE(bytes.ok());
    EXPECT_EQ(ParseNpy(*bytes, c.file).status().code(), c.code) << c.file;
  }
}

TEST(ReadNpy, EveryPrefixOfAValidFileIsDataLossNeverACrash) {
  auto bytes = base::ReadFileToString(DataPath("num_float64_be_f.npy"));
  ASSERT_TRUE(bytes.ok());
  for (size_t n = 0; n < bytes->size(); ++n) {
    auto a = ParseNpy(std::string_view(*bytes).substr(0, n), "cut");
    EXPECT_EQ(a.status().code(), StatusCode::kDataLoss) << "prefix of " << n << " bytes";
  }
}

TEST(ReadNpy, MissingFileIsNotFoundAndDirectoryIsInvalidArgument) {
  EXPECT_EQ(ReadNpy(DataPath("no_such_file.npy")).status().code(), StatusCode::kNotFound);
  EXPECT_EQ(ReadNpy(TempDir()).status().code(), StatusCode::kInvalidArgument);
}

TEST(NpyLimits, TighterLimitsRejectValidFilesAsOutOfRange) {
  NpyLimits bytes_limit;
  bytes_limit.max_bytes = 191;  // the float64 fixture holds 24 * 8 = 192
  EXPECT_EQ(ReadNpy(DataPath("num_float64_le.npy"), bytes_limit).status().code(), StatusCode::kOutOfRange);
  bytes_limit.max_bytes = 192;
  EXPECT_TRUE(ReadNpy(DataPath("num_float64_le.npy"), bytes_limit).ok());
  NpyLimits header_limit;
  header_limit.max_header_bytes = 100;  // numpy's header is 118 bytes
  EXPECT_EQ(ReadNpy(DataPath("num_float64_le.npy"), header_limit).status().code(), StatusCode::kOutOfRange);
  NpyLimits ndim_limit;
  ndim_limit.max_ndim = 2;
  EXPECT_EQ(ReadNpy(DataPath("num_float64_le.npy"), ndim_limit).status().code(), StatusCode::kOutOfRange);
}

TEST(ParseNpy, AcceptsHandWrittenHeaderVariants) {
  // Double quotes, odd spacing, key order, no padding, '=' byte order, Python-2 long.
  const std::string dict = "{\"shape\":(2L,),\"descr\":\"=i2\" , \"fortran_order\" : False}";
  std::string file = std::string("\x93NUMPY\x01\x00", 8);
  file.push_back(static_cast<char>(dict.size()));
  file.push_back('\0');
  file += dict;
  const int16_t values[2] = {-7, 300};
  file.append(reinterpret_cast<const char*>(values), sizeof(values));
  auto a = ParseNpy(file, "hand");
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  EXPECT_EQ(a->dtype(), DType::kInt16);
  EXPECT_EQ(a->ToInt64().value(), (std::vector<int64_t>{-7, 300}));
}

// Regressions: a zero extent beside extents whose product overflows int64 threw out of the parser
// (C order) and overflowed a signed product in the Fortran transpose (undefined behaviour). Both must be a
// plain kOutOfRange from memory and from a file.
TEST(ParseNpy, OverflowingShapeWithAZeroExtentIsOutOfRangeInBothOrders) {
  for (bool fortran : {false, true}) {
    for (const char* descr : {"<f4", "|u1", "<U3"}) {
      const std::string file = testing::RawNpy(testing::OverflowingEmptyShapeHeader(descr, fortran));
      base::StatusOr<NpyArray> a = ParseNpy(file, "evil.npy");
      ASSERT_FALSE(a.ok()) << descr << " fortran " << fortran;
      EXPECT_EQ(a.status().code(), StatusCode::kOutOfRange) << a.status().ToString();
      EXPECT_NE(a.status().message().find("evil.npy"), std::string::npos) << a.status().ToString();
      EXPECT_NE(a.status().message().find("overflows"), std::string::npos) << a.status().ToString();
    }
  }
}

TEST(ReadNpy, OverflowingShapeWithAZeroExtentIsOutOfRange) {
  const std::string path = TempDir() + "/evil_shape.npy";
  for (bool fortran : {false, true}) {
    ASSERT_TRUE(base::WriteFileAtomically(path, testing::RawNpy(testing::OverflowingEmptyShapeHeader("<f8", fortran)))
                    .ok());
    EXPECT_EQ(ReadNpy(path).status().code(), StatusCode::kOutOfRange) << "fortran " << fortran;
  }
  fs::remove_all(TempDir());
}

TEST(ParseNpy, EmptyFortranArraysKeepTheirShape) {
  // The transpose returns before its stride products when an extent is zero.
  for (const std::string shape : {"(3, 0, 5)", "(0, 4)", "(1048576, 1048576, 0)"}) {
    const std::string file =
        testing::RawNpy("{'descr': '<i4', 'fortran_order': True, 'shape': " + shape + ", }");
    base::StatusOr<NpyArray> a = ParseNpy(file, "empty.npy");
    ASSERT_TRUE(a.ok()) << shape << ": " << a.status().ToString();
    EXPECT_EQ(a->size(), 0) << shape;
    EXPECT_EQ(a->num_bytes(), 0) << shape;
    EXPECT_TRUE(a->was_fortran_order());
  }
}

TEST(NpyArray, ConversionsFromEveryNumericDtype) {
  for (DType d : kAllNumeric) {
    auto a = ReadNpy(DataPath(FixtureName(d, "le")));
    ASSERT_TRUE(a.ok());
    auto f64 = a->ToFloat64();
    auto f32 = a->ToFloat32();
    ASSERT_TRUE(f64.ok() && f32.ok());
    for (int64_t i = 0; i < a->size(); ++i) {
      double want = 0;
      if (d == DType::kFloat16 || d == DType::kFloat32 || d == DType::kFloat64) {
        want = FixtureFloat(d, i);
      } else if (d == DType::kUInt64) {
        want = static_cast<double>(testing::FixtureUInt64(i));
      } else {
        want = static_cast<double>(testing::FixtureSigned(d, i));
      }
      EXPECT_EQ((*f64)[static_cast<size_t>(i)], want) << ToString(d) << " " << i;
      EXPECT_EQ((*f32)[static_cast<size_t>(i)], static_cast<float>(want)) << ToString(d) << " " << i;
    }
  }
}

TEST(NpyArray, ToInt64WrapsWideUnsignedAsStaticCast) {
  auto a = ReadNpy(DataPath(FixtureName(DType::kUInt64, "le")));
  ASSERT_TRUE(a.ok());
  auto v = a->ToInt64();
  ASSERT_TRUE(v.ok());
  EXPECT_EQ((*v)[23], static_cast<int64_t>(testing::FixtureUInt64(23)));  // 18400000000000000024 wraps
  EXPECT_LT((*v)[23], 0);
}

TEST(NpyArray, ToInt64AcceptsIntegralFloatsAndRejectsOthers) {
  const double ok_values[3] = {-3.0, 0.0, 4096.0};
  EXPECT_EQ(NpyArray::FromFloat64({3}, ok_values).ToInt64().value(), (std::vector<int64_t>{-3, 0, 4096}));
  for (double bad : {2.5, std::nan(""), std::numeric_limits<double>::infinity(), 9.3e18}) {
    const double values[2] = {1.0, bad};
    auto v = NpyArray::FromFloat64({2}, values).ToInt64();
    EXPECT_EQ(v.status().code(), StatusCode::kInvalidArgument) << bad;
    EXPECT_NE(v.status().message().find("element 1"), std::string::npos) << v.status().message();
  }
}

TEST(NpyArray, BoolConvertsToZeroOrOneEvenFromNonCanonicalBytes) {
  NpyArray a = NpyArray::FromRaw(DType::kBool, {3}, 1, {0, 1, 2}, false);
  EXPECT_EQ(a.ToInt64().value(), (std::vector<int64_t>{0, 1, 1}));
  EXPECT_EQ(a.ToFloat32().value(), (std::vector<float>{0.f, 1.f, 1.f}));
}

TEST(NpyArray, StringAndNumericConversionsRefuseTheOtherKind) {
  auto words = NpyArray::FromStrings({"a", "b"});
  EXPECT_EQ(words.ToFloat32().status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(words.ToFloat64().status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(words.ToInt64().status().code(), StatusCode::kInvalidArgument);
  const float v = 1.f;
  EXPECT_EQ(NpyArray::FromFloat32({1}, &v).ToStrings().status().code(), StatusCode::kInvalidArgument);
}

TEST(NpyArray, FromStringsSizesToTheLongestElement) {
  auto uni = NpyArray::FromStrings(testing::kUnicodeWords, /*unicode=*/true);
  EXPECT_EQ(uni.dtype(), DType::kUnicode);
  EXPECT_EQ(uni.item_size(), 6 * 4);  // "\U0001D11E clef" is 6 code points
  EXPECT_EQ(uni.ToStrings().value(), testing::kUnicodeWords);
  auto bytes = NpyArray::FromStrings(testing::BytesWords(6), /*unicode=*/false);
  EXPECT_EQ(bytes.dtype(), DType::kBytes);
  EXPECT_EQ(bytes.item_size(), 7);
  auto empty = NpyArray::FromStrings({"", ""});
  EXPECT_EQ(empty.item_size(), 4);  // at least one code point wide, like numpy's '<U1'
  EXPECT_EQ(empty.ToStrings().value(), (std::vector<std::string>{"", ""}));
}

TEST(NpyArray, FromStringsReplacesIllFormedUtf8) {
  auto a = NpyArray::FromStrings({std::string("a\xFF" "b")});
  EXPECT_EQ(a.ToStrings().value(), std::vector<std::string>{"a\xEF\xBF\xBD" "b"});  // U+FFFD
}

TEST(NpyArray, ToStringsReportsInvalidCodePointsAsDataLoss) {
  std::vector<uint8_t> bytes(8, 0);
  const uint32_t surrogate = 0xD800;
  std::memcpy(bytes.data() + 4, &surrogate, 4);
  NpyArray a = NpyArray::FromRaw(DType::kUnicode, {2}, 4, bytes, false);
  auto s = a.ToStrings();
  EXPECT_EQ(s.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(s.status().message().find("element 1"), std::string::npos);
}

TEST(HalfToFloat, HandlesSubnormalsInfinitiesNanAndSignedZero) {
  EXPECT_EQ(internal::HalfToFloat(0x3C00), 1.0f);
  EXPECT_EQ(internal::HalfToFloat(0xC000), -2.0f);
  EXPECT_EQ(internal::HalfToFloat(0x7BFF), 65504.0f);
  EXPECT_EQ(internal::HalfToFloat(0x0001), std::ldexp(1.0f, -24));  // smallest subnormal
  EXPECT_EQ(internal::HalfToFloat(0x03FF), std::ldexp(1023.0f, -24));  // largest subnormal
  EXPECT_EQ(internal::HalfToFloat(0x7C00), std::numeric_limits<float>::infinity());
  EXPECT_EQ(internal::HalfToFloat(0xFC00), -std::numeric_limits<float>::infinity());
  EXPECT_TRUE(std::isnan(internal::HalfToFloat(0x7E00)));
  EXPECT_TRUE(std::signbit(internal::HalfToFloat(0x8000)));
  EXPECT_EQ(internal::HalfToFloat(0x8000), 0.0f);
}

TEST(ShapeToString, NamesTheFirstWildcardNAndLaterOnesQuestionMarks) {
  EXPECT_EQ(ShapeToString({-1, 24, 4}), "[N,24,4]");
  EXPECT_EQ(ShapeToString({-1, -1}), "[N,?]");
  EXPECT_EQ(ShapeToString({}), "[]");
}

TEST(CheckShape, WildcardsMatchAnyExtentButNotAnotherRank) {
  EXPECT_TRUE(CheckShape({100, 24, 4}, {-1, 24, 4}, "x").ok());
  EXPECT_TRUE(CheckShape({}, {}, "x").ok());
  const base::Status s = CheckShape({100, 24, 3}, {-1, 24, 4}, "data.npz: key 'S'");
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message(), "data.npz: key 'S': expected shape [N,24,4], found [100,24,3]");
  EXPECT_EQ(CheckShape({100, 24}, {-1, 24, 4}, "x").code(), StatusCode::kInvalidArgument);
  EXPECT_THROW(ShapeMatches({3}, {-2}), std::invalid_argument);
}

}  // namespace
}  // namespace posewatch::io
