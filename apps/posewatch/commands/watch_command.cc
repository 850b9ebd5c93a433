// `posewatch watch` — the online loop on a real video: people found and tracked, each person's mesh estimated,
// every monitor run per person and frame, verdicts drawn over the video (video/watch.h).
//
//   posewatch watch --video /usr/share/doc/opencv-doc/examples/data/vtest.avi
//       --estimator out/demo/models/estimator.pt --atom out/demo/models/atom.pt --seg bgsub
//       --reject canny=0.9 --out out/watch                                          (one command line)
//   posewatch watch --video street.mp4 --estimator est.pt --boxes det.txt --out out/watch --frames 100:400
//
// Outputs in --out: annotated.avi, persons.csv, index.html (+ crops/), summary.json; one summary line on stdout.
// A missing or undecodable video fails before any network is loaded (exit 1, the message names the file).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "../command.h"
#include "../precision_flag.h"
#include "posewatch/base/file.h"
#include "posewatch/base/logging.h"
#include "posewatch/base/quote.h"
#include "posewatch/learn/hmr_estimator.h"
#include "posewatch/monitors/registry.h"
#include "posewatch/monitors/suite_spec.h"
#include "posewatch/monitors/reject_rules.h"
#include "posewatch/monitors/suite.h"
#include "posewatch/video/foreground_masks.h"
#include "posewatch/video/person_detector.h"
#include "posewatch/video/tracker.h"
#include "posewatch/video/watch.h"

namespace posewatch::cli {
namespace {

// "A:B" -> [A, B); "A:" -> [A, end); ":B" -> [0, B).
base::Status ParseFrames(const std::string& text, int64_t* first, int64_t* end) {
  const size_t colon = text.find(':');
  auto parse = [&](const std::string& s, int64_t* out) {
    if (s.empty()) return true;
    char* e = nullptr;
    const long long v = std::strtoll(s.c_str(), &e, 10);
    if (e == s.c_str() || *e != '\0' || v < 0) return false;
    *out = v;
    return true;
  };
  if (colon == std::string::npos || !parse(text.substr(0, colon), first) || !parse(text.substr(colon + 1), end) ||
      (*end >= 0 && *end <= *first)) {
    return base::InvalidArgumentError("--frames " + base::QuoteForMessage(text) +
                                      ": expected A:B with 0 <= A < B (B or A may be left out)");
  }
  return base::Status::Ok();
}

// A rules file, or MONITOR=MAX_BADNESS.
base::Status AddRejectRule(const std::string& text, std::vector<monitors::RejectRule>* rules) {
  const size_t eq = text.find('=');
  if (eq == std::string::npos || base::PathExists(text)) {
    base::StatusOr<std::vector<monitors::RejectRule>> read = monitors::ReadRejectRules(text);
    if (!read.ok()) return base::Status(read.status().code(), "--reject: " + read.status().message());
    rules->insert(rules->end(), read->begin(), read->end());
    return base::Status::Ok();
  }
  char* end = nullptr;
  const double max_badness = std::strtod(text.c_str() + eq + 1, &end);
  if (end == nullptr || *end != '\0' || !std::isfinite(max_badness) || eq == 0) {
    return base::InvalidArgumentError("--reject " + base::QuoteForMessage(text) +
                                      ": expected RULES.json or MONITOR=MAX_BADNESS, e.g. canny=0.9");
  }
  monitors::RejectRule rule;
  rule.monitor = text.substr(0, eq);
  rule.max_badness = max_badness;
  rules->push_back(rule);
  return base::Status::Ok();
}

class WatchCommand : public Command {
 public:
  std::string name() const override { return "watch"; }
  std::string help() const override {
    return "Run the online loop on a video: detect and track people, estimate each mesh, run the monitors, and "
           "write an annotated video, a per-person CSV and an HTML page";
  }
  void Configure(CLI::App& app) override {
    app.add_option("--video", video_, "Video file (e.g. /usr/share/doc/opencv-doc/examples/data/vtest.avi)")->required();
    app.add_option("--estimator", estimator_, "posewatch-hmr model file (train-estimator's .pt)")->required();
    app.add_option("--atom", atom_, "Also run this learned monitor (posewatch train's .pt: the paper's ATOM or a probe; the file says which)");
    app.add_option("--monitors", monitors_, "Built-in monitors, comma-separated (feature,canny,time,seg)")
        ->capture_default_str();
    app.add_option("--feature-levels", feature_levels_,
                   "FeatureM's ORB pyramid levels (fewer: faster; README \"Real video\" compares 3 with 8)")
        ->check(CLI::Range(1, 16))
        ->capture_default_str();
    app.add_option("--seg", seg_, "Segmentation for SegIoU: none or bgsub (the background-subtraction foreground; "
                                  "adds seg to --monitors)")
        ->check(CLI::IsMember({"none", "bgsub"}))
        ->capture_default_str();
    app.add_option("--reject", reject_, "Reject rules: a RULES.json from calibrate, or MONITOR=MAX_BADNESS (repeatable)");
    app.add_option("--out", out_, "Output directory")->required();
    app.add_option("--frames", frames_, "Frames A:B to watch (B exclusive; default all)");
    app.add_option("--boxes", boxes_, "Person boxes from a MOT-challenge CSV (frame,id,left,top,width,height,conf,...) "
                                      "instead of the built-in detector");
    app.add_option("--detector", detector_, "Built-in detector: bgsub, bgsub+hog (HOG splits wide blobs) or hog "
                                            "(whole frame, for moving cameras; slow)")
        ->check(CLI::IsMember({"bgsub", "bgsub+hog", "hog"}))
        ->capture_default_str();
    app.add_flag("--live", live_, "Show the annotated frames in a window (skipped without a display)");
    app.add_flag("--no-video", no_video_, "Do not write annotated.avi");
    app.add_option("--device", device_, "cpu, cuda or cuda:N (estimator and ATOM)")->capture_default_str();
    precision_.Add(app, "the estimator's and ATOM's encoders");
  }

