// End to end on a tiny generated split: synth -> score -> study -> report, and the page checked in a real browser.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <array>
#include <cfloat>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "posewatch/base/file.h"
#include "posewatch/data/dataset.h"
#include "posewatch/io/csv.h"
#include "posewatch/pipeline/score_dataset.h"
#include "posewatch/monitors/suite.h"
#include "posewatch/pipeline/calibrate.h"
#include "posewatch/pipeline/calibration.h"
#include "posewatch/pipeline/naming.h"
#include "posewatch/pipeline/study.h"
#include "posewatch/synth/generate.h"
#include "testing/cli_runner.h"

namespace posewatch::pipeline {
namespace {
namespace fs = std::filesystem;

std::string TempDir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("posewatch_pipeline_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

// A small split plus its score CSV, made once for all tests of this file.
struct Fixture {
  std::string root;
  std::string studio, street;
  std::string studio_scores, street_scores;
};

const Fixture& GetFixture() {
  static const Fixture f = [] {
    Fixture x;
    x.root = TempDir("fixture");
    for (int d = 0; d < 2; ++d) {
      synth::SynthOptions o;
      o.domain = d == 0 ? synth::Domain::kStudio : synth::Domain::kStreet;
      o.sequences = d == 0 ? 10 : 4;
      o.frames = 6;
      o.seed = 7 + d;
      o.backgrounds.force_procedural = true;
      o.image_width = 320;
      o.image_height = 240;
      const std::string dir = x.root + (d == 0 ? "/studio" : "/street");
      auto summary = synth::GenerateSplit(o, dir);
      if (!summary.ok()) throw std::runtime_error(summary.status().ToString());
      auto ds = data::Dataset::Open(dir);
      if (!ds.ok()) throw std::runtime_error(ds.status().ToString());
      monitors::MonitorSuite::Options so;
      so.body_model = ds->body_model_ptr();
      so.monitors = {"feature", "canny", "time"};
      auto suite = monitors::MonitorSuite::Create(so);
      if (!suite.ok()) throw std::runtime_error(suite.status().ToString());
      auto table = pipeline::ScoreDataset(*ds, *suite);
      if (!table.ok()) throw std::runtime_error(table.status().ToString());
      const std::string scores = x.root + (d == 0 ? "/scores_studio.csv" : "/scores_street.csv");
      if (!table->WriteCsv(scores).ok()) throw std::runtime_error("write scores");
      (d == 0 ? x.studio : x.street) = dir;
      (d == 0 ? x.studio_scores : x.street_scores) = scores;
    }
    return x;
  }();
  return f;
}

StudyOptions SmallOptions(const std::string& out) {
  StudyOptions o;
  o.out_dir = out;
  o.evaluate.bootstrap_replicates = 50;
  o.tables = PaperTableLayout({"feature", "canny", "time"});
  o.gallery_size = 4;
  o.gallery_monitor = "canny";
  o.run_info = {{"data", "pipeline_test fixture"}};
  return o;
}

int Count(const std::string& text, const std::string& needle) {
  int n = 0;
  for (size_t p = text.find(needle); p != std::string::npos; p = text.find(needle, p + 1)) ++n;
  return n;
}

TEST(Study, WritesResultsTablesCsvsAndReportForTwoDatasets) {
  const Fixture& f = GetFixture();
  const std::string out = TempDir("study");
  auto r = RunStudy({{f.studio, {f.studio_scores}, ""}, {f.street, {f.street_scores}, ""}}, SmallOptions(out));
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_TRUE(fs::exists(out + "/results.json"));
  EXPECT_TRUE(fs::exists(out + "/tables.md"));
  EXPECT_TRUE(fs::exists(out + "/per_sample_studio.csv"));
  EXPECT_TRUE(fs::exists(out + "/per_sample_street.csv"));
  ASSERT_EQ(r->results.datasets.size(), 2u);
  // studio is in-distribution: only its test split (about 40 %) is evaluated; street entirely.
  EXPECT_LT(r->results.datasets[0].num_samples, 60);
  EXPECT_GT(r->results.datasets[0].num_samples, 10);
  EXPECT_EQ(r->results.datasets[1].num_samples, 24);
  EXPECT_NE(r->tables_markdown.find("CannyM"), std::string::npos);
  auto back = eval::EvaluationResults::ReadJson(out + "/results.json");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->datasets.size(), 2u);
}

TEST(Study, RejectsAScoreFileOfAnotherDataset) {
  const Fixture& f = GetFixture();
  auto r = RunStudy({{f.studio, {f.street_scores}, ""}}, SmallOptions(TempDir("mismatch")));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("rows"), std::string::npos) << r.status().message();
}

TEST(Study, RejectsAMonitorPresentInTwoScoreFiles) {
  const Fixture& f = GetFixture();
  auto r = RunStudy({{f.studio, {f.studio_scores, f.studio_scores}, ""}}, SmallOptions(TempDir("dup")));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), base::StatusCode::kInvalidArgument);
}

