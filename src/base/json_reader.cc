// src/base/json_reader.cc — capped JSON parsing and bounded rendering (base/json_reader.h).
#include "posewatch/base/json_reader.h"

#include "posewatch/base/file.h"
#include "posewatch/base/range_check.h"

namespace posewatch::base {

Status JsonLimits::Validate() const {
  POSEWATCH_RETURN_IF_ERROR(CheckIntRange("JsonLimits", "max_bytes", static_cast<int64_t>(max_bytes), 1,
                                          int64_t{1} << 31));
  return CheckIntRange("JsonLimits", "max_depth", max_depth, 1, 10000);
}

int JsonNestingDepth(std::string_view text, int stop_above, size_t* offset) {
  int depth = 0, deepest = 0;
  bool in_string = false, escaped = false;
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      if (escaped) {
        escaped = false;
      } else if (c == '\\') {
        escaped = true;
      } else if (c == '"') {
        in_string = false;
      }
      continue;
    }
    switch (c) {
      case '"': in_string = true; break;
      case '[':
      case '{':
        if (++depth > deepest) {
          deepest = depth;
          if (deepest > stop_above) {
            if (offset != nullptr) *offset = i;
            return deepest;
          }
        }
        break;
      case ']':
      case '}':
        if (depth > 0) --depth;
        break;
      default: break;
    }
  }
  return deepest;
}

StatusOr<nlohmann::json> ParseJson(std::string_view text, std::string_view what, const JsonLimits& limits) {
  POSEWATCH_RETURN_IF_ERROR(limits.Validate());
  const std::string source(what);
  if (text.size() > limits.max_bytes) {
    return OutOfRangeError(source + ": " + std::to_string(text.size()) + " bytes of JSON, more than the limit of " +
                           std::to_string(limits.max_bytes));
  }
  size_t offset = 0;
  if (JsonNestingDepth(text, limits.max_depth, &offset) > limits.max_depth) {
    return DataLossError(source + ": JSON nested deeper than " + std::to_string(limits.max_depth) +
                         " levels (at byte " + std::to_string(offset) + ")");
  }
  try {
    return nlohmann::json::parse(text.begin(), text.end());
  } catch (const nlohmann::json::exception& e) {
    // nlohmann's message ends with the token it last read, which can be the whole of a long string.
    return DataLossError(source + ": not valid JSON (" + EscapeForMessage(e.what(), 200) + ")");
  } catch (const std::bad_alloc&) {
    return ResourceExhaustedError(source + ": out of memory while parsing " + std::to_string(text.size()) +
                                  " bytes of JSON");
  }
}

StatusOr<nlohmann::json> ReadJsonFile(const std::string& path, const JsonLimits& limits) {
  POSEWATCH_RETURN_IF_ERROR(limits.Validate());
  POSEWATCH_ASSIGN_OR_RETURN(std::string text, ReadFileToString(path, limits.max_bytes));
  return ParseJson(text, path, limits);
}

std::string JsonForMessage(const nlohmann::json& value, size_t max_bytes) {
  std::string text;
  try {
    // A dump longer than needed is cut below; the replace handler keeps invalid UTF-8 from throwing.
    text = value.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  } catch (const std::exception&) {
    text = std::string("<") + value.type_name() + ">";
  }
  return EscapeForMessage(text, max_bytes);
}

}  // namespace posewatch::base
