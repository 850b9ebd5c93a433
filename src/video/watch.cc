#include "posewatch/video/watch.h"

#include <nlohmann/json.hpp>
#include <opencv2/highgui.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <random>
#include <set>

#include "posewatch/base/file.h"
#include "posewatch/base/logging.h"
#include "posewatch/base/threads.h"
#include "posewatch/eval/table.h"
#include "posewatch/io/csv.h"
#include "posewatch/monitors/estimate_frame.h"
#include "posewatch/render/crop_image.h"
#include "posewatch/report/html.h"
#include "posewatch/report/svg.h"
#include "video/frame_source.h"
#include "video/video_output.h"
#include "video/watch_report.h"

namespace posewatch::video {

namespace {

using Clock = std::chrono::steady_clock;
double MsSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

std::string Fmt(double v, int decimals = 2) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", decimals, v);
  return buf;
}

// A fixed-size uniform sample of crops (reservoir sampling, seeded).
struct Reservoir {
  int capacity = 0;
  int64_t seen = 0;
  std::vector<GalleryCrop> items;
  void Offer(std::mt19937_64* rng, const std::function<GalleryCrop()>& make) {
    ++seen;
    if (capacity <= 0) return;
    if (static_cast<int>(items.size()) < capacity) {
      items.push_back(make());
      return;
    }
    std::uniform_int_distribution<int64_t> pick(0, seen - 1);
    const int64_t j = pick(*rng);
    if (j < capacity) items[static_cast<size_t>(j)] = make();
  }
};

cv::Scalar DecisionColour(bool estimate_valid, monitors::Decision d) {
  if (!estimate_valid) return {160, 160, 160};
  switch (d) {
    case monitors::Decision::kAccept: return {60, 200, 60};
    case monitors::Decision::kReject: return {40, 40, 230};
    case monitors::Decision::kNoThreshold: return {40, 210, 230};
  }
  return {255, 255, 255};
}

// What the annotation says about a person: the rejecting rule, else the first invalid monitor's reason.
std::string Explanation(const estimator::Estimate& e, const monitors::FrameVerdict& v) {
  if (!e.valid) return "no estimate: " + e.reason;
  if (v.decision == monitors::Decision::kReject && !v.decision_reason.empty()) return v.decision_reason;
  for (const monitors::MonitorOutput& o : v.outputs) {
    if (!o.valid) return o.monitor + " invalid: " + o.reason;
  }
  return "";
}

void BlendMask(cv::Mat* image, const cv::Mat& mask, const cv::Scalar& colour, double alpha) {
  if (mask.empty()) return;
  cv::Mat colour_img(image->size(), image->type(), colour);
  cv::Mat blended;
  cv::addWeighted(*image, 1.0 - alpha, colour_img, alpha, 0.0, blended);
  blended.copyTo(*image, mask);
}

void PutLabel(cv::Mat* image, const std::string& text, cv::Point at, const cv::Scalar& colour, double scale) {
  int baseline = 0;
  const cv::Size sz = cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &baseline);
  at.x = std::clamp(at.x, 0, std::max(0, image->cols - sz.width));
  at.y = std::clamp(at.y, sz.height + 2, std::max(sz.height + 2, image->rows - 2));
  cv::rectangle(*image, cv::Point(at.x, at.y - sz.height - 2), cv::Point(at.x + sz.width, at.y + baseline),
                cv::Scalar(0, 0, 0), cv::FILLED);
  cv::putText(*image, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv::LINE_AA);
}

// A box coordinate as a drawing coordinate: clamped before the cast (a float beyond int's range is undefined
// behaviour to cast), far enough outside any frame that the drawing is the same.
int ToPixel(double v) {
  if (!std::isfinite(v)) return 0;
  return static_cast<int>(std::clamp(v, -1e7, 1e7));
}

bool HasDisplay() {
  const char* x = std::getenv("DISPLAY");
  const char* w = std::getenv("WAYLAND_DISPLAY");
  return (x != nullptr && *x != '\0') || (w != nullptr && *w != '\0');
}

