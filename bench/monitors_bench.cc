// bench_monitors: per-frame cost of the monitors at GraphCMR's 224 x 224 crop, on one core.
//
//   build/bin/bench_monitors            (OpenCV's own threading is switched off: numbers are single-core)
//
// Goals (what a 30 Hz loop with several people leaves each monitor): frame preparation (crop + silhouette +
// joints) <= 1 ms, CannyM <= 0.5 ms, FeatureM <= 3 ms, TimeM <= 10 us. The paper (GTX 1060 laptop): FeatureM 12 ms, CannyM 430 ms, TimeM 1.5 ms, MRcnnM 1.25 s.
//
// The frame: the built-in body model in a walking-like pose, s = 0.9, in a 640 x 480 image with a textured
// background and a person filled with a textured colour where the mesh projects (so both edge images are busy).
#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <vector>

#include "posewatch/base/rng.h"
#include "posewatch/body/body_model.h"
#include "posewatch/body/rotation.h"
#include "posewatch/monitors/suite.h"
#include "posewatch/render/crop_image.h"
#include "posewatch/render/rasterizer.h"

namespace posewatch::monitors {
namespace {

struct BenchScene {
  std::shared_ptr<const body::BodyModel> model;
  Frame frame;
  PersonMasks crop_masks, original_masks;

  BenchScene() {
    model = std::shared_ptr<const body::BodyModel>(&body::BodyModel::Builtin(), [](const body::BodyModel*) {});
    std::vector<float> pose(72, 0.0f), betas(10, 0.0f);
    pose[0] = static_cast<float>(M_PI);  // model y up -> camera y down: 180 degrees about x
    pose[4] = 0.4f;                      // turn the body
    pose[3 * 1 + 0] = -0.5f;             // left hip forward
    pose[3 * 2 + 0] = 0.4f;              // right hip back
    pose[3 * 4 + 0] = 0.6f;              // left knee
    pose[3 * 16 + 2] = -1.1f;            // left shoulder down
    pose[3 * 17 + 2] = 1.1f;             // right shoulder down
    pose[3 * 18 + 1] = -0.5f;            // left elbow
    betas[0] = 0.5f;
    auto out = model->ForwardAxisAngle(pose, betas);
    if (!out.ok()) throw std::runtime_error(out.status().ToString());
    frame.pred_vertices = out->vertices;
    frame.pred_camera = {0.9, 0.0, 0.2};
    frame.pred_betas = betas;
    frame.person_id = 1;
    frame.crop.center_px = Eigen::Vector2d(330.0, 250.0);
    frame.crop.scale = 1.6;  // 320 px window
    // Image: textured background, textured person where the silhouette falls.
    base::Rng rng(7);
    cv::Mat image(480, 640, CV_8UC3);
    for (int r = 0; r < image.rows; ++r) {
      for (int c = 0; c < image.cols; ++c) {
        const double v = 90 + 40 * std::sin(c * 0.05) * std::cos(r * 0.07) + rng.Normal(0, 12);
        image.at<cv::Vec3b>(r, c) = cv::Vec3b(cv::saturate_cast<uint8_t>(v), cv::saturate_cast<uint8_t>(v + 10),
                                              cv::saturate_cast<uint8_t>(v - 10));
      }
    }
    auto sil = render::RenderSilhouetteWeak(frame.pred_vertices, model->faces(), frame.pred_camera);
    if (!sil.ok()) throw std::runtime_error(sil.status().ToString());
    const cv::Mat full = render::UncropMask(*sil, frame.crop, image.cols, image.rows);
    for (int r = 0; r < image.rows; ++r) {
      for (int c = 0; c < image.cols; ++c) {
        if (full.at<uint8_t>(r, c) != 0) {
          const double v = 180 + rng.Normal(0, 15);
          image.at<cv::Vec3b>(r, c) = cv::Vec3b(cv::saturate_cast<uint8_t>(v - 60), cv::saturate_cast<uint8_t>(v - 20),
                                                cv::saturate_cast<uint8_t>(v));
        }
      }
    }
    frame.image = image;
    // Segmentations: the person plus a second one, in the crop and in the original image.
    cv::Mat crop_labels = cv::Mat::zeros(224, 224, CV_8UC1);
    crop_labels.setTo(1, *sil);
    crop_labels(cv::Rect(0, 0, 30, 120)).setTo(2);
    crop_masks = {MaskSpace::kCrop, {crop_labels}};
    cv::Mat labels = cv::Mat::zeros(image.size(), CV_8UC1);
    labels.setTo(1, full);
    labels(cv::Rect(20, 100, 60, 200)).setTo(2);
    original_masks = {MaskSpace::kOriginal, {labels}};
  }
};

const BenchScene& Scene() {
  static const BenchScene scene;
  return scene;
}

class FixedMasks : public SegmentationSource {
 public:
  explicit FixedMasks(PersonMasks m) : masks_(std::move(m)) {}
  std::string name() const override { return "fixed"; }
  base::StatusOr<PersonMasks> Segment(const PreparedFrame&) const override { return masks_; }

