// End to end on a tiny generated split: synth -> score -> study -> report, and the page checked in a real browser.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "posewatch/base/file.h"
#include "posewatch/data/dataset.h"
#include "posewatch/io/csv.h"
#include "posewatch/monitors/score.h"
#include "posewatch/monitors/suite.h"
#include "posewatch/pipeline/naming.h"
#include "posewatch/pipeline/study.h"
#include "posewatch/synth/generate.h"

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
      auto table = monitors::ScoreDataset(*ds, *suite);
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

}  // namespace
}  // namespace posewatch::pipeline
