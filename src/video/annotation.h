// src/video/annotation.h (private) — drawing the online loop's verdicts onto the frame, and doing it off the
// loop's thread.
//
//   AnnotationWorker worker(writer.get(), /*live=*/false);
//   FrameDrawing d;  d.frame = frame;  d.index = t;  d.people = n;  d.persons.push_back({...});
//   worker.Submit(std::move(d));          // blocks only while `depth` frames are already waiting
//   ...
//   POSEWATCH_RETURN_IF_ERROR(worker.Finish());   // every submitted frame drawn and written, or the first error
//
// Contract: frames are drawn and written in the order submitted, each exactly as DrawFrame draws it, so the
// annotated video is the same bytes as drawing on the loop's thread. The worker owns no frame: a FrameDrawing
// holds a reference to an image nobody writes to afterwards (a decoded frame), and the worker draws on a copy.
// After the first error (the video writer's) later frames are dropped and Finish and status() return that error.
#pragma once

#include <opencv2/core.hpp>

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/geometry/camera.h"
#include "posewatch/monitors/suite.h"

namespace posewatch::video {

class AnnotatedVideoWriter;

/// Colour (BGR) of a decision: green accept, red reject, yellow no rule, grey no estimate.
cv::Scalar DecisionColour(bool estimate_valid, monitors::Decision d);

/// Blends `colour` into `image` where `mask` is non-zero, within `roi` only (the mask is zero outside it; the
/// full-frame default is always right, a tight roi is faster). mask: CV_8UC1 of image's size; empty = nothing.
void BlendMask(cv::Mat* image, const cv::Mat& mask, const cv::Scalar& colour, double alpha,
               const cv::Rect& roi = cv::Rect(0, 0, 1 << 30, 1 << 30));

/// A label on a black box, kept inside the image.
void PutLabel(cv::Mat* image, const std::string& text, cv::Point at, const cv::Scalar& colour, double scale);

/// A box coordinate as a drawing coordinate: clamped before the cast (a float beyond int's range is undefined
/// behaviour to cast), far enough outside any frame that the drawing is the same.
int ToPixel(double v);

/// One person as the annotation shows them.
struct PersonDrawing {
  double x = 0, y = 0, width = 0, height = 0;  ///< the tracked box, frame pixels
  int64_t track_id = -1;
  cv::Scalar colour;
  cv::Mat silhouette;            ///< the predicted silhouette in crop pixels (CV_8UC1, square); empty = none
  geometry::CropWindow window;   ///< the crop window the silhouette is in
  std::string explanation;       ///< the rejecting rule or the first invalid monitor's reason; may be empty
};

/// One frame as the annotation shows it.
struct FrameDrawing {
  cv::Mat frame;  ///< BGR, not modified (drawn on a copy)
  int64_t index = 0;
  size_t people = 0;
  std::vector<PersonDrawing> persons;
};

/// The annotated frame: each person's silhouette blended in its colour, the box, "id N", the explanation, and
/// the frame's header line.
cv::Mat DrawFrame(const FrameDrawing& d);

/// Draws and writes frames on a thread of its own (the video writer and, when `live`, the window).
class AnnotationWorker {
 public:
  /// writer: may be null (nothing written); live: show each frame in a window. depth: frames that may wait.
  AnnotationWorker(AnnotatedVideoWriter* writer, bool live, int depth = 2);
  ~AnnotationWorker();  ///< joins; pending frames are still drawn
  AnnotationWorker(const AnnotationWorker&) = delete;
  AnnotationWorker& operator=(const AnnotationWorker&) = delete;

  /// Queues a frame; waits while `depth` frames are queued. A no-op after an error.
  void Submit(FrameDrawing d);
  /// Waits until every queued frame is drawn and written; the first error, else Ok. Later calls return the same.
  base::Status Finish();
  /// The first error so far (Ok while none); does not wait.
  base::Status status() const;
  /// Milliseconds the worker spent drawing, writing and showing, over every frame so far.
  double busy_ms() const;

 private:
  void Run();
  base::Status DrawAndWrite(const FrameDrawing& d);

  AnnotatedVideoWriter* writer_;
  bool live_;
  size_t depth_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<FrameDrawing> queue_;
  bool busy_ = false;  // a frame taken off the queue is being drawn
  bool stop_ = false;
  base::Status status_;
  double busy_ms_ = 0.0;
  std::thread thread_;
};

}  // namespace posewatch::video
