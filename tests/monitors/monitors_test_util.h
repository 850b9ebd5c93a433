// Shared fixtures of the monitors tests: a tiny body model built in code and frames whose silhouette and
// image are known by construction.
#pragma once

#include <opencv2/imgproc.hpp>

#include <memory>
#include <string>

#include "posewatch/body/body_model.h"
#include "posewatch/monitors/monitor.h"

namespace posewatch::monitors::testing {

/// Vertices of the square model: 0..3 are the corners of a square of side 2*half at Z = 0 (two triangles),
/// 4..20 are the 17 H36M joints (each read by a one-hot row of the "h36m" regressor, not part of any face).
inline constexpr int kSquareModelVertices = 4 + 17;

inline std::shared_ptr<const body::BodyModel> SquareModel() {
  static const std::shared_ptr<const body::BodyModel> model = [] {
    body::BodyModelData d;
    const int V = kSquareModelVertices;
    d.v_template = geometry::Points3f::Zero(V, 3);
    d.shapedirs = geometry::MatrixXfR::Zero(3 * V, 2);
    d.j_regressor = geometry::MatrixXfR::Zero(24, V);
    d.j_regressor.col(0).setConstant(1.0f);
    d.weights = geometry::MatrixXfR::Zero(V, 24);
    d.weights.col(0).setConstant(1.0f);
    for (int k = 0; k < 24; ++k) d.parents[static_cast<size_t>(k)] = k == 0 ? -1 : (k - 1) / 2;
    d.faces.resize(2, 3);
    d.faces << 0, 1, 2, 0, 2, 3;
    geometry::MatrixXfR h36m = geometry::MatrixXfR::Zero(17, V);
    for (int j = 0; j < 17; ++j) h36m(j, 4 + j) = 1.0f;
    d.regressors["h36m"] = h36m;
    d.name = "square-test-model";
    auto m = body::BodyModel::FromData(std::move(d));
    if (!m.ok()) throw std::logic_error(m.status().ToString());
    return std::make_shared<const body::BodyModel>(std::move(m).value());
  }();
  return model;
}

/// Square-model vertices: the square [cx-half, cx+half] x [cy-half, cy+half] at Z = 0 and joint j at
/// (0.01 j, 0.02 j, 0.03 j) + offset (so the pelvis-centred joints are (0.01 j, 0.02 j, 0.03 j)).
inline geometry::Points3f SquareVertices(float half = 0.5f, float cx = 0.f, float cy = 0.f,
                                         Eigen::RowVector3f joint_offset = Eigen::RowVector3f(0.3f, -0.1f, 0.2f)) {
  geometry::Points3f v(kSquareModelVertices, 3);
  v.row(0) << cx - half, cy - half, 0.f;
  v.row(1) << cx + half, cy - half, 0.f;
  v.row(2) << cx + half, cy + half, 0.f;
  v.row(3) << cx - half, cy + half, 0.f;
  for (int j = 0; j < 17; ++j) v.row(4 + j) = Eigen::RowVector3f(0.01f * j, 0.02f * j, 0.03f * j) + joint_offset;
  return v;
}

/// A valid frame: a 224x224 BGR image with background 40 and the square drawn in grey 200 exactly where the
/// square model's silhouette falls (crop pixels [56,168) for half = 0.5, s = 1), identity crop window.
inline Frame SquareFrame() {
  Frame f;
  f.image = cv::Mat(224, 224, CV_8UC3, cv::Scalar(40, 40, 40));
  cv::rectangle(f.image, cv::Rect(56, 56, 112, 112), cv::Scalar(200, 200, 200), cv::FILLED);
  f.crop.center_px = Eigen::Vector2d(112.0, 112.0);
  f.crop.scale = 224.0 / 200.0;
  f.pred_vertices = SquareVertices();
  f.pred_camera = {1.0, 0.0, 0.0};
  f.pred_betas = std::vector<float>{0.1f, -0.2f};
  f.person_id = 7;
  f.index = 0;
  f.image_name = "images/000000.png";
  return f;
}

/// A person-like, non-convex figure (head, torso, arms, legs) filled with `value` into `img`, shifted by (dx, dy).
inline void DrawFigure(cv::Mat& img, int dx, int dy, const cv::Scalar& value) {
  auto R = [&](int x, int y, int w, int h) { cv::rectangle(img, cv::Rect(x + dx, y + dy, w, h), value, cv::FILLED); };
  cv::circle(img, cv::Point(112 + dx, 40 + dy), 16, value, cv::FILLED, cv::LINE_8);
  R(88, 58, 48, 70);    // torso
  R(60, 62, 28, 12);    // left arm
  R(136, 62, 28, 12);   // right arm
  R(90, 128, 16, 66);   // left leg
  R(118, 128, 16, 66);  // right leg
}

/// A smooth person-like blob (ellipse body and round head) filled with `value`, shifted by (dx, dy). Unlike
/// DrawFigure it has no repeated parts, so a shifted copy never lines up with it by accident.
inline void DrawBlob(cv::Mat& img, int dx, int dy, const cv::Scalar& value) {
  cv::ellipse(img, cv::Point(112 + dx, 122 + dy), cv::Size(34, 72), 0, 0, 360, value, cv::FILLED);
  cv::circle(img, cv::Point(112 + dx, 38 + dy), 16, value, cv::FILLED);
}

}  // namespace posewatch::monitors::testing
