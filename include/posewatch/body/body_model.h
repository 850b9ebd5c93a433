// posewatch/body/body_model.h — SMPL-layout body models: loading, validation, the forward pass.
//
// A BodyModel is the data of an SMPL-style model (template mesh, shape and pose blend shapes, joint regressor,
// skinning weights, kinematic tree) plus what the forward pass precomputes from it. It loads the SMPL `.npz`
// layout (graphcmr-conventions.md §4) for any number of vertices and shape components, and it is the same
// class for the built-in, openly licensed `posewatch-body` model (builtin_model.h) and for a user's SMPL file.
//
//   POSEWATCH_ASSIGN_OR_RETURN(body::BodyModel model, body::BodyModel::Load("builtin"));   // or a path
//   body::BodyOutput out;
//   POSEWATCH_RETURN_IF_ERROR(model.Forward(body::PoseToRotations(pose72), betas, 10, &out));
//   POSEWATCH_ASSIGN_OR_RETURN(geometry::Points3f j17, model.Regress("h36m", out.vertices));
//
// Frame (model frame): the frame the model's arrays are written in. For SMPL and posewatch-body: metres,
// y up, the body facing +z, the body's left side towards +x; no global translation is ever applied (the
// root joint stays where the shaped skeleton puts it). Rotations act on column vectors.
//
// Thread-safety: a BodyModel is immutable after construction except for AddRegressor / LoadRegressorNpy
// (call those before sharing it); all const methods may run concurrently from many threads.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/body/rotation.h"
#include "posewatch/geometry/types.h"

namespace posewatch::body {

/// Coarse body parts, one per face of a model that has `face_parts`. Left/right are the body's own sides.
enum class BodyPart : uint8_t { kHead = 0, kTorso, kLeftArm, kRightArm, kLeftLeg, kRightLeg };
inline constexpr int kNumBodyParts = 6;
/// "head", "torso", "left_arm", "right_arm", "left_leg", "right_leg".
std::string_view ToString(BodyPart part);
/// Inverse of ToString. Errors: kInvalidArgument naming the unknown value and the valid ones.
base::StatusOr<BodyPart> BodyPartFromString(std::string_view name);

/// Number of pose-blend-shape features: 23 joints x 9 entries of (R_k - I).
inline constexpr int kNumPoseFeatures = 207;

/// The arrays of an SMPL-layout model, float32, model frame (see the file comment), metres.
/// V = number of vertices, B = number of shape components, F = number of faces.
struct BodyModelData {
  geometry::Points3f v_template;    ///< [V,3] rest-pose template vertices, m
  geometry::MatrixXfR shapedirs;    ///< [V*3, B] shape blend shapes; row 3*v+c = coordinate c of vertex v, m per unit beta
  geometry::MatrixXfR posedirs;     ///< [V*3, 207] pose blend shapes (may be all zero, or 0x0 meaning all zero)
  geometry::MatrixXfR j_regressor;  ///< [24, V] kinematic joints from shaped vertices
  geometry::MatrixXfR weights;      ///< [V, 24] skinning weights, rows sum to 1
  std::array<int, 24> parents{};    ///< parent joint of each joint, -1 for the root (joint 0); parents precede children
  geometry::Faces faces;            ///< [F,3] vertex indices, counter-clockwise seen from outside (SMPL's convention)
  /// Extra joint regressors [J, V] by name, e.g. "h36m" [17,V] (H36M order) and "lsp14" [14,V] (GT-24 slots 0..13).
  std::map<std::string, geometry::MatrixXfR> regressors;
  std::vector<uint8_t> face_parts;  ///< [F] BodyPart per face; empty when unknown
  std::vector<std::string> shape_component_names;  ///< [B] one name per beta; empty when unknown
  std::string name;                 ///< "posewatch-body", "smpl", or the file name it came from
};

/// Output of one forward pass, model frame, metres.
struct BodyOutput {
  geometry::Points3f vertices;  ///< [V,3] posed, shaped vertices (no global translation)
  geometry::Points3f joints;    ///< [24,3] posed SMPL kinematic joints (the skeleton's joint centres)
};

class BodyModel {
 public:
  /// Validates `data` and precomputes the forward-pass structures. Errors (kInvalidArgument, the message names
  /// the field, the expected and the found value): wrong shapes, non-finite values, parents not preceding
  /// children or root parent not -1, skinning weight rows not summing to 1 within 1e-3, face indices outside
  /// [0,V), regressor widths != V, face_parts of the wrong length or with values >= kNumBodyParts,
  /// shape_component_names of the wrong length.
  static base::StatusOr<BodyModel> FromData(BodyModelData data);

