#include "posewatch/synth/statistics.h"

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "posewatch/base/file.h"
#include "posewatch/base/json_reader.h"
#include "posewatch/base/rng.h"
#include "posewatch/base/threads.h"
#include "posewatch/body/body_model.h"
#include "posewatch/geometry/camera.h"
#include "posewatch/io/npy.h"
#include "posewatch/metrics/losses.h"
#include "posewatch/render/crop_image.h"
#include "posewatch/render/rasterizer.h"
#include "posewatch/synth/estimator.h"
#include "posewatch/synth/failure_classes.h"
#include "posewatch/body/rotation.h"

namespace posewatch::synth {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

base::StatusOr<std::shared_ptr<const body::BodyModel>> ModelFor(const std::string& name) {
  return body::BodyModel::LoadShared(name.empty() ? std::string("builtin") : name);
}

}  // namespace

double SplitStatistics::Quantile(const std::vector<double>& values, double q) {
  std::vector<double> v;
  v.reserve(values.size());
  for (double x : values) {
    if (!std::isnan(x)) v.push_back(x);
  }
  if (v.empty()) return kNaN;
  std::sort(v.begin(), v.end());
  const double pos = std::min(1.0, std::max(0.0, q)) * static_cast<double>(v.size() - 1);
  return v[static_cast<size_t>(std::lround(pos))];
}

MedianInterval MedianOverSequences(const std::vector<double>& values, const std::vector<int64_t>& sequence,
                                   int replicates, uint64_t seed) {
  if (!sequence.empty() && sequence.size() != values.size()) {
    throw std::invalid_argument("MedianOverSequences: " + std::to_string(values.size()) + " values but " +
                                std::to_string(sequence.size()) + " sequence ids");
  }
  MedianInterval out;
  out.median = SplitStatistics::Quantile(values, 0.5);
  if (sequence.empty()) return out;
  // The non-NaN values grouped by sequence, in the order the ids first appear.
  std::map<int64_t, size_t> group_of;
  std::vector<std::vector<double>> groups;
  for (size_t i = 0; i < values.size(); ++i) {
    if (std::isnan(values[i])) continue;
    const auto [it, added] = group_of.emplace(sequence[i], groups.size());
    if (added) groups.emplace_back();
    groups[it->second].push_back(values[i]);
  }
  out.sequences = static_cast<int64_t>(groups.size());
  if (groups.size() < 2 || replicates < 1) return out;
  const base::Rng rng(seed);
  std::vector<double> medians;
  medians.reserve(static_cast<size_t>(replicates));
  std::vector<double> drawn;
  for (int b = 0; b < replicates; ++b) {
    base::Rng r = rng.Fork(static_cast<uint64_t>(b));
    drawn.clear();
    for (size_t k = 0; k < groups.size(); ++k) {
      const std::vector<double>& g = groups[r.UniformInt(static_cast<uint64_t>(groups.size()))];
      drawn.insert(drawn.end(), g.begin(), g.end());
    }
    medians.push_back(SplitStatistics::Quantile(drawn, 0.5));
  }
  out.lo = SplitStatistics::Quantile(medians, 0.025);
  out.hi = SplitStatistics::Quantile(medians, 0.975);
  return out;
}

double SplitStatistics::FailureRate() const {
  if (failure.empty()) return kNaN;
  int64_t failed = 0;
  for (const std::string& f : failure) failed += (f != "none");
  return static_cast<double>(failed) / static_cast<double>(failure.size());
}

