// Tests of the eval module: EvaluationResults JSON.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <string>
#include <vector>

#include "eval/eval_test_util.h"
#include "posewatch/base/file.h"
#include "posewatch/base/rng.h"
#include "posewatch/eval/correlation.h"
#include "posewatch/eval/evaluate.h"
#include "posewatch/eval/failure_detection.h"
#include "posewatch/eval/loss_kind.h"
#include "posewatch/eval/results.h"
#include "posewatch/eval/selective.h"
#include "posewatch/eval/table.h"
#include "posewatch/eval/thresholds.h"

namespace posewatch::eval {
namespace {

using base::StatusCode;
using testing::MakeTruth;
using testing::FastOptions;

EvaluationResults MakeResults(bool with_validation) {
  EvaluationResults r;
  r.options = FastOptions();
  r.options.bootstrap_replicates = 50;
  for (const char* name : {"studio", "street"}) {
    const LossArrays truth = MakeTruth(120, name[1]);
    const LossArrays val = MakeTruth(120, name[1] + 100);
    base::Rng rng(name[1]);
    auto build = [&](const LossArrays& t) {
      std::vector<MonitorArrays> ms(3);
      ms[0].name = "atom";
      ms[0].badness.assign(120, 0.0);
      ms[0].predicted = t.values;  // perfect
      ms[0].time_ms.assign(120, 8.6);
      ms[1].name = "canny";
      for (double v : t.values.at(LossKind::kMpjpe)) ms[1].badness.push_back(v + rng.Normal(0, 60));
      ms[1].time_ms.assign(120, 430.0);
      ms[2].name = "time";
      ms[2].badness.assign(120, kNaN);
      ms[2].valid.assign(120, 0);
      return ms;
    };
    const std::vector<MonitorArrays> test_ms = build(truth), val_ms = build(val);
    auto d = with_validation ? EvaluateDataset(name, truth, test_ms, r.options, &val, &val_ms)
                             : EvaluateDataset(name, truth, test_ms, r.options);
    EXPECT_TRUE(d.ok()) << d.status().ToString();
    r.datasets.push_back(std::move(d).value());
  }
  return r;
}

TEST(Results, JsonRoundTripKeepsEveryKeyAndValue) {
  const EvaluationResults r = MakeResults(true);
  const nlohmann::json j = r.ToJson();
  EXPECT_EQ(j.at("schema"), kResultsSchema);
  const nlohmann::json& loss = j.at("datasets").at(0).at("monitors").at(0).at("losses").at("mpjpe");
  for (const char* key : {"pearson", "spearman", "kendall", "auroc", "aupr", "fpr_at_tpr", "aurc", "eaurc", "ause",
                          "risk_coverage", "sparsification", "rejection", "thresholds"}) {
    EXPECT_TRUE(loss.contains(key)) << key;
  }
  // The all-invalid monitor's NaNs are nulls.
  EXPECT_TRUE(j.at("datasets").at(0).at("monitors").at(2).at("losses").at("mpjpe").at("auroc").is_null());
  auto back = EvaluationResults::FromJson(j);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->ToJson().dump(), j.dump());
  EXPECT_TRUE(std::isnan(back->datasets[0].monitors[2].losses[0].auroc));
}

TEST(Results, JsonKeepsInfinitiesAndNaNApart) {
  EvaluationResults r;
  DatasetEvaluation d;
  d.name = "street";
  MonitorEvaluation m;
  m.name = "seg";
  LossEvaluation l;
  l.kind = LossKind::kMaskIoU;
  l.rejection.worst_improvement_pct = kInf;
  ThresholdReport t;
  t.calibration.threshold = -kInf;
  l.thresholds.push_back(t);
  m.losses.push_back(l);
  d.monitors.push_back(m);
  r.datasets.push_back(d);
  const nlohmann::json j = r.ToJson();
  const nlohmann::json& jl = j["datasets"][0]["monitors"][0]["losses"]["mask_iou"];
  EXPECT_EQ(jl["rejection"]["worst_improvement_pct"], "inf");
  EXPECT_EQ(jl["thresholds"][0]["threshold"], "-inf");
  EXPECT_TRUE(jl["auroc"].is_null());
  auto back = EvaluationResults::FromJson(j);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  const LossEvaluation& bl = back->datasets[0].monitors[0].losses[0];
  EXPECT_EQ(bl.rejection.worst_improvement_pct, kInf);
  EXPECT_EQ(bl.thresholds[0].calibration.threshold, -kInf);
  EXPECT_TRUE(std::isnan(bl.auroc));
}

TEST(Results, FromJsonNamesThePathOfAMissingOrMistypedKey) {
  nlohmann::json j = MakeResults(false).ToJson();
  j["datasets"][1]["monitors"][0]["losses"]["mpjpe"].erase("aupr");
  auto r = EvaluationResults::FromJson(j);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("$.datasets[1].monitors[0].losses.mpjpe"), std::string::npos)
      << r.status().message();
  EXPECT_NE(r.status().message().find("aupr"), std::string::npos);
  nlohmann::json k = MakeResults(false).ToJson();
  k["datasets"][0]["num_samples"] = "many";
  EXPECT_NE(EvaluationResults::FromJson(k).status().message().find("expected an integer, found string"),
            std::string::npos);
  nlohmann::json s = k;
  s["schema"] = "other/2";
  EXPECT_EQ(EvaluationResults::FromJson(s).status().code(), StatusCode::kInvalidArgument);
}

