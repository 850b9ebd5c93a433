// posewatch/geometry/types.h — the array types every module exchanges.
//
// Points are rows: a [N,3] float32 array of vertices in metres is a Points3f with N rows, laid out exactly
// like numpy's C-ordered (N,3) float32 array, so it maps to and from .npy without copies of meaning.
// Frames: unless a name says otherwise, 3D points are in the camera frame of the estimator
// (x right, y down, z forward), metres.
#pragma once

#include <Eigen/Core>
#include <cstdint>

namespace posewatch::geometry {

/// [N,3] float32, row-major (one point per row).
using Points3f = Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>;
/// [N,3] float64, row-major.
using Points3d = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
/// [N,2] float32 pixel coordinates (u = column, v = row), row-major.
using Points2f = Eigen::Matrix<float, Eigen::Dynamic, 2, Eigen::RowMajor>;
/// [N,2] float64, row-major.
using Points2d = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;
/// [F,3] int32 triangle vertex indices, row-major.
using Faces = Eigen::Matrix<int32_t, Eigen::Dynamic, 3, Eigen::RowMajor>;
/// Dense row-major float matrix (regressors [J,V], skinning weights [V,24], blend shapes [V*3,K]).
using MatrixXfR = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

}  // namespace posewatch::geometry