namespace {

// The steps of ComputeSplitStatistics, in the order it runs them.

// The split's domain and estimator from meta.json (when there is one); the body model too, unless one is given.
base::Status ReadSplitMeta(const std::string& dir, SplitStatistics* st, std::string* model_name) {
  if (!base::PathExists(dir + "/meta.json")) return base::Status::Ok();
  POSEWATCH_ASSIGN_OR_RETURN(const nlohmann::json meta, base::ReadJsonFile(dir + "/meta.json"));
  try {
    if (meta.contains("domain") && meta["domain"].is_string()) st->domain = meta["domain"].get<std::string>();
    if (meta.contains("estimator") && meta["estimator"].is_string()) st->estimator = meta["estimator"].get<std::string>();
    if (model_name->empty() && meta.contains("body_model") && meta["body_model"].is_string()) {
      *model_name = meta["body_model"].get<std::string>();
    }
  } catch (const std::exception& e) {
    return base::DataLossError(dir + "/meta.json: not valid JSON: " + e.what());
  }
  return base::Status::Ok();
}

// What every sample's measurement reads: the split's arrays and, for the post-hoc classification, the true
// rotations and their mean pose.
struct SplitInputs {
  std::vector<std::string> maskname;
  io::Array<double> center, scale;
  io::Array<float> S, cams, verts;
  /// The post-hoc classification needs the rotations of both; a split without them is not classified.
  bool classify = false;
  io::Array<float> pred_rot;
  std::vector<body::RotationSet> truths;
  body::RotationSet reference = body::IdentityRotations();
};

// The split's arrays (and its drawn failure modes, into st->failure), checked against the body model's size.
base::Status ReadSplitInputs(const std::string& dir, int64_t V, SplitInputs* in, SplitStatistics* st) {
  POSEWATCH_ASSIGN_OR_RETURN(io::NpzReader ds, io::NpzReader::Open(dir + "/dataset.npz"));
  POSEWATCH_ASSIGN_OR_RETURN(io::NpzReader pr, io::NpzReader::Open(dir + "/predictions.npz"));
  POSEWATCH_ASSIGN_OR_RETURN(in->maskname, ds.GetStrings("maskname", {-1}));
  const int64_t n = static_cast<int64_t>(in->maskname.size());
  POSEWATCH_ASSIGN_OR_RETURN(in->center, ds.GetFloat64("center", {n, 2}));
  POSEWATCH_ASSIGN_OR_RETURN(in->scale, ds.GetFloat64("scale", {n}));
  POSEWATCH_ASSIGN_OR_RETURN(in->S, ds.GetFloat32("S", {n, 24, 4}));
  if (ds.Has("failure_mode")) { POSEWATCH_ASSIGN_OR_RETURN(st->failure, ds.GetStrings("failure_mode", {n})); }
  if (ds.Has("seq_id")) {
    POSEWATCH_ASSIGN_OR_RETURN(const io::Array<int64_t> seq, ds.GetInt64("seq_id", {n}));
    st->sequence = seq.data;
  }
  POSEWATCH_ASSIGN_OR_RETURN(in->cams, pr.GetFloat32("pred_camera", {n, 3}));
  POSEWATCH_ASSIGN_OR_RETURN(in->verts, pr.GetFloat32("pred_vertices", {n, V, 3}));
  in->classify = ds.Has("pose") && pr.Has("pred_rotmat");
  if (in->classify) {
    POSEWATCH_ASSIGN_OR_RETURN(const io::Array<float> gt_pose, ds.GetFloat32("pose", {n, 72}));
    POSEWATCH_ASSIGN_OR_RETURN(in->pred_rot, pr.GetFloat32("pred_rotmat", {n, 24, 3, 3}));
    in->truths.resize(static_cast<size_t>(n));
    for (int64_t i = 0; i < n; ++i) in->truths[static_cast<size_t>(i)] = body::PoseToRotations(gt_pose.data.data() + i * 72);
    in->reference = MeanPose(in->truths);
    st->failure_class.assign(static_cast<size_t>(n), std::string(ToString(FailureClass::kNone)));
  }
  return base::Status::Ok();
}

// Sample i's MPJPE, REC and mask IoU, and its post-hoc class when the split is classified.
base::Status MeasureSample(int64_t i, const std::string& dir, const SplitInputs& in, const body::BodyModel& model,
                           const FailureClassOptions& classes, SplitStatistics* st) {
  const int64_t V = model.num_vertices();
  const geometry::Points3f pv = Eigen::Map<const geometry::Points3f>(in.verts.data.data() + i * V * 3, V, 3);
  auto j17 = model.Regress("h36m", pv);
  if (!j17.ok()) return j17.status();
  metrics::GtJoints24 s24;
  std::copy_n(in.S.data.data() + i * 96, 96, s24.data());
  const metrics::JointLosses jl = metrics::ComputeJointLosses(*j17, s24);
  st->mpjpe_mm[static_cast<size_t>(i)] = jl.mpjpe_mm;
  st->rec_mm[static_cast<size_t>(i)] = jl.rec_mm;
  const std::string mask_path = dir + "/" + in.maskname[static_cast<size_t>(i)];
  const cv::Mat gt = cv::imread(mask_path, cv::IMREAD_GRAYSCALE);
  if (gt.empty()) return base::NotFoundError(mask_path + ": cannot read mask listed in 'maskname'");
  const geometry::WeakPerspectiveCamera cam{in.cams.data[static_cast<size_t>(3 * i)],
                                            in.cams.data[static_cast<size_t>(3 * i + 1)],
                                            in.cams.data[static_cast<size_t>(3 * i + 2)]};
  geometry::CropWindow win;
  win.center_px =
      Eigen::Vector2d(in.center.data[static_cast<size_t>(2 * i)], in.center.data[static_cast<size_t>(2 * i + 1)]);
  win.scale = in.scale.data[static_cast<size_t>(i)];
  cv::Mat pred = cv::Mat::zeros(gt.rows, gt.cols, CV_8UC1);
  if (cam.IsFinite() && win.IsValid()) {
    auto sil = render::RenderSilhouetteWeak(pv, model.faces(), cam);
    if (!sil.ok()) return sil.status();
    const cv::Mat full = render::UncropMask(*sil, win, gt.cols, gt.rows);
    if (!full.empty()) pred = full;
  }
  st->mask_iou[static_cast<size_t>(i)] =
      metrics::MaskIoU(pred.ptr<uint8_t>(), gt.ptr<uint8_t>(), static_cast<int64_t>(gt.total()));
  if (in.classify) {
    FailureInput fi;
    for (int j = 0; j < 24; ++j) {
      fi.pred_rotmat[static_cast<size_t>(j)] =
          Eigen::Map<const Eigen::Matrix<float, 3, 3, Eigen::RowMajor>>(in.pred_rot.data.data() + i * 216 + j * 9);
    }
    fi.truth_rotmat = in.truths[static_cast<size_t>(i)];
    fi.pred_joints_h36m = *j17;
    fi.truth_s24 = s24;
    fi.mask_iou = st->mask_iou[static_cast<size_t>(i)];
    fi.reference = in.reference;
    st->failure_class[static_cast<size_t>(i)] = std::string(ToString(ClassifyPrediction(fi, classes).failure_class));
  }
  return base::Status::Ok();
}

}  // namespace

