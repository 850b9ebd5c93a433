// src/base/json_fields.cc — typed, non-throwing field access (base/json_fields.h).
#include "posewatch/base/json_fields.h"

namespace posewatch::base {

using nlohmann::json;

std::string JsonStringOr(const json& j, std::string_view key, const std::string& fallback) {
  if (!j.is_object()) return fallback;
  const auto it = j.find(key);
  return it != j.end() && it->is_string() ? it->get<std::string>() : fallback;
}

std::string JsonFound(const json& j, std::string_view key, size_t max_bytes) {
  if (!j.is_object()) return "<missing>";
  const auto it = j.find(key);
  if (it == j.end()) return "<missing>";
  return JsonForMessage(*it, max_bytes);
}

std::string JsonDescribeFound(const json* value) {
  if (value == nullptr) return "nothing";
  if (value->is_structured()) return value->type_name();
  return std::string(value->type_name()) + " " + JsonForMessage(*value, 40);
}

JsonFieldReader::JsonFieldReader(std::string what, StatusCode code) : what_(std::move(what)), code_(code) {}

std::string JsonFieldReader::FieldName(const std::string& path, std::string_view key) {
  return path.empty() ? "key '" + std::string(key) + "'" : path + "." + std::string(key);
}

void JsonFieldReader::Fail(const std::string& field, const std::string& expected, const json* found) {
  if (!ok()) return;
  status_ = Status(code_, Prefix() + field + ": expected " + expected + ", found " + JsonDescribeFound(found));
}

bool JsonFieldReader::Has(const json& obj, std::string_view key) {
  return obj.is_object() && obj.find(key) != obj.end();
}

const json* JsonFieldReader::Get(const json& obj, std::string_view key, const std::string& path,
                                 const std::string& expected) {
  if (!ok()) return nullptr;
  if (!obj.is_object()) {
    Fail(path.empty() ? "the document" : path, "an object", &obj);
    return nullptr;
  }
  const auto it = obj.find(key);
  if (it == obj.end()) {
    Fail(FieldName(path, key), expected, nullptr);
    return nullptr;
  }
  return &*it;
}

double JsonFieldReader::Number(const json& j, const std::string& field) {
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  constexpr double kInf = std::numeric_limits<double>::infinity();
  if (!ok()) return kNaN;
  if (j.is_null()) return kNaN;
  if (j.is_number()) return j.get<double>();
  if (j.is_string()) {
    const std::string& s = j.get_ref<const std::string&>();
    if (s == "inf") return kInf;
    if (s == "-inf") return -kInf;
    if (s == "nan") return kNaN;
  }
  Fail(field, "a number, null, \"inf\" or \"-inf\"", &j);
  return kNaN;
}

double JsonFieldReader::Number(const json& obj, std::string_view key, const std::string& path) {
  const json* j = Get(obj, key, path, "a number");
  return j ? Number(*j, FieldName(path, key)) : std::numeric_limits<double>::quiet_NaN();
}

bool JsonFieldReader::Bool(const json& obj, std::string_view key, const std::string& path) {
  const json* j = Get(obj, key, path, "a boolean");
  if (!j) return false;
  if (!j->is_boolean()) {
    Fail(FieldName(path, key), "a boolean", j);
    return false;
  }
  return j->get<bool>();
}

std::string JsonFieldReader::String(const json& obj, std::string_view key, const std::string& path) {
  const json* j = Get(obj, key, path, "a string");
  if (!j) return "";
  if (!j->is_string()) {
    Fail(FieldName(path, key), "a string", j);
    return "";
  }
  return j->get<std::string>();
}

const json* JsonFieldReader::Array(const json& obj, std::string_view key, const std::string& path) {
  const json* j = Get(obj, key, path, "an array");
  if (j && !j->is_array()) {
    Fail(FieldName(path, key), "an array", j);
    return nullptr;
  }
  return j;
}

const json* JsonFieldReader::Object(const json& obj, std::string_view key, const std::string& path) {
  const json* j = Get(obj, key, path, "an object");
  if (j && !j->is_object()) {
    Fail(FieldName(path, key), "an object", j);
    return nullptr;
  }
  return j;
}

}  // namespace posewatch::base