base::StatusOr<std::vector<ReferenceCorrelation>> Correlate(const std::vector<PersonRow>& rows,
                                                            const std::vector<std::string>& names,
                                                            const WatchOptions& options) {
  std::vector<ReferenceCorrelation> out;
  for (size_t m = 0; m < names.size(); ++m) {
    ReferenceCorrelation c;
    c.monitor = names[m];
    // A monitor that predicts the Mask IoU is judged by that prediction (as in the evaluation's Table I).
    bool predicts_iou = false;
    for (const PersonRow& r : rows) predicts_iou |= std::isfinite(r.predicted_iou[m]);
    c.signal = predicts_iou ? "predicted IoU" : "badness";
    std::vector<double> x, y;
    for (const PersonRow& r : rows) {
      const double s = predicts_iou ? r.predicted_iou[m] : -r.badness[m];
      if (std::isfinite(s) && std::isfinite(r.real_iou)) {
        x.push_back(s);
        y.push_back(r.real_iou);
      }
    }
    c.n = static_cast<int64_t>(x.size());
    if (c.n >= 3) {
      eval::BootstrapOptions bo;
      bo.replicates = options.bootstrap_replicates;
      bo.seed = options.seed;
      bo.threads = 0;
      POSEWATCH_ASSIGN_OR_RETURN(
          std::vector<eval::Interval> iv,
          eval::BootstrapCI(c.n, 2,
                            [&](const std::vector<int64_t>& idx, double* o) {
                              const std::vector<double> xs = eval::Take(x, idx), ys = eval::Take(y, idx);
                              o[0] = eval::Pearson(xs, ys);
                              o[1] = eval::Spearman(xs, ys);
                            },
                            bo));
      c.pearson = iv[0];
      c.spearman = iv[1];
    }
    out.push_back(c);
  }
  return out;
}

}  // namespace

base::Status WatchOptions::Validate() const {
  if (video_path.empty()) return base::InvalidArgumentError("WatchOptions::video_path: required");
  if (out_dir.empty()) return base::InvalidArgumentError("WatchOptions::out_dir: required");
  if (first_frame < 0) return base::InvalidArgumentError("WatchOptions::first_frame: expected >= 0, found " + std::to_string(first_frame));
  if (end_frame != -1 && end_frame <= first_frame) {
    return base::InvalidArgumentError("WatchOptions::end_frame: expected -1 or > first_frame (" + std::to_string(first_frame) +
                                      "), found " + std::to_string(end_frame));
  }
  if (!(box_expand >= 1.0 && box_expand <= 3.0)) {
    return base::InvalidArgumentError("WatchOptions::box_expand: expected [1, 3], found " + std::to_string(box_expand));
  }
  POSEWATCH_RETURN_IF_ERROR(foreground.Validate());
  if (gallery_size < 0 || gallery_size > 64) return base::InvalidArgumentError("WatchOptions::gallery_size: expected [0, 64], found " + std::to_string(gallery_size));
  if (timeline_tracks < 1 || timeline_tracks > 32) {
    return base::InvalidArgumentError("WatchOptions::timeline_tracks: expected [1, 32], found " + std::to_string(timeline_tracks));
  }
  if (threads < 0) return base::InvalidArgumentError("WatchOptions::threads: expected >= 0, found " + std::to_string(threads));
  if (bootstrap_replicates < 1) return base::InvalidArgumentError("WatchOptions::bootstrap_replicates: expected >= 1");
  return base::Status::Ok();
}

std::vector<std::string> PersonCsvColumns(const std::vector<std::string>& monitor_names) {
  std::vector<std::string> c = {"frame",  "time_s",  "track_id",  "box_x",    "box_y",      "box_w",
                                "box_h",  "crop_cx", "crop_cy",   "crop_scale", "est_valid", "est_reason",
                                "cam_s",  "cam_tx",  "cam_ty",    "betas_l2", "silhouette_px", "real_mask_iou"};
  for (const std::string& m : monitor_names) {
    for (const char* s : {"_badness", "_valid", "_pred_mask_iou", "_pred_mpjpe_mm", "_pred_rec_mm", "_pred_shape_mm", "_ms"}) {
      c.push_back(m + s);
    }
  }
  for (const char* s : {"decision", "reason", "persons_in_frame", "decode_ms", "detect_ms", "track_ms", "estimate_ms",
                        "monitors_ms", "evaluate_ms"}) {
    c.push_back(s);
  }
  return c;
}

