#include "learn/nn/atom_net.h"

#include "learn/distributed/process_group.h"
#include "learn/distributed/sync_batch_norm.h"
#include "learn/nn/autocast.h"
#include "learn/nn/json_fields.h"
#include "posewatch/base/file.h"
#include "posewatch/io/npy.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <stdexcept>

namespace posewatch::learn::internal {
namespace {

namespace nn = torch::nn;

nn::Conv2d Conv(int64_t in, int64_t out, int64_t kernel, int64_t stride, int64_t padding) {
  return nn::Conv2d(nn::Conv2dOptions(in, out, kernel).stride(stride).padding(padding).bias(false));
}

nn::Sequential Downsample(int64_t in, int64_t out, int64_t stride) {
  if (stride == 1 && in == out) return nn::Sequential(nullptr);
  return nn::Sequential(Conv(in, out, 1, stride, 0), nn::BatchNorm2d(out));
}

template <typename Block>
nn::Sequential MakeStage(int64_t* in_planes, int64_t planes, int blocks, int64_t stride) {
  nn::Sequential stage;
  for (int b = 0; b < blocks; ++b) {
    stage->push_back(Block(*in_planes, planes, b == 0 ? stride : 1));
    *in_planes = planes * Block::Impl::kExpansion;
  }
  return stage;
}

// Kaiming-normal (fan_out, ReLU) convolutions, unit BatchNorm, and the last BatchNorm of each residual branch set
// to zero so that every block starts as the identity: the usual recipe for training a ResNet from scratch.
void InitWeights(nn::Module& root) {
  torch::NoGradGuard no_grad;
  for (auto& m : root.modules(/*include_self=*/false)) {
    if (auto* conv = m->as<nn::Conv2d>()) {
      nn::init::kaiming_normal_(conv->weight, 0.0, torch::kFanOut, torch::kReLU);
    } else if (auto* bn = m->as<nn::BatchNorm2d>()) {
      nn::init::ones_(bn->weight);
      nn::init::zeros_(bn->bias);
    } else if (auto* bn1 = m->as<nn::BatchNorm1d>()) {
      nn::init::ones_(bn1->weight);
      nn::init::zeros_(bn1->bias);
    }
  }
  for (auto& m : root.modules(/*include_self=*/false)) {
    if (auto* basic = m->as<BasicBlock>()) nn::init::zeros_(basic->bn2->weight);
    if (auto* bottle = m->as<Bottleneck>()) nn::init::zeros_(bottle->bn3->weight);
  }
}

// A residual block's shortcut (1x1 convolution, BatchNorm), its BatchNorm through Normalize.
torch::Tensor Shortcut(nn::Sequential& downsample, const torch::Tensor& x) {
  torch::Tensor y = downsample->ptr(0)->as<nn::Conv2d>()->forward(x);
  return Normalize(*downsample->ptr(1)->as<nn::BatchNorm2d>(), y);
}

}  // namespace

BasicBlockImpl::BasicBlockImpl(int64_t in_planes, int64_t planes, int64_t stride) {
  conv1 = register_module("conv1", Conv(in_planes, planes, 3, stride, 1));
  bn1 = register_module("bn1", nn::BatchNorm2d(planes));
  conv2 = register_module("conv2", Conv(planes, planes, 3, 1, 1));
  bn2 = register_module("bn2", nn::BatchNorm2d(planes));
  downsample = Downsample(in_planes, planes * kExpansion, stride);
  if (downsample) register_module("downsample", downsample);
}

torch::Tensor BasicBlockImpl::forward(torch::Tensor x) {
  torch::Tensor identity = downsample ? Shortcut(downsample, x) : x;
  torch::Tensor y = torch::relu(Normalize(*bn1, conv1->forward(x)));
  y = Normalize(*bn2, conv2->forward(y));
  return torch::relu(y + identity);
}

BottleneckImpl::BottleneckImpl(int64_t in_planes, int64_t planes, int64_t stride) {
  conv1 = register_module("conv1", Conv(in_planes, planes, 1, 1, 0));
  bn1 = register_module("bn1", nn::BatchNorm2d(planes));
  conv2 = register_module("conv2", Conv(planes, planes, 3, stride, 1));
  bn2 = register_module("bn2", nn::BatchNorm2d(planes));
  conv3 = register_module("conv3", Conv(planes, planes * kExpansion, 1, 1, 0));
  bn3 = register_module("bn3", nn::BatchNorm2d(planes * kExpansion));
  downsample = Downsample(in_planes, planes * kExpansion, stride);
  if (downsample) register_module("downsample", downsample);
}

torch::Tensor BottleneckImpl::forward(torch::Tensor x) {
  torch::Tensor identity = downsample ? Shortcut(downsample, x) : x;
  torch::Tensor y = torch::relu(Normalize(*bn1, conv1->forward(x)));
  y = torch::relu(Normalize(*bn2, conv2->forward(y)));
  y = Normalize(*bn3, conv3->forward(y));
  return torch::relu(y + identity);
}

ResNetImpl::ResNetImpl(Backbone backbone, int64_t in_channels, int64_t w) {
  stem = register_module("stem", Conv(in_channels, w, 7, 2, 3));
  stem_bn = register_module("stem_bn", nn::BatchNorm2d(w));
  int64_t in_planes = w;
  switch (backbone) {
    case Backbone::kResNet18:
    case Backbone::kResNet34: {
      const bool deep = backbone == Backbone::kResNet34;
      layer1 = MakeStage<BasicBlock>(&in_planes, w, deep ? 3 : 2, 1);
      layer2 = MakeStage<BasicBlock>(&in_planes, 2 * w, deep ? 4 : 2, 2);
      layer3 = MakeStage<BasicBlock>(&in_planes, 4 * w, deep ? 6 : 2, 2);
      layer4 = MakeStage<BasicBlock>(&in_planes, 8 * w, deep ? 3 : 2, 2);
      break;
    }
    case Backbone::kResNet50:
      layer1 = MakeStage<Bottleneck>(&in_planes, w, 3, 1);
      layer2 = MakeStage<Bottleneck>(&in_planes, 2 * w, 4, 2);
      layer3 = MakeStage<Bottleneck>(&in_planes, 4 * w, 6, 2);
      layer4 = MakeStage<Bottleneck>(&in_planes, 8 * w, 3, 2);
      break;
  }
  register_module("layer1", layer1);
  register_module("layer2", layer2);
  register_module("layer3", layer3);
  register_module("layer4", layer4);
  feature_dim = in_planes;
}

torch::Tensor ResNetImpl::forward(torch::Tensor x) {
  // The stem pools before its ReLU: max commutes with a monotone function, so values and gradients are those of
  // ReLU-then-pool (tested), and the ReLU and its backward touch a quarter of the elements.
  x = torch::max_pool2d(Normalize(*stem_bn, stem->forward(x)), /*kernel_size=*/3, /*stride=*/2, /*padding=*/1);
  x = torch::relu(x);
  x = layer3->forward(layer2->forward(layer1->forward(x)));
  if (last_stage_nchw) x = x.contiguous();
  x = layer4->forward(x);
  return torch::adaptive_avg_pool2d(x, {1, 1}).flatten(1);
}

AtomNetImpl::AtomNetImpl(const AtomArchitecture& architecture) : arch(architecture) {
  encoder = register_module("encoder", ResNet(arch.backbone, arch.image_channels(), arch.base_width));
  const int64_t vector_dim = arch.use_joints ? kNumVectorInputs : 3;
  vector_bn = register_module("vector_bn", nn::BatchNorm1d(vector_dim));
  head = nn::Sequential();
  int64_t width = encoder->feature_dim + vector_dim;
  for (int h : arch.head_hidden) {
    head->push_back(nn::Linear(width, h));
    head->push_back(nn::ReLU());
    width = h;
  }
  head->push_back(nn::Linear(width, kNumTargets));
  register_module("head", head);
  InitWeights(*this);
}

torch::Tensor AtomNetImpl::forward(torch::Tensor images, torch::Tensor vector, const FastEncoder* fast) {
  // Grey: single-channel ImageNet statistics (mean 0.45, std 0.225); silhouette: {0,1} -> {-1,1}.
  torch::Tensor grey = (images.narrow(1, 0, 1) - 0.45) / 0.225;
  torch::Tensor x = grey;
  if (arch.use_mask) x = torch::cat({grey, images.narrow(1, 1, 1) * 2.0 - 1.0}, 1);
  torch::Tensor features;
  if (fast != nullptr) {
    features = fast->forward(x);
  } else {
    ScopedAutocast autocast(bf16);
    features = encoder->forward(x);
  }
  features = features.to(torch::kFloat32);  // the same tensor in fp32
  torch::Tensor v = arch.use_joints ? vector : vector.narrow(1, kNumJointValues, 3);
  v = Normalize(*vector_bn, v);
  return head->forward(torch::cat({features, v}, 1));
}

std::pair<torch::Tensor, torch::Tensor> CollateInputs(const std::vector<const PackedInput*>& inputs, int size,
                                                      int channels, const torch::Device& device) {
  const int64_t b = static_cast<int64_t>(inputs.size());
  const int64_t plane = static_cast<int64_t>(size) * size;
  torch::Tensor pixels = torch::empty({b, channels, size, size}, torch::kUInt8);
  torch::Tensor vector = torch::empty({b, kNumVectorInputs}, torch::kFloat32);
  uint8_t* pix = pixels.data_ptr<uint8_t>();
  float* vec = vector.data_ptr<float>();
  for (int64_t i = 0; i < b; ++i) {
    const PackedInput& in = *inputs[static_cast<size_t>(i)];
    if (in.size != size || in.channels != channels ||
        static_cast<int64_t>(in.pixels.size()) != plane * channels) {
      throw std::invalid_argument("batch item " + std::to_string(i) + ": packed input is " +
                                  std::to_string(in.channels) + "x" + std::to_string(in.size) + "x" +
                                  std::to_string(in.size) + ", expected " + std::to_string(channels) + "x" +
                                  std::to_string(size) + "x" + std::to_string(size));
    }
    std::copy(in.pixels.begin(), in.pixels.end(), pix + i * plane * channels);
    std::copy(in.vector.begin(), in.vector.end(), vec + i * kNumVectorInputs);
  }
  torch::Tensor images = pixels.to(torch::kFloat32).div_(255.0);
  if (device != torch::Device(torch::kCPU)) {
    images = images.to(device);
    vector = vector.to(device);
  }
  return {images, vector};
}

std::vector<torch::Tensor> SnapshotState(torch::nn::Module& module) {
  torch::NoGradGuard no_grad;
  std::vector<torch::Tensor> state;
  for (const auto& p : module.parameters()) state.push_back(p.detach().clone());
  for (const auto& b : module.buffers()) state.push_back(b.detach().clone());
  return state;
}

void RestoreState(torch::nn::Module& module, const std::vector<torch::Tensor>& state) {
  torch::NoGradGuard no_grad;
  size_t k = 0;
  auto params = module.parameters();
  auto buffers = module.buffers();
  if (state.size() != params.size() + buffers.size()) {
    throw std::logic_error("RestoreState: snapshot of a different module");
  }
  for (auto& p : params) p.copy_(state[k++]);
  for (auto& b : buffers) b.copy_(state[k++]);
}

base::Status SaveArchive(torch::nn::Module& module, const char* metadata_key, const std::string& metadata,
                         const std::string& path, const std::string& what) {
  POSEWATCH_ASSIGN_OR_RETURN(base::AtomicFile file, base::AtomicFile::Create(path));
  try {
    torch::serialize::OutputArchive archive;
    module.save(archive);
    archive.write(metadata_key, c10::IValue(metadata));
    archive.save_to(file.temp_path());
  } catch (const std::exception& e) {
    return TorchError(path + ": writing " + what, e);
  }
  return file.Commit();
}

base::StatusOr<std::string> LoadArchive(const std::string& path, const torch::Device& device, const char* metadata_key,
                                        const std::string& kind, torch::serialize::InputArchive* archive) {
  // LibTorch does not check the records' checksums, and its TorchScript parser crashes (SIGSEGV) on some corrupt
  // code records (the learn_models fuzz harness): check every record before LibTorch reads one.
  if (base::Status zip = io::VerifyZipArchive(path); !zip.ok()) {
    return base::DataLossError(zip.message() + " (not a whole LibTorch archive)");
  }
  try {
    archive->load_from(path, device);
  } catch (const std::exception& e) {
    return base::DataLossError(path + ": not a LibTorch archive (" + TorchError("", e).message() + ")");
  }
  c10::IValue meta;
  bool has_meta = false;
  try {
    has_meta = archive->try_read(metadata_key, meta) && meta.isString();
  } catch (const std::exception&) {
    has_meta = false;
  }
  if (!has_meta) return base::DataLossError(path + ": key '" + std::string(metadata_key) + "' missing: not " + kind);
  return meta.toStringRef();
}

base::Status TorchError(const std::string& context, const std::exception& e) {
  std::string what = e.what();
  // c10 messages carry a C++ backtrace after the first line; keep the first line.
  const size_t nl = what.find('\n');
  if (nl != std::string::npos) what = what.substr(0, nl);
  // A collective inside forward or backward (synchronised BatchNorm) lost its peers: not a bug of ours.
  if (dynamic_cast<const DistributedError*>(&e) != nullptr) return base::UnavailableError(context + ": " + what);
  return base::InternalError(context + ": LibTorch: " + what);
}

base::StatusOr<std::string> OpenCheckpoint(const std::string& path, const char* format, const std::string& kind,
                                           torch::serialize::InputArchive* archive) {
  std::string text;
  if (base::Status zip = io::VerifyZipArchive(path); !zip.ok()) {  // as in LoadArchive
    return base::DataLossError(zip.message() + " (not a whole checkpoint)");
  }
  try {
    archive->load_from(path);
    c10::IValue value;
    if (!archive->try_read("state", value) || !value.isString()) {
      return base::DataLossError(path + ": key 'state' missing: not " + kind);
    }
    text = value.toStringRef();
  } catch (const std::exception& e) {
    return base::DataLossError(path + ": not a readable checkpoint (" + TorchError("", e).message() + ")");
  }
  base::StatusOr<nlohmann::json> state = ParseRecord(text, path + ": checkpoint state");
  if (!state.ok()) return state.status();
  if (!state->is_object() || JsonStringOr(*state, "format", "") != format) {
    return base::DataLossError(path + ": key 'state.format': expected '" + std::string(format) + "', found " +
                               JsonFound(*state, "format"));
  }
  return text;
}

}  // namespace posewatch::learn::internal
