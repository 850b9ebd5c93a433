// src/learn/nn/atom_net.h — private: the LibTorch modules behind AtomModel (ResNet encoder + regression head).
//
// Included only by the learn module's .cc files (torch headers compile slowly; the public headers stay free of
// them). The ResNet follows He et al. 2016 / torchvision's layout (7x7 stem, max-pool, four stages, global
// average pooling) with a configurable number of input channels and no classifier.
#pragma once

#include <torch/torch.h>

#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "learn/nn/fast_encoder.h"
#include "posewatch/learn/atom_model.h"

namespace posewatch::learn::internal {

/// ResNet basic block (two 3x3 convolutions), used by ResNet-18/34.
struct BasicBlockImpl : torch::nn::Module {
  BasicBlockImpl(int64_t in_planes, int64_t planes, int64_t stride);
  torch::Tensor forward(torch::Tensor x);
  static constexpr int64_t kExpansion = 1;
  torch::nn::Conv2d conv1{nullptr}, conv2{nullptr};
  torch::nn::BatchNorm2d bn1{nullptr}, bn2{nullptr};
  torch::nn::Sequential downsample{nullptr};
};
TORCH_MODULE(BasicBlock);

/// ResNet bottleneck block (1x1, 3x3, 1x1; expansion 4), used by ResNet-50. Stride on the 3x3 (torchvision v1.5).
struct BottleneckImpl : torch::nn::Module {
  BottleneckImpl(int64_t in_planes, int64_t planes, int64_t stride);
  torch::Tensor forward(torch::Tensor x);
  static constexpr int64_t kExpansion = 4;
  torch::nn::Conv2d conv1{nullptr}, conv2{nullptr}, conv3{nullptr};
  torch::nn::BatchNorm2d bn1{nullptr}, bn2{nullptr}, bn3{nullptr};
  torch::nn::Sequential downsample{nullptr};
};
TORCH_MODULE(Bottleneck);

/// The encoder: [B, C, S, S] -> [B, feature_dim] (8 w for ResNet-18/34, 32 w for ResNet-50; w = base_width).
struct ResNetImpl : torch::nn::Module {
  ResNetImpl(Backbone backbone, int64_t in_channels, int64_t base_width = 64);
  torch::Tensor forward(torch::Tensor x);
  int64_t feature_dim = 0;
  torch::nn::Conv2d stem{nullptr};
  torch::nn::BatchNorm2d stem_bn{nullptr};
  torch::nn::Sequential layer1{nullptr}, layer2{nullptr}, layer3{nullptr}, layer4{nullptr};
  /// The activations enter the last stage in NCHW (its weights are NCHW then too): set with the layout of the
  /// other weights by SetConvolutionLayout (learn/nn/channels_last.h), which says why. Not part of the weights.
  bool last_stage_nchw = false;
};
TORCH_MODULE(ResNet);

/// The full ATOM network. forward(images [B,C,S,S] float in [0,1], vector [B,54] float) -> [B,4] standardised
/// losses. The grey channel is normalised with the single-channel ImageNet statistics and the silhouette
/// channel to [-1, 1] inside forward; the vector goes through a BatchNorm1d so joints (m) and camera share a scale.
struct AtomNetImpl : torch::nn::Module {
  explicit AtomNetImpl(const AtomArchitecture& architecture);
  /// With `fast` (eval mode, CPU only), the encoder part runs through it instead of `encoder`.
  torch::Tensor forward(torch::Tensor images, torch::Tensor vector, const FastEncoder* fast = nullptr);
  AtomArchitecture arch;
  /// Run the encoder under bf16 autocast (learn/precision.h); the head and the output stay float32. Not part of
  /// the weights or the file: the model's precision, set by its owner.
  bool bf16 = false;
  ResNet encoder{nullptr};
  torch::nn::BatchNorm1d vector_bn{nullptr};
  torch::nn::Sequential head{nullptr};
};
TORCH_MODULE(AtomNet);

}  // namespace posewatch::learn::internal

namespace posewatch::learn {

struct AtomModel::Impl {
  AtomModelInfo info;
  internal::AtomNet net{nullptr};
  torch::Device device{torch::kCPU};
  // The fast inference encoder for CPU, rebuilt when the weights change (after training steps).
  internal::FastEncoderCache fast;
};

namespace internal {

/// The trainer's access to the module inside an AtomModel.
struct AtomModelAccess {
  static AtomModel::Impl& impl(AtomModel& model) { return *model.impl_; }
  static const AtomModel::Impl& impl(const AtomModel& model) { return *model.impl_; }
};

/// Converts a batch of packed inputs to (images [B,C,S,S] float in [0,1], vector [B,54] float) on `device`.
/// Throws std::invalid_argument on a size or channel mismatch (callers turn it into a Status).
std::pair<torch::Tensor, torch::Tensor> CollateInputs(const std::vector<const PackedInput*>& inputs, int size,
                                                      int channels, const torch::Device& device);

/// Copies all parameters and buffers (deep, detached) / writes them back into a module of the same structure.
std::vector<torch::Tensor> SnapshotState(torch::nn::Module& module);
void RestoreState(torch::nn::Module& module, const std::vector<torch::Tensor>& state);

/// Turns a torch/c10 exception into kInternal with context.
base::Status TorchError(const std::string& context, const std::exception& e);

/// Writes `module`'s weights and the metadata string under `metadata_key` into one LibTorch archive, atomically
/// (temporary file, then rename). `what` names the object in errors ("the model", "the segmenter").
base::Status SaveArchive(torch::nn::Module& module, const char* metadata_key, const std::string& metadata,
                         const std::string& path, const std::string& what);

/// Opens a LibTorch archive written by SaveArchive and returns its metadata string. Errors: kDataLoss when the
/// file is not a LibTorch archive, or lacks `metadata_key` ("...: not <kind>", e.g. "not an ATOM model").
base::StatusOr<std::string> LoadArchive(const std::string& path, const torch::Device& device, const char* metadata_key,
                                        const std::string& kind, torch::serialize::InputArchive* archive);

/// Opens a trainer checkpoint: a LibTorch archive whose "state" entry is a JSON object text with "format" equal to
/// `format`. Returns that text; `archive` then holds the checkpoint's other entries. Errors: kDataLoss naming the
/// file — not a readable archive, no "state" ("not <kind>", e.g. "not an ATOM checkpoint"), another format.
base::StatusOr<std::string> OpenCheckpoint(const std::string& path, const char* format, const std::string& kind,
                                           torch::serialize::InputArchive* archive);

}  // namespace internal
}  // namespace posewatch::learn
