// tests/io/reference_arrays.h — the arrays of tests/fixtures/io/cpp_reference_{stored,compressed}.npz.
//
// Built through the public From* constructors. make_fixtures.py (reference_expected) holds the same list
// and checks the archives with numpy; NpzWriter.BytesMatchTheNumpyVerifiedReference rebuilds them here.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "io/fixture_values.h"
#include "posewatch/io/npy.h"

namespace posewatch::io::testing {

inline std::vector<std::pair<std::string, NpyArray>> ReferenceArrays() {
  std::vector<float> positions(24);
  std::vector<int64_t> indices(24);
  for (int64_t i = 0; i < 24; ++i) {
    positions[static_cast<size_t>(i)] = static_cast<float>(FixtureFloat(DType::kFloat32, i));
    indices[static_cast<size_t>(i)] = FixtureSigned(DType::kInt64, i);
  }
  std::vector<int32_t> ids(6);
  for (int64_t i = 0; i < 6; ++i) ids[static_cast<size_t>(i)] = static_cast<int32_t>(FixtureSigned(DType::kInt32, i));
  bool mask[5];
  for (int64_t i = 0; i < 5; ++i) mask[i] = FixtureSigned(DType::kBool, i) != 0;
  std::vector<uint8_t> pixels(8);
  for (int64_t i = 0; i < 8; ++i) pixels[static_cast<size_t>(i)] = static_cast<uint8_t>(FixtureSigned(DType::kUInt8, i));
  const double score = FixtureFloat(DType::kFloat64, 3);

  std::vector<std::pair<std::string, NpyArray>> out;
  out.emplace_back("positions", NpyArray::FromFloat32({2, 3, 4}, positions.data()));
  out.emplace_back("indices", NpyArray::FromInt64({2, 3, 4}, indices.data()));
  out.emplace_back("ids", NpyArray::FromInt32({3, 2}, ids.data()));
  out.emplace_back("mask", NpyArray::FromBool({5}, mask));
  out.emplace_back("pixels", NpyArray::FromUInt8({2, 2, 2}, pixels.data()));
  out.emplace_back("score", NpyArray::FromFloat64({}, &score));
  out.emplace_back("empty", NpyArray(DType::kFloat32, {0, 3}));
  out.emplace_back("names", NpyArray::FromStrings(kUnicodeWords, /*unicode=*/true));
  out.emplace_back("tags", NpyArray::FromStrings(BytesWords(6), /*unicode=*/false));
  return out;
}

}  // namespace posewatch::io::testing
