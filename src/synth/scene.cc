#include "posewatch/synth/scene.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <limits>

#include "posewatch/body/joint_sets.h"
#include "posewatch/body/rotation.h"
#include "synth/person_render.h"

namespace posewatch::synth {
namespace {

using body::kPi;
using body::Rx;
using body::Ry;

constexpr double kFps = 10.0;
double Deg(double d) { return d * kPi / 180.0; }

// Camera rotation world -> camera for a camera pitched down by `pitch` (rad).
Eigen::Matrix3d CameraFromWorld(double pitch) { return Rx(pitch); }

// A fixed field of standard normal noise in 1/32 units (int16, 3 channels), tiled over images for sensor noise.
constexpr int kNoiseTileSize = 1024;
const cv::Mat& NoiseTile() {
  static const cv::Mat tile = [] {
    cv::Mat t(kNoiseTileSize, kNoiseTileSize, CV_16SC3);
    base::Rng rng(0x5EED5EEDULL);
    for (int r = 0; r < t.rows; ++r) {
      int16_t* p = t.ptr<int16_t>(r);
      for (int c = 0; c < 3 * t.cols; ++c) p[c] = static_cast<int16_t>(std::lround(32.0 * rng.Normal()));
    }
    return t;
  }();
  return tile;
}

// Adds N(0, sigma^2) noise (8-bit levels) per pixel and channel from the tile at a random offset. Integer
// arithmetic in a simple loop the compiler vectorises: delta = round(t * k / 4096) with t = 32 N, k = 128 sigma.
void AddSensorNoise(cv::Mat* image, double sigma, base::Rng& rng) {
  if (sigma <= 0.0) return;
  const cv::Mat& tile = NoiseTile();
  const int k = static_cast<int>(std::lround(sigma * 128.0));
  const int W = image->cols, H = image->rows;
  const int ox = W <= kNoiseTileSize ? static_cast<int>(rng.UniformInt(static_cast<uint64_t>(kNoiseTileSize - W + 1))) : 0;
  const int oy = static_cast<int>(rng.UniformInt(static_cast<uint64_t>(kNoiseTileSize)));
  for (int r = 0; r < H; ++r) {
    uint8_t* p = image->ptr<uint8_t>(r);
    const int16_t* t = tile.ptr<int16_t>((r + oy) % kNoiseTileSize);
    if (W <= kNoiseTileSize) {
      const int16_t* tt = t + 3 * ox;
      for (int i = 0; i < 3 * W; ++i) {
        const int v = p[i] + ((tt[i] * k + 2048) >> 12);
        p[i] = static_cast<uint8_t>(v < 0 ? 0 : (v > 255 ? 255 : v));
      }
    } else {  // images wider than the tile: wrap the columns
      for (int i = 0; i < 3 * W; ++i) {
        const int v = p[i] + ((t[i % (3 * kNoiseTileSize)] * k + 2048) >> 12);
        p[i] = static_cast<uint8_t>(v < 0 ? 0 : (v > 255 ? 255 : v));
      }
    }
  }
}

// A soft contact shadow on the ground around a standing person's ground point (street: the ground plane is the
// real one of the video): the ground disc of radius `radius_m` projected into the image, darkened by up to
// `strength` with a smooth falloff. Drawn on the background before the person is composited.
void DrawContactShadow(cv::Mat* image, const Eigen::Matrix3d& R_cw, double f, double cx, double cy,
                       const Eigen::Vector3d& ground_w, double radius_m, double strength) {
  const Eigen::Vector3d c = R_cw * ground_w;
  if (c.z() < 0.5) return;
  auto project = [&](const Eigen::Vector3d& p_w) {
    const Eigen::Vector3d p = R_cw * p_w;
    return Eigen::Vector2d(f * p.x() / p.z() + cx, f * p.y() / p.z() + cy);
  };
  const Eigen::Vector2d centre = project(ground_w);
  const double ax = 0.5 * (project(ground_w + Eigen::Vector3d(radius_m, 0, 0)) -
                           project(ground_w - Eigen::Vector3d(radius_m, 0, 0))).norm();
  const double ay = 0.5 * (project(ground_w + Eigen::Vector3d(0, 0, radius_m)) -
                           project(ground_w - Eigen::Vector3d(0, 0, radius_m))).norm();
  if (!(ax > 0.5 && ay > 0.25)) return;
  const int x0 = std::max(0, static_cast<int>(centre.x() - ax) - 1), x1 = std::min(image->cols, static_cast<int>(centre.x() + ax) + 2);
  const int y0 = std::max(0, static_cast<int>(centre.y() - ay) - 1), y1 = std::min(image->rows, static_cast<int>(centre.y() + ay) + 2);
  for (int y = y0; y < y1; ++y) {
    cv::Vec3b* p = image->ptr<cv::Vec3b>(y);
    const double dy = (y + 0.5 - centre.y()) / ay;
    for (int x = x0; x < x1; ++x) {
      const double dx = (x + 0.5 - centre.x()) / ax;
      const double r2 = dx * dx + dy * dy;
      if (r2 >= 1.0) continue;
      const double k = 1.0 - strength * (1.0 - r2) * (1.0 - r2);
      for (int ch = 0; ch < 3; ++ch) p[x][ch] = static_cast<uint8_t>(p[x][ch] * k);
    }
  }
}

double Uniform(base::Rng& rng, double lo, double hi) { return lo >= hi ? lo : rng.Uniform(lo, hi); }

// Minimal rotation that turns `ray` (unit, camera frame) onto the optical axis (0, 0, 1).
Eigen::Matrix3d CropCameraRotation(const Eigen::Vector3d& ray) {
  const Eigen::Vector3d z(0.0, 0.0, 1.0);
  const Eigen::Vector3d axis = ray.cross(z);
  const double s = axis.norm(), c = ray.dot(z);
  if (s < 1e-12) return Eigen::Matrix3d::Identity();
  return body::AxisAngleToMatrix(Eigen::Vector3d(axis / s * std::atan2(s, c)));
}

}  // namespace

std::string_view ToString(Domain domain) { return domain == Domain::kStudio ? "studio" : "street"; }

base::StatusOr<Domain> DomainFromString(std::string_view name) {
  if (name == "studio") return Domain::kStudio;
  if (name == "street") return Domain::kStreet;
  return base::InvalidArgumentError("unknown domain '" + std::string(name) + "'; expected studio or street");
}

std::array<double, 7> FactorValues(const HiddenFactors& f) {
  return {f.occlusion, f.truncation, f.height_px, f.contrast, f.clutter, f.blur_px, f.atypicality};
}

SceneOptions SceneOptions::Studio() { return SceneOptions{}; }

SceneOptions SceneOptions::Street() {
  SceneOptions o;
  o.domain = Domain::kStreet;
  o.image_width = 768;
  o.image_height = 576;
  o.min_person_height_px = 50.0;
  o.max_person_height_px = 150.0;
  o.min_focal_fraction = 0.85;
  o.max_focal_fraction = 1.15;
  o.min_pitch_deg = 20.0;
  o.max_pitch_deg = 38.0;
  o.occluder_probability = 0.55;
  o.max_occluder_height_fraction = 0.6;
  o.other_person_probability = 0.2;
  o.truncation_probability = 0.2;
  o.min_blur_px = 0.5;
  o.max_blur_px = 1.5;
  o.min_haze = 0.1;
  o.max_haze = 0.35;
  o.min_noise_sigma = 2.0;
  o.max_noise_sigma = 6.0;
  o.min_ambient = 0.5;
  o.max_ambient = 0.7;
  o.min_diffuse = 0.25;
  o.max_diffuse = 0.45;
  o.atypical_pose_probability = 0.15;
  return o;
}

base::Status SceneOptions::Validate() const {
  auto range = [](const char* name, double lo, double hi, double min_allowed, double max_allowed) -> base::Status {
    if (!(lo >= min_allowed && hi <= max_allowed && lo <= hi)) {
      return base::InvalidArgumentError(std::string("SceneOptions.") + name + ": expected " +
                                        std::to_string(min_allowed) + " <= min <= max <= " +
                                        std::to_string(max_allowed) + ", found " + std::to_string(lo) + " .. " +
                                        std::to_string(hi));
    }
    return base::Status::Ok();
  };
  if (image_width < 64 || image_width > 4096 || image_height < 64 || image_height > 4096) {
    return base::InvalidArgumentError("SceneOptions.image_width/image_height: expected each in [64, 4096], found " +
                                      std::to_string(image_width) + "x" + std::to_string(image_height));
  }
  const double inf = std::numeric_limits<double>::infinity();
  POSEWATCH_RETURN_IF_ERROR(range("person_height_px", min_person_height_px, max_person_height_px, 1e-3, inf));
  POSEWATCH_RETURN_IF_ERROR(range("focal_fraction", min_focal_fraction, max_focal_fraction, 1e-3, inf));
  POSEWATCH_RETURN_IF_ERROR(range("pitch_deg", min_pitch_deg, max_pitch_deg, -30.0, 80.0));
  POSEWATCH_RETURN_IF_ERROR(range("camera_height_m", min_camera_height_m, max_camera_height_m, 1e-3, inf));
  POSEWATCH_RETURN_IF_ERROR(range("occluder_probability", occluder_probability, occluder_probability, 0.0, 1.0));
  POSEWATCH_RETURN_IF_ERROR(range("max_occluder_height_fraction", max_occluder_height_fraction,
                                  max_occluder_height_fraction, 1e-6, 1.0));
  POSEWATCH_RETURN_IF_ERROR(range("other_person_probability", other_person_probability, other_person_probability, 0.0, 1.0));
  POSEWATCH_RETURN_IF_ERROR(range("truncation_probability", truncation_probability, truncation_probability, 0.0, 1.0));
  POSEWATCH_RETURN_IF_ERROR(range("blur_px", min_blur_px, max_blur_px, 0.0, 50.0));
  POSEWATCH_RETURN_IF_ERROR(range("haze", min_haze, max_haze, 0.0, 0.999));
  POSEWATCH_RETURN_IF_ERROR(range("noise_sigma", min_noise_sigma, max_noise_sigma, 0.0, 100.0));
  POSEWATCH_RETURN_IF_ERROR(range("ambient", min_ambient, max_ambient, 0.0, 10.0));
  POSEWATCH_RETURN_IF_ERROR(range("diffuse", min_diffuse, max_diffuse, 0.0, 10.0));
  POSEWATCH_RETURN_IF_ERROR(range("betas_stddev", betas_stddev, betas_stddev, 0.0, 5.0));
  POSEWATCH_RETURN_IF_ERROR(range("atypical_pose_probability", atypical_pose_probability, atypical_pose_probability, 0.0, 1.0));
  return raster.Validate();
}

// ---------------------------------------------------------------------------------------------------------

namespace {

// A person that can be placed and posed in the scene (the subject, or another pedestrian as an occluder).
struct Actor {
  std::vector<float> betas;
  internal::Appearance appearance;
  MotionParams motion;
  Eigen::Vector3d ground0_w = Eigen::Vector3d::Zero();  // ground point under the pelvis at t = 0, world
  double stature_m = 1.7;
};

// Static image-space occluders of a sequence: a colour layer and its mask.
struct OccluderLayer {
  cv::Mat colour;  // CV_8UC3
  cv::Mat mask;    // CV_8UC1, 255 = occluder
  bool any = false;
};

struct PosedActor {
  body::RotationSet rotations;  // after the pose round trip; [0] = global orientation in the camera frame
  std::array<float, 72> pose{};
  body::BodyOutput body;
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Eigen::Vector3d ground_w = Eigen::Vector3d::Zero();  // ground point under the pelvis, world frame
};

}  // namespace

struct SequenceScene::State {
  const BackgroundLibrary* backgrounds = nullptr;
  Actor subject;
  bool has_other = false;
  Actor other;
  double focal = 500, cx = 320, cy = 240;
  Eigen::Matrix3d R_cw = Eigen::Matrix3d::Identity();
  internal::Lighting light;
  std::vector<cv::Mat> background_frames;  // 1 (studio) or num_frames (street)
  OccluderLayer occluders;
  uint64_t frame_seed = 0;

