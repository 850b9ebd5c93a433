// src/pipeline/merge_scores.cc — join score shards into the unsharded table (pipeline/merge_scores.h).
#include "posewatch/pipeline/merge_scores.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <map>
#include <string_view>

#include "posewatch/base/file.h"
#include "posewatch/base/json_reader.h"
#include "posewatch/base/quote.h"

namespace posewatch::pipeline {
namespace {

constexpr std::string_view kBadnessSuffix = "_badness";

struct Shard {
  std::string path;
  ScoreShardInfo info;
  io::CsvTable table;
};

base::StatusOr<Shard> ReadShard(const std::string& path) {
  POSEWATCH_ASSIGN_OR_RETURN(std::string text, base::ReadFileToString(path));
  if (!LooksLikeScoreShard(text)) {
    return base::InvalidArgumentError(
        path + ": not a shard of `posewatch score --shard K/N`: its first line is not the shard metadata "
               "('#{\"schema\":\"" + kScoreShardSchema + "\", ...}'); a score CSV written without --shard is "
               "already the whole table");
  }
  const size_t eol = text.find('\n');
  if (eol == std::string::npos) {
    return base::DataLossError(path + ": has the shard metadata line but no header line after it (truncated?)");
  }
  Shard shard;
  shard.path = path;
  std::string_view line(text.data(), eol);
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  POSEWATCH_ASSIGN_OR_RETURN(shard.info, ScoreShardInfo::FromLine(line, path));
  base::StatusOr<io::CsvTable> table = io::ParseCsv(std::string_view(text).substr(eol + 1), path);
  if (!table.ok()) {
    return base::Status(table.status().code(),
                        table.status().message() + " (line numbers count from the line after the shard metadata)");
  }
  shard.table = std::move(table).value();
  if (shard.table.num_rows() != shard.info.rows) {
    return base::DataLossError(path + ": the shard metadata line records " + std::to_string(shard.info.rows) +
                               " rows, the file has " + std::to_string(shard.table.num_rows()) + " (truncated?)");
  }
  return shard;
}

std::string Monitors(const std::vector<std::string>& columns) {
  std::string out;
  for (const std::string& c : columns) {
    if (c.size() > kBadnessSuffix.size() &&
        c.compare(c.size() - kBadnessSuffix.size(), kBadnessSuffix.size(), kBadnessSuffix) == 0) {
      out += (out.empty() ? "" : ",") + c.substr(0, c.size() - kBadnessSuffix.size());
    }
  }
  return out;
}

base::Status Disagree(const Shard& a, const Shard& b, const std::string& key, const std::string& expected,
                      const std::string& found) {
  return base::InvalidArgumentError(b.path + ": " + key + ": expected " + expected + " (as in " + a.path +
                                    "), found " + found + "; are these shards of one `posewatch score` run?");
}

// The first key where two settings objects differ ("" when equal).
std::string FirstDifference(const nlohmann::json& a, const nlohmann::json& b, std::string* va, std::string* vb) {
  for (const auto& [key, value] : a.items()) {
    auto it = b.find(key);
    if (it == b.end() || *it != value) {
      *va = base::JsonForMessage(value);
      *vb = it == b.end() ? "nothing" : base::JsonForMessage(*it);
      return key;
    }
  }
  for (const auto& [key, value] : b.items()) {
    if (!a.contains(key)) {
      *va = "nothing";
      *vb = base::JsonForMessage(value);
      return key;
    }
  }
  return "";
}

base::Status CheckSameRun(const Shard& a, const Shard& b) {
  const ScoreShardInfo& x = a.info;
  const ScoreShardInfo& y = b.info;
  if (x.shard.count != y.shard.count) {
    return Disagree(a, b, "shard count N", std::to_string(x.shard.count) + " (shard " + x.shard.ToString() + ")",
                    std::to_string(y.shard.count) + " (shard " + y.shard.ToString() + ")");
  }
  if (x.rule != y.rule) {
    return Disagree(a, b, "assignment rule", base::QuoteForMessage(x.rule), base::QuoteForMessage(y.rule));
  }
  if (x.dataset != y.dataset) {
    return Disagree(a, b, "dataset", base::QuoteForMessage(x.dataset), base::QuoteForMessage(y.dataset));
  }
  if (x.samples != y.samples) {
    return Disagree(a, b, "dataset samples", std::to_string(x.samples), std::to_string(y.samples));
  }
  if (x.fingerprint != y.fingerprint) {
    return Disagree(a, b, "dataset fingerprint (image names and sequences)", base::QuoteForMessage(x.fingerprint),
                    base::QuoteForMessage(y.fingerprint));
  }
  const std::string ma = Monitors(a.table.columns()), mb = Monitors(b.table.columns());
  if (ma != mb) return Disagree(a, b, "monitors", base::QuoteForMessage(ma), base::QuoteForMessage(mb));
  const std::vector<std::string>& ca = a.table.columns();
  const std::vector<std::string>& cb = b.table.columns();
  for (size_t c = 0; c < std::max(ca.size(), cb.size()); ++c) {
    if (c < ca.size() && c < cb.size() && ca[c] == cb[c]) continue;
    const std::string ea = c < ca.size() ? base::QuoteForMessage(ca[c]) : "no column";
    const std::string eb = c < cb.size() ? base::QuoteForMessage(cb[c]) : "no column";
    return Disagree(a, b, "header column " + std::to_string(c + 1), ea, eb);
  }
  // FromLine dumped these from a value it parsed with ParseJson's caps: valid, and of bounded depth.
  const nlohmann::json sa = nlohmann::json::parse(x.settings_json), sb = nlohmann::json::parse(y.settings_json);
  std::string va, vb;
  const std::string key = FirstDifference(sa, sb, &va, &vb);
  if (!key.empty()) return Disagree(a, b, "settings." + key, va, vb);
  return base::Status::Ok();
}

// Reads every shard file, each checked against the first: the shards of one `posewatch score` run.
base::StatusOr<std::vector<Shard>> ReadShardsOfOneRun(const std::vector<std::string>& paths) {
  std::vector<Shard> shards;
  shards.reserve(paths.size());
  for (const std::string& path : paths) {
    POSEWATCH_ASSIGN_OR_RETURN(Shard shard, ReadShard(path));
    if (!shards.empty()) POSEWATCH_RETURN_IF_ERROR(CheckSameRun(shards.front(), shard));
    shards.push_back(std::move(shard));
  }
  return shards;
}

// The file of each shard index: 0..N-1, each once.
base::StatusOr<std::vector<int>> FileOfEachShard(const std::vector<Shard>& shards) {
  const int count = shards.front().info.shard.count;
  std::vector<int> file_of_shard(static_cast<size_t>(count), -1);
  for (size_t f = 0; f < shards.size(); ++f) {
    int& slot = file_of_shard[static_cast<size_t>(shards[f].info.shard.index)];
    if (slot >= 0) {
      return base::InvalidArgumentError(shards[f].path + ": shard " + shards[f].info.shard.ToString() +
                                        " is given twice (also " + shards[static_cast<size_t>(slot)].path + ")");
    }
    slot = static_cast<int>(f);
  }
  for (int k = 0; k < count; ++k) {
    if (file_of_shard[static_cast<size_t>(k)] >= 0) continue;
    std::string given;
    for (const Shard& s : shards) given += (given.empty() ? "" : ", ") + s.info.shard.ToString() + " (" + s.path + ")";
    return base::InvalidArgumentError("merge-scores: shard " + std::to_string(k) + "/" + std::to_string(count) +
                                      " is missing; given " + given);
  }
  return file_of_shard;
}

// The sample count sizes a table, so it is checked against the rows the files hold first (a count in a file is a
// claim, the rows are the data): more samples than rows means some sample is in no shard. (Fewer is found later,
// as a sample given twice.)
base::Status CheckRowsCoverSamples(const std::vector<Shard>& shards, int64_t samples) {
  int64_t total_rows = 0;
  for (const Shard& s : shards) total_rows += s.table.num_rows();
  if (samples > total_rows) {
    return base::DataLossError("merge-scores: the metadata lines record a dataset of " + std::to_string(samples) +
                               " samples, the " + std::to_string(shards.size()) + " shard files hold " +
                               std::to_string(total_rows) + " rows in all (first file " + shards.front().path +
                               "; edited or truncated files?)");
  }
  return base::Status::Ok();
}

// Records the sequences of file f, each of which must be in no file before it.
base::Status ClaimSequences(const std::vector<Shard>& shards, size_t f, std::map<int64_t, int>* file_of_sequence) {
  const Shard& s = shards[f];
  for (int64_t seq : s.info.sequences) {
    auto [it, inserted] = file_of_sequence->emplace(seq, static_cast<int>(f));
    if (!inserted) {
      return base::InvalidArgumentError(s.path + ": sequence " + std::to_string(seq) + " is also in " +
                                        shards[static_cast<size_t>(it->second)].path);
    }
  }
  return base::Status::Ok();
}

// Records (file, row) for each sample of file f, each a sample index in [0, samples) in no file before it.
base::Status ClaimSamples(const std::vector<Shard>& shards, size_t f, int64_t samples,
                          std::vector<std::pair<int, int64_t>>* source) {
  const Shard& s = shards[f];
  POSEWATCH_ASSIGN_OR_RETURN(std::vector<double> index, s.table.GetColumnDouble("index"));
  for (size_t r = 0; r < index.size(); ++r) {
    const double i = index[r];
    if (!(i >= 0 && i < static_cast<double>(samples)) || std::floor(i) != i) {
      return base::InvalidArgumentError(s.path + ": row " + std::to_string(r + 1) + ": column 'index': expected "
                                        "a sample index in [0, " + std::to_string(samples) + "), found " +
                                        base::QuoteForMessage(s.table.row(static_cast<int64_t>(r))[0]));
    }
    auto& slot = (*source)[static_cast<size_t>(i)];
    if (slot.first >= 0) {
      return base::InvalidArgumentError(s.path + ": row " + std::to_string(r + 1) + ": sample " +
                                        io::FormatCsvDouble(i) + " is also in " +
                                        shards[static_cast<size_t>(slot.first)].path);
    }
    slot = {static_cast<int>(f), static_cast<int64_t>(r)};
  }
  return base::Status::Ok();
}

// The (file, row) of each sample index ((-1, -1) for a sample in no file): sample indices and sequences each in
// one file.
base::StatusOr<std::vector<std::pair<int, int64_t>>> SourceOfEachSample(const std::vector<Shard>& shards,
                                                                         int64_t samples) {
  std::vector<std::pair<int, int64_t>> source(static_cast<size_t>(samples), {-1, -1});
  std::map<int64_t, int> file_of_sequence;
  for (size_t f = 0; f < shards.size(); ++f) {
    POSEWATCH_RETURN_IF_ERROR(ClaimSequences(shards, f, &file_of_sequence));
    POSEWATCH_RETURN_IF_ERROR(ClaimSamples(shards, f, samples, &source));
  }
  return source;
}

// The merged table: the rows in sample order, each sample present, with shard 0's metadata.
base::StatusOr<MergedScores> JoinRows(const std::vector<Shard>& shards, const std::vector<int>& file_of_shard,
                                      const std::vector<std::pair<int, int64_t>>& source) {
  const int count = static_cast<int>(file_of_shard.size());
  const int64_t samples = static_cast<int64_t>(source.size());
  MergedScores out;
  out.first = shards[static_cast<size_t>(file_of_shard[0])].info;
  out.rows_per_shard.resize(static_cast<size_t>(count));
  for (int k = 0; k < count; ++k) {
    out.rows_per_shard[static_cast<size_t>(k)] = shards[static_cast<size_t>(file_of_shard[static_cast<size_t>(k)])].info.rows;
  }
  out.table = io::CsvTable(shards.front().table.columns());
  for (int64_t i = 0; i < samples; ++i) {
    const auto [f, r] = source[static_cast<size_t>(i)];
    if (f < 0) {
      return base::DataLossError("merge-scores: sample " + std::to_string(i) + " of " + std::to_string(samples) +
                                 " is in none of the " + std::to_string(count) + " shards (edited files?)");
    }
    POSEWATCH_RETURN_IF_ERROR(out.table.AddRow(shards[static_cast<size_t>(f)].table.row(r)));
  }
  return out;
}

}  // namespace

base::StatusOr<MergedScores> MergeScoreShards(const std::vector<std::string>& paths) {
  if (paths.empty()) return base::InvalidArgumentError("merge-scores: no shard files given");
  POSEWATCH_ASSIGN_OR_RETURN(const std::vector<Shard> shards, ReadShardsOfOneRun(paths));
  POSEWATCH_ASSIGN_OR_RETURN(const std::vector<int> file_of_shard, FileOfEachShard(shards));
  const int64_t samples = shards.front().info.samples;
  POSEWATCH_RETURN_IF_ERROR(CheckRowsCoverSamples(shards, samples));
  POSEWATCH_ASSIGN_OR_RETURN(const auto source, SourceOfEachSample(shards, samples));
  return JoinRows(shards, file_of_shard, source);
}

}  // namespace posewatch::pipeline
