// examples/online_loop.cc — the online loop of the paper, frame by frame: image + box -> the learned estimator
// -> the monitors -> a verdict, printed per frame.
//
//   build/bin/online_loop --model out/demo/models/estimator.pt --data out/demo/street
//   build/bin/online_loop --model out/demo/models/estimator.pt --data out/demo/street
//       --atom out/demo/models/atom.pt --reject atom=150 --reject canny=0.8 --max-frames 40   (one line)
//
// The split stands in for a camera: its sequences (person tracks) are replayed in time order (seq_id, frame), each
// frame's image and box go to HmrEstimator::EstimateOne — nothing else of the sample is read, so this is exactly
// what a perception stack would run — and the estimate goes through monitors::ToMonitorFrame into a
// MonitorSuite (FeatureM, CannyM, TimeM; ATOM with --atom). One line per frame on stdout:
//   frame 3 id 12  feature 0.412  canny 0.137  time 0.052  atom 96.3  -> reject (atom badness 96.3 > 80)
// A frame the estimator could not process, or a monitor could not judge, prints "invalid (reason)" in its place;
// with reject rules such a frame is rejected (RejectRule::reject_if_invalid).
#include <CLI/CLI.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/base/threads.h"
#include "posewatch/data/dataset.h"
#include "posewatch/learn/atom_monitor.h"
#include "posewatch/learn/hmr_estimator.h"
#include "posewatch/monitors/estimate_frame.h"
#include "posewatch/monitors/suite.h"

namespace {

using namespace posewatch;

struct Flags {
  std::string model, data, atom;
  std::vector<std::string> reject;  // NAME=MAX_BADNESS
  int64_t max_frames = 0;           // 0 = all
};

base::Status Run(const Flags& flags) {
  POSEWATCH_ASSIGN_OR_RETURN(std::unique_ptr<learn::HmrEstimator> est, learn::HmrEstimator::Load(flags.model));
  POSEWATCH_ASSIGN_OR_RETURN(data::Dataset ds, data::Dataset::Open(flags.data));

  monitors::MonitorSuite::Options o;
  o.body_model = est->body_model_ptr();  // the monitors need the estimator's mesh topology
  o.monitors = {"feature", "canny", "time"};
  if (!flags.atom.empty()) {
    POSEWATCH_ASSIGN_OR_RETURN(std::unique_ptr<learn::AtomMonitor> atom, learn::AtomMonitor::Load(flags.atom, {}));
    o.extra_monitors.push_back(std::shared_ptr<const monitors::Monitor>(std::move(atom)));
  }
  for (const std::string& rule : flags.reject) {
    const size_t eq = rule.find('=');
    char* end = nullptr;
    const double max_badness = eq == std::string::npos ? NAN : std::strtod(rule.c_str() + eq + 1, &end);
    if (eq == std::string::npos || end == nullptr || *end != '\0' || !std::isfinite(max_badness)) {
      return base::InvalidArgumentError("--reject " + rule + ": expected MONITOR=MAX_BADNESS, e.g. canny=0.8");
    }
    o.reject.push_back({rule.substr(0, eq), max_badness});
  }
  POSEWATCH_ASSIGN_OR_RETURN(monitors::MonitorSuite suite, monitors::MonitorSuite::Create(o));

  std::printf("# %s on %s (%lld samples), monitors:", est->name().c_str(), ds.spec().name.c_str(),
              static_cast<long long>(ds.size()));
  for (const std::string& m : suite.monitor_names()) std::printf(" %s", m.c_str());
  std::printf("\n");
  monitors::StreamState stream;  // one camera stream; TimeM keeps one history per person id
  int64_t frames = 0, rejected = 0, invalid = 0;
  for (int64_t i : ds.SequenceOrder()) {
    if (flags.max_frames > 0 && frames >= flags.max_frames) break;
    const data::Sample& s = ds.sample(i);
    // The frame arrives: the image and the person's box, nothing else.
    estimator::EstimateRequest request;
    request.box = s.crop;
    base::StatusOr<cv::Mat> image = ds.LoadImage(i);
    if (image.ok()) request.image = std::move(*image);
    const estimator::Estimate e = est->EstimateOne(request);
    const double t_s = s.frame >= 0 ? 0.1 * static_cast<double>(s.frame) : NAN;  // the benchmark's 10 fps
    const monitors::Frame frame = monitors::ToMonitorFrame(request, e, s.seq_id, t_s, i);
    const monitors::FrameVerdict v = suite.Evaluate(frame, &stream);

    std::printf("frame %lld id %lld ", static_cast<long long>(s.frame), static_cast<long long>(s.seq_id));
    if (!e.valid) {
      ++invalid;
      std::printf(" estimator invalid (%s)", image.ok() ? e.reason.c_str() : image.status().message().c_str());
    }
    for (const monitors::MonitorOutput& out : v.outputs) {
      if (out.valid) {
        std::printf("  %s %.4g", out.monitor.c_str(), out.badness);
      } else {
        std::printf("  %s invalid (%s)", out.monitor.c_str(), out.reason.c_str());
      }
    }
    std::printf("  -> %s", std::string(monitors::ToString(v.decision)).c_str());
    if (!v.decision_reason.empty()) std::printf(" (%s)", v.decision_reason.c_str());
    std::printf("\n");
    rejected += v.decision == monitors::Decision::kReject;
    ++frames;
  }
  std::printf("# %lld frames, %lld rejected, %lld without an estimate\n", static_cast<long long>(frames),
              static_cast<long long>(rejected), static_cast<long long>(invalid));
  return base::Status::Ok();
}

}  // namespace

int main(int argc, char** argv) {
  Flags flags;
  CLI::App app{"posewatch online loop: estimator -> monitors -> per-frame verdicts over a split, in time order"};
  app.add_option("--model", flags.model, "posewatch-hmr model file (train-estimator's .pt)")->required();
  app.add_option("--data", flags.data, "Split directory (or posewatch.json) to replay as a camera stream")->required();
  app.add_option("--atom", flags.atom, "Also run ATOM from this model file (posewatch train's .pt)");
  app.add_option("--reject", flags.reject, "Reject rule MONITOR=MAX_BADNESS (repeatable), e.g. canny=0.8");
  app.add_option("--max-frames", flags.max_frames, "Stop after this many frames (0 = all)")->check(CLI::NonNegativeNumber);
  CLI11_PARSE(app, argc, argv);
  const posewatch::base::Status s = Run(flags);
  if (!s.ok()) {
    std::cerr << "online_loop: " << s.ToString() << "\n";
    return 1;
  }
  return 0;
}
