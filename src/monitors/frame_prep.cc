#include "posewatch/monitors/frame_prep.h"

#include <opencv2/imgproc.hpp>

#include <cmath>
#include <exception>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "monitors/monitor_util.h"
#include "posewatch/render/crop_image.h"

namespace posewatch::monitors {
namespace {

constexpr int kH36mJoints = 17;
/// Crop windows beyond this (centre or side, px) are rejected before integer window arithmetic.
constexpr double kMaxWindowPx = 1e7;

void AddReason(std::string* reason, const std::string& what) {
  if (!reason->empty()) *reason += "; ";
  *reason += what;
}

std::string SizeString(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }

// The steps of FramePreparer::Prepare, in the order it runs them: each sets its flags of `out` and adds its reason.

void CheckImage(const cv::Mat& image, const cv::Size& expected_size, PreparedFrame* out) {
  if (image.empty()) {
    AddReason(&out->reason, "no image");
  } else if (image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3 && image.channels() != 4)) {
    AddReason(&out->reason, "unsupported image type (expected 8-bit grey, BGR or BGRA), found depth " +
                                std::to_string(image.depth()) + " with " + std::to_string(image.channels()) +
                                " channels");
  } else if (expected_size.width > 0 && image.size() != expected_size) {
    AddReason(&out->reason, "image is " + SizeString(image.cols, image.rows) + ", expected " +
                                SizeString(expected_size.width, expected_size.height));
  } else {
    out->has_image = true;
  }
}

void CheckMesh(const geometry::Points3f& verts, int num_vertices, PreparedFrame* out) {
  if (verts.rows() != num_vertices) {
    AddReason(&out->reason, "pred_vertices has " + std::to_string(verts.rows()) + " vertices, expected " +
                                std::to_string(num_vertices));
  } else if (!verts.allFinite()) {
    AddReason(&out->reason, "pred_vertices has non-finite values");
  } else {
    out->mesh_ok = true;
  }
}

void CheckCamera(const geometry::WeakPerspectiveCamera& cam, PreparedFrame* out) {
  if (!cam.IsFinite()) {
    std::ostringstream msg;
    msg << "camera [s=" << cam.s << ", tx=" << cam.tx << ", ty=" << cam.ty << "] is not finite";
    AddReason(&out->reason, msg.str());
  } else if (!(cam.s > 0.0)) {
    std::ostringstream msg;
    msg << "camera scale s=" << cam.s << " <= 0";
    AddReason(&out->reason, msg.str());
  } else {
    out->camera_ok = true;
  }
}

void CheckCropWindow(const geometry::CropWindow& win, const cv::Mat& image, int crop, PreparedFrame* out) {
  if (!win.IsValid()) {
    std::ostringstream msg;
    msg << "crop window (center " << win.center_px.x() << "," << win.center_px.y() << ", scale " << win.scale
        << ") is not finite with scale > 0";
    AddReason(&out->reason, msg.str());
  } else if (std::abs(win.center_px.x()) > kMaxWindowPx || std::abs(win.center_px.y()) > kMaxWindowPx ||
             win.size_px() > kMaxWindowPx) {
    std::ostringstream msg;
    msg << "crop window (center " << win.center_px.x() << "," << win.center_px.y() << ", side " << win.size_px()
        << " px) is beyond 1e7 px";
    AddReason(&out->reason, msg.str());
  } else if (!image.empty()) {
    const geometry::CropWindow::Bounds b = win.PixelBounds(crop);
    const bool overlaps = b.x1 > 0 && b.y1 > 0 && b.x0 < image.cols && b.y0 < image.rows && b.width() > 0 &&
                          b.height() > 0;
    if (!overlaps) {
      std::ostringstream msg;
      msg << "crop window [" << b.x0 << "," << b.x1 << ")x[" << b.y0 << "," << b.y1
          << ") does not overlap the " << SizeString(image.cols, image.rows) << " image";
      AddReason(&out->reason, msg.str());
    } else {
      out->crop_ok = true;
    }
  } else {
    out->crop_ok = true;  // nothing to overlap with; the window itself is usable
  }
}

/// The crop in RGB and grey; both released when the frame has no usable image or window.
void CropImages(const cv::Mat& image, const geometry::CropWindow& win, int crop, PreparedFrame* out) {
  if (out->has_image && out->crop_ok) {
    const cv::Mat cropped = render::CropImage(image, win, crop);
    if (cropped.rows != crop || cropped.cols != crop) {
      out->crop_ok = false;
      AddReason(&out->reason, "cropping the image failed");
    } else if (cropped.channels() == 3) {
      cv::cvtColor(cropped, out->crop_rgb, cv::COLOR_BGR2RGB);
      cv::cvtColor(cropped, out->crop_grey, cv::COLOR_BGR2GRAY);
    } else if (cropped.channels() == 4) {
      cv::cvtColor(cropped, out->crop_rgb, cv::COLOR_BGRA2RGB);
      cv::cvtColor(cropped, out->crop_grey, cv::COLOR_BGRA2GRAY);
    } else {
      cropped.copyTo(out->crop_grey);
      cv::cvtColor(cropped, out->crop_rgb, cv::COLOR_GRAY2RGB);
    }
  }
  if (!(out->has_image && out->crop_ok)) {
    out->crop_rgb.release();
    out->crop_grey.release();
  }
}

/// The silhouette is always crop x crop; zero when it cannot be rendered.
void RenderSilhouette(const geometry::Points3f& verts, const geometry::Faces& faces,
                      const geometry::WeakPerspectiveCamera& cam, int crop, const render::RasterOptions& raster,
                      PreparedFrame* out) {
  bool rendered = false;
  if (out->mesh_ok && out->camera_ok) {
    base::StatusOr<cv::Mat> sil = render::RenderSilhouetteWeak(verts, faces, cam, crop, raster);
    if (sil.ok()) {
      out->silhouette = std::move(sil).value();
      rendered = true;
      out->silhouette_area = cv::countNonZero(out->silhouette);
      out->silhouette_ok = out->silhouette_area > 0;
      if (!out->silhouette_ok) AddReason(&out->reason, "the predicted silhouette is empty in the crop");
    } else {
      AddReason(&out->reason, "rendering the silhouette failed: " + sil.status().message());
    }
  } else {
    AddReason(&out->reason, "no silhouette (needs a valid mesh and camera)");
  }
  if (!rendered) {
    out->silhouette.create(crop, crop, CV_8UC1);
    out->silhouette.setTo(0);
  }
}

/// The edge images CannyM and FeatureM share, when the options ask for them and the frame has a crop.
void ComputeSharedEdges(const std::optional<CannyOptions>& edges, int border_px, PreparedFrame* out) {
  out->edges.canny.reset();
  if (edges && !out->crop_grey.empty()) {
    ComputeEdges(out->crop_grey, out->silhouette, *edges, border_px, &out->edges);
  }
}

/// Joints J17 = R * V, pelvis-centred, with R in compressed rows: row j has the (vertex, weight) entries
/// [row_begin[j], row_begin[j+1]). Empty ([0,3]) without a usable mesh.
void RegressJoints(const geometry::Points3f& verts, const std::vector<int32_t>& row_begin,
                   const std::vector<int32_t>& vertex, const std::vector<float>& weight, PreparedFrame* out) {
  if (out->mesh_ok) {
    out->joints_h36m.resize(kH36mJoints, 3);
    for (int j = 0; j < kH36mJoints; ++j) {
      double x = 0.0, y = 0.0, z = 0.0;
      for (int32_t k = row_begin[j]; k < row_begin[j + 1]; ++k) {
        const double w = weight[static_cast<size_t>(k)];
        const int32_t v = vertex[static_cast<size_t>(k)];
        x += w * verts(v, 0);
        y += w * verts(v, 1);
        z += w * verts(v, 2);
      }
      out->joints_h36m(j, 0) = static_cast<float>(x);
      out->joints_h36m(j, 1) = static_cast<float>(y);
      out->joints_h36m(j, 2) = static_cast<float>(z);
    }
    const Eigen::RowVector3f pelvis = out->joints_h36m.row(0);
    out->joints_h36m.rowwise() -= pelvis;
  } else {
    out->joints_h36m.resize(0, 3);
  }
}

/// After an unexpected exception: nothing of the frame is usable, and the reason says why.
void MarkUnusable(const std::string& what, PreparedFrame* out) {
  out->has_image = out->mesh_ok = out->camera_ok = out->crop_ok = out->silhouette_ok = false;
  out->edges.canny.reset();
  AddReason(&out->reason, what);
}

}  // namespace

