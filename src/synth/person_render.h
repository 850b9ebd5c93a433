// src/synth/person_render.h — private: a person's appearance (skin, hair, clothing with procedural textures)
// and its shaded, anti-aliased rendering into a scene image.
//
// Rendering: the mesh is rasterized with render::RenderFaceIds (the same camera path as render::RenderSilhouette,
// so the coverage is bit-identical to the ground-truth mask); inside the person's bounding box each covered
// pixel gets the barycentric interpolation of
// per-vertex Lambertian shading (ambient + one directional light, per-vertex normals) and of per-vertex
// texture coordinates (template-space stripes and noise), times the face's garment colour.
// Compositing: boundary pixels get a partial alpha from a 3x3 coverage average (anti-aliasing); an optional
// Gaussian blur of the premultiplied layer (defocus / motion) and a haze towards the local background (low
// contrast) precede the alpha blend.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <array>
#include <cstdint>
#include <vector>

#include "posewatch/base/rng.h"
#include "posewatch/base/status.h"
#include "posewatch/body/body_model.h"
#include "posewatch/geometry/camera.h"
#include "posewatch/render/rasterizer.h"

namespace posewatch::synth::internal {

enum class Garment : uint8_t { kSkin = 0, kHair, kShirt, kPants, kShoes };
inline constexpr int kNumGarments = 5;
enum class Texture : uint8_t { kPlain = 0, kStripes, kNoise };

struct GarmentStyle {
  cv::Vec3f colour{0.5f, 0.5f, 0.5f};   ///< BGR reflectance in [0,1]
  cv::Vec3f colour2{0.2f, 0.2f, 0.2f};  ///< second stripe colour
  Texture texture = Texture::kPlain;
  float frequency = 20.f;  ///< stripes per metre along the template y axis
  float duty = 0.5f;       ///< fraction of colour
  float amplitude = 0.f;   ///< relative brightness variation of the noise texture
};

/// A person's look; fixed for a sequence (identity).
struct Appearance {
  std::vector<uint8_t> face_garment;  ///< [F] Garment per face
  std::array<GarmentStyle, kNumGarments> garments;
  std::vector<float> vertex_noise;    ///< [V] smooth noise in [-1,1] (template space)
  std::vector<float> vertex_stripe;   ///< [V] template y, m (stripe coordinate)
};

/// Samples skin tone, hair, and clothing (sleeve and trouser length, colours, textures) for `model`.
Appearance SampleAppearance(const body::BodyModel& model, base::Rng& rng);

struct Lighting {
  Eigen::Vector3f direction_cam = Eigen::Vector3f(0.3f, -0.8f, -0.5f);  ///< unit, surface -> light, camera frame
  float ambient = 0.45f;
  float diffuse = 0.6f;
  cv::Vec3f tint{1.f, 1.f, 1.f};  ///< light colour (BGR multiplier)
};

/// The person rendered in its bounding box.
struct PersonLayer {
  cv::Rect roi;              ///< the box, clipped to the image (may be empty)
  cv::Mat colour;            ///< roi-sized CV_32FC3 BGR in [0,255] (valid where coverage)
  cv::Mat coverage;          ///< roi-sized CV_8UC1, 255 = covered (exact rasterizer coverage)
  int64_t visible_pixels = 0;  ///< covered pixels inside the image
  int64_t total_pixels = 0;    ///< covered pixels of the whole silhouette (also outside the image)
  float height_px = 0.f;       ///< vertical extent of the projected vertices (unclipped)
  Eigen::Vector4f bbox_px = Eigen::Vector4f::Zero();  ///< projected vertex extents x0, y0, x1, y1 (unclipped)
};

/// Renders `vertices_m` (model frame; camera maps them to the image) with the appearance and lighting.
/// `normals_cam` is filled per vertex (camera frame). Errors: those of the rasterizer.
base::StatusOr<PersonLayer> RenderPerson(const geometry::Points3f& vertices_m, const geometry::Faces& faces,
                                         const geometry::PinholeCamera& camera, int width, int height,
                                         const Appearance& appearance, const Lighting& lighting,
                                         const render::RasterOptions& raster);

/// Alpha-composites the layer over `image` (CV_8UC3). blur_sigma_px >= 0 blurs the person (0 = sharp);
/// haze in [0,1) pulls the person's colours towards the mean of the background under it.
void CompositePerson(const PersonLayer& layer, double blur_sigma_px, double haze, cv::Mat* image);

}  // namespace posewatch::synth::internal
