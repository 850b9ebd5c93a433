// posewatch/video/foreground_masks.h — a static camera's moving foreground as person masks: a segmentation source
// for SegIoU (`posewatch watch --seg bgsub`) and the reference of the "real-video Mask IoU".
//
//   auto fg = std::make_shared<video::ForegroundSegmentation>();
//   suite_options.segmentation = fg;  suite_options.monitors.push_back("seg");
//   for (each frame t) {
//     fg->SetFrame(t, detector->foreground());      // before evaluating frame t's people (Frame::index = t)
//     ...
//     double iou = video::RealMaskIoU(prepared.silhouette, detector->foreground(), person_box, crop_window);
//   }
//
// What the foreground is, and what it is not (limits of the reference): pixels that differ from a background
// model learned over the last seconds (MOG2, video/person_detector.h). It has no notion of "person": a shadow
// not recognised as one, a carried bag or a bicycle count as the person; two people overlapping form one blob;
// someone standing still fades into the background (and then has no reference at all); compression noise and
// lighting changes add speckle. The real-video Mask IoU is therefore a noisy reference: it is close to the true
// Mask IoU for an isolated walking person, and wrong for the cases above.
//
// Thread-safety: Segment may be called concurrently; SetFrame takes a lock and must not race with the frame it
// replaces being evaluated (the online loop sets frame t, then evaluates frame t's people).
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <mutex>
#include <string>

#include "posewatch/monitors/segmentation.h"
#include "posewatch/video/box.h"

namespace posewatch::video {

/// The foreground of the current frame as a SegmentationSource: each connected component is one person
/// (one label layer in MaskSpace::kOriginal).
class ForegroundSegmentation : public monitors::SegmentationSource {
 public:
  std::string name() const override { return "bgsub"; }
  /// Sets frame `frame_index`'s foreground (CV_8UC1, nonzero = foreground; empty = nobody).
  /// Errors: kInvalidArgument for a non-empty mask of another type.
  base::Status SetFrame(int64_t frame_index, const cv::Mat& foreground);
  /// The components of the frame set last. Errors: kNotFound when the prepared frame's Frame::index is not the
  /// frame set last (the loop evaluated a frame it did not set), naming both indices.
  base::StatusOr<monitors::PersonMasks> Segment(const monitors::PreparedFrame& frame) const override;

 private:
  mutable std::mutex mutex_;
  int64_t frame_index_ = -1;
  cv::Mat labels_;  // CV_32SC1 components, or empty
};

/// The real-video Mask IoU of one person: IoU, in the 224 crop of `window`, between the estimator's silhouette
/// (`silhouette_crop`, CV_8UC1 crop x crop, nonzero = covered; PreparedFrame::silhouette) and the foreground
/// pixels inside the person's box `box` (`foreground`, CV_8UC1 of the image's size). Crop pixels outside the
/// image are left out (as in SegIoU and the true Mask IoU). NaN when the box holds no foreground (no
/// reference) or the inputs are unusable (empty, wrong type, invalid window).
double RealMaskIoU(const cv::Mat& silhouette_crop, const cv::Mat& foreground, const Box& box,
                   const geometry::CropWindow& window);

}  // namespace posewatch::video
