// Tests of the report module: SVG well-formedness and content counts, nice ticks, escaping, the HTML builder's
// structure, validation and atomic writing.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "testing/temp_dir.h"
#include "posewatch/base/file.h"
#include "posewatch/base/rng.h"
#include "posewatch/eval/evaluate.h"
#include "posewatch/eval/results.h"
#include "posewatch/report/evaluation_report.h"
#include "posewatch/report/html.h"
#include "posewatch/report/svg.h"

namespace posewatch::report {
namespace {

using base::StatusCode;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// A tiny well-formedness check: every opened tag is closed in order (HTML void elements excepted), and every
// '&' starts an entity. Returns "" when fine, else what is wrong.
std::string CheckWellFormed(const std::string& doc, bool html) {
  static const std::vector<std::string> kVoid = {"meta", "img", "br", "hr", "link", "input"};
  std::vector<std::string> stack;
  size_t i = 0;
  while ((i = doc.find('<', i)) != std::string::npos) {
    if (doc.compare(i, 4, "<!--") == 0) {
      i = doc.find("-->", i);
      if (i == std::string::npos) return "unterminated comment";
      continue;
    }
    const size_t end = doc.find('>', i);
    if (end == std::string::npos) return "unterminated tag at " + std::to_string(i);
    if (doc.compare(i, 2, "<!") == 0 || doc.compare(i, 2, "<?") == 0) {
      i = end + 1;
      continue;
    }
    std::string tag = doc.substr(i + 1, end - i - 1);
    if (tag.empty()) return "empty tag";
    const bool closing = tag[0] == '/';
    const bool self_closing = tag.back() == '/';
    if (closing) tag.erase(0, 1);
    const std::string name = tag.substr(0, tag.find_first_of(" \t\n/"));
    if (tag.find('<') != std::string::npos) return "'<' inside tag " + name;
    const bool is_void = html && std::find(kVoid.begin(), kVoid.end(), name) != kVoid.end();
    if (closing) {
      if (stack.empty() || stack.back() != name) {
        return "closing </" + name + "> but open is <" + (stack.empty() ? std::string("none") : stack.back()) + ">";
      }
      stack.pop_back();
    } else if (!self_closing && !is_void) {
      stack.push_back(name);
    }
    i = end + 1;
  }
  if (!stack.empty()) return "unclosed <" + stack.back() + ">";
  for (size_t a = doc.find('&'); a != std::string::npos; a = doc.find('&', a + 1)) {
    const size_t semi = doc.find(';', a);
    if (semi == std::string::npos || semi - a > 8 || semi == a + 1) return "bare '&' at " + std::to_string(a);
    for (size_t k = a + 1; k < semi; ++k) {
      if (!std::isalnum(static_cast<unsigned char>(doc[k])) && doc[k] != '#') return "bare '&' at " + std::to_string(a);
    }
  }
  return "";
}

int Count(const std::string& s, const std::string& what) {
  int n = 0;
  for (size_t p = s.find(what); p != std::string::npos; p = s.find(what, p + what.size())) ++n;
  return n;
}

// --------------------------------------------------------------------------------------------------- helpers

TEST(WellFormedCheck, CatchesUnbalancedTagsAndBareAmpersands) {
  EXPECT_EQ(CheckWellFormed("<svg><g></g></svg>", false), "");
  EXPECT_NE(CheckWellFormed("<svg><g></svg>", false), "");
  EXPECT_NE(CheckWellFormed("<svg><text>a & b</text></svg>", false), "");
  EXPECT_EQ(CheckWellFormed("<p>a &amp; b<img src=\"x\"></p>", true), "");
}

TEST(Escape, XmlAndHtmlEscapeAllFiveSpecialCharacters) {
  EXPECT_EQ(EscapeXml("a<b>&\"c'"), "a&lt;b&gt;&amp;&quot;c&#39;");
  EXPECT_EQ(EscapeHtml("<script>"), "&lt;script&gt;");
  EXPECT_EQ(EscapeXml("plain ü"), "plain ü");
}

TEST(NiceTicks, CoverTheRangeWithOneTwoFiveSteps) {
  Ticks t = NiceTicks(0, 97, 6);
  EXPECT_DOUBLE_EQ(t.step, 20.0);
  EXPECT_DOUBLE_EQ(t.lo, 0.0);
  EXPECT_DOUBLE_EQ(t.hi, 100.0);
  EXPECT_EQ(t.values.size(), 6u);
  t = NiceTicks(0.13, 0.87, 5);
  EXPECT_DOUBLE_EQ(t.step, 0.2);
  EXPECT_DOUBLE_EQ(t.lo, 0.0);
  EXPECT_NEAR(t.hi, 1.0, 1e-12);
  t = NiceTicks(5, -5, 5);  // swapped
  EXPECT_LE(t.lo, -5.0);
  EXPECT_GE(t.hi, 5.0);
  t = NiceTicks(3, 3, 5);  // degenerate range widened
  EXPECT_LT(t.lo, 3.0);
  EXPECT_GT(t.hi, 3.0);
  t = NiceTicks(kNaN, 1, 5);
  EXPECT_DOUBLE_EQ(t.lo, 0.0);
  EXPECT_DOUBLE_EQ(t.hi, 1.0);
  for (double v : NiceTicks(-0.3, 0.3, 5).values) EXPECT_NE(FormatTick(v, 0.1), "-0.0");
}

TEST(NiceTicks, LabelsUseJustEnoughDecimals) {
  EXPECT_EQ(FormatTick(0.25, 0.05), "0.25");
  EXPECT_EQ(FormatTick(150, 50), "150");
  EXPECT_EQ(FormatTick(0.4, 0.2), "0.4");
  EXPECT_EQ(FormatTick(-0.0, 0.5), "0.0");
  EXPECT_EQ(FormatTick(2e6, 1e6), "2e+06");
}

// --------------------------------------------------------------------------------------------------- SVG

TEST(ScatterSvg, WellFormedWithOnePointPerFinitePairAndEscapedText) {
  base::Rng rng(1);
  std::vector<double> x(50), y(50);
  for (size_t i = 0; i < x.size(); ++i) {
    x[i] = rng.Uniform(0, 200);
    y[i] = x[i] + rng.Normal(0, 20);
  }
  x[3] = kNaN;
  y[7] = kNaN;
  y[9] = std::numeric_limits<double>::infinity();
  ScatterOptions o;
  o.plot.title = "pred < true & more";
  o.plot.x.label = "true MPJPE (mm)";
  o.identity_line = true;
  auto svg = ScatterSvg(x, y, o);
  ASSERT_TRUE(svg.ok()) << svg.status().ToString();
  EXPECT_EQ(CheckWellFormed(*svg, false), "") << *svg;
  EXPECT_EQ(Count(*svg, "class=\"pt\""), 47);
  EXPECT_NE(svg->find("pred &lt; true &amp; more"), std::string::npos);
  EXPECT_EQ(svg->find("pred < true"), std::string::npos);
  EXPECT_NE(svg->find("stroke-dasharray"), std::string::npos);  // y = x
  EXPECT_EQ(svg->rfind("<svg", 0), 0u);
  auto again = ScatterSvg(x, y, o);
  EXPECT_EQ(*svg, *again);  // deterministic
}

TEST(ScatterSvg, ExplicitRangesDropOutsidePointsAndBadInputIsInvalidArgument) {
  ScatterOptions o;
  o.plot.x.min = 0;
  o.plot.x.max = 1;
  auto svg = ScatterSvg({0.2, 0.5, 1.5, -1}, {1, 2, 3, 4}, o);
  ASSERT_TRUE(svg.ok());
  EXPECT_EQ(Count(*svg, "class=\"pt\""), 2);
  EXPECT_EQ(ScatterSvg({1, 2}, {1}, o).status().code(), StatusCode::kInvalidArgument);
  o.point_radius_px = 0;
  EXPECT_EQ(ScatterSvg({}, {}, o).status().code(), StatusCode::kInvalidArgument);
}

TEST(ScatterSvg, EmptyDataSaysNoData) {
  auto svg = ScatterSvg({}, {}, ScatterOptions{});
  ASSERT_TRUE(svg.ok());
  EXPECT_NE(svg->find("no data"), std::string::npos);
  EXPECT_EQ(CheckWellFormed(*svg, false), "");
}

TEST(LinePlotSvg, OnePolylinePerFiniteRunAndALegendEntryPerLabel) {
  std::vector<LineSeries> s(2);
  s[0].label = "ATOM";
  s[0].x = {0.1, 0.2, 0.3, 0.4, 0.5};
  s[0].y = {1, 2, kNaN, 4, 5};  // two runs
  s[1].label = "oracle <ref>";
  s[1].x = {0, 1};
  s[1].y = {0, 3};
  s[1].dashed = true;
  auto svg = LinePlotSvg(s, {});
  ASSERT_TRUE(svg.ok()) << svg.status().ToString();
  EXPECT_EQ(CheckWellFormed(*svg, false), "") << *svg;
  EXPECT_EQ(Count(*svg, "class=\"series\""), 3);
  EXPECT_NE(svg->find(">ATOM</text>"), std::string::npos);
  EXPECT_NE(svg->find("oracle &lt;ref&gt;"), std::string::npos);
  EXPECT_EQ(Count(*svg, "class=\"legend\""), 1);
  LinePlotOptions no_legend;
  no_legend.legend = false;
  EXPECT_EQ(Count(*LinePlotSvg(s, no_legend), "class=\"legend\""), 0);
  s[1].y = {0};
  EXPECT_EQ(LinePlotSvg(s, {}).status().code(), StatusCode::kInvalidArgument);
}

TEST(HistogramSvg, OneBarPerNonEmptyBinPerSeries) {
  HistogramOptions o;
  o.bins = 10;
  o.range_min = 0;
  o.range_max = 1;
  // Series 1 fills bins 0, 1 and 9 (1.0 belongs to the last bin; 1.5 is outside and not counted).
  auto svg = HistogramSvg({{"all", {0.05, 0.15, 0.15, 0.95, 1.0, 1.5, kNaN}, ""}, {"kept", {0.95}, ""}}, o);
  ASSERT_TRUE(svg.ok()) << svg.status().ToString();
  EXPECT_EQ(CheckWellFormed(*svg, false), "") << *svg;
  EXPECT_EQ(Count(*svg, "class=\"bar\""), 4);
  EXPECT_NE(svg->find(">kept</text>"), std::string::npos);
  o.bins = 0;
  EXPECT_EQ(HistogramSvg({}, o).status().code(), StatusCode::kInvalidArgument);
}

TEST(PlotOptions, DefaultsAreValidAndEachConstraintIsChecked) {
  EXPECT_TRUE(PlotOptions{}.Validate().ok());
  EXPECT_TRUE(ScatterOptions{}.Validate().ok());
  EXPECT_TRUE(HistogramOptions{}.Validate().ok());
  PlotOptions p;
  p.width_px = 10;
  EXPECT_EQ(p.Validate().code(), StatusCode::kInvalidArgument);
  p = {};
  p.y.min = 2;
  p.y.max = 1;
  EXPECT_EQ(p.Validate().code(), StatusCode::kInvalidArgument);
  ScatterOptions s;
  s.opacity = 1.5;
  EXPECT_EQ(s.Validate().code(), StatusCode::kInvalidArgument);
  HistogramOptions h;
  h.range_min = 1;
  h.range_max = 1;
  EXPECT_EQ(h.Validate().code(), StatusCode::kInvalidArgument);
}

// --------------------------------------------------------------------------------------------------- HTML

namespace fs = std::filesystem;

// A fresh folder per call, removed when the test program ends (tests/testing/temp_dir.h).
std::string TempDir(const std::string& name) { return posewatch::testing::FreshTempDir("report_" + name); }

eval::Table SmallTable() {
  eval::Table t;
  t.id = "table1";
  t.title = "Table I <corr>";
  t.note = "higher & better";
  t.columns = {{"studio", "", "MPJPE", eval::Better::kHigher}, {"studio", "", "REC", eval::Better::kHigher},
               {"street", "", "Mask IoU", eval::Better::kHigher}};
  t.rows = {{"ATOM", {eval::NumberCell(0.67, 2), eval::NumberCell(0.69, 2), eval::NumberCell(0.75, 2)}, true},
            {"<seg>", {eval::NumberCell(0.28, 2), eval::NumberCell(0.21, 2), eval::NumberCell(0.80, 2)}, true}};
  return t;
}

TEST(ReportBuilder, PageIsWellFormedSelfContainedAndEscapesText) {
  ReportBuilder page("Report <b>&</b>");
  page.AddRunInfo("data", "<script>alert(1)</script>");
  page.AddSection("Loss correlation");
  page.AddParagraph("a < b & c");
  ASSERT_TRUE(page.AddTable(SmallTable()).ok());
  auto svg = ScatterSvg({1, 2, 3}, {1, 2, 3}, ScatterOptions{});
  ASSERT_TRUE(svg.ok());
  ASSERT_TRUE(page.AddFigure(*svg, "fig & caption").ok());
  page.AddSection("Gallery");
  ASSERT_TRUE(page.AddGallery("Worst before", {{"thumbs/a b.png", "IoU <0.05>"}}).ok());
  const std::string html = page.ToHtml();
  EXPECT_EQ(CheckWellFormed(html, true), "") << html;
  EXPECT_EQ(html.find("<script"), std::string::npos);
  EXPECT_NE(html.find("&lt;script&gt;alert(1)&lt;/script&gt;"), std::string::npos);
  EXPECT_NE(html.find("Report &lt;b&gt;&amp;&lt;/b&gt;"), std::string::npos);
  EXPECT_NE(html.find("a &lt; b &amp; c"), std::string::npos);
  EXPECT_NE(html.find("&lt;seg&gt;"), std::string::npos);
  EXPECT_NE(html.find("IoU &lt;0.05&gt;"), std::string::npos);
  EXPECT_NE(html.find("src=\"thumbs/a%20b.png\""), std::string::npos);
  // The only "http" is the SVG namespace name, which is not fetched.
  EXPECT_EQ(Count(html, "http"), Count(html, "http://www.w3.org/2000/svg"));
  EXPECT_NE(html.find("<style>"), std::string::npos);
  EXPECT_EQ(Count(html, "<section"), 2);
  EXPECT_NE(html.find("<a href=\"#sec-2\">Gallery</a>"), std::string::npos);
}

TEST(ReportBuilder, TablesMergeGroupHeadersAndMarkTheBestValue) {
  ReportBuilder page("t");
  ASSERT_TRUE(page.AddTable(SmallTable()).ok());
  const std::string html = page.ToHtml();
  EXPECT_NE(html.find("<th colspan=\"2\">studio</th><th>street</th>"), std::string::npos) << html;
  EXPECT_NE(html.find("<td class=\"best\"><strong>0.67</strong></td>"), std::string::npos);
  EXPECT_NE(html.find("<td class=\"best\"><strong>0.80</strong></td>"), std::string::npos);
  EXPECT_NE(html.find("<td>0.75</td>"), std::string::npos);
  // A column without groups (Table III's time) spans every header row; a column with a group but no subgroup
  // shows its name from the subgroup row down.
  eval::Table three = SmallTable();
  three.columns[0].subgroup = "errors";
  three.columns[1].subgroup = "errors";
  three.columns.push_back({"", "", "time (ms)", eval::Better::kLower});
  for (auto& row : three.rows) row.cells.push_back(eval::NumberCell(1.0, 1));
  ReportBuilder page3("t");
  ASSERT_TRUE(page3.AddTable(three).ok());
  const std::string h3 = page3.ToHtml();
  EXPECT_NE(h3.find("<tr><th rowspan=\"3\">Method</th><th colspan=\"2\">studio</th><th>street</th>"
                    "<th rowspan=\"3\">time (ms)</th></tr>"),
            std::string::npos) << h3;
  EXPECT_NE(h3.find("<tr><th colspan=\"2\">errors</th><th rowspan=\"2\">Mask IoU</th></tr>"), std::string::npos);
  EXPECT_NE(h3.find("<tr><th>MPJPE</th><th>REC</th></tr>"), std::string::npos);
  EXPECT_EQ(CheckWellFormed(h3, true), "");
  eval::Table ragged = SmallTable();
  ragged.rows[0].cells.pop_back();
  EXPECT_EQ(page.AddTable(ragged).code(), StatusCode::kInvalidArgument);
}

TEST(ReportBuilder, FiguresMustBeStaticSvg) {
  ReportBuilder page("t");
  EXPECT_EQ(page.AddFigure("<div></div>", "x").code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(page.AddFigure("<svg><script>x()</script></svg>", "x").code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(page.AddFigure("<svg><image href=\"https://e.com/a.png\"/></svg>", "x").code(),
            StatusCode::kInvalidArgument);
  EXPECT_TRUE(page.AddFigure("  <svg width=\"1\"></svg>\n", "ok").ok());
}

TEST(ReportBuilder, GalleryPathsMustBeRelativeAndLocal) {
  ReportBuilder page("t");
  for (const char* bad : {"", "/abs.png", "../up.png", "a/../../b.png", "http://x/y.png", "c:\\img.png"}) {
    EXPECT_EQ(page.AddGallery("g", {{bad, ""}}).code(), StatusCode::kInvalidArgument) << bad;
  }
  EXPECT_TRUE(page.AddGallery("g", {{"thumbs/x..y.png", ""}, {"z.png", ""}}).ok());
}

TEST(ReportBuilder, WriteChecksImagesEmbedsOnRequestAndWritesAtomically) {
  const std::string dir = TempDir("write");
  ASSERT_TRUE(base::CreateDirectories(dir + "/thumbs").ok());
  ASSERT_TRUE(base::WriteFileAtomically(dir + "/thumbs/a.png", "abc").ok());
  ReportBuilder page("t");
  ASSERT_TRUE(page.AddGallery("g", {{"thumbs/a.png", "ok"}, {"thumbs/missing.png", "no"}}).ok());
  const base::Status missing = page.Write(dir + "/index.html");
  EXPECT_EQ(missing.code(), StatusCode::kNotFound);
  EXPECT_NE(missing.message().find("thumbs/missing.png"), std::string::npos);
  EXPECT_FALSE(base::PathExists(dir + "/index.html"));  // nothing half-written

  ReportBuilder::Options embed;
  embed.embed_images = true;
  ReportBuilder single("t", embed);
  ASSERT_TRUE(single.AddGallery("g", {{"thumbs/a.png", "ok"}}).ok());
  ASSERT_TRUE(single.Write(dir + "/index.html").ok());
  auto text = base::ReadFileToString(dir + "/index.html");
  ASSERT_TRUE(text.ok());
  EXPECT_NE(text->find("src=\"data:image/png;base64,YWJj\""), std::string::npos);  // base64("abc")
  EXPECT_EQ(CheckWellFormed(*text, true), "");

  ReportBuilder::Options unchecked;
  unchecked.check_images = false;
  ReportBuilder loose("t", unchecked);
  ASSERT_TRUE(loose.AddGallery("g", {{"thumbs/missing.png", ""}}).ok());
  EXPECT_TRUE(loose.Write(dir + "/loose.html").ok());
  EXPECT_EQ(loose.Write(dir + "/no/such/dir/index.html").code(), StatusCode::kNotFound);
  ReportBuilder::Options bad;
  bad.thumbnail_px = 1;
  EXPECT_EQ(ReportBuilder("t", bad).Write(dir + "/bad.html").code(), StatusCode::kInvalidArgument);
  fs::remove_all(fs::path(dir).parent_path());
}

TEST(ReportBuilder, MachineInfoNamesTheVersion) {
  const auto info = MachineInfo();
  ASSERT_FALSE(info.empty());
  EXPECT_EQ(info[0].first, "posewatch");
  EXPECT_FALSE(info[0].second.empty());
}

// --------------------------------------------------------------------------------------------------- evaluation

eval::EvaluationResults SmallResults() {
  eval::EvaluationResults r;
  r.options.bootstrap_replicates = 20;
  r.options.threads = 1;
  base::Rng rng(4);
  eval::LossArrays truth;
  eval::MonitorArrays atom, canny;
  atom.name = "atom";
  canny.name = "canny";
  for (int i = 0; i < 80; ++i) {
    const double e = rng.Uniform(40, 240);
    truth.values[eval::LossKind::kMpjpe].push_back(e);
    truth.values[eval::LossKind::kMaskIoU].push_back(std::clamp(1 - e / 300 + rng.Normal(0, 0.05), 0.0, 1.0));
    atom.predicted[eval::LossKind::kMpjpe].push_back(e + rng.Normal(0, 10));
    atom.badness.push_back(e);
    canny.badness.push_back(rng.Uniform());
  }
  auto d = eval::EvaluateDataset("studio", truth, {atom, canny}, r.options);
  EXPECT_TRUE(d.ok());
  r.datasets.push_back(std::move(d).value());
  return r;
}

TEST(EvaluationReport, CurvesHaveEachMonitorOracleAndRandom) {
  const eval::EvaluationResults r = SmallResults();
  eval::TableOptions names;
  names.display_names = {{"atom", "ATOM"}};
  auto rc = RiskCoverageSvg(r.datasets[0], eval::LossKind::kMpjpe, {}, names);
  ASSERT_TRUE(rc.ok()) << rc.status().ToString();
  EXPECT_EQ(CheckWellFormed(*rc, false), "");
  EXPECT_EQ(Count(*rc, "class=\"series\""), 4);  // ATOM, canny, oracle, random
  EXPECT_NE(rc->find(">ATOM</text>"), std::string::npos);
  EXPECT_NE(rc->find(">random</text>"), std::string::npos);
  auto sp = SparsificationSvg(r.datasets[0], eval::LossKind::kMaskIoU, {"atom"}, names);
  ASSERT_TRUE(sp.ok());
  EXPECT_EQ(Count(*sp, "class=\"series\""), 3);
  EXPECT_EQ(RiskCoverageSvg(r.datasets[0], eval::LossKind::kShape, {}, names).status().code(), StatusCode::kNotFound);
}

TEST(EvaluationReport, AddEvaluationAddsTablesAndTwoFiguresPerLoss) {
  const eval::EvaluationResults r = SmallResults();
  ReportBuilder page("eval");
  eval::TableOptions layout;
  ASSERT_TRUE(AddEvaluation(page, r, layout).ok());
  const std::string html = page.ToHtml();
  EXPECT_EQ(CheckWellFormed(html, true), "");
  EXPECT_EQ(Count(html, "<svg "), 4);  // 1 dataset x 2 losses x (risk-coverage, sparsification)
  EXPECT_NE(html.find("id=\"table1\""), std::string::npos);
  EXPECT_NE(html.find("id=\"table3\""), std::string::npos);
  EXPECT_NE(html.find("id=\"selective-studio\""), std::string::npos);
}

TEST(EvaluationReport, WorstOutputsGalleryListsTheWorstKeptSamplesWithTheirLoss) {
  const std::vector<double> iou = {0.9, 0.05, 0.5, kNaN, 0.3};
  auto path = [](int64_t i) { return "thumbs/" + std::to_string(i) + ".png"; };
  const auto before = WorstOutputsGallery(iou, eval::LossKind::kMaskIoU, 2, path);
  ASSERT_EQ(before.size(), 2u);
  EXPECT_EQ(before[0].path, "thumbs/1.png");
  EXPECT_EQ(before[0].caption, "Mask IoU 0.05");
  EXPECT_EQ(before[1].path, "thumbs/4.png");
  const auto after = WorstOutputsGallery(iou, eval::LossKind::kMaskIoU, 2, path, {1, 0, 1, 1, 0});
  ASSERT_EQ(after.size(), 2u);
  EXPECT_EQ(after[0].path, "thumbs/2.png");
  EXPECT_EQ(WorstOutputsGallery({120.04}, eval::LossKind::kMpjpe, 5, path)[0].caption, "MPJPE 120.0 mm");
}

TEST(EvaluationReport, ScatterAndHistogramHelpers) {
  auto sc = PredictedVsTrueSvg({0.2, 0.5, 0.9}, {0.3, 0.4, kNaN}, eval::LossKind::kMaskIoU, "ATOM");
  ASSERT_TRUE(sc.ok());
  EXPECT_EQ(Count(*sc, "class=\"pt\""), 2);
  auto h = RejectionHistogramSvg({10, 20, 200}, {1, 1, 0}, eval::LossKind::kMpjpe, "before/after");
  ASSERT_TRUE(h.ok());
  EXPECT_EQ(CheckWellFormed(*h, false), "");
  EXPECT_EQ(RejectionHistogramSvg({1, 2}, {1}, eval::LossKind::kMpjpe, "x").status().code(),
            StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace posewatch::report
