#include "synth/person_render.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

namespace posewatch::synth::internal {
namespace {

cv::Vec3f Rgb(float r, float g, float b) { return cv::Vec3f(b / 255.f, g / 255.f, r / 255.f); }

cv::Vec3f Jitter(const cv::Vec3f& c, base::Rng& rng, double amount) {
  const float g = static_cast<float>(1.0 + rng.Normal(0.0, amount));
  cv::Vec3f out;
  for (int k = 0; k < 3; ++k) out[k] = std::min(1.f, std::max(0.f, c[k] * g * static_cast<float>(1.0 + rng.Normal(0.0, amount / 2))));
  return out;
}

// HSV (h in [0,360), s, v in [0,1]) to BGR in [0,1].
cv::Vec3f Hsv(double h, double s, double v) {
  const double c = v * s, x = c * (1 - std::abs(std::fmod(h / 60.0, 2.0) - 1)), m = v - c;
  double r = 0, g = 0, b = 0;
  if (h < 60) { r = c; g = x; } else if (h < 120) { r = x; g = c; } else if (h < 180) { g = c; b = x; }
  else if (h < 240) { g = x; b = c; } else if (h < 300) { r = x; b = c; } else { r = c; b = x; }
  return cv::Vec3f(static_cast<float>(b + m), static_cast<float>(g + m), static_cast<float>(r + m));
}

// Value noise on a 3-D lattice (spacing `cell` m), hashed from `seed`; smooth, in [-1,1].
float LatticeValue(uint64_t seed, int64_t x, int64_t y, int64_t z) {
  uint64_t h = base::Mix64(seed ^ base::Mix64(static_cast<uint64_t>(x) * 0x9E3779B97F4A7C15ULL ^
                                              static_cast<uint64_t>(y) * 0xC2B2AE3D27D4EB4FULL ^
                                              static_cast<uint64_t>(z) * 0x165667B19E3779F9ULL));
  return static_cast<float>((h >> 11) * 0x1.0p-53 * 2.0 - 1.0);
}
float ValueNoise(uint64_t seed, const Eigen::Vector3f& p, float cell) {
  const Eigen::Vector3f q = p / cell;
  const float fx = std::floor(q.x()), fy = std::floor(q.y()), fz = std::floor(q.z());
  const int64_t ix = static_cast<int64_t>(fx), iy = static_cast<int64_t>(fy), iz = static_cast<int64_t>(fz);
  auto s = [](float t) { return t * t * (3 - 2 * t); };
  const float tx = s(q.x() - fx), ty = s(q.y() - fy), tz = s(q.z() - fz);
  float acc = 0.f;
  for (int dz = 0; dz < 2; ++dz)
    for (int dy = 0; dy < 2; ++dy)
      for (int dx = 0; dx < 2; ++dx) {
        const float w = (dx ? tx : 1 - tx) * (dy ? ty : 1 - ty) * (dz ? tz : 1 - tz);
        acc += w * LatticeValue(seed, ix + dx, iy + dy, iz + dz);
      }
  return acc;
}

GarmentStyle ShirtStyle(base::Rng& rng) {
  GarmentStyle s;
  const double v = rng.Uniform(0.12, 0.95);
  s.colour = Hsv(rng.Uniform(0.0, 360.0), rng.Bernoulli(0.3) ? rng.Uniform(0.0, 0.15) : rng.Uniform(0.2, 0.85), v);
  s.colour2 = Hsv(rng.Uniform(0.0, 360.0), rng.Uniform(0.0, 0.8), rng.Uniform(0.1, 0.95));
  const double u = rng.Uniform();
  if (u < 0.5) {
    s.texture = Texture::kPlain;
  } else if (u < 0.75) {
    s.texture = Texture::kStripes;
    s.frequency = static_cast<float>(rng.Uniform(8.0, 30.0));
    s.duty = static_cast<float>(rng.Uniform(0.3, 0.7));
  } else {
    s.texture = Texture::kNoise;
    s.amplitude = static_cast<float>(rng.Uniform(0.15, 0.4));
  }
  return s;
}

GarmentStyle PantsStyle(base::Rng& rng) {
  static const cv::Vec3f kPalette[] = {Rgb(50, 70, 110), Rgb(30, 40, 70), Rgb(25, 25, 30), Rgb(100, 100, 105),
                                       Rgb(170, 150, 110), Rgb(90, 65, 45), Rgb(60, 75, 50)};
  GarmentStyle s;
  s.colour = rng.Bernoulli(0.8) ? Jitter(kPalette[rng.UniformInt(7)], rng, 0.1)
                                : Hsv(rng.Uniform(0.0, 360.0), rng.Uniform(0.1, 0.7), rng.Uniform(0.15, 0.8));
  if (rng.Bernoulli(0.3)) {
    s.texture = Texture::kNoise;
    s.amplitude = static_cast<float>(rng.Uniform(0.08, 0.2));
  }
  return s;
}

// The steps of SampleAppearance, in the order it runs them (and so in the order they draw from the generator).

// The garments' colours and textures.
void SampleGarmentStyles(base::Rng& rng, Appearance* a) {
  static const cv::Vec3f kSkin[] = {Rgb(255, 224, 196), Rgb(241, 194, 167), Rgb(224, 172, 138), Rgb(198, 134, 96),
                                    Rgb(160, 105, 70),  Rgb(120, 80, 55),   Rgb(92, 60, 40),    Rgb(70, 45, 30)};
  static const cv::Vec3f kHair[] = {Rgb(25, 20, 18),   Rgb(40, 30, 25),   Rgb(70, 50, 35),
                                    Rgb(170, 140, 90), Rgb(150, 150, 150), Rgb(140, 70, 40)};
  static const cv::Vec3f kShoes[] = {Rgb(20, 20, 22), Rgb(60, 45, 35), Rgb(230, 230, 230), Rgb(90, 90, 95)};
  a->garments[static_cast<int>(Garment::kSkin)].colour = Jitter(kSkin[rng.UniformInt(8)], rng, 0.06);
  a->garments[static_cast<int>(Garment::kSkin)].texture = Texture::kNoise;
  a->garments[static_cast<int>(Garment::kSkin)].amplitude = 0.04f;
  a->garments[static_cast<int>(Garment::kHair)].colour = Jitter(kHair[rng.UniformInt(6)], rng, 0.1);
  a->garments[static_cast<int>(Garment::kHair)].texture = Texture::kNoise;
  a->garments[static_cast<int>(Garment::kHair)].amplitude = 0.25f;
  a->garments[static_cast<int>(Garment::kShirt)] = ShirtStyle(rng);
  a->garments[static_cast<int>(Garment::kPants)] = PantsStyle(rng);
  a->garments[static_cast<int>(Garment::kShoes)].colour = Jitter(kShoes[rng.UniformInt(4)], rng, 0.08);
}

// How the clothes are cut and the hair is worn.
struct Cut {
  bool long_sleeves = false;
  bool sleeveless = false;
  bool long_pants = false;
  int hair_style = 0;  // 0 bald, 1-6 short, 7-9 long
  float belt = 0.f;      // m above the pelvis where the shirt ends
  float hairline = 0.f;  // share of the head's height where the hair starts
};

Cut SampleCut(base::Rng& rng) {
  Cut cut;
  cut.long_sleeves = rng.Bernoulli(0.45);
  cut.sleeveless = !cut.long_sleeves && rng.Bernoulli(0.15);
  cut.long_pants = rng.Bernoulli(0.75);
  cut.hair_style = static_cast<int>(rng.UniformInt(10));
  cut.belt = static_cast<float>(rng.Uniform(0.04, 0.14));
  cut.hairline = static_cast<float>(rng.Uniform(0.5, 0.65));
  return cut;
}

// Heights (y) of the head's lowest and highest vertex (vertices dominated by the head joint), or a box around
// the head joint when none is.
std::pair<float, float> HeadExtent(const body::BodyModelData& d, const geometry::Points3f& J) {
  const geometry::Points3f& T = d.v_template;
  float head_lo = std::numeric_limits<float>::max(), head_hi = -head_lo;
  for (int v = 0; v < static_cast<int>(T.rows()); ++v) {
    int best = 0;
    d.weights.row(v).maxCoeff(&best);
    if (best == 15) {
      head_lo = std::min(head_lo, T(v, 1));
      head_hi = std::max(head_hi, T(v, 1));
    }
  }
  if (!(head_hi > head_lo)) {
    head_lo = J(15, 1) - 0.1f;
    head_hi = J(15, 1) + 0.15f;
  }
  return {head_lo, head_hi};
}

// The garment of a face with centre c whose dominant joint is j.
Garment GarmentOfFace(int j, const Eigen::Vector3f& c, const Cut& cut, const geometry::Points3f& J,
                      std::pair<float, float> head) {
  const auto [head_lo, head_hi] = head;
  const float pelvis_y = J(0, 1), knee_y = 0.5f * (J(4, 1) + J(5, 1));
  Garment g = Garment::kSkin;
  switch (j) {
    case 15: {
      const float rel = (c.y() - head_lo) / (head_hi - head_lo);
      const bool back = c.z() < J(15, 2) - 0.02f;
      if (cut.hair_style > 0 && (rel > cut.hairline || (back && rel > (cut.hair_style >= 7 ? 0.05f : 0.35f)))) {
        g = Garment::kHair;
      }
      break;
    }
    case 12:
      g = (cut.hair_style >= 7 && c.z() < J(12, 2) - 0.02f) ? Garment::kHair : Garment::kSkin;
      break;
    case 0: case 1: case 2: case 3: case 6: case 9: case 13: case 14:
      g = c.y() > pelvis_y + cut.belt ? Garment::kShirt : Garment::kPants;
      if (!cut.long_pants && (j == 1 || j == 2) && c.y() < knee_y + 0.14f) g = Garment::kSkin;
      break;
    case 16: case 17:
      g = cut.sleeveless ? Garment::kSkin : Garment::kShirt;
      break;
    case 18: case 19:
      g = cut.long_sleeves ? Garment::kShirt : Garment::kSkin;
      break;
    case 4: case 5:
      g = cut.long_pants ? Garment::kPants : Garment::kSkin;
      break;
    case 7: case 8: case 10: case 11:
      g = Garment::kShoes;
      break;
    default:
      g = Garment::kSkin;
      break;
  }
  return g;
}

// Every face's garment, from its centre and its dominant joint.
void AssignGarments(const body::BodyModel& model, const Cut& cut, Appearance* a) {
  const body::BodyModelData& d = model.data();
  const geometry::Points3f& T = d.v_template;
  const geometry::Points3f J = model.RestJoints(nullptr, 0);
  const std::pair<float, float> head = HeadExtent(d, J);
  const int F = static_cast<int>(d.faces.rows());
  a->face_garment.assign(static_cast<size_t>(F), static_cast<uint8_t>(Garment::kSkin));
  for (int f = 0; f < F; ++f) {
    Eigen::Vector3f c = Eigen::Vector3f::Zero();
    Eigen::Matrix<float, 1, 24> w = Eigen::Matrix<float, 1, 24>::Zero();
    for (int k = 0; k < 3; ++k) {
      const int v = d.faces(f, k);
      c += T.row(v).transpose();
      w += d.weights.row(v);
    }
    c /= 3.f;
    int j = 0;
    w.maxCoeff(&j);
    a->face_garment[static_cast<size_t>(f)] = static_cast<uint8_t>(GarmentOfFace(j, c, cut, J, head));
  }
}

// The per-vertex texture noise and stripe coordinate.
void SampleVertexNoise(const geometry::Points3f& T, base::Rng& rng, Appearance* a) {
  const int V = static_cast<int>(T.rows());
  const uint64_t noise_seed = rng.NextU64();
  const float cell = static_cast<float>(rng.Uniform(0.03, 0.07));
  a->vertex_noise.resize(static_cast<size_t>(V));
  a->vertex_stripe.resize(static_cast<size_t>(V));
  for (int v = 0; v < V; ++v) {
    const Eigen::Vector3f p = T.row(v).transpose();
    a->vertex_noise[static_cast<size_t>(v)] = ValueNoise(noise_seed, p, cell) * 0.7f + ValueNoise(noise_seed + 1, p, cell * 0.4f) * 0.3f;
    a->vertex_stripe[static_cast<size_t>(v)] = p.y();
  }
}

}  // namespace

Appearance SampleAppearance(const body::BodyModel& model, base::Rng& rng) {
  Appearance a;
  SampleGarmentStyles(rng, &a);
  const Cut cut = SampleCut(rng);
  AssignGarments(model, cut, &a);
  SampleVertexNoise(model.data().v_template, rng, &a);
  return a;
}

namespace {

// Lambertian shading per vertex from area-weighted vertex normals in the camera frame (R: model -> camera).
std::vector<float> VertexShading(const geometry::Points3f& vertices_m, const geometry::Faces& faces,
                                 const Eigen::Matrix3d& R_model_to_cam, const Lighting& lighting) {
  const int V = static_cast<int>(vertices_m.rows()), F = static_cast<int>(faces.rows());
  std::vector<Eigen::Vector3f> normals(static_cast<size_t>(V), Eigen::Vector3f::Zero());
  for (int f = 0; f < F; ++f) {
    const int a = faces(f, 0), b = faces(f, 1), c = faces(f, 2);
    const Eigen::Vector3f pa = vertices_m.row(a).transpose(), pb = vertices_m.row(b).transpose(),
                          pc = vertices_m.row(c).transpose();
    const Eigen::Vector3f n = (pb - pa).cross(pc - pa);
    normals[static_cast<size_t>(a)] += n;
    normals[static_cast<size_t>(b)] += n;
    normals[static_cast<size_t>(c)] += n;
  }
  const Eigen::Matrix3f R = R_model_to_cam.cast<float>();
  std::vector<float> shade(static_cast<size_t>(V));
  for (int v = 0; v < V; ++v) {
    Eigen::Vector3f n = R * normals[static_cast<size_t>(v)];
    const float len = n.norm();
    n = len > 0 ? Eigen::Vector3f(n / len) : Eigen::Vector3f(0, 0, -1);
    shade[static_cast<size_t>(v)] = lighting.ambient + lighting.diffuse * std::max(0.f, n.dot(lighting.direction_cam));
  }
  return shade;
}

// The unlit colour of face f's garment at barycentric weights (wa, wb, wc) of its vertices ia, ib, ic.
cv::Vec3f GarmentColour(const Appearance& appearance, int f, int ia, int ib, int ic, float wa, float wb, float wc) {
  const GarmentStyle& g = appearance.garments[appearance.face_garment[static_cast<size_t>(f)]];
  cv::Vec3f col = g.colour;
  if (g.texture == Texture::kStripes) {
    const float y = wa * appearance.vertex_stripe[static_cast<size_t>(ia)] +
                    wb * appearance.vertex_stripe[static_cast<size_t>(ib)] +
                    wc * appearance.vertex_stripe[static_cast<size_t>(ic)];
    const float t = y * g.frequency;
    const float frac = t - std::floor(t);
    // Soft stripe edges (a 6 % ramp) avoid aliasing.
    const float m = std::min(1.f, std::max(0.f, (g.duty - frac) / 0.06f + 0.5f)) *
                    std::min(1.f, std::max(0.f, frac / 0.06f + 0.5f));
    col = m * g.colour + (1.f - m) * g.colour2;
  } else if (g.texture == Texture::kNoise) {
    const float n = wa * appearance.vertex_noise[static_cast<size_t>(ia)] +
                    wb * appearance.vertex_noise[static_cast<size_t>(ib)] +
                    wc * appearance.vertex_noise[static_cast<size_t>(ic)];
    col *= (1.f + g.amplitude * n);
  }
  return col;
}

// The steps of RenderPerson, in the order it runs them.

// The projected vertices' bounding box (x0, y0, x1, y1) over the vertices in front of the camera; x1 < x0 when
// none is.
Eigen::Vector4f ProjectedBox(const geometry::Points2f& uv, const Eigen::VectorXf& depth) {
  const int V = static_cast<int>(uv.rows());
  float x0 = std::numeric_limits<float>::max(), y0 = x0, x1 = -x0, y1 = -x0;
  for (int v = 0; v < V; ++v) {
    if (!(depth(v) > 0.f)) continue;
    x0 = std::min(x0, uv(v, 0));
    x1 = std::max(x1, uv(v, 0));
    y0 = std::min(y0, uv(v, 1));
    y1 = std::max(y1, uv(v, 1));
  }
  return Eigen::Vector4f(x0, y0, x1, y1);
}

// Positions of the projected vertices relative to the corner of `box`, as x, y pairs.
std::vector<float> BoxRelativePositions(const geometry::Points2f& uv, const cv::Rect& box) {
  const int V = static_cast<int>(uv.rows());
  std::vector<float> xy(static_cast<size_t>(2 * V));
  for (int v = 0; v < V; ++v) {
    xy[static_cast<size_t>(2 * v)] = uv(v, 0) - static_cast<float>(box.x);
    xy[static_cast<size_t>(2 * v + 1)] = uv(v, 1) - static_cast<float>(box.y);
  }
  return xy;
}

// Whole-silhouette area when the box leaves the image (truncation), from a coarse-origin render; -1 for absurdly
// close persons, of whom only the visible part is counted.
base::Status RasterizedArea(const geometry::Points2f& uv, const Eigen::VectorXf& depth, const geometry::Faces& faces,
                            const render::RasterOptions& raster, const cv::Rect& box, int64_t* count) {
  if (box.width > 8192 || box.height > 8192) {
    *count = -1;
    return base::Status::Ok();
  }
  const int V = static_cast<int>(uv.rows()), F = static_cast<int>(faces.rows());
  std::vector<float> xy = BoxRelativePositions(uv, box);
  render::ScreenMesh mesh{xy.data(), depth.data(), V, faces.data(), F};
  cv::Mat mask = cv::Mat::zeros(box.height, box.width, CV_8UC1);
  POSEWATCH_RETURN_IF_ERROR(render::RasterizeSilhouette(mesh, raster, &mask));
  *count = cv::countNonZero(mask);
  return base::Status::Ok();
}

// Colours every covered pixel of the ROI from its nearest face (barycentric shading and garment colour) and marks
// the coverage; returns the number of covered pixels.
int64_t ShadeCoveredPixels(const cv::Mat& face_id, const geometry::Faces& faces, const std::vector<float>& xy,
                           const std::vector<float>& shade, const Appearance& appearance, const Lighting& lighting,
                           PersonLayer* layer) {
  const cv::Rect& roi = layer->roi;
  layer->colour.create(roi.height, roi.width, CV_32FC3);
  layer->colour.setTo(cv::Scalar::all(0));
  layer->coverage = cv::Mat::zeros(roi.height, roi.width, CV_8UC1);
  int64_t covered = 0;
  for (int r = 0; r < roi.height; ++r) {
    const int32_t* id = face_id.ptr<int32_t>(r);
    cv::Vec3f* out = layer->colour.ptr<cv::Vec3f>(r);
    uint8_t* cov = layer->coverage.ptr<uint8_t>(r);
    const float py = static_cast<float>(r) + 0.5f;
    for (int c = 0; c < roi.width; ++c) {
      const int f = id[c];
      if (f < 0) continue;
      cov[c] = 255;
      ++covered;
      const int ia = faces(f, 0), ib = faces(f, 1), ic = faces(f, 2);
      const float ax = xy[2 * ia], ay = xy[2 * ia + 1], bx = xy[2 * ib], by = xy[2 * ib + 1], cx = xy[2 * ic],
                  cy = xy[2 * ic + 1];
      const float px = static_cast<float>(c) + 0.5f;
      const float area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax);
      float wa = 1.f / 3, wb = 1.f / 3, wc = 1.f / 3;
      if (std::abs(area) > 1e-12f) {
        wb = ((px - ax) * (cy - ay) - (py - ay) * (cx - ax)) / area;
        wc = ((bx - ax) * (py - ay) - (by - ay) * (px - ax)) / area;
        wb = std::min(1.f, std::max(0.f, wb));
        wc = std::min(1.f - wb, std::max(0.f, wc));
        wa = 1.f - wb - wc;
      }
      const float s = wa * shade[static_cast<size_t>(ia)] + wb * shade[static_cast<size_t>(ib)] + wc * shade[static_cast<size_t>(ic)];
      const cv::Vec3f col = GarmentColour(appearance, f, ia, ib, ic, wa, wb, wc);
      for (int k = 0; k < 3; ++k) out[c][k] = std::min(255.f, 255.f * col[k] * lighting.tint[k] * s);
    }
  }
  return covered;
}

}  // namespace

