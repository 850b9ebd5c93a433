// posewatch/pipeline/merge_scores.h — join the shard files of `posewatch score --shard K/N` into the table an
// unsharded `posewatch score` writes (`posewatch merge-scores`).
//
//   POSEWATCH_ASSIGN_OR_RETURN(pipeline::MergedScores merged,
//                              pipeline::MergeScoreShards({"s0.csv", "s1.csv", "s2.csv"}));   // any order
//   POSEWATCH_RETURN_IF_ERROR(io::WriteCsv("scores.csv", merged.table));                     // atomic
//
// Contract: the result has the shards' header and one row per dataset sample in index order, every cell copied
// as text from the shard that scored it, and io::WriteCsv writes it exactly as ScoreTable::WriteCsv writes an
// unsharded table — so with `score --no-times` it is the same bytes as the unsharded run; with times, each
// row's `_ms` cells are those measured on its shard's machine. The shard metadata line is not written (the
// result is a plain score CSV that evaluate / calibrate read). There is no sidecar: `score` writes none.
//
// Checks, each an error naming the file and, for a disagreement, the other file, the key, the expected and the
// found value:
//   kInvalidArgument  no files; a file that is not a shard file (a plain score CSV, or a first line that is not
//                     the shard metadata); shards that disagree on the shard count, the assignment rule, the
//                     dataset (name, size, fingerprint), the settings (monitors' options, reject rules, ...) or
//                     the header (the monitors and their columns); a shard index given twice or missing (the
//                     indices must be 0..N-1, each once); a sample index or a sequence id in two files; a sample
//                     index that is not an integer in [0, samples)
//   kDataLoss         a shard whose row count is not the one its metadata line records (a truncated file), or
//                     shards that together miss a sample (edited files)
//   and those of base::ReadFileToString / io::ParseCsv (whose line numbers then count from the line after the
//   metadata line, which the message says).
//
// Thread-safety: reentrant.
#pragma once

#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/io/csv.h"
#include "posewatch/pipeline/score_shard.h"

namespace posewatch::pipeline {

/// The merged table and what it came from.
struct MergedScores {
  io::CsvTable table;           ///< the unsharded table: header, then samples 0..n-1
  ScoreShardInfo first;         ///< shard 0's metadata (dataset, samples, count, settings)
  std::vector<int64_t> rows_per_shard;  ///< by shard index
};

/// Reads and checks the shard files (in any order) and joins them. Errors: above.
base::StatusOr<MergedScores> MergeScoreShards(const std::vector<std::string>& paths);

}  // namespace posewatch::pipeline