std::string WatchSummary::BriefReport() const {
  char buf[512];
  std::snprintf(buf, sizeof(buf),
                "%lld frames, %lld person-frames (%lld tracks, up to %.0f people per frame), %lld accepted, %lld "
                "rejected, %lld without an estimate; %.1f frames/s (%.1f ms/frame: decode %.1f, detect %.1f, "
                "track %.2f, estimate %.1f, monitors %.1f, reference %.1f, annotate %.1f)",
                static_cast<long long>(frames), static_cast<long long>(person_frames), static_cast<long long>(tracks),
                max_persons_per_frame, static_cast<long long>(accepted), static_cast<long long>(rejected),
                static_cast<long long>(estimator_invalid), loop_fps, per_frame.total_ms, per_frame.decode_ms,
                per_frame.detect_ms, per_frame.track_ms, per_frame.estimate_ms, per_frame.monitors_ms,
                per_frame.reference_ms, per_frame.annotate_ms);
  return buf;
}

std::string WatchSummary::ToJson() const {
  auto iv = [](const eval::Interval& i) {
    auto num = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
    return nlohmann::json{{"estimate", num(i.estimate)}, {"lo", num(i.lo)}, {"hi", num(i.hi)}};
  };
  nlohmann::json j;
  j["video"] = video_path;
  j["width"] = width;
  j["height"] = height;
  j["video_fps"] = video_fps;
  j["detector"] = detector;
  j["frames"] = frames;
  j["person_frames"] = person_frames;
  j["tracks"] = tracks;
  j["accepted"] = accepted;
  j["rejected"] = rejected;
  j["estimator_invalid"] = estimator_invalid;
  j["with_reference"] = with_reference;
  j["max_persons_per_frame"] = max_persons_per_frame;
  j["loop_fps"] = loop_fps;
  j["monitors"] = monitors;
  j["per_frame_ms"] = {{"decode", per_frame.decode_ms},     {"detect", per_frame.detect_ms},
                       {"track", per_frame.track_ms},       {"estimate", per_frame.estimate_ms},
                       {"monitors", per_frame.monitors_ms}, {"reference", per_frame.reference_ms},
                       {"annotate", per_frame.annotate_ms}, {"total", per_frame.total_ms}};
  nlohmann::json cs = nlohmann::json::array();
  for (const ReferenceCorrelation& c : correlations) {
    cs.push_back({{"monitor", c.monitor}, {"signal", c.signal}, {"n", c.n}, {"pearson", iv(c.pearson)},
                  {"spearman", iv(c.spearman)}});
  }
  j["real_mask_iou_correlations"] = cs;
  return j.dump(2) + "\n";
}

base::StatusOr<VideoInfo> ProbeVideo(const std::string& path) {
  POSEWATCH_ASSIGN_OR_RETURN(VideoSource source, VideoSource::Open(path));
  return VideoInfo{source.width(), source.height(), source.fps(), source.frame_count()};
}

