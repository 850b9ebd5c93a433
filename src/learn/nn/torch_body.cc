// src/learn/nn/torch_body.cc — the differentiable body model (see torch_body.h).
#include "learn/nn/torch_body.h"

#include <ATen/Parallel.h>
#include <Eigen/Core>

#include <array>
#include <stdexcept>

namespace posewatch::learn::internal {
namespace {

torch::Tensor FromEigen(const geometry::MatrixXfR& m) {
  return torch::from_blob(const_cast<float*>(m.data()), {static_cast<int64_t>(m.rows()), static_cast<int64_t>(m.cols())},
                          torch::kFloat32)
      .clone();
}

void CheckSkinningInputs(const SkinningRows& rows, const torch::Tensor& A, const torch::Tensor& x) {
  const int64_t V = rows.offsets.defined() ? rows.offsets.numel() - 1 : -1;
  if (A.dim() != 3 || A.size(1) != rows.num_joints || A.size(2) != 12 || x.dim() != 3 || x.size(0) != A.size(0) ||
      x.size(1) != V || x.size(2) != 3) {
    throw std::invalid_argument("SparseSkinning: expected A [N," + std::to_string(rows.num_joints) + ",12] and x [N," +
                                std::to_string(V) + ",3], found A " + std::to_string(A.dim()) + "-D " +
                                std::to_string(A.numel()) + " values and x " + std::to_string(x.dim()) + "-D " +
                                std::to_string(x.numel()) + " values");
  }
  if (A.scalar_type() != torch::kFloat32 || x.scalar_type() != torch::kFloat32 || !A.device().is_cpu() ||
      !x.device().is_cpu()) {
    throw std::invalid_argument("SparseSkinning: expected float32 CPU tensors");
  }
}

// Row v's blended transform M = sum_k w_vk A_k (12 values) for one batch element's transforms `a` [J,12].
inline void BlendTransform(const int64_t* offsets, const int64_t* joints, const float* weights, const float* a,
                           int64_t v, float m[12]) {
  for (int q = 0; q < 12; ++q) m[q] = 0.f;
  for (int64_t z = offsets[v]; z < offsets[v + 1]; ++z) {
    const float w = weights[z];
    const float* ak = a + 12 * joints[z];
    for (int q = 0; q < 12; ++q) m[q] += w * ak[q];
  }
}

// One pass over the vertices forward, one backward; the blended transforms are recomputed in backward rather
// than kept (three or four non-zeros per vertex make that cheaper than storing [N,V,12]).
class SparseSkinningFunction : public torch::autograd::Function<SparseSkinningFunction> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& A_in,
                               const torch::Tensor& x_in, const torch::Tensor& offsets, const torch::Tensor& joints,
                               const torch::Tensor& weights) {
    const torch::Tensor A = A_in.contiguous();
    const torch::Tensor x = x_in.contiguous();
    const int64_t n = A.size(0), J = A.size(1), V = x.size(1);
    torch::Tensor posed = torch::empty({n, V, 3}, x.options());
    const int64_t* off = offsets.data_ptr<int64_t>();
    const int64_t* jt = joints.data_ptr<int64_t>();
    const float* wt = weights.data_ptr<float>();
    const float* a = A.data_ptr<float>();
    const float* xp = x.data_ptr<float>();
    float* out = posed.data_ptr<float>();
    at::parallel_for(0, n * V, 2048, [&](int64_t begin, int64_t end) {
      float m[12];
      int64_t b = begin / V, v = begin % V;  // stepped, not divided, per vertex
      for (int64_t i = begin; i < end; ++i) {
        BlendTransform(off, jt, wt, a + b * J * 12, v, m);
        const float* p = xp + 3 * i;
        for (int r = 0; r < 3; ++r) {
          out[3 * i + r] = m[4 * r] * p[0] + m[4 * r + 1] * p[1] + m[4 * r + 2] * p[2] + m[4 * r + 3];
        }
        if (++v == V) {
          v = 0;
          ++b;
        }
      }
    });
    ctx->save_for_backward({A, x, offsets, joints, weights});
    return posed;
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grads) {
    const auto saved = ctx->get_saved_variables();
    const torch::Tensor& A = saved[0];
    const torch::Tensor& x = saved[1];
    const int64_t* off = saved[2].data_ptr<int64_t>();
    const int64_t* jt = saved[3].data_ptr<int64_t>();
    const float* wt = saved[4].data_ptr<float>();
    const torch::Tensor g = grads[0].to(torch::kFloat32).contiguous();
    const int64_t n = A.size(0), J = A.size(1), V = x.size(1);
    const bool want_a = ctx->needs_input_grad(0), want_x = ctx->needs_input_grad(1);
    torch::Tensor grad_a = want_a ? torch::zeros_like(A) : torch::Tensor();
    torch::Tensor grad_x = want_x ? torch::empty_like(x) : torch::Tensor();
    const float* a = A.data_ptr<float>();
    const float* xp = x.data_ptr<float>();
    const float* gp = g.data_ptr<float>();
    float* ga = want_a ? grad_a.data_ptr<float>() : nullptr;
    float* gx = want_x ? grad_x.data_ptr<float>() : nullptr;
    // Parallel over the batch: each element's joint gradients are written by one thread only.
    at::parallel_for(0, n, 1, [&](int64_t begin, int64_t end) {
      float m[12];
      for (int64_t b = begin; b < end; ++b) {
        const float* ab = a + b * J * 12;
        float* gab = want_a ? ga + b * J * 12 : nullptr;
        for (int64_t v = 0; v < V; ++v) {
          const int64_t i = b * V + v;
          const float* p = xp + 3 * i;
          const float* gi = gp + 3 * i;
          if (want_x) {
            BlendTransform(off, jt, wt, ab, v, m);
            for (int c = 0; c < 3; ++c) gx[3 * i + c] = m[c] * gi[0] + m[4 + c] * gi[1] + m[8 + c] * gi[2];
          }
          if (want_a) {
            // dL/dM = g [x; 1]^T, spread to the joints by their weights.
            const float h[4] = {p[0], p[1], p[2], 1.f};
            float dm[12];
            for (int r = 0; r < 3; ++r)
              for (int c = 0; c < 4; ++c) dm[4 * r + c] = gi[r] * h[c];
            for (int64_t z = off[v]; z < off[v + 1]; ++z) {
              const float w = wt[z];
              float* gk = gab + 12 * jt[z];
              for (int q = 0; q < 12; ++q) gk[q] += w * dm[q];
            }
          }
        }
      }
    });
    return {grad_a, grad_x, torch::Tensor(), torch::Tensor(), torch::Tensor()};
  }
};

