// pipeline::ScoreDataset, the score table's CSV (written and read back) and `posewatch score` on a tiny dataset written by the test: sequence order, TimeM across
// frames, determinism across thread counts, the CSV layout and the command's errors.
#include <gtest/gtest.h>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "monitors/monitors_test_util.h"
#include "posewatch/data/dataset.h"
#include "posewatch/io/csv.h"
#include "posewatch/io/npy.h"
#include "posewatch/pipeline/score_dataset.h"
#include "testing/cli_runner.h"

namespace posewatch::pipeline {
namespace {

using namespace posewatch::monitors;  // the suite, frames and outputs under test

namespace fs = std::filesystem;

// index -> (seq_id, frame, beta_0). Sequence order: seq 0 = 1, 5, 4; seq 1 = 2, 0, 6; sample 3 has no sequence.
constexpr int kN = 7;
constexpr int64_t kSeq[kN] = {1, 0, 1, -1, 0, 0, 1};
constexpr int64_t kFrame[kN] = {1, 0, 0, -1, 2, 1, 2};
constexpr float kBeta[kN] = {0.5f, 0.0f, 0.2f, 0.0f, 2.0f, 1.0f, 0.2f};

/// Writes the dataset once per test program: DIR/{dataset.npz, predictions.npz, meta.json, body.npz, images/}
/// plus DIR/masks/images/*.png (the exact silhouettes, for seg).
const std::string& DatasetDir() {
  static const std::string dir = [] {
    const fs::path d = fs::temp_directory_path() / ("posewatch_score_test_" + std::to_string(::getpid()));
    fs::remove_all(d);
    fs::create_directories(d / "images");
    fs::create_directories(d / "masks" / "images");
    const std::string body = (d / "body.npz").string();
    if (!monitors::testing::SquareModel()->SaveNpz(body).ok()) throw std::runtime_error("cannot save the body model");
    std::ofstream(d / "meta.json") << "{\"body_model\": \"" << body << "\"}";
    std::vector<std::string> names;
    std::vector<double> center, scale;
    std::vector<float> verts, cams, betas;
    const Frame proto = monitors::testing::SquareFrame();
    cv::Mat mask = cv::Mat::zeros(224, 224, CV_8UC1);
    mask(cv::Rect(56, 56, 112, 112)).setTo(255);
    for (int i = 0; i < kN; ++i) {
      char name[32];
      std::snprintf(name, sizeof(name), "images/%06d.png", i);
      names.push_back(name);
      cv::imwrite((d / name).string(), proto.image);
      cv::imwrite((d / "masks" / name).string(), mask);
      center.insert(center.end(), {112.0, 112.0});
      scale.push_back(224.0 / 200.0);
      for (int r = 0; r < proto.pred_vertices.rows(); ++r) {
        for (int c = 0; c < 3; ++c) verts.push_back(proto.pred_vertices(r, c));
      }
      cams.insert(cams.end(), {1.0f, 0.0f, 0.0f});
      betas.insert(betas.end(), {kBeta[i], 0.0f});
    }
    io::NpzWriter ds;
    ds.Add("imgname", io::NpyArray::FromStrings(names));
    ds.Add("center", io::NpyArray::FromFloat64({kN, 2}, center.data()));
    ds.Add("scale", io::NpyArray::FromFloat64({kN}, scale.data()));
    ds.Add("seq_id", io::NpyArray::FromInt64({kN}, kSeq));
    ds.Add("frame", io::NpyArray::FromInt64({kN}, kFrame));
    io::NpzWriter pred;
    pred.Add("pred_vertices", io::NpyArray::FromFloat32({kN, monitors::testing::kSquareModelVertices, 3}, verts.data()));
    pred.Add("pred_camera", io::NpyArray::FromFloat32({kN, 3}, cams.data()));
    pred.Add("pred_betas", io::NpyArray::FromFloat32({kN, 2}, betas.data()));
    if (!ds.Write((d / "dataset.npz").string()).ok() || !pred.Write((d / "predictions.npz").string()).ok()) {
      throw std::runtime_error("cannot write the test dataset");
    }
    return d.string();
  }();
  return dir;
}

/// Removes the dataset directory when the test program ends.
class DatasetCleanup : public ::testing::Environment {
 public:
  void TearDown() override {
    const fs::path d = fs::temp_directory_path() / ("posewatch_score_test_" + std::to_string(::getpid()));
    std::error_code ec;
    fs::remove_all(d, ec);
  }
};
const auto* const kCleanup = ::testing::AddGlobalTestEnvironment(new DatasetCleanup);

data::Dataset OpenDataset() {
  auto ds = data::Dataset::Open(DatasetDir());
  if (!ds.ok()) throw std::runtime_error(ds.status().ToString());
  return std::move(ds).value();
}

MonitorSuite Suite(const data::Dataset& ds, std::vector<std::string> names) {
  MonitorSuite::Options o;
  o.body_model = ds.body_model_ptr();
  o.monitors = std::move(names);
  auto s = MonitorSuite::Create(o);
  if (!s.ok()) throw std::runtime_error(s.status().ToString());
  return std::move(s).value();
}

TEST(ScoreDataset, RunsSequencesInFrameOrderAndReturnsIndexOrder) {
  data::Dataset ds = OpenDataset();
  ScoreOptions options;
  options.threads = 2;
  int64_t last_done = 0;
  options.progress = [&](const base::ProgressUpdate& u) {
    last_done = u.done;
    EXPECT_EQ(u.total, kN);
    return true;
  };
  auto table = ScoreDataset(ds, Suite(ds, {"canny", "time"}), options);
  ASSERT_TRUE(table.ok()) << table.status().ToString();
  EXPECT_EQ(last_done, kN);
  ASSERT_EQ(table->rows.size(), static_cast<size_t>(kN));
  EXPECT_EQ(table->monitors, (std::vector<std::string>{"canny", "time"}));
  for (int i = 0; i < kN; ++i) {
    EXPECT_EQ(table->rows[static_cast<size_t>(i)].index, i);
    EXPECT_TRUE(table->rows[static_cast<size_t>(i)].outputs[0].valid);
  }
  auto time_of = [&](int i) { return table->rows[static_cast<size_t>(i)].outputs[1]; };
  // Sequence 0: frames 1 (first, 0), 5 (|1 - 0|^2), 4 (|2 - (0 + 1)/2|^2). Joints do not move.
  EXPECT_NEAR(time_of(1).score, 0.0, 1e-9);
  EXPECT_NEAR(time_of(5).score, 1.0, 1e-6);
  EXPECT_NEAR(time_of(4).score, 2.25, 1e-6);
  // Sequence 1: frames 2 (first), 0 (0.3^2), 6 ((0.2 - 0.35)^2).
  EXPECT_NEAR(time_of(2).score, 0.0, 1e-9);
  EXPECT_NEAR(time_of(0).score, 0.09, 1e-6);
  EXPECT_NEAR(time_of(6).score, 0.0225, 1e-6);
  // No sequence: no person id.
  EXPECT_FALSE(time_of(3).valid);
  const std::vector<std::string> summary = table->InvalidSummary();
  ASSERT_EQ(summary.size(), 1u);
  EXPECT_NE(summary[0].find("time: 1 of 7 invalid"), std::string::npos) << summary[0];
}

TEST(ScoreDataset, IsDeterministicAcrossThreadCounts) {
  data::Dataset ds = OpenDataset();
  MonitorSuite suite = Suite(ds, {"feature", "canny", "time"});
  ScoreOptions one, many;
  one.threads = 1;
  many.threads = 3;
  auto a = ScoreDataset(ds, suite, one), b = ScoreDataset(ds, suite, many);
  ASSERT_TRUE(a.ok() && b.ok());
  const io::CsvTable ta = a->ToCsvTable(), tb = b->ToCsvTable();
  ASSERT_EQ(ta.columns(), tb.columns());
  for (int c = 0; c < ta.num_columns(); ++c) {
    const std::string& name = ta.columns()[static_cast<size_t>(c)];
    if (name.size() > 3 && name.compare(name.size() - 3, 3, "_ms") == 0) continue;  // wall times differ
    EXPECT_EQ(*ta.GetColumn(name), *tb.GetColumn(name)) << name;
  }
}

// Records the OpenCV thread count each frame sees (a monitor runs inside ScoreDataset's workers).
class OpenCvThreadsProbe : public Monitor {
 public:
  std::string name() const override { return "probe"; }
  MonitorOutput Evaluate(const PreparedFrame&, StreamState*) const noexcept override {
    max_seen_.store(std::max(max_seen_.load(), cv::getNumThreads()));
    MonitorOutput out;
    out.monitor = name();
    out.valid = true;
    return out;
  }
  int max_seen() const { return max_seen_.load(); }

