#include "posewatch/report/evaluation_report.h"

#include <cmath>
#include <set>

namespace posewatch::report {
namespace {

std::string Display(const eval::TableOptions& names, const std::string& monitor) {
  const auto it = names.display_names.find(monitor);
  return it == names.display_names.end() ? monitor : it->second;
}

std::string RiskLabel(eval::LossKind kind) {
  return eval::HigherIsWorse(kind) ? std::string(eval::DisplayName(kind)) + " (mm)"
                                   : "1 − " + std::string(eval::DisplayName(kind));
}

std::vector<const eval::MonitorEvaluation*> Pick(const eval::DatasetEvaluation& d,
                                                 const std::vector<std::string>& monitors) {
  std::vector<const eval::MonitorEvaluation*> out;
  if (monitors.empty()) {
    for (const eval::MonitorEvaluation& m : d.monitors) out.push_back(&m);
  } else {
    for (const std::string& name : monitors) {
      const eval::MonitorEvaluation* m = d.Find(name);
      if (m != nullptr && m != &d.oracle) out.push_back(m);
    }
  }
  return out;
}

enum class CurveKind { kRiskCoverage, kSparsification };

base::StatusOr<std::string> CurvesSvg(const eval::DatasetEvaluation& d, eval::LossKind kind,
                                      const std::vector<std::string>& monitors, const eval::TableOptions& names,
                                      CurveKind which) {
  const eval::LossEvaluation* oracle = d.oracle.Find(kind);
  if (oracle == nullptr) {
    return base::NotFoundError("dataset '" + d.name + "' has no loss '" + std::string(eval::ToString(kind)) + "'");
  }
  const bool rc = which == CurveKind::kRiskCoverage;
  std::vector<LineSeries> series;
  int color = 0;
  for (const eval::MonitorEvaluation* m : Pick(d, monitors)) {
    const eval::LossEvaluation* e = m->Find(kind);
    const int c = color++;
    if (e == nullptr) continue;
    const eval::Curve& curve = rc ? e->risk_coverage : e->sparsification;
    if (curve.x.empty()) continue;  // a monitor that judged nothing
    LineSeries s;
    s.label = Display(names, m->name);
    s.x = curve.x;
    s.y = curve.y;
    s.color = PaletteColor(c);
    series.push_back(std::move(s));
  }
  const eval::Curve& oc = rc ? oracle->oracle_risk_coverage : oracle->oracle_sparsification;
  if (!oc.x.empty()) {
    series.push_back({"oracle", oc.x, oc.y, "#000000", true, 1.5});
    // Random rejection keeps the mean risk at every coverage (normalised: 1).
    const double random = rc ? oc.y.back() : 1.0;
    series.push_back({"random", {oc.x.front(), oc.x.back()}, {random, random}, "#999999", true, 1.5});
  }
  LinePlotOptions o;
  o.plot.width_px = 560;  // the legend sits right of the frame
  o.plot.title = d.name + ": " + (rc ? "risk–coverage, " : "sparsification, ") + std::string(eval::DisplayName(kind));
  if (rc) {
    o.plot.x.label = "coverage (fraction of outputs kept)";
    o.plot.y.label = "mean " + RiskLabel(kind) + ", kept";
    o.plot.x.min = 0;
    o.plot.x.max = 1;
  } else {
    o.plot.x.label = "fraction of outputs removed (worst-rated first)";
    o.plot.y.label = "relative mean risk of the rest";
    o.plot.x.min = 0;
    o.plot.x.max = 1;
  }
  return LinePlotSvg(series, o);
}

}  // namespace

base::StatusOr<std::string> RiskCoverageSvg(const eval::DatasetEvaluation& dataset, eval::LossKind kind,
                                            const std::vector<std::string>& monitors,
                                            const eval::TableOptions& names) {
  return CurvesSvg(dataset, kind, monitors, names, CurveKind::kRiskCoverage);
}

base::StatusOr<std::string> SparsificationSvg(const eval::DatasetEvaluation& dataset, eval::LossKind kind,
                                              const std::vector<std::string>& monitors,
                                              const eval::TableOptions& names) {
  return CurvesSvg(dataset, kind, monitors, names, CurveKind::kSparsification);
}

base::StatusOr<std::string> PredictedVsTrueSvg(const std::vector<double>& true_loss,
                                               const std::vector<double>& predicted_loss, eval::LossKind kind,
                                               const std::string& title) {
  ScatterOptions o;
  o.plot.title = title;
  const std::string unit = eval::HigherIsWorse(kind) ? " (mm)" : "";
  o.plot.x.label = "true " + std::string(eval::DisplayName(kind)) + unit;
  o.plot.y.label = "predicted " + std::string(eval::DisplayName(kind)) + unit;
  o.identity_line = true;
  if (!eval::HigherIsWorse(kind)) {
    o.plot.x.min = o.plot.y.min = 0;
    o.plot.x.max = o.plot.y.max = 1;
  }
  return ScatterSvg(true_loss, predicted_loss, o);
}

base::StatusOr<std::string> RejectionHistogramSvg(const std::vector<double>& true_loss,
                                                  const std::vector<uint8_t>& kept, eval::LossKind kind,
                                                  const std::string& title) {
  if (true_loss.size() != kept.size()) {
    return base::InvalidArgumentError("RejectionHistogramSvg: " + std::to_string(true_loss.size()) +
                                      " losses but " + std::to_string(kept.size()) + " kept flags");
  }
  HistogramSeries all{"all outputs", true_loss, "#999999"};
  HistogramSeries after{"kept after rejection", {}, PaletteColor(0)};
  for (size_t i = 0; i < true_loss.size(); ++i) {
    if (kept[i]) after.values.push_back(true_loss[i]);
  }
  HistogramOptions o;
  o.plot.title = title;
  o.plot.x.label = "true " + std::string(eval::DisplayName(kind)) + (eval::HigherIsWorse(kind) ? " (mm)" : "");
  o.plot.y.label = "fraction of outputs";
  o.density = true;
  if (!eval::HigherIsWorse(kind)) {
    o.range_min = 0;
    o.range_max = 1;
  }
  return HistogramSvg({all, after}, o);
}

std::vector<GalleryImage> WorstOutputsGallery(const std::vector<double>& true_loss, eval::LossKind kind,
                                              int64_t count, const std::function<std::string(int64_t)>& path_of,
                                              const std::vector<uint8_t>& mask) {
  std::vector<GalleryImage> images;
  for (int64_t i : eval::WorstIndices(true_loss, kind, count, mask)) {
    const double v = true_loss[static_cast<size_t>(i)];
    const std::string value = eval::HigherIsWorse(kind) ? eval::FormatNumber(v, 1) + " mm" : eval::FormatNumber(v, 2);
    images.push_back({path_of(i), std::string(eval::DisplayName(kind)) + " " + value});
  }
  return images;
}

base::Status AddEvaluation(ReportBuilder& page, const eval::EvaluationResults& results,
                           const eval::TableOptions& layout) {
  POSEWATCH_RETURN_IF_ERROR(layout.Validate());
  page.AddSection("Tables");
  for (const eval::Table& t : results.Tables(layout)) POSEWATCH_RETURN_IF_ERROR(page.AddTable(t));
  for (const eval::DatasetEvaluation& d : results.datasets) {
    page.AddSection(d.name + ": risk–coverage and sparsification");
    page.AddParagraph("Each monitor keeps the outputs it rates best. Risk–coverage: mean risk of the kept outputs "
                      "at each coverage (lower is better). Sparsification: mean risk left after removing the "
                      "worst-rated fraction, relative to all outputs. The oracle orders by the true loss; random "
                      "rejection leaves the mean unchanged.");
    for (eval::LossKind kind : layout.loss_order) {
      if (d.oracle.Find(kind) == nullptr) continue;
      POSEWATCH_ASSIGN_OR_RETURN(std::string rc, RiskCoverageSvg(d, kind, layout.main_monitors, layout));
      POSEWATCH_RETURN_IF_ERROR(page.AddFigure(rc, d.name + ", " + std::string(eval::DisplayName(kind)) +
                                                       ": risk–coverage (AURC in the selective-prediction table)"));
      POSEWATCH_ASSIGN_OR_RETURN(std::string sp, SparsificationSvg(d, kind, layout.main_monitors, layout));
      POSEWATCH_RETURN_IF_ERROR(page.AddFigure(sp, d.name + ", " + std::string(eval::DisplayName(kind)) +
                                                       ": sparsification (AUSE = area above the oracle)"));
    }
  }
  return base::Status::Ok();
}

}  // namespace posewatch::report
