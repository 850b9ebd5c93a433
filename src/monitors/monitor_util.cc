#include "monitors/monitor_util.h"

namespace posewatch::monitors::internal {

std::string MissingInputs(const PreparedFrame& frame, bool need_image, bool need_silhouette, bool need_joints,
                          bool need_crop) {
  std::string missing;
  auto add = [&](const char* what) {
    if (!missing.empty()) missing += ", ";
    missing += what;
  };
  if (frame.frame == nullptr) return "prepared frame has no source frame";
  if (need_image && !frame.has_image) add("an image");
  if ((need_image || need_crop) && !frame.crop_ok) add("a crop window overlapping the image");
  if (need_image && frame.has_image && frame.crop_ok && (frame.crop_grey.empty() || frame.crop_rgb.empty())) {
    add("the crop images");
  }
  if ((need_silhouette || need_joints) && !frame.mesh_ok) add("a finite mesh of the model's size");
  if (need_silhouette && !frame.camera_ok) add("a finite camera with s > 0");
  if (need_silhouette && frame.mesh_ok && frame.camera_ok && !frame.silhouette_ok) add("a non-empty silhouette");
  if (need_joints && frame.mesh_ok && frame.joints_h36m.rows() != 17) add("the H36M-17 joints");
  if (missing.empty()) return missing;
  return "needs " + missing + (frame.reason.empty() ? std::string() : " (" + frame.reason + ")");
}

}  // namespace posewatch::monitors::internal