 private:
  mutable std::atomic<int> max_seen_{0};
};

TEST(ScoreDataset, TurnsOpenCvThreadsOffInsideParallelSequencesAndRestoresThem) {
  // only the CLI used to do this, so a library caller got nested OpenCV pools.
  data::Dataset ds = OpenDataset();
  auto probe = std::make_shared<OpenCvThreadsProbe>();
  MonitorSuite::Options o;
  o.body_model = ds.body_model_ptr();
  o.monitors = {"canny"};
  o.extra_monitors = {probe};
  auto suite = MonitorSuite::Create(o);
  ASSERT_TRUE(suite.ok()) << suite.status().ToString();
  const int before = cv::getNumThreads();
  cv::setNumThreads(4);
  ScoreOptions options;
  options.threads = 2;
  ASSERT_TRUE(ScoreDataset(ds, *suite, options).ok());
  EXPECT_EQ(probe->max_seen(), 1);
  EXPECT_EQ(cv::getNumThreads(), 4);  // restored
  cv::setNumThreads(before);
}

TEST(ScoreTable, CsvHasTheDocumentedColumnsAndEmptyCellsForNaN) {
  data::Dataset ds = OpenDataset();
  auto table = ScoreDataset(ds, Suite(ds, {"canny", "time"}), {});
  ASSERT_TRUE(table.ok());
  const io::CsvTable csv = table->ToCsvTable();
  const std::vector<std::string> expected = {
      "index",          "canny_badness",      "canny_valid",    "canny_ms",          "canny_pred_mask_iou",
      "canny_pred_mpjpe_mm", "canny_pred_rec_mm", "canny_pred_shape_mm", "time_badness", "time_valid",
      "time_ms",        "time_pred_mask_iou", "time_pred_mpjpe_mm", "time_pred_rec_mm", "time_pred_shape_mm"};
  EXPECT_EQ(csv.columns(), expected);
  ASSERT_EQ(csv.num_rows(), kN);
  const std::vector<std::string>& row3 = csv.row(3);
  EXPECT_EQ(row3[0], "3");
  EXPECT_EQ(row3[8], "");    // time_badness of an invalid output
  EXPECT_EQ(row3[9], "0");   // time_valid
  EXPECT_EQ(row3[11], "");   // time predicts no mask IoU
  EXPECT_EQ(csv.row(1)[9], "1");
  // Round trip through a file.
  const std::string path = DatasetDir() + "/scores.csv";
  ASSERT_TRUE(table->WriteCsv(path).ok());
  auto read = io::ReadCsv(path);
  ASSERT_TRUE(read.ok());
  EXPECT_EQ(read->num_rows(), kN);
}

TEST(ReadScoreCsv, ReadsBackWhatTheTableWrote) {
  data::Dataset ds = OpenDataset();
  auto table = ScoreDataset(ds, Suite(ds, {"canny", "time"}), {});
  ASSERT_TRUE(table.ok());
  const std::string path = DatasetDir() + "/scores_roundtrip.csv";
  ASSERT_TRUE(table->WriteCsv(path).ok());
  auto csv = ReadScoreCsv(path, kN);
  ASSERT_TRUE(csv.ok()) << csv.status().ToString();
  ASSERT_EQ(csv->monitors.size(), 2u);
  EXPECT_EQ(csv->monitors[0].name, "canny");
  EXPECT_EQ(csv->monitors[1].name, "time");
  for (size_t k = 0; k < 2; ++k) {
    ASSERT_EQ(csv->monitors[k].badness.size(), static_cast<size_t>(kN));
    for (int64_t i = 0; i < kN; ++i) {
      const monitors::MonitorOutput& o = table->rows[static_cast<size_t>(i)].outputs[k];
      EXPECT_EQ(csv->monitors[k].valid[static_cast<size_t>(i)], o.valid ? 1 : 0) << "row " << i;
      if (o.valid) {
        EXPECT_NEAR(csv->monitors[k].badness[static_cast<size_t>(i)], o.badness, 1e-8 * (1 + std::abs(o.badness)));
      } else {
        EXPECT_TRUE(std::isnan(csv->monitors[k].badness[static_cast<size_t>(i)]));
      }
    }
    for (const std::vector<double>& p : csv->monitors[k].predicted) EXPECT_TRUE(p.empty()) << "predicts no loss";
  }
  EXPECT_EQ(ReadScoreCsv(path, kN + 1).status().code(), base::StatusCode::kInvalidArgument) << "row count";
  fs::remove(path);
}

TEST(ReadScoreCsv, RefusesRowsOutOfIndexOrderAndFilesWithoutBadness) {
  const std::string path = DatasetDir() + "/scores_bad.csv";
  {
    std::ofstream f(path);
    f << "index,canny_badness\n1,0.5\n0,0.2\n";
  }
  auto a = ReadScoreCsv(path);
  EXPECT_EQ(a.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(a.status().message().find("dataset index order"), std::string::npos) << a.status().message();
  {
    std::ofstream f(path);
    f << "index,score\n0,0.5\n";
  }
  auto b = ReadScoreCsv(path);
  EXPECT_EQ(b.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(b.status().message().find("_badness"), std::string::npos) << b.status().message();
  fs::remove(path);
}

TEST(ScoreDataset, StopsWhenTheProgressCallbackSaysSo) {
  data::Dataset ds = OpenDataset();
  ScoreOptions options;
  options.threads = 1;
  options.progress = [](const base::ProgressUpdate&) { return false; };
  EXPECT_EQ(ScoreDataset(ds, Suite(ds, {"canny"}), options).status().code(), base::StatusCode::kCancelled);
}

TEST(ScoreDataset, NeedsPredictions) {
  const fs::path d = fs::temp_directory_path() / ("posewatch_score_nopred_" + std::to_string(::getpid()));
  fs::create_directories(d);
  fs::copy_file(DatasetDir() + "/dataset.npz", d / "dataset.npz", fs::copy_options::overwrite_existing);
  fs::copy_file(DatasetDir() + "/meta.json", d / "meta.json", fs::copy_options::overwrite_existing);
  auto ds = data::Dataset::Open(d.string());
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  EXPECT_EQ(ScoreDataset(*ds, Suite(*ds, {"canny"}), {}).status().code(), base::StatusCode::kFailedPrecondition);
  fs::remove_all(d);
}

TEST(ScoreOptions, ValidatesThreads) {
  EXPECT_TRUE(ScoreOptions{}.Validate().ok());
  ScoreOptions o;
  o.threads = -1;
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
}

// ---------------------------------------------------------------------------------------------------------
// The command.

using posewatch::testing::CliFails;
using posewatch::testing::CliResult;
using posewatch::testing::RunCli;

TEST(ScoreCommand, WritesOneRowPerSampleWithSegFromPrecomputedMasks) {
  const std::string out = DatasetDir() + "/cli_scores.csv";
  CliResult r = RunCli("score --data " + DatasetDir() + " --monitors canny,time,seg --seg-masks " + DatasetDir() +
                       "/masks --out " + out);
  ASSERT_EQ(r.code, 0) << r.out;
  auto csv = io::ReadCsv(out);
  ASSERT_TRUE(csv.ok()) << csv.status().ToString();
  EXPECT_EQ(csv->num_rows(), kN);
  auto seg = csv->GetColumnDouble("seg_badness");
  auto iou = csv->GetColumnDouble("seg_pred_mask_iou");
  ASSERT_TRUE(seg.ok() && iou.ok());
  for (int i = 0; i < kN; ++i) {
    EXPECT_NEAR((*seg)[static_cast<size_t>(i)], 0.0, 1e-9);  // the masks are the silhouettes
    EXPECT_NEAR((*iou)[static_cast<size_t>(i)], 1.0, 1e-9);
  }
  EXPECT_NE(r.out.find("7 samples"), std::string::npos) << r.out;
}

TEST(ScoreCommand, ConfigurationErrorsExitWithOneAndSayWhy) {
  const std::string base = "score --data " + DatasetDir() + " --out " + DatasetDir() + "/x.csv";
  EXPECT_TRUE(CliFails(base + " --monitors seg", 1, "--seg-masks"));
  EXPECT_TRUE(CliFails(base + " --monitors canny,atom", 1, "--atom"));
  EXPECT_TRUE(CliFails(base + " --monitors canny,bogus", 1, "bogus"));
  CliResult twice = RunCli(base + " --monitors canny,canny");
  EXPECT_EQ(twice.code, 1);
  EXPECT_TRUE(CliFails("score --data /nonexistent/posewatch --out /tmp/x.csv", 1, "/nonexistent/posewatch"));
}

TEST(ScoreCommand, RejectAddsDecisionColumnsWithTheRulesReasonAndGuarantee) {
  // The boxes are 224 px high: the [0, 150) rule never applies; the [150, inf) rule accepts every judged
  // TimeM output and rejects the unjudged ones (first frames, the sample without a sequence).
  const std::string rules = DatasetDir() + "/rules.json";
  std::ofstream(rules) << R"({"schema": "posewatch.reject_rules/1", "rules": [
    {"monitor": "time", "max_badness": "-inf", "bin": {"feature": "box_height_px", "min_px": 0, "max_px": 150}},
    {"monitor": "time", "max_badness": "inf", "bin": {"feature": "box_height_px", "min_px": 150, "max_px": "inf"},
     "guarantee": "G-TEXT"}]})";
  const std::string out = DatasetDir() + "/cli_reject.csv";
  CliResult r = RunCli("score --data " + DatasetDir() + " --monitors canny,time --reject " + rules + " --out " + out);
  ASSERT_EQ(r.code, 0) << r.out;
  auto csv = io::ReadCsv(out);
  ASSERT_TRUE(csv.ok()) << csv.status().ToString();
  ASSERT_EQ(csv->columns().back(), "decision_reason");
  auto decision = csv->GetColumn("decision");
  auto reason = csv->GetColumn("decision_reason");
  auto valid = csv->GetColumnDouble("time_valid");
  ASSERT_TRUE(decision.ok() && reason.ok() && valid.ok());
  int accepted = 0;
  for (int i = 0; i < kN; ++i) {
    const std::string& d = (*decision)[static_cast<size_t>(i)];
    const std::string& why = (*reason)[static_cast<size_t>(i)];
    if ((*valid)[static_cast<size_t>(i)] != 0) {
      EXPECT_EQ(d, "accept") << i;
      EXPECT_NE(why.find("G-TEXT"), std::string::npos) << why;
      ++accepted;
    } else {
      EXPECT_EQ(d, "reject") << i;
      EXPECT_NE(why.find("time invalid"), std::string::npos) << why;
      EXPECT_NE(why.find("[box height [150, inf) px]"), std::string::npos) << why;
    }
  }
  EXPECT_GT(accepted, 0);
  EXPECT_LT(accepted, kN);
  // Without --reject there are no decision columns.
  CliResult plain = RunCli("score --data " + DatasetDir() + " --monitors canny --out " + out);
  ASSERT_EQ(plain.code, 0) << plain.out;
  EXPECT_FALSE(io::ReadCsv(out)->ColumnIndex("decision").ok());
  // A rules file that is not one, or names a monitor that does not run: exit 1 naming the flag and the file.
  std::ofstream(DatasetDir() + "/bad_rules.json") << R"({"schema": "x"})";
  const std::string reject = "score --data " + DatasetDir() + " --monitors canny --out " + out + " --reject ";
  EXPECT_TRUE(CliFails(reject + DatasetDir() + "/bad_rules.json", 1, "--reject"));
  EXPECT_TRUE(CliFails(reject + DatasetDir() + "/bad_rules.json", 1, "bad_rules.json"));
  EXPECT_TRUE(CliFails(reject + rules, 1, "'time' is not in the suite"));
}

TEST(ScoreCommand, UsageErrorsExitWithTwo) {
  EXPECT_EQ(RunCli("score --out /tmp/x.csv").code, 2);  // --data is required
  EXPECT_EQ(RunCli("score --data " + DatasetDir() + " --out /tmp/x.csv --seg-masks a --seg-model b").code, 2);
  EXPECT_EQ(RunCli("score --data " + DatasetDir() + " --out /tmp/x.csv --time-history 0").code, 2);
}

}  // namespace
}  // namespace posewatch::pipeline