// The chain for one batch element: world rotations Rw [24,9], posed joints tw [24,3] and skinning transforms
// A [24,12] from local rotations R [24,9] and rest joints J [24,3] (row-major).
using Mat3 = Eigen::Matrix<float, 3, 3, Eigen::RowMajor>;
using Vec3 = Eigen::Vector3f;

void ChainForward(const int64_t* parents, const float* R, const float* J, float* Rw, float* tw, float* A) {
  for (int k = 0; k < 24; ++k) {
    const Eigen::Map<const Mat3> Rk(R + 9 * k);
    const Eigen::Map<const Vec3> Jk(J + 3 * k);
    Eigen::Map<Mat3> Rwk(Rw + 9 * k);
    Eigen::Map<Vec3> twk(tw + 3 * k);
    const int64_t p = parents[k];
    if (p < 0) {
      Rwk = Rk;
      twk = Jk;
    } else {
      const Eigen::Map<const Mat3> Rwp(Rw + 9 * p);
      Rwk = Rwp * Rk;
      twk = Rwp * (Jk - Eigen::Map<const Vec3>(J + 3 * p)) + Eigen::Map<const Vec3>(tw + 3 * p);
    }
    const Vec3 t_skin = twk - Rwk * Jk;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) A[12 * k + 4 * r + c] = Rwk(r, c);
      A[12 * k + 4 * r + 3] = t_skin(r);
    }
  }
}