base::StatusOr<PersonLayer> RenderPerson(const geometry::Points3f& vertices_m, const geometry::Faces& faces,
                                         const geometry::PinholeCamera& camera, int width, int height,
                                         const Appearance& appearance, const Lighting& lighting,
                                         const render::RasterOptions& raster) {
  PersonLayer layer;
  Eigen::VectorXf depth;
  const geometry::Points2f uv = camera.Project(vertices_m, &depth);
  const Eigen::Vector4f box = ProjectedBox(uv, depth);
  const float x0 = box(0), y0 = box(1), x1 = box(2), y1 = box(3);
  if (!(x1 >= x0)) return layer;  // nothing in front of the camera
  layer.bbox_px = box;
  layer.height_px = y1 - y0;
  const int bx0 = static_cast<int>(std::floor(x0)) - 1, by0 = static_cast<int>(std::floor(y0)) - 1;
  const int bx1 = static_cast<int>(std::ceil(x1)) + 1, by1 = static_cast<int>(std::ceil(y1)) + 1;
  const cv::Rect full(bx0, by0, bx1 - bx0, by1 - by0);
  layer.roi = full & cv::Rect(0, 0, width, height);

  if (layer.roi.empty()) {
    int64_t total = 0;
    POSEWATCH_RETURN_IF_ERROR(RasterizedArea(uv, depth, faces, raster, full, &total));
    layer.total_pixels = std::max<int64_t>(0, total);
    return layer;
  }
  const cv::Rect& roi = layer.roi;
  // Coverage and nearest faces through the rasterizer's own camera path, so that the coverage is bit-identical
  // to render::RenderSilhouette of the same mesh and camera (the ground-truth mask).
  POSEWATCH_ASSIGN_OR_RETURN(render::FaceIdBuffer full_ids,
                             render::RenderFaceIds(vertices_m, faces, camera, width, height, raster));
  const cv::Mat face_id = full_ids.face_id(roi);
  const std::vector<float> xy = BoxRelativePositions(uv, roi);  // ROI-relative screen positions for the shading
  const std::vector<float> shade = VertexShading(vertices_m, faces, camera.R, lighting);
  const int64_t covered = ShadeCoveredPixels(face_id, faces, xy, shade, appearance, lighting, &layer);
  layer.visible_pixels = covered;
  layer.total_pixels = covered;
  if (full != layer.roi) {
    int64_t total = 0;
    POSEWATCH_RETURN_IF_ERROR(RasterizedArea(uv, depth, faces, raster, full, &total));
    layer.total_pixels = total < 0 ? covered : std::max(total, covered);
  }
  return layer;
}

