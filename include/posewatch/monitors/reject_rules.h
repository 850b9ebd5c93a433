// posewatch/monitors/reject_rules.h — the rules file `posewatch calibrate` writes and the online suite reads.
//
//   POSEWATCH_ASSIGN_OR_RETURN(std::vector<monitors::RejectRule> rules, monitors::ReadRejectRules("rules.json"));
//   monitors::MonitorSuite::Options o;  o.reject = rules;  o.domain = "street";
//
// JSON layout ("schema": "posewatch.reject_rules/1"):
//   {"schema", "rules": [R, ...], "calibration": {...}}  with
//   R = {"monitor": "canny", "max_badness": 0.8 | "inf" | "-inf", "reject_if_invalid": true,
//        "bin": {"feature": "all"} | {"feature": "box_height_px", "min_px": 80, "max_px": 150 | "inf"}
//              | {"feature": "domain", "domain": "street"},
//        "guarantee": "text"}
// "calibration" is free-form (what was calibrated, on which data, n, the expected coverage); readers ignore it.
// A frame is rejected when any rule whose bin contains it rejects it (suite.h).
//
// Thread-safety: pure functions.
#pragma once

#include <nlohmann/json_fwd.hpp>

#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/monitors/suite.h"

namespace posewatch::monitors {

inline constexpr const char* kRejectRulesSchema = "posewatch.reject_rules/1";
/// The largest rules file ReadRejectRules reads: 4 MiB, a thousand times what calibrate writes for its finest bins.
inline constexpr size_t kMaxRejectRulesBytes = size_t{4} << 20;

/// The whole file as JSON; `calibration` goes under "calibration" (null = omitted).
nlohmann::json RejectRulesToJson(const std::vector<RejectRule>& rules, const nlohmann::json& calibration);
/// Inverse of RejectRulesToJson (the rules only). Errors: kInvalidArgument naming the JSON path, the expected
/// and the found value (wrong schema, missing key, mistyped value, invalid bin).
base::StatusOr<std::vector<RejectRule>> RejectRulesFromJson(const nlohmann::json& json);
/// Writes RejectRulesToJson pretty-printed, atomically. Errors as base::WriteFileAtomically.
base::Status WriteRejectRules(const std::string& path, const std::vector<RejectRule>& rules,
                              const nlohmann::json& calibration);
/// Reads a rules file through base::ReadJsonFile (at most kMaxRejectRulesBytes, bounded nesting). An empty rules
/// list is valid and logged as a warning (it decides nothing). Errors: base::ReadJsonFile's (kOutOfRange for a
/// file beyond the cap, kDataLoss for invalid or too deeply nested JSON); RejectRulesFromJson's errors with the
/// file name as context; values are quoted in bounded size (base::JsonForMessage).
base::StatusOr<std::vector<RejectRule>> ReadRejectRules(const std::string& path);

}  // namespace posewatch::monitors