// Forward and backward as plain loops over the 24 joints of each batch element: the chain's 3x3 products are far
// too small for one tensor operation each, whose dispatch and autograd bookkeeping would cost more than the
// arithmetic.
class KinematicChainFunction : public torch::autograd::Function<KinematicChainFunction> {
 public:
  static torch::autograd::variable_list forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& R_in,
                                                const torch::Tensor& J_in, const torch::Tensor& parents) {
    const torch::Tensor R = R_in.contiguous();
    const torch::Tensor J = J_in.contiguous();
    const int64_t n = R.size(0);
    torch::Tensor Rw = torch::empty({n, 24, 9}, R.options());
    torch::Tensor tw = torch::empty({n, 24, 3}, R.options());
    torch::Tensor A = torch::empty({n, 24, 12}, R.options());
    const int64_t* par = parents.data_ptr<int64_t>();
    const float* rp = R.data_ptr<float>();
    const float* jp = J.data_ptr<float>();
    float* rwp = Rw.data_ptr<float>();
    float* twp = tw.data_ptr<float>();
    float* ap = A.data_ptr<float>();
    at::parallel_for(0, n, 8, [&](int64_t begin, int64_t end) {
      for (int64_t b = begin; b < end; ++b) {
        ChainForward(par, rp + 216 * b, jp + 72 * b, rwp + 216 * b, twp + 72 * b, ap + 288 * b);
      }
    });
    ctx->save_for_backward({R, J, Rw, parents});
    return {A, tw};
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grads) {
    const auto saved = ctx->get_saved_variables();
    const torch::Tensor& R = saved[0];
    const torch::Tensor& J = saved[1];
    const torch::Tensor& Rw = saved[2];
    const int64_t* par = saved[3].data_ptr<int64_t>();
    const torch::Tensor gA = grads[0].to(torch::kFloat32).contiguous();
    const torch::Tensor gtw = grads[1].to(torch::kFloat32).contiguous();
    const int64_t n = R.size(0);
    torch::Tensor gR = torch::empty_like(R);
    torch::Tensor gJ = torch::zeros_like(J);
    const float* rp = R.data_ptr<float>();
    const float* jp = J.data_ptr<float>();
    const float* rwp = Rw.data_ptr<float>();
    const float* gap = gA.data_ptr<float>();
    const float* gtp = gtw.data_ptr<float>();
    float* grp = gR.data_ptr<float>();
    float* gjp = gJ.data_ptr<float>();
    at::parallel_for(0, n, 8, [&](int64_t begin, int64_t end) {
      std::array<Mat3, 24> gRw;
      std::array<Vec3, 24> gt;
      for (int64_t b = begin; b < end; ++b) {
        const float* Rb = rp + 216 * b;
        const float* Jb = jp + 72 * b;
        const float* Rwb = rwp + 216 * b;
        float* gRb = grp + 216 * b;
        float* gJb = gjp + 72 * b;
        // A_k = [Rw_k | tw_k - Rw_k J_k]: its gradient reaches Rw_k, tw_k and J_k directly.
        for (int k = 0; k < 24; ++k) {
          const float* g = gap + 288 * b + 12 * k;
          const Vec3 gs(g[3], g[7], g[11]);
          Mat3 gr;
          gr << g[0], g[1], g[2], g[4], g[5], g[6], g[8], g[9], g[10];
          const Eigen::Map<const Vec3> Jk(Jb + 3 * k);
          const Eigen::Map<const Mat3> Rwk(Rwb + 9 * k);
          gRw[static_cast<size_t>(k)] = gr - gs * Jk.transpose();
          gt[static_cast<size_t>(k)] = gs + Eigen::Map<const Vec3>(gtp + 72 * b + 3 * k);
          Eigen::Map<Vec3>(gJb + 3 * k) -= Rwk.transpose() * gs;
        }
        // Children before parents: a joint's gradients are complete once all its children are done.
        for (int k = 23; k >= 0; --k) {
          const size_t ks = static_cast<size_t>(k);
          const int64_t p = par[k];
          Eigen::Map<Mat3> gRk(gRb + 9 * k);
          if (p < 0) {
            gRk = gRw[ks];
            Eigen::Map<Vec3>(gJb + 3 * k) += gt[ks];
            continue;
          }
          const size_t ps = static_cast<size_t>(p);
          const Eigen::Map<const Mat3> Rk(Rb + 9 * k);
          const Eigen::Map<const Mat3> Rwp(Rwb + 9 * p);
          const Vec3 local = Eigen::Map<const Vec3>(Jb + 3 * k) - Eigen::Map<const Vec3>(Jb + 3 * p);
          // Rw_k = Rw_p R_k and tw_k = Rw_p (J_k - J_p) + tw_p.
          gRk = Rwp.transpose() * gRw[ks];
          gRw[ps] += gRw[ks] * Rk.transpose() + gt[ks] * local.transpose();
          const Vec3 g_local = Rwp.transpose() * gt[ks];
          Eigen::Map<Vec3>(gJb + 3 * k) += g_local;
          Eigen::Map<Vec3>(gJb + 3 * p) -= g_local;
          gt[ps] += gt[ks];
        }
      }
    });
    return {gR, gJ, torch::Tensor()};
  }
};

}  // namespace