TEST(Results, WriteAndReadJsonFileRoundTrip) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("posewatch_eval_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const EvaluationResults r = MakeResults(false);
  const std::string path = (dir / "results.json").string();
  ASSERT_TRUE(r.WriteJson(path).ok());
  auto back = EvaluationResults::ReadJson(path);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->ToJson().dump(), r.ToJson().dump());
  ASSERT_TRUE(base::WriteFileAtomically((dir / "bad.json").string(), "{not json").ok());
  EXPECT_EQ(EvaluationResults::ReadJson((dir / "bad.json").string()).status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(EvaluationResults::ReadJson((dir / "none.json").string()).status().code(), StatusCode::kNotFound);
  fs::remove_all(dir);
}

TEST(Results, MarkdownMarksTheBestMonitorAndLaysOutThePaperTables) {
  const EvaluationResults r = MakeResults(true);
  TableOptions layout;
  layout.display_names = {{"atom", "ATOM"}, {"canny", "CannyM"}, {"time", "TimeM"}};
  layout.ablation_monitors = {"atom", "canny"};
  const std::vector<Table> tables = r.Tables(layout);
  ASSERT_GE(tables.size(), 4u);
  EXPECT_EQ(tables[0].id, "table1");
  EXPECT_EQ(tables[1].id, "table2");
  EXPECT_EQ(tables[2].id, "table3");
  // Table I: studio MPJPE, Mask IoU, street MPJPE, Mask IoU (the losses the data has, in loss_order).
  ASSERT_EQ(tables[0].columns.size(), 4u);
  EXPECT_EQ(tables[0].columns[0].FullName(), "studio: MPJPE");
  EXPECT_EQ(tables[0].columns[1].FullName(), "studio: Mask IoU");
  const std::string md = r.TablesMarkdown(layout);
  EXPECT_NE(md.find("| ATOM | **1.00** | **1.00** | **1.00** | **1.00** |"), std::string::npos) << md;
  EXPECT_NE(md.find("| TimeM | n/a | n/a | n/a | n/a |"), std::string::npos);
  // Table III has two cells per loss plus time; the oracle row never wins.
  EXPECT_EQ(tables[2].columns.size(), 9u);
  EXPECT_EQ(tables[2].columns[0].FullName(), "studio: MPJPE avg ↓");
  EXPECT_EQ(tables[2].columns[3].FullName(), "studio: Mask IoU min ↑");
  EXPECT_NE(md.find("oracle (reject by true loss)"), std::string::npos);
  EXPECT_EQ(md.find("| oracle (reject by true loss) | **"), std::string::npos);
  EXPECT_NE(md.find("**8.60**"), std::string::npos);  // fastest monitor
  EXPECT_NE(md.find("calibrated rejection thresholds"), std::string::npos);
  EXPECT_NE(md.find("Spearman"), std::string::npos);
  TableOptions no_ablation;
  no_ablation.extended = false;
  EXPECT_EQ(r.Tables(no_ablation).size(), 2u);  // Tables I and III only
}

}  // namespace
}  // namespace posewatch::eval
