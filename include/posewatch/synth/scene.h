// posewatch/synth/scene.h — one synthetic pedestrian sequence: identity, motion, camera, background,
// occluders, rendering, ground truth and the hidden difficulty factors of every frame.
//
//   const body::BodyModel& model = body::BodyModel::Builtin();
//   POSEWATCH_ASSIGN_OR_RETURN(auto backgrounds, synth::BackgroundLibrary::Create({}, synth::BackgroundPool::kEval));
//   POSEWATCH_ASSIGN_OR_RETURN(auto seq, synth::SequenceScene::Create(model, backgrounds,
//                                                                     synth::SceneOptions::Street(), 10, rng));
//   for (int f = 0; f < seq.num_frames(); ++f) {
//     POSEWATCH_ASSIGN_OR_RETURN(synth::RenderedFrame fr, seq.Render(f));   // image, mask, truth, factors
//   }
//
// Geometry (all metres, radians):
//   camera frame C: x right, y down, z forward (GraphCMR's); the scene camera is a pinhole at the origin of the
//                   level world frame W, pitched down by `pitch` (rotation about x): R_cw rows are the camera
//                   axes in W, x_c = (1,0,0), y_c = (0, cos p, -sin p), z_c = (0, sin p, cos p).
//   world frame W:  level, x right, y down (gravity), z away from the camera; the ground is the plane
//                   y = camera height; the person walks in it (motion.h).
//   body:           the body model's frame; its orientation in C is R_cb = R_cw * Ry(heading) * Rx(pi) * wobble.
//   crop camera V:  C turned by Q (minimal rotation) so that the ray through the person's box centre becomes
//                   the optical axis. The stored global orientation pose[0:3] is Q * R_cb (so the body model at
//                   (pose, shape) gives the GT mesh in crop-camera orientation without translation, as GraphCMR's
//                   data give it in the orientation the network is trained to predict; see FrameTruth).
//   translation:    the scene places the pelvis above the person's ground point with the lowest vertex on the
//                   ground; FrameTruth::camera maps the stored (crop-frame) model points to the scene camera:
//                   x_scene = Q^T x + t.
// Pixel convention: geometry/camera.h (pixel (r, c) samples the point (c + 0.5, r + 0.5)).
//
// Thread-safety: a SequenceScene is immutable after Create; Render is const and may run concurrently (the
// rasterizer's scratch is per thread). Everything is deterministic in the Rng given to Create.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "posewatch/base/rng.h"
#include "posewatch/base/status.h"
#include "posewatch/body/body_model.h"
#include "posewatch/geometry/camera.h"
#include "posewatch/geometry/types.h"
#include "posewatch/render/rasterizer.h"
#include "posewatch/synth/background.h"
#include "posewatch/synth/motion.h"