ChainOutput KinematicChainByOps(const std::array<int, 24>& parents, const torch::Tensor& rotmat,
                                const torch::Tensor& J) {
  const int64_t n = rotmat.size(0);
  std::vector<torch::Tensor> Rw(24), tw(24);
  for (int k = 0; k < 24; ++k) {
    const torch::Tensor Rk = rotmat.select(1, k);  // [n,3,3]
    const torch::Tensor Jk = J.select(1, k);       // [n,3]
    const int p = parents[static_cast<size_t>(k)];
    if (p < 0) {
      Rw[k] = Rk;
      tw[k] = Jk;
    } else {
      const torch::Tensor local_t = Jk - J.select(1, p);
      Rw[k] = torch::matmul(Rw[p], Rk);
      tw[k] = torch::matmul(Rw[p], local_t.unsqueeze(-1)).squeeze(-1) + tw[p];
    }
  }
  const torch::Tensor R_all = torch::stack(Rw, 1);  // [n,24,3,3]
  const torch::Tensor t_all = torch::stack(tw, 1);  // [n,24,3]
  const torch::Tensor t_skin = t_all - torch::matmul(R_all, J.unsqueeze(-1)).squeeze(-1);
  return {torch::cat({R_all, t_skin.unsqueeze(-1)}, -1).reshape({n, 24, 12}), t_all};
}

ChainOutput KinematicChain(const std::array<int, 24>& parents, const torch::Tensor& rotmat, const torch::Tensor& J) {
  for (int k = 0; k < 24; ++k) {
    if (parents[static_cast<size_t>(k)] >= k) {
      throw std::invalid_argument("KinematicChain: joint " + std::to_string(k) + "'s parent " +
                                  std::to_string(parents[static_cast<size_t>(k)]) + " does not precede it");
    }
  }
  if (rotmat.dim() != 4 || rotmat.size(1) != 24 || rotmat.size(2) != 3 || rotmat.size(3) != 3 || J.dim() != 3 ||
      J.size(0) != rotmat.size(0) || J.size(1) != 24 || J.size(2) != 3) {
    throw std::invalid_argument("KinematicChain: expected rotations [N,24,3,3] and joints [N,24,3]");
  }
  if (rotmat.scalar_type() != torch::kFloat32 || J.scalar_type() != torch::kFloat32 || !rotmat.device().is_cpu() ||
      !J.device().is_cpu()) {
    throw std::invalid_argument("KinematicChain: expected float32 CPU tensors");
  }
  const torch::Tensor p = torch::tensor(std::vector<int64_t>(parents.begin(), parents.end()), torch::kInt64);
  const torch::autograd::variable_list out = KinematicChainFunction::apply(rotmat, J, p);
  return {out[0], out[1]};
}

