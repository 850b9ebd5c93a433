// src/learn/nn/torch_body.h — private: a differentiable copy of a body::BodyModel in LibTorch, and the 6-D rotation
// representation, for the estimator's training losses and its inference.
//
//   internal::TorchBody body(model);                                   // tensors copied once
//   torch::Tensor R = internal::SixDToRotmat(params6d);                // [N,24,6] -> [N,24,3,3]
//   internal::TorchBodyOutput out = body.Forward(R, betas);            // vertices [N,V,3], joints [N,24,3]
//   torch::Tensor j17 = body.RegressH36m(out.vertices);                // [N,17,3]
//
// Forward is linear blend skinning exactly as body::BodyModel::Forward (graphcmr-conventions.md §4): shaped
// template, joints from the precomputed linear form J = J_template + J_shapedirs * beta, pose blend shapes when
// the model has non-zero posedirs, the kinematic chain, skinning. It equals the C++ forward pass to float rounding
// (a test holds it to 1e-5 m). Gradients flow to rotations and betas.
//
// On the CPU in float32 the kinematic chain and the skinning are hand-written autograd nodes (elsewhere the same
// through tensor operations): the chain is 24 3x3 products per body, far below what one tensor operation each is
// worth, and skinning runs over the weights' non-zeros only (the built-in model keeps three influences per
// vertex, SMPL about four of 24), forward and backward each one pass over the vertices. Both forms give the same
// values and gradients to float rounding (tested); the hand-written ones make the body model a small part of an
// estimator training step (bench_learn BM_TorchBodyTrainingPass, BM_Skinning).
//
// Thread-safety: immutable after construction; Forward may run concurrently (autograd graphs are per call).
#pragma once

#include <torch/torch.h>

#include <array>

#include "posewatch/body/body_model.h"

namespace posewatch::learn::internal {

/// 6-D rotations [..., 6] = [first column; second column] (body/rotation.h SixDToMatrix's convention) ->
/// rotation matrices [..., 3, 3] by Gram–Schmidt; differentiable. A near-zero column is guarded by an epsilon.
torch::Tensor SixDToRotmat(const torch::Tensor& six);
/// Rotation matrices [..., 3, 3] -> 6-D [..., 6] (their first two columns).
torch::Tensor RotmatToSixD(const torch::Tensor& rotmat);

/// Skinning weights [V,J] in compressed rows: row v's non-zeros are joints[offsets[v] .. offsets[v+1]) with
/// their weights (int64 offsets [V+1] and joints [nnz], float32 weights [nnz]).
struct SkinningRows {
  torch::Tensor offsets;
  torch::Tensor joints;
  torch::Tensor weights;
  int64_t num_joints = 0;
};
/// Throws std::invalid_argument unless `weights` is a 2-D float32 CPU tensor.
SkinningRows CompressSkinningWeights(const torch::Tensor& weights);

/// Linear blend skinning: posed[n,v] = M [x; 1] with M = sum_k w_vk A[n,k], for per-joint transforms A [N,J,12]
/// (each a row-major 3x4 [R | t]) and rest vertices x [N,V,3]. Differentiable in A and x.
/// SparseSkinning wants float32 CPU tensors (std::invalid_argument otherwise); DenseSkinning takes any.
torch::Tensor SparseSkinning(const SkinningRows& rows, const torch::Tensor& A, const torch::Tensor& x);
torch::Tensor DenseSkinning(const torch::Tensor& weights, const torch::Tensor& A, const torch::Tensor& x);

/// The kinematic chain from local rotations [N,24,3,3] ([:,0] global) and rest joints [N,24,3]: the skinning
/// transforms A_k = [Rw_k | tw_k - Rw_k J_k] [N,24,12] (row-major 3x4) and the posed joints tw [N,24,3].
struct ChainOutput {
  torch::Tensor transforms;
  torch::Tensor joints;
};
/// KinematicChain runs on float32 CPU tensors as one autograd node with hand-written loops, and needs every
/// parent to precede its children (std::invalid_argument otherwise); KinematicChainByOps is the same through
/// tensor operations (any device or type). Same values and gradients to float rounding (tested).
ChainOutput KinematicChain(const std::array<int, 24>& parents, const torch::Tensor& rotmat, const torch::Tensor& J);
ChainOutput KinematicChainByOps(const std::array<int, 24>& parents, const torch::Tensor& rotmat,
                                const torch::Tensor& J);

struct TorchBodyOutput {
  torch::Tensor vertices;  ///< [N,V,3] m, model frame, no translation
  torch::Tensor joints;    ///< [N,24,3] kinematic joints
};

class TorchBody {
 public:
  /// Copies the model's arrays (float32, CPU). The model must have the "h36m" regressor for RegressH36m.
  /// `tensor_operations_only`: never the hand-written nodes (the reference the tests compare them with).
  explicit TorchBody(const body::BodyModel& model, bool tensor_operations_only = false);

  /// rotmat [N,24,3,3] local rotations ([:,0] global), betas [N,B'] with B' <= num_betas (missing ones 0).
  TorchBodyOutput Forward(const torch::Tensor& rotmat, const torch::Tensor& betas) const;
  /// H36M-17 joints [N,17,3] from vertices [N,V,3] with the model's "h36m" regressor (dense).
  torch::Tensor RegressH36m(const torch::Tensor& vertices) const;
  bool has_h36m() const { return h36m_.defined(); }
  int64_t num_vertices() const { return num_vertices_; }
  int64_t num_betas() const { return num_betas_; }
  /// Moves every tensor to `device`.
  void To(const torch::Device& device);

 private:
  int64_t num_vertices_ = 0;
  int64_t num_betas_ = 0;
  std::array<int, 24> parents_{};
  bool parents_ordered_ = true;  // every parent precedes its children (KinematicChain's condition)
  bool tensor_operations_only_ = false;
  torch::Tensor v_template_;   // [V,3]
  torch::Tensor shapedirs_;    // [V*3, B]
  torch::Tensor posedirs_;     // [207, V*3] (transposed) or undefined when zero
  torch::Tensor j_template_;   // [24,3]
  torch::Tensor j_shapedirs_;  // [72, B]
  torch::Tensor weights_;      // [V,24]
  SkinningRows weight_rows_;   // weights_'s non-zeros (CPU); undefined after To(non-CPU)
  torch::Tensor h36m_;         // [17,V] or undefined
};

}  // namespace posewatch::learn::internal
