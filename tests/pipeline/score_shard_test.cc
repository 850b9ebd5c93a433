// Sharded scoring: `score --shard K/N` scores whole sequences of shard K, `merge-scores` joins the
// shard files into the very bytes of the unsharded table. The shard rule, the shard spec and its parser, the
// library's ScoreDataset + MergeScoreShards for N = 1, 2, 3 (and more shards than sequences), the CLI in both
// executables, and every way a merge must refuse its input.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "monitors/monitors_test_util.h"
#include "posewatch/base/file.h"
#include "posewatch/data/dataset.h"
#include "posewatch/io/csv.h"
#include "posewatch/io/npy.h"
#include "posewatch/pipeline/merge_scores.h"
#include "posewatch/pipeline/score_dataset.h"
#include "posewatch/pipeline/score_shard.h"
#include "testing/cli_runner.h"
#include "testing/temp_dir.h"

namespace posewatch::pipeline {
namespace {

namespace fs = std::filesystem;

// 16 samples in 7 sequences, stored out of sequence order. Canonical order (SequenceOrder): the two samples
// without a sequence (indices 3, 12), then seq 0 (4 frames), 1 (2), 2 (5), 3 (1), 4 (2).
constexpr int kN = 16;
constexpr int64_t kSeq[kN] = {2, 0, 1, -1, 2, 0, 4, 2, 0, 3, 1, 2, -1, 4, 0, 2};
constexpr int64_t kFrame[kN] = {3, 2, 1, -1, 0, 0, 1, 4, 1, 0, 0, 2, -1, 0, 3, 1};

std::string ReadAll(const std::string& path) {
  base::StatusOr<std::string> text = base::ReadFileToString(path);
  if (!text.ok()) throw std::runtime_error(text.status().ToString());
  return std::move(text).value();
}

/// Writes the dataset once per test program (DIR/{dataset.npz, predictions.npz, meta.json, body.npz, images/}).
/// Betas change from frame to frame, so TimeM's scores depend on every earlier frame of the sequence.
const std::string& DatasetDir() {
  static const std::string dir = [] {
    const fs::path d = posewatch::testing::FreshTempDir("score_shard_data");
    fs::create_directories(d / "images");
    const std::string body = (d / "body.npz").string();
    if (!monitors::testing::SquareModel()->SaveNpz(body).ok()) throw std::runtime_error("cannot save the body model");
    std::ofstream(d / "meta.json") << "{\"body_model\": \"" << body << "\"}";
    std::vector<std::string> names;
    std::vector<double> center, scale;
    std::vector<float> verts, cams, betas;
    const monitors::Frame proto = monitors::testing::SquareFrame();
    for (int i = 0; i < kN; ++i) {
      char name[32];
      std::snprintf(name, sizeof(name), "images/%06d.png", i);
      names.push_back(name);
      cv::imwrite((d / name).string(), proto.image);
      center.insert(center.end(), {112.0, 112.0});
      scale.push_back(224.0 / 200.0);
      for (int r = 0; r < proto.pred_vertices.rows(); ++r) {
        for (int c = 0; c < 3; ++c) verts.push_back(proto.pred_vertices(r, c));
      }
      cams.insert(cams.end(), {1.0f, 0.0f, 0.0f});
      betas.insert(betas.end(), {0.1f * static_cast<float>((i * 7) % 5) + 0.05f * static_cast<float>(kFrame[i]),
                                 0.0f});
    }
    io::NpzWriter ds;
    ds.Add("imgname", io::NpyArray::FromStrings(names));
    ds.Add("center", io::NpyArray::FromFloat64({kN, 2}, center.data()));
    ds.Add("scale", io::NpyArray::FromFloat64({kN}, scale.data()));
    ds.Add("seq_id", io::NpyArray::FromInt64({kN}, kSeq));
    ds.Add("frame", io::NpyArray::FromInt64({kN}, kFrame));
    io::NpzWriter pred;
    pred.Add("pred_vertices",
             io::NpyArray::FromFloat32({kN, monitors::testing::kSquareModelVertices, 3}, verts.data()));
    pred.Add("pred_camera", io::NpyArray::FromFloat32({kN, 3}, cams.data()));
    pred.Add("pred_betas", io::NpyArray::FromFloat32({kN, 2}, betas.data()));
    if (!ds.Write((d / "dataset.npz").string()).ok() || !pred.Write((d / "predictions.npz").string()).ok()) {
      throw std::runtime_error("cannot write the test dataset");
    }
    return d.string();
  }();
  return dir;
}

data::Dataset OpenDataset() {
  auto ds = data::Dataset::Open(DatasetDir());
  if (!ds.ok()) throw std::runtime_error(ds.status().ToString());
  return std::move(ds).value();
}

monitors::MonitorSuite Suite(const data::Dataset& ds, std::vector<std::string> names) {
  monitors::MonitorSuite::Options o;
  o.body_model = ds.body_model_ptr();
  o.monitors = std::move(names);
  auto s = monitors::MonitorSuite::Create(o);
  if (!s.ok()) throw std::runtime_error(s.status().ToString());
  return std::move(s).value();
}

/// Scores shard `shard` (or the whole dataset) without times and writes it to `path`.
ScoreTable ScoreTo(const data::Dataset& ds, const monitors::MonitorSuite& suite, std::optional<ScoreShard> shard,
                   const std::string& path, int threads = 2) {
  ScoreOptions o;
  o.threads = threads;
  o.record_times = false;
  o.shard = shard;
  auto table = ScoreDataset(ds, suite, o);
  if (!table.ok()) throw std::runtime_error(table.status().ToString());
  if (!table->WriteCsv(path).ok()) throw std::runtime_error("cannot write " + path);
  return std::move(table).value();
}

std::string Dir(const std::string& tag) { return posewatch::testing::FreshTempDir("score_shard_" + tag); }

// ---------------------------------------------------------------------------------------------------------
// The rule and the spec.

TEST(AssignSequencesToShards, CutsContiguousRunsAtTheFrameMidpoints) {
  // Sizes 1, 1, 4, 2, 5, 1, 2 (this file's dataset): midpoints 0.5, 1.5, 4, 7, 10.5, 13.5, 15 of 16 frames.
  const std::vector<int64_t> frames = {1, 1, 4, 2, 5, 1, 2};
  EXPECT_EQ(AssignSequencesToShards(frames, 1), (std::vector<int>{0, 0, 0, 0, 0, 0, 0}));
  EXPECT_EQ(AssignSequencesToShards(frames, 2), (std::vector<int>{0, 0, 0, 0, 1, 1, 1}));
  EXPECT_EQ(AssignSequencesToShards(frames, 3), (std::vector<int>{0, 0, 0, 1, 1, 2, 2}));
  EXPECT_EQ(AssignSequencesToShards({100}, 4), (std::vector<int>{2}));  // one long sequence: the others are empty
}

TEST(AssignSequencesToShards, IsMonotoneAndBalancedWithinHalfTheLargestSequence) {
  std::vector<int64_t> frames;
  for (int g = 0; g < 200; ++g) frames.push_back(1 + (g * 37) % 23);
  int64_t total = 0, largest = 0;
  for (int64_t s : frames) total += s, largest = std::max(largest, s);
  for (int count : {2, 3, 7, 16}) {
    const std::vector<int> shard = AssignSequencesToShards(frames, count);
    std::vector<int64_t> load(static_cast<size_t>(count), 0);
    for (size_t g = 0; g < frames.size(); ++g) {
      if (g > 0) EXPECT_GE(shard[g], shard[g - 1]) << "contiguous runs";
      load[static_cast<size_t>(shard[g])] += frames[g];
    }
    for (int64_t l : load) EXPECT_LE(std::abs(l - total / count), largest) << "N = " << count;
  }
}

TEST(ScoreShard, DefaultIsValidAndEachConstraintIsChecked) {
  EXPECT_TRUE(ScoreShard{}.Validate().ok());
  EXPECT_EQ((ScoreShard{2, 2}).Validate().code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ((ScoreShard{-1, 2}).Validate().code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ((ScoreShard{0, 0}).Validate().code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ((ScoreShard{0, kMaxScoreShards + 1}).Validate().code(), base::StatusCode::kInvalidArgument);
  ScoreOptions o;
  o.shard = ScoreShard{3, 3};
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(o.Validate().message().find("ScoreOptions.shard"), std::string::npos) << o.Validate().message();
}

TEST(ParseScoreShard, AcceptsZeroBasedKOfNAndRefusesAnythingElse) {
  auto s = ParseScoreShard("1/3");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(*s, (ScoreShard{1, 3}));
  EXPECT_EQ(s->ToString(), "1/3");
  EXPECT_TRUE(ParseScoreShard("0/1").ok());
  for (const char* bad : {"2/2", "-1/2", "a/b", "1/0", "1", "1/", "/2", " 1/2", "1/2/3", "+1/2", "1.0/2",
                          "99999999999/2"}) {
    auto r = ParseScoreShard(bad);
    EXPECT_EQ(r.status().code(), base::StatusCode::kInvalidArgument) << bad;
  }
  EXPECT_NE(ParseScoreShard("2/2").status().message().find("0-based"), std::string::npos);
}

TEST(ScoreShardInfo, LineRoundTripsAndRefusesOtherLines) {
  ScoreShardInfo info;
  info.shard = {1, 2};
  info.dataset = "studio, \"quoted\"\nname";
  info.samples = 7;
  info.fingerprint = "fnv1a64:0123456789abcdef";
  info.rows = 3;
  info.sequences = {4, 9};
  info.settings_json = R"({"time_history":5})";
  const std::string line = info.ToLine();
  EXPECT_EQ(line.find('\n'), std::string::npos) << "one line";
  auto back = ScoreShardInfo::FromLine(line, "s.csv");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->shard, info.shard);
  EXPECT_EQ(back->dataset, info.dataset);
  EXPECT_EQ(back->sequences, info.sequences);
  EXPECT_EQ(back->settings_json, info.settings_json);
  EXPECT_EQ(ScoreShardInfo::FromLine("index,a_badness", "s.csv").status().code(),
            base::StatusCode::kInvalidArgument);
  auto other = ScoreShardInfo::FromLine(R"(#{"schema":"x"})", "s.csv");
  EXPECT_NE(other.status().message().find("schema"), std::string::npos) << other.status().message();
  auto bad_shard = ScoreShardInfo::FromLine(
      R"(#{"schema":"posewatch.score_shard/1","shard":2,"count":2,"rule":"r","dataset":"d","samples":1,)"
      R"("fingerprint":"f","rows":0,"sequences":[],"settings":{}})",
      "s.csv");
  EXPECT_NE(bad_shard.status().message().find("2/2"), std::string::npos) << bad_shard.status().message();
}

// ---------------------------------------------------------------------------------------------------------
// The library: shards merged == the unsharded table, byte for byte.

TEST(ScoreShards, MergeIsByteEqualToTheUnshardedTableForOneTwoAndThreeShards) {
  const data::Dataset ds = OpenDataset();
  const monitors::MonitorSuite suite = Suite(ds, {"feature", "canny", "time"});
  const std::string dir = Dir("lib");
  const ScoreTable whole = ScoreTo(ds, suite, std::nullopt, dir + "/whole.csv", /*threads=*/3);
  const std::string expected = ReadAll(dir + "/whole.csv");
  // TimeM judged the later frames of every sequence with a nonzero score: a shard that cut a sequence (or lost
  // its state) would change them.
  int judged_nonzero = 0;
  for (const ScoreRow& row : whole.rows) judged_nonzero += row.outputs[2].valid && row.outputs[2].badness > 1e-6;
  ASSERT_GE(judged_nonzero, 5);

  for (int count : {1, 2, 3}) {
    std::vector<std::string> paths;
    int64_t rows = 0;
    for (int k = count - 1; k >= 0; --k) {  // any order
      const std::string path = dir + "/s" + std::to_string(k) + "of" + std::to_string(count) + ".csv";
      const ScoreTable part = ScoreTo(ds, suite, ScoreShard{k, count}, path, /*threads=*/1 + k % 2);
      ASSERT_TRUE(part.shard.has_value());
      EXPECT_EQ(part.shard->rows, static_cast<int64_t>(part.rows.size()));
      for (size_t r = 1; r < part.rows.size(); ++r) EXPECT_LT(part.rows[r - 1].index, part.rows[r].index);
      rows += static_cast<int64_t>(part.rows.size());
      paths.push_back(path);
    }
    EXPECT_EQ(rows, kN) << "N = " << count;
    auto merged = MergeScoreShards(paths);
    ASSERT_TRUE(merged.ok()) << merged.status().ToString();
    EXPECT_EQ(merged->rows_per_shard.size(), static_cast<size_t>(count));
    const std::string out = dir + "/merged" + std::to_string(count) + ".csv";
    ASSERT_TRUE(io::WriteCsv(out, merged->table).ok());
    EXPECT_EQ(ReadAll(out), expected) << "N = " << count;
    EXPECT_TRUE(ReadScoreCsv(out, kN).ok()) << "a plain score CSV again";
  }
}

TEST(ScoreShards, EveryFrameOfASequenceIsInOneShard) {
  const data::Dataset ds = OpenDataset();
  const monitors::MonitorSuite suite = Suite(ds, {"canny"});
  const std::string dir = Dir("whole_sequences");
  std::map<int64_t, int> shard_of_sequence;
  for (int k = 0; k < 3; ++k) {
    const ScoreTable part = ScoreTo(ds, suite, ScoreShard{k, 3}, dir + "/s.csv");
    for (const ScoreRow& row : part.rows) {
      const int64_t seq = kSeq[row.index];
      if (seq < 0) continue;
      auto [it, inserted] = shard_of_sequence.emplace(seq, k);
      EXPECT_EQ(it->second, k) << "sequence " << seq << " split";
    }
    std::vector<int64_t> listed;
    for (const auto& [seq, shard] : shard_of_sequence) {
      if (shard == k) listed.push_back(seq);
    }
    EXPECT_EQ(part.shard->sequences, listed);
  }
  EXPECT_EQ(shard_of_sequence.size(), 5u);
}

TEST(ScoreShards, AShardWithoutSequencesWritesAHeaderOnlyTableThatMerges) {
  const data::Dataset ds = OpenDataset();
  const monitors::MonitorSuite suite = Suite(ds, {"canny", "time"});
  const std::string dir = Dir("empty");
  const std::string expected = [&] {
    ScoreTo(ds, suite, std::nullopt, dir + "/whole.csv");
    return ReadAll(dir + "/whole.csv");
  }();
  constexpr int kCount = 10;  // 7 sequences: at least 3 shards are empty
  std::vector<std::string> paths;
  int empty = 0;
  for (int k = 0; k < kCount; ++k) {
    paths.push_back(dir + "/s" + std::to_string(k) + ".csv");
    const ScoreTable part = ScoreTo(ds, suite, ScoreShard{k, kCount}, paths.back());
    if (!part.rows.empty()) continue;
    ++empty;
    std::istringstream text(ReadAll(paths.back()));
    std::string line1, header, rest;
    std::getline(text, line1);
    std::getline(text, header);
    EXPECT_EQ(line1.substr(0, 2), "#{");
    EXPECT_EQ(header.substr(0, 20), "index,canny_badness,");
    EXPECT_FALSE(std::getline(text, rest)) << "no rows";
  }
  EXPECT_GE(empty, 3);
  auto merged = MergeScoreShards(paths);
  ASSERT_TRUE(merged.ok()) << merged.status().ToString();
  ASSERT_TRUE(io::WriteCsv(dir + "/merged.csv", merged->table).ok());
  EXPECT_EQ(ReadAll(dir + "/merged.csv"), expected);
}

TEST(ScoreShards, ProgressCountsTheShardsFrames) {
  const data::Dataset ds = OpenDataset();
  ScoreOptions o;
  o.shard = ScoreShard{1, 2};
  int64_t total = -1, done = 0;
  o.progress = [&](const base::ProgressUpdate& u) {
    total = u.total;
    done = u.done;
    return true;
  };
  auto table = ScoreDataset(ds, Suite(ds, {"canny"}), o);
  ASSERT_TRUE(table.ok()) << table.status().ToString();
  EXPECT_EQ(total, 8);  // seq 2, 3, 4
  EXPECT_EQ(done, 8);
}

TEST(ReadScoreCsv, RefusesAShardAndNamesMergeScores) {
  const data::Dataset ds = OpenDataset();
  const std::string path = Dir("read_shard") + "/s0.csv";
  ScoreTo(ds, Suite(ds, {"canny"}), ScoreShard{0, 2}, path);
  auto csv = ReadScoreCsv(path);
  EXPECT_EQ(csv.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(csv.status().message().find("merge-scores"), std::string::npos) << csv.status().message();
  EXPECT_NE(csv.status().message().find(path), std::string::npos) << csv.status().message();
}

// ---------------------------------------------------------------------------------------------------------
// What a merge refuses.

class MergeRefuses : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const data::Dataset ds = OpenDataset();
    dir_ = new std::string(Dir("refuse"));
    const monitors::MonitorSuite suite = Suite(ds, {"canny", "time"});
    ScoreTo(ds, suite, std::nullopt, Path("whole"));
    ScoreTo(ds, suite, ScoreShard{0, 2}, Path("s0"));
    ScoreTo(ds, suite, ScoreShard{1, 2}, Path("s1"));
    ScoreTo(ds, suite, ScoreShard{1, 3}, Path("s1of3"));
    ScoreTo(ds, Suite(ds, {"canny", "feature"}), ScoreShard{1, 2}, Path("s1_feature"));
    ScoreOptions o;
    o.record_times = false;
    o.shard = ScoreShard{1, 2};
    o.shard_settings_json = R"({"time_history":7})";
    ASSERT_TRUE(ScoreDataset(ds, suite, o)->WriteCsv(Path("s1_h7")).ok());
    o.shard_settings_json = R"({"time_history":5})";
    ASSERT_TRUE(ScoreDataset(ds, suite, o)->WriteCsv(Path("s1_h5")).ok());
    o.shard = ScoreShard{0, 2};
    ASSERT_TRUE(ScoreDataset(ds, suite, o)->WriteCsv(Path("s0_h5")).ok());
    // Truncated: the last row is gone.
    std::string text = ReadAll(Path("s1"));
    text.erase(text.rfind('\n', text.size() - 2) + 1);
    ASSERT_TRUE(base::WriteFileAtomically(Path("s1_truncated"), text).ok());
  }
  static std::string Path(const std::string& name) { return *dir_ + "/" + name + ".csv"; }
  static ::testing::AssertionResult Refuses(const std::vector<std::string>& names, base::StatusCode code,
                                            const std::string& needle) {
    std::vector<std::string> paths;
    for (const std::string& n : names) paths.push_back(Path(n));
    auto merged = MergeScoreShards(paths);
    if (merged.ok()) return ::testing::AssertionFailure() << "merged";
    if (merged.status().code() != code || merged.status().message().find(needle) == std::string::npos) {
      return ::testing::AssertionFailure() << merged.status().ToString() << " (expected code "
                                           << static_cast<int>(code) << " naming '" << needle << "')";
    }
    return ::testing::AssertionSuccess();
  }
  static std::string* dir_;
};
std::string* MergeRefuses::dir_ = nullptr;

TEST_F(MergeRefuses, NoFiles) { EXPECT_EQ(MergeScoreShards({}).status().code(), base::StatusCode::kInvalidArgument); }
TEST_F(MergeRefuses, AMissingShard) {
  EXPECT_TRUE(Refuses({"s0"}, base::StatusCode::kInvalidArgument, "shard 1/2 is missing"));
}
TEST_F(MergeRefuses, ADuplicatedShard) {
  EXPECT_TRUE(Refuses({"s0", "s1", "s1"}, base::StatusCode::kInvalidArgument, "given twice"));
  EXPECT_TRUE(Refuses({"s0", "s0"}, base::StatusCode::kInvalidArgument, Path("s0")));
}
TEST_F(MergeRefuses, MismatchedMonitors) {
  EXPECT_TRUE(Refuses({"s0", "s1_feature"}, base::StatusCode::kInvalidArgument, "monitors"));
  EXPECT_TRUE(Refuses({"s0", "s1_feature"}, base::StatusCode::kInvalidArgument, Path("s1_feature")));
}
TEST_F(MergeRefuses, MismatchedShardCounts) {
  EXPECT_TRUE(Refuses({"s0", "s1of3"}, base::StatusCode::kInvalidArgument, "shard count"));
}
TEST_F(MergeRefuses, MismatchedSettings) {
  EXPECT_TRUE(Refuses({"s0_h5", "s1_h7"}, base::StatusCode::kInvalidArgument, "settings.time_history"));
  EXPECT_TRUE(Refuses({"s0", "s1_h5"}, base::StatusCode::kInvalidArgument, "settings.time_history"));
  EXPECT_TRUE(MergeScoreShards({Path("s0_h5"), Path("s1_h5")}).ok());
}
TEST_F(MergeRefuses, APlainScoreCsv) {
  EXPECT_TRUE(Refuses({"s0", "whole"}, base::StatusCode::kInvalidArgument, "not a shard"));
  EXPECT_TRUE(Refuses({"whole"}, base::StatusCode::kInvalidArgument, Path("whole")));
}
TEST_F(MergeRefuses, ATruncatedShard) {
  EXPECT_TRUE(Refuses({"s0", "s1_truncated"}, base::StatusCode::kDataLoss, Path("s1_truncated")));
}
TEST_F(MergeRefuses, ASampleCountBeyondTheRowsBeforeAllocatingForIt) {
  // 10^15 samples claimed: a table of that size would be a bad_alloc; the rows the files hold refuse it first.
  for (const std::string& name : {std::string("s0"), std::string("s1")}) {
    std::string forged = ReadAll(Path(name));
    const size_t at = forged.find("\"samples\":");
    ASSERT_LT(at, forged.find('\n'));
    const size_t end = forged.find_first_of(",}", at);
    forged.replace(at, end - at, "\"samples\":1000000000000000");
    ASSERT_TRUE(base::WriteFileAtomically(Path(name + "_huge"), forged).ok());
  }
  EXPECT_TRUE(Refuses({"s0_huge", "s1_huge"}, base::StatusCode::kDataLoss, "1000000000000000 samples"));
}
TEST_F(MergeRefuses, DeeplyNestedOrHugeMetadataWithBoundedMessages) {
  const std::string rest = ReadAll(Path("s0")).substr(ReadAll(Path("s0")).find('\n'));
  ASSERT_TRUE(base::WriteFileAtomically(Path("deep"), "#{\"settings\":" + std::string(500000, '[') +
                                                          std::string(500000, ']') + "}" + rest).ok());
  EXPECT_TRUE(Refuses({"deep"}, base::StatusCode::kInvalidArgument, "nested deeper than 64 levels"));
  ASSERT_TRUE(base::WriteFileAtomically(Path("long_schema"), "#{\"schema\":\"" + std::string(1 << 20, 's') +
                                                                 std::string("\\u0000") + "\"}" + rest).ok());
  auto merged = MergeScoreShards({Path("long_schema")});
  ASSERT_FALSE(merged.ok());
  EXPECT_NE(merged.status().message().find("key 'schema'"), std::string::npos) << merged.status().message().substr(0, 300);
  EXPECT_LT(merged.status().message().size(), 4096u);
}
TEST_F(MergeRefuses, ASampleInTwoShards) {
  // Shard 0's rows under a metadata line that says 1/2: the shard indices are covered, the samples are not.
  std::string forged = ReadAll(Path("s0"));
  const size_t at = forged.find("\"shard\":0");
  ASSERT_LT(at, forged.find('\n'));
  forged.replace(at, 9, "\"shard\":1");
  ASSERT_TRUE(base::WriteFileAtomically(Path("s1_forged"), forged).ok());
  EXPECT_TRUE(Refuses({"s0", "s1_forged"}, base::StatusCode::kInvalidArgument, "is also in " + Path("s0")));
}

// ---------------------------------------------------------------------------------------------------------
// The commands.

using posewatch::testing::CliFails;
using posewatch::testing::CliResult;
using posewatch::testing::RunCli;

/// posewatch-full, beside the core posewatch: `score --atom/--seg-model` and learned monitors run there.
std::string FullCli() { return (fs::path(POSEWATCH_CLI_PATH).parent_path() / "posewatch-full").string(); }

CliResult RunFull(const std::string& args) {
  const std::string cmd = FullCli() + " --quiet " + args + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  std::string out;
  char buf[4096];
  while (size_t n = fread(buf, 1, sizeof(buf), pipe)) out.append(buf, n);
  const int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

TEST(ScoreShardCommand, ShardsMergedAreCmpEqualToAPlainScoreInBothExecutables) {
  const std::string dir = Dir("cli");
  const std::string score = "score --data " + DatasetDir() + " --monitors canny,time --no-times";
  CliResult whole = RunCli(score + " --out " + dir + "/whole.csv");
  ASSERT_EQ(whole.code, 0) << whole.out;
  CliResult s0 = RunCli(score + " --shard 0/2 --out " + dir + "/s0.csv");
  ASSERT_EQ(s0.code, 0) << s0.out;
  EXPECT_NE(s0.out.find("shard 0/2: 8 of 16 samples"), std::string::npos) << s0.out;
  CliResult s1 = RunCli("--threads 1 " + score + " --shard 1/2 --out " + dir + "/s1.csv");
  ASSERT_EQ(s1.code, 0) << s1.out;
  CliResult merge = RunCli("merge-scores --out " + dir + "/merged.csv " + dir + "/s1.csv " + dir + "/s0.csv");
  ASSERT_EQ(merge.code, 0) << merge.out;
  EXPECT_NE(merge.out.find("16 samples from 2 shards"), std::string::npos) << merge.out;
  EXPECT_EQ(std::system(("cmp " + dir + "/whole.csv " + dir + "/merged.csv").c_str()), 0);

  // posewatch-full (where `score --atom` runs) has the same --shard and merge-scores.
  CliResult f1 = RunFull(score + " --shard 1/2 --out " + dir + "/f1.csv");
  ASSERT_EQ(f1.code, 0) << f1.out;
  EXPECT_EQ(ReadAll(dir + "/f1.csv"), ReadAll(dir + "/s1.csv"));
  CliResult fmerge = RunFull("merge-scores --out " + dir + "/fmerged.csv " + dir + "/s0.csv " + dir + "/f1.csv");
  ASSERT_EQ(fmerge.code, 0) << fmerge.out;
  EXPECT_EQ(std::system(("cmp " + dir + "/whole.csv " + dir + "/fmerged.csv").c_str()), 0);

  // With times (the default) the merge keeps each shard's measured times; only the _ms cells differ.
  ASSERT_EQ(RunCli("score --data " + DatasetDir() + " --monitors canny --shard 0/1 --out " + dir + "/t.csv").code, 0);
  ASSERT_EQ(RunCli("merge-scores --out " + dir + "/tm.csv " + dir + "/t.csv").code, 0);
  auto timed = io::ReadCsv(dir + "/tm.csv");
  ASSERT_TRUE(timed.ok());
  auto ms = timed->GetColumnDouble("canny_ms");
  ASSERT_TRUE(ms.ok());
  EXPECT_TRUE(std::isfinite((*ms)[0]));
}

TEST(ScoreShardCommand, BadShardValuesAreUsageErrorsNamingTheFlag) {
  const std::string base = "score --data " + DatasetDir() + " --monitors canny --out " + Dir("bad") + "/x.csv";
  for (const char* bad : {"2/2", "-1/2", "a/b", "1/0"}) {
    EXPECT_TRUE(CliFails(base + " --shard " + bad, 2, "--shard")) << bad;
    EXPECT_TRUE(CliFails(base + " --shard=" + bad, 2, "--shard")) << bad;
  }
  EXPECT_TRUE(CliFails(base + " --shard 2/2", 2, "0-based"));
}

TEST(MergeScoresCommand, RefusesBadShardSetsWithExitOneNamingTheFile) {
  const std::string dir = Dir("cli_refuse");
  const std::string score = "score --data " + DatasetDir() + " --no-times --out " + dir;
  ASSERT_EQ(RunCli(score + "/whole.csv --monitors canny,time").code, 0);
  ASSERT_EQ(RunCli(score + "/s0.csv --monitors canny,time --shard 0/2").code, 0);
  ASSERT_EQ(RunCli(score + "/s1.csv --monitors canny,time --shard 1/2").code, 0);
  ASSERT_EQ(RunCli(score + "/s1_feature.csv --monitors canny,feature --shard 1/2").code, 0);
  ASSERT_EQ(RunCli(score + "/s1_h3.csv --monitors canny,time --time-history 3 --shard 1/2").code, 0);
  const std::string merge = "merge-scores --out " + dir + "/m.csv ";
  EXPECT_TRUE(CliFails(merge + dir + "/s0.csv", 1, "shard 1/2 is missing"));
  EXPECT_TRUE(CliFails(merge + dir + "/s0.csv " + dir + "/s0.csv", 1, dir + "/s0.csv"));
  EXPECT_TRUE(CliFails(merge + dir + "/s0.csv " + dir + "/s1_feature.csv", 1, dir + "/s1_feature.csv"));
  EXPECT_TRUE(CliFails(merge + dir + "/s0.csv " + dir + "/s1_feature.csv", 1, "monitors"));
  EXPECT_TRUE(CliFails(merge + dir + "/s0.csv " + dir + "/s1_h3.csv", 1, "settings.time_history"));
  EXPECT_TRUE(CliFails(merge + dir + "/s0.csv " + dir + "/whole.csv", 1, dir + "/whole.csv"));
  EXPECT_TRUE(CliFails(merge + dir + "/s0.csv " + dir + "/nope.csv", 1, dir + "/nope.csv"));
  EXPECT_FALSE(fs::exists(dir + "/m.csv")) << "nothing written on failure";
  EXPECT_EQ(RunCli("merge-scores " + dir + "/s0.csv").code, 2) << "--out is required";
  EXPECT_EQ(RunCli("merge-scores --out " + dir + "/m.csv").code, 2) << "shards are required";
  // evaluate / calibrate read score CSVs through ReadScoreCsv: a shard is pointed to merge-scores.
  EXPECT_TRUE(CliFails("evaluate --data " + DatasetDir() + " --scores " + dir + "/s0.csv --out " + dir + "/rep", 1,
                       "merge-scores"));
}

}  // namespace
}  // namespace posewatch::pipeline
