// posewatch/learn/hmr_estimator.h — `posewatch-hmr`, the mesh estimator posewatch trains itself and then watches.
//
// An HMR-style network (Kanazawa et al. 2018, with GraphCMR's input conventions): the 224 crop of the RGB image
// (GraphCMR's window, ImageNet normalisation) resized to the input size, a ResNet-18/34/50 trained from scratch,
// and an iterative-error-feedback regressor — `iterations` times: [features, current parameters] -> two hidden
// layers -> a parameter update — starting from the mean parameters of the training set. Parameters: 24 joint
// rotations in the 6-D representation (Zhou et al. 2019; Gram–Schmidt to SO(3), body/rotation.h), the body
// model's betas and the weak-perspective camera [s, tx, ty]. The mesh is the body model at the predicted
// parameters (GraphCMR's `pred_vertices_smpl`; pred_vertices is the same mesh here).
//
//   POSEWATCH_ASSIGN_OR_RETURN(auto est, learn::HmrEstimator::Load("out/demo/models/estimator.pt"));
//   std::vector<estimator::Estimate> out = est->EstimateBatch({{image, box}});   // image + box only
//
// The model file is one LibTorch archive (torch::serialize, as AtomModel's): parameters, buffers and a JSON
// record (HmrModelInfo), written atomically. This header does not include LibTorch.
//
// Thread-safety: EstimateBatch is const and safe to call concurrently; training (learn/hmr_training.h) mutates the
// weights and must not run concurrently with inference on the same object.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/body/body_model.h"
#include "posewatch/estimator/image_estimator.h"
#include "posewatch/learn/atom_model.h"  // Backbone
#include "posewatch/learn/precision.h"

namespace posewatch::learn {

/// The estimator's name wherever an estimator is named (meta.json, report header).
inline constexpr std::string_view kHmrEstimatorName = "posewatch-hmr";

/// What the network looks like. Recorded in the model file; a file always rebuilds the same network.
struct HmrArchitecture {
  /// Image encoder. Default ResNet-18: the CPU default (`--preset full`: ResNet-50).
  Backbone backbone = Backbone::kResNet18;
  /// Side of the square network input, px; the 224 crop is resized to it. Range [32, 512], a multiple of 32.
  /// Default 128 on CPU (224 with `--preset full`, GraphCMR's own input size).
  int input_size = 128;
  /// Channels of the ResNet's stem and first stage (64 = the standard ResNet). A multiple of 8 in [8, 256].
  int base_width = 64;
  /// Iterative-error-feedback steps, [1, 10]. Default 3 (HMR).
  int iterations = 3;
  /// Width of the regressor's two hidden layers, [8, 8192]. Default 1024 (HMR).
  int regressor_hidden = 1024;
  /// Number of betas regressed: 1..the body model's. Default 10 (SMPL's).
  int num_betas = 10;

  base::Status Validate() const;
  /// 24 * 6 + num_betas + 3.
  int num_parameters() const { return 24 * 6 + num_betas + 3; }
  friend bool operator==(const HmrArchitecture& a, const HmrArchitecture& b) {
    return a.backbone == b.backbone && a.input_size == b.input_size && a.base_width == b.base_width &&
           a.iterations == b.iterations && a.regressor_hidden == b.regressor_hidden && a.num_betas == b.num_betas;
  }
};

/// The starting point of the regressor (HMR's mean parameters), from the training set.
struct HmrMeanParameters {
  std::array<float, 24 * 6> rot6d{};  ///< mean local rotations, 6-D (first two columns of R, column-major pairs)
  std::vector<float> betas;           ///< [num_betas]
  std::array<float, 3> camera = {0.9f, 0.f, 0.f};  ///< [s, tx, ty]
};

/// Everything besides the weights that a model file carries.
struct HmrModelInfo {
  HmrArchitecture architecture;
  HmrMeanParameters mean;
  /// The estimator's crop side (GraphCMR: 224).
  int crop_size = 224;
  /// Body model the network was trained with: "builtin" or a file path; and its vertex count.
  std::string body_model = "builtin";
  int64_t body_model_vertices = 0;
  /// Training options and summary as JSON object texts ("" when unknown).
  std::string training_options_json;
  std::string training_summary_json;