  base::Status Run(const GlobalFlags& global) override {
    // The video first: a bad file fails in milliseconds, before any network is loaded.
    POSEWATCH_ASSIGN_OR_RETURN(video::VideoInfo info, video::ProbeVideo(video_));
    // And the output folder: a read-only or misspelt --out fails before the networks load, not after the video.
    if (base::Status out = base::CheckOutputDirectory(out_); !out.ok()) return out.WithContext("--out");
    video::WatchOptions o;
    o.video_path = video_;
    o.out_dir = out_;
    o.live = live_;
    o.write_video = !no_video_;
    if (!frames_.empty()) POSEWATCH_RETURN_IF_ERROR(ParseFrames(frames_, &o.first_frame, &o.end_frame));

    learn::HmrEstimator::LoadOptions load;
    load.device = device_;
    POSEWATCH_ASSIGN_OR_RETURN(load.precision, learn::PrecisionFromString(precision_.text()));
    base::StatusOr<std::unique_ptr<learn::HmrEstimator>> est = learn::HmrEstimator::Load(estimator_, load);
    if (!est.ok()) {
      return base::Status(est.status().code(),
                          "--estimator " + estimator_ + ": cannot load a posewatch-hmr estimator: " + est.status().message());
    }
    // The suite as `score` builds it (monitors/suite_spec.h): a learned monitor through the same factory and
    // checks (its kind from the file; its body model and crop size against the estimator's).
    monitors::SuiteSpec spec;
    spec.names = monitors::SuiteSpecNames::CommandLine();
    spec.body_model = (*est)->body_model_ptr();
    spec.monitors = SplitCommaList(monitors_);
    spec.feature_orb_levels = feature_levels_;
    if (seg_ == "bgsub") {
      o.segmentation = std::make_shared<video::ForegroundSegmentation>();
      spec.segmentation = o.segmentation;
      if (std::find(spec.monitors.begin(), spec.monitors.end(), "seg") == spec.monitors.end()) {
        spec.monitors.push_back("seg");
      }
    }
    if (!atom_.empty()) spec.atoms.push_back({"atom", atom_});
    for (const std::string& r : reject_) POSEWATCH_RETURN_IF_ERROR(AddRejectRule(r, &spec.reject));
    spec.precision = precision_.text();
    spec.device = device_;
    POSEWATCH_ASSIGN_OR_RETURN(monitors::MonitorSuite suite, monitors::BuildSuite(spec));
    // The estimator's features (the mirrored crop doubles its work) only for a monitor that reads them.
    bool features_needed = false;
    for (const auto& m : suite.monitors()) features_needed = features_needed || m->reads_estimator_features();
    (*est)->set_features(features_needed);

    std::unique_ptr<video::PersonDetector> detector;
    if (!boxes_.empty()) {
      base::StatusOr<std::unique_ptr<video::MotBoxesDetector>> d = video::MotBoxesDetector::Open(boxes_, {});
      if (!d.ok()) return base::Status(d.status().code(), "--boxes " + boxes_ + ": " + d.status().message());
      detector = std::move(*d);
    } else if (detector_ == "hog") {
      POSEWATCH_ASSIGN_OR_RETURN(detector, video::HogPeopleDetector::Create({}));
    } else {
      video::BackgroundSubtractionDetector::Options d;
      d.hog_split = detector_ == "bgsub+hog";
      POSEWATCH_ASSIGN_OR_RETURN(detector, video::BackgroundSubtractionDetector::Create(d));
    }
    POSEWATCH_ASSIGN_OR_RETURN(std::unique_ptr<video::IouTracker> tracker, video::IouTracker::Create({}));

    base::ConsoleProgressBar bar(ProgressOptions(global));
    o.progress = bar.Callback();
    base::StatusOr<video::WatchSummary> s = video::WatchVideo(o, *detector, *tracker, **est, suite);
    bar.Finish();
    if (!s.ok()) return s.status();
    std::printf("%s: %dx%d, %s\n", video_.c_str(), info.width, info.height, s->BriefReport().c_str());
    std::printf("wrote %s/{annotated.avi,persons.csv,index.html,summary.json}\n", out_.c_str());
    return base::Status::Ok();
  }

 private:
  std::string video_, estimator_, atom_, out_, frames_, boxes_;
  std::string monitors_ = "feature,canny,time";
  int feature_levels_ = monitors::SuiteSpec{}.feature_orb_levels;
  std::string seg_ = "none";
  std::string detector_ = "bgsub+hog";
  std::string device_ = "cpu";
  PrecisionFlag precision_;
  std::vector<std::string> reject_;
  bool live_ = false;
  bool no_video_ = false;
};

}  // namespace
POSEWATCH_REGISTER_COMMAND(WatchCommand)
}  // namespace posewatch::cli