  /// Loads an SMPL-layout `.npz` (stored or compressed). Required keys: `v_template` (V,3), `shapedirs`
  /// (V,3,B), `J_regressor` (24,V), `weights` (V,24), `kintree_table` (2,24) (row 0 = parents; the root's
  /// parent is -1 or 4294967295), `f` (F,3). Optional: `posedirs` (V,3,207) (absent = zero),
  /// `J_regressor_<name>` (J,V) for each extra regressor, `face_parts` (F,) uint8, `shape_component_names`
  /// (B,) strings, `model_name` (1,) string. Any float dtype is converted to float32. `name` becomes
  /// `model_name`, else "smpl" when V == 6890, else the file name.
  /// Errors: kNotFound (missing file or required key), kDataLoss (corrupt file), kInvalidArgument (wrong dtype
  /// or shape, or a FromData violation); every message starts with the file path and names the key.
  static base::StatusOr<BodyModel> LoadNpz(const std::string& path);

  /// The built-in `posewatch-body` model (builtin_model.h), generated on first use (thread-safe static;
  /// about a second), then shared. Throws std::logic_error only if the generator is broken (a bug).
  static const BodyModel& Builtin();

  /// "builtin" (or "posewatch-body") -> a copy of Builtin(); anything else is a path for LoadNpz.
  static base::StatusOr<BodyModel> Load(const std::string& path_or_builtin);
  /// As Load, shared: "builtin" (or "posewatch-body") -> the static Builtin() itself (a non-owning pointer, no
  /// copy); a path -> a model loaded with LoadNpz. Errors: those of LoadNpz.
  static base::StatusOr<std::shared_ptr<const BodyModel>> LoadShared(const std::string& path_or_builtin);
  /// Whether a name means the built-in model: "builtin" or "posewatch-body" (kBuiltinModelName).
  static bool IsBuiltinName(const std::string& name);

  /// Adds or replaces an extra joint regressor [J, V], J >= 1, finite.
  /// Errors: kInvalidArgument (empty name, wrong width, non-finite entries).
  base::Status AddRegressor(const std::string& name, geometry::MatrixXfR regressor);
  /// Reads a regressor from an `.npy` file ([J,V], any float dtype, C or Fortran order) and adds it.
  /// Errors: those of io::ReadNpy, and kInvalidArgument naming the file for a wrong shape.
  base::Status LoadRegressorNpy(const std::string& name, const std::string& path);

  /// Writes the model in the SMPL `.npz` layout LoadNpz reads (float32 arrays, `kintree_table` int64 with -1 for
  /// the root, `f` int32, posedirs written in full even when zero), deflate-compressed, atomically. The same
  /// model gives the same bytes. Errors: those of io::NpzWriter::Write.
  base::Status SaveNpz(const std::string& path) const;

  int num_vertices() const { return static_cast<int>(data_.v_template.rows()); }
  int num_faces() const { return static_cast<int>(data_.faces.rows()); }
  int num_betas() const { return static_cast<int>(data_.shapedirs.cols()); }
  int num_joints() const { return 24; }
  /// True when posedirs is zero (the forward pass then skips step 4).
  bool posedirs_are_zero() const { return posedirs_zero_; }
  const BodyModelData& data() const { return data_; }
  const geometry::Faces& faces() const { return data_.faces; }
  const std::string& name() const { return data_.name; }

  bool HasRegressor(const std::string& name) const;
  /// The extra regressor `name` [J,V]. Throws std::out_of_range if absent (check HasRegressor).
  const geometry::MatrixXfR& regressor(const std::string& name) const;
  /// Names of the extra regressors, sorted.
  std::vector<std::string> RegressorNames() const;