  base::Status Pose(const body::BodyModel& model, const Actor& actor, double t, PosedActor* out,
                    PoseAngles* angles) const;
  // Steps of SequenceScene::Render.
  /// The subject's ground truth in the crop camera, the scene camera turned about its centre to look at the
  /// centre of the person's box.
  base::Status TruthInCropCamera(const body::BodyModel& model, const PosedActor& posed, int W, int H,
                                 FrameTruth* truth) const;
  /// The other pedestrian at time t, drawn over *image (with its contact shadow in the street); its coverage
  /// joins *occ_mask.
  base::Status DrawOtherPedestrian(const body::BodyModel& model, double t, const geometry::PinholeCamera& crop_camera,
                                   const SceneOptions& options, double blur, double haze, cv::Mat* image,
                                   cv::Mat* occ_mask) const;
};

base::Status SequenceScene::State::Pose(const body::BodyModel& model, const Actor& actor, double t, PosedActor* out,
                                        PoseAngles* angles) const {
  const MotionFrame m = EvaluateMotion(actor.motion, t);
  if (angles) *angles = m.angles;
  body::RotationSet rot = m.rotations;
  const Eigen::Matrix3d R_wb = Ry(m.heading_rad) * Rx(kPi) * rot[0].cast<double>();
  rot[0] = (R_cw * R_wb).cast<float>();
  // Round trip through axis-angle so that the stored `pose` regenerates exactly the rendered mesh.
  body::RotationsToPose(rot, out->pose.data());
  out->rotations = body::PoseToRotations(out->pose.data());
  POSEWATCH_RETURN_IF_ERROR(model.Forward(out->rotations, actor.betas.data(), static_cast<int>(actor.betas.size()),
                                          &out->body));
  // Put the lowest vertex on the ground, the pelvis above the actor's ground point.
  const Eigen::Vector3f down_c = R_cw.col(1).cast<float>();  // world +y (down) in camera coordinates
  const Eigen::RowVector3f j0 = out->body.joints.row(0);
  float d_max = -std::numeric_limits<float>::max();
  for (int v = 0; v < out->body.vertices.rows(); ++v) {
    d_max = std::max(d_max, (out->body.vertices.row(v) - j0).dot(down_c.transpose()));
  }
  const Eigen::Vector3d ground_w = actor.ground0_w + Eigen::Vector3d(m.ground_xz_m.x(), 0.0, m.ground_xz_m.y());
  const Eigen::Vector3d pelvis_w = ground_w - Eigen::Vector3d(0.0, d_max, 0.0);
  out->translation = R_cw * pelvis_w - j0.transpose().cast<double>();
  out->ground_w = ground_w;
  return base::Status::Ok();
}

SequenceScene::SequenceScene(SequenceScene&&) noexcept = default;
SequenceScene& SequenceScene::operator=(SequenceScene&&) noexcept = default;
SequenceScene::~SequenceScene() = default;

namespace {

std::vector<float> SampleBetas(const body::BodyModel& model, double stddev, base::Rng& rng) {
  const int n = std::min(10, model.num_betas());
  std::vector<float> b(static_cast<size_t>(n));
  for (float& x : b) x = static_cast<float>(std::max(-2.5, std::min(2.5, rng.Normal(0.0, stddev))));
  return b;
}

double Stature(const body::BodyModel& model, const std::vector<float>& betas) {
  const geometry::Points3f v = model.ShapedVertices(betas.data(), static_cast<int>(betas.size()));
  return static_cast<double>(v.col(1).maxCoeff() - v.col(1).minCoeff());
}

// Image position of a world point.
Eigen::Vector3d ToImage(const Eigen::Matrix3d& R_cw, double f, double cx, double cy, const Eigen::Vector3d& p_w) {
  const Eigen::Vector3d pc = R_cw * p_w;
  return Eigen::Vector3d(f * pc.x() / pc.z() + cx, f * pc.y() / pc.z() + cy, pc.z());
}

// Approximate image box (feet and head points) of an actor standing at its ground point at time t.
struct ApproxBox {
  double x = 0, feet_y = 0, head_y = 0, depth = 0;
};
ApproxBox ApproxActorBox(const Actor& a, const Eigen::Matrix3d& R_cw, double f, double cx, double cy, double t) {
  const MotionFrame m = EvaluateMotion(a.motion, t);
  const Eigen::Vector3d g = a.ground0_w + Eigen::Vector3d(m.ground_xz_m.x(), 0.0, m.ground_xz_m.y());
  const Eigen::Vector3d feet = ToImage(R_cw, f, cx, cy, g);
  const Eigen::Vector3d head = ToImage(R_cw, f, cx, cy, g - Eigen::Vector3d(0.0, a.stature_m, 0.0));
  return {0.5 * (feet.x() + head.x()), feet.y(), head.y(), feet.z()};
}

void DrawShadedRect(cv::Mat* colour, cv::Mat* mask, const cv::Rect& r, const cv::Scalar& base, base::Rng& rng,
                    bool vertical_gradient) {
  const cv::Rect box = r & cv::Rect(0, 0, colour->cols, colour->rows);
  if (box.empty()) return;
  const double g0 = rng.Uniform(0.75, 1.0), g1 = rng.Uniform(0.55, 0.95);
  const double tex = rng.Uniform(0.0, 12.0);
  const uint64_t seed = rng.NextU64();
  for (int y = box.y; y < box.y + box.height; ++y) {
    cv::Vec3b* p = colour->ptr<cv::Vec3b>(y);
    uint8_t* m = mask->ptr<uint8_t>(y);
    for (int x = box.x; x < box.x + box.width; ++x) {
      const double u = vertical_gradient ? static_cast<double>(x - r.x) / std::max(1, r.width - 1)
                                         : static_cast<double>(y - r.y) / std::max(1, r.height - 1);
      // Cylinder-like shading across poles, top-lit boxes otherwise; a little grain.
      const double shade = vertical_gradient ? g1 + (g0 - g1) * std::sin(kPi * u) : g0 + (g1 - g0) * u;
      const double grain = tex * ((base::Mix64(seed ^ (static_cast<uint64_t>(y) << 20) ^ static_cast<uint64_t>(x)) >> 40) * 0x1.0p-24 - 0.5);
      for (int k = 0; k < 3; ++k) p[x][k] = cv::saturate_cast<uint8_t>(base[k] * shade + grain);
      m[x] = 255;
    }
  }
}

// A box seen slightly from above: the shaded front face, a lighter top face (depth `top_fraction` of the
// front's height) and a darker side face, with dark edges. Colour and mask layers.
void DrawBox(cv::Mat* colour, cv::Mat* mask, const cv::Rect& front, const cv::Scalar& base, double top_fraction,
             base::Rng& rng) {
  const int depth = std::max(2, static_cast<int>(top_fraction * front.height));
  const int shift = static_cast<int>(depth * rng.Uniform(-0.8, 0.8));
  const std::vector<cv::Point> top = {{front.x, front.y},
                                      {front.x + front.width, front.y},
                                      {front.x + front.width + shift, front.y - depth},
                                      {front.x + shift, front.y - depth}};
  const int side_x = shift >= 0 ? front.x + front.width : front.x;
  const std::vector<cv::Point> side = {{side_x, front.y},
                                       {side_x + shift, front.y - depth},
                                       {side_x + shift, front.y + front.height - depth},
                                       {side_x, front.y + front.height}};
  cv::fillConvexPoly(*colour, top, base * 1.2, cv::LINE_AA);
  cv::fillConvexPoly(*mask, top, cv::Scalar(255));
  if (shift != 0) {
    cv::fillConvexPoly(*colour, side, base * 0.65, cv::LINE_AA);
    cv::fillConvexPoly(*mask, side, cv::Scalar(255));
  }
  DrawShadedRect(colour, mask, front, base, rng, false);
  const cv::Scalar edge = base * 0.45;
  cv::polylines(*colour, std::vector<std::vector<cv::Point>>{top}, true, edge, 1, cv::LINE_AA);
  cv::rectangle(*colour, front, edge, 1, cv::LINE_AA);
}

void DrawPlant(cv::Mat* colour, cv::Mat* mask, const cv::Point& base_pt, double size, base::Rng& rng) {
  const int leaves = static_cast<int>(rng.UniformInt(8, 18));
  cv::rectangle(*colour, cv::Rect(base_pt.x - static_cast<int>(size * 0.2), base_pt.y - static_cast<int>(size * 0.25),
                                  static_cast<int>(size * 0.4), static_cast<int>(size * 0.25)),
                cv::Scalar(40, 70, 140), cv::FILLED);
  cv::rectangle(*mask, cv::Rect(base_pt.x - static_cast<int>(size * 0.2), base_pt.y - static_cast<int>(size * 0.25),
                                static_cast<int>(size * 0.4), static_cast<int>(size * 0.25)),
                cv::Scalar(255), cv::FILLED);
  for (int i = 0; i < leaves; ++i) {
    const double ang = rng.Uniform(-kPi * 0.9, -kPi * 0.1);
    const double len = size * rng.Uniform(0.35, 0.8);
    const cv::Point c(base_pt.x + static_cast<int>(std::cos(ang) * len * 0.6),
                      base_pt.y - static_cast<int>(size * 0.25) + static_cast<int>(std::sin(ang) * len * 0.8));
    const cv::Size ax(std::max(2, static_cast<int>(len * 0.35)), std::max(1, static_cast<int>(len * 0.1)));
    const double deg = ang * 180.0 / kPi;
    const cv::Scalar green(rng.Uniform(20, 60), rng.Uniform(90, 170), rng.Uniform(30, 80));
    cv::ellipse(*colour, c, ax, deg, 0, 360, green, cv::FILLED);
    cv::ellipse(*mask, c, ax, deg, 0, 360, cv::Scalar(255), cv::FILLED);
  }
}

// The scene camera: intrinsics (px) and the world -> camera rotation (world: y down, the ground a plane y = const).
struct ViewCamera {
  double focal = 500, cx = 320, cy = 240;
  Eigen::Matrix3d R_cw = Eigen::Matrix3d::Identity();
};

// Samples the camera (focal length, pitch) and the subject's ground point at t = 0 so that the subject appears
// at a sampled height and image position, perhaps truncated. Sets info's focal_px, starts_truncated, pitch_rad
// and camera_height_m.
ViewCamera PlaceCameraAndSubject(const SceneOptions& options, base::Rng& cam_rng, Actor* subject, SequenceInfo* info) {
  const bool street = options.domain == Domain::kStreet;
  const int W = options.image_width, H = options.image_height;
  ViewCamera cam;
  cam.focal = W * Uniform(cam_rng, options.min_focal_fraction, options.max_focal_fraction);
  cam.cx = 0.5 * W;
  cam.cy = 0.5 * H;
  info->focal_px = cam.focal;
  const double log_h = Uniform(cam_rng, std::log(options.min_person_height_px), std::log(options.max_person_height_px));
  const double h_px = std::exp(log_h);
  info->starts_truncated = cam_rng.Bernoulli(options.truncation_probability);
  double u_f, v_f;
  if (info->starts_truncated) {
    const int side = static_cast<int>(cam_rng.UniformInt(street ? 2 : 3));
    // The body's centre line just inside the border: typically 10-60 % of the silhouette is cut off.
    const double body_w = 0.28 * h_px;
    if (side == 0) u_f = Uniform(cam_rng, 0.2 * body_w, 0.55 * body_w);
    else if (side == 1) u_f = W - Uniform(cam_rng, 0.2 * body_w, 0.55 * body_w);
    else u_f = Uniform(cam_rng, 0.25 * W, 0.75 * W);
    if (side == 2) {
      v_f = H + Uniform(cam_rng, 0.05, 0.35) * h_px;  // feet below the image (close person, legs cut off)
    } else {
      v_f = street ? Uniform(cam_rng, 0.45 * H, 0.95 * H) : std::min(H - 2.0, cam.cy + 0.5 * h_px);
    }
  } else {
    u_f = Uniform(cam_rng, 0.15 * W + 0.2 * h_px, 0.85 * W - 0.2 * h_px);
    if (street) {
      v_f = Uniform(cam_rng, std::max(0.35 * H, h_px + 8.0), 0.97 * H);
    } else {
      v_f = std::min(H - 4.0, cam.cy + 0.5 * h_px + Uniform(cam_rng, -0.08, 0.08) * H);
    }
  }
  double pitch = 0.0;
  double z_c = cam.focal * subject->stature_m / h_px;
  if (street) {
    // Elevated camera: sample the pitch first; a standing person seen from above looks shorter by the cosine of
    // the ray's depression angle, so the distance is shortened accordingly to keep the sampled height.
    pitch = Deg(Uniform(cam_rng, options.min_pitch_deg, options.max_pitch_deg));
    const double depression = pitch + std::atan((v_f - cam.cy) / cam.focal);
    z_c *= std::max(0.2, std::cos(depression));
  }
  const Eigen::Vector3d feet_c(z_c * (u_f - cam.cx) / cam.focal, z_c * (v_f - cam.cy) / cam.focal, z_c);
  if (!street) {
    // Chest-height camera: the pitch that puts the ground (through the feet) at the sampled height.
    const double cam_h = Uniform(cam_rng, options.min_camera_height_m, options.max_camera_height_m);
    const double a = (v_f - cam.cy) / cam.focal;
    const double arg = cam_h / (z_c * std::sqrt(1.0 + a * a));
    pitch = (arg < 1.0 ? std::asin(arg) : kPi / 2) - std::atan(a);
    pitch = std::min(Deg(options.max_pitch_deg), std::max(Deg(options.min_pitch_deg), pitch));
  }
  info->pitch_rad = pitch;
  cam.R_cw = CameraFromWorld(pitch);
  subject->ground0_w = cam.R_cw.transpose() * feet_c;
  info->camera_height_m = subject->ground0_w.y();
  return cam;
}

// Whether the actor stays in front of the camera and in the image (a truncated start: at its border) over
// the sequence.
bool StaysInView(const Actor& a, const ViewCamera& cam, const SceneOptions& options, int num_frames,
                 bool starts_truncated) {
  const int W = options.image_width, H = options.image_height;
  for (int f = 0; f < num_frames; ++f) {
    const ApproxBox b = ApproxActorBox(a, cam.R_cw, cam.focal, cam.cx, cam.cy, f / kFps);
    if (b.depth < 1.2) return false;
    if (starts_truncated) {
      const double body_w = 0.28 * std::max(1.0, b.feet_y - b.head_y);
      if (b.x < 0.15 * body_w || b.x > W - 0.15 * body_w || b.head_y > 0.8 * H || b.head_y < -0.1 * H) return false;
    } else {
      const double margin = 0.05 * W;
      if (b.x < margin || b.x > W - margin || b.head_y < -0.02 * H || b.feet_y > 1.04 * H) return false;
    }
  }
  return true;
}

// Keeps the subject in view over the sequence: tries other headings (drawn from motion_rng), then slows down;
// at worst the subject stands in place (always in view at t = 0).
void KeepInView(const ViewCamera& cam, const SceneOptions& options, int num_frames, bool starts_truncated,
                base::Rng& motion_rng, Actor* subject) {
  if (StaysInView(*subject, cam, options, num_frames, starts_truncated)) return;
  bool ok = false;
  const bool crossing = subject->motion.type == MotionType::kCross;
  for (int attempt = 0; attempt < 24 && !ok; ++attempt) {
    if (crossing) {
      subject->motion.heading0_rad = -subject->motion.heading0_rad;
      if (attempt % 2 == 1) subject->motion.speed_mps *= 0.75;
    } else {
      subject->motion.heading0_rad = motion_rng.Uniform(-kPi, kPi);
      if (attempt >= 12) subject->motion.speed_mps *= 0.8;
    }
    ok = StaysInView(*subject, cam, options, num_frames, starts_truncated);
  }
  if (!ok) subject->motion.speed_mps = 0.0;
}

// The light (world: elevation above the horizon, any azimuth), converted to the camera frame.
internal::Lighting SampleLighting(const SceneOptions& options, const Eigen::Matrix3d& R_cw, base::Rng& light_rng) {
  internal::Lighting light;
  const double elev = Deg(light_rng.Uniform(20.0, 70.0)), az = light_rng.Uniform(-kPi, kPi);
  const Eigen::Vector3d l_w(std::cos(elev) * std::sin(az), -std::sin(elev), std::cos(elev) * std::cos(az) - 0.6);
  light.direction_cam = (R_cw * l_w.normalized()).cast<float>();
  light.ambient = static_cast<float>(Uniform(light_rng, options.min_ambient, options.max_ambient));
  light.diffuse = static_cast<float>(Uniform(light_rng, options.min_diffuse, options.max_diffuse));
  const double warm = light_rng.Normal(0.0, 0.04);
  light.tint = cv::Vec3f(static_cast<float>(1.0 - warm), 1.f, static_cast<float>(1.0 + warm));
  return light;
}

// Static occluders placed against the subject's path (`mid`: its approximate box in the middle of the
// sequence): street poles and boxes, studio plants and boxes. An empty layer (any = false) when none is drawn.
OccluderLayer DrawOccluders(const SceneOptions& options, const ApproxBox& mid, base::Rng& occ_rng) {
  const bool street = options.domain == Domain::kStreet;
  OccluderLayer layer;
  layer.colour = cv::Mat::zeros(options.image_height, options.image_width, CV_8UC3);
  layer.mask = cv::Mat::zeros(options.image_height, options.image_width, CV_8UC1);
  const double person_h = std::max(10.0, mid.feet_y - mid.head_y);
  if (!occ_rng.Bernoulli(options.occluder_probability)) return layer;
  layer.any = true;
  const int count = street ? static_cast<int>(occ_rng.UniformInt(1, 2)) : 1;
  for (int k = 0; k < count; ++k) {
    const double kind = occ_rng.Uniform();
    if (street && kind < 0.45) {  // pole / sign post crossing the person
      const int w = std::max(2, static_cast<int>(person_h * occ_rng.Uniform(0.05, 0.12)));
      const int x = static_cast<int>(mid.x + occ_rng.Uniform(-0.35, 0.35) * person_h) - w / 2;
      const int y1 = static_cast<int>(mid.feet_y + occ_rng.Uniform(0.0, 0.3) * person_h);
      const int y0 = occ_rng.Bernoulli(0.5) ? 0 : static_cast<int>(mid.head_y - occ_rng.Uniform(0.2, 1.0) * person_h);
      const double g = occ_rng.Uniform(90, 200);
      DrawShadedRect(&layer.colour, &layer.mask, cv::Rect(x, y0, w, std::max(1, y1 - y0)),
                     cv::Scalar(g, g * occ_rng.Uniform(0.95, 1.05), g * occ_rng.Uniform(0.95, 1.05)), occ_rng, true);
    } else if (!street && kind < 0.35) {  // a plant beside / in front of the legs
      const double size = person_h * occ_rng.Uniform(0.35, 0.6);
      const cv::Point base_pt(static_cast<int>(mid.x + occ_rng.Uniform(-0.3, 0.3) * person_h),
                              static_cast<int>(mid.feet_y + occ_rng.Uniform(0.0, 0.08) * person_h));
      DrawPlant(&layer.colour, &layer.mask, base_pt, size, occ_rng);
    } else {  // a box, table, bin or low wall covering the lower body
      const double frac = occ_rng.Uniform(0.12, options.max_occluder_height_fraction);
      const int top = static_cast<int>(mid.feet_y - frac * person_h);
      const int bottom = static_cast<int>(mid.feet_y + occ_rng.Uniform(0.02, 0.3) * person_h);
      const double half = person_h * occ_rng.Uniform(0.12, 0.5);
      const int cx = static_cast<int>(mid.x + occ_rng.Uniform(-0.35, 0.35) * person_h);
      const cv::Scalar col = occ_rng.Bernoulli(0.5)
                                 ? cv::Scalar(occ_rng.Uniform(40, 90), occ_rng.Uniform(70, 130), occ_rng.Uniform(110, 180))
                                 : cv::Scalar::all(occ_rng.Uniform(50, 200));
      DrawBox(&layer.colour, &layer.mask,
              cv::Rect(static_cast<int>(cx - half), top, static_cast<int>(2 * half), std::max(1, bottom - top)), col,
              street ? occ_rng.Uniform(0.15, 0.35) : occ_rng.Uniform(0.04, 0.12), occ_rng);
    }
  }
  return layer;
}

// Perhaps (other_person_probability) another pedestrian crossing in front of the subject: at mid-sequence it
// stands on the ground between the camera and the subject, on the subject's line of sight. True when it is
// drawn and in front of the camera.
bool PlaceOtherPedestrian(const body::BodyModel& model, const SceneOptions& options, int num_frames,
                          const Actor& subject, const ViewCamera& cam, base::Rng& other_rng, Actor* other) {
  if (!other_rng.Bernoulli(options.other_person_probability)) return false;
  Actor& o = *other;
  o.betas = SampleBetas(model, options.betas_stddev, other_rng);
  o.stature_m = Stature(model, o.betas);
  o.appearance = internal::SampleAppearance(model, other_rng);
  o.motion = SampleMotion(MotionType::kCross, other_rng, 0.0);
  const double t_mid = 0.5 * (num_frames - 1) / kFps;
  const MotionFrame sm = EvaluateMotion(subject.motion, t_mid);
  const Eigen::Vector3d subject_mid = subject.ground0_w + Eigen::Vector3d(sm.ground_xz_m.x(), 0.0, sm.ground_xz_m.y());
  const double lambda = other_rng.Uniform(0.55, 0.85);
  const Eigen::Vector3d other_mid(lambda * subject_mid.x() + other_rng.Normal(0.0, 0.2), subject_mid.y(),
                                  lambda * subject_mid.z());
  const MotionFrame om = EvaluateMotion(o.motion, t_mid);
  o.ground0_w = other_mid - Eigen::Vector3d(om.ground_xz_m.x(), 0.0, om.ground_xz_m.y());
  return ApproxActorBox(o, cam.R_cw, cam.focal, cam.cx, cam.cy, t_mid).depth > 1.0;
}

// Centre of the image box of the vertices in front of the camera, px.
Eigen::Vector2d ImageBoxCentre(const geometry::PinholeCamera& camera, const geometry::Points3f& vertices) {
  Eigen::VectorXf depth;
  const geometry::Points2f uv = camera.Project(vertices, &depth);
  Eigen::Vector2f lo(std::numeric_limits<float>::max(), std::numeric_limits<float>::max()), hi = -lo;
  for (int v = 0; v < uv.rows(); ++v) {
    if (!(depth(v) > 0.f)) continue;
    lo = lo.cwiseMin(uv.row(v).transpose());
    hi = hi.cwiseMax(uv.row(v).transpose());
  }
  return (0.5f * (lo + hi)).cast<double>();
}

// The ground truth in the crop camera frame: global orientation Q * R_cb, regenerated through the stored
// axis-angle (truth's pose, rotations, vertices_m and joints_m).
base::Status PoseInCropFrame(const body::BodyModel& model, const body::RotationSet& scene_rotations,
                             const Eigen::Matrix3d& Q, const std::vector<float>& betas, FrameTruth* truth) {
  body::RotationSet rot = scene_rotations;
  rot[0] = (Q * rot[0].cast<double>()).cast<float>();
  body::RotationsToPose(rot, truth->pose.data());
  truth->rotations = body::PoseToRotations(truth->pose.data());
  body::BodyOutput crop_body;
  POSEWATCH_RETURN_IF_ERROR(model.Forward(truth->rotations, betas.data(), static_cast<int>(betas.size()), &crop_body));
  truth->vertices_m = std::move(crop_body.vertices);
  truth->joints_m = std::move(crop_body.joints);
  return base::Status::Ok();
}

// The occlusion, contrast and clutter factors of a rendered person (layer: its coverage in the image; mask: the
// GT mask; occ_mask: what lies in front of it, may be empty; image: the composite; background: without people).
void MeasureVisibility(const internal::PersonLayer& layer, const cv::Mat& mask, const cv::Mat& occ_mask,
                       const cv::Mat& image, const cv::Mat& background, HiddenFactors* hf) {
  int64_t occluded = 0, seen = 0;
  double contrast_sum = 0.0;
  for (int r = layer.roi.y; r < layer.roi.y + layer.roi.height; ++r) {
    const uint8_t* m = mask.ptr<uint8_t>(r);
    const uint8_t* o = occ_mask.empty() ? nullptr : occ_mask.ptr<uint8_t>(r);
    const cv::Vec3b* img = image.ptr<cv::Vec3b>(r);
    const cv::Vec3b* bg = background.ptr<cv::Vec3b>(r);
    for (int c = layer.roi.x; c < layer.roi.x + layer.roi.width; ++c) {
      if (!m[c]) continue;
      if (o && o[c]) {
        ++occluded;
        continue;
      }
      ++seen;
      const double d0 = img[c][0] - bg[c][0], d1 = img[c][1] - bg[c][1], d2 = img[c][2] - bg[c][2];
      contrast_sum += std::sqrt(d0 * d0 + d1 * d1 + d2 * d2);
    }
  }
  hf->occlusion = static_cast<double>(occluded) / layer.visible_pixels;
  hf->contrast = seen > 0 ? contrast_sum / seen / (255.0 * std::sqrt(3.0)) : 0.0;
  cv::Mat grey, gx, gy;
  cv::cvtColor(background(layer.roi), grey, cv::COLOR_BGR2GRAY);
  cv::Sobel(grey, gx, CV_32F, 1, 0, 3);
  cv::Sobel(grey, gy, CV_32F, 0, 1, 3);
  cv::Mat mag;
  cv::magnitude(gx, gy, mag);
  hf->clutter = cv::mean(mag)[0] / 255.0;
}

// Ground-truth joints: H36M-17 and LSP-14 regressed from the GT mesh (camera orientation, no translation) into
// truth's S (pelvis-relative, GT-24 layout) and part (image px, visibility), W x H image.
base::Status FillGroundTruthJoints(const body::BodyModel& model, int W, int H, FrameTruth* truth) {
  POSEWATCH_ASSIGN_OR_RETURN(geometry::Points3f j17, model.Regress("h36m", truth->vertices_m));
  Eigen::Matrix<float, 24, 3, Eigen::RowMajor> joints24 = Eigen::Matrix<float, 24, 3, Eigen::RowMajor>::Zero();
  std::array<bool, 24> filled{};
  if (model.HasRegressor("lsp14")) {
    POSEWATCH_ASSIGN_OR_RETURN(geometry::Points3f j14, model.Regress("lsp14", truth->vertices_m));
    for (int k = 0; k < body::kNumLspJoints && k < j14.rows(); ++k) {
      joints24.row(k) = j14.row(k);
      filled[static_cast<size_t>(k)] = true;
    }
  }
  for (int k = 0; k < body::kNumH36mJoints; ++k) {  // H36M wins shared slots
    const int slot = body::kH36mToGt24[static_cast<size_t>(k)];
    joints24.row(slot) = j17.row(k);
    filled[static_cast<size_t>(slot)] = true;
  }
  const Eigen::RowVector3f pelvis = j17.row(body::kH36mPelvis);
  for (int k = 0; k < 24; ++k) {
    if (!filled[static_cast<size_t>(k)]) continue;
    truth->S.block<1, 3>(k, 0) = joints24.row(k) - pelvis;
    truth->S(k, 3) = 1.f;
    const Eigen::Vector3d jk = joints24.row(k).transpose().cast<double>();
    const Eigen::Vector2d p = truth->camera.Project(jk);
    truth->part(k, 0) = static_cast<float>(p.x());
    truth->part(k, 1) = static_cast<float>(p.y());
    truth->part(k, 2) = (p.x() >= 0 && p.x() < W && p.y() >= 0 && p.y() < H) ? 1.f : 0.f;
  }
  return base::Status::Ok();
}

}  // namespace

int SequenceScene::StreetStartFrame(const BackgroundLibrary& backgrounds, const SceneOptions& options, int num_frames,
                                    const base::Rng& rng) {
  if (options.domain != Domain::kStreet) return -1;
  base::Rng bg_rng = rng.Fork(6);  // the stream Create uses for the background
  return backgrounds.SampleStreetStart(num_frames, bg_rng);
}

base::StatusOr<SequenceScene> SequenceScene::Create(const body::BodyModel& model, const BackgroundLibrary& backgrounds,
                                                    const SceneOptions& options, int num_frames, base::Rng rng) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  if (num_frames < 1) {
    return base::InvalidArgumentError("SequenceScene: num_frames must be >= 1, found " + std::to_string(num_frames));
  }
  if (!model.HasRegressor("h36m")) {
    return base::FailedPreconditionError("body model '" + model.name() +
                                         "' has no 'h36m' joint regressor (J_regressor_h36m); the ground-truth "
                                         "joints S cannot be computed");
  }
  SequenceScene scene;
  scene.model_ = &model;
  scene.options_ = options;
  scene.num_frames_ = num_frames;
  scene.state_ = std::make_unique<State>();
  State& st = *scene.state_;
  SequenceInfo& info = scene.info_;
  st.backgrounds = &backgrounds;
  const int W = options.image_width, H = options.image_height;
  // Each step draws from its own fork of `rng`, so that the steps do not change one another's draws.

