// src/learn/nn/channels_last.h — private: the memory layout of a network's convolution weights, for training in
// bf16.
//
//   internal::SetConvolutionLayout(*net, torch::MemoryFormat::ChannelsLast);   // before training in bf16
//   batch.images = batch.images.contiguous(torch::MemoryFormat::ChannelsLast);
//   ...
//   internal::SetConvolutionLayout(*net, torch::MemoryFormat::Contiguous);     // before the weights are used
//
// Why: oneDNN's bf16 convolutions run natively on channels-last (NHWC) tensors; in NCHW every convolution
// reorders its activations, forward and backward (bench_learn BM_HmrTrainStep, BM_AtomTrainStep with layout 1
// against 0). fp32 convolutions are not faster in channels-last here, so the fp32 trainers keep NCHW. Readers of
// the weights (saving, the folded inference encoder) expect the default layout: a trainer sets it back when done.
//
// The exception is a ResNet encoder's last stage: on its few-pixel maps (4 x 4 at 128 px input) oneDNN's bf16
// 3 x 3 convolution, forward and backward, is faster in NCHW — over two runs by 10-17 % at 3 x 3, 16-18 % at
// 4 x 4, 10-16 % at 5 x 5 and 3-5 % at 7 x 7 with 512 channels, batch 32 — while at the stage before (256
// channels, 8 x 8) the layouts tie and on the larger maps before it channels-last wins by 7-11 % (bench_learn
// BM_ConvolutionLayout). So channels-last leaves that stage, weights and activations, in NCHW.
#pragma once

#include <torch/torch.h>

#include <memory>

#include "learn/nn/atom_net.h"

namespace posewatch::learn::internal {

/// Every convolution weight (the 4-D parameters) of `net` in `format`, in place — except, for ChannelsLast, the
/// last stage of each ResNet encoder in `net`, which stays (or becomes) NCHW and gets its activations in NCHW.
/// The parameters stay the same variables, so an optimizer keeps tracking them, and their values do not change.
inline void SetConvolutionLayout(torch::nn::Module& net, torch::MemoryFormat format) {
  torch::NoGradGuard no_grad;
  for (torch::Tensor& p : net.parameters()) {
    if (p.dim() == 4) p.set_data(p.contiguous(format));
  }
  const bool channels_last = format == torch::MemoryFormat::ChannelsLast;
  for (const std::shared_ptr<torch::nn::Module>& m : net.modules(/*include_self=*/true)) {
    auto* resnet = m->as<ResNetImpl>();
    if (resnet == nullptr) continue;
    resnet->last_stage_nchw = channels_last;
    if (!channels_last) continue;
    for (torch::Tensor& p : resnet->layer4->parameters()) {
      if (p.dim() == 4) p.set_data(p.contiguous());
    }
  }
}

}  // namespace posewatch::learn::internal
