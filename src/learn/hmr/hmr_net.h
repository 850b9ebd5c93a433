// src/learn/hmr/hmr_net.h — private: the LibTorch modules behind HmrEstimator (ResNet encoder + iterative
// error-feedback regressor) and the image packing shared by training and inference.
#pragma once

#include <torch/torch.h>

#include <opencv2/core.hpp>

#include <memory>
#include <mutex>
#include <vector>

#include "learn/nn/atom_net.h"
#include "learn/nn/torch_body.h"
#include "posewatch/learn/hmr_estimator.h"

namespace posewatch::learn::internal {

/// Parameter vector layout: [rot6d 24x6 | betas B | camera s, tx, ty].
inline constexpr int64_t kRot6dSize = 24 * 6;

struct Bf16Regressor;

/// The network. forward(images [B,3,S,S] float RGB in [0,1]) -> the parameters after each IEF iteration
/// ([B,P] each; the last is the output). ImageNet normalisation happens inside. `pooled`, when given, receives the
/// encoder's pooled features [B,D] (what white-box monitors read). `fast` / `regressor`: inference copies of the
/// encoder / of the regressor's hidden layers to run instead of the modules (nullptr: the modules).
struct HmrNetImpl : torch::nn::Module {
  HmrNetImpl(const HmrArchitecture& architecture, const HmrMeanParameters& mean);
  std::vector<torch::Tensor> forward(torch::Tensor images, const FastEncoder* fast = nullptr,
                                     torch::Tensor* pooled = nullptr, const Bf16Regressor* regressor = nullptr);
  HmrArchitecture arch;
  /// Run the encoder under bf16 autocast (learn/precision.h) and the IEF regressor's two hidden layers in bf16
  /// (in inference through Bf16Regressor's copies; in training on casts of the weights that carry the gradients
  /// back). The decoder, the parameters it updates and the losses stay float32. Not part of the weights or the
  /// file.
  bool bf16 = false;
  ResNet encoder{nullptr};
  torch::nn::Linear fc1{nullptr}, fc2{nullptr}, decoder{nullptr};
  torch::Tensor mean_params;  // buffer [1,P]
};
TORCH_MODULE(HmrNet);

/// The IEF regressor's two hidden layers as bfloat16 copies, for bf16 inference. At the online loop's batch sizes
/// the regressor reads its ~1.7 M fc1/fc2 weights three times per call and is bound by reading them: half the
/// bytes, and oneDNN's bf16 matrix products, make it ~2.5x faster than float32. The decoder, the parameters it
/// updates and everything after stay float32, so the bf16 rounding enters once per iteration, not cumulatively.
/// Immutable (a copy of the weights when built; InferenceCopyCache rebuilds it).
struct Bf16Regressor {
  static std::shared_ptr<const Bf16Regressor> Build(HmrNetImpl& net);
  /// relu(fc2(relu(fc1([features, params])))) as float32 [B, hidden].
  torch::Tensor Hidden(const torch::Tensor& features, const torch::Tensor& params) const;
  bool bf16() const { return true; }
  torch::Tensor w1, b1, w2, b2;
};

/// The mean parameters as a [P] float vector (layout above).
std::vector<float> MeanParameterVector(const HmrMeanParameters& mean, int num_betas);

/// A 224 BGR crop (CV_8UC3, any square side) -> RGB planar uint8 [3,S,S] at `size` (cv::INTER_AREA when
/// shrinking, INTER_LINEAR when enlarging) written to `out` (3*S*S bytes); `interleaved`: RGB [S,S,3] instead,
/// one image of a channels-last batch.
void PackRgb(const cv::Mat& crop_bgr, int size, uint8_t* out, bool interleaved = false);

/// uint8 [B,3,S,S] -> float [0,1] on `device`.
torch::Tensor ImagesToFloat(const torch::Tensor& pixels, const torch::Device& device);

}  // namespace posewatch::learn::internal

namespace posewatch::learn {

struct HmrEstimator::Impl {
  internal::HmrNet net{nullptr};
  std::unique_ptr<internal::TorchBody> body;  // training losses
  torch::Device device{torch::kCPU};
  // The fast inference encoder for CPU, rebuilt when the weights change (after training steps).
  internal::FastEncoderCache fast;
  // Its bf16 regressor (bf16 inference only), under the same rule.
  internal::InferenceCopyCache<internal::Bf16Regressor> regressor;
};

namespace internal {
struct HmrAccess {
  static HmrEstimator::Impl& impl(HmrEstimator& e) { return *e.impl_; }
  static const HmrEstimator::Impl& impl(const HmrEstimator& e) { return *e.impl_; }
};
}  // namespace internal

}  // namespace posewatch::learn
