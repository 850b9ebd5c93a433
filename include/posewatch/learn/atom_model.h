// posewatch/learn/atom_model.h — ATOM, the learned monitor of paper §IV, as a LibTorch network in one file.
//
// The network (paper Fig. 2): a ResNet (18, 34 or 50) whose first convolution takes two channels — the grey crop
// and the predicted binary silhouette — with the classifier removed; its pooled features are concatenated with the
// flattened predicted H36M-17 joints (pelvis-centred) and the weak-perspective camera [s, tx, ty], and fully
// connected layers regress the four losses (Mask IoU, MPJPE, reconstruction error, shape error). The outputs are
// standardised with the training split's target statistics, which travel in the model file; Predict returns raw
// units.
//
//   POSEWATCH_ASSIGN_OR_RETURN(learn::AtomModel model, learn::AtomModel::Load("out/demo/atom.pt"));
//   learn::AtomInput in{prepared.crop_grey, prepared.silhouette, prepared.joints_h36m, {s, tx, ty}};
//   POSEWATCH_ASSIGN_OR_RETURN(auto losses, model.Predict({in}));      // losses[0][Target::kMpjpe] in mm
//
// The model file is a single LibTorch archive (torch::serialize) holding the parameters, the buffers and a JSON
// metadata string (architecture, input size, target statistics, body-model regressor id, training options, the
// train/validation/test split); it is written atomically. This header does not include LibTorch.
//
// Thread-safety: a loaded/created AtomModel is safe for concurrent Predict calls (inference only reads weights).
// Training (learn/atom_train_loop.h) mutates the weights and must not run concurrently with Predict on one model.
#pragma once

#include <opencv2/core.hpp>

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/geometry/camera.h"
#include "posewatch/geometry/types.h"
#include "posewatch/learn/precision.h"

namespace posewatch::learn {

/// The image encoder. The paper uses ResNet-50; ResNet-18 is the CPU default.
enum class Backbone { kResNet18, kResNet34, kResNet50 };
/// "resnet18", "resnet34", "resnet50".
std::string_view ToString(Backbone backbone);
/// Parses the names above (case-insensitive). Errors: kInvalidArgument naming the value and the choices.
base::StatusOr<Backbone> BackboneFromString(std::string_view name);

/// The four regressed losses, in output order.
enum class Target : int { kMaskIou = 0, kMpjpe = 1, kRec = 2, kShape = 3 };
inline constexpr int kNumTargets = 4;
/// "mask_iou", "mpjpe_mm", "rec_mm", "shape_mm" (the CSV column names of the losses).
std::string_view ToString(Target target);
/// Parses the names above; also accepts "iou", "mpjpe", "rec", "shape". Errors: kInvalidArgument.
base::StatusOr<Target> TargetFromString(std::string_view name);

/// One value per Target, indexed by static_cast<int>(Target). Units: IoU in [0,1], errors in mm. NaN = missing.
using TargetVector = std::array<double, kNumTargets>;
inline TargetVector NaNTargets() {
  const double n = std::numeric_limits<double>::quiet_NaN();
  return {n, n, n, n};
}

/// The size of the non-image input vector: 17 joints x 3 (m) + camera [s, tx, ty].
inline constexpr int kNumJointValues = 17 * 3;
inline constexpr int kNumVectorInputs = kNumJointValues + 3;

/// What the network looks like. Recorded in the model file; a file always rebuilds the same network.
struct AtomArchitecture {
  /// Image encoder. Default ResNet-18: the CPU default (paper: ResNet-50, `--preset full`).
  Backbone backbone = Backbone::kResNet18;
  /// Side of the square network input in pixels; the 224 crop is resized to it. Range [32, 512], a multiple of 32
  /// (the ResNet downsamples by 32). Default 128: the CPU default (paper: 224).
  int input_size = 128;
  /// Channels of the ResNet's stem and first stage; the later stages double it (64-128-256-512 by default).
  /// A multiple of 8 in [8, 256]. Default 64: the standard ResNet (narrower networks exist for tests and very small
  /// machines).
  int base_width = 64;
  /// Feed the predicted silhouette as the second image channel. false = the paper's `noMask` ablation.
  bool use_mask = true;
  /// Feed the flattened predicted joints. false = the paper's `noJoint` ablation (the camera is still fed).
  bool use_joints = true;
  /// Widths of the hidden fully connected layers after the concatenation; each is followed by ReLU. Each in
  /// [1, 8192]; may be empty (a single linear layer). Default {256, 64}: "a set of fully-connected layers" (§IV).
  std::vector<int> head_hidden = {256, 64};

