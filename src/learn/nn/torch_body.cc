// src/learn/nn/torch_body.cc — the differentiable body model (see torch_body.h).
#include "learn/nn/torch_body.h"

#include <Eigen/Core>

namespace posewatch::learn::internal {
namespace {

torch::Tensor FromEigen(const geometry::MatrixXfR& m) {
  return torch::from_blob(const_cast<float*>(m.data()), {static_cast<int64_t>(m.rows()), static_cast<int64_t>(m.cols())},
                          torch::kFloat32)
      .clone();
}

}  // namespace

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

TorchBody::TorchBody(const body::BodyModel& model) {
  const body::BodyModelData& d = model.data();
  num_vertices_ = model.num_vertices();
  num_betas_ = model.num_betas();
  parents_ = d.parents;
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
  if (model.HasRegressor("h36m")) h36m_ = FromEigen(model.regressor("h36m"));
}

void TorchBody::To(const torch::Device& device) {
  v_template_ = v_template_.to(device);
  shapedirs_ = shapedirs_.to(device);
  if (posedirs_.defined()) posedirs_ = posedirs_.to(device);
  j_template_ = j_template_.to(device);
  j_shapedirs_ = j_shapedirs_.to(device);
  weights_ = weights_.to(device);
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
  std::vector<torch::Tensor> Rw(24), tw(24);
  for (int k = 0; k < 24; ++k) {
    const torch::Tensor Rk = rotmat.select(1, k);     // [n,3,3]
    const torch::Tensor Jk = J.select(1, k);          // [n,3]
    const int p = parents_[static_cast<size_t>(k)];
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
  const torch::Tensor A = torch::cat({R_all, t_skin.unsqueeze(-1)}, -1).reshape({n, 24, 12});
  // 7. Skinning: M_v = sum_k w_vk A_k, v' = M_v [v; 1].
  // Element-wise rather than V batched 3x3 products: one fused multiply-add pass over [n,V,3,3].
  const torch::Tensor M = torch::matmul(weights_, A).reshape({n, V, 3, 4});
  const torch::Tensor posed = (M.narrow(-1, 0, 3) * v.unsqueeze(-2)).sum(-1) + M.select(-1, 3);
  return {posed, t_all};
}

torch::Tensor TorchBody::RegressH36m(const torch::Tensor& vertices) const {
  return torch::matmul(h36m_, vertices);
}

}  // namespace posewatch::learn::internal
