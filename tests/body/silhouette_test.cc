// The built-in model rendered with the render module: its silhouette is one region with no holes.
#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "posewatch/body/builtin_model.h"
#include "posewatch/body/poses.h"
#include "posewatch/render/rasterizer.h"

namespace posewatch::body {
namespace {

// A camera 5 m in front of the body (model frame y up, facing +z -> camera y down, looking at its front),
// yawed by `yaw` radians about the vertical axis.
geometry::PinholeCamera FrontCamera(double yaw, int size) {
  geometry::PinholeCamera cam;
  cam.fx = cam.fy = 1.2 * size;
  cam.cx = cam.cy = 0.5 * size;
  cam.R = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal() * AxisAngleToMatrix(Eigen::Vector3d(0.0, yaw, 0.0));
  cam.t = Eigen::Vector3d(0.0, -0.3, 5.0);
  return cam;
}

struct Case {
  const char* pose;
  double yaw;
};

class BuiltinSilhouette : public ::testing::TestWithParam<Case> {};

TEST_P(BuiltinSilhouette, IsOneConnectedRegionWithoutHoles) {
  const BodyModel& m = BodyModel::Builtin();
  const BodyOutput out = m.ForwardAxisAngle(NamedPose(GetParam().pose).value(), {}).value();
  const int size = 400;
  base::StatusOr<cv::Mat> sil = render::RenderSilhouette(out.vertices, m.faces(), FrontCamera(GetParam().yaw, size),
                                                         size, size);
  ASSERT_TRUE(sil.ok()) << sil.status().ToString();
  const int area = cv::countNonZero(*sil);
  EXPECT_GT(area, 2000) << "the person (about 165 px tall) fills a good part of the image";
  cv::Mat labels;
  // Foreground with 8-connectivity, background with 4-connectivity (the dual pair): exactly one of each.
  EXPECT_EQ(cv::connectedComponents(*sil, labels, 8), 2) << "label 0 = background, 1 = the person";
  cv::Mat background = 255 - *sil;
  EXPECT_EQ(cv::connectedComponents(background, labels, 4), 2) << "holes in the silhouette";
  // Nothing touches the border (the whole person is in view).
  EXPECT_EQ(cv::countNonZero(sil->row(0)) + cv::countNonZero(sil->row(size - 1)) +
                cv::countNonZero(sil->col(0)) + cv::countNonZero(sil->col(size - 1)),
            0);
}

INSTANTIATE_TEST_SUITE_P(Poses, BuiltinSilhouette,
                         ::testing::Values(Case{"t", 0.0}, Case{"walk", 0.0}, Case{"walk", -1.5708},
                                           Case{"walk", -0.8}, Case{"t", 1.5708}),
                         [](const ::testing::TestParamInfo<Case>& info) {
                           return std::string(info.param.pose) + "_yaw" + std::to_string(info.index);
                         });

}  // namespace
}  // namespace posewatch::body
