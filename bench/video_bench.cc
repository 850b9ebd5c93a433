// bench_video — `posewatch watch`'s loop on opencv-doc's vtest.avi without the networks: decoding, detection
// (MOG2 + components + HOG splitting), tracking, the classical monitors (FeatureM, CannyM, TimeM, SegIoU on the
// foreground) and the real-video Mask IoU per tracked person, with a rest-pose mesh standing in for the
// estimator (the networks' share is measured by `posewatch watch` itself). Prints the per-stage times.
//
//   build/bin/bench_video [VIDEO] [FRAMES]      (default vtest.avi, 300 frames; skipped when the file is absent)
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>

#include "posewatch/body/body_model.h"
#include "posewatch/body/rotation.h"
#include "posewatch/monitors/suite.h"
#include "posewatch/video/watch.h"

namespace {

using namespace posewatch;

class RestPoseEstimator : public estimator::ImageEstimator {
 public:
  std::string name() const override { return "rest-pose"; }
  const body::BodyModel& body_model() const override { return body::BodyModel::Builtin(); }
  std::vector<estimator::Estimate> EstimateBatch(const std::vector<estimator::EstimateRequest>& requests) const override {
    std::vector<estimator::Estimate> out;
    for (size_t i = 0; i < requests.size(); ++i) {
      estimator::Estimate e;
      e.rotmat = body::IdentityRotations();
      e.rotmat[0] = body::AxisAngleToMatrix(Eigen::Vector3f(3.14159265f, 0.f, 0.f));
      e.betas.assign(10, 0.f);
      body::BodyOutput o;
      if (body_model().Forward(e.rotmat, e.betas.data(), 10, &o).ok()) {
        e.vertices = o.vertices;
        e.camera = {0.9, 0.0, 0.0};
        e.valid = true;
      }
      out.push_back(e);
    }
    return out;
  }
};

}  // namespace

int main(int argc, char** argv) {
  const std::string video = argc > 1 ? argv[1] : "/usr/share/doc/opencv-doc/examples/data/vtest.avi";
  const int64_t frames = argc > 2 ? std::atoll(argv[2]) : 300;
  if (!std::filesystem::exists(video)) {
    std::printf("bench_video: %s absent (apt install opencv-doc); skipped\n", video.c_str());
    return 0;
  }
  const std::string out = (std::filesystem::temp_directory_path() / "posewatch_bench_video").string();
  auto fg = std::make_shared<video::ForegroundSegmentation>();
  monitors::MonitorSuite::Options so;
  so.body_model = std::make_shared<body::BodyModel>(body::BodyModel::Builtin());
  so.monitors = {"feature", "canny", "time", "seg"};
  so.segmentation = fg;
  auto suite = monitors::MonitorSuite::Create(so);
  auto det = video::BackgroundSubtractionDetector::Create({});
  auto tracker = video::IouTracker::Create({});
  if (!suite.ok() || !det.ok() || !tracker.ok()) return 1;
  RestPoseEstimator est;
  video::WatchOptions o;
  o.video_path = video;
  o.out_dir = out;
  o.end_frame = frames;
  o.segmentation = fg;
  o.write_video = false;
  auto s = video::WatchVideo(o, **det, **tracker, est, *suite);
  std::error_code ec;
  std::filesystem::remove_all(out, ec);
  if (!s.ok()) {
    std::fprintf(stderr, "bench_video: %s\n", s.status().ToString().c_str());
    return 1;
  }
  std::printf("%s\n", s->BriefReport().c_str());
  return 0;
}