base::Status FramePreparer::Options::Validate() const {
  if (crop_size < 16 || crop_size > 4096) {
    return base::InvalidArgumentError("FramePreparer::Options.crop_size: expected an integer in [16, 4096], found " +
                                      std::to_string(crop_size));
  }
  if (regressor.empty()) {
    return base::InvalidArgumentError("FramePreparer::Options.regressor: expected a regressor name, found \"\"");
  }
  POSEWATCH_RETURN_IF_ERROR(raster.Validate().WithContext("FramePreparer::Options.raster"));
  if (expected_image_size.width < 0 || expected_image_size.height < 0 ||
      (expected_image_size.width == 0) != (expected_image_size.height == 0)) {
    return base::InvalidArgumentError(
        "FramePreparer::Options.expected_image_size: expected 0x0 (any) or a positive size, found " +
        SizeString(expected_image_size.width, expected_image_size.height));
  }
  if (edges) POSEWATCH_RETURN_IF_ERROR(edges->Validate().WithContext("FramePreparer::Options.edges"));
  if (edge_border_px < 0 || edge_border_px > 255) {
    return base::InvalidArgumentError("FramePreparer::Options.edge_border_px: expected an integer in [0, 255], found " +
                                      std::to_string(edge_border_px));
  }
  return base::Status::Ok();
}