void CompositePerson(const PersonLayer& layer, double blur_sigma_px, double haze, cv::Mat* image) {
  if (layer.roi.empty() || layer.visible_pixels == 0) return;
  const int margin = blur_sigma_px > 0.25 ? static_cast<int>(std::ceil(3.0 * blur_sigma_px)) + 1 : 1;
  const cv::Rect box = cv::Rect(layer.roi.x - margin, layer.roi.y - margin, layer.roi.width + 2 * margin,
                                layer.roi.height + 2 * margin) &
                       cv::Rect(0, 0, image->cols, image->rows);
  const int ox = layer.roi.x - box.x, oy = layer.roi.y - box.y;
  cv::Mat cov_f = cv::Mat::zeros(box.height, box.width, CV_32FC1);
  layer.coverage.convertTo(cov_f(cv::Rect(ox, oy, layer.roi.width, layer.roi.height)), CV_32F, 1.0 / 255.0);
  // Anti-aliasing: boundary pixels of the coverage get a partial alpha from the 3x3 mean.
  cv::Mat mean3;
  cv::blur(cov_f, mean3, cv::Size(3, 3), cv::Point(-1, -1), cv::BORDER_CONSTANT);
  cv::Mat alpha = cv::Mat::zeros(box.height, box.width, CV_32FC1);
  for (int r = 0; r < box.height; ++r) {
    const float* cv_ = cov_f.ptr<float>(r);
    const float* m = mean3.ptr<float>(r);
    float* a = alpha.ptr<float>(r);
    for (int c = 0; c < box.width; ++c) a[c] = cv_[c] > 0.f ? std::min(1.f, 0.35f + 0.65f * m[c]) : 0.f;
  }
  // Haze towards the background under the person.
  cv::Vec3f bg_mean(0, 0, 0);
  if (haze > 0.0) {
    cv::Mat under = (*image)(layer.roi);
    const cv::Scalar m = cv::mean(under, layer.coverage);
    bg_mean = cv::Vec3f(static_cast<float>(m[0]), static_cast<float>(m[1]), static_cast<float>(m[2]));
  }
  cv::Mat premult = cv::Mat::zeros(box.height, box.width, CV_32FC3);
  const float h = static_cast<float>(haze);
  for (int r = 0; r < layer.roi.height; ++r) {
    const cv::Vec3f* col = layer.colour.ptr<cv::Vec3f>(r);
    const float* a = alpha.ptr<float>(r + oy) + ox;
    cv::Vec3f* p = premult.ptr<cv::Vec3f>(r + oy) + ox;
    for (int c = 0; c < layer.roi.width; ++c) {
      if (a[c] <= 0.f) continue;
      p[c] = a[c] * ((1.f - h) * col[c] + h * bg_mean);
    }
  }
  if (blur_sigma_px > 0.25) {
    cv::GaussianBlur(premult, premult, cv::Size(0, 0), blur_sigma_px, blur_sigma_px, cv::BORDER_CONSTANT);
    cv::GaussianBlur(alpha, alpha, cv::Size(0, 0), blur_sigma_px, blur_sigma_px, cv::BORDER_CONSTANT);
  }
  for (int r = 0; r < box.height; ++r) {
    cv::Vec3b* img = image->ptr<cv::Vec3b>(r + box.y) + box.x;
    const float* a = alpha.ptr<float>(r);
    const cv::Vec3f* p = premult.ptr<cv::Vec3f>(r);
    for (int c = 0; c < box.width; ++c) {
      if (a[c] <= 1e-4f) continue;
      for (int k = 0; k < 3; ++k) img[c][k] = cv::saturate_cast<uint8_t>(img[c][k] * (1.f - a[c]) + p[c][k]);
    }
  }
}

}  // namespace posewatch::synth::internal