  base::Status Validate() const;
  /// 2 with the silhouette channel, 1 without.
  int image_channels() const { return use_mask ? 2 : 1; }
  friend bool operator==(const AtomArchitecture& a, const AtomArchitecture& b) {
    return a.backbone == b.backbone && a.input_size == b.input_size && a.base_width == b.base_width &&
           a.use_mask == b.use_mask &&
           a.use_joints == b.use_joints && a.head_hidden == b.head_hidden;
  }
  friend bool operator!=(const AtomArchitecture& a, const AtomArchitecture& b) { return !(a == b); }
};

/// Standardisation of the targets: the network regresses (y - mean) / stddev.
struct TargetStats {
  TargetVector mean = {0.0, 0.0, 0.0, 0.0};
  /// Each > 0 and finite. A target that is constant or absent in the training split gets stddev 1.
  TargetVector stddev = {1.0, 1.0, 1.0, 1.0};
  base::Status Validate() const;
};

/// One frame as ATOM sees it: everything in the estimator's crop frame (monitors::PreparedFrame provides it).
struct AtomInput {
  /// Grey crop, [C,C] CV_8UC1 (C = the estimator's crop side, 224 for GraphCMR; any C >= 8 is resized).
  cv::Mat crop_grey;
  /// Predicted silhouette in the same crop, [C,C] CV_8UC1, 255 = covered. Ignored by `noMask` models (may be empty).
  cv::Mat silhouette;
  /// Predicted H36M-17 joints [17,3] float32, metres, pelvis-centred, camera frame (x right, y down, z forward).
  geometry::Points3f joints_h36m;
  /// The estimator's weak-perspective camera [s, tx, ty] in the crop.
  std::array<float, 3> camera = {0.f, 0.f, 0.f};
};

/// An AtomInput reduced to what the network reads, at the model's input size: what training caches per sample.
struct PackedInput {
  int size = 0;                 ///< side S of the square images
  int channels = 0;             ///< 2 (grey, silhouette) or 1 (grey)
  std::vector<uint8_t> pixels;  ///< [channels, S, S] uint8, channel-major; grey 0..255, silhouette coverage 0..255
  std::array<float, kNumVectorInputs> vector{};  ///< joints [17,3] row-major (m), then s, tx, ty
};

/// Resizes the crop (cv::INTER_AREA: the silhouette becomes fractional coverage) and flattens joints and camera.
/// Training and inference both go through this function, so they see identical inputs.
/// Errors: kInvalidArgument for a wrong type/size (message names the field, expected and found), or a joints
/// array that is not [17,3]; a non-finite joint or camera value is kInvalidArgument too.
base::Status PackInput(const AtomInput& input, int size, bool use_mask, PackedInput* out);

/// Replaces the mesh-dependent parts of a packed input — the silhouette channel (when the input has one; `silhouette`
/// is then a square CV_8UC1 of any side, resized like PackInput does) and the joints and camera — keeping the grey
/// channel. What augmentation uses to repack a perturbed mesh; PackInput calls it too, so both agree bit for bit.
/// Errors: kInvalidArgument as PackInput.
base::Status PackMesh(const cv::Mat& silhouette, const geometry::Points3f& joints_h36m,
                      const std::array<float, 3>& camera, PackedInput* inout);

/// Everything besides the weights that a model file carries.
struct AtomModelInfo {
  AtomArchitecture architecture;
  TargetStats target_stats;
  /// The estimator's crop side the inputs come from. Default 224 (GraphCMR).
  int crop_size = geometry::kDefaultCropSize;
  /// Body-model regressor the joints were computed with. Default "h36m" (GraphCMR's J_regressor_h36m).
  std::string regressor = "h36m";
  /// Body model the training data used ("builtin" or a file path) and its vertex count (0 = unknown).
  std::string body_model = "builtin";
  int64_t body_model_vertices = 0;
  /// Paper ablation name the model was trained as: "none", "noAug", "noJoint", "noMask".
  std::string ablation = "none";
  /// The dataset trained on: name, path and sample count ("" / 0 when trained on raw examples).
  std::string dataset_name;
  std::string dataset_path;
  int64_t dataset_size = 0;
  /// Split label per dataset sample, in dataset order: 0 = train, 1 = validation, 2 = test (data::Split values).
  /// Evaluation reuses it. Empty when unknown.
  std::vector<uint8_t> split;
  /// The training options (JSON object text, "" when unknown) and the training summary (JSON object text).
  std::string training_options_json;
  std::string training_summary_json;

