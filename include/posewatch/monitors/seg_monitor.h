// posewatch/monitors/seg_monitor.h — SegIoU (the paper's MRcnnM, §III-E): agreement between the predicted
// silhouette and the best-matching person found by a 2D segmenter.
//
// The paper's score, for the predicted silhouette M_p and a segmenter mask M_m,
//   L = 2 / (|M_m| + |M_p|) * sum_{(i,j) in M_p} 1{M_p(i,j) = M_m(i,j)} = 2 |M_p ∩ M_m| / (|M_p| + |M_m|),
// is the Dice coefficient D. It is taken over every person the segmenter found and the best (largest) D is
// kept, since the image may hold several people and the estimator describes one.
//   score = D in [0,1];  badness = 1 - D;  predicted.mask_iou = D / (2 - D)
// (the IoU of two sets with that Dice coefficient: IoU = |∩|/|∪| and D = 2|∩|/(|∪| + |∩|) give
// IoU = D / (2 - D) exactly).
//
// The comparison happens in the crop (crop_size x crop_size). Masks on the original image are resampled into
// the crop with nearest neighbour on GraphCMR's crop window; with count_mask_outside_crop (default), a
// person's pixels that fall outside the crop window still count in |M_m| (scaled to crop pixels), as they do
// in the paper, which compares on the full image — a mesh that covers only half a person is not judged on
// that half alone. A segmentation that finds nobody gives D = 0 (valid: the segmenter sees no person where
// the mesh is).
//
// Thread-safety: immutable; Evaluate is const and may run concurrently if the source's Segment may (the
// SegmentationSource contract requires it).
#pragma once

#include <opencv2/core.hpp>

#include <memory>
#include <string>

#include "posewatch/base/status.h"
#include "posewatch/monitors/monitor.h"
#include "posewatch/monitors/segmentation.h"

namespace posewatch::monitors {

/// Dice coefficient 2|a ∩ b| / (|a| + |b|) of two CV_8UC1 masks of the same size (nonzero = in the set);
/// NaN when both are empty. Throws std::invalid_argument on mismatched inputs.
double DiceCoefficient(const cv::Mat& a, const cv::Mat& b);

/// IoU of two sets whose Dice coefficient is `dice`: dice / (2 - dice) (NaN stays NaN).
double DiceToIoU(double dice);

/// The best Dice over the people of `masks` against `silhouette` (CV_8UC1 crop_size x crop_size, nonzero =
/// covered). kOriginal layers are mapped into the crop through `window` (CropWindow::PixelBounds(crop_size),
/// nearest neighbour: crop pixel (r, c) samples window pixel (floor((r + 0.5) h / crop), floor((c + 0.5) w /
/// crop))). Crop pixels that sample outside the original image (GraphCMR's zero padding) are left out of both
/// |M_p| and |M_m|: nothing can be compared there, and the true mask IoU (uncropped to the image) ignores them
/// too. The image is `image_size`, or for kOriginal layers the layers' size when image_size is 0x0; for kCrop
/// layers with image_size 0x0 every crop pixel counts. `count_outside` adds each person's pixels outside the
/// window to its area, scaled by (crop/w)(crop/h) (kOriginal only). Returns 0 when there is nobody (or the
/// silhouette lies wholly outside the image); kInvalidArgument for layers of a wrong type, differing sizes,
/// kCrop layers not of the silhouette's size, or kOriginal layers not of image_size.
base::StatusOr<double> BestPersonDice(const cv::Mat& silhouette, const PersonMasks& masks,
                                      const geometry::CropWindow& window, bool count_outside,
                                      cv::Size image_size = cv::Size());

class SegIouMonitor : public Monitor {
 public:
  struct Options {
    /// Count a person's pixels outside the crop window in its area (see the file comment). Default true.
    bool count_mask_outside_crop = true;
    /// Name of the monitor (CSV prefix). Default "seg".
    std::string name = "seg";
    base::Status Validate() const;
  };

  /// `source` must not be null (throws std::invalid_argument; Create returns kInvalidArgument).
  SegIouMonitor(std::shared_ptr<const SegmentationSource> source, Options options);
  static base::StatusOr<SegIouMonitor> Create(std::shared_ptr<const SegmentationSource> source, Options options);

  std::string name() const override { return options_.name; }
  /// Needs a non-empty silhouette and a usable crop window; original-space masks must match the frame
  /// image's size when the frame has an image. A source error (e.g. no mask file for this image) is an
  /// invalid output whose reason is the error message. Predicts mask_iou. `state` is unused.
  MonitorOutput Evaluate(const PreparedFrame& frame, StreamState* state) const noexcept override;

  const SegmentationSource& source() const { return *source_; }
  const Options& options() const { return options_; }

 private:
  std::shared_ptr<const SegmentationSource> source_;
  Options options_;
};

}  // namespace posewatch::monitors