  // Identity.
  base::Rng id_rng = rng.Fork(1);
  Actor& subject = st.subject;
  subject.betas = SampleBetas(model, options.betas_stddev, id_rng);
  subject.stature_m = Stature(model, subject.betas);
  subject.appearance = internal::SampleAppearance(model, id_rng);

  // Motion.
  base::Rng motion_rng = rng.Fork(2);
  info.motion = SampleMotionType(motion_rng);
  subject.motion = SampleMotion(info.motion, motion_rng, options.atypical_pose_probability);

  // Camera and initial placement; then keep the person in view over the sequence (motion_rng again).
  base::Rng cam_rng = rng.Fork(3);
  const ViewCamera cam = PlaceCameraAndSubject(options, cam_rng, &subject, &info);
  st.focal = cam.focal;
  st.cx = cam.cx;
  st.cy = cam.cy;
  st.R_cw = cam.R_cw;
  KeepInView(cam, options, num_frames, info.starts_truncated, motion_rng, &subject);

  // Light.
  base::Rng light_rng = rng.Fork(4);
  st.light = SampleLighting(options, st.R_cw, light_rng);

  // Rendering quality.
  base::Rng look_rng = rng.Fork(5);
  info.blur_px = Uniform(look_rng, options.min_blur_px, options.max_blur_px);
  if (subject.motion.type == MotionType::kRun) info.blur_px *= 1.0 + 0.5 * look_rng.Uniform();
  info.haze = Uniform(look_rng, options.min_haze, options.max_haze);
  info.noise_sigma = Uniform(look_rng, options.min_noise_sigma, options.max_noise_sigma);

