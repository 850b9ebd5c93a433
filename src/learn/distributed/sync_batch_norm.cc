// src/learn/distributed/sync_batch_norm.cc — see sync_batch_norm.h. The forward combines each rank's per-channel
// count, sum and sum of squares (in double) into the global mean and biased variance; the backward is BatchNorm's
//   dx = (dy − mean(dy) − x̂ · mean(dy · x̂)) · invstd · γ
// with both means over the global batch (one all-reduce of the two per-channel sums).
#include "learn/distributed/sync_batch_norm.h"

#include <string>
#include <vector>

#include "learn/distributed/process_group.h"

namespace posewatch::learn::internal {
namespace {

thread_local Communicator* g_sync = nullptr;

// Dimensions reduced per channel: all but 1.
std::vector<int64_t> ReduceDims(const torch::Tensor& x) {
  std::vector<int64_t> d{0};
  for (int64_t k = 2; k < x.dim(); ++k) d.push_back(k);
  return d;
}

// [C] -> [1, C, 1, ...] to broadcast against x.
torch::Tensor PerChannel(const torch::Tensor& v, const torch::Tensor& x) {
  std::vector<int64_t> shape(static_cast<size_t>(x.dim()), 1);
  shape[1] = v.size(0);
  return v.view(shape);
}

void SumOrThrow(Communicator* comm, std::vector<torch::Tensor>& t, const char* what) {
  const base::Status s = comm->AllReduceSum(t, what);
  if (!s.ok()) throw DistributedError(s.message());
}

struct GlobalStats {
  torch::Tensor mean, var;  // float [C]; var biased
  double count = 0.0;       // examples · spatial positions over every rank
};

GlobalStats ComputeGlobalStats(Communicator* comm, const torch::Tensor& x) {
  torch::NoGradGuard no_grad;
  const std::vector<int64_t> dims = ReduceDims(x);
  const double n = static_cast<double>(x.numel() / x.size(1));
  auto [var, mean] = torch::var_mean(x.detach(), dims, /*unbiased=*/false);
  const torch::Tensor m = mean.to(torch::kFloat64);
  const torch::Tensor s1 = m * n;
  const torch::Tensor s2 = (var.to(torch::kFloat64) + m * m) * n;
  std::vector<torch::Tensor> t{s1, s2, torch::full({1}, n, torch::kFloat64)};
  SumOrThrow(comm, t, "synchronising BatchNorm statistics");
  GlobalStats g;
  g.count = t[2].item<double>();
  const torch::Tensor gm = t[0] / g.count;
  g.mean = gm.to(x.scalar_type());
  g.var = (t[1] / g.count - gm * gm).clamp_min(0.0).to(x.scalar_type());
  return g;
}

class SyncBatchNormFunction : public torch::autograd::Function<SyncBatchNormFunction> {
 public:
  // x [N, C, ...]; weight/bias [C] (undefined without affine); mean/invstd [C], constants of the autograd graph
  // (their dependence on x is in backward's formula).
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& x,
                               const torch::Tensor& weight, const torch::Tensor& bias, const torch::Tensor& mean,
                               const torch::Tensor& invstd, Communicator* comm, double count) {
    const torch::Tensor xhat = (x - PerChannel(mean, x)) * PerChannel(invstd, x);
    torch::Tensor y = xhat;
    if (weight.defined()) y = y * PerChannel(weight, x) + PerChannel(bias, x);
    ctx->save_for_backward({xhat, weight, invstd});
    ctx->saved_data["comm"] = reinterpret_cast<int64_t>(comm);
    ctx->saved_data["count"] = count;
    return y;
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grads) {
    const auto saved = ctx->get_saved_variables();
    const torch::Tensor& xhat = saved[0];
    const torch::Tensor& weight = saved[1];
    const torch::Tensor& invstd = saved[2];
    auto* comm = reinterpret_cast<Communicator*>(ctx->saved_data["comm"].toInt());
    const double count = ctx->saved_data["count"].toDouble();
    const torch::Tensor dy = grads[0];
    const std::vector<int64_t> dims = ReduceDims(dy);
    const torch::Tensor sum_dy = dy.sum(dims);
    const torch::Tensor sum_dy_xhat = (dy * xhat).sum(dims);
    torch::Tensor grad_weight, grad_bias;
    if (weight.defined()) {
      grad_weight = sum_dy_xhat.clone();  // this rank's share; GradientAverager averages it
      grad_bias = sum_dy.clone();
    }
    std::vector<torch::Tensor> t{sum_dy.to(torch::kFloat64), sum_dy_xhat.to(torch::kFloat64)};
    SumOrThrow(comm, t, "synchronising BatchNorm gradients");
    const torch::Tensor mean_dy = (t[0] / count).to(dy.scalar_type());
    const torch::Tensor mean_dy_xhat = (t[1] / count).to(dy.scalar_type());
    torch::Tensor scale = invstd;
    if (weight.defined()) scale = scale * weight;
    const torch::Tensor dx =
        (dy - PerChannel(mean_dy, dy) - xhat * PerChannel(mean_dy_xhat, dy)) * PerChannel(scale, dy);
    return {dx, grad_weight, grad_bias, torch::Tensor(), torch::Tensor(), torch::Tensor(), torch::Tensor()};
  }
};

template <typename Impl>
torch::Tensor NormalizeImpl(Impl& bn, const torch::Tensor& x_in) {
  Communicator* comm = g_sync;
  if (comm == nullptr || !bn.is_training()) return bn.forward(x_in);
  // Under bf16 autocast the activations arrive in bfloat16: the synchronised statistics and their gradient sums
  // are float32 arithmetic, as BatchNorm's own kernel does (the next convolution casts back).
  const torch::Tensor x = x_in.scalar_type() == torch::kBFloat16 ? x_in.to(torch::kFloat32) : x_in;
  const auto& o = bn.options;
  const GlobalStats g = ComputeGlobalStats(comm, x);
  if (o.track_running_stats() && bn.running_mean.defined()) {
    torch::NoGradGuard no_grad;
    bn.num_batches_tracked.add_(1);
    // momentum unset = the cumulative average, as torch's BatchNorm.
    const double momentum = o.momentum().has_value() ? *o.momentum()
                                                     : 1.0 / static_cast<double>(bn.num_batches_tracked.template item<int64_t>());
    const double unbias = g.count > 1.0 ? g.count / (g.count - 1.0) : 1.0;
    bn.running_mean.mul_(1.0 - momentum).add_(g.mean, momentum);
    bn.running_var.mul_(1.0 - momentum).add_(g.var * unbias, momentum);
  }
  const torch::Tensor invstd = torch::rsqrt(g.var + o.eps());
  const torch::Tensor weight = o.affine() ? bn.weight : torch::Tensor();
  const torch::Tensor bias = o.affine() ? bn.bias : torch::Tensor();
  return SyncBatchNormFunction::apply(x, weight, bias, g.mean, invstd, comm, g.count);
}

}  // namespace

ScopedSyncBatchNorm::ScopedSyncBatchNorm(Communicator* comm) : previous_(g_sync) { g_sync = comm; }
ScopedSyncBatchNorm::~ScopedSyncBatchNorm() { g_sync = previous_; }

torch::Tensor Normalize(torch::nn::BatchNorm1dImpl& bn, const torch::Tensor& x) { return NormalizeImpl(bn, x); }
torch::Tensor Normalize(torch::nn::BatchNorm2dImpl& bn, const torch::Tensor& x) { return NormalizeImpl(bn, x); }

}  // namespace posewatch::learn::internal
