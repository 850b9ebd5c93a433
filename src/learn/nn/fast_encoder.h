// src/learn/nn/fast_encoder.h — private: the fast inference path of the ResNet encoders every network shares, and
// the one cache that keeps it in step with the weights.
//
//   // in a model's Impl:  internal::FastEncoderCache fast;
//   std::shared_ptr<const internal::FastEncoder> f =
//       impl_->fast.ForInference(*impl_->net->encoder, impl_->net->bf16, impl_->net->is_training(), impl_->device);
//   torch::Tensor out = impl_->net->forward(images, f.get());  // nullptr: the regular path
//
// Contract: a FastEncoder gives ResNetImpl::forward's eval-mode results to float rounding; the cache hands out the
// copy of the weights as they are at the call (rebuilt when they or the precision changed since the last one).
// Thread-safety: FastEncoder is immutable; FastEncoderCache::ForInference may be called concurrently.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <memory>
#include <mutex>
#include <vector>

namespace posewatch::learn::internal {

struct ResNetImpl;  // learn/nn/atom_net.h

// An inference-only copy of a ResNet encoder in eval mode: every BatchNorm folded into the convolution before
// it, the weights reordered once into oneDNN's blocked layout, activations kept as oneDNN tensors. Same results
// as ResNetImpl::forward in eval mode to float rounding (~1e-7), about twice as fast at batch 1 on CPU (the
// regular path reorders every weight on every call). Immutable; a copy: weights changed later are not seen
// (FastEncoderCache rebuilds it). With `bf16`, the folded weights and the activations are bfloat16 oneDNN
// tensors (the folding itself is float32, the biases stay float32): the bf16 variant of the same path.
class FastEncoder {
 public:
  /// nullptr when this LibTorch has no oneDNN (MKLDNN) support.
  static std::shared_ptr<const FastEncoder> Build(ResNetImpl& encoder, bool bf16 = false);
  /// x: [B, C, H, W] float32 dense, CPU. Returns the pooled features [B, feature_dim], float32 dense.
  torch::Tensor forward(const torch::Tensor& x) const;
  bool bf16() const { return bf16_; }

 private:
  struct Conv {
    torch::Tensor weight;  // oneDNN layout
    torch::Tensor bias;    // dense
    std::vector<int64_t> stride, padding;
  };
  struct Block {
    std::vector<Conv> convs;  // 2 (basic) or 3 (bottleneck), ReLU after all but the last
    bool has_downsample = false;
    Conv downsample;
  };
  static Conv Fold(torch::nn::Conv2dImpl& conv, torch::nn::BatchNorm2dImpl& bn, bool bf16);
  torch::Tensor Apply(const Conv& c, const torch::Tensor& x) const;
  bool bf16_ = false;
  Conv stem_;
  std::vector<Block> blocks_;
};

/// Sum of the version counters of a module's parameters and buffers: changes whenever any of them is modified in
/// place (an optimiser step, BatchNorm statistics, loading or restoring weights).
int64_t StateVersion(torch::nn::Module& module);

// An inference-only copy of part of a network (a FastEncoder, posewatch-hmr's bf16 regressor), kept in step with
// the weights: a copy does not see weights changed later (a training step, a restored snapshot) or a precision
// changed by set_precision, so this is the one place that notices, and every model rebuilds under the same rule.
template <typename Copy>
class InferenceCopyCache {
 public:
  /// The copy of `source` to run with, or nullptr where the regular path must run: `device` is not the CPU,
  /// `training` (the owning network's mode: a copy folds eval-mode statistics) is true, or `build` returns nullptr.
  /// Rebuilt with `build()` when source's StateVersion or `bf16` differ from the cached copy's. The returned copy
  /// stays valid while the caller holds it, even when another call rebuilds. Throws what `build` throws (callers
  /// turn it into a Status).
  template <typename Build>
  std::shared_ptr<const Copy> ForInference(torch::nn::Module& source, bool bf16, bool training,
                                           const torch::Device& device, Build build) {
    if (!device.is_cpu() || training) return nullptr;
    const int64_t version = StateVersion(source);
    std::lock_guard<std::mutex> lock(mutex_);
    if (copy_ == nullptr || version_ != version || bf16_ != bf16) {
      copy_ = build();
      version_ = version;
      bf16_ = bf16;
    }
    return copy_;
  }

 private:
  std::mutex mutex_;
  std::shared_ptr<const Copy> copy_;
  int64_t version_ = -1;
  bool bf16_ = false;
};

// The FastEncoder of one network's encoder, for a model that runs inference with it (ATOM, posewatch-hmr).
class FastEncoderCache {
 public:
  /// InferenceCopyCache::ForInference with FastEncoder::Build (nullptr also where LibTorch has no oneDNN).
  std::shared_ptr<const FastEncoder> ForInference(ResNetImpl& encoder, bool bf16, bool training,
                                                  const torch::Device& device);

 private:
  InferenceCopyCache<FastEncoder> cache_;
};

}  // namespace posewatch::learn::internal
