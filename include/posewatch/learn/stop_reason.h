// posewatch/learn/stop_reason.h — why a training run of `learn` ended (ATOM, the segmenter, posewatch-hmr).
//
//   POSEWATCH_ASSIGN_OR_RETURN(learn::AtomTrainSummary s, learn::TrainOnExamples(train, val, options, &model));
//   if (s.stop_reason == learn::StopReason::kTimeBudget) std::cerr << "the budget cut the schedule\n";
//
// The summaries' JSON writes the reason as ToString's text.
#pragma once

#include <string_view>

#include "posewatch/base/status.h"

namespace posewatch::learn {

enum class StopReason {
  kCompleted,      ///< every planned epoch ran
  kEarlyStopping,  ///< the validation score stopped improving (ATOM's early_stopping_patience)
  kTimeBudget,     ///< the time budget cut the schedule (ATOM's max_train_seconds, posewatch-hmr's time_budget_s)
  kCancelled,      ///< the progress callback returned false or Ctrl-C was pressed
};

/// "completed", "early_stopping", "time_budget", "cancelled".
std::string_view ToString(StopReason reason);
/// Parses ToString's names. Errors: kInvalidArgument naming the text and the accepted names.
base::StatusOr<StopReason> StopReasonFromString(std::string_view name);

}  // namespace posewatch::learn