  std::string ToJson() const;
  /// Errors: kDataLoss naming the key.
  static base::StatusOr<HmrModelInfo> FromJson(const std::string& json_text);
};

namespace internal {
struct HmrAccess;  // the trainer's door to the torch module
}

class HmrEstimator : public estimator::ImageEstimator {
 public:
  /// A freshly initialised network (same seed = same weights). `model` is the body model of the outputs; it must
  /// have the "h36m" regressor (training losses) and at least architecture.num_betas betas.
  /// Errors: kInvalidArgument (architecture, body model mismatch).
  static base::StatusOr<std::unique_ptr<HmrEstimator>> Create(const HmrModelInfo& info,
                                                              std::shared_ptr<const body::BodyModel> model,
                                                              uint64_t seed);
  struct LoadOptions {
    /// "cpu", "cuda" or "cuda:N". Default "cpu".
    std::string device = "cpu";
    /// Body model to use instead of the one recorded in the file ("" = the recorded one; "builtin" or a path).
    /// Its vertex count must equal the recorded one.
    std::string body_model;
    /// Arithmetic of EstimateBatch (learn/precision.h). Default kFp32: outputs and Estimate::features exactly as
    /// before unless a caller asks; the CLI's --precision defaults to auto (README "Mixed precision").
    Precision precision = Precision::kFp32;
  };
  /// Reads a model file. Errors: kNotFound (missing file, missing body model file), kDataLoss (not a posewatch-hmr
  /// file — e.g. an ATOM model —, corrupt, or weights that do not match the architecture; the message names the
  /// file), kInvalidArgument (body model of another vertex count), kUnavailable (device).
  static base::StatusOr<std::unique_ptr<HmrEstimator>> Load(const std::string& path, const LoadOptions& options);
  static base::StatusOr<std::unique_ptr<HmrEstimator>> Load(const std::string& path) { return Load(path, {}); }
  /// Writes the model file atomically. Errors: kNotFound (directory), kInternal.
  base::Status Save(const std::string& path) const;

  ~HmrEstimator() override;

  std::string name() const override { return std::string(kHmrEstimatorName); }
  const body::BodyModel& body_model() const override { return *body_model_; }
  std::shared_ptr<const body::BodyModel> body_model_ptr() const { return body_model_; }
  int max_batch() const override { return 32; }
  /// Crops each request's box from its image (render::CropImage at 224, then the input size), runs the network
  /// in inference mode (the BatchNorm-folded, oneDNN-prepacked encoder on CPU) and evaluates the body model.
  std::vector<estimator::Estimate> EstimateBatch(
      const std::vector<estimator::EstimateRequest>& requests) const override;

  /// Estimate::features of every valid estimate (features_layout()): the encoder's pooled features [D], each
  /// IEF iteration's parameter update [iterations x P] and the flip block [kFlipFeatures] — the angles between
  /// the answer for the crop and the mirrored answer for the mirrored crop (global orientation, mean and largest
  /// local rotation, degrees), their betas distance, camera differences and relative global rotation (6-D).
  /// The mirrored crop runs in the same batch as the crop, so features double the network's work; without them
  /// (set_features(false)) the outputs are the same and Estimate::features is empty.
  static constexpr int kFlipFeatures = 13;
  int num_features() const;
  std::string features_layout() const override { return flip_features_ ? FeaturesLayout() : ""; }
  std::string FeaturesLayout() const;
  /// FNV-1a over the weights, 16 hex digits.
  std::string fingerprint() const override;
  /// Whether EstimateBatch computes Estimate::features. Default true: `estimate` and `synth --estimator` write
  /// what the default learned monitor needs. Not thread-safe against concurrent EstimateBatch calls.
  void set_features(bool on) { flip_features_ = on; }
  bool features() const { return flip_features_; }

  /// Sets the arithmetic of EstimateBatch and of the encoder in training: ResolvePrecision(precision) (kAuto and
  /// kBf16 without CPU support become kFp32). bf16 changes the outputs and Estimate::features within the
  /// tolerance the tests document. Not thread-safe against concurrent EstimateBatch calls. precision() is the
  /// resolved one: kFp32 or kBf16.
  void set_precision(Precision precision);
  Precision precision() const;

  const HmrModelInfo& info() const { return info_; }
  HmrModelInfo& mutable_info() { return info_; }
  int64_t NumParameters() const;

  struct Impl;

 private:
  HmrEstimator(HmrModelInfo info, std::shared_ptr<const body::BodyModel> model, std::unique_ptr<Impl> impl);
  HmrModelInfo info_;
  std::shared_ptr<const body::BodyModel> body_model_;
  std::unique_ptr<Impl> impl_;
  bool flip_features_ = true;
  friend struct internal::HmrAccess;
};

}  // namespace posewatch::learn
