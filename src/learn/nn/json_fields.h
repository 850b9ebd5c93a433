// src/learn/nn/json_fields.h — numbers and strings from the metadata and state JSON of model and checkpoint files,
// read without undefined behaviour or stray exceptions. Internal.
//
//   info.architecture.input_size = internal::JsonInteger<int>(a.at("input_size"));  // throws std::out_of_range
//   if (internal::JsonStringOr(j, "format", "") != kFormatName) return base::DataLossError(...);
//
// Why typed access: nlohmann's get<int>() converts a floating-point value with static_cast, undefined behaviour
// beyond the integer's range (`1e300` in a corrupt file), and narrows an out-of-range integer silently;
// value(key, default) throws type_error for a key of another type (`"format": 5`), outside the loaders' try
// blocks. The accessors are base's (base/json_fields.h), the one typed reader eval and pipeline use too.
#pragma once

#include <nlohmann/json.hpp>

#include <string_view>

#include "posewatch/base/json_fields.h"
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

using base::JsonFound;
using base::JsonInteger;
using base::JsonIntegerOr;
using base::JsonIntegers;
using base::JsonStringOr;

}  // namespace posewatch::learn::internal
