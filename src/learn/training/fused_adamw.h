// src/learn/training/fused_adamw.h — private: LibTorch's AdamW with its update done in one pass over each
// parameter, for the trainers of `learn`.
//
//   internal::FusedAdamW optimizer(net->parameters(), torch::optim::AdamWOptions(1e-3).weight_decay(1e-4));
//   optimizer.zero_grad();
//   loss.backward();
//   optimizer.step();                       // the same update as torch::optim::AdamW::step
//
// Why: torch::optim::AdamW updates a parameter with nine tensor operations (decay, two moment updates, square
// root, division, epsilon, the step), each a pass over the parameter, its gradient or a moment. A ResNet-18 has
// 11.7 M parameters, so on a 2-core CPU those passes are a fixed few percent of every training step — the same
// in bf16 and fp32, so they also cap how much bf16 speeds a step up. Here the update of each element is computed
// once, reading the parameter, gradient and both moments and writing three of them back.
//
// Contract: the same algorithm, state and file format as torch::optim::AdamW (this is a subclass; its save/load
// and its state entries are AdamW's, so a checkpoint written with either resumes with either). Per element the
// arithmetic is torch's, in float, in torch's order; the result agrees with AdamW::step to float rounding (a few
// ulp, since the compiler may fuse a multiply and add), and is deterministic for any number of threads (every
// element is updated independently). Moments loaded in another memory layout than their parameter are copied into
// the parameter's once. Parameters it cannot update in one pass — not float32 on the CPU, not dense, a gradient
// laid out differently from the parameter, amsgrad — take torch's own operations (sparse gradients are refused,
// as by AdamW).
#pragma once

#include <torch/optim/adamw.h>

namespace posewatch::learn::internal {

class FusedAdamW : public torch::optim::AdamW {
 public:
  using torch::optim::AdamW::AdamW;
  torch::Tensor step(LossClosure closure = nullptr) override;
};

}  // namespace posewatch::learn::internal
