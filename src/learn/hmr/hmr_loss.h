// src/learn/hmr/hmr_loss.h — private: the estimator's weighted training loss on one batch (learn/hmr_training.h
// lists the terms).
#pragma once

#include <torch/torch.h>

#include "learn/hmr/hmr_data.h"
#include "learn/hmr/hmr_net.h"
#include "learn/nn/torch_body.h"

namespace posewatch::learn::internal {

struct HmrLoss {
  torch::Tensor total;    ///< the weighted sum (a scalar with a graph to the network's parameters)
  double mpjpe_mm = 0.0;  ///< mean pelvis-centred 17-joint error of the batch, mm
};

/// Forward pass of `net` on the batch and the weighted loss of its last regressor iteration. The 2D term is
/// normalised by the batch's visible-joint count, or, when `visible_joints_per_rank` >= 0 (distributed training:
/// the mean over the ranks of their counts), by that, so that the ranks' averaged gradient is the global batch's.
HmrLoss ComputeHmrLoss(const HmrLossWeights& weights, HmrNetImpl& net, const TorchBody& body, const HmrBatch& batch,
                       double visible_joints_per_rank = -1.0);

}  // namespace posewatch::learn::internal
