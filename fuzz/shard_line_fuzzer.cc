// Fuzzes the metadata line of score shards (pipeline::ScoreShardInfo::FromLine) and `merge-scores` on a shard
// file that starts with it (pipeline::MergeScoreShards: the sample count sizes a table, so it must be checked
// against the rows first).
//
//   input = the metadata line (without its newline: a newline in the input ends it)
//   make fuzz FUZZERS=shard_line            # seeds: fuzz/corpus/shard_line (fuzz/make_seeds.py)
//
// Properties: no crash, no exception, no allocation sized by a count in the line; an error names the file and is
// under 4 KiB; a line that parses formats back (ToLine) to one that parses to the same fields.
#include <cstdint>
#include <string>

#include "fuzz_util.h"
#include "posewatch/pipeline/merge_scores.h"
#include "posewatch/pipeline/score_shard.h"

using namespace posewatch;

namespace {

void CheckError(const base::Status& s, const std::string& source, const char* what) {
  FUZZ_CHECK(s.message().find(source) != std::string::npos,
             std::string(what) + ": error does not name the file: " + s.ToString().substr(0, 300));
  FUZZ_CHECK(s.message().size() < fuzz::kMaxMessageBytes,
             std::string(what) + ": message of " + std::to_string(s.message().size()) + " bytes");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string_view line(reinterpret_cast<const char*>(data), size);
  line = line.substr(0, line.find('\n'));
  const std::string source = fuzz::ScratchDir() + "/shard.csv";
  base::StatusOr<pipeline::ScoreShardInfo> info = pipeline::ScoreShardInfo::FromLine(line, source);
  if (!info.ok()) {
    CheckError(info.status(), source, "FromLine");
  } else {
    base::StatusOr<pipeline::ScoreShardInfo> back = pipeline::ScoreShardInfo::FromLine(info->ToLine(), source);
    FUZZ_CHECK(back.ok(), "a line that parses does not parse back: " + back.status().ToString().substr(0, 300));
    FUZZ_CHECK(back->shard == info->shard && back->rule == info->rule && back->dataset == info->dataset &&
                   back->samples == info->samples && back->rows == info->rows &&
                   back->fingerprint == info->fingerprint && back->sequences == info->sequences &&
                   back->settings_json == info->settings_json,
               "a field changed in ToLine -> FromLine");
  }
  // The whole file: the line, then a two-row table.
  const std::string path =
      fuzz::WriteScratch("shard.csv", std::string(line) + "\nindex,canny_badness,canny_valid\n0,0.5,1\n1,0.25,1\n");
  base::StatusOr<pipeline::MergedScores> merged = pipeline::MergeScoreShards({path});
  if (!merged.ok()) CheckError(merged.status(), path, "MergeScoreShards");
  return 0;
}
