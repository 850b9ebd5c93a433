// posewatch/base/range_check.h — the range checks of Options::Validate(), with one message format.
//
//   base::Status Options::Validate() const {
//     POSEWATCH_RETURN_IF_ERROR(base::CheckRange("Options", "probability", probability, 0.0, 1.0));
//     POSEWATCH_RETURN_IF_ERROR(base::CheckRange("Options", "min_scale", min_scale, 0.0, 1.0, base::Bounds::kOpenLow));
//     POSEWATCH_RETURN_IF_ERROR(base::CheckIntRange("Options", "epochs", epochs, 1, 10000));
//     return base::Status::Ok();
//   }
//
// Errors: kInvalidArgument "<owner>.<field>: expected a value in [lo, hi], found v" (an integer for CheckIntRange;
// "(" / ")" for open ends; "inf" for an infinite bound). NaN is outside every range.
// Thread-safety: pure functions.
#pragma once

#include <cstdint>
#include <string_view>

#include "posewatch/base/status.h"

namespace posewatch::base {

/// Which ends of a range are included.
enum class Bounds : uint8_t {
  kClosed,    ///< [lo, hi]
  kOpenLow,   ///< (lo, hi]
  kOpenHigh,  ///< [lo, hi)
  kOpen,      ///< (lo, hi)
};

/// Ok when `value` lies in the range, else kInvalidArgument naming owner.field, the range and the value.
Status CheckRange(std::string_view owner, std::string_view field, double value, double lo, double hi,
                  Bounds bounds = Bounds::kClosed);

/// As CheckRange for integers: "expected an integer in [lo, hi], found v" (both ends included).
Status CheckIntRange(std::string_view owner, std::string_view field, int64_t value, int64_t lo, int64_t hi);

}  // namespace posewatch::base
