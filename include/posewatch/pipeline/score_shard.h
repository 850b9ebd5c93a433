// posewatch/pipeline/score_shard.h — one shard of a score run (`posewatch score --shard K/N`): which sequences
// shard K of N scores, and the metadata line its CSV starts with so that `posewatch merge-scores` can join the
// shards into exactly the table an unsharded run writes (pipeline/merge_scores.h).
//
//   POSEWATCH_ASSIGN_OR_RETURN(pipeline::ScoreShard shard, pipeline::ParseScoreShard("1/4"));   // K = 1 of 0..3
//   pipeline::ScoreOptions options;  options.shard = shard;
//   POSEWATCH_ASSIGN_OR_RETURN(pipeline::ScoreTable table, pipeline::ScoreDataset(dataset, suite, options));
//   POSEWATCH_RETURN_IF_ERROR(table.WriteCsv("scores.shard1.csv"));   // the metadata line, then the table
//
// The assignment rule (AssignSequencesToShards, rule name kScoreShardRule): the dataset's sequences in their
// canonical order (Dataset::SequenceOrder: by seq_id, then frame, then index; a sample without a sequence is a
// sequence of its own, and those come first) are cut into N contiguous runs balanced by frame count: a
// sequence of s frames that starts after c frames of the n goes to shard floor(N * (c + s/2) / n), the shard
// that holds its middle frame. Every frame of a sequence therefore goes to the same shard (TimeM needs the whole
// sequence), each shard gets n/N frames give or take half of its largest sequence, and the rule depends only on
// the dataset's seq_id / frame arrays — not on thread count, file order of the shards or the machine. Contiguous
// rather than round-robin: a sequence's neighbours in that order are usually stored together (one prediction
// batch, one image folder), which a shard then reads alone. A shard may get no sequence (N above the number of
// sequences, or one sequence longer than n/N); it writes a header-only table, which merges like any other.
//
// Shard file layout: line 1 is '#' followed by one line of JSON (ScoreShardInfo::ToLine), then the CSV exactly as
// the unsharded run writes it (pipeline/score_table.h) restricted to the shard's rows, in index order:
//   #{"count":2,"dataset":"studio","fingerprint":"fnv1a64:…","rows":3,"rule":"contiguous_by_frames/1",
//     "samples":7,"schema":"posewatch.score_shard/1","sequences":[0],"settings":{…},"shard":0}
// ReadScoreCsv refuses such a file with a message that points to merge-scores.
//
// Thread-safety: plain values and pure functions.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/data/dataset.h"

namespace posewatch::pipeline {

/// The "schema" of a shard file's metadata line.
inline constexpr const char* kScoreShardSchema = "posewatch.score_shard/1";
/// The name (and version) of the assignment rule above; merge-scores refuses shards cut by different rules.
inline constexpr const char* kScoreShardRule = "contiguous_by_frames/1";
/// The most shards a run may be cut into (a sanity bound: far above any cluster this is meant for).
inline constexpr int kMaxScoreShards = 100000;
/// The longest metadata line FromLine parses: 64 MiB, room for the sequence ids of a dataset of millions of
/// sequences; the line is otherwise a few hundred bytes.
inline constexpr size_t kMaxScoreShardLineBytes = size_t{64} << 20;

/// Shard `index` of `count`. K is 0-based like a torch.distributed rank: the shards of N = 3 are 0/3, 1/3, 2/3.
struct ScoreShard {
  /// K, 0-based. Default 0. Range [0, count).
  int index = 0;
  /// N, the number of shards. Default 1 (the whole dataset, still written as a shard file). Range
  /// [1, kMaxScoreShards].
  int count = 1;
  /// Errors: kInvalidArgument "shard 2/2: expected 0 <= K < N (K is 0-based), found K = 2, N = 2".
  base::Status Validate() const;
  /// "K/N".
  std::string ToString() const;
  bool operator==(const ScoreShard& o) const { return index == o.index && count == o.count; }
};

/// Parses "K/N" (decimal digits only, no sign or spaces) and validates it. Errors: kInvalidArgument naming the
/// text, what was expected and what was found ("'a/b': expected K/N with decimal integers 0 <= K < N").
base::StatusOr<ScoreShard> ParseScoreShard(std::string_view text);

/// The rule above: for sequences of `frames[g]` frames (g in canonical order, every entry >= 1), the shard of
/// each, in [0, count). Deterministic; O(G). Throws std::invalid_argument for count < 1 or a size < 1 (callers
/// pass validated values).
std::vector<int> AssignSequencesToShards(const std::vector<int64_t>& frames, int count);

/// A dataset's sequences in canonical order: each a run of Dataset::SequenceOrder() with one seq_id >= 0, or a
/// single sample without a sequence. Pairs [begin, end) index into `order`.
std::vector<std::pair<size_t, size_t>> SequenceGroups(const data::Dataset& dataset, const std::vector<int64_t>& order);

/// "fnv1a64:<16 hex digits>", the FNV-1a hash of every sample's imgname, seq_id and frame in index order: which
/// dataset (and which sequence layout) a shard was cut from, whatever its name or folder on each machine. It does
/// not cover the predictions or the images' pixels.
std::string DatasetFingerprint(const data::Dataset& dataset);

/// The metadata line of a shard file.
struct ScoreShardInfo {
  ScoreShard shard;
  std::string rule = kScoreShardRule;
  std::string dataset;      ///< DatasetSpec::name
  int64_t samples = 0;      ///< the dataset's size: the merged table has this many rows
  std::string fingerprint;  ///< DatasetFingerprint
  int64_t rows = 0;         ///< rows in this shard's table (a truncated file is caught by merge)
  std::vector<int64_t> sequences;  ///< the seq_ids (>= 0) this shard scored, ascending
  /// The scoring settings as a JSON object's text ("{}" when none): what the caller (the CLI: monitors, TimeM
  /// options, the segmentation source, reject rules) wants merge-scores to find equal in every shard.
  std::string settings_json = "{}";

  /// '#' and the JSON object described in the file comment, on one line, without the line end.
  /// Throws std::invalid_argument when settings_json is not a JSON object (a caller's bug).
  std::string ToLine() const;
  /// Inverse of ToLine. Errors: kInvalidArgument naming `source` and the key for a line that is not one (no '#',
  /// invalid JSON, JSON nested deeper or longer than base::ParseJson's caps, another schema, a missing or
  /// mistyped key, an invalid shard); values are quoted in bounded size.
  static base::StatusOr<ScoreShardInfo> FromLine(std::string_view line, const std::string& source);
};

/// Whether `text` (a file's contents) starts like a shard file: '#' then '{'.
bool LooksLikeScoreShard(std::string_view text);

}  // namespace posewatch::pipeline
