// Calibrated reject rules online: bins of the suite's decision, the rules file round trip and its errors.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>

#include "monitors/monitors_test_util.h"
#include "posewatch/base/file.h"
#include "posewatch/base/logging.h"
#include "posewatch/monitors/reject_rules.h"
#include "posewatch/monitors/suite.h"

namespace posewatch::monitors {
namespace {

namespace fs = std::filesystem;
using testing::SquareFrame;
using testing::SquareModel;

MonitorSuite Make(std::vector<RejectRule> rules, std::string domain = "") {
  MonitorSuite::Options o;
  o.body_model = SquareModel();
  o.monitors = {"canny"};
  o.reject = std::move(rules);
  o.domain = std::move(domain);
  auto s = MonitorSuite::Create(o);
  if (!s.ok()) throw std::runtime_error(s.status().ToString());
  return std::move(s).value();
}

RejectRule HeightRule(double min_px, double max_px, double max_badness, std::string guarantee = "") {
  RejectRule r;
  r.monitor = "canny";
  r.max_badness = max_badness;
  r.bin.feature = RuleBin::Feature::kBoxHeightPx;
  r.bin.min_px = min_px;
  r.bin.max_px = max_px;
  r.guarantee = std::move(guarantee);
  return r;
}

TEST(RuleBin, ContainsHalfOpenHeightRangesAndExactDomains) {
  RuleBin h;
  h.feature = RuleBin::Feature::kBoxHeightPx;
  h.min_px = 80;
  h.max_px = 150;
  EXPECT_TRUE(h.Contains(80.0, ""));
  EXPECT_FALSE(h.Contains(150.0, ""));
  EXPECT_FALSE(h.Contains(NAN, ""));
  EXPECT_EQ(h.Describe(), "box height [80, 150) px");
  RuleBin d;
  d.feature = RuleBin::Feature::kDomain;
  d.domain = "street";
  EXPECT_TRUE(d.Contains(10.0, "street"));
  EXPECT_FALSE(d.Contains(10.0, "studio"));
  EXPECT_TRUE(RuleBin{}.Contains(NAN, ""));
  RuleBin bad = h;
  bad.max_px = 50;
  EXPECT_EQ(bad.Validate().code(), base::StatusCode::kInvalidArgument);
}

TEST(MonitorSuite, OnlyTheRuleOfTheFramesBinDecides) {
  // The square frame's box is 200 * 1.12 = 224 px high.
  const Frame f = SquareFrame();
  // Small people: reject everything (a calibration fallback); large people: accept any valid badness.
  MonitorSuite suite = Make({HeightRule(0, 150, -INFINITY), HeightRule(150, INFINITY, INFINITY, "G-LARGE")});
  FrameVerdict v = suite.Evaluate(f, nullptr);
  EXPECT_EQ(v.decision, Decision::kAccept);
  EXPECT_NE(v.decision_reason.find("G-LARGE"), std::string::npos) << v.decision_reason;
  EXPECT_NE(v.decision_reason.find("box height [150, inf) px"), std::string::npos) << v.decision_reason;
  Frame small = f;
  small.crop.scale = 0.5;  // 100 px: the reject-all bin (the image is the same; only the bin changes)
  FrameVerdict vs = suite.Evaluate(small, nullptr);
  EXPECT_EQ(vs.decision, Decision::kReject);
  EXPECT_NE(vs.decision_reason.find("> -inf"), std::string::npos) << vs.decision_reason;
}

TEST(MonitorSuite, FrameOutsideEveryBinIsRejectedWithTheReason) {
  MonitorSuite suite = Make({HeightRule(0, 150, INFINITY)});
  FrameVerdict v = suite.Evaluate(SquareFrame(), nullptr);
  EXPECT_EQ(v.decision, Decision::kReject);
  EXPECT_NE(v.decision_reason.find("no reject rule's bin covers this frame (box height 224 px"), std::string::npos)
      << v.decision_reason;
}

TEST(MonitorSuite, DomainRulesApplyInTheirDomainOnly) {
  RejectRule street;
  street.monitor = "canny";
  street.max_badness = -INFINITY;
  street.bin.feature = RuleBin::Feature::kDomain;
  street.bin.domain = "street";
  EXPECT_EQ(Make({street}, "street").Evaluate(SquareFrame(), nullptr).decision, Decision::kReject);
  FrameVerdict other = Make({street}, "studio").Evaluate(SquareFrame(), nullptr);
  EXPECT_EQ(other.decision, Decision::kReject);  // no rule covers studio frames
  EXPECT_NE(other.decision_reason.find("domain 'studio'"), std::string::npos) << other.decision_reason;
}

// Says valid but gives no number (a buggy user monitor).
class NaNMonitor : public Monitor {
 public:
  std::string name() const override { return "nan"; }
  MonitorOutput Evaluate(const PreparedFrame&, StreamState*) const noexcept override {
    MonitorOutput o;
    o.monitor = "nan";
    o.valid = true;
    return o;  // badness NaN
  }
};

TEST(MonitorSuite, NaNBadnessIsRejectedLikeAnInvalidOutputEvenUnderAnAcceptAllRule) {
  MonitorSuite::Options o;
  o.body_model = SquareModel();
  o.monitors = {"canny"};
  o.extra_monitors = {std::make_shared<NaNMonitor>()};
  RejectRule r;
  r.monitor = "nan";
  r.max_badness = INFINITY;
  r.guarantee = "G";
  o.reject = {r};
  auto suite = MonitorSuite::Create(o);
  ASSERT_TRUE(suite.ok()) << suite.status().ToString();
  const FrameVerdict v = suite->Evaluate(SquareFrame(), nullptr);
  EXPECT_EQ(v.decision, Decision::kReject);
  EXPECT_NE(v.decision_reason.find("nan badness NaN (not judged) (G)"), std::string::npos) << v.decision_reason;
  // A rule that lets unjudged frames through (reject_if_invalid = false) lets this one through too.
  o.reject[0].reject_if_invalid = false;
  auto lenient = MonitorSuite::Create(o);
  ASSERT_TRUE(lenient.ok());
  EXPECT_EQ(lenient->Evaluate(SquareFrame(), nullptr).decision, Decision::kAccept);
}

TEST(RejectRules, JsonRoundTripKeepsInfinitiesBinsAndGuarantees) {
  RejectRule d;
  d.monitor = "time";
  d.max_badness = 0.25;
  d.reject_if_invalid = false;
  d.bin.feature = RuleBin::Feature::kDomain;
  d.bin.domain = "street";
  const std::vector<RejectRule> rules = {HeightRule(0, 80, -INFINITY, "g1"), HeightRule(80, INFINITY, 1.5, "g2"), d};
  const fs::path path = fs::temp_directory_path() / ("posewatch_rules_test_" + std::to_string(::getpid()) + ".json");
  ASSERT_TRUE(WriteRejectRules(path.string(), rules, {{"method", "failure_recall"}}).ok());
  auto back = ReadRejectRules(path.string());
  fs::remove(path);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ASSERT_EQ(back->size(), 3u);
  EXPECT_EQ((*back)[0].max_badness, -INFINITY);
  EXPECT_EQ((*back)[0].bin.max_px, 80.0);
  EXPECT_EQ((*back)[1].bin.max_px, INFINITY);
  EXPECT_EQ((*back)[1].guarantee, "g2");
  EXPECT_EQ((*back)[2].bin.domain, "street");
  EXPECT_FALSE((*back)[2].reject_if_invalid);
  EXPECT_EQ((*back)[2].max_badness, 0.25);
}

TEST(RejectRules, BadFilesNameThePathAndTheField) {
  using nlohmann::json;
  EXPECT_NE(RejectRulesFromJson(json{{"schema", "other"}}).status().message().find("schema"), std::string::npos);
  json j = RejectRulesToJson({HeightRule(0, 80, 1.0)}, nullptr);
  j["rules"][0]["max_badness"] = "high";
  auto bad = RejectRulesFromJson(j);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("rules[0].max_badness"), std::string::npos) << bad.status().message();
  j = RejectRulesToJson({HeightRule(0, 80, 1.0)}, nullptr);
  j["rules"][0]["bin"]["max_px"] = -5;
  EXPECT_NE(RejectRulesFromJson(j).status().message().find("rules[0].bin"), std::string::npos);
  j = RejectRulesToJson({HeightRule(0, 80, 1.0)}, nullptr);
  j["rules"][0]["bin"]["feature"] = "age";
  EXPECT_NE(RejectRulesFromJson(j).status().message().find("age"), std::string::npos);
  const fs::path path = fs::temp_directory_path() / ("posewatch_rules_bad_" + std::to_string(::getpid()) + ".json");
  ASSERT_TRUE(base::WriteFileAtomically(path.string(), "{not json").ok());
  auto corrupt = ReadRejectRules(path.string());
  fs::remove(path);
  EXPECT_EQ(corrupt.status().code(), base::StatusCode::kDataLoss);
  EXPECT_NE(corrupt.status().message().find(path.string()), std::string::npos);
  EXPECT_EQ(ReadRejectRules("/nonexistent/rules.json").status().code(), base::StatusCode::kNotFound);
}

// Outside JSON through base::ReadJsonFile: nesting that would crash a later dump(), a file beyond the cap, values
// quoted in bounded size, and an empty rules list that is valid but said out loud.
TEST(RejectRules, HostileFilesAreRefusedWithBoundedMessagesAndAnEmptyListIsAWarning) {
  const std::string dir = (fs::temp_directory_path() / ("posewatch_rules_hostile_" + std::to_string(::getpid()))).string();
  fs::create_directories(dir);
  const std::string deep = dir + "/deep.json", big = dir + "/big.json", longv = dir + "/long.json",
                    empty = dir + "/empty.json";
  const std::string head = std::string("{\"schema\": \"") + kRejectRulesSchema + "\", \"rules\": ";
  ASSERT_TRUE(base::WriteFileAtomically(deep, head + std::string(1000000, '[') + std::string(1000000, ']') + "}").ok());
  ASSERT_TRUE(base::WriteFileAtomically(big, head + "[]" + std::string(kMaxRejectRulesBytes, ' ') + "}").ok());
  ASSERT_TRUE(base::WriteFileAtomically(
      longv, head + "[{\"monitor\": \"canny\", \"max_badness\": \"" + std::string(1 << 20, 'h') + "\"}]}").ok());
  ASSERT_TRUE(base::WriteFileAtomically(empty, head + "[]}").ok());
  const auto d = ReadRejectRules(deep);
  EXPECT_EQ(d.status().code(), base::StatusCode::kDataLoss);
  EXPECT_NE(d.status().message().find(deep + ": JSON nested deeper than"), std::string::npos) << d.status().message();
  const auto b = ReadRejectRules(big);
  EXPECT_EQ(b.status().code(), base::StatusCode::kOutOfRange);
  EXPECT_NE(b.status().message().find(big), std::string::npos) << b.status().message();
  const auto l = ReadRejectRules(longv);
  EXPECT_EQ(l.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(l.status().message().find("rules[0].max_badness"), std::string::npos) << l.status().message().substr(0, 300);
  EXPECT_LT(l.status().message().size(), 4096u);
  std::vector<std::string> warnings;
  base::SetLogSink([&](base::LogLevel level, const std::string& m) {
    if (level == base::LogLevel::kWarning) warnings.push_back(m);
  });
  const auto e = ReadRejectRules(empty);
  base::SetLogSink(nullptr);
  ASSERT_TRUE(e.ok()) << e.status().ToString();
  EXPECT_TRUE(e->empty());
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_NE(warnings[0].find(empty + ": holds no rules"), std::string::npos) << warnings[0];
  fs::remove_all(dir);
}

TEST(MonitorSuiteOptions, RuleForAMonitorNotRunningListsTheRunningOnes) {
  MonitorSuite::Options o;
  o.body_model = SquareModel();
  o.monitors = {"canny", "time"};
  RejectRule r = HeightRule(0, INFINITY, 0.5);
  r.monitor = std::string("atom\0", 5) + std::string(100000, 'x');
  o.reject = {r};
  const base::Status s = o.Validate();
  EXPECT_EQ(s.code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("'atom\\x00xx"), std::string::npos) << s.message().substr(0, 300);
  EXPECT_NE(s.message().find("(running: canny, time)"), std::string::npos) << s.message().substr(0, 300);
  EXPECT_LT(s.message().size(), 4096u);
}

TEST(MonitorSuiteOptions, RejectRuleThresholdMayBeInfiniteButNotNaN) {
  MonitorSuite::Options o;
  o.body_model = SquareModel();
  o.monitors = {"canny"};
  o.reject = {HeightRule(0, INFINITY, -INFINITY)};
  EXPECT_TRUE(o.Validate().ok());
  o.reject[0].max_badness = NAN;
  EXPECT_EQ(o.Validate().code(), base::StatusCode::kInvalidArgument);
  o.reject[0].max_badness = 1.0;
  o.reject[0].bin.min_px = 10;
  o.reject[0].bin.max_px = 5;
  EXPECT_NE(o.Validate().message().find("reject[0]"), std::string::npos) << o.Validate().message();
}

}  // namespace
}  // namespace posewatch::monitors
