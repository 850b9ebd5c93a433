// posewatch/render/rasterizer.h — exact, fast triangle rasterization of a mesh into a binary silhouette or a
// z-buffered face-id map, following GraphCMR's silhouette renderer (conventions §3: neural_renderer with
// focal 5000, near 0.1 m, far 100 m, two-sided faces, pixel-centre sampling).
//
//   POSEWATCH_ASSIGN_OR_RETURN(cv::Mat sil, render::RenderSilhouetteWeak(vertices_m, faces, pred_camera));
//   // sil: 224 x 224 CV_8UC1, 255 = person, 0 = background
//   POSEWATCH_ASSIGN_OR_RETURN(render::FaceIdBuffer ids, render::RenderFaceIds(vertices_m, faces, pinhole, w, h));
//
// The coverage rule (identical for every entry point, including the screen-space routines):
//  * Pixel (row r, column c) samples the point (c + 0.5, r + 0.5) in continuous pixel coordinates
//    (geometry/camera.h). It is covered by a triangle iff that point lies inside the triangle or on its
//    boundary ("edges inclusive"), whatever the triangle's winding (two-sided; GraphCMR renders with
//    fill_back). Coverage by several triangles is a union: overlaps never cancel.
//  * Exactness: screen coordinates are first rounded to the nearest 1/256 pixel (8 sub-pixel bits, as in
//    GPU rasterizers), then the edge functions are evaluated in 64-bit integers, so the inside test is exact:
//    the result does not depend on evaluation order or on the span/per-pixel strategy, and two triangles
//    sharing an edge leave no crack. A triangle whose rounded area is 0 (degenerate, collinear, repeated
//    vertices, or a sliver thinner than the rounding) covers nothing.
//    Triangles with a vertex beyond the guard band (|x| or |y| > 2^21 px, only reachable with points almost
//    on the camera plane) are tested in float64 on the unrounded coordinates with the same inclusive rule.
//  * Depth clipping, as neural_renderer does it (its rasterizer rejects a pixel when the perspective-correct
//    depth zp at the pixel satisfies zp <= near or zp >= far): a pixel of a triangle is kept iff
//    z_near < z < z_far, where 1/z is the screen-space barycentric interpolation of the vertices' 1/z.
//    A triangle entirely inside the range is not tested per pixel (its interpolated depths lie between its
//    vertex depths). A triangle with a vertex at depth <= 0 (on or behind the camera plane, where projection
//    is undefined) is dropped whole; GraphCMR's meshes never reach it (they sit at 2f/(224 s) > 0).
//    With GraphCMR's camera, far = 100 m empties the silhouette once s < 2*5000/(224*100) = 0.446.
//  * Nearest face (RenderFaceIds): among the triangles covering a pixel, the one with the smallest z at the
//    pixel centre; ties go to the lowest face index (faces are processed in order with a strict "<", as in
//    neural_renderer).
//
// Errors (kInvalidArgument, message names the index and value): NaN or infinite vertex coordinates, a NaN
// screen coordinate or depth (screen-space routines), a face index outside [0, V), width or height outside
// [1, 32767], invalid RasterOptions, a wrong output buffer type or size. An empty silhouette is not an error.
//
// Speed: about 0.2 ms on one core for a 6 890-vertex / 13 776-face body at 224 x 224 (bench/render_bench.cc).
// No heap allocation per call besides the returned images (per-thread scratch is reused).
// Thread-safety: every function is thread-safe (scratch buffers are thread_local).
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>

#include "posewatch/base/status.h"
#include "posewatch/geometry/camera.h"
#include "posewatch/geometry/types.h"

namespace posewatch::render {

struct RasterOptions {
  /// Near clipping depth, metres, > 0. Pixels whose interpolated camera depth is <= z_near_m are not drawn.
  /// 0.1 m is neural_renderer's default, used unchanged by GraphCMR's renderer (conventions §3).
  double z_near_m = 0.1;
  /// Far clipping depth, metres, > z_near_m (may be +inf to disable). Pixels at depth >= z_far_m are not
  /// drawn. 100 m is GraphCMR's value; it is what makes a predicted scale s < 0.446 render empty.
  double z_far_m = 100.0;

  /// kInvalidArgument unless 0 < z_near_m < z_far_m (z_near_m finite, not NaN).
  base::Status Validate() const;
};

/// A mesh already projected to the screen, for the low-level routines. All pointers borrowed.
struct ScreenMesh {
  const float* xy_px = nullptr;    ///< [V,2] float32 row-major: x (column direction), y (row direction), px
  const float* depth_m = nullptr;  ///< [V] float32 camera-frame depth z, metres (> 0 in front); required
  int64_t num_vertices = 0;
  const int32_t* faces = nullptr;  ///< [F,3] int32 row-major vertex indices
  int64_t num_faces = 0;
};

/// z-buffered rasterization result.
struct FaceIdBuffer {
  cv::Mat face_id;  ///< CV_32SC1: index of the nearest covering face, -1 where none
  cv::Mat depth_m;  ///< CV_32FC1: camera depth of that face at the pixel centre, metres; +inf where none

  /// A cleared buffer of the given size (face_id -1, depth +inf).
  static FaceIdBuffer Cleared(int width, int height);
};

/// Binary silhouette of a triangle mesh under a pinhole camera: width x height CV_8UC1, 255 where covered,
/// 0 elsewhere. vertices_m: [V,3] float32 model frame, metres; faces: [F,3] int32.
base::StatusOr<cv::Mat> RenderSilhouette(const geometry::Points3f& vertices_m, const geometry::Faces& faces,
                                         const geometry::PinholeCamera& camera, int width, int height,
                                         const RasterOptions& options = {});

/// GraphCMR's silhouette in the crop: RenderSilhouette with camera.ToPerspective(5000, crop_size), crop_size
/// x crop_size. s = 0 renders empty (the mesh is at infinite depth). s < 0 puts the mesh behind the camera
/// (tz < 0) and goes through the same rule, which for a body-sized mesh is empty unless s < -200. A
/// non-finite camera is kInvalidArgument.
base::StatusOr<cv::Mat> RenderSilhouetteWeak(const geometry::Points3f& vertices_m, const geometry::Faces& faces,
                                             const geometry::WeakPerspectiveCamera& camera,
                                             int crop_size = geometry::kDefaultCropSize,
                                             const RasterOptions& options = {});

/// Per-pixel nearest face id and its depth (see the rule above), for part labels and shading.
base::StatusOr<FaceIdBuffer> RenderFaceIds(const geometry::Points3f& vertices_m, const geometry::Faces& faces,
                                           const geometry::PinholeCamera& camera, int width, int height,
                                           const RasterOptions& options = {});

/// Low-level: rasterizes a screen-space mesh into an existing mask. `mask` must be a non-empty CV_8UC1
/// (any stride) of at most 32767 x 32767; covered pixels are set to 255, others are left as they are (so
/// several meshes can be composited). On error the mask may be partly written.
base::Status RasterizeSilhouette(const ScreenMesh& mesh, const RasterOptions& options, cv::Mat* mask);

/// Low-level z-buffered variant: updates `buffer` in place where a face is nearer than what it holds
/// (start from FaceIdBuffer::Cleared; face_id CV_32SC1 and depth_m CV_32FC1 of the same size). Face ids
/// written are indices into mesh.faces.
base::Status RasterizeFaceIds(const ScreenMesh& mesh, const RasterOptions& options, FaceIdBuffer* buffer);

}  // namespace posewatch::render
