#include "posewatch/monitors/estimate_frame.h"

namespace posewatch::monitors {

Frame ToMonitorFrame(const estimator::EstimateRequest& request, const estimator::Estimate& estimate,
                     int64_t person_id, double timestamp_s, int64_t index) {
  Frame f;
  f.image = request.image;
  f.crop = request.box;
  f.person_id = person_id;
  f.timestamp_s = timestamp_s;
  f.index = index;
  if (!estimate.valid) {
    f.pred_camera = {kNaN, kNaN, kNaN};  // pred_vertices stays empty: no output to judge
    return f;
  }
  f.pred_vertices = estimate.vertices;
  f.pred_camera = estimate.camera;
  f.pred_rotmat = estimate.rotmat;
  f.pred_betas = estimate.betas;
  if (!estimate.features.empty()) f.pred_features = estimate.features;
  return f;
}

}  // namespace posewatch::monitors