  /// The whole record as a JSON object text (stable keys; what the model file stores).
  std::string ToJson() const;
  /// Errors: kDataLoss naming the key when the text is not a valid record.
  static base::StatusOr<AtomModelInfo> FromJson(const std::string& json_text);
};

namespace internal {
struct AtomModelAccess;  // the trainer's door to the torch module (src/learn/nn/atom_net.h)
}

/// The network plus its metadata. Move-only.
class AtomModel {
 public:
  /// A freshly initialised network (torch::manual_seed(seed) first, so the same seed gives the same weights).
  /// Errors: kInvalidArgument from architecture.Validate().
  static base::StatusOr<AtomModel> Create(const AtomArchitecture& architecture, uint64_t seed);

  struct LoadOptions {
    /// "cpu", "cuda" or "cuda:N". Default "cpu". "cuda" on a build/machine without CUDA is kUnavailable.
    std::string device = "cpu";
    /// Arithmetic of Predict (learn/precision.h). Default kFp32: a library caller gets the float32 results
    /// unless it asks; the CLI's --precision defaults to auto (bf16 where the CPU has it; README "Mixed
    /// precision"). bf16 predictions differ from fp32 ones by the tolerance the tests document.
    Precision precision = Precision::kFp32;
  };
  /// Reads a model file. Errors: kNotFound (missing), kDataLoss (not a posewatch ATOM file, corrupt, or weights
  /// that do not match the recorded architecture — the message names the file and the parameter),
  /// kUnavailable (device).
  static base::StatusOr<AtomModel> Load(const std::string& path, const LoadOptions& options);
  static base::StatusOr<AtomModel> Load(const std::string& path) { return Load(path, LoadOptions{}); }
  /// Writes the model file atomically (base::AtomicFile). Errors: kNotFound (directory), kInternal.
  base::Status Save(const std::string& path) const;

  AtomModel(AtomModel&&) noexcept;
  AtomModel& operator=(AtomModel&&) noexcept;
  ~AtomModel();

  const AtomModelInfo& info() const;
  AtomModelInfo& mutable_info();
  /// "cpu" or "cuda:0".
  std::string device() const;
  /// Moves the weights to `device` ("cpu", "cuda", "cuda:N"). Errors: those of CheckDevice, kInternal.
  base::Status ToDevice(const std::string& device);
  /// Number of trainable scalars.
  int64_t NumParameters() const;
  /// Sets the arithmetic of Predict (and of the encoder's forward in training, which the trainer sets from its
  /// options): ResolvePrecision(precision), so kAuto or kBf16 without CPU support become kFp32. Not thread-safe
  /// against concurrent Predict calls. precision() is the resolved one: kFp32 or kBf16.
  void set_precision(Precision precision);
  Precision precision() const;

  /// Predicted losses (raw units, Target order) for a batch, under inference mode. Inputs are packed with
  /// PackInput at the model's input size. Errors: kInvalidArgument from PackInput (the message names the batch
  /// index), kInternal for a LibTorch failure.
  base::StatusOr<std::vector<TargetVector>> Predict(const std::vector<AtomInput>& inputs) const;
  /// The same for inputs already packed (each must have the model's size and channel count).
  base::StatusOr<std::vector<TargetVector>> PredictPacked(const std::vector<const PackedInput*>& inputs) const;

  /// A deep copy (weights and metadata).
  base::StatusOr<AtomModel> Clone() const;

  struct Impl;

 private:
  explicit AtomModel(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
  friend struct internal::AtomModelAccess;
};

}  // namespace posewatch::learn