  // Background.
  base::Rng bg_rng = rng.Fork(6);
  if (options.domain == Domain::kStreet) {
    info.background_frame = backgrounds.SampleStreetStart(num_frames, bg_rng);
    POSEWATCH_ASSIGN_OR_RETURN(st.background_frames,
                               backgrounds.StreetFrames(info.background_frame, num_frames, W, H, bg_rng));
  } else {
    st.background_frames.push_back(backgrounds.StudioBackground(W, H, bg_rng));
  }

  // Occluders, placed against the subject's path (its approximate box in the middle of the sequence).
  base::Rng occ_rng = rng.Fork(7);
  const ApproxBox mid = ApproxActorBox(subject, st.R_cw, st.focal, st.cx, st.cy, 0.5 * (num_frames - 1) / kFps);
  st.occluders = DrawOccluders(options, mid, occ_rng);
  info.has_occluders = st.occluders.any;

  // Another pedestrian crossing in front of the subject.
  base::Rng other_rng = rng.Fork(8);
  st.has_other = PlaceOtherPedestrian(model, options, num_frames, subject, cam, other_rng, &st.other);
  info.has_other_person = st.has_other;

  st.frame_seed = rng.Fork(9).NextU64();
  return scene;
}

base::Status SequenceScene::State::TruthInCropCamera(const body::BodyModel& model, const PosedActor& posed, int W,
                                                     int H, FrameTruth* truth) const {
  geometry::PinholeCamera scene_cam;
  scene_cam.fx = scene_cam.fy = focal;
  scene_cam.cx = cx;
  scene_cam.cy = cy;
  scene_cam.t = posed.translation;
  const Eigen::Vector2d box_centre = ImageBoxCentre(scene_cam, posed.body.vertices);
  const Eigen::Vector3d ray = Eigen::Vector3d((box_centre.x() - cx) / focal, (box_centre.y() - cy) / focal, 1.0).normalized();
  const Eigen::Matrix3d Q = CropCameraRotation(ray);  // scene camera -> crop camera
  // GT in the crop camera frame: global orientation Q * R_cb, regenerated through the stored axis-angle.
  POSEWATCH_RETURN_IF_ERROR(PoseInCropFrame(model, posed.rotations, Q, subject.betas, truth));
  truth->betas = subject.betas;
  // Model (crop-frame) points to the scene camera: x_cam = Q^T (x - J0) + J0 + t (rotation about the root joint,
  // which the forward pass keeps fixed).
  const Eigen::Vector3d j0 = truth->joints_m.row(0).transpose().cast<double>();
  truth->camera = scene_cam;
  truth->camera.R = Q.transpose();
  truth->camera.t = posed.translation + j0 - Q.transpose() * j0;
  truth->translation_m = truth->camera.t;
  truth->image_width = W;
  truth->image_height = H;
  return base::Status::Ok();
}