// Runs a shell command and returns its stdout.
std::string Capture(const std::string& cmd, int* code) {
  FILE* pipe = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf{};
  while (size_t n = fread(buf.data(), 1, buf.size(), pipe)) out.append(buf.data(), n);
  const int status = pclose(pipe);
  *code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return out;
}

TEST(Report, LoadsInHeadlessChromiumWithEveryFigureAndImage) {
  int code = 0;
  Capture("command -v chromium >/dev/null 2>&1", &code);
  ASSERT_EQ(code, 0) << "chromium is not installed; scripts/install-deps.sh installs it";
  const Fixture& f = GetFixture();
  const std::string out = TempDir("browser");
  auto r = RunStudy({{f.studio, {f.studio_scores}, ""}, {f.street, {f.street_scores}, ""}}, SmallOptions(out));
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_FALSE(r->report_path.empty());
  auto html = base::ReadFileToString(r->report_path);
  ASSERT_TRUE(html.ok());
  const int svg_in_file = Count(*html, "<svg");
  const int img_in_file = Count(*html, "<img");
  EXPECT_GE(svg_in_file, 8) << "risk-coverage, sparsification and histogram figures expected";
  EXPECT_GE(img_in_file, 8) << "two galleries per dataset expected";
  // Every referenced thumbnail exists and decodes.
  const std::regex src_re("<img[^>]*src=\"([^\"]+)\"");
  int decoded = 0;
  for (std::sregex_iterator it(html->begin(), html->end(), src_re), end; it != end; ++it) {
    const std::string p = out + "/" + (*it)[1].str();
    cv::Mat m = cv::imread(p);
    EXPECT_FALSE(m.empty()) << p;
    decoded += !m.empty();
  }
  EXPECT_EQ(decoded, img_in_file);

  // The browser's DOM after load: the same figures, and every image loaded (naturalWidth > 0). A one-line
  // script injected into a copy of the page records broken images in the DOM (the report itself has no JS).
  std::string probe = *html;
  const std::string script =
      "<script>window.addEventListener('load',function(){var b=0;for(var i of document.images){"
      "if(!i.complete||i.naturalWidth===0)b++;}document.body.setAttribute('data-broken-images',b);"
      "document.body.setAttribute('data-svg-count',document.querySelectorAll('svg').length);});</script>";
  const size_t body_end = probe.rfind("</body>");
  ASSERT_NE(body_end, std::string::npos);
  probe.insert(body_end, script);
  const std::string probe_path = out + "/probe.html";
  ASSERT_TRUE(base::WriteFileAtomically(probe_path, probe).ok());
  const std::string chrome = "timeout 120 chromium --headless=new --no-sandbox --disable-gpu --no-first-run "
                             "--disable-dev-shm-usage --user-data-dir=" + out + "/chrome-profile ";
  const std::string dom =
      Capture(chrome + "--virtual-time-budget=10000 --dump-dom file://" + probe_path + " 2>/dev/null", &code);
  ASSERT_EQ(code, 0) << "chromium failed to load the report";
  std::smatch m;
  ASSERT_TRUE(std::regex_search(dom, m, std::regex("data-broken-images=\"(\\d+)\""))) << dom.substr(0, 500);
  EXPECT_EQ(m[1].str(), "0") << "images that did not load in the browser";
  ASSERT_TRUE(std::regex_search(dom, m, std::regex("data-svg-count=\"(\\d+)\"")));
  EXPECT_EQ(std::stoi(m[1].str()), svg_in_file);

  // A screenshot of the real page is not blank.
  const std::string shot = out + "/screenshot.png";
  Capture(chrome + "--window-size=1200,1600 --screenshot=" + shot + " file://" + r->report_path + " 2>/dev/null",
          &code);
  cv::Mat png = cv::imread(shot, cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(png.empty()) << "no screenshot written";
  cv::Scalar mean, stddev;
  cv::meanStdDev(png, mean, stddev);
  EXPECT_GT(stddev[0], 5.0) << "the rendered page is blank";
}

TEST(FailureSpec, ParsesLossComparisonsAndNamesTheTextOnErrors) {
  auto m = FailureSpec::Parse("mpjpe_mm>150");
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_EQ(m->loss, eval::LossKind::kMpjpe);
  EXPECT_DOUBLE_EQ(m->threshold, 150.0);
  EXPECT_EQ(m->Describe(), "mpjpe_mm > 150");
  auto iou = FailureSpec::Parse("mask_iou < 0.5");
  ASSERT_TRUE(iou.ok()) << iou.status().ToString();
  EXPECT_EQ(iou->loss, eval::LossKind::kMaskIoU);
  for (const char* bad : {"mpjpe_mm", "mpjpe_mm<150", "mask_iou>0.5", "bogus>1", "mpjpe_mm>x", "mpjpe_mm>inf"}) {
    auto r = FailureSpec::Parse(bad);
    ASSERT_FALSE(r.ok()) << bad;
    EXPECT_EQ(r.status().code(), base::StatusCode::kInvalidArgument) << bad;
    EXPECT_NE(r.status().message().find(bad), std::string::npos) << r.status().message();
  }
}

TEST(BinSpec, ParsesHeightEdgesAndRejectsBadOnes) {
  auto def = BinSpec::Parse("height");
  ASSERT_TRUE(def.ok());
  EXPECT_EQ(def->num_bins(), 3);
  EXPECT_EQ(def->Label(0), "box height [0, 80) px");
  EXPECT_EQ(def->BinOf(79.9, 0), 0);
  EXPECT_EQ(def->BinOf(80.0, 0), 1);
  EXPECT_EQ(def->BinOf(1e6, 0), 2);
  EXPECT_EQ(def->BinOf(NAN, 0), -1);
  auto two = BinSpec::Parse("height:10,100");
  ASSERT_TRUE(two.ok());
  EXPECT_EQ(two->num_bins(), 1);
  EXPECT_EQ(two->BinOf(5.0, 0), -1);   // below the first edge: in no bin
  EXPECT_EQ(two->BinOf(100.0, 0), -1);  // half-open
  EXPECT_EQ(BinSpec::Parse("none")->num_bins(), 1);
  for (const char* bad : {"height:80", "height:0,150,80", "height:-1,5", "height:0,a", "width:0,1"}) {
    auto r = BinSpec::Parse(bad);
    ASSERT_FALSE(r.ok()) << bad;
    EXPECT_EQ(r.status().code(), base::StatusCode::kInvalidArgument) << bad;
  }
}

using posewatch::testing::CliFails;
using posewatch::testing::CliResult;
CliResult RunCli(const std::string& args) { return posewatch::testing::RunCli(args, /*quiet=*/false); }

// calibrate writes rules; score --reject applies exactly those thresholds online.
TEST(CalibrateCommand, FailureRecallRulesAreTheThresholdsScoreRejectApplies) {
  const Fixture& f = GetFixture();
  const std::string out = TempDir("calibrate");
  // Every frame a failure (MPJPE > 0): failure recall at epsilon 0.5, unit frame, on the 24 test-split frames
  // (the fixture's validation split is one sequence) has the known answer k = floor(0.5 · 25) = 12: accept iff
  // canny badness < the 12th smallest. Bins: [0, 1e5) holds every frame, [1e5, inf) none (fallback).
  const std::string rules = out + "/rules.json";
  CliResult cal = RunCli("calibrate --data " + f.studio + " --scores " + f.studio_scores +
                         " --monitor canny --failure 'mpjpe_mm>0' --epsilon 0.5 --unit frame --split test"
                         " --bins height:0,100000,inf --out " + rules);
  ASSERT_EQ(cal.code, 0) << cal.out;
  EXPECT_NE(cal.out.find("reject if canny badness >"), std::string::npos) << cal.out;
  EXPECT_NE(cal.out.find("FALLBACK: reject all"), std::string::npos) << cal.out;
  auto text = base::ReadFileToString(rules);
  ASSERT_TRUE(text.ok());
  const nlohmann::json j = nlohmann::json::parse(*text);
  EXPECT_EQ(j["schema"], "posewatch.reject_rules/1");
  ASSERT_EQ(j["rules"].size(), 2u);
  const nlohmann::json& c = j["calibration"];
  EXPECT_EQ(c["method"], "failure_recall");
  EXPECT_EQ(c["unit"], "frame");
  EXPECT_EQ(c["split"], "test");
  ASSERT_EQ(c["per_bin"].size(), 2u);
  EXPECT_EQ(c["per_bin"][0]["num_calibration_samples"], 24);
  EXPECT_EQ(c["per_bin"][0]["num_calibration_failures"], 24);
  EXPECT_FALSE(c["per_bin"][0]["fallback"].get<bool>());
  EXPECT_NEAR(c["per_bin"][0]["expected_coverage"].get<double>(), 11.0 / 24.0, 1e-12);
  EXPECT_TRUE(c["per_bin"][1]["fallback"].get<bool>());
  EXPECT_EQ(c["per_bin"][1]["fallback_reason"], "no calibration sample in this bin");
  EXPECT_NE(c["per_bin"][1]["guarantee"].get<std::string>().find("no calibration sample in this bin"),
            std::string::npos)
      << c["per_bin"][1]["guarantee"];
  EXPECT_NE(cal.out.find("expected coverage n/a"), std::string::npos) << cal.out;
  EXPECT_EQ(j["rules"][1]["max_badness"], "-inf");
  const double max_badness = j["rules"][0]["max_badness"].get<double>();
  const std::string guarantee = j["rules"][0]["guarantee"].get<std::string>();
  EXPECT_NE(guarantee.find("mpjpe_mm > 0 is a failure"), std::string::npos) << guarantee;
  EXPECT_NE(guarantee.find("24 calibration failures"), std::string::npos) << guarantee;

  // Online: the same thresholds, the guarantee in the reason.
  const std::string scored = out + "/scored.csv";
  CliResult sc = RunCli("score --data " + f.studio + " --monitors canny --reject " + rules + " --out " + scored);
  ASSERT_EQ(sc.code, 0) << sc.out;
  auto csv = io::ReadCsv(scored);
  ASSERT_TRUE(csv.ok()) << csv.status().ToString();
  ASSERT_GE(csv->num_columns(), 2);
  EXPECT_EQ(csv->columns()[static_cast<size_t>(csv->num_columns() - 2)], "decision");
  EXPECT_EQ(csv->columns().back(), "decision_reason");
  auto decision = csv->GetColumn("decision");
  auto reason = csv->GetColumn("decision_reason");
  auto badness = csv->GetColumnDouble("canny_badness");
  auto valid = csv->GetColumnDouble("canny_valid");
  ASSERT_TRUE(decision.ok() && reason.ok() && badness.ok() && valid.ok());
  auto ds = data::Dataset::Open(f.studio);
  ASSERT_TRUE(ds.ok());
  const std::vector<data::Split> split = data::SplitBySequence(*ds);
  // The scores CSV keeps 9 significant digits and calibrate reads it; the rule it writes is widened to the
  // rounding boundary, so online (full doubles) exactly the frames whose CSV badness passes are accepted.
  int accepted = 0, test_accepted = 0, test_n = 0;
  for (size_t i = 0; i < decision->size(); ++i) {
    const bool accept = (*valid)[i] != 0 && (*badness)[i] <= max_badness;
    accepted += accept;
    if (split[i] == data::Split::kTest) {
      ++test_n;
      test_accepted += accept;
    }
    EXPECT_EQ((*decision)[i], accept ? "accept" : "reject") << i << " badness " << (*badness)[i];
    EXPECT_NE((*reason)[i].find(accept ? guarantee : "canny"), std::string::npos) << (*reason)[i];
  }
  EXPECT_EQ(test_n, 24);
  EXPECT_EQ(test_accepted, 11);  // the calibration split: exactly the conformal quantile's share
  EXPECT_GT(accepted, 0);
  EXPECT_LT(accepted, static_cast<int>(decision->size()));
}

TEST(CalibrateCommand, SelectiveRiskWithoutFailuresCertifiesAcceptingEveryJudgedOutput) {
  const Fixture& f = GetFixture();
  const std::string out = TempDir("calibrate_risk");
  // No failure at all (MPJPE > 1e9): the binomial p-value of accepting all 24 frames is 0.9^24 = 0.08 <= delta.
  CliResult cal = RunCli("calibrate --data " + f.studio + " --scores " + f.studio_scores +
                         " --monitor feature,canny --failure 'mpjpe_mm>1e9' --alpha 0.1 --delta 0.1 --unit frame"
                         " --split test --out " + out + "/rules.json");
  ASSERT_EQ(cal.code, 0) << cal.out;
  auto text = base::ReadFileToString(out + "/rules.json");
  ASSERT_TRUE(text.ok());
  const nlohmann::json j = nlohmann::json::parse(*text);
  EXPECT_EQ(j["calibration"]["method"], "selective_risk");
  EXPECT_NE(j["calibration"]["combination"].get<std::string>().find("joint"), std::string::npos);
  ASSERT_EQ(j["rules"].size(), 2u);  // one per monitor of the joint rule
  EXPECT_NEAR(j["calibration"]["per_bin"][0]["p_value"].get<double>(), std::pow(0.9, 24), 1e-9);
  for (int r = 0; r < 2; ++r) {  // the most permissive finite rule: every judged output passes
    ASSERT_TRUE(j["rules"][r]["max_badness"].is_number()) << j["rules"][r];
    EXPECT_EQ(j["rules"][r]["max_badness"].get<double>(), DBL_MAX);
    EXPECT_TRUE(j["rules"][r]["reject_if_invalid"].get<bool>());
  }
}

TEST(CalibrateCommand, DefaultSplitIsTheValidationSplit) {
  // The fixture's validation split is one sequence of 6 frames; all failures: k = floor(0.5 · 7) = 3.
  const Fixture& f = GetFixture();
  const std::string rules = TempDir("calibrate_default") + "/rules.json";
  CliResult cal = RunCli("calibrate --data " + f.studio + " --scores " + f.studio_scores +
                         " --monitor canny --failure 'mpjpe_mm>0' --epsilon 0.5 --unit frame --out " + rules);
  ASSERT_EQ(cal.code, 0) << cal.out;
  EXPECT_NE(cal.out.find("on validation (6 samples)"), std::string::npos) << cal.out;
  auto text = base::ReadFileToString(rules);
  ASSERT_TRUE(text.ok());
  const nlohmann::json j = nlohmann::json::parse(*text);
  EXPECT_EQ(j["calibration"]["split"], "validation");
  EXPECT_EQ(j["calibration"]["per_bin"][0]["num_calibration_samples"], 6);
  EXPECT_NEAR(j["calibration"]["per_bin"][0]["expected_coverage"].get<double>(), 2.0 / 6.0, 1e-12);
}

TEST(CalibrateCommand, SplitAllCalibratesOnEverySampleOfADedicatedDataset) {
  // All frames failures: k = floor(0.5 (n + 1)) over all n samples, so the coverage is (k - 1) / n.
  const Fixture& f = GetFixture();
  auto ds = data::Dataset::Open(f.studio);
  ASSERT_TRUE(ds.ok());
  const int64_t n = ds->size();
  const std::string rules = TempDir("calibrate_all") + "/rules.json";
  CliResult cal = RunCli("calibrate --data " + f.studio + " --scores " + f.studio_scores +
                         " --monitor canny --failure 'mpjpe_mm>0' --epsilon 0.5 --unit frame --split all --out " +
                         rules);
  ASSERT_EQ(cal.code, 0) << cal.out;
  auto text = base::ReadFileToString(rules);
  ASSERT_TRUE(text.ok());
  const nlohmann::json j = nlohmann::json::parse(*text);
  EXPECT_EQ(j["calibration"]["split"], "all");
  EXPECT_EQ(j["calibration"]["grid_split"], "none");
  EXPECT_EQ(j["calibration"]["per_bin"][0]["num_calibration_samples"], n);
  const int64_t k = (n + 1) / 2;
  EXPECT_NEAR(j["calibration"]["per_bin"][0]["expected_coverage"].get<double>(),
              static_cast<double>(k - 1) / static_cast<double>(n), 1e-12);
  // A rule that needs a reference the whole dataset does not leave is refused, naming the flag.
  EXPECT_TRUE(CliFails("calibrate --data " + f.studio + " --scores " + f.studio_scores +
                           " --monitor canny --failure 'mpjpe_mm>0' --alpha 0.1 --split all --out " + rules,
                       1, "--split all"));
  EXPECT_TRUE(CliFails("calibrate --data " + f.studio + " --scores " + f.studio_scores +
                           " --monitor canny,feature --failure 'mpjpe_mm>0' --epsilon 0.1 --split all --out " + rules,
                       1, "--split all"));
}

// The library call behind the command: the same known answer as the command's failure-recall test, without a
// file, and the calibration block of ToJson().
TEST(Calibrate, TheLibraryCallGivesTheConformalQuantileAndWritesNothingWithoutOut) {
  const Fixture& f = GetFixture();
  CalibrateRequest q;
  q.data = {f.studio};
  q.scores = {{f.studio_scores}};
  q.monitors = {"canny"};
  q.failure = "mpjpe_mm>0";
  q.epsilon = 0.5;
  q.unit = "frame";
  q.split = "test";
  auto r = Calibrate(q);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->num_calibration_samples, 24);
  ASSERT_EQ(r->rules.size(), 1u);
  EXPECT_EQ(r->rules[0].monitor, "canny");
  ASSERT_EQ(r->rule.bins.size(), 1u);
  EXPECT_NEAR(r->rule.bins[0].coverage, 11.0 / 24.0, 1e-12);  // accept iff below the 12th smallest of 24
  const nlohmann::json c = r->ToJson();
  EXPECT_EQ(c["method"], "failure_recall");
  EXPECT_EQ(c["split"], "test");
  EXPECT_EQ(c["per_bin"][0]["num_calibration_samples"], 24);
  EXPECT_EQ(c["per_bin"][0]["max_badness"]["canny"].get<double>(), r->rules[0].max_badness);
  ASSERT_EQ(c["sources"].size(), 1u);
  EXPECT_EQ(c["sources"][0]["calibration_samples"], 24);
  EXPECT_NE(r->Summary().find("calibrated canny on test (24 samples)"), std::string::npos) << r->Summary();
}