base::StatusOr<SplitStatistics> ComputeSplitStatistics(const std::string& dir, const std::string& body_model,
                                                      const FailureClassOptions& classes) {
  POSEWATCH_RETURN_IF_ERROR(classes.Validate());
  SplitStatistics st;
  st.dir = dir;
  std::string model_name = body_model;
  POSEWATCH_RETURN_IF_ERROR(ReadSplitMeta(dir, &st, &model_name));
  POSEWATCH_ASSIGN_OR_RETURN(std::shared_ptr<const body::BodyModel> model, ModelFor(model_name));
  SplitInputs in;
  POSEWATCH_RETURN_IF_ERROR(ReadSplitInputs(dir, model->num_vertices(), &in, &st));
  const int64_t n = static_cast<int64_t>(in.maskname.size());

  st.mpjpe_mm.assign(static_cast<size_t>(n), kNaN);
  st.rec_mm.assign(static_cast<size_t>(n), kNaN);
  st.mask_iou.assign(static_cast<size_t>(n), kNaN);
  std::mutex mutex;
  base::Status first_error;
  base::ParallelFor(n, [&](int64_t i) {
    base::Status s = MeasureSample(i, dir, in, *model, classes, &st);
    if (s.ok()) return;
    std::lock_guard<std::mutex> lock(mutex);
    if (first_error.ok()) first_error = std::move(s);
  });
  if (!first_error.ok()) return first_error;
  // A learned estimator has no drawn failures: its failures are the post-hoc classes (of the predictions.npz
  // as it is now, which `estimate` may have replaced).
  if (st.posthoc() && in.classify) st.failure = st.failure_class;
  for (const std::string& f : st.failure) ++st.failure_counts[f];
  return st;
}

