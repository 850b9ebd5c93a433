// src/learn/probe_net.h — private: the probe's MLP and the trainer's access to it.
#pragma once

#include <torch/torch.h>

#include <vector>

#include "posewatch/learn/probe_model.h"

namespace posewatch::learn::internal {

/// forward(x [B, input_size] standardised) -> [B, 4] standardised transformed targets.
struct ProbeNetImpl : torch::nn::Module {
  explicit ProbeNetImpl(const ProbeArchitecture& architecture);
  torch::Tensor forward(torch::Tensor x);
  ProbeArchitecture arch;
  std::vector<torch::nn::Linear> layers;
  torch::nn::Linear head{nullptr};
};
TORCH_MODULE(ProbeNet);

}  // namespace posewatch::learn::internal

namespace posewatch::learn {

struct ProbeModel::Impl {
  ProbeModelInfo info;
  internal::ProbeNet net{nullptr};
};

namespace internal {
struct ProbeAccess {
  static ProbeModel::Impl& impl(ProbeModel& m) { return *m.impl_; }
};
}  // namespace internal

}  // namespace posewatch::learn