SkinningRows CompressSkinningWeights(const torch::Tensor& weights) {
  if (weights.dim() != 2 || weights.scalar_type() != torch::kFloat32 || !weights.device().is_cpu()) {
    throw std::invalid_argument("CompressSkinningWeights: expected a 2-D float32 CPU tensor");
  }
  const torch::Tensor w = weights.contiguous();
  const int64_t V = w.size(0), J = w.size(1);
  const float* p = w.data_ptr<float>();
  std::vector<int64_t> offsets{0}, joints;
  std::vector<float> values;
  for (int64_t v = 0; v < V; ++v) {
    for (int64_t k = 0; k < J; ++k) {
      if (p[v * J + k] != 0.f) {
        joints.push_back(k);
        values.push_back(p[v * J + k]);
      }
    }
    offsets.push_back(static_cast<int64_t>(joints.size()));
  }
  SkinningRows rows;
  rows.num_joints = J;
  rows.offsets = torch::tensor(offsets, torch::kInt64);
  rows.joints = torch::tensor(joints, torch::kInt64);
  rows.weights = torch::tensor(values, torch::kFloat32);
  return rows;
}

torch::Tensor SparseSkinning(const SkinningRows& rows, const torch::Tensor& A, const torch::Tensor& x) {
  CheckSkinningInputs(rows, A, x);
  return SparseSkinningFunction::apply(A, x, rows.offsets, rows.joints, rows.weights);
}

torch::Tensor DenseSkinning(const torch::Tensor& weights, const torch::Tensor& A, const torch::Tensor& x) {
  const int64_t n = A.size(0), V = weights.size(0);
  // Element-wise rather than V batched 3x3 products: one fused multiply-add pass over [n,V,3,3].
  const torch::Tensor M = torch::matmul(weights, A).reshape({n, V, 3, 4});
  return (M.narrow(-1, 0, 3) * x.unsqueeze(-2)).sum(-1) + M.select(-1, 3);
}

torch::Tensor SixDToRotmat(const torch::Tensor& six) {
  auto sizes = six.sizes().vec();
  sizes.pop_back();
  const torch::Tensor x = six.reshape({-1, 2, 3});
  const torch::Tensor a1 = x.select(1, 0);
  const torch::Tensor a2 = x.select(1, 1);
  const torch::Tensor b1 = a1 / a1.norm(2, -1, true).clamp_min(1e-8);
  const torch::Tensor u2 = a2 - (b1 * a2).sum(-1, true) * b1;
  const torch::Tensor b2 = u2 / u2.norm(2, -1, true).clamp_min(1e-8);
  const torch::Tensor b3 = torch::cross(b1, b2, -1);
  torch::Tensor R = torch::stack({b1, b2, b3}, -1);  // columns
  sizes.push_back(3);
  sizes.push_back(3);
  return R.reshape(sizes);
}

torch::Tensor RotmatToSixD(const torch::Tensor& rotmat) {
  auto sizes = rotmat.sizes().vec();
  sizes.pop_back();
  sizes.back() = 6;
  // [..., 3, 3] -> columns 0 and 1 -> [..., 2, 3] -> [..., 6]
  return rotmat.narrow(-1, 0, 2).transpose(-1, -2).reshape(sizes);
}

