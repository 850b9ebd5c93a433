// The annotation of the online loop: drawing in a region is drawing everywhere, and the worker thread writes the
// same video as drawing and writing on the caller's thread.
#include "video/annotation.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "video/video_output.h"
#include "video/video_test_util.h"

namespace posewatch::video {
namespace {

using testing::ScopedTempDir;

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

cv::Mat Noise(int rows, int cols, int seed) {
  cv::Mat m(rows, cols, CV_8UC3);
  cv::RNG rng(seed);
  rng.fill(m, cv::RNG::UNIFORM, cv::Scalar::all(0), cv::Scalar::all(256));
  return m;
}

// A frame with three people, one without a silhouette and one whose crop window reaches past the image.
FrameDrawing Drawing(int64_t index) {
  FrameDrawing d;
  d.frame = Noise(240, 320, static_cast<int>(index) + 1);
  d.index = index;
  d.people = 3;
  for (int k = 0; k < 3; ++k) {
    PersonDrawing p;
    p.x = 20 + 110 * k + index, p.y = 40, p.width = 40, p.height = 120;
    p.track_id = k;
    p.colour = DecisionColour(k != 1, k == 2 ? monitors::Decision::kReject : monitors::Decision::kAccept);
    p.window.center_px = {p.x + 20, p.y + 60};
    p.window.scale = 0.75;
    if (k != 1) {
      p.silhouette = cv::Mat::zeros(224, 224, CV_8UC1);
      cv::ellipse(p.silhouette, {112, 112}, {40 + 10 * k, 100}, 0, 0, 360, cv::Scalar(255), cv::FILLED);
    }
    p.explanation = k == 2 ? "canny 0.95 > 0.9" : "";
    d.persons.push_back(p);
  }
  return d;
}

TEST(BlendMask, InsideTheMasksRegionIsTheSameImageAsBlendingTheWholeFrame) {
  const cv::Mat image = Noise(120, 160, 3);
  cv::Mat mask = cv::Mat::zeros(120, 160, CV_8UC1);
  cv::circle(mask, {60, 50}, 25, cv::Scalar(255), cv::FILLED);
  cv::Mat whole = image.clone(), part = image.clone();
  BlendMask(&whole, mask, cv::Scalar(40, 40, 230), 0.45);
  BlendMask(&part, mask, cv::Scalar(40, 40, 230), 0.45, cv::Rect(30, 20, 70, 70));
  EXPECT_EQ(cv::norm(whole, part, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(whole, image, cv::NORM_INF), 0.0);  // the blend did something
  // A region partly outside the image is clipped, not an error.
  cv::Mat clipped = image.clone();
  BlendMask(&clipped, mask, cv::Scalar(40, 40, 230), 0.45, cv::Rect(-50, -50, 200, 200));
  EXPECT_EQ(cv::norm(whole, clipped, cv::NORM_INF), 0.0);
}

TEST(AnnotationWorker, WritesTheSameVideoAsDrawingAndWritingOnTheCallersThread) {
  ScopedTempDir dir("annotation");
  const int kFrames = 12;
  {
    auto direct = AnnotatedVideoWriter::Open(dir.File("direct.avi"), 10.0, cv::Size(320, 240));
    ASSERT_TRUE(direct.ok()) << direct.status().ToString();
    for (int t = 0; t < kFrames; ++t) ASSERT_TRUE((*direct)->Write(DrawFrame(Drawing(t))).ok());
    ASSERT_TRUE((*direct)->Commit().ok());
  }
  {
    auto threaded = AnnotatedVideoWriter::Open(dir.File("threaded.avi"), 10.0, cv::Size(320, 240));
    ASSERT_TRUE(threaded.ok()) << threaded.status().ToString();
    AnnotationWorker worker(threaded->get(), /*live=*/false, /*depth=*/2);
    for (int t = 0; t < kFrames; ++t) worker.Submit(Drawing(t));
    ASSERT_TRUE(worker.Finish().ok());
    EXPECT_GT(worker.busy_ms(), 0.0);
    ASSERT_TRUE((*threaded)->Commit().ok());
    EXPECT_EQ((*threaded)->frames_written(), kFrames);
  }
  const std::string a = ReadBytes(dir.File("direct.avi")), b = ReadBytes(dir.File("threaded.avi"));
  ASSERT_FALSE(a.empty());
  EXPECT_TRUE(a == b) << "the worker's video differs from the one drawn on the calling thread";
}

TEST(AnnotationWorker, WithoutAWriterFinishesCleanlyAndTheDestructorDrainsTheQueue) {
  AnnotationWorker worker(nullptr, /*live=*/false, /*depth=*/1);
  for (int t = 0; t < 5; ++t) worker.Submit(Drawing(t));
  EXPECT_TRUE(worker.Finish().ok());
  EXPECT_TRUE(worker.status().ok());
  EXPECT_TRUE(worker.Finish().ok());  // a second Finish says the same
}

TEST(DrawFrame, LeavesTheFrameItDrawsOnUntouched) {
  const FrameDrawing d = Drawing(4);
  const cv::Mat before = d.frame.clone();
  const cv::Mat out = DrawFrame(d);
  EXPECT_EQ(cv::norm(before, d.frame, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(out, d.frame, cv::NORM_INF), 0.0);
}

}  // namespace
}  // namespace posewatch::video