std::string StatisticsTableMarkdown(const std::vector<SplitStatistics>& splits) {
  std::ostringstream os;
  os << "| split | N | MPJPE median [95 % CI] / q90 / q99 (mm) | REC median (mm) | mask IoU median [95 % CI] "
        "| failures |";
  // Columns: sim-graphcmr's failure modes for its splits, the post-hoc classes for a learned estimator's.
  bool any_sim = false, any_posthoc = false;
  for (const SplitStatistics& s : splits) (s.posthoc() ? any_posthoc : any_sim) = true;
  std::vector<std::string> modes;
  if (any_sim) {
    for (int m = 1; m < kNumFailureModes; ++m) modes.emplace_back(ToString(static_cast<FailureMode>(m)));
  }
  if (any_posthoc) {
    for (int c = 1; c < kNumFailureClasses; ++c) modes.emplace_back(ToString(static_cast<FailureClass>(c)));
  }
  for (const std::string& m : modes) os << " " << m << " |";
  os << "\n|---|---|---|---|---|---|";
  for (size_t k = 0; k < modes.size(); ++k) os << "---|";
  os << "\n";
  os << std::fixed;
  // "m [lo, hi]", or "m" where there is no interval.
  const auto median_cell = [](const MedianInterval& m, int digits) {
    std::ostringstream c;
    c << std::fixed << std::setprecision(digits) << m.median;
    if (!std::isnan(m.lo)) c << " [" << m.lo << ", " << m.hi << "]";
    return c.str();
  };
  bool any_interval = false;
  for (const SplitStatistics& s : splits) {
    std::string name = s.domain.empty() ? s.dir : s.domain;
    if (s.posthoc()) name += " (" + s.estimator + ")";  // sim-graphcmr splits keep their plain name
    const MedianInterval mpjpe = MedianOverSequences(s.mpjpe_mm, s.sequence);
    const MedianInterval iou = MedianOverSequences(s.mask_iou, s.sequence);
    any_interval = any_interval || !std::isnan(mpjpe.lo);
    os << "| " << name << " | " << s.size() << " | " << median_cell(mpjpe, 0) << " / " << std::setprecision(0)
       << SplitStatistics::Quantile(s.mpjpe_mm, 0.9) << " / " << SplitStatistics::Quantile(s.mpjpe_mm, 0.99) << " | "
       << SplitStatistics::Quantile(s.rec_mm, 0.5) << " | " << median_cell(iou, 2) << " | " << std::setprecision(1)
       << 100.0 * s.FailureRate() << " % |";
    for (const std::string& m : modes) {
      const auto it = s.failure_counts.find(m);
      const double c = it == s.failure_counts.end() ? 0.0 : static_cast<double>(it->second);
      os << " " << std::setprecision(1) << 100.0 * c / std::max<int64_t>(1, s.size()) << " % |";
    }
    os << "\n";
  }
  if (any_interval) {
    os << "\nIntervals: 95 % percentile bootstrap of the median over each split's sequences (1 000 resamples of whole "
          "sequences; frames of one sequence are not independent).\n";
  }
  return os.str();
}

