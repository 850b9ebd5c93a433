// src/learn/hmr/hmr_loss.cc — the estimator's training loss (see hmr_loss.h).
#include "learn/hmr/hmr_loss.h"

#include <algorithm>

namespace posewatch::learn::internal {

HmrLoss ComputeHmrLoss(const HmrLossWeights& w, internal::HmrNetImpl& net, const internal::TorchBody& body,
                     const internal::HmrBatch& b, double visible_joints_per_rank) {
  const int64_t B = b.images.size(0);
  const int nb = net.arch.num_betas;
  const torch::Tensor x = internal::ImagesToFloat(b.images, torch::Device(torch::kCPU));
  const torch::Tensor p = net.forward(x).back();
  const torch::Tensor R = internal::SixDToRotmat(p.narrow(1, 0, internal::kRot6dSize).reshape({B, 24, 6}));
  const torch::Tensor betas = p.narrow(1, internal::kRot6dSize, nb);
  const torch::Tensor cam = p.narrow(1, internal::kRot6dSize + nb, 3);
  const internal::TorchBodyOutput out = body.Forward(R, betas);
  const torch::Tensor j17 = body.RegressH36m(out.vertices);
  const torch::Tensor j17c = j17 - j17.narrow(1, 0, 1);
  const torch::Tensor per_joint = (j17c - b.joints3d).norm(2, -1);
  torch::Tensor total = w.joints3d * per_joint.mean();
  // 2D: u = s (X + t) against the GT joints in the box's normalised crop coordinates.
  const torch::Tensor proj =
      cam.narrow(1, 0, 1).unsqueeze(-1) * (j17.narrow(2, 0, 2) + cam.narrow(1, 1, 2).unsqueeze(1));
  const torch::Tensor conf = b.joints2d.narrow(2, 2, 1);
  const torch::Tensor err2d = (conf * (proj - b.joints2d.narrow(2, 0, 2)).abs()).sum();
  const torch::Tensor l2d = visible_joints_per_rank < 0.0 ? err2d / (2.0 * conf.sum()).clamp_min(1.0)
                                                          : err2d / std::max(1.0, 2.0 * visible_joints_per_rank);
  total = total + w.joints2d * l2d;
  if (w.vertices > 0.0) {
    torch::Tensor gt_vertices;
    {
      torch::NoGradGuard no_grad;
      gt_vertices = body.Forward(b.rotmat, b.betas).vertices;
    }
    total = total + w.vertices * (out.vertices - gt_vertices).abs().mean();
  }
  total = total + w.rotations * (R - b.rotmat).pow(2).mean();
  total = total + w.betas * (betas - b.betas).pow(2).mean();
  total = total + w.camera * (cam - b.camera).pow(2).mean();
  HmrLoss l;
  l.total = total;
  l.mpjpe_mm = 1000.0 * per_joint.mean().item<double>();
  return l;
}

}  // namespace posewatch::learn::internal
