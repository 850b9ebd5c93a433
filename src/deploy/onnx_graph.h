// src/deploy/onnx_graph.h — private: a small builder of ONNX graphs from LibTorch weights, and the layers the
// posewatch networks are made of (folded convolution, ResNet encoder, linear layers, 6-D rotations).
//
// Every value gets a unique name from a hint; initialisers are float32 (or int64 for shapes and slice bounds).
// The builder writes the opset-11 forms of the operators that OpenCV 4.6's ONNX importer reads: Slice with its
// bounds as initialisers, Gemm with transB, Resize with constant scales; no Clip with inputs (OpenCV reads only
// the attribute form), no dynamic shapes.
#pragma once

#include <onnx/onnx_pb.h>
#include <torch/torch.h>

#include <cstdint>
#include <string>
#include <vector>

namespace posewatch::learn::internal {
struct ResNetImpl;
}

namespace posewatch::deploy::internal {

/// One node attribute.
struct Attr {
  std::string name;
  enum Type { kInt, kInts, kFloat, kString } type = kInt;
  int64_t i = 0;
  std::vector<int64_t> ints;
  float f = 0.f;
  std::string s;
  static Attr Int(std::string name, int64_t v) { Attr a; a.name = std::move(name); a.type = kInt; a.i = v; return a; }
  static Attr Ints(std::string name, std::vector<int64_t> v) {
    Attr a; a.name = std::move(name); a.type = kInts; a.ints = std::move(v); return a;
  }
  static Attr Float(std::string name, float v) { Attr a; a.name = std::move(name); a.type = kFloat; a.f = v; return a; }
  static Attr String(std::string name, std::string v) {
    Attr a; a.name = std::move(name); a.type = kString; a.s = std::move(v); return a;
  }
};

class GraphBuilder {
 public:
  explicit GraphBuilder(::onnx::GraphProto* graph) : graph_(graph) {}

  /// A graph input / output, float32 of a fixed shape. Output(name, ...) renames `value` through an Identity.
  void Input(const std::string& name, const std::vector<int64_t>& shape);
  void Output(const std::string& name, const std::string& value, const std::vector<int64_t>& shape);

  /// Float32 initialiser holding `t` (any shape; copied contiguous, on the CPU). Returns its name.
  std::string Constant(const std::string& hint, const torch::Tensor& t);
  std::string Constant(const std::string& hint, const std::vector<float>& values, const std::vector<int64_t>& shape);
  /// Int64 1-D initialiser.
  std::string Int64s(const std::string& hint, const std::vector<int64_t>& values);

  /// A node with one output; returns the output's name.
  std::string Op(const std::string& type, const std::vector<std::string>& inputs, const std::vector<Attr>& attrs = {},
                 const std::string& hint = "");

  // Layers.
  /// Conv with bias, square kernel from the weight, padding = kernel / 2 (every posewatch convolution).
  std::string Conv(const std::string& x, const torch::Tensor& weight, const torch::Tensor& bias, int64_t stride,
                   const std::string& hint);
  /// y = x W^T + b (torch's Linear layout, W [out, in]).
  std::string Linear(const std::string& x, const torch::Tensor& weight, const torch::Tensor& bias,
                     const std::string& hint);
  std::string Relu(const std::string& x) { return Op("Relu", {x}); }
  /// x[:, start:end] along `axis`.
  std::string Slice(const std::string& x, int64_t start, int64_t end, int64_t axis);
  /// (x - mean) / stddev with constants shaped for broadcasting (e.g. [1, C, 1, 1]).
  std::string Standardise(const std::string& x, const torch::Tensor& mean, const torch::Tensor& stddev,
                          const std::string& hint);
  /// The ResNet encoder in eval mode (each BatchNorm folded into its convolution): [1, C, S, S] -> [1, D].
  std::string ResNet(const std::string& x, learn::internal::ResNetImpl& encoder);
  /// 6-D rotations [1, 24 * 6] (the first two columns of each matrix, as posewatch-hmr regresses them) -> rotation
  /// matrices [1, 24, 3, 3] by Gram-Schmidt, as learn::internal::SixDToRotmat.
  std::string SixDToRotmat(const std::string& six);

  int64_t parameters() const { return parameters_; }

 private:
  std::string Name(const std::string& hint);
  ::onnx::GraphProto* graph_;
  int64_t counter_ = 0;
  int64_t parameters_ = 0;
};

/// The convolution's weight and bias with the eval-mode BatchNorm after it folded in (float32, CPU, contiguous).
std::pair<torch::Tensor, torch::Tensor> FoldConvBatchNorm(torch::nn::Conv2dImpl& conv, torch::nn::BatchNorm2dImpl& bn);

}  // namespace posewatch::deploy::internal
