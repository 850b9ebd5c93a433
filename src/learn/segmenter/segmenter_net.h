// src/learn/segmenter/segmenter_net.h — the segmenter's network and the model's private parts, shared by the model
// (segmenter_model.cc) and its training (segmenter_training.cc). Internal.
#pragma once

#include <torch/torch.h>

#include "learn/nn/autocast.h"
#include "posewatch/learn/segmenter_model.h"

namespace posewatch::learn {
namespace internal {

namespace nn = torch::nn;

struct ConvBnReluImpl : nn::Module {
  ConvBnReluImpl(int64_t in, int64_t out, int64_t stride) {
    conv = register_module("conv", nn::Conv2d(nn::Conv2dOptions(in, out, 3).stride(stride).padding(1).bias(false)));
    bn = register_module("bn", nn::BatchNorm2d(out));
  }
  torch::Tensor forward(torch::Tensor x) { return torch::relu(bn->forward(conv->forward(x))); }
  nn::Conv2d conv{nullptr};
  nn::BatchNorm2d bn{nullptr};
};
TORCH_MODULE(ConvBnRelu);

// A small U-Net: three stride-2 levels (widths w, 2w, 4w, 8w), bilinear upsampling with skip concatenation and
// one 3x3 convolution per decoder level, a 1x1 person-logit head. Input RGB in [0,1]; ImageNet normalisation inside.
struct SegNetImpl : nn::Module {
  explicit SegNetImpl(const SegmenterArchitecture& a) {
    const int64_t w = a.base_width;
    e0a = register_module("e0a", ConvBnRelu(3, w, 1));
    e0b = register_module("e0b", ConvBnRelu(w, w, 1));
    e1a = register_module("e1a", ConvBnRelu(w, 2 * w, 2));
    e1b = register_module("e1b", ConvBnRelu(2 * w, 2 * w, 1));
    e2a = register_module("e2a", ConvBnRelu(2 * w, 4 * w, 2));
    e2b = register_module("e2b", ConvBnRelu(4 * w, 4 * w, 1));
    e3a = register_module("e3a", ConvBnRelu(4 * w, 8 * w, 2));
    e3b = register_module("e3b", ConvBnRelu(8 * w, 8 * w, 1));
    d2 = register_module("d2", ConvBnRelu(8 * w + 4 * w, 2 * w, 1));
    d1 = register_module("d1", ConvBnRelu(2 * w + 2 * w, w, 1));
    d0 = register_module("d0", ConvBnRelu(w + w, w, 1));
    head = register_module("head", nn::Conv2d(nn::Conv2dOptions(w, 1, 1)));
    mean = register_buffer("mean", torch::tensor({0.485f, 0.456f, 0.406f}).view({1, 3, 1, 1}));
    stddev = register_buffer("stddev", torch::tensor({0.229f, 0.224f, 0.225f}).view({1, 3, 1, 1}));
  }
  static torch::Tensor Up(const torch::Tensor& x, const torch::Tensor& like) {
    return torch::nn::functional::interpolate(
        x, torch::nn::functional::InterpolateFuncOptions()
               .size(std::vector<int64_t>{like.size(2), like.size(3)})
               .mode(torch::kBilinear)
               .align_corners(false));
  }
  // With `bf16`, everything after the input normalisation runs under bf16 autocast (learn/precision.h); the
  // logits come back float32, so the losses and probabilities stay float32.
  // In bf16 the activations are channels-last (NHWC), where oneDNN's bf16 convolutions run natively; in NCHW
  // every convolution of this narrow network reorders its activations, which made bf16 slower than float32. The
  // weights keep their layout (they are small, and readers of the weights expect the default one).
  torch::Tensor forward(torch::Tensor x) {
    x = (x - mean) / stddev;
    if (bf16 && bf16_channels_last) x = x.contiguous(torch::MemoryFormat::ChannelsLast);
    ScopedAutocast autocast(bf16);
    torch::Tensor s0 = e0b->forward(e0a->forward(x));
    torch::Tensor s1 = e1b->forward(e1a->forward(s0));
    torch::Tensor s2 = e2b->forward(e2a->forward(s1));
    torch::Tensor s3 = e3b->forward(e3a->forward(s2));
    torch::Tensor y = d2->forward(torch::cat({Up(s3, s2), s2}, 1));
    y = d1->forward(torch::cat({Up(y, s1), s1}, 1));
    y = d0->forward(torch::cat({Up(y, s0), s0}, 1));
    return head->forward(y).to(torch::kFloat32).contiguous();  // [B,1,S,S] logits
  }
  /// The model's precision (not part of the weights or the file).
  bool bf16 = false;
  /// With bf16, the activations in channels-last (above). Off only to measure what the layout is worth.
  bool bf16_channels_last = true;
  ConvBnRelu e0a{nullptr}, e0b{nullptr}, e1a{nullptr}, e1b{nullptr}, e2a{nullptr}, e2b{nullptr}, e3a{nullptr},
      e3b{nullptr}, d2{nullptr}, d1{nullptr}, d0{nullptr};
  nn::Conv2d head{nullptr};
  torch::Tensor mean, stddev;
};
TORCH_MODULE(SegNet);

}  // namespace internal

struct SegmenterModel::Impl {
  SegmenterInfo info;
  internal::SegNet net{nullptr};
  torch::Device device{torch::kCPU};
};

struct SegmenterAccess {
  static SegmenterModel::Impl& impl(SegmenterModel& m) { return *m.impl_; }
};

}  // namespace posewatch::learn