namespace posewatch::synth {

/// The two image domains. kStudio plays the in-distribution data the estimator was trained on (Human3.6M,
/// UP-3D, LSP); kStreet the out-of-distribution pedestrian data (the paper's PedX).
enum class Domain : uint8_t { kStudio = 0, kStreet };
/// "studio", "street".
std::string_view ToString(Domain domain);
/// Errors: kInvalidArgument naming the value and the valid ones.
base::StatusOr<Domain> DomainFromString(std::string_view name);

/// Scene parameters of a domain. Ranges are sampled uniformly per sequence unless said otherwise.
struct SceneOptions {
  Domain domain = Domain::kStudio;
  /// Image size, px, each in [64, 4096]. Studio 640x480 (modest, for speed); street 768x576 (vtest.avi's
  /// native size, so its frames are used unresampled).
  int image_width = 640;
  int image_height = 480;
  /// Person height in the image at the first frame, px (> 0, min <= max). Studio 180-400 (LSP/H36M-like
  /// crops); street 50-150 (PedX-like distant pedestrians). Walking changes it over the sequence.
  double min_person_height_px = 180.0;
  double max_person_height_px = 400.0;
  /// Focal length as a fraction of the image width (> 0). Studio 1.2-1.8 (45-31 deg horizontal field of view,
  /// like Human3.6M's cameras; people stand 4-8 m away, so the weak-perspective model of the estimator fits
  /// them well); street 0.85-1.15 (64-47 deg, as vtest.avi's camera).
  double min_focal_fraction = 1.2;
  double max_focal_fraction = 1.8;
  /// Camera pitch (down > 0), degrees, in [-30, 80]. Studio: derived from a chest-height camera and clamped to
  /// -5..18; street: sampled in 20..38 (an elevated camera as in vtest.avi).
  double min_pitch_deg = -5.0;
  double max_pitch_deg = 18.0;
  /// Studio only: camera height above the ground, m (> 0). Default 1.1-1.5 (chest height).
  double min_camera_height_m = 1.1;
  double max_camera_height_m = 1.5;
  /// Probability that a sequence has static occluders (boxes, plants; street: poles, boxes, bins), [0,1].
  /// Studio 0.25 (light occlusion), street 0.55.
  double occluder_probability = 0.25;
  /// Largest fraction of the person's height an occluder box covers from below, (0,1]. Studio 0.35, street 0.6.
  double max_occluder_height_fraction = 0.35;
  /// Probability that another (synthetic) person walks in front of the subject, [0,1]. Studio 0, street 0.2.
  double other_person_probability = 0.0;
  /// Probability that a sequence starts at the image border so that the person is cut off, [0,1].
  /// Studio 0.08, street 0.2.
  double truncation_probability = 0.08;
  /// Gaussian blur of the person (defocus, motion), px sigma, >= 0. Studio 0-0.8, street 0.5-1.5 (on people a
  /// third the size). Running adds up to 50 % more.
  double min_blur_px = 0.0;
  double max_blur_px = 0.8;
  /// Haze: the person's colours pulled towards the background, [0,1). Studio 0-0.05, street 0.1-0.35
  /// (lower contrast).
  double min_haze = 0.0;
  double max_haze = 0.05;
  /// Sensor noise, standard deviation in 8-bit levels, >= 0. Studio 1-3, street 2-6.
  double min_noise_sigma = 1.0;
  double max_noise_sigma = 3.0;
  /// Lighting: ambient and directional (Lambertian) strength, >= 0. Studio 0.35-0.55 / 0.5-0.75 (indoor
  /// lamps); street 0.5-0.7 / 0.25-0.45 (overcast, as in vtest.avi).
  double min_ambient = 0.35;
  double max_ambient = 0.55;
  double min_diffuse = 0.5;
  double max_diffuse = 0.75;
  /// Standard deviation of the sampled betas (shape), in units of the model's components, clamped to +-2.5.
  /// Default 0.9 (SMPL betas of real adults have roughly unit variance).
  double betas_stddev = 0.9;
  /// Chance of a strongly atypical posture in a sequence (motion.h SampleMotion), [0,1]. Studio 0.08, street 0.15.
  double atypical_pose_probability = 0.08;
  /// Rasterization depth range (GraphCMR's defaults).
  render::RasterOptions raster;