TEST(Calibrate, ARequestWithoutAMethodOrWithAScoreFilePerDatasetMissingIsRefusedNamingTheFlag) {
  const Fixture& f = GetFixture();
  CalibrateRequest q;
  q.data = {f.studio, f.street};
  q.scores = {{f.studio_scores}};
  q.monitors = {"canny"};
  q.epsilon = 0.1;
  auto r = Calibrate(q);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(r.status().message(), "--scores: expected one argument per --data (2), found 1");
  q.scores.push_back({f.street_scores});
  q.epsilon = std::nan("");
  r = Calibrate(q);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("--epsilon"), std::string::npos) << r.status().message();
}

TEST(Calibrate, RequestDefaultsAreTheConformalOptionsDefaults) {
  const CalibrateRequest q;
  const eval::ConformalOptions co;
  EXPECT_EQ(q.delta, co.delta);
  EXPECT_EQ(q.seed, co.seed);
  EXPECT_EQ(q.unit, eval::ToString(co.unit));
  EXPECT_EQ(q.grid_points, eval::RuleOptions{}.grid_points);
  auto failure = FailureSpec::Parse(q.failure);
  ASSERT_TRUE(failure.ok());
  EXPECT_EQ(failure->loss, FailureSpec{}.loss);
  EXPECT_EQ(failure->threshold, FailureSpec{}.threshold);
}

TEST(CalibrateCommand, BadFlagsExitWithAnErrorNamingTheFlag) {
  const Fixture& f = GetFixture();
  const std::string base = "calibrate --data " + f.studio + " --scores " + f.studio_scores + " --out " +
                           TempDir("calibrate_bad") + "/r.json";
  EXPECT_EQ(RunCli(base + " --monitor canny --epsilon 0.1 --alpha 0.05").code, 2);  // mutually exclusive
  EXPECT_TRUE(CliFails(base + " --monitor canny", 1, "--epsilon"));
  EXPECT_TRUE(CliFails(base + " --monitor canny --epsilon 0.1 --failure 'mpjpe_mm<150'", 1, "--failure"));
  EXPECT_TRUE(CliFails(base + " --monitor canny --alpha 0.05 --grid-split validation", 1, "--grid-split"));
  EXPECT_TRUE(CliFails(base + " --monitor bogus --epsilon 0.1", 1, "bogus"));
  EXPECT_TRUE(CliFails(base + " --monitor canny --epsilon 0.1 --bins height:5", 1, "--bins"));
}

}  // namespace
}  // namespace posewatch::pipeline
