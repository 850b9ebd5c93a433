// src/learn/training/training_loop.cc — the trainers' shared machinery (training_loop.h).
#include "learn/training/training_loop.h"

#include <algorithm>
#include <cmath>

namespace posewatch::learn {

namespace internal {

EpochPlan PlanEpoch(int64_t n, int64_t batch_size, int64_t min_remainder) {
  EpochPlan plan;
  if (n <= 0 || batch_size <= 0) return plan;
  const int64_t full = n / batch_size;
  const int64_t remainder = n % batch_size;
  const bool keep_remainder = remainder >= std::max(kMinBatchForBatchNorm, min_remainder);
  plan.steps = full + (keep_remainder ? 1 : 0);
  plan.examples = full * batch_size + (keep_remainder ? remainder : 0);
  return plan;
}

double CosineDecay(double peak, double final_fraction, double t) {
  const double lo = peak * final_fraction;
  return lo + 0.5 * (peak - lo) * (1.0 + std::cos(M_PI * std::clamp(t, 0.0, 1.0)));
}

double CosineLearningRate(double peak, double final_fraction, int epoch, int epochs) {
  if (epochs <= 1) return peak;
  return CosineDecay(peak, final_fraction, static_cast<double>(epoch) / static_cast<double>(epochs - 1));
}

double WarmupCosineLearningRate(double peak, double final_fraction, double warmup_fraction, int64_t step,
                                int64_t total) {
  const int64_t warm = static_cast<int64_t>(std::llround(warmup_fraction * static_cast<double>(total)));
  if (step < warm) return peak * static_cast<double>(step + 1) / static_cast<double>(warm);
  const double t = total > warm ? static_cast<double>(step - warm) / static_cast<double>(total - warm) : 1.0;
  return CosineDecay(peak, final_fraction, t);
}

void SetLearningRate(torch::optim::Optimizer& optimizer, double learning_rate) {
  for (auto& group : optimizer.param_groups()) {
    static_cast<torch::optim::AdamWOptions&>(group.options()).lr(learning_rate);
  }
}

std::vector<int64_t> EvenlySpaced(const std::vector<int64_t>& indices, int64_t max_count) {
  if (max_count <= 0 || static_cast<int64_t>(indices.size()) <= max_count) return indices;
  std::vector<int64_t> out;
  const double step = static_cast<double>(indices.size()) / static_cast<double>(max_count);
  for (int64_t k = 0; k < max_count; ++k) out.push_back(indices[static_cast<size_t>(std::floor(k * step))]);
  return out;
}

double ClipGradientNorm(const std::vector<torch::Tensor>& parameters, double max_norm) {
  torch::NoGradGuard no_grad;
  double sum_sq = 0.0;
  for (const torch::Tensor& p : parameters) {
    if (!p.grad().defined()) continue;
    const double n = p.grad().norm().item<double>();
    sum_sq += n * n;
  }
  const double norm = std::sqrt(sum_sq);
  if (max_norm > 0.0 && norm > max_norm) {
    const double scale = max_norm / norm;
    for (const torch::Tensor& p : parameters) {
      if (p.grad().defined()) p.mutable_grad().mul_(scale);
    }
  }
  return norm;
}

std::string CheckpointHint(const std::string& checkpoint_path) {
  if (checkpoint_path.empty()) return " (no checkpoint path: progress is lost)";
  return "; checkpoint saved to " + checkpoint_path + ", rerun with --resume";
}

}  // namespace internal
}  // namespace posewatch::learn
