// Tests of the single-pass AdamW every trainer uses (src/learn/training/fused_adamw.h): the same trajectory as
// torch::optim::AdamW, the same state and archive, and one result for any number of threads.
#include "learn/training/fused_adamw.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <sstream>
#include <vector>

namespace posewatch::learn {
namespace {

// Parameters of the shapes and layouts the networks have: a channels-last convolution weight (the bf16 trainers
// store them so), a matrix larger than one parallel task, a small bias, and a tensor viewed out of a larger one
// (not dense: the single pass must not take it).
std::vector<torch::Tensor> MakeParameters(uint64_t seed) {
  torch::manual_seed(seed);
  std::vector<torch::Tensor> p;
  p.push_back(torch::randn({64, 32, 3, 3}).contiguous(torch::MemoryFormat::ChannelsLast));
  p.push_back(torch::randn({300, 700}));
  p.push_back(torch::randn({17}));
  p.push_back(torch::randn({40, 30}).narrow(1, 5, 20));
  for (torch::Tensor& t : p) t.set_requires_grad(true);
  return p;
}

std::vector<torch::Tensor> Clone(const std::vector<torch::Tensor>& ps) {
  std::vector<torch::Tensor> out;
  for (const torch::Tensor& p : ps) {
    torch::Tensor c = p.detach().clone(torch::MemoryFormat::Preserve);
    if (!p.is_non_overlapping_and_dense()) c = torch::empty({40, 30}).narrow(1, 5, 20).copy_(p.detach());
    c.set_requires_grad(true);
    out.push_back(c);
  }
  return out;
}

// The same pseudo-random gradients, step by step, for any copy of the parameters.
void SetGradients(std::vector<torch::Tensor>& ps, int step) {
  torch::manual_seed(1000 + static_cast<uint64_t>(step));
  for (torch::Tensor& p : ps) {
    torch::Tensor g = torch::empty_like(p, torch::MemoryFormat::Preserve);
    g.copy_(torch::randn(p.sizes()) * (1.0 + step));
    p.mutable_grad() = g;
  }
}

// The largest |a - b| over the parameters in units of 1e-5 |b| + 1e-6 (allclose's rule at ten float ulps of a
// parameter of order 1, for rounding differences compounded over the steps): <= 1 is agreement to rounding.
double RoundingUnits(const std::vector<torch::Tensor>& a, const std::vector<torch::Tensor>& b) {
  double worst = 0.0;
  for (size_t i = 0; i < a.size(); ++i) {
    const torch::Tensor d = (a[i] - b[i]).abs() / (b[i].abs() * 1e-5 + 1e-6);
    worst = std::max(worst, d.max().item<double>());
  }
  return worst;
}

torch::optim::AdamWOptions Options(bool amsgrad = false) {
  return torch::optim::AdamWOptions(1e-2).weight_decay(0.05).betas({0.85, 0.99}).eps(1e-7).amsgrad(amsgrad);
}

TEST(FusedAdamW, FollowsTorchAdamWOverManySteps) {
  std::vector<torch::Tensor> fused_p = MakeParameters(3);
  std::vector<torch::Tensor> torch_p = Clone(fused_p);
  internal::FusedAdamW fused(fused_p, Options());
  torch::optim::AdamW reference(torch_p, Options());
  for (int step = 0; step < 20; ++step) {
    SetGradients(fused_p, step);
    SetGradients(torch_p, step);
    fused.step();
    reference.step();
  }
  EXPECT_LE(RoundingUnits(fused_p, torch_p), 1.0) << "the same update to float rounding";
  EXPECT_GT(RoundingUnits(fused_p, MakeParameters(3)), 1e3) << "and the parameters did move";
  EXPECT_TRUE(fused_p[0].is_contiguous(torch::MemoryFormat::ChannelsLast)) << "layouts are kept";
}

TEST(FusedAdamW, TakesTorchsOperationsForAmsgradExactly) {
  std::vector<torch::Tensor> fused_p = MakeParameters(4);
  std::vector<torch::Tensor> torch_p = Clone(fused_p);
  internal::FusedAdamW fused(fused_p, Options(true));
  torch::optim::AdamW reference(torch_p, Options(true));
  for (int step = 0; step < 5; ++step) {
    SetGradients(fused_p, step);
    SetGradients(torch_p, step);
    fused.step();
    reference.step();
  }
  for (size_t i = 0; i < fused_p.size(); ++i) EXPECT_TRUE(torch::equal(fused_p[i], torch_p[i])) << i;
}

TEST(FusedAdamW, SkipsParametersWithoutAGradient) {
  std::vector<torch::Tensor> p = MakeParameters(5);
  const torch::Tensor before = p[1].detach().clone();
  internal::FusedAdamW fused(p, Options());
  SetGradients(p, 0);
  p[1].mutable_grad() = torch::Tensor();
  fused.step();
  EXPECT_TRUE(torch::equal(p[1], before));
  EXPECT_EQ(fused.state().size(), 3U) << "no state for a parameter that never had a gradient";
}

TEST(FusedAdamW, GivesOneResultForAnyNumberOfThreads) {
  const int threads = at::get_num_threads();
  std::vector<std::vector<torch::Tensor>> results;
  for (int n : {1, 2, 3}) {
    at::set_num_threads(n);
    std::vector<torch::Tensor> p = MakeParameters(6);
    internal::FusedAdamW fused(p, Options());
    for (int step = 0; step < 4; ++step) {
      SetGradients(p, step);
      fused.step();
    }
    results.push_back(p);
  }
  at::set_num_threads(threads);
  for (size_t r = 1; r < results.size(); ++r) {
    for (size_t i = 0; i < results[0].size(); ++i) EXPECT_TRUE(torch::equal(results[r][i], results[0][i])) << r << " " << i;
  }
}

TEST(FusedAdamW, ResumesFromAnArchiveOfEitherOptimizer) {
  // Three steps, the state archived, then two more: from the archive, a fresh FusedAdamW continues bit for bit,
  // and torch's AdamW reads the same archive and continues to float rounding.
  std::vector<torch::Tensor> p = MakeParameters(7);
  internal::FusedAdamW fused(p, Options());
  for (int step = 0; step < 3; ++step) {
    SetGradients(p, step);
    fused.step();
  }
  std::stringstream archive;
  {
    torch::serialize::OutputArchive out;
    fused.save(out);
    out.save_to(archive);
  }
  std::vector<torch::Tensor> resumed = Clone(p);
  std::vector<torch::Tensor> by_torch = Clone(p);
  internal::FusedAdamW fused_again(resumed, Options());
  torch::optim::AdamW torch_again(by_torch, Options());
  for (torch::optim::Optimizer* o : {static_cast<torch::optim::Optimizer*>(&fused_again),
                                     static_cast<torch::optim::Optimizer*>(&torch_again)}) {
    archive.seekg(0);
    torch::serialize::InputArchive in;
    in.load_from(archive);
    o->load(in);
  }
  for (int step = 3; step < 5; ++step) {
    SetGradients(p, step);
    SetGradients(resumed, step);
    SetGradients(by_torch, step);
    fused.step();
    fused_again.step();
    torch_again.step();
  }
  for (size_t i = 0; i < p.size(); ++i) EXPECT_TRUE(torch::equal(resumed[i], p[i])) << i;
  EXPECT_LE(RoundingUnits(by_torch, p), 1.0);
}

}  // namespace
}  // namespace posewatch::learn
