// posewatch/video/watch.h — the whole online loop on a video: frames -> people -> tracks -> the estimator (one
// batch per frame) -> the MonitorSuite per person -> verdicts, written as an annotated video, a per-person CSV and
// an HTML page. `posewatch watch` is this function behind flags.
//
//   POSEWATCH_ASSIGN_OR_RETURN(auto est, learn::HmrEstimator::Load("estimator.pt"));
//   auto fg = std::make_shared<video::ForegroundSegmentation>();          // optional: SegIoU on bgsub masks
//   monitors::MonitorSuite::Options so;  so.body_model = est->body_model_ptr();  so.segmentation = fg;
//   POSEWATCH_ASSIGN_OR_RETURN(auto suite, monitors::MonitorSuite::Create(so));
//   POSEWATCH_ASSIGN_OR_RETURN(auto detector, video::BackgroundSubtractionDetector::Create({}));
//   POSEWATCH_ASSIGN_OR_RETURN(auto tracker, video::IouTracker::Create({}));
//   video::WatchOptions o;  o.video_path = "vtest.avi";  o.out_dir = "out/watch";  o.segmentation = fg;
//   POSEWATCH_ASSIGN_OR_RETURN(video::WatchSummary s, video::WatchVideo(o, *detector, *tracker, *est, suite));
//   std::puts(s.BriefReport().c_str());
//
// Per frame t: decode; detect (the detector's foreground, or WatchVideo's own background model when the detector
// has none, is the frame's foreground); track; one EstimateBatch over the frame's confirmed tracks (box ->
// CropWindowForBox); per person monitors::ToMonitorFrame(request, estimate, track id, t / fps, index = t) and
// MonitorSuite::Evaluate with one StreamState per track (TimeM's history of that id), the frame's people in
// parallel (WatchOptions::threads); the
// real-video Mask IoU (foreground_masks.h) of the person's silhouette.
//
// Outputs in out_dir, each written atomically (base/file.h; the video through an AtomicFile):
//   persons.csv     one row per person and frame; columns in PersonCsvColumns(monitor names)
//   annotated.avi   (write_video) every frame, each person's predicted silhouette blended over it, coloured by
//                   the decision (green accept, red reject, yellow no reject rule, grey no estimate), the box,
//                   "id N" and the rejecting rule or the first invalid monitor's reason; MJPG at the video's fps
//   index.html      run info, per-stage times and frame rate, correlation of each monitor with the real-video
//                   Mask IoU (bootstrap CIs), accepted vs rejected crops (crops/*.png), per-track badness timelines
//   summary.json    the WatchSummary (stage times, counts, correlations)
//
// Errors: kNotFound (video file missing, out_dir's parent missing), kDataLoss (the video cannot be opened or its
// first frame decoded: not a video or a codec OpenCV lacks; the message names the file), kInvalidArgument
// (options), kCancelled (the progress callback returned false; outputs are then not written), detector errors.
// A person the estimator cannot process is a row with est_valid = 0 (its monitors invalid), not an error.
//
// Threads: the loop runs on the calling thread; decoding and detection of frame t+1 run on a thread of their own
// (overlap_detection), and so do drawing and writing the annotated frame t (write_video or live), each a bounded
// queue, so that the networks of frame t overlap them; outputs are the same bytes as without the threads. OpenCV
// and LibTorch use their own thread pools inside.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "posewatch/base/progress.h"
#include "posewatch/base/status.h"
#include "posewatch/estimator/image_estimator.h"
#include "posewatch/eval/correlation.h"
#include "posewatch/monitors/suite.h"
#include "posewatch/video/foreground_masks.h"
#include "posewatch/video/person_detector.h"
#include "posewatch/video/tracker.h"

