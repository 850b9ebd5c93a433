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
#pragma once

#include <torch/torch.h>

namespace posewatch::learn::internal {

/// Every convolution weight (the 4-D parameters) of `net` in `format`, in place: the parameters stay the same
/// variables, so an optimizer keeps tracking them, and their values do not change.
inline void SetConvolutionLayout(torch::nn::Module& net, torch::MemoryFormat format) {
  torch::NoGradGuard no_grad;
  for (torch::Tensor& p : net.parameters()) {
    if (p.dim() == 4) p.set_data(p.contiguous(format));
  }
}

}  // namespace posewatch::learn::internal
