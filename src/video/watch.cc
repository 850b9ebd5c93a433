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
#include <optional>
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
#include "video/annotation.h"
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

// What the annotation says about a person: the rejecting rule, else the first invalid monitor's reason.
std::string Explanation(const estimator::Estimate& e, const monitors::FrameVerdict& v) {
  if (!e.valid) return "no estimate: " + e.reason;
  if (v.decision == monitors::Decision::kReject && !v.decision_reason.empty()) return v.decision_reason;
  for (const monitors::MonitorOutput& o : v.outputs) {
    if (!o.valid) return o.monitor + " invalid: " + o.reason;
  }
  return "";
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

double WatchSummary::LoopFpsUpTo(int max_people) const {
  int64_t frames_in = 0;
  double ms = 0.0;
  for (const PeopleFrameTime& t : by_people) {
    if (t.people > max_people) continue;
    frames_in += t.frames;
    ms += t.mean_ms * static_cast<double>(t.frames);
  }
  return ms > 0 ? 1000.0 * static_cast<double>(frames_in) / ms : 0.0;
}

std::string WatchSummary::BriefReport() const {
  char buf[600];
  std::snprintf(buf, sizeof(buf),
                "%lld frames, %lld person-frames (%lld tracks, up to %.0f people per frame), %lld accepted, %lld "
                "rejected, %lld without an estimate; %.1f frames/s (%.1f ms/frame: decode %.1f, detect %.1f, "
                "track %.2f, estimate %.1f, monitors %.1f, reference %.1f, annotate %.1f on its own thread); "
                "%.1f frames/s on frames with <= 5 people",
                static_cast<long long>(frames), static_cast<long long>(person_frames), static_cast<long long>(tracks),
                max_persons_per_frame, static_cast<long long>(accepted), static_cast<long long>(rejected),
                static_cast<long long>(estimator_invalid), loop_fps, per_frame.total_ms, per_frame.decode_ms,
                per_frame.detect_ms, per_frame.track_ms, per_frame.estimate_ms, per_frame.monitors_ms,
                per_frame.reference_ms, per_frame.annotate_ms, LoopFpsUpTo(5));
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
  j["loop_fps_up_to_5_people"] = LoopFpsUpTo(5);
  nlohmann::json bp = nlohmann::json::array();
  for (const PeopleFrameTime& t : by_people) bp.push_back({{"people", t.people}, {"frames", t.frames}, {"mean_ms", t.mean_ms}});
  j["frame_ms_by_people"] = bp;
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

namespace {

// The online loop as its steps. Per frame: Track, Estimate, Judge (the monitors), Reference (the real-video Mask
// IoU), Record (CSV rows, counts, gallery), Annotate (handed to the AnnotationWorker, which draws and writes on a
// thread of its own while the next frame's networks run); decoding and detection of the next frame run ahead on
// DetectedFrames' thread. Finish says how the video ended and writes the outputs.
class WatchLoop {
 public:
  WatchLoop(const WatchOptions& options, PersonDetector& detector, Tracker& tracker,
            const estimator::ImageEstimator& estimator, const monitors::MonitorSuite& suite)
      : options_(options), detector_(detector), tracker_(tracker), estimator_(estimator), suite_(suite) {}

  base::StatusOr<WatchSummary> Run() {
    POSEWATCH_RETURN_IF_ERROR(Open());
    DetectedFrames frames(&*source_, &detector_, options_.foreground, options_.first_frame, options_.end_frame,
                          options_.overlap_detection);
    Clock::time_point frame_end = Clock::now();
    while (true) {
      DetectedFrame df = frames.Next();
      POSEWATCH_RETURN_IF_ERROR(df.status);
      if (df.end) break;
      if (watched_ == 0) watch_start_ = frame_end = Clock::now();  // the frames before first_frame are not timed
      POSEWATCH_RETURN_IF_ERROR(WatchFrame(df));
      const Clock::time_point now = Clock::now();
      RecordFrameTime(people_.size(), std::chrono::duration<double, std::milli>(now - frame_end).count());
      frame_end = now;
      ++watched_;
      const double fps_so_far = 1000.0 * static_cast<double>(watched_) / std::max(1e-3, MsSince(watch_start_));
      if (!base::ReportProgress(options_.progress, {"watch", watched_, to_watch_, Fmt(fps_so_far, 1) + " frames/s"}) ||
          base::CancellationRequested()) {
        return base::CancelledError("watch: stopped by the caller after " + std::to_string(watched_) + " frames");
      }
    }
    if (annotator_) POSEWATCH_RETURN_IF_ERROR(annotator_->Finish());
    const double wall_ms = MsSince(watch_start_);
    POSEWATCH_RETURN_IF_ERROR(SayHowTheVideoEnded(frames.decoded()));
    return Finish(wall_ms);
  }

 private:
  base::Status Open() {
    POSEWATCH_RETURN_IF_ERROR(options_.Validate());
    POSEWATCH_ASSIGN_OR_RETURN(VideoSource source, VideoSource::Open(options_.video_path));
    source_.emplace(std::move(source));
    POSEWATCH_RETURN_IF_ERROR(base::CheckOutputDirectory(options_.out_dir));
    // A run that fails leaves no empty --out behind.
    POSEWATCH_RETURN_IF_ERROR(folders_.Create(options_.out_dir));
    POSEWATCH_RETURN_IF_ERROR(folders_.Create(options_.out_dir + "/crops"));

    summary_.video_path = options_.video_path;
    summary_.width = source_->width();
    summary_.height = source_->height();
    summary_.video_fps = source_->fps();
    summary_.detector = detector_.name();
    summary_.monitors = suite_.monitor_names();
    to_watch_ = options_.end_frame < 0 ? (source_->frame_count() > 0
                                              ? std::max<int64_t>(0, source_->frame_count() - options_.first_frame)
                                              : 0)
                                       : options_.end_frame - options_.first_frame;
    if (options_.write_video) {
      POSEWATCH_ASSIGN_OR_RETURN(writer_,
                                 AnnotatedVideoWriter::Open(options_.out_dir + "/annotated.avi", source_->fps(),
                                                            cv::Size(source_->width(), source_->height())));
    }
    const bool live = options_.live && HasDisplay();
    if (options_.live && !live) {
      POSEWATCH_LOG(kWarning) << "watch --live: no display ($DISPLAY unset); not showing frames";
    }
    if (writer_ || live) annotator_ = std::make_unique<AnnotationWorker>(writer_.get(), live);
    csv_.emplace(PersonCsvColumns(summary_.monitors), options_.out_dir + "/persons.csv");
    rng_.seed(options_.seed);
    accepted_crops_.capacity = rejected_crops_.capacity = options_.gallery_size;
    return base::Status::Ok();
  }

  base::Status WatchFrame(const DetectedFrame& df) {
    index_ = df.index;
    t_s_ = source_->fps() > 0 ? static_cast<double>(index_) / source_->fps() : NAN;
    times_ = StageTimes();
    times_.decode_ms = df.decode_ms;
    times_.detect_ms = df.detect_ms;
    Track(df.detections);
    Estimate(df.image);
    if (options_.segmentation) POSEWATCH_RETURN_IF_ERROR(options_.segmentation->SetFrame(index_, df.foreground));
    Judge();
    Reference(df.foreground);
    POSEWATCH_RETURN_IF_ERROR(Record());
    POSEWATCH_RETURN_IF_ERROR(Annotate(df.image));
    sum_.decode_ms += times_.decode_ms;
    sum_.detect_ms += times_.detect_ms;
    sum_.track_ms += times_.track_ms;
    sum_.estimate_ms += times_.estimate_ms;
    sum_.monitors_ms += times_.monitors_ms;
    sum_.reference_ms += times_.reference_ms;
    summary_.max_persons_per_frame = std::max<double>(summary_.max_persons_per_frame, people_.size());
    return base::Status::Ok();
  }

  void Track(const std::vector<Box>& detections) {
    const Clock::time_point t0 = Clock::now();
    people_ = tracker_.Update(detections);
    times_.track_ms = MsSince(t0);
  }

  void Estimate(const cv::Mat& frame) {
    const Clock::time_point t0 = Clock::now();
    requests_.clear();
    requests_.reserve(people_.size());
    for (const TrackedBox& p : people_) requests_.push_back({frame, CropWindowForBox(p.box, options_.box_expand)});
    estimates_ = requests_.empty() ? std::vector<estimator::Estimate>{} : estimator_.EstimateBatch(requests_);
    times_.estimate_ms = MsSince(t0);
  }

  // The monitors over the frame's people in one call (each track has its own StreamState: TimeM's history of that
  // id): ATOM runs one batch-N pass, the other monitors person by person in parallel.
  void Judge() {
    const size_t n = people_.size();
    std::vector<monitors::Frame> mframes(n);
    std::vector<monitors::StreamState*> states(n);
    for (size_t i = 0; i < n; ++i) {
      mframes[i] = monitors::ToMonitorFrame(requests_[i], estimates_[i], people_[i].track_id, t_s_, index_);
      states[i] = &streams_[people_[i].track_id];
    }
    const Clock::time_point t0 = Clock::now();
    verdicts_ = suite_.EvaluateBatch(mframes, states, &prepared_, options_.threads);
    times_.monitors_ms = MsSince(t0);
  }

  void Reference(const cv::Mat& foreground) {
    const Clock::time_point t0 = Clock::now();
    real_ious_.assign(people_.size(), NAN);
    for (size_t i = 0; i < people_.size(); ++i) {
      if (estimates_[i].valid && prepared_[i].silhouette_ok) {
        real_ious_[i] = RealMaskIoU(prepared_[i].silhouette, foreground, people_[i].box, requests_[i].box);
      }
    }
    times_.reference_ms = MsSince(t0);
  }

  // The CSV rows of the frame's people, the rows the summary correlates, the counts and the gallery's crops.
  base::Status Record() {
    const int num_monitors = static_cast<int>(summary_.monitors.size());
    for (size_t i = 0; i < people_.size(); ++i) {
      const TrackedBox& p = people_[i];
      const estimator::Estimate& e = estimates_[i];
      const monitors::FrameVerdict& v = verdicts_[i];
      const monitors::PreparedFrame& pf = prepared_[i];
      const double real_iou = real_ious_[i];

      std::vector<std::string> cells;
      auto num = [&](double x) { cells.push_back(io::FormatCsvDouble(x)); };
      cells.push_back(std::to_string(index_));
      num(t_s_);
      cells.push_back(std::to_string(p.track_id));
      num(p.box.x), num(p.box.y), num(p.box.width), num(p.box.height);
      num(requests_[i].box.center_px.x()), num(requests_[i].box.center_px.y()), num(requests_[i].box.scale);
      cells.push_back(e.valid ? "1" : "0");
      cells.push_back(e.reason);
      num(e.valid ? e.camera.s : NAN), num(e.valid ? e.camera.tx : NAN), num(e.valid ? e.camera.ty : NAN);
      double b2 = 0.0;
      for (float b : e.betas) b2 += static_cast<double>(b) * b;
      num(e.valid ? std::sqrt(b2) : NAN);
      cells.push_back(std::to_string(pf.silhouette_area));
      num(real_iou);
      PersonRow row;
      row.frame = index_;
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
      cells.push_back(std::to_string(people_.size()));
      num(times_.decode_ms), num(times_.detect_ms), num(times_.track_ms), num(times_.estimate_ms);
      num(times_.monitors_ms);
      num(v.total_ms);
      POSEWATCH_RETURN_IF_ERROR(csv_->AddRow(std::move(cells)));
      rows_.push_back(std::move(row));
      track_ids_.insert(p.track_id);
      summary_.estimator_invalid += !e.valid;
      summary_.rejected += v.decision == monitors::Decision::kReject;
      summary_.accepted += v.decision == monitors::Decision::kAccept;
      summary_.with_reference += std::isfinite(real_iou);
      OfferToGallery(p, e, v, pf, real_iou);
    }
    return base::Status::Ok();
  }

  void OfferToGallery(const TrackedBox& p, const estimator::Estimate& e, const monitors::FrameVerdict& v,
                      const monitors::PreparedFrame& pf, double real_iou) {
    if (!e.valid || v.decision == monitors::Decision::kNoThreshold) return;
    Reservoir& res = v.decision == monitors::Decision::kReject ? rejected_crops_ : accepted_crops_;
    res.Offer(&rng_, [&] {
      cv::Mat crop;
      cv::cvtColor(pf.crop_rgb, crop, cv::COLOR_RGB2BGR);
      BlendMask(&crop, pf.silhouette, DecisionColour(e.valid, v.decision), 0.4);
      char caption[160];
      std::snprintf(caption, sizeof(caption), "frame %lld id %lld, real IoU %s", static_cast<long long>(index_),
                    static_cast<long long>(p.track_id), std::isfinite(real_iou) ? Fmt(real_iou).c_str() : "n/a");
      return GalleryCrop{crop, std::string(caption) + (v.decision_reason.empty() ? "" : "; " + v.decision_reason)};
    });
  }

  // What the annotated frame shows, handed to the worker (the silhouettes copied: the monitors' buffers are
  // reused by the next frame).
  base::Status Annotate(const cv::Mat& frame) {
    if (!annotator_) return base::Status::Ok();
    POSEWATCH_RETURN_IF_ERROR(annotator_->status());
    FrameDrawing d;
    d.frame = frame;
    d.index = index_;
    d.people = people_.size();
    d.persons.reserve(people_.size());
    for (size_t i = 0; i < people_.size(); ++i) {
      const estimator::Estimate& e = estimates_[i];
      PersonDrawing pd;
      pd.x = people_[i].box.x, pd.y = people_[i].box.y;
      pd.width = people_[i].box.width, pd.height = people_[i].box.height;
      pd.track_id = people_[i].track_id;
      pd.colour = DecisionColour(e.valid, verdicts_[i].decision);
      if (e.valid && prepared_[i].silhouette_ok) pd.silhouette = prepared_[i].silhouette.clone();
      pd.window = requests_[i].box;
      pd.explanation = Explanation(e, verdicts_[i]);
      d.persons.push_back(std::move(pd));
    }
    annotator_->Submit(std::move(d));
    return base::Status::Ok();
  }

  // Frame times by the number of people tracked in the frame (the loop's cost grows with them).
  void RecordFrameTime(size_t people, double ms) {
    if (frame_ms_by_people_.size() <= people) frame_ms_by_people_.resize(people + 1);
    frame_ms_by_people_[people].push_back(ms);
  }

  // The silent ways a video can come up short, said out loud (the run itself is still valid for what it read).
  base::Status SayHowTheVideoEnded(int64_t decoded) {
    const bool ended_early = options_.end_frame < 0 || decoded < options_.end_frame;
    if (options_.end_frame < 0 && source_->frame_count() > 0 && decoded < source_->frame_count()) {
      POSEWATCH_LOG(kWarning) << "video " << options_.video_path << ": ended after " << decoded
                              << " frames, its container says " << source_->frame_count()
                              << " (a truncated or damaged file?); watched " << watched_ << " frames";
    } else if (options_.end_frame >= 0 && decoded < options_.end_frame) {
      POSEWATCH_LOG(kWarning) << "video " << options_.video_path << ": ended after " << decoded
                              << " frames, before the end frame " << options_.end_frame << " asked for; watched "
                              << watched_ << " frames";
    }
    if (ended_early) {
      const std::string beyond = detector_.InputBeyondVideo(decoded);
      if (!beyond.empty()) {
        POSEWATCH_LOG(kWarning) << beyond;
      }
    }
    if (watched_ == 0) {
      return base::InvalidArgumentError("watch: " + options_.video_path +
                                        " has no frame in the range asked for (first frame " +
                                        std::to_string(options_.first_frame) + ", the video has " +
                                        std::to_string(decoded) + ")");
    }
    return base::Status::Ok();
  }

  base::StatusOr<WatchSummary> Finish(double wall_ms) {
    summary_.frames = watched_;
    summary_.person_frames = static_cast<int64_t>(rows_.size());
    summary_.tracks = static_cast<int64_t>(track_ids_.size());
    const double n = static_cast<double>(watched_);
    sum_.annotate_ms = annotator_ ? annotator_->busy_ms() : 0.0;
    summary_.per_frame = {sum_.decode_ms / n,   sum_.detect_ms / n,    sum_.track_ms / n,    sum_.estimate_ms / n,
                          sum_.monitors_ms / n, sum_.reference_ms / n, sum_.annotate_ms / n, wall_ms / n};
    summary_.loop_fps = wall_ms > 0 ? 1000.0 * n / wall_ms : 0.0;
    for (size_t people = 0; people < frame_ms_by_people_.size(); ++people) {
      const std::vector<double>& ms = frame_ms_by_people_[people];
      if (ms.empty()) continue;
      double total = 0.0;
      for (double x : ms) total += x;
      summary_.by_people.push_back({static_cast<int>(people), static_cast<int64_t>(ms.size()), total / ms.size()});
    }
    POSEWATCH_ASSIGN_OR_RETURN(summary_.correlations, Correlate(rows_, summary_.monitors, options_));

    POSEWATCH_RETURN_IF_ERROR(io::WriteCsv(options_.out_dir + "/persons.csv", *csv_));
    if (writer_) POSEWATCH_RETURN_IF_ERROR(writer_->Commit());
    POSEWATCH_RETURN_IF_ERROR(base::WriteFileAtomically(options_.out_dir + "/summary.json", summary_.ToJson()));
    POSEWATCH_RETURN_IF_ERROR(
        WriteWatchReport(options_, summary_, rows_, accepted_crops_.items, rejected_crops_.items));
    folders_.Keep();
    return summary_;
  }

  const WatchOptions& options_;
  PersonDetector& detector_;
  Tracker& tracker_;
  const estimator::ImageEstimator& estimator_;
  const monitors::MonitorSuite& suite_;

  std::optional<VideoSource> source_;
  base::CreatedDirectories folders_;
  WatchSummary summary_;
  int64_t to_watch_ = 0;
  std::unique_ptr<AnnotatedVideoWriter> writer_;
  std::unique_ptr<AnnotationWorker> annotator_;  // after writer_: destroyed before the writer it writes to
  std::optional<io::CsvTable> csv_;
  std::map<int64_t, monitors::StreamState> streams_;  // per track id
  std::vector<PersonRow> rows_;
  std::set<int64_t> track_ids_;
  std::mt19937_64 rng_;
  Reservoir accepted_crops_, rejected_crops_;
  StageTimes sum_;
  std::vector<std::vector<double>> frame_ms_by_people_;
  int64_t watched_ = 0;
  Clock::time_point watch_start_ = Clock::now();

  // The frame being watched; buffers reused across frames.
  int64_t index_ = 0;
  double t_s_ = NAN;
  StageTimes times_;
  std::vector<TrackedBox> people_;
  std::vector<estimator::EstimateRequest> requests_;
  std::vector<estimator::Estimate> estimates_;
  std::vector<monitors::FrameVerdict> verdicts_;
  std::vector<monitors::PreparedFrame> prepared_;
  std::vector<double> real_ious_;
};

}  // namespace

base::StatusOr<WatchSummary> WatchVideo(const WatchOptions& options, PersonDetector& detector, Tracker& tracker,
                                        const estimator::ImageEstimator& estimator,
                                        const monitors::MonitorSuite& suite) {
  WatchLoop loop(options, detector, tracker, estimator, suite);
  return loop.Run();
}

}  // namespace posewatch::video
