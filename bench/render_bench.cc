// bench_render: the rasterizer on a GraphCMR-sized body mesh (6 890 vertices, 13 776 faces) in the 224 crop,
// the z-buffered face-id map, the crop, and the per-triangle cv::fillConvexPoly loop it replaces.
//
//   taskset -c 0 build/bin/bench_render
#include <benchmark/benchmark.h>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <vector>

#include "posewatch/base/rng.h"
#include "posewatch/base/threads.h"
#include "posewatch/geometry/camera.h"
#include "posewatch/render/crop_image.h"
#include "posewatch/render/rasterizer.h"

namespace posewatch::render {
namespace {

using geometry::Faces;
using geometry::Points3f;

// A closed, standing-person-like surface with SMPL's counts: a UV sphere (84 segments x 82 rings) whose
// horizontal radii follow a head / neck / shoulders / waist / hips / legs profile over 1.7 m, with a little
// angular relief and a 15 degree turn, so that most triangles are 0.5-20 px^2 at s = 0.9.
struct BodyLikeMesh {
  Points3f vertices;
  Faces faces;
  BodyLikeMesh() {
    constexpr int kLon = 84, kLat = 83, kRings = kLat - 1;
    auto profile = [](double t) {  // t in [0, 1] from the head top to the feet -> (rx, rz) metres
      struct K { double t, rx, rz; };
      static const K keys[] = {{0.00, 0.00, 0.00}, {0.03, 0.08, 0.09}, {0.08, 0.10, 0.11}, {0.12, 0.06, 0.06},
                               {0.16, 0.22, 0.12}, {0.30, 0.19, 0.12}, {0.42, 0.16, 0.11}, {0.52, 0.19, 0.12},
                               {0.60, 0.17, 0.10}, {0.80, 0.12, 0.08}, {0.97, 0.09, 0.10}, {1.00, 0.00, 0.00}};
      for (int k = 1; k < 12; ++k) {
        if (t <= keys[k].t) {
          const double a = (t - keys[k - 1].t) / (keys[k].t - keys[k - 1].t);
          return std::pair<double, double>(keys[k - 1].rx + a * (keys[k].rx - keys[k - 1].rx),
                                           keys[k - 1].rz + a * (keys[k].rz - keys[k - 1].rz));
        }
      }
      return std::pair<double, double>(0.0, 0.0);
    };
    const double c = std::cos(0.26), s = std::sin(0.26);
    vertices.resize(kLon * kRings + 2, 3);
    int v = 0;
    vertices.row(v++) << 0.0f, -0.85f, 0.0f;
    for (int i = 1; i <= kRings; ++i) {
      const double t = static_cast<double>(i) / kLat;
      const auto [rx, rz] = profile(t);
      for (int j = 0; j < kLon; ++j) {
        const double phi = 2.0 * M_PI * j / kLon;
        const double relief = 1.0 + 0.04 * std::sin(5.0 * phi + 11.0 * t) + 0.02 * std::cos(17.0 * t);
        const double x = rx * relief * std::cos(phi), z = rz * relief * std::sin(phi);
        vertices.row(v++) << static_cast<float>(c * x + s * z), static_cast<float>(-0.85 + 1.7 * t),
            static_cast<float>(-s * x + c * z);
      }
    }
    vertices.row(v++) << 0.0f, 0.85f, 0.0f;
    const int south = v - 1;
    faces.resize(2 * kLon * kRings, 3);
    int f = 0;
    auto ring = [&](int i, int j) { return 1 + (i - 1) * kLon + (j % kLon); };
    for (int j = 0; j < kLon; ++j) faces.row(f++) << 0, ring(1, j + 1), ring(1, j);
    for (int i = 1; i < kRings; ++i) {
      for (int j = 0; j < kLon; ++j) {
        faces.row(f++) << ring(i, j), ring(i, j + 1), ring(i + 1, j + 1);
        faces.row(f++) << ring(i, j), ring(i + 1, j + 1), ring(i + 1, j);
      }
    }
    for (int j = 0; j < kLon; ++j) faces.row(f++) << south, ring(kRings, j), ring(kRings, j + 1);
  }
};

const BodyLikeMesh& Mesh() {
  static const BodyLikeMesh mesh;
  return mesh;
}
const geometry::WeakPerspectiveCamera kCamera{0.9, 0.02, 0.0};

void BM_RenderSilhouetteWeak(benchmark::State& state) {
  const BodyLikeMesh& m = Mesh();
  int64_t covered = 0;
  for (auto _ : state) {
    auto sil = RenderSilhouetteWeak(m.vertices, m.faces, kCamera);
    if (!sil.ok()) state.SkipWithError(sil.status().ToString().c_str());
    benchmark::DoNotOptimize(sil->data);
    covered = cv::countNonZero(*sil);
  }
  state.counters["faces"] = static_cast<double>(m.faces.rows());
  state.counters["covered_px"] = static_cast<double>(covered);
}
BENCHMARK(BM_RenderSilhouetteWeak)->Unit(benchmark::kMicrosecond);

// The rasterization alone, on vertices projected beforehand.
void BM_RasterizeSilhouetteScreen(benchmark::State& state) {
  const BodyLikeMesh& m = Mesh();
  Eigen::VectorXf depth;
  const geometry::Points2f uv = kCamera.ToPerspective().Project(m.vertices, &depth);
  const ScreenMesh sm{uv.data(), depth.data(), m.vertices.rows(), m.faces.data(), m.faces.rows()};
  cv::Mat mask(224, 224, CV_8UC1);
  for (auto _ : state) {
    mask.setTo(0);
    const base::Status s = RasterizeSilhouette(sm, {}, &mask);
    benchmark::DoNotOptimize(s);
    benchmark::DoNotOptimize(mask.data);
  }
}
BENCHMARK(BM_RasterizeSilhouetteScreen)->Unit(benchmark::kMicrosecond);

// Random 1-20 px^2 triangles over a person-sized region (60 x 170 px), same face count.
void BM_RasterizeSilhouetteSoup(benchmark::State& state) {
  base::Rng rng(5);
  std::vector<float> xy, depth;
  std::vector<int32_t> faces;
  for (int f = 0; f < 13776; ++f) {
    const double cx = rng.Uniform(82, 142), cy = rng.Uniform(27, 197), r = std::sqrt(rng.Uniform(1.0, 20.0));
    for (int k = 0; k < 3; ++k) {
      const double a = 2.0 * M_PI * (k + rng.Uniform(-0.2, 0.2)) / 3.0;
      xy.push_back(static_cast<float>(cx + r * std::cos(a)));
      xy.push_back(static_cast<float>(cy + r * std::sin(a)));
      depth.push_back(50.0f);
      faces.push_back(3 * f + k);
    }
  }
  const ScreenMesh sm{xy.data(), depth.data(), static_cast<int64_t>(depth.size()), faces.data(), 13776};
  cv::Mat mask(224, 224, CV_8UC1);
  for (auto _ : state) {
    mask.setTo(0);
    const base::Status s = RasterizeSilhouette(sm, {}, &mask);
    benchmark::DoNotOptimize(s);
    benchmark::DoNotOptimize(mask.data);
  }
}
BENCHMARK(BM_RasterizeSilhouetteSoup)->Unit(benchmark::kMicrosecond);

void BM_RenderFaceIds(benchmark::State& state) {
  const BodyLikeMesh& m = Mesh();
  const geometry::PinholeCamera cam = kCamera.ToPerspective();
  for (auto _ : state) {
    auto ids = RenderFaceIds(m.vertices, m.faces, cam, 224, 224);
    if (!ids.ok()) state.SkipWithError(ids.status().ToString().c_str());
    benchmark::DoNotOptimize(ids->face_id.data);
  }
}
BENCHMARK(BM_RenderFaceIds)->Unit(benchmark::kMicrosecond);

// What the rasterizer replaces: project, then cv::fillConvexPoly per triangle (8 sub-pixel bits).
void BM_FillConvexPolyLoop(benchmark::State& state) {
  const BodyLikeMesh& m = Mesh();
  const geometry::PinholeCamera cam = kCamera.ToPerspective();
  for (auto _ : state) {
    const geometry::Points2f uv = cam.Project(m.vertices);
    cv::Mat mask(224, 224, CV_8UC1, cv::Scalar(0));
    cv::Point pts[3];
    for (Eigen::Index f = 0; f < m.faces.rows(); ++f) {
      for (int k = 0; k < 3; ++k) {
        const int v = m.faces(f, k);
        // fillConvexPoly's pixel grid has centres at integers: shift by -0.5 px.
        pts[k] = cv::Point(static_cast<int>(std::lround((uv(v, 0) - 0.5f) * 256.0f)),
                           static_cast<int>(std::lround((uv(v, 1) - 0.5f) * 256.0f)));
      }
      cv::fillConvexPoly(mask, pts, 3, cv::Scalar(255), cv::LINE_8, 8);
    }
    benchmark::DoNotOptimize(mask.data);
  }
}
BENCHMARK(BM_FillConvexPolyLoop)->Unit(benchmark::kMicrosecond);

void BM_CropImage(benchmark::State& state) {
  cv::Mat img(480, 640, CV_8UC3);
  cv::randu(img, cv::Scalar::all(0), cv::Scalar::all(255));
  const geometry::CropWindow win{{330.0, 250.0}, static_cast<double>(state.range(0)) / 200.0};
  for (auto _ : state) {
    cv::Mat crop = CropImage(img, win);
    benchmark::DoNotOptimize(crop.data);
  }
  state.SetLabel("window " + std::to_string(state.range(0)) + " px -> 224, 640x480 BGR");
}
BENCHMARK(BM_CropImage)->Arg(150)->Arg(300)->Arg(600)->Unit(benchmark::kMicrosecond);

void BM_UncropMask(benchmark::State& state) {
  const BodyLikeMesh& m = Mesh();
  const cv::Mat sil = *RenderSilhouetteWeak(m.vertices, m.faces, kCamera);
  const geometry::CropWindow win{{330.0, 250.0}, 1.8};
  for (auto _ : state) {
    cv::Mat full = UncropMask(sil, win, 640, 480);
    benchmark::DoNotOptimize(full.data);
  }
}
BENCHMARK(BM_UncropMask)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace posewatch::render

// The CLI tunes glibc malloc at start (base::TuneMalloc); without it every 400 KB face-id buffer is returned
// to the OS and faulted in again, which on this VM costs more than the rasterization.
int main(int argc, char** argv) {
  posewatch::base::TuneMalloc();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
