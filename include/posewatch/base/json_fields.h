// posewatch/base/json_fields.h — typed access to the fields of JSON that base::ParseJson / ReadJsonFile returned:
// results files, score-shard metadata lines, the metadata and state records of model and checkpoint files, a
// synthetic split's meta.json. The one place that decides what counts as an integer, a number or a string.
//
//   base::JsonFieldReader in("results.json");               // names the source in every message
//   const std::string name = in.String(j, "name", "$");     // "$.name"
//   const int64_t n = in.Integer<int64_t>(j, "num_samples", "$");
//   if (!in.ok()) return in.status();    // "results.json: $.num_samples: expected an integer, found string \"many\""
//
//   const int width = base::JsonIntegerOr<int>(meta, "width", 640);   // a default for missing or mistyped keys
//
// Contract:
//  - Nothing here throws for any input except JsonInteger / JsonIntegers, which throw std::out_of_range or
//    nlohmann::json::type_error by design, for loaders that catch every nlohmann exception in one place.
//  - An integer field accepts a JSON integer, or a floating-point number with an integral value, inside the C++
//    type's range (nlohmann's get<int>() would cast `1e300` with undefined behaviour and narrow silently).
//  - JsonFieldReader keeps the first error: later calls return empty values and leave it; messages read
//    "<what>: <field>: expected <what was expected>, found <type and value | nothing>", where <field> is
//    "<path>.<key>" ("$.datasets[0].name") or, with an empty path, "key '<key>'".
//
// Thread-safety: the functions are pure; a JsonFieldReader belongs to one thread.
#pragma once

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "posewatch/base/json_reader.h"
#include "posewatch/base/status.h"

