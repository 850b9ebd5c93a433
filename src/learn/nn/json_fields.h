// src/learn/nn/json_fields.h — numbers and strings from the metadata and state JSON of model and checkpoint files,
// read without undefined behaviour or stray exceptions. Internal.
//
//   info.architecture.input_size = internal::JsonInteger<int>(a.at("input_size"));  // throws std::out_of_range
//   if (internal::JsonStringOr(j, "format", "") != kFormatName) return base::DataLossError(...);
//
// Why: nlohmann's get<int>() converts a floating-point value with static_cast, undefined behaviour beyond the
// integer's range (`1e300` in a corrupt file), and narrows an out-of-range integer silently; value(key, default)
// throws type_error for a key of another type (`"format": 5`), outside the loaders' try blocks.
#pragma once

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "posewatch/base/json_reader.h"
#include "posewatch/base/status.h"

namespace posewatch::learn::internal {

/// A metadata or state record of a model or checkpoint file, parsed with base::ParseJson's caps (bounded size and
/// nesting, so that every later dump(), copy and comparison of it is safe even when the file's checksums are
/// valid and its JSON was altered). Errors: kDataLoss "<what>: ..." (invalid, too deep or too long JSON).
inline base::StatusOr<nlohmann::json> ParseRecord(std::string_view text, std::string_view what) {
  base::StatusOr<nlohmann::json> j = base::ParseJson(text, what);
  if (!j.ok()) return base::DataLossError(j.status().message());
  return j;
}

/// `v` as an Int when it is an integer, or a floating-point number with an integral value, inside Int's range.
/// Throws std::out_of_range naming the value otherwise, nlohmann::json::type_error for a non-number.
template <typename Int>
Int JsonInteger(const nlohmann::json& v) {
  static_assert(std::is_integral_v<Int>);
  using Limits = std::numeric_limits<Int>;
  bool ok = false;
  if (v.is_number_float()) {
    const double d = v.get<double>();
    const double limit = std::ldexp(1.0, Limits::digits);  // 2^31 for int: Int holds [-limit, limit)
    ok = std::trunc(d) == d && d < limit && d >= (std::is_signed_v<Int> ? -limit : 0.0);
    if (ok) return static_cast<Int>(d);
  } else if (v.is_number_unsigned()) {
    const uint64_t u = v.get<uint64_t>();
    ok = u <= static_cast<uint64_t>(Limits::max());
    if (ok) return static_cast<Int>(u);
  } else if (v.is_number_integer()) {
    const int64_t i = v.get<int64_t>();
    ok = std::is_signed_v<Int> ? (i >= static_cast<int64_t>(Limits::min()) &&
                                  (Limits::digits >= 63 || i <= static_cast<int64_t>(Limits::max())))
                               : (i >= 0 && static_cast<uint64_t>(i) <= static_cast<uint64_t>(Limits::max()));
    if (ok) return static_cast<Int>(i);
  } else {
    return v.get<Int>();  // not a number: nlohmann's type_error names the type
  }
  throw std::out_of_range("expected an integer in [" + std::to_string(Limits::min()) + ", " +
                          std::to_string(Limits::max()) + "], found " + v.dump());
}

/// Every element of the array `v` through JsonInteger. Throws as JsonInteger does, type_error for a non-array.
template <typename Int>
std::vector<Int> JsonIntegers(const nlohmann::json& v) {
  if (!v.is_array()) return v.get<std::vector<Int>>();  // throws type_error naming the type
  std::vector<Int> out;
  out.reserve(v.size());
  for (const auto& e : v) out.push_back(JsonInteger<Int>(e));
  return out;
}

/// j[key] when `j` is an object holding a string there, else `fallback` (missing key, another type).
inline std::string JsonStringOr(const nlohmann::json& j, const char* key, const std::string& fallback) {
  if (!j.is_object()) return fallback;
  const auto it = j.find(key);
  return it != j.end() && it->is_string() ? it->get<std::string>() : fallback;
}

/// j[key] as an Int through JsonInteger, else `fallback` (missing key, another type, out of range).
template <typename Int>
Int JsonIntegerOr(const nlohmann::json& j, const char* key, Int fallback) {
  if (!j.is_object()) return fallback;
  const auto it = j.find(key);
  if (it == j.end() || !it->is_number()) return fallback;
  try {
    return JsonInteger<Int>(*it);
  } catch (const std::out_of_range&) {
    return fallback;
  }
}

/// What a message says was found at j[key]: the JSON text of the value (base::JsonForMessage, capped at 40
/// bytes), or "<missing>".
inline std::string JsonFound(const nlohmann::json& j, const char* key) {
  if (!j.is_object() || !j.contains(key)) return "<missing>";
  return base::JsonForMessage(j.at(key), 40);
}

}  // namespace posewatch::learn::internal
