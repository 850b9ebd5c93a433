// BuildSuite: a suite from names and files, every check once, errors in the front end's own spelling.
#include "posewatch/monitors/suite_spec.h"

#include <gtest/gtest.h>

#include <cmath>

#include "posewatch/monitors/registry.h"

namespace posewatch::monitors {
namespace {

// A learned-monitor stand-in registered as "atom": its name is the model path's stem, so that renaming shows, and
// it claims to read the estimator's features when the path says so.
class FakeLearnedMonitor : public Monitor {
 public:
  FakeLearnedMonitor(std::string name, bool features) : name_(std::move(name)), features_(features) {}
  std::string name() const override { return name_; }
  MonitorOutput Evaluate(const PreparedFrame&, StreamState*) const noexcept override {
    MonitorOutput o;
    o.monitor = name_;
    o.valid = true;
    o.badness = 1.0;
    return o;
  }
  bool reads_estimator_features() const override { return features_; }

 private:
  std::string name_;
  bool features_;
};

void RegisterFakeAtom() {
  RegisterMonitorFactory("atom", [](const FactoryArgs& a) -> base::StatusOr<std::shared_ptr<const Monitor>> {
    if (a.model_path == "missing.pt") return base::NotFoundError("missing.pt: no such file");
    return std::shared_ptr<const Monitor>(
        std::make_shared<FakeLearnedMonitor>("probe", a.model_path.find("features") != std::string::npos));
  });
}

std::shared_ptr<const body::BodyModel> Builtin() {
  return std::shared_ptr<const body::BodyModel>(&body::BodyModel::Builtin(), [](const body::BodyModel*) {});
}

SuiteSpec Spec(std::vector<std::string> monitors) {
  SuiteSpec s;
  s.monitors = std::move(monitors);
  s.body_model = Builtin();
  return s;
}

TEST(SuiteSpec, DefaultsBuildThePapersClassicalMonitors) {
  SuiteSpec defaults;
  defaults.body_model = Builtin();
  auto suite = BuildSuite(defaults);
  ASSERT_TRUE(suite.ok()) << suite.status().ToString();
  EXPECT_EQ(suite->monitor_names(), (std::vector<std::string>{"feature", "canny", "time"}));
}

TEST(SuiteSpec, FeatureLevelsReachFeatureMAndAreChecked) {
  SuiteSpec spec = Spec({"feature"});
  EXPECT_EQ(spec.feature_orb_levels, FeatureMonitor::Options{}.orb_levels);
  spec.feature_orb_levels = 3;
  auto suite = BuildSuite(spec);
  ASSERT_TRUE(suite.ok()) << suite.status().ToString();
  EXPECT_EQ(suite->options().feature.orb_levels, 3);
  spec.feature_orb_levels = 0;
  auto bad = BuildSuite(spec);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("orb_levels"), std::string::npos) << bad.status().message();
}

TEST(SuiteSpec, ErrorsSpellTheFieldsAsTheFrontEndDoes) {
  SuiteSpec python = Spec({"canny", "canny"});
  auto e = BuildSuite(python);
  ASSERT_FALSE(e.ok());
  EXPECT_EQ(e.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(e.status().message(), "monitors: 'canny' is listed twice");
  SuiteSpec cli = python;
  cli.names = SuiteSpecNames::CommandLine();
  EXPECT_EQ(BuildSuite(cli).status().message(), "--monitors: 'canny' is listed twice");

  cli.monitors = {"atom"};
  EXPECT_EQ(BuildSuite(cli).status().message(), "--monitors: 'atom' needs --atom FILE");
  cli.monitors = {"seg"};
  EXPECT_EQ(BuildSuite(cli).status().message(), "--monitors: 'seg' needs --seg-masks PATH or --seg-model FILE");
  SuiteSpec py_seg = Spec({"seg"});
  EXPECT_EQ(BuildSuite(py_seg).status().message(), "monitors: 'seg' needs seg_masks=PATH or seg_model=FILE");
  py_seg.seg_masks = "masks/";
  py_seg.seg_model = "seg.pt";
  EXPECT_EQ(BuildSuite(py_seg).status().message(), "seg_masks, seg_model: give one of them, not both");
  EXPECT_FALSE(BuildSuite(Spec({})).ok());
}

TEST(SuiteSpec, LearnedMonitorsRunRenamedAndTheirNamesMustBeFree) {
  RegisterFakeAtom();
  SuiteSpec s = Spec({"canny"});
  s.atoms = {{"pA", "a.pt"}, {"pB", "b.pt"}};
  auto suite = BuildSuite(s);
  ASSERT_TRUE(suite.ok()) << suite.status().ToString();
  EXPECT_EQ(suite->monitor_names(), (std::vector<std::string>{"canny", "pA", "pB"}));

  s.atoms = {{"pA", "a.pt"}, {"pA", "b.pt"}};
  auto twice = BuildSuite(s);
  ASSERT_FALSE(twice.ok());
  EXPECT_NE(twice.status().message().find("monitor name 'pA' is already used"), std::string::npos);
  s.atoms = {{"canny", "a.pt"}};
  EXPECT_FALSE(BuildSuite(s).ok());  // a built-in monitor's name
  s.atoms = {{"pA", ""}};
  EXPECT_NE(BuildSuite(s).status().message().find("expected a model file"), std::string::npos);
}

TEST(SuiteSpec, AFactoryErrorKeepsItsCodeAndNamesTheEntry) {
  RegisterFakeAtom();
  SuiteSpec s = Spec({"canny"});
  s.names = SuiteSpecNames::CommandLine();
  s.atoms = {{"atom", "missing.pt"}};
  auto e = BuildSuite(s);
  ASSERT_FALSE(e.ok());
  EXPECT_EQ(e.status().code(), base::StatusCode::kNotFound);
  EXPECT_NE(e.status().message().find("--atom 'atom=missing.pt'"), std::string::npos) << e.status().message();
  EXPECT_NE(e.status().message().find("no such file"), std::string::npos);
}

TEST(SuiteSpec, EmaWrapsARunningLearnedMonitorOnly) {
  RegisterFakeAtom();
  SuiteSpec s = Spec({"canny"});
  s.atoms = {{"pA", "a.pt"}};
  s.ema = {{"pA", 0.5}};
  auto suite = BuildSuite(s);
  ASSERT_TRUE(suite.ok()) << suite.status().ToString();
  EXPECT_EQ(suite->monitor_names(), (std::vector<std::string>{"canny", "pA", "pA_ema"}));
  s.ema = {{"canny", std::nan("")}};
  auto e = BuildSuite(s);
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.status().message().find("'canny' is not a running atom monitor"), std::string::npos)
      << e.status().message();
  s.ema = {{"pA", 2.0}};  // alpha outside (0, 1]
  EXPECT_FALSE(BuildSuite(s).ok());
}

TEST(SuiteSpec, WhetherTheEstimatorsFeaturesAreReadSurvivesRenamingAndAveraging) {
  RegisterFakeAtom();
  SuiteSpec s = Spec({"canny"});
  s.atoms = {{"white", "features.pt"}};
  s.ema = {{"white", std::nan("")}};
  auto suite = BuildSuite(s);
  ASSERT_TRUE(suite.ok());
  int reading = 0;
  for (const auto& m : suite->monitors()) reading += m->reads_estimator_features();
  EXPECT_EQ(reading, 2);  // the renamed probe and its average; CannyM reads none
  s.atoms = {{"black", "outputs.pt"}};
  s.ema.clear();
  auto black = BuildSuite(s);
  ASSERT_TRUE(black.ok());
  for (const auto& m : black->monitors()) EXPECT_FALSE(m->reads_estimator_features()) << m->name();
}

TEST(SuiteSpec, RulesOfAMonitorThatDoesNotRunNameTheirSource) {
  SuiteSpec s = Spec({"canny"});
  s.names = SuiteSpecNames::CommandLine();
  RejectRule r;
  r.monitor = "feature";
  r.max_badness = 1.0;
  s.reject = {r};
  s.reject_source = "rules.json";
  auto e = BuildSuite(s);
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.status().message().find("--reject rules.json"), std::string::npos) << e.status().message();
}

TEST(SuiteSpec, FlagsParseIntoEntries) {
  auto a = ParseAtomSpec("model.pt");
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(a->name, "atom");
  EXPECT_EQ(a->path, "model.pt");
  a = ParseAtomSpec("probe=out/p.pt");
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(a->name, "probe");
  EXPECT_EQ(a->path, "out/p.pt");
  EXPECT_EQ(ParseAtomSpec("probe=", "--atom").status().message(), "--atom 'probe=': expected FILE or NAME=FILE");
  auto e = ParseEmaSpec("probe=0.25");
  ASSERT_TRUE(e.ok());
  EXPECT_EQ(e->name, "probe");
  EXPECT_DOUBLE_EQ(e->alpha, 0.25);
  e = ParseEmaSpec("probe");
  ASSERT_TRUE(e.ok());
  EXPECT_TRUE(std::isnan(e->alpha));
  EXPECT_FALSE(ParseEmaSpec("probe=fast").ok());
  EXPECT_FALSE(ParseEmaSpec("=0.5").ok());
}

}  // namespace
}  // namespace posewatch::monitors
