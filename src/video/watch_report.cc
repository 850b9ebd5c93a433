#include "video/watch_report.h"

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include "posewatch/base/file.h"
#include "posewatch/eval/table.h"
#include "posewatch/report/html.h"
#include "posewatch/report/svg.h"

namespace posewatch::video {

namespace {

std::string Fmt(double v, int decimals) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", decimals, v);
  return buf;
}

base::StatusOr<std::vector<report::GalleryImage>> WriteCrops(const std::string& out_dir, const std::string& prefix,
                                                             const std::vector<GalleryCrop>& crops) {
  std::vector<report::GalleryImage> images;
  for (size_t i = 0; i < crops.size(); ++i) {
    const std::string rel = "crops/" + prefix + "_" + std::to_string(i) + ".png";
    POSEWATCH_ASSIGN_OR_RETURN(base::AtomicFile file, base::AtomicFile::Create(out_dir + "/" + rel));
    bool ok = false;
    try {
      ok = cv::imwrite(file.temp_path(), crops[i].image);
    } catch (const cv::Exception& e) {
      return base::InternalError(out_dir + "/" + rel + ": OpenCV: " + e.what());
    }
    if (!ok) return base::InternalError(out_dir + "/" + rel + ": cannot write the PNG");
    POSEWATCH_RETURN_IF_ERROR(file.Commit());
    images.push_back({rel, crops[i].caption});
  }
  return images;
}

void AddRunInfo(report::ReportBuilder& page, const WatchSummary& summary) {
  page.AddRunInfo("video", summary.video_path + " (" + std::to_string(summary.width) + "×" +
                               std::to_string(summary.height) + ", " + Fmt(summary.video_fps, 1) + " fps)");
  page.AddRunInfo("detector", summary.detector);
  std::string ms;
  for (const std::string& m : summary.monitors) ms += (ms.empty() ? "" : ", ") + m;
  page.AddRunInfo("monitors", ms);
  page.AddRunInfo("result", summary.BriefReport());
  for (const auto& [k, v] : report::MachineInfo()) page.AddRunInfo(k, v);
}

base::Status AddSpeedSection(report::ReportBuilder& page, const WatchSummary& summary) {
  page.AddSection("Speed");
  eval::Table t;
  t.id = "stages";
  t.title = "Time per frame by stage";
  t.row_header = "Stage";
  t.columns = {{"", "", "ms / frame", eval::Better::kNone}, {"", "", "share", eval::Better::kNone}};
  const StageTimes& s = summary.per_frame;
  const std::pair<const char*, double> stages[] = {
      {"decode", s.decode_ms},       {"detect (background model, blobs, HOG)", s.detect_ms},
      {"track", s.track_ms},         {"estimate (batch of the frame's people)", s.estimate_ms},
      {"monitors (all people)", s.monitors_ms}, {"real-video Mask IoU", s.reference_ms},
      {"annotate + write video", s.annotate_ms}};
  for (const auto& [name, v] : stages) {
    t.rows.push_back({name, {eval::NumberCell(v, 2), eval::NumberCell(s.total_ms > 0 ? 100.0 * v / s.total_ms : NAN, 1, "%")}});
  }
  t.rows.push_back({"whole loop", {eval::NumberCell(s.total_ms, 2), eval::TextCell(Fmt(summary.loop_fps, 1) + " frames/s")}, false});
  t.note = "Wall time averaged over the " + std::to_string(summary.frames) + " watched frames (up to " +
           Fmt(summary.max_persons_per_frame, 0) + " people per frame). The whole loop includes everything (CSV " +
           "rows, gallery), so it is a little more than the sum of the stages.";
  return page.AddTable(t);
}

base::Status AddReferenceSection(report::ReportBuilder& page, const WatchOptions& options,
                                 const WatchSummary& summary) {
  page.AddSection("Monitors against the real-video Mask IoU");
  eval::Table c;
  c.id = "reference";
  c.title = "Correlation with the real-video Mask IoU (higher = better monitor)";
  c.columns = {{"", "", "signal", eval::Better::kNone},
               {"", "", "Pearson r", eval::Better::kHigher},
               {"", "", "Spearman ρ", eval::Better::kHigher},
               {"", "", "n", eval::Better::kNone}};
  for (const ReferenceCorrelation& r : summary.correlations) {
    c.rows.push_back({r.monitor,
                      {eval::TextCell(r.signal), eval::IntervalCell(r.pearson.estimate, r.pearson.lo, r.pearson.hi, 2),
                       eval::IntervalCell(r.spearman.estimate, r.spearman.lo, r.spearman.hi, 2),
                       eval::NumberCell(static_cast<double>(r.n), 0)},
                      r.monitor != "seg"});
  }
  c.note = "The reference is the IoU, in the person's 224 crop, of the estimator's silhouette with the "
           "background-subtraction foreground inside the person's box: noisy (shadows, merged people, people "
           "standing still have none). A badness enters as −r; a predicted IoU as r. Person-frames of one track are "
           "not independent, so the percentile bootstrap intervals (B = " +
           std::to_string(options.bootstrap_replicates) +
           ") are optimistic. seg (SegIoU on the same foreground) is shown but not ranked: it is compared with its "
           "own input.";
  return page.AddTable(c);
}

base::Status AddGalleries(report::ReportBuilder& page, const WatchOptions& options,
                          const std::vector<GalleryCrop>& accepted, const std::vector<GalleryCrop>& rejected) {
  page.AddSection("Accepted and rejected people");
  if (accepted.empty() && rejected.empty()) {
    page.AddParagraph("No reject rule was given (--reject), so no person was accepted or rejected.");
  }
  POSEWATCH_ASSIGN_OR_RETURN(std::vector<report::GalleryImage> acc, WriteCrops(options.out_dir, "accepted", accepted));
  POSEWATCH_ASSIGN_OR_RETURN(std::vector<report::GalleryImage> rej, WriteCrops(options.out_dir, "rejected", rejected));
  if (!acc.empty()) POSEWATCH_RETURN_IF_ERROR(page.AddGallery("Accepted (a uniform sample)", acc));
  if (!rej.empty()) POSEWATCH_RETURN_IF_ERROR(page.AddGallery("Rejected (a uniform sample)", rej));
  return base::Status::Ok();
}

// The (track id, rows) of the `max_tracks` tracks with the most rows, longest first (ties by id).
std::vector<std::pair<int64_t, int64_t>> LongestTracks(const std::vector<PersonRow>& rows, int max_tracks) {
  std::map<int64_t, int64_t> length;
  for (const PersonRow& r : rows) ++length[r.track_id];
  std::vector<std::pair<int64_t, int64_t>> by_length(length.begin(), length.end());
  std::stable_sort(by_length.begin(), by_length.end(), [](auto& a, auto& b) { return a.second > b.second; });
  if (static_cast<int>(by_length.size()) > max_tracks) by_length.resize(max_tracks);
  return by_length;
}

// Monitor m's badness over the frames of each track, one line each.
std::vector<report::LineSeries> BadnessTimelines(const std::vector<PersonRow>& rows,
                                                 const std::vector<std::pair<int64_t, int64_t>>& tracks, size_t m) {
  std::vector<report::LineSeries> series;
  for (const auto& [id, n] : tracks) {
    report::LineSeries ls;
    ls.label = "id " + std::to_string(id);
    for (const PersonRow& r : rows) {
      if (r.track_id != id) continue;
      ls.x.push_back(static_cast<double>(r.frame));
      ls.y.push_back(m < r.badness.size() ? r.badness[m] : NAN);
    }
    series.push_back(std::move(ls));
  }
  return series;
}

base::Status AddTimelines(report::ReportBuilder& page, const WatchOptions& options, const WatchSummary& summary,
                          const std::vector<PersonRow>& rows) {
  page.AddSection("Per-track badness timelines");
  const std::vector<std::pair<int64_t, int64_t>> tracks = LongestTracks(rows, options.timeline_tracks);
  for (size_t m = 0; m < summary.monitors.size(); ++m) {
    const std::vector<report::LineSeries> series = BadnessTimelines(rows, tracks, m);
    if (series.empty()) continue;
    report::LinePlotOptions lo;
    lo.plot.title = summary.monitors[m] + " badness per track";
    lo.plot.x.label = "frame";
    lo.plot.y.label = "badness";
    lo.plot.width_px = 640;
    lo.plot.height_px = 280;
    POSEWATCH_ASSIGN_OR_RETURN(std::string svg, report::LinePlotSvg(series, lo));
    POSEWATCH_RETURN_IF_ERROR(page.AddFigure(svg, summary.monitors[m] + ": the " + std::to_string(series.size()) +
                                                      " longest tracks (gaps: frames the track was not detected)"));
  }
  return base::Status::Ok();
}

}  // namespace

base::Status WriteWatchReport(const WatchOptions& options, const WatchSummary& summary,
                              const std::vector<PersonRow>& rows, const std::vector<GalleryCrop>& accepted,
                              const std::vector<GalleryCrop>& rejected) {
  report::ReportBuilder page("posewatch watch — " + summary.video_path);
  AddRunInfo(page, summary);
  POSEWATCH_RETURN_IF_ERROR(AddSpeedSection(page, summary));
  POSEWATCH_RETURN_IF_ERROR(AddReferenceSection(page, options, summary));
  POSEWATCH_RETURN_IF_ERROR(AddGalleries(page, options, accepted, rejected));
  POSEWATCH_RETURN_IF_ERROR(AddTimelines(page, options, summary, rows));
  return page.Write(options.out_dir + "/index.html");
}

}  // namespace posewatch::video
