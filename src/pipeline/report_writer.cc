#include "report_writer.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstdio>
#include <limits>

#include "posewatch/base/file.h"
#include "posewatch/base/logging.h"
#include "posewatch/render/crop_image.h"
#include "posewatch/render/rasterizer.h"
#include "posewatch/report/evaluation_report.h"
#include "posewatch/report/html.h"
#include "posewatch/report/svg.h"
#include "posewatch/eval/selective.h"

namespace posewatch::pipeline::internal {
using base::Status;
using base::StatusOr;

namespace {

constexpr int kThumbPx = 160;

std::string FormatLoss(eval::LossKind kind, double v) {
  char buf[64];
  if (!std::isfinite(v)) return std::string(eval::DisplayName(kind)) + " n/a";
  if (kind == eval::LossKind::kMaskIoU) {
    std::snprintf(buf, sizeof(buf), "Mask IoU %.2f", v);
  } else {
    std::snprintf(buf, sizeof(buf), "%s %.0f mm", std::string(eval::DisplayName(kind)).c_str(), v);
  }
  return buf;
}

// The crop the estimator saw with its predicted silhouette overlaid (translucent fill + outline).
StatusOr<cv::Mat> Thumbnail(const data::Dataset& ds, int64_t i) {
  POSEWATCH_ASSIGN_OR_RETURN(cv::Mat image, ds.LoadImage(i));
  POSEWATCH_ASSIGN_OR_RETURN(data::Prediction pred, ds.prediction(i));
  cv::Mat crop = render::CropImage(image, ds.sample(i).crop, geometry::kDefaultCropSize);
  if (crop.empty()) crop = cv::Mat::zeros(geometry::kDefaultCropSize, geometry::kDefaultCropSize, CV_8UC3);
  cv::Mat sil = cv::Mat::zeros(crop.rows, crop.cols, CV_8UC1);
  if (pred.camera.IsUsable()) {
    StatusOr<cv::Mat> s = render::RenderSilhouetteWeak(pred.vertices, ds.body_model().faces(), pred.camera,
                                                       geometry::kDefaultCropSize);
    if (s.ok()) sil = *s;
  }
  cv::Mat overlay = crop.clone();
  overlay.setTo(cv::Scalar(40, 200, 255), sil);  // BGR orange-yellow
  cv::Mat out;
  cv::addWeighted(crop, 0.6, overlay, 0.4, 0.0, out);
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(sil, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  cv::drawContours(out, contours, -1, cv::Scalar(0, 140, 255), 1, cv::LINE_AA);
  cv::resize(out, out, cv::Size(kThumbPx, kThumbPx), 0, 0, cv::INTER_AREA);
  return out;
}

Status WritePng(const std::string& path, const cv::Mat& image) {
  POSEWATCH_ASSIGN_OR_RETURN(base::AtomicFile file, base::AtomicFile::Create(path));
  try {
    if (!cv::imwrite(file.temp_path(), image, {cv::IMWRITE_PNG_COMPRESSION, 6})) {
      return base::InternalError(path + ": cv::imwrite failed");
    }
  } catch (const cv::Exception& e) {
    return base::InternalError(path + ": cv::imwrite failed: " + e.what());
  }
  return file.Commit();
}

std::string SafeName(const std::string& name) {
  std::string s;
  for (char c : name) s += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_') ? c : '_';
  return s.empty() ? "dataset" : s;
}

std::vector<double> Select(const std::vector<double>& v, const std::vector<int64_t>& idx) {
  std::vector<double> out;
  out.reserve(idx.size());
  for (int64_t i : idx) out.push_back(v[static_cast<size_t>(i)]);
  return out;
}

const eval::MonitorArrays* FindMonitor(const StudyDataset& sd, const std::string& name) {
  for (const auto& m : sd.monitors) {
    if (m.name == name) return &m;
  }
  return nullptr;
}

std::string DisplayName(const eval::TableOptions& t, const std::string& name) {
  auto it = t.display_names.find(name);
  return it == t.display_names.end() ? name : it->second;
}

// The loss a dataset is judged by first (the paper: Mask IoU on LSP/PedX, MPJPE on H36M, shape on UP-3D).
eval::LossKind PrimaryLoss(const StudyDataset& sd) {
  if (sd.losses.values.count(eval::LossKind::kMaskIoU)) return eval::LossKind::kMaskIoU;
  if (sd.losses.values.count(eval::LossKind::kMpjpe)) return eval::LossKind::kMpjpe;
  return sd.losses.values.begin()->first;
}

// Failure rate among the kept vs coverage on the test split, every single-monitor rule's calibrated
// operating point marked, the oracle dashed: where each guarantee puts a deployment on the curve.
Status AddGuaranteeFigure(report::ReportBuilder& page, const StudyDataset& sd, const eval::DatasetEvaluation& de,
                          const StudyOptions& options) {
  if (de.guarantees.empty()) return Status::Ok();
  const auto thr = options.evaluate.failure_thresholds.find(options.guarantee_loss);
  const auto loss = sd.losses.values.find(options.guarantee_loss);
  if (thr == options.evaluate.failure_thresholds.end() || loss == sd.losses.values.end()) return Status::Ok();
  std::vector<int64_t> idx;
  for (int64_t i : sd.test_indices) {
    if (!std::isnan(loss->second[static_cast<size_t>(i)])) idx.push_back(i);
  }
  std::vector<double> failed, oracle;
  for (int64_t i : idx) {
    const double v = loss->second[static_cast<size_t>(i)];
    failed.push_back(eval::IsFailure(options.guarantee_loss, v, thr->second) ? 1.0 : 0.0);
    oracle.push_back(eval::Oriented(options.guarantee_loss, v));
  }
  std::vector<report::LineSeries> series;
  int color = 0;
  for (const auto& m : sd.monitors) {
    std::vector<double> b;
    for (int64_t i : idx) {
      const size_t k = static_cast<size_t>(i);
      const bool valid = m.valid.empty() || m.valid[k] != 0;
      b.push_back(valid && !std::isnan(m.badness[k]) ? m.badness[k] : std::numeric_limits<double>::infinity());
    }
    const eval::Curve c = eval::RiskCoverageCurve(b, failed, 101);
    const std::string col = report::PaletteColor(color++);
    series.push_back({DisplayName(options.tables, m.name), c.x, c.y, col});
    for (const eval::GuaranteeEvaluation& g : de.guarantees) {
      if (g.rule != m.name || std::isnan(g.overall.test.coverage)) continue;
      report::LineSeries pt{"", {g.overall.test.coverage}, {g.overall.test.risk}, col};
      pt.markers_only = true;
      pt.marker_radius_px = g.kind == eval::GuaranteeKind::kFailureRecall ? 4.5 : 3.0;
      series.push_back(std::move(pt));
    }
  }
  const eval::Curve oc = eval::RiskCoverageCurve(oracle, failed, 101);
  series.push_back({"oracle", oc.x, oc.y, "#555555", true});
  report::LinePlotOptions o;
  o.plot.title = sd.name + ": failure rate of the kept vs coverage (test)";
  o.plot.x.label = "coverage (share of outputs kept)";
  o.plot.y.label = "failure rate among kept";
  o.plot.x.min = 0.0;
  o.plot.x.max = 1.0;
  o.plot.y.min = 0.0;
  StatusOr<std::string> svg = report::LinePlotSvg(series, o);
  if (!svg.ok()) return svg.status();
  std::string methods;
  for (const eval::ConformalOptions& co : options.guarantees) {
    methods += (methods.empty() ? "" : "; ") + co.DescribeTarget() + " (" + std::string(eval::ToString(co.unit)) + ")";
  }
  page.AddSection(sd.name + ": calibrated rejection with a guarantee");
  return page.AddFigure(*svg, "Failure (" + std::string(eval::ToString(options.guarantee_loss)) + " failure) rate "
                              "among the kept test outputs as each monitor keeps its best-rated ones. Dots: the "
                              "operating points calibrated on the validation split (large: failure recall, small: "
                              "selective risk; methods: " + methods + "). Dashed: the oracle.");
}

// Scatter plots for every monitor that predicts a loss.
Status AddPredictedVsTrueFigures(report::ReportBuilder& page, const StudyDataset& sd, const StudyOptions& options) {
  for (const auto& m : sd.monitors) {
    for (const auto& [kind, pred] : m.predicted) {
      auto truth = sd.losses.values.find(kind);
      if (truth == sd.losses.values.end()) continue;
      const std::string title = DisplayName(options.tables, m.name) + ", " + sd.name;
      StatusOr<std::string> svg =
          report::PredictedVsTrueSvg(Select(truth->second, sd.test_indices), Select(pred, sd.test_indices), kind, title);
      if (!svg.ok()) continue;
      POSEWATCH_RETURN_IF_ERROR(page.AddFigure(*svg, "Predicted vs true " + std::string(eval::DisplayName(kind)) +
                                                         " of " + title + " (test samples; the line is y = x)."));
    }
  }
  return Status::Ok();
}

// The monitor whose rejection the histograms and the gallery show: options.gallery_monitor, else the first one
// (nullptr without monitors).
const eval::MonitorArrays* GalleryMonitor(const StudyDataset& sd, const StudyOptions& options) {
  const eval::MonitorArrays* gm = FindMonitor(sd, options.gallery_monitor);
  if (gm == nullptr && !sd.monitors.empty()) gm = &sd.monitors.front();
  return gm;
}

// Histograms before/after rejection by the gallery monitor gm, one per loss.
Status AddRejectionHistograms(report::ReportBuilder& page, const StudyDataset& sd, const eval::MonitorArrays& gm,
                              const StudyOptions& options) {
  const std::string gname = DisplayName(options.tables, gm.name);
  for (const auto& [kind, truth] : sd.losses.values) {
    std::vector<double> score = gm.ScoreFor(kind);
    if (!gm.valid.empty()) {
      for (size_t i = 0; i < score.size(); ++i) {
        if (!gm.valid[i]) score[i] = std::nan("");  // unjudged: rejected first, as the evaluation does
      }
    }
    const std::vector<double> test_score = Select(score, sd.test_indices);
    const std::vector<uint8_t> kept = eval::KeptMask(test_score, options.evaluate.reject_fraction);
    StatusOr<std::string> svg = report::RejectionHistogramSvg(Select(truth, sd.test_indices), kept, kind,
                                                              gname + ", " + sd.name);
    if (svg.ok()) {
      char frac[32];
      std::snprintf(frac, sizeof(frac), "%.0f %%", 100 * options.evaluate.reject_fraction);
      POSEWATCH_RETURN_IF_ERROR(page.AddFigure(*svg, "True " + std::string(eval::DisplayName(kind)) +
                                                         " of all test samples and of those kept after " + gname +
                                                         " rejects its worst " + frac + "."));
    }
  }
  return Status::Ok();
}

// The test samples gm keeps when it rejects its worst options.evaluate.reject_fraction by its score for `kind`
// (unjudged samples rejected first).
std::vector<uint8_t> KeptTestSamples(const StudyDataset& sd, const eval::MonitorArrays& gm, eval::LossKind kind,
                                     const StudyOptions& options) {
  std::vector<double> score = Select(gm.ScoreFor(kind), sd.test_indices);
  if (!gm.valid.empty()) {
    for (size_t j = 0; j < sd.test_indices.size(); ++j) {
      if (!gm.valid[static_cast<size_t>(sd.test_indices[j])]) score[j] = std::nan("");
    }
  }
  return eval::KeptMask(score, options.evaluate.reject_fraction);
}

// The thumbnails of the given test positions (worst first), written under out_dir/thumbs; a sample whose
// thumbnail cannot be made is left out with a warning.
StatusOr<std::vector<report::GalleryImage>> WriteThumbnails(const StudyDataset& sd, const data::Dataset& ds,
                                                            const std::vector<int64_t>& worst,
                                                            const std::vector<double>& truth, eval::LossKind kind,
                                                            const StudyOptions& options) {
  std::vector<report::GalleryImage> images;
  for (int64_t j : worst) {
    const int64_t i = sd.test_indices[static_cast<size_t>(j)];
    StatusOr<cv::Mat> thumb = Thumbnail(ds, i);
    if (!thumb.ok()) {
      POSEWATCH_LOG(kWarning) << "report: no thumbnail for " << sd.name << " sample " << i << ": "
                              << thumb.status().message();
      continue;
    }
    char rel[128];
    std::snprintf(rel, sizeof(rel), "thumbs/%s_%06lld.png", SafeName(sd.name).c_str(), static_cast<long long>(i));
    POSEWATCH_RETURN_IF_ERROR(WritePng(options.out_dir + "/" + rel, *thumb));
    images.push_back({rel, FormatLoss(kind, truth[static_cast<size_t>(j)]) + " (#" + std::to_string(i) + ")"});
  }
  return images;
}

// The Fig. 3-style gallery: worst outputs before and after rejection by gm.
Status AddWorstOutputsGallery(report::ReportBuilder& page, const StudyDataset& sd, const data::Dataset& ds,
                              const eval::MonitorArrays& gm, const StudyOptions& options) {
  const std::string gname = DisplayName(options.tables, gm.name);
  const eval::LossKind kind = PrimaryLoss(sd);
  const std::vector<double> truth = Select(sd.losses.values.at(kind), sd.test_indices);
  const std::vector<uint8_t> kept = KeptTestSamples(sd, gm, kind, options);
  POSEWATCH_RETURN_IF_ERROR(base::CreateDirectories(options.out_dir + "/thumbs"));
  for (int pass = 0; pass < 2; ++pass) {
    const std::vector<int64_t> worst =
        eval::WorstIndices(truth, kind, options.gallery_size, pass == 0 ? std::vector<uint8_t>{} : kept);
    POSEWATCH_ASSIGN_OR_RETURN(std::vector<report::GalleryImage> images,
                               WriteThumbnails(sd, ds, worst, truth, kind, options));
    const std::string title =
        pass == 0 ? "Worst " + std::to_string(images.size()) + " outputs on " + sd.name + " by true " +
                        std::string(eval::DisplayName(kind)) + ", before monitoring"
                  : "Worst " + std::to_string(images.size()) + " outputs kept after " + gname + " rejects its worst " +
                        std::to_string(static_cast<int>(std::lround(100 * options.evaluate.reject_fraction))) + " %";
    if (!images.empty()) POSEWATCH_RETURN_IF_ERROR(page.AddGallery(title, std::move(images)));
  }
  return Status::Ok();
}

Status AddDatasetFigures(report::ReportBuilder& page, const StudyDataset& sd, const data::Dataset& ds,
                         const StudyOptions& options) {
  page.AddSection(sd.name + ": predicted vs true loss, rejection");
  page.AddParagraph(std::to_string(sd.test_indices.size()) + " evaluated samples (" +
                    (sd.in_distribution ? "the test split, last 40 % by sequence" :
                                          "all samples: out-of-distribution set") + ").");
  POSEWATCH_RETURN_IF_ERROR(AddPredictedVsTrueFigures(page, sd, options));
  const eval::MonitorArrays* gm = GalleryMonitor(sd, options);
  if (gm == nullptr) return Status::Ok();
  POSEWATCH_RETURN_IF_ERROR(AddRejectionHistograms(page, sd, *gm, options));
  if (options.gallery_size <= 0) return Status::Ok();
  return AddWorstOutputsGallery(page, sd, ds, *gm, options);
}

}  // namespace

StatusOr<std::string> WriteReport(const eval::EvaluationResults& results, const std::vector<StudyDataset>& studies,
                                  const std::vector<const data::Dataset*>& datasets, const StudyOptions& options) {
  report::ReportBuilder page(options.title);
  for (const auto& [k, v] : options.run_info) page.AddRunInfo(k, v);
  for (const auto& [k, v] : report::MachineInfo()) page.AddRunInfo(k, v);
  POSEWATCH_RETURN_IF_ERROR(report::AddEvaluation(page, results, options.tables));
  for (size_t d = 0; d < studies.size(); ++d) {
    POSEWATCH_RETURN_IF_ERROR(AddDatasetFigures(page, studies[d], *datasets[d], options));
    if (const eval::DatasetEvaluation* de = results.Find(studies[d].name)) {
      POSEWATCH_RETURN_IF_ERROR(AddGuaranteeFigure(page, studies[d], *de, options));
    }
  }
  const std::string path = options.out_dir + "/index.html";
  POSEWATCH_RETURN_IF_ERROR(page.Write(path));
  return path;
}

}  // namespace posewatch::pipeline::internal