 private:
  PersonMasks masks_;
};

PreparedFrame Prepared() {
  FramePreparer prep(*Scene().model, {});
  PreparedFrame pf = prep.Prepare(Scene().frame);
  if (!pf.valid()) throw std::runtime_error("bench frame is not valid: " + pf.reason);
  return pf;
}

void BM_FramePreparation(benchmark::State& state) {
  FramePreparer prep(*Scene().model, {});
  PreparedFrame pf;
  for (auto _ : state) {
    prep.Prepare(Scene().frame, &pf);
    benchmark::DoNotOptimize(pf);
  }
  state.counters["vertices"] = Scene().model->num_vertices();
  state.counters["faces"] = Scene().model->num_faces();
}
BENCHMARK(BM_FramePreparation)->Unit(benchmark::kMicrosecond);

// The three parts of the preparation, separately.
void BM_PrepCrop(benchmark::State& state) {
  cv::Mat crop, rgb, grey;
  for (auto _ : state) {
    crop = render::CropImage(Scene().frame.image, Scene().frame.crop);
    cv::cvtColor(crop, rgb, cv::COLOR_BGR2RGB);
    cv::cvtColor(crop, grey, cv::COLOR_BGR2GRAY);
    benchmark::DoNotOptimize(grey.data);
  }
}
BENCHMARK(BM_PrepCrop)->Unit(benchmark::kMicrosecond);

void BM_PrepSilhouette(benchmark::State& state) {
  for (auto _ : state) {
    auto sil = render::RenderSilhouetteWeak(Scene().frame.pred_vertices, Scene().model->faces(), Scene().frame.pred_camera);
    benchmark::DoNotOptimize(sil);
  }
}
BENCHMARK(BM_PrepSilhouette)->Unit(benchmark::kMicrosecond);

void BM_CannyM(benchmark::State& state) {
  const PreparedFrame pf = Prepared();
  CannyMonitor canny({});
  for (auto _ : state) {
    MonitorOutput out = canny.Evaluate(pf, nullptr);
    benchmark::DoNotOptimize(out);
  }
  state.counters["score"] = canny.Evaluate(pf, nullptr).score;
}
BENCHMARK(BM_CannyM)->Unit(benchmark::kMicrosecond);

void BM_FeatureM(benchmark::State& state) {
  const PreparedFrame pf = Prepared();
  FeatureMonitor::Options o;
  if (state.range(0) > 0) o.orb_levels = static_cast<int>(state.range(0));
  FeatureMonitor feature(o);
  state.SetLabel("orb_levels " + std::to_string(o.orb_levels));
  for (auto _ : state) {
    MonitorOutput out = feature.Evaluate(pf, nullptr);
    benchmark::DoNotOptimize(out);
  }
  const FeatureMatchCounts counts = feature.Match(pf.crop_grey, pf.silhouette);
  state.counters["score"] = counts.fraction();
  state.counters["sil_kps"] = static_cast<double>(counts.silhouette_keypoints);
  state.counters["img_kps"] = static_cast<double>(counts.image_keypoints);
}
BENCHMARK(BM_FeatureM)->Arg(0)->Arg(8)->Arg(3)->Arg(1)->Unit(benchmark::kMicrosecond);

void BM_TimeM(benchmark::State& state) {
  PreparedFrame pf = Prepared();
  TimeMonitor time({});
  StreamState stream;
  for (int k = 0; k < 10; ++k) time.Evaluate(pf, &stream);  // a full history
  for (auto _ : state) {
    MonitorOutput out = time.Evaluate(pf, &stream);
    benchmark::DoNotOptimize(out);
  }
}
BENCHMARK(BM_TimeM)->Unit(benchmark::kMicrosecond);

void BM_SegIoU(benchmark::State& state) {
  const PreparedFrame pf = Prepared();
  const bool original = state.range(0) == 1;
  SegIouMonitor seg(std::make_shared<FixedMasks>(original ? Scene().original_masks : Scene().crop_masks), {});
  for (auto _ : state) {
    MonitorOutput out = seg.Evaluate(pf, nullptr);
    benchmark::DoNotOptimize(out);
  }
  state.SetLabel(original ? "640x480 masks" : "224 crop masks");
  state.counters["dice"] = seg.Evaluate(pf, nullptr).score;
}
BENCHMARK(BM_SegIoU)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

// MonitorSuite::Evaluate on the scene's frame, one stream, with options `o`.
void RunSuite(benchmark::State& state, const MonitorSuite::Options& o) {
  auto suite = MonitorSuite::Create(o);
  if (!suite.ok()) throw std::runtime_error(suite.status().ToString());
  StreamState stream;
  for (auto _ : state) {
    FrameVerdict v = suite->Evaluate(Scene().frame, &stream);
    benchmark::DoNotOptimize(v);
  }
}

void BM_SuiteAllClassical(benchmark::State& state) {
  MonitorSuite::Options o;
  o.body_model = Scene().model;
  o.monitors = {"feature", "canny", "time", "seg"};
  o.segmentation = std::make_shared<FixedMasks>(Scene().crop_masks);
  RunSuite(state, o);
}
BENCHMARK(BM_SuiteAllClassical)->Unit(benchmark::kMicrosecond);

// The three classical monitors of the speed comparison with a straightforward Python + OpenCV version (feature,
// canny, time; preparation included). In a suite CannyM and FeatureM share one pair of Canny edge images.
void BM_SuiteFeatureCannyTime(benchmark::State& state) {
  MonitorSuite::Options o;
  o.body_model = Scene().model;
  o.monitors = {"feature", "canny", "time"};
  RunSuite(state, o);
}
BENCHMARK(BM_SuiteFeatureCannyTime)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace posewatch::monitors

int main(int argc, char** argv) {
  cv::setNumThreads(1);
  posewatch::monitors::Scene();  // build the model and the scene outside the timings
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
