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

/// The network. forward(images [B,3,S,S] float RGB in [0,1]) -> the parameters after each IEF iteration
/// ([B,P] each; the last is the output). ImageNet normalisation happens inside. `pooled`, when given, receives the
/// encoder's pooled features [B,D] (what white-box monitors read).
struct HmrNetImpl : torch::nn::Module {
  HmrNetImpl(const HmrArchitecture& architecture, const HmrMeanParameters& mean);
  std::vector<torch::Tensor> forward(torch::Tensor images, const FastEncoder* fast = nullptr,
                                     torch::Tensor* pooled = nullptr);
  HmrArchitecture arch;
  /// Run the encoder under bf16 autocast (learn/precision.h); the IEF regressor and the outputs stay float32 (it
  /// is a few percent of the work, and its updates accumulate). Not part of the weights or the file.
  bool bf16 = false;
  ResNet encoder{nullptr};
  torch::nn::Linear fc1{nullptr}, fc2{nullptr}, decoder{nullptr};
  torch::Tensor mean_params;  // buffer [1,P]
};
TORCH_MODULE(HmrNet);

/// The mean parameters as a [P] float vector (layout above).
std::vector<float> MeanParameterVector(const HmrMeanParameters& mean, int num_betas);

/// A 224 BGR crop (CV_8UC3, any square side) -> RGB planar uint8 [3,S,S] at `size` (cv::INTER_AREA when
/// shrinking, INTER_LINEAR when enlarging) written to `out` (3*S*S bytes).
void PackRgb(const cv::Mat& crop_bgr, int size, uint8_t* out);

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
};

namespace internal {
struct HmrAccess {
  static HmrEstimator::Impl& impl(HmrEstimator& e) { return *e.impl_; }
  static const HmrEstimator::Impl& impl(const HmrEstimator& e) { return *e.impl_; }
};
}  // namespace internal

}  // namespace posewatch::learn