base::Status SequenceScene::State::DrawOtherPedestrian(const body::BodyModel& model, double t,
                                                       const geometry::PinholeCamera& crop_camera,
                                                       const SceneOptions& options, double blur, double haze,
                                                       cv::Mat* image, cv::Mat* occ_mask) const {
  const int W = options.image_width, H = options.image_height;
  PosedActor posed_other;
  POSEWATCH_RETURN_IF_ERROR(Pose(model, other, t, &posed_other, nullptr));
  geometry::PinholeCamera cam = crop_camera;
  cam.R = Eigen::Matrix3d::Identity();  // its mesh is in scene-camera orientation (no crop rotation)
  cam.t = posed_other.translation;
  if (options.domain == Domain::kStreet) {
    DrawContactShadow(image, R_cw, focal, cx, cy, posed_other.ground_w, 0.35, 0.45);
  }
  POSEWATCH_ASSIGN_OR_RETURN(internal::PersonLayer ol,
                             internal::RenderPerson(posed_other.body.vertices, model.faces(), cam, W, H,
                                                    other.appearance, light, options.raster));
  internal::CompositePerson(ol, std::max(0.0, blur), haze, image);
  if (occ_mask->empty()) *occ_mask = cv::Mat::zeros(H, W, CV_8UC1);
  if (!ol.roi.empty()) {
    cv::Mat sub = (*occ_mask)(ol.roi);
    cv::bitwise_or(sub, ol.coverage, sub);
  }
  return base::Status::Ok();
}