  /// Forward pass: linear blend skinning exactly as graphcmr-conventions.md §4, in float32.
  /// `rotations`: local joint rotations (element 0 = global orientation); they are used as given (not
  /// re-orthogonalised). `betas`: `num_betas_given` shape coefficients, 0 <= num_betas_given <= num_betas()
  /// (missing ones are 0; `betas` may be null when num_betas_given == 0). `out` is resized when needed and
  /// otherwise reused without reallocation. Errors: kInvalidArgument (num_betas_given out of range, null out,
  /// non-finite rotation or beta). Cost: O(V * (B + nnz weights per vertex)) plus O(V * 207) when posedirs
  /// are non-zero.
  base::Status Forward(const RotationSet& rotations, const float* betas, int num_betas_given,
                       BodyOutput* out) const;

  /// Forward pass of `n` samples: rotations[i], betas[i * num_betas_given ...] (row-major [n, num_betas_given];
  /// may be null when num_betas_given == 0) -> outs[i]. The same results as Forward per sample; with non-zero
  /// posedirs the pose blend shapes of blocks of 16 samples are one matrix product (posedirs, 17 MB for SMPL,
  /// is read once per block instead of once per sample), which may round differently in the last bit.
  /// Errors: those of Forward, with the sample index; nothing is written unless every sample is valid.
  base::Status ForwardBatch(const RotationSet* rotations, int64_t n, const float* betas, int num_betas_given,
                            BodyOutput* outs) const;

  /// Forward pass from an SMPL axis-angle pose (72 floats, joint-major, radians) and betas (size <= num_betas()).
  /// Errors: kInvalidArgument (pose size != 72, too many betas, non-finite values).
  base::StatusOr<BodyOutput> ForwardAxisAngle(const std::vector<float>& pose72, const std::vector<float>& betas) const;

  /// Joints [J,3] from the extra regressor `name` applied to `vertices` [V,3] (any frame; the result is in the same
  /// frame). Errors: kNotFound (unknown name; the message lists the known ones), kInvalidArgument (vertices rows != V).
  base::StatusOr<geometry::Points3f> Regress(const std::string& name, const geometry::Points3f& vertices) const;
  /// The 24 kinematic joints J_regressor * vertices [24,3] (for vertices of a rest-pose, shaped mesh these are the
  /// rest joints of step 2). Throws std::invalid_argument when vertices.rows() != V.
  geometry::Points3f RegressKinematicJoints(const geometry::Points3f& vertices) const;

  /// Shaped rest vertices (step 1: v_template + shapedirs * betas) [V,3], m. `n` betas (clamped to
  /// [0, num_betas()]); `betas` may be null when n == 0.
  geometry::Points3f ShapedVertices(const float* betas, int n) const;
  /// Rest joints of the shaped model (step 2: J_regressor * shaped vertices) [24,3], m.
  geometry::Points3f RestJoints(const float* betas, int n) const;

 private:
  BodyModel() = default;
  void Precompute();
  base::Status CheckForwardInput(const RotationSet& rotations, const float* betas, int num_betas_given,
                                 const void* out) const;
  // Steps 1-7 on validated input; `pose_offsets` [3V] replaces posedirs * feature when non-null.
  void ForwardUnchecked(const RotationSet& rotations, const float* betas, int num_betas_given,
                        const float* pose_offsets, BodyOutput* out) const;

  struct SparseRows {  // CSR: row r has entries [offsets[r], offsets[r+1])
    std::vector<int32_t> offsets;
    std::vector<int32_t> cols;
    std::vector<float> values;
  };
  static SparseRows MakeSparseRows(const geometry::MatrixXfR& m);

  BodyModelData data_;
  bool posedirs_zero_ = true;
  SparseRows skin_;                                  // [V] rows of (joint, weight), nonzero weights only
  std::map<std::string, SparseRows> regressor_rows_; // [J] rows of (vertex, weight) per extra regressor
  Eigen::Matrix<float, 72, 1> j_template_;           // J_regressor * v_template, flattened [24*3]
  geometry::MatrixXfR j_shapedirs_;                  // [72, B] J_regressor * shapedirs
};

}  // namespace posewatch::body
