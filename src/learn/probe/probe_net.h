// src/learn/probe/probe_net.h — private: the probe's MLP and the trainer's access to it.
#pragma once

#include <torch/torch.h>

#include <Eigen/Core>

#include <memory>
#include <mutex>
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

namespace internal {
/// The MLP's weights as Eigen matrices: inference without LibTorch's thread pool, whose start-up and hand-offs
/// cost milliseconds per call for a network this small (more when several streams call at once).
struct ProbeWeights {
  std::vector<Eigen::MatrixXf> weight;  // [out, in] per layer
  std::vector<Eigen::VectorXf> bias;
  static std::shared_ptr<const ProbeWeights> From(ProbeNetImpl& net);
  /// x [D, n] standardised -> [4, n].
  Eigen::MatrixXf Forward(const Eigen::MatrixXf& x) const;
};
}  // namespace internal

struct ProbeModel::Impl {
  ProbeModelInfo info;
  internal::ProbeNet net{nullptr};
  std::mutex weights_mutex;
  std::shared_ptr<const internal::ProbeWeights> weights;  // rebuilt when the net's StateVersion changes
  int64_t weights_version = -1;
};

namespace internal {
struct ProbeAccess {
  static ProbeModel::Impl& impl(ProbeModel& m) { return *m.impl_; }
};
}  // namespace internal

}  // namespace posewatch::learn