base::Status FramePreparer::Init(const body::BodyModel& model, const Options& options, FramePreparer* out) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  if (!model.HasRegressor(options.regressor)) {
    std::string names;
    for (const std::string& n : model.RegressorNames()) names += (names.empty() ? "" : ", ") + n;
    return base::InvalidArgumentError("FramePreparer: body model '" + model.name() + "' has no regressor '" +
                                      options.regressor + "' (it has: " + (names.empty() ? "none" : names) + ")");
  }
  const geometry::MatrixXfR& reg = model.regressor(options.regressor);
  if (reg.rows() != kH36mJoints || reg.cols() != model.num_vertices()) {
    std::ostringstream msg;
    msg << "FramePreparer: regressor '" << options.regressor << "' of body model '" << model.name()
        << "': expected shape [17," << model.num_vertices() << "], found [" << reg.rows() << "," << reg.cols()
        << "]";
    return base::InvalidArgumentError(msg.str());
  }
  out->model_ = &model;
  out->options_ = options;
  out->row_begin_.assign(1, 0);
  out->vertex_.clear();
  out->weight_.clear();
  for (int j = 0; j < kH36mJoints; ++j) {
    for (int v = 0; v < reg.cols(); ++v) {
      if (reg(j, v) != 0.0f) {
        out->vertex_.push_back(v);
        out->weight_.push_back(reg(j, v));
      }
    }
    out->row_begin_.push_back(static_cast<int32_t>(out->vertex_.size()));
  }
  return base::Status::Ok();
}

FramePreparer::FramePreparer(const body::BodyModel& model, Options options) {
  const base::Status s = Init(model, options, this);
  if (!s.ok()) throw std::invalid_argument(s.ToString());
}

base::StatusOr<FramePreparer> FramePreparer::Create(const body::BodyModel& model, Options options) {
  FramePreparer prep;
  POSEWATCH_RETURN_IF_ERROR(Init(model, options, &prep));
  return prep;
}

base::StatusOr<FramePreparer> FramePreparer::Create(std::shared_ptr<const body::BodyModel> model, Options options) {
  if (model == nullptr) return base::InvalidArgumentError("FramePreparer::Create: body model is null");
  FramePreparer prep;
  POSEWATCH_RETURN_IF_ERROR(Init(*model, options, &prep));
  prep.keep_alive_ = std::move(model);
  return prep;
}

PreparedFrame FramePreparer::Prepare(const Frame& frame) const noexcept {
  PreparedFrame out;
  Prepare(frame, &out);
  return out;
}

void FramePreparer::Prepare(const Frame& frame, PreparedFrame* out) const noexcept {
  internal::Stopwatch watch;
  out->frame = &frame;
  out->crop_size = options_.crop_size;
  out->has_image = out->mesh_ok = out->camera_ok = out->crop_ok = out->silhouette_ok = false;
  out->silhouette_area = 0;
  out->reason.clear();
  const int crop = options_.crop_size;
  try {
    CheckImage(frame.image, options_.expected_image_size, out);
    CheckMesh(frame.pred_vertices, model_->num_vertices(), out);
    CheckCamera(frame.pred_camera, out);
    CheckCropWindow(frame.crop, frame.image, crop, out);
    CropImages(frame.image, frame.crop, crop, out);
    RenderSilhouette(frame.pred_vertices, model_->faces(), frame.pred_camera, crop, options_.raster, out);
    ComputeSharedEdges(options_.edges, options_.edge_border_px, out);
    RegressJoints(frame.pred_vertices, row_begin_, vertex_, weight_, out);
  } catch (const std::exception& e) {
    MarkUnusable(std::string("internal error while preparing the frame: ") + e.what(), out);
  } catch (...) {
    MarkUnusable("internal error while preparing the frame", out);
  }
  out->prepare_ms = watch.ElapsedMs();
}

}  // namespace posewatch::monitors
