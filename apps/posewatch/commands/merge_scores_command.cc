// `posewatch merge-scores` — join the shard CSVs of `posewatch score --shard K/N` into the table an unsharded
// `posewatch score` writes.
//
//   posewatch score --data D --shard 0/2 --no-times --out s0.csv      # machine A
//   posewatch score --data D --shard 1/2 --no-times --out s1.csv      # machine B
//   posewatch merge-scores --out scores.csv s0.csv s1.csv             # cmp-equal to: score --data D --no-times
//
// The checks (every shard 0..N-1 once, one dataset, one header, one set of settings, no sample or sequence twice)
// and the exactness contract are pipeline::MergeScoreShards's (pipeline/merge_scores.h). The output is written
// atomically; nothing is written when a check fails.
#include <cstdio>

#include "../command.h"
#include "posewatch/io/csv.h"
#include "posewatch/pipeline/merge_scores.h"

namespace posewatch::cli {
namespace {

class MergeScoresCommand : public Command {
 public:
  std::string name() const override { return "merge-scores"; }
  std::string help() const override {
    return "Join the shard CSVs of `score --shard K/N` (all N, any order) into the unsharded score table";
  }
  void Configure(CLI::App& app) override {
    app.add_option("--out", out_, "Output CSV: the table `posewatch score` writes without --shard")->required();
    app.add_option("shards", shards_, "The N shard CSVs, shards 0/N .. N-1/N, each once, in any order")
        ->required();
  }

  base::Status Run(const GlobalFlags&) override {
    POSEWATCH_ASSIGN_OR_RETURN(pipeline::MergedScores merged, pipeline::MergeScoreShards(shards_));
    POSEWATCH_RETURN_IF_ERROR(io::WriteCsv(out_, merged.table));
    std::printf("dataset %s: %lld samples from %zu shards -> %s\n", merged.first.dataset.c_str(),
                static_cast<long long>(merged.table.num_rows()), merged.rows_per_shard.size(), out_.c_str());
    for (size_t k = 0; k < merged.rows_per_shard.size() && merged.rows_per_shard.size() <= 16; ++k) {
      std::printf("  shard %zu/%zu: %lld rows\n", k, merged.rows_per_shard.size(),
                  static_cast<long long>(merged.rows_per_shard[k]));
    }
    return base::Status::Ok();
  }

 private:
  std::string out_;
  std::vector<std::string> shards_;
};

}  // namespace
POSEWATCH_REGISTER_COMMAND(MergeScoresCommand)
}  // namespace posewatch::cli
