// src/base/range_check.cc — the range checks of Options::Validate() (base/range_check.h).
#include "posewatch/base/range_check.h"

#include <cmath>
#include <sstream>
#include <string>

namespace posewatch::base {
namespace {

void PutNumber(std::ostringstream& os, double v) {
  if (std::isinf(v)) {
    os << (v > 0 ? "inf" : "-inf");
  } else {
    os << v;
  }
}

}  // namespace

Status CheckRange(std::string_view owner, std::string_view field, double value, double lo, double hi,
                  Bounds bounds) {
  const bool open_lo = bounds == Bounds::kOpenLow || bounds == Bounds::kOpen;
  const bool open_hi = bounds == Bounds::kOpenHigh || bounds == Bounds::kOpen;
  const bool above_lo = open_lo ? value > lo : value >= lo;
  const bool below_hi = open_hi ? value < hi : value <= hi;
  if (above_lo && below_hi) return Status::Ok();  // false for NaN
  std::ostringstream os;
  os << owner << "." << field << ": expected a value in " << (open_lo ? "(" : "[");
  PutNumber(os, lo);
  os << ", ";
  PutNumber(os, hi);
  os << (open_hi ? ")" : "]") << ", found ";
  PutNumber(os, value);
  return InvalidArgumentError(os.str());
}

Status CheckIntRange(std::string_view owner, std::string_view field, int64_t value, int64_t lo, int64_t hi) {
  if (value >= lo && value <= hi) return Status::Ok();
  return InvalidArgumentError(std::string(owner) + "." + std::string(field) + ": expected an integer in [" +
                              std::to_string(lo) + ", " + std::to_string(hi) + "], found " + std::to_string(value));
}

}  // namespace posewatch::base