TorchBody::TorchBody(const body::BodyModel& model, bool tensor_operations_only)
    : tensor_operations_only_(tensor_operations_only) {
  const body::BodyModelData& d = model.data();
  num_vertices_ = model.num_vertices();
  num_betas_ = model.num_betas();
  parents_ = d.parents;
  for (int k = 0; k < 24; ++k) parents_ordered_ = parents_ordered_ && parents_[static_cast<size_t>(k)] < k;
  v_template_ = FromEigen(d.v_template);
  shapedirs_ = FromEigen(d.shapedirs);
  if (!model.posedirs_are_zero() && d.posedirs.size() > 0) posedirs_ = FromEigen(d.posedirs).t().contiguous();
  // J = J_regressor (v_template + shapedirs beta) = J_template + J_shapedirs beta, precomputed in double.
  const Eigen::MatrixXd jr = d.j_regressor.cast<double>();
  const Eigen::MatrixXd vt = d.v_template.cast<double>();
  const Eigen::MatrixXd jt = jr * vt;  // [24,3]
  geometry::MatrixXfR jt_f = jt.cast<float>();
  j_template_ = FromEigen(jt_f);
  geometry::MatrixXfR js(72, num_betas_);
  for (int64_t b = 0; b < num_betas_; ++b) {
    Eigen::MatrixXd dir(num_vertices_, 3);
    for (int64_t v = 0; v < num_vertices_; ++v) {
      for (int c = 0; c < 3; ++c) dir(v, c) = d.shapedirs(3 * v + c, b);
    }
    const Eigen::MatrixXd jd = jr * dir;
    for (int k = 0; k < 24; ++k) {
      for (int c = 0; c < 3; ++c) js(3 * k + c, b) = static_cast<float>(jd(k, c));
    }
  }
  j_shapedirs_ = FromEigen(js);
  weights_ = FromEigen(d.weights);
  weight_rows_ = CompressSkinningWeights(weights_);
  if (model.HasRegressor("h36m")) h36m_ = FromEigen(model.regressor("h36m"));
}

void TorchBody::To(const torch::Device& device) {
  v_template_ = v_template_.to(device);
  shapedirs_ = shapedirs_.to(device);
  if (posedirs_.defined()) posedirs_ = posedirs_.to(device);
  j_template_ = j_template_.to(device);
  j_shapedirs_ = j_shapedirs_.to(device);
  weights_ = weights_.to(device);
  if (!device.is_cpu()) weight_rows_ = SkinningRows{};
  if (h36m_.defined()) h36m_ = h36m_.to(device);
}

TorchBodyOutput TorchBody::Forward(const torch::Tensor& rotmat, const torch::Tensor& betas) const {
  const int64_t n = rotmat.size(0);
  const int64_t V = num_vertices_;
  const int64_t nb = betas.defined() ? betas.size(1) : 0;
  // 1-2. Shaped template and joints.
  torch::Tensor v = v_template_.reshape({1, 3 * V}).expand({n, 3 * V});
  torch::Tensor J = j_template_.reshape({1, 72}).expand({n, 72});
  if (nb > 0) {
    v = v + torch::matmul(betas, shapedirs_.narrow(1, 0, nb).t());
    J = J + torch::matmul(betas, j_shapedirs_.narrow(1, 0, nb).t());
  }
  J = J.reshape({n, 24, 3});
  // 4. Pose blend shapes.
  if (posedirs_.defined()) {
    const torch::Tensor eye = torch::eye(3, rotmat.options());
    const torch::Tensor feat = (rotmat.narrow(1, 1, 23) - eye).reshape({n, 207});
    v = v + torch::matmul(feat, posedirs_);
  }
  v = v.reshape({n, V, 3});
  // 5-6. Kinematic chain: world rotations and joint positions, then A_k = [R_w | t_w - R_w J_k].
  const bool fused = !tensor_operations_only_ && parents_ordered_ && rotmat.device().is_cpu() &&
                     rotmat.scalar_type() == torch::kFloat32 && J.scalar_type() == torch::kFloat32;
  const ChainOutput chain = fused ? KinematicChain(parents_, rotmat, J) : KinematicChainByOps(parents_, rotmat, J);
  const torch::Tensor& A = chain.transforms;
  // 7. Skinning: M_v = sum_k w_vk A_k, v' = M_v [v; 1].
  const bool sparse = !tensor_operations_only_ && weight_rows_.offsets.defined() && A.device().is_cpu() &&
                      A.scalar_type() == torch::kFloat32 && v.scalar_type() == torch::kFloat32;
  const torch::Tensor posed = sparse ? SparseSkinning(weight_rows_, A, v) : DenseSkinning(weights_, A, v);
  return {posed, chain.joints};
}

torch::Tensor TorchBody::RegressH36m(const torch::Tensor& vertices) const {
  return torch::matmul(h36m_, vertices);
}

}  // namespace posewatch::learn::internal
