// posewatch/data/predictions_file.h — writing an estimator's outputs as a predictions .npz in GraphCMR's
// names, which every command reads back through `--predictions` (data/dataset.h).
//
//   POSEWATCH_RETURN_IF_ERROR(data::WritePredictionsNpz("pred.npz", estimates));
//   // posewatch score --data out/demo/street --predictions pred.npz ...
//
// File contract (row i = estimates[i]; numpy.savez layout, uncompressed, written atomically):
//   pred_vertices (N,V,3) float32  metres, camera-frame orientation, no translation
//   pred_camera   (N,3)   float32  [s, tx, ty] in the 224 crop
//   pred_rotmat   (N,24,3,3) float32  local rotations, [0] = global orientation
//   pred_betas    (N,B)   float32
//   pred_pose     (N,72)  float32  axis-angle of pred_rotmat
//   pred_features (N,F)   float32  only when the valid estimates carry Estimate::features (white-box monitors);
//                                  every valid estimate must then have the same F
// An invalid estimate (valid = false: unreadable image, unusable box) is written as a row of NaN in every array —
// never zeros, which would be a plausible tiny mesh with a zero camera. NaN is what every reader already treats
// as "no output": a monitor's frame preparation flags the camera (camera_ok = false) and returns valid = false
// with a reason; the true losses give MPJPE / REC / shape error NaN and mask IoU 0 (GraphCMR renders nothing for
// an unusable camera).
//
// Thread-safety: pure function of its arguments.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/estimator/image_estimator.h"

namespace posewatch::data {

/// The per-row extents of a predictions file.
struct PredictionsShape {
  int64_t num_vertices = 0;  ///< V, > 0
  int num_betas = 0;         ///< B, > 0
  int num_features = 0;      ///< F, >= 0 (0 = no pred_features array)
};

/// The shape of the valid estimates. Errors: kInvalidArgument when there is no valid estimate (nothing to take
/// the shape from) or when two valid estimates differ (naming both rows and their V / B / F).
base::StatusOr<PredictionsShape> InferPredictionsShape(const std::vector<estimator::Estimate>& estimates);

/// Writes the file described above. Every valid estimate must have `shape`'s V, B and F (kInvalidArgument naming
/// the row, the expected and the found extents); N = 0 is allowed. Errors also: kInvalidArgument for a shape
/// with V or B <= 0; kNotFound (missing directory), kInternal (I/O) from the npz writer.
base::Status WritePredictionsNpz(const std::string& path, const std::vector<estimator::Estimate>& estimates,
                                 const PredictionsShape& shape);
/// As above with InferPredictionsShape(estimates).
base::Status WritePredictionsNpz(const std::string& path, const std::vector<estimator::Estimate>& estimates);

}  // namespace posewatch::data