namespace posewatch::video {

struct WatchOptions {
  /// The video file (anything OpenCV's videoio reads: AVI/MJPG, MP4 with FFmpeg, ...). Required.
  std::string video_path;
  /// Output directory; created if missing (its parent must exist). Required.
  std::string out_dir;
  /// Frames [first_frame, end_frame) are watched; end_frame -1 = to the end. Earlier frames are decoded and fed
  /// to the detector (its background model learns from them) but not tracked or estimated. Default all.
  int64_t first_frame = 0;
  int64_t end_frame = -1;
  /// Write annotated.avi. Default true.
  bool write_video = true;
  /// Show each annotated frame in a window (OpenCV highgui) when a display exists ($DISPLAY or
  /// $WAYLAND_DISPLAY set); otherwise a warning and nothing else. Default false.
  bool live = false;
  /// The crop box's margin around a detection (video/box.h CropWindowForBox). Default 1.2 (GraphCMR/SPIN).
  double box_expand = 1.2;
  /// Decode and detect frame t+1 on a thread of its own while the networks and monitors run on frame t.
  /// Default true (the two halves overlap on a multi-core machine; results are identical either way).
  bool overlap_detection = true;
  /// Threads evaluating a frame's people in parallel (each track has its own StreamState, so TimeM is
  /// unchanged): 0 = base::NumThreads(), 1 = in order on the calling thread. Default 0. Valid >= 0.
  int threads = 0;
  /// Where to put each frame's foreground for SegIoU (`--seg bgsub`); may be null (SegIoU not run).
  std::shared_ptr<ForegroundSegmentation> segmentation;
  /// The background model used for the real-video Mask IoU when the detector has none (HOG, --boxes).
  ForegroundModel::Options foreground;
  /// Thumbnails per gallery (accepted, rejected), drawn uniformly at random (seeded) over the video. Default 8.
  /// Valid [0, 64].
  int gallery_size = 8;
  /// Tracks drawn in each badness timeline (the longest ones). Default 8. Valid [1, 32].
  int timeline_tracks = 8;
  /// Bootstrap of the correlation intervals: replicates (default 1000) and seed (default 20200920, as the
  /// evaluation reports).
  int bootstrap_replicates = 1000;
  uint64_t seed = 20200920;
  /// Called after each frame (stage "watch", frames done, frames to watch or 0 when unknown, the frame rate so
  /// far); false stops the run (kCancelled), as does base::CancellationRequested() (Ctrl-C).
  base::ProgressCallback progress;
  base::Status Validate() const;
};

/// Milliseconds per watched frame, averaged over the frames, of each stage (the CSV's per-frame columns).
struct StageTimes {
  double decode_ms = 0.0;     ///< VideoCapture::read
  double detect_ms = 0.0;     ///< PersonDetector::Detect (+ the own background model when used)
  double track_ms = 0.0;      ///< Tracker::Update
  double estimate_ms = 0.0;   ///< EstimateBatch of the frame's people (crop + network + body model)
  double monitors_ms = 0.0;   ///< MonitorSuite::Evaluate of all the frame's people (preparation included)
  double reference_ms = 0.0;  ///< real-video Mask IoU
  /// drawing, video writing, live window: on a thread of its own, overlapping the next frame's stages, so it
  /// adds to total_ms only when it is the slowest stage
  double annotate_ms = 0.0;
  double total_ms = 0.0;      ///< wall time per frame of the whole loop
};

/// The loop's time per frame among the frames with `people` tracked people.
struct PeopleFrameTime {
  int people = 0;
  int64_t frames = 0;
  double mean_ms = 0.0;  ///< wall time from the end of the previous frame to the end of this one
};

/// One monitor's agreement with the real-video Mask IoU over the video's people.
struct ReferenceCorrelation {
  std::string monitor;
  /// "predicted IoU" when the monitor predicts the Mask IoU (ATOM), else "badness".
  std::string signal;
  /// Oriented so that higher = better monitor (badness enters as -r), with percentile bootstrap intervals over
  /// person-frames (frames of one track are not independent: the intervals are optimistic).
  eval::Interval pearson;
  eval::Interval spearman;
  /// Person-frames with both a valid monitor output and a reference.
  int64_t n = 0;
};

struct WatchSummary {
  std::string video_path;
  int width = 0, height = 0;
  double video_fps = 0.0;
  int64_t frames = 0;          ///< frames watched
  int64_t person_frames = 0;   ///< CSV rows
  int64_t tracks = 0;          ///< distinct track ids reported
  int64_t rejected = 0;
  int64_t accepted = 0;
  int64_t estimator_invalid = 0;
  int64_t with_reference = 0;  ///< rows with a finite real-video Mask IoU
  double max_persons_per_frame = 0.0;
  StageTimes per_frame;
  /// Frames per second of the whole loop: frames / wall time of the watched frames.
  double loop_fps = 0.0;
  /// Frame times by the number of tracked people, ascending, only counts that occurred.
  std::vector<PeopleFrameTime> by_people;
  /// Frames per second over the frames with at most `max_people` tracked people (0 when there were none).
  double LoopFpsUpTo(int max_people) const;
  std::vector<std::string> monitors;
  std::vector<ReferenceCorrelation> correlations;
  std::string detector;
  /// "frames 794, 5231 person-frames, 41 tracks, 9.7 frames/s (...)".
  std::string BriefReport() const;
  std::string ToJson() const;
};

/// Column names of persons.csv for a suite with these monitor names, in order:
///   frame, time_s, track_id, box_x, box_y, box_w, box_h, crop_cx, crop_cy, crop_scale, est_valid, est_reason,
///   cam_s, cam_tx, cam_ty, betas_l2, silhouette_px, real_mask_iou,
///   per monitor M: M_badness, M_valid, M_pred_mask_iou, M_pred_mpjpe_mm, M_pred_rec_mm, M_pred_shape_mm, M_ms,
///   decision, reason, persons_in_frame, decode_ms, detect_ms, track_ms, estimate_ms, monitors_ms, evaluate_ms
/// (the *_ms of a frame's stage repeat on each of its rows; evaluate_ms is this person's suite time).
std::vector<std::string> PersonCsvColumns(const std::vector<std::string>& monitor_names);

/// What a video file holds, from its container and first frame.
struct VideoInfo {
  int width = 0, height = 0;
  double fps = 25.0;        ///< the container's, 25 when it does not say
  int64_t frame_count = 0;  ///< the container's, 0 when unknown
};
/// Opens the video and decodes its first frame, to fail early (before loading networks) on a bad file.
/// Errors: kNotFound (missing), kInvalidArgument (a directory), kDataLoss (not a video OpenCV can decode),
/// each naming the file.
base::StatusOr<VideoInfo> ProbeVideo(const std::string& path);

/// Runs the loop; see the file comment.
base::StatusOr<WatchSummary> WatchVideo(const WatchOptions& options, PersonDetector& detector, Tracker& tracker,
                                        const estimator::ImageEstimator& estimator,
                                        const monitors::MonitorSuite& suite);

}  // namespace posewatch::video
