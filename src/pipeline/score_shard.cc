// src/pipeline/score_shard.cc — shard spec, assignment rule and metadata line (pipeline/score_shard.h).
#include "posewatch/pipeline/score_shard.h"

#include <nlohmann/json.hpp>

#include <cstdio>
#include <limits>
#include <stdexcept>

#include "posewatch/base/json_fields.h"
#include "posewatch/base/json_reader.h"
#include "posewatch/base/quote.h"

namespace posewatch::pipeline {
namespace {

// Parses a non-empty run of decimal digits into [0, kMaxScoreShards]; false for anything else (or overflow).
bool ParseSmallCount(std::string_view text, int64_t* value) {
  if (text.empty() || text.size() > 9) return false;
  int64_t v = 0;
  for (char c : text) {
    if (c < '0' || c > '9') return false;
    v = v * 10 + (c - '0');
  }
  *value = v;
  return true;
}

void Fnv1a(uint64_t* h, std::string_view bytes) {
  for (unsigned char c : bytes) {
    *h ^= c;
    *h *= 1099511628211ull;
  }
}

}  // namespace

base::Status ScoreShard::Validate() const {
  if (count < 1 || count > kMaxScoreShards) {
    return base::InvalidArgumentError("shard " + ToString() + ": expected a shard count N in [1, " +
                                      std::to_string(kMaxScoreShards) + "], found N = " + std::to_string(count));
  }
  if (index < 0 || index >= count) {
    return base::InvalidArgumentError("shard " + ToString() + ": expected 0 <= K < N (K is 0-based), found K = " +
                                      std::to_string(index) + ", N = " + std::to_string(count));
  }
  return base::Status::Ok();
}

std::string ScoreShard::ToString() const { return std::to_string(index) + "/" + std::to_string(count); }

base::StatusOr<ScoreShard> ParseScoreShard(std::string_view text) {
  const size_t slash = text.find('/');
  int64_t k = 0, n = 0;
  if (slash == std::string_view::npos || !ParseSmallCount(text.substr(0, slash), &k) ||
      !ParseSmallCount(text.substr(slash + 1), &n)) {
    return base::InvalidArgumentError(base::QuoteForMessage(text) +
                                      ": expected K/N with decimal integers 0 <= K < N (K is 0-based, e.g. 0/4)");
  }
  if (n > kMaxScoreShards || k > kMaxScoreShards) {
    return base::InvalidArgumentError(base::QuoteForMessage(text) + ": expected a shard count N in [1, " +
                                      std::to_string(kMaxScoreShards) + "]");
  }
  ScoreShard shard;
  shard.index = static_cast<int>(k);
  shard.count = static_cast<int>(n);
  POSEWATCH_RETURN_IF_ERROR(shard.Validate());
  return shard;
}

std::vector<int> AssignSequencesToShards(const std::vector<int64_t>& frames, int count) {
  if (count < 1) throw std::invalid_argument("AssignSequencesToShards: count < 1");
  int64_t total = 0;
  for (int64_t s : frames) {
    if (s < 1) throw std::invalid_argument("AssignSequencesToShards: a sequence without frames");
    total += s;
  }
  std::vector<int> shard(frames.size(), 0);
  int64_t start = 0;
  for (size_t g = 0; g < frames.size(); ++g) {
    // floor(N * (c + s/2) / n) in integers: (2c + s) * N / (2n). 2n * N stays far below 2^63 for any dataset
    // that fits in memory (n < 2^40, N <= 10^5).
    const int64_t k = (2 * start + frames[g]) * static_cast<int64_t>(count) / (2 * total);
    shard[g] = static_cast<int>(std::min<int64_t>(k, count - 1));
    start += frames[g];
  }
  return shard;
}

std::vector<std::pair<size_t, size_t>> SequenceGroups(const data::Dataset& dataset,
                                                      const std::vector<int64_t>& order) {
  std::vector<std::pair<size_t, size_t>> groups;
  for (size_t b = 0; b < order.size();) {
    size_t e = b + 1;
    const int64_t seq = dataset.sample(order[b]).seq_id;
    if (seq >= 0) {
      while (e < order.size() && dataset.sample(order[e]).seq_id == seq) ++e;
    }
    groups.emplace_back(b, e);
    b = e;
  }
  return groups;
}

std::string DatasetFingerprint(const data::Dataset& dataset) {
  uint64_t h = 14695981039346656037ull;
  for (int64_t i = 0; i < dataset.size(); ++i) {
    const data::Sample& s = dataset.sample(i);
    Fnv1a(&h, s.imgname);
    Fnv1a(&h, std::string_view("\0", 1));
    const std::string ids = std::to_string(s.seq_id) + "," + std::to_string(s.frame) + ";";
    Fnv1a(&h, ids);
  }
  char hex[17];
  std::snprintf(hex, sizeof(hex), "%016llx", static_cast<unsigned long long>(h));
  return std::string("fnv1a64:") + hex;
}

std::string ScoreShardInfo::ToLine() const {
  nlohmann::json settings = nlohmann::json::parse(settings_json.empty() ? "{}" : settings_json, nullptr, false);
  if (!settings.is_object()) throw std::invalid_argument("ScoreShardInfo.settings_json: not a JSON object");
  nlohmann::json j = {{"schema", kScoreShardSchema},
                      {"shard", shard.index},
                      {"count", shard.count},
                      {"rule", rule},
                      {"dataset", dataset},
                      {"samples", samples},
                      {"fingerprint", fingerprint},
                      {"rows", rows},
                      {"sequences", sequences},
                      {"settings", settings}};
  return "#" + j.dump();  // one line: dump() escapes every control character inside strings
}

base::StatusOr<ScoreShardInfo> ScoreShardInfo::FromLine(std::string_view line, const std::string& source) {
  const std::string what = source + ": line 1 (the shard metadata of `posewatch score --shard`)";
  if (line.empty() || line[0] != '#') {
    return base::InvalidArgumentError(what + ": expected '#' followed by a JSON object, found " +
                                      base::QuoteForMessage(line, 40));
  }
  base::JsonLimits limits;
  limits.max_bytes = kMaxScoreShardLineBytes;
  base::StatusOr<nlohmann::json> parsed = base::ParseJson(line.substr(1), what, limits);
  if (!parsed.ok()) return base::InvalidArgumentError(parsed.status().message());
  nlohmann::json& j = *parsed;
  if (!j.is_object()) {
    return base::InvalidArgumentError(what + ": expected a JSON object after '#', found " + base::JsonForMessage(j));
  }
  base::JsonFieldReader in(what);
  const std::string schema = in.String(j, "schema", "");
  if (!in.ok()) return in.status();
  if (schema != kScoreShardSchema) {
    return base::InvalidArgumentError(what + ": key 'schema': expected \"" + kScoreShardSchema + "\", found " +
                                      base::JsonForMessage(j["schema"]));
  }
  ScoreShardInfo info;
  const int64_t k = in.Integer<int64_t>(j, "shard", ""), n = in.Integer<int64_t>(j, "count", "");
  info.samples = in.Integer<int64_t>(j, "samples", "");
  info.rows = in.Integer<int64_t>(j, "rows", "");
  info.rule = in.String(j, "rule", "");
  info.dataset = in.String(j, "dataset", "");
  info.fingerprint = in.String(j, "fingerprint", "");
  const nlohmann::json* sequences = in.Array(j, "sequences", "");
  const nlohmann::json* settings = in.Object(j, "settings", "");
  if (!in.ok()) return in.status();
  if (k < 0 || n < 1 || n > kMaxScoreShards || k >= n) {
    return base::InvalidArgumentError(what + ": keys 'shard', 'count': expected 0 <= shard < count <= " +
                                      std::to_string(kMaxScoreShards) + ", found " + std::to_string(k) + "/" +
                                      std::to_string(n));
  }
  info.shard.index = static_cast<int>(k);
  info.shard.count = static_cast<int>(n);
  if (info.samples < 0 || info.rows < 0) {
    return base::InvalidArgumentError(what + ": keys 'samples', 'rows': expected counts >= 0, found " +
                                      std::to_string(info.samples) + ", " + std::to_string(info.rows));
  }
  for (const nlohmann::json& s : *sequences) {
    int64_t id = -1;
    if (!base::JsonIntegerValue(s, &id) || id < 0) {
      return base::InvalidArgumentError(what + ": key 'sequences': expected sequence ids >= 0, found " +
                                        base::JsonForMessage(s));
    }
    info.sequences.push_back(id);
  }
  info.settings_json = settings->dump();
  return info;
}

bool LooksLikeScoreShard(std::string_view text) { return text.size() >= 2 && text[0] == '#' && text[1] == '{'; }

}  // namespace posewatch::pipeline