namespace {

// One panel of DrawErrorHistograms: a histogram of one per-sample value over every split.
struct HistogramPanel {
  const char* title;
  double lo, hi;
  int bins;
  bool overflow;  ///< the last bin holds everything above hi (and the axis says "+")
  std::vector<double> SplitStatistics::*values;
  const char* unit;
};

// Each split's histogram of the panel's value, normalised to fractions; *ymax is the plot's height (the largest
// fraction and a margin).
std::vector<std::vector<double>> NormalisedHistograms(const std::vector<SplitStatistics>& splits,
                                                      const HistogramPanel& P, double* ymax) {
  std::vector<std::vector<double>> hist(splits.size(), std::vector<double>(static_cast<size_t>(P.bins), 0.0));
  *ymax = 0.0;
  for (size_t s = 0; s < splits.size(); ++s) {
    const std::vector<double>& v = splits[s].*(P.values);
    int64_t used = 0;
    for (double x : v) {
      if (std::isnan(x)) continue;
      int b = static_cast<int>(std::floor((x - P.lo) / (P.hi - P.lo) * P.bins));
      if (b >= P.bins) b = P.bins - 1;  // overflow bin (MPJPE) / IoU = 1
      b = std::max(0, b);
      hist[s][static_cast<size_t>(b)] += 1.0;
      ++used;
    }
    for (double& h : hist[s]) {
      h /= std::max<int64_t>(1, used);
      *ymax = std::max(*ymax, h);
    }
  }
  *ymax = std::max(*ymax, 1e-9) * 1.1;
  return hist;
}

// Split s's bars, median marker and legend line in the panel's box [x0, x1] x [y0, y1].
void DrawSplitHistogram(const SplitStatistics& split, size_t s, const std::vector<double>& hist, double ymax,
                        const HistogramPanel& P, int p, int x0, int x1, int y0, int y1, cv::Mat* img) {
  static const cv::Scalar kColours[] = {cv::Scalar(200, 120, 40), cv::Scalar(40, 130, 240), cv::Scalar(60, 170, 60),
                                        cv::Scalar(160, 60, 160)};
  const double bw = static_cast<double>(x1 - x0) / P.bins;
  const cv::Scalar col = kColours[s % 4];
  cv::Mat layer = img->clone();
  for (int b = 0; b < P.bins; ++b) {
    const int bx0 = x0 + static_cast<int>(b * bw), bx1 = x0 + static_cast<int>((b + 1) * bw);
    const int by = y1 - static_cast<int>(hist[static_cast<size_t>(b)] / ymax * (y1 - y0));
    cv::rectangle(layer, cv::Point(bx0, by), cv::Point(bx1, y1), col, cv::FILLED);
  }
  cv::addWeighted(layer, 0.45, *img, 0.55, 0.0, *img);
  // Median marker.
  const double med = SplitStatistics::Quantile(split.*(P.values), 0.5);
  if (!std::isnan(med)) {
    const int mx = x0 + static_cast<int>((std::min(P.hi, med) - P.lo) / (P.hi - P.lo) * (x1 - x0));
    cv::line(*img, cv::Point(mx, y0), cv::Point(mx, y1), col, 2, cv::LINE_AA);
  }
  std::ostringstream legend;
  legend << (split.domain.empty() ? split.dir : split.domain) << " (N=" << split.size() << ", median " << std::fixed
         << std::setprecision(P.overflow ? 0 : 2) << med << (P.overflow ? " mm)" : ")");
  // Legend away from the bulk of the data: top right for errors, top left for IoU.
  const int lx = p == 0 ? x1 - 245 : x0 + 8;
  cv::putText(*img, legend.str(), cv::Point(lx, y0 + 18 + 18 * static_cast<int>(s)), cv::FONT_HERSHEY_SIMPLEX, 0.45,
              col, 1, cv::LINE_AA);
}

// The panel's title, x-axis ticks and y-axis label.
void DrawPanelAxes(const HistogramPanel& P, int panel_left, int x0, int x1, int y0, int y1, cv::Mat* img) {
  cv::putText(*img, P.title, cv::Point(x0 + (x1 - x0) / 2 - 40, y0 - 10), cv::FONT_HERSHEY_SIMPLEX, 0.5,
              cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  for (int t = 0; t <= 4; ++t) {
    const double v = P.lo + (P.hi - P.lo) * t / 4.0;
    const int tx = x0 + (x1 - x0) * t / 4;
    cv::line(*img, cv::Point(tx, y1), cv::Point(tx, y1 + 4), cv::Scalar(0, 0, 0), 1);
    std::ostringstream label;
    label << std::fixed << std::setprecision(P.overflow ? 0 : 2) << v << (P.overflow && t == 4 ? "+" : "");
    cv::putText(*img, label.str(), cv::Point(tx - 12, y1 + 18), cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 1,
                cv::LINE_AA);
  }
  cv::putText(*img, "fraction", cv::Point(panel_left + 4, y0 + 10), cv::FONT_HERSHEY_SIMPLEX, 0.35,
              cv::Scalar(80, 80, 80), 1, cv::LINE_AA);
}

}  // namespace

base::StatusOr<cv::Mat> DrawErrorHistograms(const std::vector<SplitStatistics>& splits, int width, int height) {
  if (splits.empty()) return base::InvalidArgumentError("DrawErrorHistograms: no splits given");
  if (width < 320 || height < 200 || width > 8192 || height > 8192) {
    return base::InvalidArgumentError("DrawErrorHistograms: size must be within 320x200 .. 8192x8192, found " +
                                      std::to_string(width) + "x" + std::to_string(height));
  }
  cv::Mat img(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  const int panel_w = width / 2;
  const HistogramPanel panels[2] = {{"MPJPE (mm)", 0.0, 400.0, 40, true, &SplitStatistics::mpjpe_mm, "mm"},
                                    {"mask IoU", 0.0, 1.0, 40, false, &SplitStatistics::mask_iou, ""}};
  for (int p = 0; p < 2; ++p) {
    const HistogramPanel& P = panels[p];
    const int x0 = p * panel_w + 50, x1 = (p + 1) * panel_w - 15, y0 = 30, y1 = height - 40;
    double ymax = 0.0;
    const std::vector<std::vector<double>> hist = NormalisedHistograms(splits, P, &ymax);
    cv::rectangle(img, cv::Point(x0, y0), cv::Point(x1, y1), cv::Scalar(0, 0, 0), 1);
    for (size_t s = 0; s < splits.size(); ++s) {
      DrawSplitHistogram(splits[s], s, hist[s], ymax, P, p, x0, x1, y0, y1, &img);
    }
    DrawPanelAxes(P, p * panel_w, x0, x1, y0, y1, &img);
  }
  return img;
}

}  // namespace posewatch::synth
