// tests/io/fixture_values.h — the known answers of tests/fixtures/io/make_fixtures.py, built independently in C++.
//
// Element i (C-order linear index) of every numeric fixture equals the formula below for its dtype; the
// Python script uses the same formulas. Float formulas are dyadic rationals, exact in float16/32/64.
#pragma once

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "posewatch/io/npy.h"

namespace posewatch::io::testing {

inline const std::vector<int64_t> kFixtureShape = {2, 3, 4};

inline const std::vector<std::string> kUnicodeWords = {"", "a", "\xC3\xA4\xC3\xB6", "\xE2\x82\xACuro",
                                                       "\xF0\x9D\x84\x9E clef", "na\xC3\xAFve"};

/// b"x0", b"x1y", b"x2yy", ...
inline std::string BytesWord(int64_t i) { return "x" + std::to_string(i) + std::string(static_cast<size_t>(i), 'y'); }
inline std::vector<std::string> BytesWords(int64_t n) {
  std::vector<std::string> out;
  for (int64_t i = 0; i < n; ++i) out.push_back(BytesWord(i));
  return out;
}

inline int64_t FixtureSigned(DType dtype, int64_t i) {
  switch (dtype) {
    case DType::kBool: return i % 3 == 0 ? 1 : 0;
    case DType::kInt8: return 5 * i - 60;
    case DType::kUInt8: return 10 * i + 3;
    case DType::kInt16: return 1000 * i - 12000;
    case DType::kUInt16: return 2000 * i + 7;
    case DType::kInt32: return 100000007 * i - 1200000000;
    case DType::kUInt32: return 150000001 * i + 5;
    case DType::kInt64: return 400000000000000007 * i - 4600000000000000000;
    default: throw std::logic_error("FixtureSigned: not an integer dtype below 64 unsigned bits");
  }
}
inline uint64_t FixtureUInt64(int64_t i) { return 800000000000000001ull * static_cast<uint64_t>(i) + 1; }

inline double FixtureFloat(DType dtype, int64_t i) {
  const double x = static_cast<double>(i);
  switch (dtype) {
    case DType::kFloat16: return (x - 10) * 0.25;
    case DType::kFloat32: return (x - 10) * 0.125 + x * x / 1024.0;
    case DType::kFloat64: return (x - 10) * 0.125 + x * x / 1024.0 + x * 0x1p-40;
    default: throw std::logic_error("FixtureFloat: not a float dtype");
  }
}

template <typename T>
void StoreAt(NpyArray* a, int64_t i, T v) {
  std::memcpy(a->mutable_data() + i * static_cast<int64_t>(sizeof(T)), &v, sizeof(T));
}

/// The expected C-ordered native-endian array for a numeric dtype other than float16 (whose values tests
/// compare after widening, see FixtureFloat).
inline NpyArray ExpectedNumeric(DType dtype, const std::vector<int64_t>& shape) {
  NpyArray a(dtype, shape);
  for (int64_t i = 0; i < a.size(); ++i) {
    switch (dtype) {
      case DType::kBool: StoreAt<uint8_t>(&a, i, static_cast<uint8_t>(FixtureSigned(dtype, i))); break;
      case DType::kInt8: StoreAt<int8_t>(&a, i, static_cast<int8_t>(FixtureSigned(dtype, i))); break;
      case DType::kUInt8: StoreAt<uint8_t>(&a, i, static_cast<uint8_t>(FixtureSigned(dtype, i))); break;
      case DType::kInt16: StoreAt<int16_t>(&a, i, static_cast<int16_t>(FixtureSigned(dtype, i))); break;
      case DType::kUInt16: StoreAt<uint16_t>(&a, i, static_cast<uint16_t>(FixtureSigned(dtype, i))); break;
      case DType::kInt32: StoreAt<int32_t>(&a, i, static_cast<int32_t>(FixtureSigned(dtype, i))); break;
      case DType::kUInt32: StoreAt<uint32_t>(&a, i, static_cast<uint32_t>(FixtureSigned(dtype, i))); break;
      case DType::kInt64: StoreAt<int64_t>(&a, i, FixtureSigned(dtype, i)); break;
      case DType::kUInt64: StoreAt<uint64_t>(&a, i, FixtureUInt64(i)); break;
      case DType::kFloat32: StoreAt<float>(&a, i, static_cast<float>(FixtureFloat(dtype, i))); break;
      case DType::kFloat64: StoreAt<double>(&a, i, FixtureFloat(dtype, i)); break;
      default: throw std::logic_error("ExpectedNumeric: unsupported dtype");
    }
  }
  return a;
}

inline std::string DataPath(const std::string& name) { return std::string(POSEWATCH_TEST_DATA) + "/io/" + name; }

}  // namespace posewatch::io::testing