  /// The in-distribution studio domain (the defaults above).
  static SceneOptions Studio();
  /// The out-of-distribution street domain.
  static SceneOptions Street();
  /// Defaults of a domain.
  static SceneOptions ForDomain(Domain domain) { return domain == Domain::kStudio ? Studio() : Street(); }
  /// kInvalidArgument naming the field, the valid range and the value found.
  base::Status Validate() const;
};

/// Hidden difficulty factors of one frame: scene facts that make the estimator err. Written to dataset.npz
/// as `difficulty_<name>` (float64); monitors never see them.
struct HiddenFactors {
  double occlusion = 0.0;    ///< fraction of the in-image silhouette hidden by occluders, [0,1]
  double truncation = 0.0;   ///< fraction of the silhouette outside the image, [0,1]
  double height_px = 0.0;    ///< vertical extent of the projected mesh, px (unclipped)
  double contrast = 0.0;     ///< mean RGB distance between the person and the background behind it, / (255 sqrt 3), [0,1]
  double clutter = 0.0;      ///< mean Sobel gradient magnitude of the background in the person's box / 255, [0, ~1.5]
  double blur_px = 0.0;      ///< sigma of the blur applied to the person, px
  double atypicality = 0.0;  ///< PoseAtypicality of the pose (motion.h), [0, ~1.5]
};
/// Names of the factors in HiddenFactors order ("occlusion", "truncation", "height_px", "contrast",
/// "clutter", "blur_px", "atypicality").
inline constexpr std::array<const char*, 7> kHiddenFactorNames = {"occlusion", "truncation", "height_px", "contrast",
                                                                 "clutter",   "blur_px",    "atypicality"};
/// The factor values in kHiddenFactorNames order.
std::array<double, 7> FactorValues(const HiddenFactors& f);

/// Ground truth of one frame (what dataset.npz stores, plus what a simulated estimator needs).
///
/// Frame of the 3D ground truth: the person's CROP CAMERA — the scene camera turned about its centre (minimal
/// rotation) so that its optical axis passes through the centre of the person's box. A network that sees only
/// the crop (GraphCMR) can only know the body's orientation relative to this viewing direction, and in this
/// frame the weak-perspective camera fitted to the true projection reproduces the GT silhouette up to the
/// crop's pixel quantisation (a perfect estimator reaches a mask IoU of ~0.92 in studio). For a person at the
/// principal point it is the scene camera frame itself. `camera` maps these model-frame points to the image.
struct FrameTruth {
  std::array<float, 72> pose{};        ///< SMPL axis-angle, global orientation in the crop camera frame
  std::vector<float> betas;            ///< [B] shape coefficients
  body::RotationSet rotations{};       ///< local rotations; [0] = global orientation in the camera frame
  geometry::Points3f vertices_m;       ///< [V,3] body model at (pose, betas): crop camera orientation, no translation
  geometry::Points3f joints_m;         ///< [24,3] SMPL kinematic joints, same frame
  Eigen::Vector3d translation_m = Eigen::Vector3d::Zero();  ///< = camera.t
  /// The scene camera for model-frame points: x_scene = R x + t with R = Q^T (Q: scene -> crop camera rotation)
  /// and t placing the mesh in the scene; pixel = K x_scene. RenderSilhouette(vertices_m, faces, camera, W, H)
  /// is exactly `mask`.
  geometry::PinholeCamera camera;
  geometry::CropWindow crop;           ///< person box: centre of the projected mesh's box, scale = 1.2 max(w,h)/200
  /// `S`: [24,4] GT-24 joints (X,Y,Z,conf), m, crop camera frame, centred on the H36M pelvis (slot 14). Filled
  /// from the model's regressors: "h36m" into kH36mToGt24 slots and "lsp14" into slots 0..13; where both fill a
  /// slot the H36M joint wins (so that a prediction equal to the GT mesh has MPJPE 0 under GraphCMR's
  /// evaluation, which regresses the prediction with the H36M regressor). Confidence 1 for filled slots; the
  /// unfilled slots 19-23 (face keypoints) are zero rows.
  Eigen::Matrix<float, 24, 4, Eigen::RowMajor> S = Eigen::Matrix<float, 24, 4, Eigen::RowMajor>::Zero();
  /// `part`: [24,3] the same joints projected by the scene camera (x, y, conf), original pixels; conf 1 for
  /// filled slots that project inside the image, else 0 (coordinates kept).
  Eigen::Matrix<float, 24, 3, Eigen::RowMajor> part = Eigen::Matrix<float, 24, 3, Eigen::RowMajor>::Zero();
  int image_width = 0;
  int image_height = 0;
};

/// One rendered frame.
struct RenderedFrame {
  cv::Mat image;  ///< CV_8UC3 BGR, image_width x image_height
  cv::Mat mask;   ///< CV_8UC1, 255 = covered by the GT mesh (render::RenderSilhouette of vertices_m with camera)
  FrameTruth truth;
  HiddenFactors factors;
};

/// What was sampled for a sequence (bookkeeping for meta data and tests).
struct SequenceInfo {
  MotionType motion = MotionType::kWalk;
  double focal_px = 0.0;
  double pitch_rad = 0.0;
  double camera_height_m = 0.0;
  bool has_occluders = false;
  bool has_other_person = false;
  bool starts_truncated = false;
  int background_frame = -1;  ///< street: first video frame; -1 otherwise
  double blur_px = 0.0;
  double haze = 0.0;
  double noise_sigma = 0.0;
};

class SequenceScene {
 public:
  /// Samples a sequence (identity, shape, clothing, motion, camera, background, occluders, light). `model` and
  /// `backgrounds` must outlive the scene. Errors: options' Validate(); kInvalidArgument when num_frames < 1;
  /// kFailedPrecondition when the model lacks the "h36m" regressor; errors of the background library.
  static base::StatusOr<SequenceScene> Create(const body::BodyModel& model, const BackgroundLibrary& backgrounds,
                                              const SceneOptions& options, int num_frames, base::Rng rng);

  /// The first street video frame Create(model, backgrounds, options, num_frames, rng) would use (the same
  /// value as info().background_frame), without creating the scene; -1 for studio options. GenerateSplit
  /// processes street sequences in this order so that video decoding reads forwards.
  static int StreetStartFrame(const BackgroundLibrary& backgrounds, const SceneOptions& options, int num_frames,
                              const base::Rng& rng);

  int num_frames() const { return num_frames_; }
  const SequenceInfo& info() const { return info_; }
  const SceneOptions& options() const { return options_; }

  /// Renders frame `frame` in [0, num_frames). Frames are independent (any order gives the same result).
  /// Errors: kOutOfRange for a bad index; rasterizer or body-model errors.
  base::StatusOr<RenderedFrame> Render(int frame) const;

  SequenceScene(SequenceScene&&) noexcept;
  SequenceScene& operator=(SequenceScene&&) noexcept;
  ~SequenceScene();

 private:
  struct State;
  SequenceScene() = default;
  const body::BodyModel* model_ = nullptr;
  SceneOptions options_;
  SequenceInfo info_;
  int num_frames_ = 0;
  std::unique_ptr<State> state_;
};

}  // namespace posewatch::synth