base::StatusOr<RenderedFrame> SequenceScene::Render(int frame) const {
  if (frame < 0 || frame >= num_frames_) {
    return base::OutOfRangeError("SequenceScene::Render: frame " + std::to_string(frame) + " outside [0, " +
                                 std::to_string(num_frames_) + ")");
  }
  const State& st = *state_;
  const body::BodyModel& model = *model_;
  const int W = options_.image_width, H = options_.image_height;
  const double t = frame / kFps;
  base::Rng rng = base::Rng(st.frame_seed).Fork(static_cast<uint64_t>(frame));

  RenderedFrame out;
  FrameTruth& truth = out.truth;
  PosedActor posed;
  PoseAngles angles{};
  POSEWATCH_RETURN_IF_ERROR(st.Pose(model, st.subject, t, &posed, &angles));
  POSEWATCH_RETURN_IF_ERROR(st.TruthInCropCamera(model, posed, W, H, &truth));

  // Person.
  POSEWATCH_ASSIGN_OR_RETURN(internal::PersonLayer layer,
                             internal::RenderPerson(truth.vertices_m, model.faces(), truth.camera, W, H,
                                                    st.subject.appearance, st.light, options_.raster));
  out.mask = cv::Mat::zeros(H, W, CV_8UC1);
  if (!layer.roi.empty()) layer.coverage.copyTo(out.mask(layer.roi));
  const cv::Mat& background = st.background_frames[st.background_frames.size() == 1 ? 0 : static_cast<size_t>(frame)];
  out.image = background.clone();
  const bool street = options_.domain == Domain::kStreet;
  if (street) DrawContactShadow(&out.image, st.R_cw, st.focal, st.cx, st.cy, posed.ground_w, 0.35, 0.45);
  const double blur = options_.max_blur_px > 0 ? info_.blur_px * (1.0 + rng.Normal(0.0, 0.05)) : 0.0;
  internal::CompositePerson(layer, std::max(0.0, blur), info_.haze, &out.image);

  // Occluders in front: another pedestrian, then the static objects.
  cv::Mat occ_mask;
  if (st.occluders.any) occ_mask = st.occluders.mask.clone();
  if (st.has_other) {
    POSEWATCH_RETURN_IF_ERROR(
        st.DrawOtherPedestrian(model, t, truth.camera, options_, blur, info_.haze, &out.image, &occ_mask));
  }
  if (st.occluders.any) st.occluders.colour.copyTo(out.image, st.occluders.mask);

  // Hidden factors.
  HiddenFactors& hf = out.factors;
  hf.height_px = layer.height_px;
  hf.blur_px = std::max(0.0, blur);
  hf.atypicality = PoseAtypicality(angles);
  hf.truncation = layer.total_pixels > 0 ? 1.0 - static_cast<double>(layer.visible_pixels) / layer.total_pixels : 1.0;
  if (!layer.roi.empty() && layer.visible_pixels > 0) {
    MeasureVisibility(layer, out.mask, occ_mask, out.image, background, &hf);
  }
  AddSensorNoise(&out.image, info_.noise_sigma, rng);

  POSEWATCH_RETURN_IF_ERROR(FillGroundTruthJoints(model, W, H, &truth));
  // Person box (SPIN convention: square of 1.2 x the larger side of the person's box).
  const Eigen::Vector4f& b = layer.bbox_px;
  truth.crop.center_px = Eigen::Vector2d(0.5 * (b[0] + b[2]), 0.5 * (b[1] + b[3]));
  truth.crop.scale = 1.2 * std::max<double>(b[2] - b[0], b[3] - b[1]) / 200.0;
  return out;
}

}  // namespace posewatch::synth
