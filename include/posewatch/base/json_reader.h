// posewatch/base/json_reader.h — the one way posewatch parses JSON it did not just write itself: rules files,
// the metadata line of score shards, the metadata and state records inside model and checkpoint files, dataset
// descriptions, results files.
//
//   POSEWATCH_ASSIGN_OR_RETURN(nlohmann::json j, base::ReadJsonFile("rules.json"));
//   POSEWATCH_ASSIGN_OR_RETURN(nlohmann::json meta, base::ParseJson(text, "model.pt: metadata"));
//   return base::DataLossError(what + ": key 'format': expected 'atom', found " + base::JsonForMessage(j["format"]));
//
// Why a layer of its own: nlohmann's parser is iterative, but dump(), copies and comparisons of a value recurse
// once per nesting level, so a file of a million '[' parses and then crashes the process (SIGSEGV, a stack
// overflow) in the first error message that quotes it or the first copy of it. ParseJson refuses nesting deeper
// than JsonLimits::max_depth before nlohmann sees the text (a linear pre-scan), and texts longer than max_bytes;
// every value it returns is therefore safe to dump, copy and compare. JsonForMessage renders a value for a message
// in bounded size (base/quote.h).
//
// Errors: kDataLoss "<what>: not valid JSON (<parser's message, bounded>)", kDataLoss "<what>: JSON nested deeper
// than <max_depth> levels (at byte <offset>)", kOutOfRange "<what>: <n> bytes of JSON, more than the limit of <m>";
// ReadJsonFile adds ReadFileToString's errors.
//
// Thread-safety: pure functions.
#pragma once

#include <nlohmann/json.hpp>

#include <cstddef>
#include <string>
#include <string_view>

#include "posewatch/base/quote.h"
#include "posewatch/base/status.h"

namespace posewatch::base {

/// Caps on the JSON posewatch reads.
struct JsonLimits {
  /// Largest text, bytes. Default 16 MiB: posewatch's own JSON (a model's metadata with its training options and
  /// a 100 000-sample split string, a rules file, a shard line) is kilobytes to a few hundred kilobytes; a
  /// hand-made file is never near it. Range [1, 2^31].
  size_t max_bytes = size_t{16} << 20;
  /// Deepest nesting of arrays and objects (a scalar at the top is depth 0, `[1]` depth 1). Default 64: the
  /// deepest JSON posewatch writes is 4 levels; 64 leaves room for hand-edited files while keeping dump()'s
  /// recursion far from any stack limit, also in a thread with a small stack. Range [1, 10000].
  int max_depth = 64;
  /// Errors: kInvalidArgument naming the field and the range.
  Status Validate() const;
};

/// Parses `text` as one JSON document. `what` names the source in messages ("rules.json", "m.pt: member
/// 'extra/posewatch_meta.json'").
StatusOr<nlohmann::json> ParseJson(std::string_view text, std::string_view what, const JsonLimits& limits = {});

/// Reads `path` (at most limits.max_bytes; a bigger file is refused before it is read whole) and parses it;
/// messages name the path.
StatusOr<nlohmann::json> ReadJsonFile(const std::string& path, const JsonLimits& limits = {});

/// The nesting depth of the JSON text (brackets outside strings), stopping early once it exceeds `stop_above`;
/// `*offset` (if given) gets the byte where the depth first exceeded `stop_above`. For texts that are not JSON the
/// result is still a bound on what the parser would nest.
int JsonNestingDepth(std::string_view text, int stop_above, size_t* offset = nullptr);

/// `value` rendered for a message: its JSON text cut to `max_bytes` (control bytes escaped, the length given
/// when cut). For values from ParseJson (bounded depth), or any value posewatch built itself.
std::string JsonForMessage(const nlohmann::json& value, size_t max_bytes = kQuotedBytes);

}  // namespace posewatch::base
