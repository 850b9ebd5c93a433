// pipeline::EvaluateRequest: the evaluation job `posewatch evaluate` and posewatch.evaluate() fill, its defaults
// (the library Options' own) and how it becomes the study's options.
#include <gtest/gtest.h>

#include <fstream>
#include <string>

#include "posewatch/pipeline/evaluate_request.h"
#include "testing/temp_dir.h"

namespace posewatch::pipeline {
namespace {

TEST(EvaluateRequest, TheDefaultRequestGivesTheStudyOptionsDefaults) {
  auto o = EvaluateRequest{}.ToStudyOptions({"canny"});
  ASSERT_TRUE(o.ok()) << o.status().ToString();
  const StudyOptions d;
  EXPECT_EQ(o->evaluate.reject_fraction, d.evaluate.reject_fraction);
  EXPECT_EQ(o->evaluate.failure_thresholds, d.evaluate.failure_thresholds);
  EXPECT_EQ(o->evaluate.bootstrap_replicates, d.evaluate.bootstrap_replicates);
  EXPECT_EQ(o->evaluate.seed, d.evaluate.seed);
  EXPECT_EQ(o->evaluate.invalid_policy, d.evaluate.invalid_policy);
  EXPECT_EQ(o->write_report, d.write_report);
  EXPECT_EQ(o->gallery_size, d.gallery_size);
  EXPECT_EQ(o->gallery_monitor, d.gallery_monitor);
  EXPECT_EQ(o->guarantee_bins, d.guarantee_bins);
  EXPECT_EQ(o->guarantee_evaluation.partitions, d.guarantee_evaluation.partitions);
  ASSERT_EQ(o->guarantees.size(), d.guarantees.size());
  for (size_t i = 0; i < d.guarantees.size(); ++i) {
    EXPECT_EQ(o->guarantees[i].guarantee, d.guarantees[i].guarantee) << i;
    EXPECT_EQ(o->guarantees[i].epsilon, d.guarantees[i].epsilon) << i;
    EXPECT_EQ(o->guarantees[i].alpha, d.guarantees[i].alpha) << i;
    EXPECT_EQ(o->guarantees[i].delta, d.guarantees[i].delta) << i;
    EXPECT_EQ(o->guarantees[i].unit, d.guarantees[i].unit) << i;
  }
}

TEST(EvaluateRequest, AnUnknownInvalidPolicyOrUnitIsRefusedNamingTheValue) {
  EvaluateRequest q;
  q.invalid = "sometimes";
  auto o = q.ToStudyOptions({});
  ASSERT_FALSE(o.ok());
  EXPECT_EQ(o.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(o.status().message().find("sometimes"), std::string::npos) << o.status().message();
  q = EvaluateRequest{};
  q.guarantee_unit = "week";
  o = q.ToStudyOptions({});
  ASSERT_FALSE(o.ok());
  EXPECT_NE(o.status().message().find("week"), std::string::npos) << o.status().message();
}

TEST(EvaluateRequest, ZeroTargetsLeaveOutTheirGuaranteeRows) {
  EvaluateRequest q;
  q.guarantee_epsilon = 0;
  q.guarantee_alpha = 0.2;
  q.guarantee_delta = 0.3;
  q.guarantee_unit = "frame";
  auto o = q.ToStudyOptions({});
  ASSERT_TRUE(o.ok());
  ASSERT_EQ(o->guarantees.size(), 1u);
  EXPECT_EQ(o->guarantees[0].guarantee, eval::GuaranteeKind::kSelectiveRisk);
  EXPECT_EQ(o->guarantees[0].alpha, 0.2);
  EXPECT_EQ(o->guarantees[0].delta, 0.3);
  EXPECT_EQ(o->guarantees[0].unit, eval::SamplingUnit::kFrame);
  q.guarantee_alpha = 0;
  o = q.ToStudyOptions({});
  ASSERT_TRUE(o.ok());
  EXPECT_TRUE(o->guarantees.empty());
}

TEST(EvaluateRequest, TheRunInformationListsInputsAndOptionsBeforeTheCallersLines) {
  EvaluateRequest q;
  q.inputs = {{"no/such/split", {"a.csv", "b.csv"}, "", {}}};
  q.bootstrap = 50;
  q.run_info = {{"who", "test"}};
  auto o = q.ToStudyOptions({});
  ASSERT_TRUE(o.ok());
  ASSERT_EQ(o->run_info.size(), 6u);
  EXPECT_EQ(o->run_info[0], (std::pair<std::string, std::string>{"data 1", "no/such/split"}));
  EXPECT_EQ(o->run_info[1], (std::pair<std::string, std::string>{"scores 1", "a.csv,b.csv"}));
  EXPECT_EQ(o->run_info[2].second, "reject 20 %, failure MPJPE > 150 mm, Mask IoU < 0.5, unjudged outputs: worst");
  EXPECT_EQ(o->run_info[3].second, "50 replicates, seed 20200920");
  EXPECT_EQ(o->run_info[4].second,
            "failure recall epsilon 0.1, selective risk alpha 0.05 delta 0.1, unit sequence, bins none, 200 "
            "partitions by sequence");
  EXPECT_EQ(o->run_info[5], (std::pair<std::string, std::string>{"who", "test"}));
}

TEST(EvaluateRequest, ASyntheticSplitIsDescribedFromItsMetaJsonAndAMistypedFieldIsAQuestionMark) {
  posewatch::testing::ScopedTempDir dir("evaluate_request");
  EXPECT_EQ(SyntheticSplitInfo(dir.path()), "");  // no meta.json
  std::ofstream(dir.path() + "/meta.json")
      << R"({"domain": "street", "samples": 30, "seed": 7, "estimator": "sim-graphcmr"})";
  EXPECT_EQ(SyntheticSplitInfo(dir.path()), " (synthetic street, 30 samples, seed 7, sim-graphcmr)");
  std::ofstream(dir.path() + "/meta.json") << R"({"domain": 5, "samples": 1e300, "seed": 7})";
  EXPECT_EQ(SyntheticSplitInfo(dir.path()), " (synthetic ?, 0 samples, seed 7, ?)");
  std::ofstream(dir.path() + "/meta.json") << "[[[";
  EXPECT_EQ(SyntheticSplitInfo(dir.path()), "");  // not JSON
}

}  // namespace
}  // namespace posewatch::pipeline
