// FramePreparer: crop, silhouette, joints and validity flags on frames known by construction.
#include <gtest/gtest.h>

#include <cmath>

#include "monitors/monitors_test_util.h"
#include "posewatch/monitors/frame_prep.h"

namespace posewatch::monitors {
namespace {

using testing::SquareFrame;
using testing::SquareModel;

FramePreparer MakePreparer(FramePreparer::Options o = {}) {
  auto p = FramePreparer::Create(SquareModel(), o);
  if (!p.ok()) throw std::logic_error(p.status().ToString());
  return std::move(p).value();
}

TEST(FramePreparer, ValidFrameGivesSilhouetteCropAndJoints) {
  FramePreparer prep = MakePreparer();
  Frame f = SquareFrame();
  PreparedFrame pf = prep.Prepare(f);
  ASSERT_TRUE(pf.valid()) << pf.reason;
  EXPECT_EQ(pf.reason, "");
  EXPECT_EQ(pf.frame, &f);
  // The square [-0.5, 0.5]^2 with s = 1 covers pixel centres in [56, 168]: columns and rows 56..167.
  EXPECT_EQ(pf.silhouette_area, 112 * 112);
  EXPECT_EQ(pf.silhouette.at<uint8_t>(56, 56), 255);
  EXPECT_EQ(pf.silhouette.at<uint8_t>(167, 167), 255);
  EXPECT_EQ(pf.silhouette.at<uint8_t>(55, 100), 0);
  EXPECT_EQ(pf.silhouette.at<uint8_t>(100, 168), 0);
  // Identity crop of a 224 image.
  ASSERT_EQ(pf.crop_grey.size(), cv::Size(224, 224));
  EXPECT_EQ(pf.crop_grey.at<uint8_t>(100, 100), 200);
  EXPECT_EQ(pf.crop_grey.at<uint8_t>(10, 10), 40);
  // Joints: pelvis-centred, joint j at (0.01 j, 0.02 j, 0.03 j).
  ASSERT_EQ(pf.joints_h36m.rows(), 17);
  for (int j = 0; j < 17; ++j) {
    EXPECT_NEAR(pf.joints_h36m(j, 0), 0.01 * j, 1e-6);
    EXPECT_NEAR(pf.joints_h36m(j, 1), 0.02 * j, 1e-6);
    EXPECT_NEAR(pf.joints_h36m(j, 2), 0.03 * j, 1e-6);
  }
  EXPECT_GE(pf.prepare_ms, 0.0);
}

TEST(FramePreparer, CropRgbIsInRgbOrder) {
  FramePreparer prep = MakePreparer();
  Frame f = SquareFrame();
  f.image.setTo(cv::Scalar(255, 0, 0));  // BGR blue
  PreparedFrame pf = prep.Prepare(f);
  ASSERT_TRUE(pf.has_image);
  const cv::Vec3b px = pf.crop_rgb.at<cv::Vec3b>(100, 100);
  EXPECT_EQ(px[0], 0);
  EXPECT_EQ(px[2], 255);
}

TEST(FramePreparer, GreyImagesAreAccepted) {
  FramePreparer prep = MakePreparer();
  Frame f = SquareFrame();
  cv::Mat grey;
  cv::cvtColor(f.image, grey, cv::COLOR_BGR2GRAY);
  f.image = grey;
  PreparedFrame pf = prep.Prepare(f);
  ASSERT_TRUE(pf.valid()) << pf.reason;
  EXPECT_EQ(pf.crop_rgb.type(), CV_8UC3);
}

TEST(FramePreparer, ReusesBuffersAcrossFrames) {
  FramePreparer prep = MakePreparer();
  Frame f = SquareFrame();
  PreparedFrame pf;
  prep.Prepare(f, &pf);
  const uint8_t* grey = pf.crop_grey.data;
  prep.Prepare(f, &pf);
  EXPECT_EQ(pf.crop_grey.data, grey);
}

TEST(FramePreparer, EachBadInputClearsItsFlagWithAReason) {
  FramePreparer prep = MakePreparer();
  struct Case {
    const char* name;
    void (*mutate)(Frame&);
    bool PreparedFrame::*flag;
    const char* reason_part;
  };
  const Case cases[] = {
      {"no image", [](Frame& f) { f.image = cv::Mat(); }, &PreparedFrame::has_image, "no image"},
      {"float image", [](Frame& f) { f.image = cv::Mat::zeros(224, 224, CV_32FC3); }, &PreparedFrame::has_image,
       "unsupported image type"},
      {"NaN vertex", [](Frame& f) { f.pred_vertices(2, 1) = NAN; }, &PreparedFrame::mesh_ok, "non-finite"},
      {"wrong vertex count", [](Frame& f) { f.pred_vertices.conservativeResize(5, 3); }, &PreparedFrame::mesh_ok,
       "expected 21"},
      {"NaN camera", [](Frame& f) { f.pred_camera.tx = NAN; }, &PreparedFrame::camera_ok, "not finite"},
      {"negative camera", [](Frame& f) { f.pred_camera.s = -0.3; }, &PreparedFrame::camera_ok, "s=-0.3 <= 0"},
      {"zero scale crop", [](Frame& f) { f.crop.scale = 0.0; }, &PreparedFrame::crop_ok, "crop window"},
      {"off-image crop", [](Frame& f) { f.crop.center_px = Eigen::Vector2d(5000, 5000); }, &PreparedFrame::crop_ok,
       "does not overlap"},
      {"tiny camera scale", [](Frame& f) { f.pred_camera.s = 0.3; }, &PreparedFrame::silhouette_ok, "empty"},
      {"off-crop mesh", [](Frame& f) { f.pred_camera.tx = 5.0; }, &PreparedFrame::silhouette_ok, "empty"},
  };
  for (const Case& c : cases) {
    Frame f = SquareFrame();
    c.mutate(f);
    PreparedFrame pf = prep.Prepare(f);
    EXPECT_FALSE(pf.*(c.flag)) << c.name;
    EXPECT_FALSE(pf.valid()) << c.name;
    EXPECT_NE(pf.reason.find(c.reason_part), std::string::npos) << c.name << ": " << pf.reason;
    EXPECT_EQ(pf.silhouette.size(), cv::Size(224, 224)) << c.name;  // always allocated, zero when not rendered
  }
}

TEST(FramePreparer, UnexpectedImageSizeIsNotUsed) {
  FramePreparer::Options o;
  o.expected_image_size = cv::Size(640, 480);
  FramePreparer prep = MakePreparer(o);
  Frame f = SquareFrame();
  PreparedFrame pf = prep.Prepare(f);
  EXPECT_FALSE(pf.has_image);
  EXPECT_NE(pf.reason.find("expected 640x480"), std::string::npos) << pf.reason;
  EXPECT_TRUE(pf.crop_grey.empty());
  EXPECT_TRUE(pf.silhouette_ok);  // the silhouette does not need the image
}

TEST(FramePreparer, CreateRejectsAMissingOrMisshapenRegressor) {
  FramePreparer::Options o;
  o.regressor = "lsp14";
  auto p = FramePreparer::Create(SquareModel(), o);
  EXPECT_EQ(p.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(p.status().message().find("h36m"), std::string::npos) << p.status().message();  // lists what exists
  EXPECT_EQ(FramePreparer::Create(std::shared_ptr<const body::BodyModel>(), {}).status().code(),
            base::StatusCode::kInvalidArgument);
  EXPECT_THROW(FramePreparer(*SquareModel(), o), std::invalid_argument);
}

TEST(FramePreparerOptions, DefaultsAreValidAndEachConstraintIsChecked) {
  EXPECT_TRUE(FramePreparer::Options{}.Validate().ok());
  auto code = [](auto mutate) {
    FramePreparer::Options o;
    mutate(o);
    return o.Validate().code();
  };
  using C = base::StatusCode;
  EXPECT_EQ(code([](auto& o) { o.crop_size = 8; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.regressor = ""; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.raster.z_near_m = 0.0; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.expected_image_size = cv::Size(640, 0); }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.edges = CannyOptions{}; o.edges->aperture = 4; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.edge_border_px = -1; }), C::kInvalidArgument);
  EXPECT_EQ(code([](auto& o) { o.edge_border_px = 256; }), C::kInvalidArgument);
}

TEST(FramePreparer, EdgesAreMadeOnlyWhenAskedAndOnlyWithACrop) {
  FramePreparer::Options o;
  o.edges = CannyOptions{};
  FramePreparer with(*testing::SquareModel(), o), without(*testing::SquareModel(), {});
  Frame f = testing::SquareFrame();
  PreparedFrame pf = with.Prepare(f);
  ASSERT_TRUE(pf.edges.Has(CannyOptions{}));
  EXPECT_EQ(pf.edges.border_px, 31);
  EXPECT_GT(cv::countNonZero(pf.edges.image), 0);
  EXPECT_GT(cv::countNonZero(pf.edges.silhouette), 0);
  EXPECT_FALSE(without.Prepare(f).edges.canny.has_value());
  // The same buffers for a frame without an image: the edges of the previous frame must not survive.
  f.image = cv::Mat();
  with.Prepare(f, &pf);
  EXPECT_FALSE(pf.edges.canny.has_value());
}

}  // namespace
}  // namespace posewatch::monitors
