// src/learn/atom/atom_train_json.h — JSON of ATOM's per-epoch rows and target vectors, shared by the training summary
// (atom_train_summary.cc) and the checkpoint state (atom_train_loop.cc). Internal. Non-finite numbers are null.
#pragma once

#include <nlohmann/json.hpp>

#include <string>

#include "posewatch/learn/atom_model.h"
#include "posewatch/learn/atom_train_loop.h"

namespace posewatch::learn::internal {

nlohmann::json NumberOrNull(double x);
double NumberOr(const nlohmann::json& j, double fallback);
nlohmann::json TargetsToJson(const TargetVector& v);
/// Missing or null entries are NaN.
TargetVector TargetsFromJson(const nlohmann::json& a);
nlohmann::json AtomEpochToJson(const AtomEpochRecord& r);
/// Throws nlohmann::json::exception on a missing field (callers report kDataLoss).
AtomEpochRecord AtomEpochFromJson(const nlohmann::json& j);
/// A correlation with three decimals, "  n/a" when not finite.
std::string FormatR(double r);

}  // namespace posewatch::learn::internal
