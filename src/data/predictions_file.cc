#include "posewatch/data/predictions_file.h"

#include <limits>

#include "posewatch/io/npy.h"

namespace posewatch::data {
namespace {

std::string Extents(int64_t v, int64_t b, int64_t f) {
  return "V=" + std::to_string(v) + ", B=" + std::to_string(b) + ", F=" + std::to_string(f);
}

}  // namespace

base::StatusOr<PredictionsShape> InferPredictionsShape(const std::vector<estimator::Estimate>& estimates) {
  int64_t first = -1;
  PredictionsShape shape;
  for (size_t i = 0; i < estimates.size(); ++i) {
    const estimator::Estimate& e = estimates[i];
    if (!e.valid) continue;
    const int64_t v = e.vertices.rows();
    const int b = static_cast<int>(e.betas.size());
    const int f = static_cast<int>(e.features.size());
    if (first < 0) {
      first = static_cast<int64_t>(i);
      shape = {v, b, f};
    } else if (v != shape.num_vertices || b != shape.num_betas || f != shape.num_features) {
      return base::InvalidArgumentError("predictions: estimate " + std::to_string(i) + " has " + Extents(v, b, f) +
                                        ", estimate " + std::to_string(first) + " has " +
                                        Extents(shape.num_vertices, shape.num_betas, shape.num_features));
    }
  }
  if (first < 0) {
    return base::InvalidArgumentError("predictions: none of the " + std::to_string(estimates.size()) +
                                      " estimates is valid, so the file's vertex and betas counts are unknown; "
                                      "pass a PredictionsShape");
  }
  return shape;
}

base::Status WritePredictionsNpz(const std::string& path, const std::vector<estimator::Estimate>& estimates,
                                 const PredictionsShape& shape) {
  if (shape.num_vertices <= 0 || shape.num_betas <= 0 || shape.num_features < 0) {
    return base::InvalidArgumentError(path + ": PredictionsShape: expected V > 0, B > 0 and F >= 0, found " +
                                      Extents(shape.num_vertices, shape.num_betas, shape.num_features));
  }
  const int64_t n = static_cast<int64_t>(estimates.size());
  const int64_t V = shape.num_vertices, B = shape.num_betas, F = shape.num_features;
  constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
  // NaN-filled: an invalid estimate's row stays NaN in every array.
  std::vector<float> vertices(static_cast<size_t>(n * V * 3), kNaN), camera(static_cast<size_t>(n * 3), kNaN),
      rotmat(static_cast<size_t>(n * 216), kNaN), betas(static_cast<size_t>(n * B), kNaN),
      pose(static_cast<size_t>(n * 72), kNaN), features(static_cast<size_t>(n * F), kNaN);
  for (int64_t i = 0; i < n; ++i) {
    const estimator::Estimate& e = estimates[static_cast<size_t>(i)];
    if (!e.valid) continue;
    if (e.vertices.rows() != V || static_cast<int64_t>(e.betas.size()) != B ||
        static_cast<int64_t>(e.features.size()) != F) {
      return base::InvalidArgumentError(path + ": estimate " + std::to_string(i) + ": expected " + Extents(V, B, F) +
                                        ", found " +
                                        Extents(e.vertices.rows(), static_cast<int64_t>(e.betas.size()),
                                                static_cast<int64_t>(e.features.size())));
    }
    std::copy_n(e.features.data(), F, features.data() + i * F);
    std::copy_n(e.vertices.data(), V * 3, vertices.data() + i * V * 3);
    camera[static_cast<size_t>(i * 3 + 0)] = static_cast<float>(e.camera.s);
    camera[static_cast<size_t>(i * 3 + 1)] = static_cast<float>(e.camera.tx);
    camera[static_cast<size_t>(i * 3 + 2)] = static_cast<float>(e.camera.ty);
    for (int j = 0; j < 24; ++j) {
      for (int a = 0; a < 3; ++a) {
        for (int b = 0; b < 3; ++b) rotmat[static_cast<size_t>(i * 216 + (j * 3 + a) * 3 + b)] = e.rotmat[j](a, b);
      }
    }
    std::copy_n(e.betas.data(), B, betas.data() + i * B);
    std::copy_n(e.pose.data(), 72, pose.data() + i * 72);
  }
  io::NpzWriter out;
  out.Add("pred_vertices", io::NpyArray::FromFloat32({n, V, 3}, vertices.data()));
  out.Add("pred_camera", io::NpyArray::FromFloat32({n, 3}, camera.data()));
  out.Add("pred_rotmat", io::NpyArray::FromFloat32({n, 24, 3, 3}, rotmat.data()));
  out.Add("pred_betas", io::NpyArray::FromFloat32({n, B}, betas.data()));
  out.Add("pred_pose", io::NpyArray::FromFloat32({n, 72}, pose.data()));
  if (F > 0) out.Add("pred_features", io::NpyArray::FromFloat32({n, F}, features.data()));
  return out.Write(path, /*compressed=*/false);
}

base::Status WritePredictionsNpz(const std::string& path, const std::vector<estimator::Estimate>& estimates) {
  POSEWATCH_ASSIGN_OR_RETURN(PredictionsShape shape, InferPredictionsShape(estimates));
  return WritePredictionsNpz(path, estimates, shape);
}

}  // namespace posewatch::data