namespace posewatch::base {

/// `v` as an Int into *out when it is an integer, or a floating-point number with an integral value, inside Int's
/// range; false (and *out untouched) otherwise, also for a non-number.
template <typename Int>
bool JsonIntegerValue(const nlohmann::json& v, Int* out) {
  static_assert(std::is_integral_v<Int>);
  using Limits = std::numeric_limits<Int>;
  if (v.is_number_float()) {
    const double d = v.get<double>();
    const double limit = std::ldexp(1.0, Limits::digits);  // 2^31 for int: Int holds [-limit, limit)
    if (!(std::trunc(d) == d && d < limit && d >= (std::is_signed_v<Int> ? -limit : 0.0))) return false;
    *out = static_cast<Int>(d);
    return true;
  }
  if (v.is_number_unsigned()) {
    const uint64_t u = v.get<uint64_t>();
    if (u > static_cast<uint64_t>(Limits::max())) return false;
    *out = static_cast<Int>(u);
    return true;
  }
  if (v.is_number_integer()) {
    const int64_t i = v.get<int64_t>();
    const bool ok =
        std::is_signed_v<Int>
            ? (i >= static_cast<int64_t>(Limits::min()) &&
               (Limits::digits >= 63 || i <= static_cast<int64_t>(Limits::max())))
            : (i >= 0 && static_cast<uint64_t>(i) <= static_cast<uint64_t>(Limits::max()));
    if (!ok) return false;
    *out = static_cast<Int>(i);
    return true;
  }
  return false;
}

/// What an integer field of type Int expects, for messages: "an integer", "a non-negative integer" or
/// "an integer in [min, max]".
template <typename Int>
std::string JsonIntegerExpected() {
  using Limits = std::numeric_limits<Int>;
  if constexpr (std::is_same_v<Int, int64_t>) return "an integer";
  if constexpr (std::is_same_v<Int, uint64_t>) return "a non-negative integer";
  return "an integer in [" + std::to_string(Limits::min()) + ", " + std::to_string(Limits::max()) + "]";
}

/// `v` through JsonIntegerValue. Throws std::out_of_range naming the value when it is a number outside Int (or
/// not integral), nlohmann::json::type_error (naming the type) for a non-number.
template <typename Int>
Int JsonInteger(const nlohmann::json& v) {
  Int out{};
  if (JsonIntegerValue(v, &out)) return out;
  if (!v.is_number()) return v.get<Int>();  // throws type_error
  using Limits = std::numeric_limits<Int>;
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
std::string JsonStringOr(const nlohmann::json& j, std::string_view key, const std::string& fallback);

/// j[key] as an Int through JsonIntegerValue, else `fallback` (missing key, another type, out of range).
template <typename Int>
Int JsonIntegerOr(const nlohmann::json& j, std::string_view key, Int fallback) {
  if (!j.is_object()) return fallback;
  const auto it = j.find(key);
  Int out = fallback;
  if (it == j.end() || !JsonIntegerValue(*it, &out)) return fallback;
  return out;
}

/// What a message says was found at j[key]: the JSON text of the value (JsonForMessage, at most `max_bytes`),
/// or "<missing>".
std::string JsonFound(const nlohmann::json& j, std::string_view key, size_t max_bytes = 40);

/// What a message says a value is: its type and, for a scalar, its text ("string \"many\"", "number 1.5",
/// "object"); "nothing" for nullptr (a missing key).
std::string JsonDescribeFound(const nlohmann::json* value);

/// Typed, non-throwing reading of the fields of one JSON document; the first error wins (see the file comment).
class JsonFieldReader {
 public:
  /// `what` names the source ("results.json", "shard0.csv: line 1"); "" = messages start at the field (a caller
  /// adds the file as context). `code`: the code of every error (kInvalidArgument for user files, kDataLoss for
  /// files posewatch wrote and a reader found altered).
  explicit JsonFieldReader(std::string what = "", StatusCode code = StatusCode::kInvalidArgument);

  const Status& status() const { return status_; }
  bool ok() const { return status_.ok(); }

  /// obj[key]; nullptr (and the error) when `obj` is not an object or has no `key`. `expected` describes the
  /// value for the message.
  const nlohmann::json* Get(const nlohmann::json& obj, std::string_view key, const std::string& path,
                            const std::string& expected = "a value");
  /// True when `obj` is an object holding `key` (optional fields); never an error.
  static bool Has(const nlohmann::json& obj, std::string_view key);

  /// A number; null is NaN and the strings "inf", "-inf", "nan" are themselves (how posewatch writes non-finite
  /// numbers). `field` names `j` in the message.
  double Number(const nlohmann::json& j, const std::string& field);
  double Number(const nlohmann::json& obj, std::string_view key, const std::string& path);
  /// An integer through JsonIntegerValue.
  template <typename Int>
  Int Integer(const nlohmann::json& obj, std::string_view key, const std::string& path) {
    const nlohmann::json* j = Get(obj, key, path, JsonIntegerExpected<Int>());
    Int out{};
    if (j && !JsonIntegerValue(*j, &out)) Fail(FieldName(path, key), JsonIntegerExpected<Int>(), j);
    return ok() ? out : Int{};
  }
  bool Bool(const nlohmann::json& obj, std::string_view key, const std::string& path);
  std::string String(const nlohmann::json& obj, std::string_view key, const std::string& path);
  /// The array / object at obj[key]; nullptr (and the error) for another type.
  const nlohmann::json* Array(const nlohmann::json& obj, std::string_view key, const std::string& path);
  const nlohmann::json* Object(const nlohmann::json& obj, std::string_view key, const std::string& path);

  /// The value of `v`, or T{} and v's error (with `field` as context) when it failed.
  template <typename T>
  T Check(StatusOr<T> v, const std::string& field) {
    if (!ok()) return T{};
    if (!v.ok()) {
      status_ = v.status().WithContext(Prefix() + field);
      return T{};
    }
    return std::move(v).value();
  }

  /// Records "<field>: expected <expected>, found <found>" unless an error is recorded already.
  void Fail(const std::string& field, const std::string& expected, const nlohmann::json* found);

  /// "<path>.<key>", or "key '<key>'" for an empty path.
  static std::string FieldName(const std::string& path, std::string_view key);

 private:
  std::string Prefix() const { return what_.empty() ? "" : what_ + ": "; }
  std::string what_;
  StatusCode code_;
  Status status_;
};

}  // namespace posewatch::base
