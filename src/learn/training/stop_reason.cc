// src/learn/training/stop_reason.cc — StopReason names (learn/stop_reason.h).
#include "posewatch/learn/stop_reason.h"

#include <string>

#include "posewatch/base/quote.h"

namespace posewatch::learn {

std::string_view ToString(StopReason reason) {
  switch (reason) {
    case StopReason::kCompleted: return "completed";
    case StopReason::kEarlyStopping: return "early_stopping";
    case StopReason::kTimeBudget: return "time_budget";
    case StopReason::kCancelled: return "cancelled";
  }
  return "unknown";
}

base::StatusOr<StopReason> StopReasonFromString(std::string_view name) {
  for (StopReason r : {StopReason::kCompleted, StopReason::kEarlyStopping, StopReason::kTimeBudget,
                       StopReason::kCancelled}) {
    if (ToString(r) == name) return r;
  }
  return base::InvalidArgumentError("stop reason " + base::QuoteForMessage(name) +
                                    ": expected completed, early_stopping, time_budget or cancelled");
}

}  // namespace posewatch::learn
