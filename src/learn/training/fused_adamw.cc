// src/learn/training/fused_adamw.cc — see fused_adamw.h.
#include "learn/training/fused_adamw.h"

#include <ATen/Parallel.h>
#include <torch/types.h>
#include <torch/utils.h>

#include <cmath>
#include <memory>
#include <string>

namespace posewatch::learn::internal {
namespace {

// Elements per task of the parallel loop: below it a parameter (a BatchNorm's, a bias) is updated on the calling
// thread, where starting the pool would cost more than the update.
constexpr int64_t kGrain = 32768;

struct Coefficients {
  float decay;         // 1 - lr * weight_decay
  float beta1, one_minus_beta1;
  float beta2, one_minus_beta2;
  float sqrt_bias_correction2;
  float eps;
  float neg_step_size;  // -lr / bias_correction1
};

// One pass of AdamW over n elements, torch's operations in torch's order (adamw.cpp): p *= decay;
// m = m * beta1 + (1 - beta1) * g; v = v * beta2 + (1 - beta2) * g * g; p += -step * (m / (sqrt(v) / sqrt(bc2) +
// eps)). Compiled for AVX-512, AVX2 and the baseline, chosen at load time, so that one binary stays portable; the
// file is built with -fno-math-errno (src/learn/CMakeLists.txt), without which GCC does not vectorise the square
// root (v >= 0, so errno could never be set).
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("avx512f", "avx2", "default")))
#endif
void UpdateRange(const Coefficients& c, float* __restrict p, const float* __restrict g, float* __restrict m,
                 float* __restrict v, int64_t n) {
  for (int64_t i = 0; i < n; ++i) {
    const float gi = g[i];
    const float mi = m[i] * c.beta1 + c.one_minus_beta1 * gi;
    const float vi = v[i] * c.beta2 + c.one_minus_beta2 * gi * gi;
    m[i] = mi;
    v[i] = vi;
    const float denom = std::sqrt(vi) / c.sqrt_bias_correction2 + c.eps;
    p[i] = p[i] * c.decay + c.neg_step_size * (mi / denom);
  }
}

// Whether `t` holds the same elements in the same places as `p` (so that one flat index walks both).
bool SameLayout(const torch::Tensor& p, const torch::Tensor& t) {
  return t.scalar_type() == torch::kFloat32 && t.device().is_cpu() && !t.is_sparse() && t.sizes() == p.sizes() &&
         t.strides() == p.strides();
}

bool CanFuse(const torch::Tensor& p, const torch::Tensor& grad, const torch::Tensor& exp_avg,
             const torch::Tensor& exp_avg_sq) {
  return p.scalar_type() == torch::kFloat32 && p.device().is_cpu() && p.is_non_overlapping_and_dense() &&
         SameLayout(p, grad) && SameLayout(p, exp_avg) && SameLayout(p, exp_avg_sq);
}

}  // namespace

torch::Tensor FusedAdamW::step(LossClosure closure) {
  torch::NoGradGuard no_grad;
  torch::Tensor loss;
  if (closure != nullptr) {
    at::AutoGradMode enable_grad(true);
    loss = closure();
  }
  for (auto& group : param_groups()) {
    auto& options = static_cast<torch::optim::AdamWOptions&>(group.options());
    for (auto& p : group.params()) {
      if (!p.grad().defined()) continue;
      const torch::Tensor& grad = p.grad();
      TORCH_CHECK(!grad.is_sparse(), "AdamW does not support sparse gradients");
      // State keyed and initialised exactly as torch::optim::AdamW does, so that save/load see the same entries.
      const std::string key = c10::guts::to_string(p.unsafeGetTensorImpl());
      auto found = state().find(key);
      if (found == state().end()) {
        auto fresh = std::make_unique<torch::optim::AdamWParamState>();
        fresh->step(0);
        fresh->exp_avg(torch::zeros_like(p, torch::MemoryFormat::Preserve));
        fresh->exp_avg_sq(torch::zeros_like(p, torch::MemoryFormat::Preserve));
        if (options.amsgrad()) fresh->max_exp_avg_sq(torch::zeros_like(p, torch::MemoryFormat::Preserve));
        found = state().emplace(key, std::move(fresh)).first;
      }
      auto& s = static_cast<torch::optim::AdamWParamState&>(*found->second);
      // Moments read back from an archive may come in another memory layout than the parameter (a channels-last
      // weight's as contiguous): copied once into the parameter's, the single pass applies from then on.
      if (p.is_non_overlapping_and_dense()) {
        for (torch::Tensor* moment : {&s.exp_avg(), &s.exp_avg_sq()}) {
          if (moment->sizes() == p.sizes() && moment->strides() != p.strides()) {
            *moment = torch::empty_like(p, torch::MemoryFormat::Preserve).copy_(*moment);
          }
        }
      }
      torch::Tensor& exp_avg = s.exp_avg();
      torch::Tensor& exp_avg_sq = s.exp_avg_sq();
      s.step(s.step() + 1);
      const double beta1 = std::get<0>(options.betas());
      const double beta2 = std::get<1>(options.betas());
      const double bias_correction1 = 1.0 - std::pow(beta1, static_cast<double>(s.step()));
      const double bias_correction2 = 1.0 - std::pow(beta2, static_cast<double>(s.step()));
      const double step_size = options.lr() / bias_correction1;
      if (!options.amsgrad() && CanFuse(p, grad, exp_avg, exp_avg_sq)) {
        const Coefficients c{static_cast<float>(1.0 - options.lr() * options.weight_decay()),
                             static_cast<float>(beta1),
                             static_cast<float>(1.0 - beta1),
                             static_cast<float>(beta2),
                             static_cast<float>(1.0 - beta2),
                             static_cast<float>(std::sqrt(bias_correction2)),
                             static_cast<float>(options.eps()),
                             static_cast<float>(-step_size)};
        float* pp = p.data_ptr<float>();
        const float* gp = grad.data_ptr<float>();
        float* mp = exp_avg.data_ptr<float>();
        float* vp = exp_avg_sq.data_ptr<float>();
        at::parallel_for(0, p.numel(), kGrain, [&](int64_t begin, int64_t end) {
          UpdateRange(c, pp + begin, gp + begin, mp + begin, vp + begin, end - begin);
        });
        continue;
      }
      // torch::optim::AdamW::step's own operations, for what the single pass does not cover.
      if (options.weight_decay() != 0) p.mul_(1 - options.lr() * options.weight_decay());
      exp_avg.mul_(beta1).add_(grad, 1 - beta1);
      exp_avg_sq.mul_(beta2).addcmul_(grad, grad, 1 - beta2);
      torch::Tensor denom;
      if (options.amsgrad()) {
        torch::Tensor& max_exp_avg_sq = s.max_exp_avg_sq();
        torch::max_out(max_exp_avg_sq, exp_avg_sq, max_exp_avg_sq);
        denom = (max_exp_avg_sq.sqrt() / std::sqrt(bias_correction2)).add_(options.eps());
      } else {
        denom = (exp_avg_sq.sqrt() / std::sqrt(bias_correction2)).add_(options.eps());
      }
      p.addcdiv_(exp_avg, denom, -step_size);
    }
  }
  return loss;
}

}  // namespace posewatch::learn::internal
