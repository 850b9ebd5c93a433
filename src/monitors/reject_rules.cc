#include "posewatch/monitors/reject_rules.h"

#include <nlohmann/json.hpp>

#include <cmath>

#include "posewatch/base/file.h"
#include "posewatch/base/json_reader.h"
#include "posewatch/base/logging.h"

namespace posewatch::monitors {
namespace {

using nlohmann::json;

json Number(double v) {
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return v;
}

std::string TypeName(const json& j) { return j.is_null() ? "nothing" : std::string(j.type_name()); }

base::Status ReadNumber(const json& obj, const char* key, const std::string& path, double* out) {
  if (!obj.contains(key)) return base::InvalidArgumentError(path + "." + key + ": missing (expected a number)");
  const json& v = obj.at(key);
  if (v.is_number()) {
    *out = v.get<double>();
    return base::Status::Ok();
  }
  if (v.is_string() && (v == "inf" || v == "-inf")) {
    *out = v == "inf" ? kInf : -kInf;
    return base::Status::Ok();
  }
  return base::InvalidArgumentError(path + "." + key + ": expected a number, \"inf\" or \"-inf\", found " +
                                    TypeName(v) + " " + base::JsonForMessage(v));
}

}  // namespace

json RejectRulesToJson(const std::vector<RejectRule>& rules, const json& calibration) {
  json out;
  out["schema"] = kRejectRulesSchema;
  json list = json::array();
  for (const RejectRule& r : rules) {
    json j;
    j["monitor"] = r.monitor;
    j["max_badness"] = Number(r.max_badness);
    j["reject_if_invalid"] = r.reject_if_invalid;
    json bin;
    bin["feature"] = std::string(ToString(r.bin.feature));
    if (r.bin.feature == RuleBin::Feature::kBoxHeightPx) {
      bin["min_px"] = Number(r.bin.min_px);
      bin["max_px"] = Number(r.bin.max_px);
    } else if (r.bin.feature == RuleBin::Feature::kDomain) {
      bin["domain"] = r.bin.domain;
    }
    j["bin"] = bin;
    j["guarantee"] = r.guarantee;
    list.push_back(std::move(j));
  }
  out["rules"] = std::move(list);
  if (!calibration.is_null()) out["calibration"] = calibration;
  return out;
}

base::StatusOr<std::vector<RejectRule>> RejectRulesFromJson(const json& j) {
  if (!j.is_object() || !j.contains("schema") || j.at("schema") != kRejectRulesSchema) {
    return base::InvalidArgumentError(std::string("schema: expected \"") + kRejectRulesSchema + "\", found " +
                                      (j.is_object() && j.contains("schema") ? base::JsonForMessage(j.at("schema")) : "none"));
  }
  if (!j.contains("rules") || !j.at("rules").is_array()) {
    return base::InvalidArgumentError("rules: expected an array, found " +
                                      (j.contains("rules") ? TypeName(j.at("rules")) : std::string("nothing")));
  }
  std::vector<RejectRule> rules;
  const json& list = j.at("rules");
  for (size_t i = 0; i < list.size(); ++i) {
    const std::string path = "rules[" + std::to_string(i) + "]";
    const json& r = list[i];
    if (!r.is_object()) return base::InvalidArgumentError(path + ": expected an object, found " + TypeName(r));
    RejectRule rule;
    if (!r.contains("monitor") || !r.at("monitor").is_string() || r.at("monitor").get<std::string>().empty()) {
      return base::InvalidArgumentError(path + ".monitor: expected a monitor name, found " +
                                        (r.contains("monitor") ? base::JsonForMessage(r.at("monitor")) : "nothing"));
    }
    rule.monitor = r.at("monitor").get<std::string>();
    POSEWATCH_RETURN_IF_ERROR(ReadNumber(r, "max_badness", path, &rule.max_badness));
    if (r.contains("reject_if_invalid")) {
      if (!r.at("reject_if_invalid").is_boolean()) {
        return base::InvalidArgumentError(path + ".reject_if_invalid: expected true or false, found " +
                                          base::JsonForMessage(r.at("reject_if_invalid")));
      }
      rule.reject_if_invalid = r.at("reject_if_invalid").get<bool>();
    }
    if (r.contains("bin")) {
      const json& b = r.at("bin");
      if (!b.is_object() || !b.contains("feature") || !b.at("feature").is_string()) {
        return base::InvalidArgumentError(path + ".bin: expected {\"feature\": ...}, found " + base::JsonForMessage(b));
      }
      base::StatusOr<RuleBin::Feature> f = RuleBinFeatureFromString(b.at("feature").get<std::string>());
      if (!f.ok()) {
        return base::InvalidArgumentError(path + ".bin.feature: expected all, box_height_px or domain, found " +
                                          base::JsonForMessage(b.at("feature")));
      }
      rule.bin.feature = *f;
      if (rule.bin.feature == RuleBin::Feature::kBoxHeightPx) {
        POSEWATCH_RETURN_IF_ERROR(ReadNumber(b, "min_px", path + ".bin", &rule.bin.min_px));
        POSEWATCH_RETURN_IF_ERROR(ReadNumber(b, "max_px", path + ".bin", &rule.bin.max_px));
      } else if (rule.bin.feature == RuleBin::Feature::kDomain) {
        if (!b.contains("domain") || !b.at("domain").is_string()) {
          return base::InvalidArgumentError(path + ".bin.domain: expected a string");
        }
        rule.bin.domain = b.at("domain").get<std::string>();
      }
      POSEWATCH_RETURN_IF_ERROR(rule.bin.Validate().WithContext(path + ".bin"));
    }
    if (r.contains("guarantee")) {
      if (!r.at("guarantee").is_string()) {
        return base::InvalidArgumentError(path + ".guarantee: expected a string, found " + TypeName(r.at("guarantee")));
      }
      rule.guarantee = r.at("guarantee").get<std::string>();
    }
    rules.push_back(std::move(rule));
  }
  return rules;
}

base::Status WriteRejectRules(const std::string& path, const std::vector<RejectRule>& rules, const json& calibration) {
  return base::WriteFileAtomically(path, RejectRulesToJson(rules, calibration).dump(2) + "\n");
}

base::StatusOr<std::vector<RejectRule>> ReadRejectRules(const std::string& path) {
  base::JsonLimits limits;
  limits.max_bytes = kMaxRejectRulesBytes;
  POSEWATCH_ASSIGN_OR_RETURN(json j, base::ReadJsonFile(path, limits));
  base::StatusOr<std::vector<RejectRule>> rules = RejectRulesFromJson(j);
  if (!rules.ok()) return rules.status().WithContext(path);
  if (rules->empty()) {
    // Valid, but a suite given no rule decides nothing: every frame comes out "no_threshold".
    POSEWATCH_LOG(kWarning) << path << ": holds no rules (\"rules\": []): nothing will be accepted or rejected";
  }
  return rules;
}

}  // namespace posewatch::monitors
