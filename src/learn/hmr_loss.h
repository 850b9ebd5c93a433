// src/learn/hmr_loss.h — private: the estimator's weighted training loss on one batch (learn/hmr_training.h
// lists the terms).
#pragma once

#include <torch/torch.h>

#include "hmr_data.h"
#include "hmr_net.h"
#include "torch_body.h"

namespace posewatch::learn::internal {

struct HmrLoss {
  torch::Tensor total;    ///< the weighted sum (a scalar with a graph to the network's parameters)
  double mpjpe_mm = 0.0;  ///< mean pelvis-centred 17-joint error of the batch, mm
};

/// Forward pass of `net` on the batch and the weighted loss of its last regressor iteration.
HmrLoss ComputeHmrLoss(const HmrLossWeights& weights, HmrNetImpl& net, const TorchBody& body, const HmrBatch& batch);

}  // namespace posewatch::learn::internal
