// posewatch/monitors/frame_prep.h — the per-frame work shared by every monitor, done once.
//
// From a Frame (image, crop window, estimator output) the preparer computes:
//   * the crop_size x crop_size crop of the image (render::CropImage, GraphCMR's window), as RGB and grey;
//   * the predicted silhouette in that crop (render::RenderSilhouetteWeak: GraphCMR's camera, focal 5000,
//     pixel-centre coverage, depth range [0.1, 100] m by default);
//   * the predicted H36M-17 joints, J = regressor * vertices, minus the pelvis row (metres, camera frame);
//   * validity flags with a reason for each failed check.
//
//   POSEWATCH_ASSIGN_OR_RETURN(auto prep, monitors::FramePreparer::Create(body::BodyModel::Builtin(), {}));
//   monitors::PreparedFrame pf;
//   prep.Prepare(frame, &pf);          // reuses pf's buffers: no image allocation once warm
//   if (!pf.valid()) POSEWATCH_LOG(kDebug) << pf.reason;
//
// Checks (each sets one flag of PreparedFrame; all failures are listed in `reason`, separated by "; "):
//   has_image     image not empty, 8-bit with 1, 3 or 4 channels, and of expected_image_size when configured
//   mesh_ok       pred_vertices has the model's vertex count and only finite values
//   camera_ok     pred_camera finite and s > 0
//   crop_ok       crop center/scale finite, scale > 0, and (with an image) the window overlaps the image
//   silhouette_ok the rendered silhouette has at least one pixel (needs mesh_ok and camera_ok)
// With Options::edges, also the Canny edges of the grey crop and of the silhouette (PreparedFrame::edges), for
// CannyM and FeatureM to share; computed whenever the crop images are.
// The silhouette and joints do not need the image; the crop images need has_image and crop_ok.
//
// Thread-safety: immutable after construction; Prepare is const and may run concurrently on distinct
// PreparedFrames. The body model must outlive the preparer (or be given as a shared_ptr).
#pragma once

#include <opencv2/core.hpp>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/body/body_model.h"
#include "posewatch/monitors/monitor.h"
#include "posewatch/render/rasterizer.h"

namespace posewatch::monitors {

class FramePreparer {
 public:
  struct Options {
    /// Side of the network's square crop, px. Default 224 (GraphCMR). Range [16, 4096].
    int crop_size = geometry::kDefaultCropSize;
    /// Name of the body model's H36M-17 regressor ([17,V]). Default "h36m".
    std::string regressor = "h36m";
    /// Depth clipping of the silhouette renderer. Default GraphCMR's [0.1, 100] m.
    render::RasterOptions raster;
    /// Expected size of Frame::image (a stream's camera resolution); an image of another size is not used
    /// (has_image = false, the reason names both sizes). Default 0x0 = any size.
    cv::Size expected_image_size = cv::Size(0, 0);
    /// Canny parameters of the shared edge images (PreparedFrame::edges, see edges.h); unset = none computed.
    /// Default unset; MonitorSuite sets it to FeatureM's (else CannyM's) parameters when either is listed, so
    /// that Canny runs twice per frame instead of four times.
    std::optional<CannyOptions> edges;
    /// Zero border around the shared edge images, px, in [0, 255]. Default 31 = FeatureM's border_pad_px, which
    /// then pads for ORB without a copy (MonitorSuite sets it to FeatureM's value).
    int edge_border_px = 31;
    base::Status Validate() const;
  };

  /// `model` must outlive the preparer. Throws std::invalid_argument where Create returns an error.
  FramePreparer(const body::BodyModel& model, Options options);
  /// Errors: kInvalidArgument (invalid options; the model lacks the regressor — the message lists the ones it
  /// has; the regressor is not [17,V]).
  static base::StatusOr<FramePreparer> Create(const body::BodyModel& model, Options options);
  /// As above, keeping the model alive.
  static base::StatusOr<FramePreparer> Create(std::shared_ptr<const body::BodyModel> model, Options options);

  /// Prepares `frame` into `out`, reusing out's image buffers. `out->frame` points to `frame`, which must
  /// outlive `out`'s use. Never throws; a frame that fails a check comes back with its flags and reason.
  void Prepare(const Frame& frame, PreparedFrame* out) const noexcept;
  PreparedFrame Prepare(const Frame& frame) const noexcept;

  const Options& options() const { return options_; }
  const body::BodyModel& body_model() const { return *model_; }

 private:
  FramePreparer() = default;
  static base::Status Init(const body::BodyModel& model, const Options& options, FramePreparer* out);

  const body::BodyModel* model_ = nullptr;
  std::shared_ptr<const body::BodyModel> keep_alive_;
  Options options_;
  // The regressor in compressed rows: row j has (vertex, weight) entries [row_begin_[j], row_begin_[j+1]).
  std::vector<int32_t> row_begin_;
  std::vector<int32_t> vertex_;
  std::vector<float> weight_;
};

}  // namespace posewatch::monitors