base::StatusOr<WatchSummary> WatchVideo(const WatchOptions& options, PersonDetector& detector, Tracker& tracker,
                                        const estimator::ImageEstimator& estimator,
                                        const monitors::MonitorSuite& suite) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  POSEWATCH_ASSIGN_OR_RETURN(VideoSource source, VideoSource::Open(options.video_path));
  POSEWATCH_RETURN_IF_ERROR(base::CheckOutputDirectory(options.out_dir));
  // A run that fails leaves no empty --out behind.
  base::CreatedDirectories folders;
  POSEWATCH_RETURN_IF_ERROR(folders.Create(options.out_dir));
  const std::string crops_dir = options.out_dir + "/crops";
  POSEWATCH_RETURN_IF_ERROR(folders.Create(crops_dir));

  WatchSummary summary;
  summary.video_path = options.video_path;
  summary.width = source.width();
  summary.height = source.height();
  summary.video_fps = source.fps();
  summary.detector = detector.name();
  summary.monitors = suite.monitor_names();
  const std::vector<std::string>& names = summary.monitors;
  const int num_monitors = static_cast<int>(names.size());
  const int64_t to_watch =
      options.end_frame < 0
          ? (source.frame_count() > 0 ? std::max<int64_t>(0, source.frame_count() - options.first_frame) : 0)
          : options.end_frame - options.first_frame;

  std::unique_ptr<AnnotatedVideoWriter> writer;
  if (options.write_video) {
    POSEWATCH_ASSIGN_OR_RETURN(writer, AnnotatedVideoWriter::Open(options.out_dir + "/annotated.avi", source.fps(),
                                                                  cv::Size(source.width(), source.height())));
  }
  const bool live = options.live && HasDisplay();
  if (options.live && !live) {
    POSEWATCH_LOG(kWarning) << "watch --live: no display ($DISPLAY unset); not showing frames";
  }

  io::CsvTable csv(PersonCsvColumns(names), options.out_dir + "/persons.csv");
  std::map<int64_t, monitors::StreamState> streams;  // per track id
  std::vector<PersonRow> rows;
  std::set<int64_t> track_ids;
  std::mt19937_64 rng(options.seed);
  Reservoir accepted_crops, rejected_crops;
  accepted_crops.capacity = rejected_crops.capacity = options.gallery_size;
  StageTimes sum;
  std::vector<std::vector<std::string>> pending;  // this frame's CSV rows
  const int monitors_col = csv.num_columns() - 2;

  int64_t watched = 0;
  int64_t index = 0;
  DetectedFrames frames(&source, &detector, options.foreground, options.first_frame, options.end_frame,
                        options.overlap_detection);
  std::vector<monitors::PreparedFrame> prepared;  // per person of the current frame; buffers reused across frames
  Clock::time_point watch_start = Clock::now();
  while (true) {
    DetectedFrame df = frames.Next();
    POSEWATCH_RETURN_IF_ERROR(df.status);
    if (df.end) break;
    if (watched == 0) watch_start = Clock::now();  // the frames before first_frame are not timed
    index = df.index;
    const cv::Mat& frame = df.image;
    const std::vector<Box>& detections = df.detections;
    const cv::Mat& foreground = df.foreground;
    const double decode_ms = df.decode_ms, detect_ms = df.detect_ms;
    Clock::time_point t0;

    t0 = Clock::now();
    const std::vector<TrackedBox> people = tracker.Update(detections);
    const double track_ms = MsSince(t0);

    t0 = Clock::now();
    std::vector<estimator::EstimateRequest> requests;
    requests.reserve(people.size());
    for (const TrackedBox& p : people) requests.push_back({frame, CropWindowForBox(p.box, options.box_expand)});
    const std::vector<estimator::Estimate> estimates =
        requests.empty() ? std::vector<estimator::Estimate>{} : estimator.EstimateBatch(requests);
    const double estimate_ms = MsSince(t0);

    if (options.segmentation) POSEWATCH_RETURN_IF_ERROR(options.segmentation->SetFrame(index, foreground));
    const double t_s = source.fps() > 0 ? static_cast<double>(index) / source.fps() : NAN;
    cv::Mat annotated = writer || live ? frame.clone() : cv::Mat();
    double monitors_ms = 0.0, reference_ms = 0.0, annotate_ms = 0.0;
    // The monitors over the frame's people (each track has its own StreamState: TimeM's history of that id), then
    // the reference of each.
    const size_t n_people = people.size();
    std::vector<monitors::Frame> mframes(n_people);
    std::vector<monitors::FrameVerdict> verdicts(n_people);
    std::vector<double> evaluate_ms(n_people, 0.0), real_ious(n_people, NAN);
    std::vector<monitors::StreamState*> states(n_people);
    for (size_t i = 0; i < n_people; ++i) {
      mframes[i] = monitors::ToMonitorFrame(requests[i], estimates[i], people[i].track_id, t_s, index);
      states[i] = &streams[people[i].track_id];
    }
    t0 = Clock::now();
    // One call for the frame's people: ATOM runs one batch-N pass, the other monitors person by person in parallel.
    verdicts = suite.EvaluateBatch(mframes, states, &prepared, options.threads);
    for (size_t i = 0; i < n_people; ++i) evaluate_ms[i] = verdicts[i].total_ms;
    monitors_ms = MsSince(t0);
    t0 = Clock::now();
    for (size_t i = 0; i < n_people; ++i) {
      if (estimates[i].valid && prepared[i].silhouette_ok) {
        real_ious[i] = RealMaskIoU(prepared[i].silhouette, foreground, people[i].box, requests[i].box);
      }
    }
    reference_ms = MsSince(t0);
    for (size_t i = 0; i < n_people; ++i) {
      const TrackedBox& p = people[i];
      const estimator::Estimate& e = estimates[i];
      const monitors::FrameVerdict& v = verdicts[i];
      const monitors::PreparedFrame& pf = prepared[i];
      const double real_iou = real_ious[i];

      // CSV row.
      std::vector<std::string> cells;
      auto num = [&](double x) { cells.push_back(io::FormatCsvDouble(x)); };
      cells.push_back(std::to_string(index));
      num(t_s);
      cells.push_back(std::to_string(p.track_id));
      num(p.box.x), num(p.box.y), num(p.box.width), num(p.box.height);
      num(requests[i].box.center_px.x()), num(requests[i].box.center_px.y()), num(requests[i].box.scale);
      cells.push_back(e.valid ? "1" : "0");
      cells.push_back(e.reason);
      num(e.valid ? e.camera.s : NAN), num(e.valid ? e.camera.tx : NAN), num(e.valid ? e.camera.ty : NAN);
      double b2 = 0.0;
      for (float b : e.betas) b2 += static_cast<double>(b) * b;
      num(e.valid ? std::sqrt(b2) : NAN);
      cells.push_back(std::to_string(pf.silhouette_area));
      num(real_iou);
      PersonRow row;
      row.frame = index;
      row.track_id = p.track_id;
      row.real_iou = real_iou;
      row.decision = v.decision;
      for (int m = 0; m < num_monitors; ++m) {
        const monitors::MonitorOutput* o = m < static_cast<int>(v.outputs.size()) ? &v.outputs[m] : nullptr;
        const bool ok = o != nullptr && o->valid;
        num(ok ? o->badness : NAN);
        cells.push_back(ok ? "1" : "0");
        num(ok ? o->predicted.mask_iou : NAN), num(ok ? o->predicted.mpjpe_mm : NAN);
        num(ok ? o->predicted.rec_mm : NAN), num(ok ? o->predicted.shape_mm : NAN);
        num(o != nullptr ? o->time_ms : NAN);
        row.badness.push_back(ok ? o->badness : NAN);
        row.predicted_iou.push_back(ok ? o->predicted.mask_iou : NAN);
      }
      cells.push_back(std::string(monitors::ToString(v.decision)));
      cells.push_back(Explanation(e, v));
      cells.push_back(std::to_string(people.size()));
      num(decode_ms), num(detect_ms), num(track_ms), num(estimate_ms);
      cells.push_back("");  // monitors_ms: the frame's total, filled in below
      num(evaluate_ms[i]);
      pending.push_back(std::move(cells));
      rows.push_back(std::move(row));
      track_ids.insert(p.track_id);
      summary.estimator_invalid += !e.valid;
      summary.rejected += v.decision == monitors::Decision::kReject;
      summary.accepted += v.decision == monitors::Decision::kAccept;
      summary.with_reference += std::isfinite(real_iou);

      // Annotation and gallery.
      t0 = Clock::now();
      const cv::Scalar colour = DecisionColour(e.valid, v.decision);
      if (!annotated.empty()) {
        if (e.valid && pf.silhouette_ok) {
          BlendMask(&annotated, render::UncropMask(pf.silhouette, requests[i].box, frame.cols, frame.rows),
                    colour, 0.45);
        }
        const cv::Rect r(ToPixel(p.box.x), ToPixel(p.box.y), ToPixel(p.box.width), ToPixel(p.box.height));
        cv::rectangle(annotated, r, colour, 1);
        PutLabel(&annotated, "id " + std::to_string(p.track_id), cv::Point(r.x, r.y - 2), colour, 0.4);
        const std::string why = Explanation(e, v);
        if (!why.empty()) PutLabel(&annotated, why.substr(0, 40), cv::Point(r.x, r.y + r.height + 12), colour, 0.33);
      }
      if (e.valid && v.decision != monitors::Decision::kNoThreshold) {
        Reservoir& res = v.decision == monitors::Decision::kReject ? rejected_crops : accepted_crops;
        res.Offer(&rng, [&] {
          cv::Mat crop;
          cv::cvtColor(pf.crop_rgb, crop, cv::COLOR_RGB2BGR);
          BlendMask(&crop, pf.silhouette, colour, 0.4);
          char caption[160];
          std::snprintf(caption, sizeof(caption), "frame %lld id %lld, real IoU %s", static_cast<long long>(index),
                        static_cast<long long>(p.track_id), std::isfinite(real_iou) ? Fmt(real_iou).c_str() : "n/a");
          return GalleryCrop{crop, std::string(caption) + (v.decision_reason.empty() ? "" : "; " + v.decision_reason)};
        });
      }
      annotate_ms += MsSince(t0);
    }
    // The frame's monitor total on each of its rows (known only now).
    for (std::vector<std::string>& cells : pending) {
      cells[static_cast<size_t>(monitors_col)] = io::FormatCsvDouble(monitors_ms);
      POSEWATCH_RETURN_IF_ERROR(csv.AddRow(std::move(cells)));
    }
    pending.clear();
    t0 = Clock::now();
    if (!annotated.empty()) {
      PutLabel(&annotated, "frame " + std::to_string(index) + "  people " + std::to_string(people.size()),
               cv::Point(4, 16), cv::Scalar(255, 255, 255), 0.45);
      if (writer) POSEWATCH_RETURN_IF_ERROR(writer->Write(annotated));
      if (live) {
        try {
          cv::imshow("posewatch watch", annotated);
          cv::waitKey(1);
        } catch (const cv::Exception& e) {
          POSEWATCH_LOG(kWarning) << "watch --live: cannot show the window: " << e.what();
        }
      }
    }
    annotate_ms += MsSince(t0);
    sum.decode_ms += decode_ms;
    sum.detect_ms += detect_ms;
    sum.track_ms += track_ms;
    sum.estimate_ms += estimate_ms;
    sum.monitors_ms += monitors_ms;
    sum.reference_ms += reference_ms;
    sum.annotate_ms += annotate_ms;
    summary.max_persons_per_frame = std::max<double>(summary.max_persons_per_frame, people.size());
    ++watched;
    const double fps_so_far = 1000.0 * static_cast<double>(watched) / std::max(1e-3, MsSince(watch_start));
    if (!base::ReportProgress(options.progress, {"watch", watched, to_watch, Fmt(fps_so_far, 1) + " frames/s"}) ||
        base::CancellationRequested()) {
      return base::CancelledError("watch: stopped by the caller after " + std::to_string(watched) + " frames");
    }
  }
  const double wall_ms = MsSince(watch_start);
  // The silent ways a video can come up short, said out loud (the run itself is still valid for what it read).
  const int64_t decoded = frames.decoded();
  const bool ended_early = options.end_frame < 0 || decoded < options.end_frame;
  if (options.end_frame < 0 && source.frame_count() > 0 && decoded < source.frame_count()) {
    POSEWATCH_LOG(kWarning) << "video " << options.video_path << ": ended after " << decoded << " frames, its "
                            << "container says " << source.frame_count() << " (a truncated or damaged file?); "
                            << "watched " << watched << " frames";
  } else if (options.end_frame >= 0 && decoded < options.end_frame) {
    POSEWATCH_LOG(kWarning) << "video " << options.video_path << ": ended after " << decoded
                            << " frames, before the end frame " << options.end_frame << " asked for; watched "
                            << watched << " frames";
  }
  if (ended_early) {
    const std::string beyond = detector.InputBeyondVideo(decoded);
    if (!beyond.empty()) {
      POSEWATCH_LOG(kWarning) << beyond;
    }
  }
  if (watched == 0) {
    return base::InvalidArgumentError("watch: " + options.video_path + " has no frame in the range asked for (first frame " +
                                      std::to_string(options.first_frame) + ", the video has " + std::to_string(frames.decoded()) +
                                      ")");
  }
  summary.frames = watched;
  summary.person_frames = static_cast<int64_t>(rows.size());
  summary.tracks = static_cast<int64_t>(track_ids.size());
  const double n = static_cast<double>(watched);
  summary.per_frame = {sum.decode_ms / n, sum.detect_ms / n,    sum.track_ms / n,   sum.estimate_ms / n,
                       sum.monitors_ms / n, sum.reference_ms / n, sum.annotate_ms / n, wall_ms / n};
  summary.loop_fps = wall_ms > 0 ? 1000.0 * n / wall_ms : 0.0;
  POSEWATCH_ASSIGN_OR_RETURN(summary.correlations, Correlate(rows, names, options));

  // Outputs.
  POSEWATCH_RETURN_IF_ERROR(io::WriteCsv(options.out_dir + "/persons.csv", csv));
  if (writer) POSEWATCH_RETURN_IF_ERROR(writer->Commit());
  POSEWATCH_RETURN_IF_ERROR(base::WriteFileAtomically(options.out_dir + "/summary.json", summary.ToJson()));
  POSEWATCH_RETURN_IF_ERROR(WriteWatchReport(options, summary, rows, accepted_crops.items, rejected_crops.items));
  folders.Keep();
  return summary;
}

}  // namespace posewatch::video
