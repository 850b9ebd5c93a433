#include "learn/nn/fast_encoder.h"

#include <stdexcept>

#include "learn/nn/atom_net.h"

namespace posewatch::learn::internal {

namespace nn = torch::nn;

FastEncoder::Conv FastEncoder::Fold(nn::Conv2dImpl& conv, nn::BatchNorm2dImpl& bn, bool bf16) {
  torch::NoGradGuard no_grad;
  const torch::Tensor scale = bn.weight / torch::sqrt(bn.running_var + bn.options.eps());
  const torch::Tensor w = (conv.weight * scale.view({-1, 1, 1, 1})).contiguous();
  Conv c;
  c.bias = (bn.bias - bn.running_mean * scale).contiguous();
  const auto& st = conv.options.stride();
  c.stride = {st->at(0), st->at(1)};
  c.padding = {w.size(2) / 2, w.size(3) / 2};  // every convolution of the ResNet pads by half its kernel
  c.weight = at::mkldnn_reorder_conv2d_weight(bf16 ? w.to_mkldnn(at::kBFloat16) : w.to_mkldnn(), c.padding, c.stride,
                                              {1, 1}, 1);
  return c;
}

std::shared_ptr<const FastEncoder> FastEncoder::Build(ResNetImpl& encoder, bool bf16) {
  if (!at::hasMKLDNN()) return nullptr;
  auto fast = std::shared_ptr<FastEncoder>(new FastEncoder());
  fast->bf16_ = bf16;
  fast->stem_ = Fold(*encoder.stem, *encoder.stem_bn, bf16);
  auto downsample = [bf16](nn::Sequential& ds, Block* b) {
    if (ds.is_empty()) return;
    auto conv = std::dynamic_pointer_cast<nn::Conv2dImpl>(ds->ptr(0));
    auto bn = std::dynamic_pointer_cast<nn::BatchNorm2dImpl>(ds->ptr(1));
    if (conv == nullptr || bn == nullptr) throw std::logic_error("FastEncoder: unexpected downsample layers");
    b->has_downsample = true;
    b->downsample = Fold(*conv, *bn, bf16);
  };
  for (nn::Sequential* layer : {&encoder.layer1, &encoder.layer2, &encoder.layer3, &encoder.layer4}) {
    for (const auto& m : (*layer)->children()) {
      Block b;
      if (auto basic = std::dynamic_pointer_cast<BasicBlockImpl>(m)) {
        b.convs = {Fold(*basic->conv1, *basic->bn1, bf16), Fold(*basic->conv2, *basic->bn2, bf16)};
        downsample(basic->downsample, &b);
      } else if (auto bottle = std::dynamic_pointer_cast<BottleneckImpl>(m)) {
        b.convs = {Fold(*bottle->conv1, *bottle->bn1, bf16), Fold(*bottle->conv2, *bottle->bn2, bf16),
                   Fold(*bottle->conv3, *bottle->bn3, bf16)};
        downsample(bottle->downsample, &b);
      } else {
        throw std::logic_error("FastEncoder: unexpected block type");
      }
      fast->blocks_.push_back(std::move(b));
    }
  }
  return fast;
}

torch::Tensor FastEncoder::Apply(const Conv& c, const torch::Tensor& x) const {
  return at::mkldnn_convolution(x, c.weight, c.bias, c.padding, c.stride, {1, 1}, 1);
}

torch::Tensor FastEncoder::forward(const torch::Tensor& input) const {
  torch::Tensor x = bf16_ ? input.contiguous().to_mkldnn(at::kBFloat16) : input.contiguous().to_mkldnn();
  x = at::relu(at::max_pool2d(Apply(stem_, x), /*kernel_size=*/3, /*stride=*/2, /*padding=*/1));  // as ResNet's
  for (const Block& b : blocks_) {
    const torch::Tensor identity = b.has_downsample ? Apply(b.downsample, x) : x;
    torch::Tensor y = x;
    for (size_t k = 0; k < b.convs.size(); ++k) {
      y = Apply(b.convs[k], y);
      if (k + 1 < b.convs.size()) y = at::relu(y);
    }
    x = at::relu(y + identity);
  }
  const torch::Tensor pooled = at::adaptive_avg_pool2d(x, {1, 1});
  return (bf16_ ? pooled.to_dense(at::kFloat) : pooled.to_dense()).flatten(1);
}

int64_t StateVersion(nn::Module& module) {
  int64_t v = 0;
  for (const auto& p : module.parameters()) v += static_cast<int64_t>(p._version());
  for (const auto& b : module.buffers()) v += static_cast<int64_t>(b._version());
  return v;
}

std::shared_ptr<const FastEncoder> FastEncoderCache::ForInference(ResNetImpl& encoder, bool bf16, bool training,
                                                                  const torch::Device& device) {
  return cache_.ForInference(encoder, bf16, training, device, [&] { return FastEncoder::Build(encoder, bf16); });
}

}  // namespace posewatch::learn::internal
