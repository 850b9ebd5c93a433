#include "deploy/onnx_graph.h"

#include <stdexcept>

#include "learn/nn/atom_net.h"

namespace posewatch::deploy::internal {
namespace {

void SetShape(::onnx::ValueInfoProto* vi, const std::string& name, const std::vector<int64_t>& shape) {
  vi->set_name(name);
  auto* tt = vi->mutable_type()->mutable_tensor_type();
  tt->set_elem_type(::onnx::TensorProto::FLOAT);
  auto* s = tt->mutable_shape();
  for (int64_t d : shape) s->add_dim()->set_dim_value(d);
}

}  // namespace

std::string GraphBuilder::Name(const std::string& hint) {
  return (hint.empty() ? std::string("v") : hint) + "_" + std::to_string(counter_++);
}

void GraphBuilder::Input(const std::string& name, const std::vector<int64_t>& shape) {
  SetShape(graph_->add_input(), name, shape);
}

void GraphBuilder::Output(const std::string& name, const std::string& value, const std::vector<int64_t>& shape) {
  ::onnx::NodeProto* n = graph_->add_node();
  n->set_op_type("Identity");
  n->set_name(name);
  n->add_input(value);
  n->add_output(name);
  SetShape(graph_->add_output(), name, shape);
}

std::string GraphBuilder::Constant(const std::string& hint, const torch::Tensor& t) {
  const torch::Tensor c = t.detach().to(torch::kCPU).to(torch::kFloat32).contiguous();
  std::vector<int64_t> shape(c.sizes().begin(), c.sizes().end());
  std::vector<float> values(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
  return Constant(hint, values, shape);
}

std::string GraphBuilder::Constant(const std::string& hint, const std::vector<float>& values,
                                   const std::vector<int64_t>& shape) {
  const std::string name = Name(hint);
  ::onnx::TensorProto* t = graph_->add_initializer();
  t->set_name(name);
  t->set_data_type(::onnx::TensorProto::FLOAT);
  for (int64_t d : shape) t->add_dims(d);
  t->set_raw_data(std::string(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(float)));
  parameters_ += static_cast<int64_t>(values.size());
  return name;
}

std::string GraphBuilder::Int64s(const std::string& hint, const std::vector<int64_t>& values) {
  const std::string name = Name(hint);
  ::onnx::TensorProto* t = graph_->add_initializer();
  t->set_name(name);
  t->set_data_type(::onnx::TensorProto::INT64);
  t->add_dims(static_cast<int64_t>(values.size()));
  t->set_raw_data(std::string(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(int64_t)));
  return name;
}

std::string GraphBuilder::Op(const std::string& type, const std::vector<std::string>& inputs,
                             const std::vector<Attr>& attrs, const std::string& hint) {
  const std::string out = Name(hint.empty() ? type : hint);
  ::onnx::NodeProto* n = graph_->add_node();
  n->set_op_type(type);
  n->set_name(out);
  for (const std::string& in : inputs) n->add_input(in);
  n->add_output(out);
  for (const Attr& a : attrs) {
    ::onnx::AttributeProto* p = n->add_attribute();
    p->set_name(a.name);
    switch (a.type) {
      case Attr::kInt:
        p->set_type(::onnx::AttributeProto::INT);
        p->set_i(a.i);
        break;
      case Attr::kInts:
        p->set_type(::onnx::AttributeProto::INTS);
        for (int64_t v : a.ints) p->add_ints(v);
        break;
      case Attr::kFloat:
        p->set_type(::onnx::AttributeProto::FLOAT);
        p->set_f(a.f);
        break;
      case Attr::kString:
        p->set_type(::onnx::AttributeProto::STRING);
        p->set_s(a.s);
        break;
    }
  }
  return out;
}

std::string GraphBuilder::Conv(const std::string& x, const torch::Tensor& weight, const torch::Tensor& bias,
                               int64_t stride, const std::string& hint) {
  const int64_t k = weight.size(2);
  const int64_t pad = k / 2;
  return Op("Conv", {x, Constant(hint + "_w", weight), Constant(hint + "_b", bias)},
            {Attr::Ints("kernel_shape", {k, k}), Attr::Ints("strides", {stride, stride}),
             Attr::Ints("pads", {pad, pad, pad, pad}), Attr::Ints("dilations", {1, 1}), Attr::Int("group", 1)},
            hint);
}

std::string GraphBuilder::Linear(const std::string& x, const torch::Tensor& weight, const torch::Tensor& bias,
                                 const std::string& hint) {
  return Op("Gemm", {x, Constant(hint + "_w", weight), Constant(hint + "_b", bias)}, {Attr::Int("transB", 1)}, hint);
}

std::string GraphBuilder::Slice(const std::string& x, int64_t start, int64_t end, int64_t axis) {
  return Op("Slice", {x, Int64s("starts", {start}), Int64s("ends", {end}), Int64s("axes", {axis})});
}

std::string GraphBuilder::Standardise(const std::string& x, const torch::Tensor& mean, const torch::Tensor& stddev,
                                      const std::string& hint) {
  const std::string centred = Op("Sub", {x, Constant(hint + "_mean", mean)});
  return Op("Div", {centred, Constant(hint + "_std", stddev)}, {}, hint);
}

std::pair<torch::Tensor, torch::Tensor> FoldConvBatchNorm(torch::nn::Conv2dImpl& conv, torch::nn::BatchNorm2dImpl& bn) {
  torch::NoGradGuard no_grad;
  const torch::Tensor scale = bn.weight / torch::sqrt(bn.running_var + bn.options.eps());
  torch::Tensor w = (conv.weight * scale.view({-1, 1, 1, 1})).contiguous();
  torch::Tensor b = bn.bias - bn.running_mean * scale;
  if (conv.options.bias()) b = b + conv.bias * scale;
  return {w.to(torch::kCPU).to(torch::kFloat32).contiguous(), b.to(torch::kCPU).to(torch::kFloat32).contiguous()};
}

std::string GraphBuilder::ResNet(const std::string& input, learn::internal::ResNetImpl& encoder) {
  namespace nn = torch::nn;
  auto conv_bn = [this](const std::string& x, nn::Conv2dImpl& conv, nn::BatchNorm2dImpl& bn, const std::string& hint) {
    auto [w, b] = FoldConvBatchNorm(conv, bn);
    return Conv(x, w, b, conv.options.stride()->at(0), hint);
  };
  std::string x = Relu(conv_bn(input, *encoder.stem, *encoder.stem_bn, "stem"));
  x = Op("MaxPool", {x}, {Attr::Ints("kernel_shape", {3, 3}), Attr::Ints("strides", {2, 2}),
                          Attr::Ints("pads", {1, 1, 1, 1})});
  int stage = 0;
  for (nn::Sequential* layer : {&encoder.layer1, &encoder.layer2, &encoder.layer3, &encoder.layer4}) {
    ++stage;
    int block = 0;
    for (const auto& m : (*layer)->children()) {
      const std::string hint = "layer" + std::to_string(stage) + "_" + std::to_string(block++);
      std::string identity = x, y;
      nn::Sequential* downsample = nullptr;
      if (auto basic = std::dynamic_pointer_cast<learn::internal::BasicBlockImpl>(m)) {
        y = Relu(conv_bn(x, *basic->conv1, *basic->bn1, hint + "_conv1"));
        y = conv_bn(y, *basic->conv2, *basic->bn2, hint + "_conv2");
        downsample = &basic->downsample;
      } else if (auto bottle = std::dynamic_pointer_cast<learn::internal::BottleneckImpl>(m)) {
        y = Relu(conv_bn(x, *bottle->conv1, *bottle->bn1, hint + "_conv1"));
        y = Relu(conv_bn(y, *bottle->conv2, *bottle->bn2, hint + "_conv2"));
        y = conv_bn(y, *bottle->conv3, *bottle->bn3, hint + "_conv3");
        downsample = &bottle->downsample;
      } else {
        throw std::logic_error("ONNX export: unexpected ResNet block type");
      }
      if (!downsample->is_empty()) {
        auto conv = std::dynamic_pointer_cast<nn::Conv2dImpl>((*downsample)->ptr(0));
        auto bn = std::dynamic_pointer_cast<nn::BatchNorm2dImpl>((*downsample)->ptr(1));
        if (conv == nullptr || bn == nullptr) throw std::logic_error("ONNX export: unexpected downsample layers");
        identity = conv_bn(x, *conv, *bn, hint + "_downsample");
      }
      x = Relu(Op("Add", {y, identity}));
    }
  }
  return Op("Flatten", {Op("GlobalAveragePool", {x})}, {Attr::Int("axis", 1)}, "features");
}

std::string GraphBuilder::SixDToRotmat(const std::string& six) {
  const std::string pairs = Op("Reshape", {six, Int64s("shape", {24, 2, 3})});  // [24, (a1, a2), xyz]
  const std::string a1 = Slice(pairs, 0, 1, 1);
  const std::string a2 = Slice(pairs, 1, 2, 1);
  // x / max(|x|, 1e-8) as x / sqrt(|x|^2 + 1e-16): the same to float rounding for every |x| that is not ~1e-8,
  // and OpenCV's importer reads no Clip with a bound input.
  auto unit = [this](const std::string& a) {
    const std::string sq = Op("ReduceSum", {Op("Mul", {a, a})}, {Attr::Ints("axes", {2}), Attr::Int("keepdims", 1)});
    const std::string norm = Op("Sqrt", {Op("Add", {sq, Constant("eps", {1e-16f}, {})})});
    return Op("Div", {a, norm});
  };
  const std::string b1 = unit(a1);
  const std::string dot = Op("ReduceSum", {Op("Mul", {b1, a2})}, {Attr::Ints("axes", {2}), Attr::Int("keepdims", 1)});
  const std::string b2 = unit(Op("Sub", {a2, Op("Mul", {dot, b1})}));
  const std::string x1 = Slice(b1, 0, 1, 2), y1 = Slice(b1, 1, 2, 2), z1 = Slice(b1, 2, 3, 2);
  const std::string x2 = Slice(b2, 0, 1, 2), y2 = Slice(b2, 1, 2, 2), z2 = Slice(b2, 2, 3, 2);
  auto cross = [this](const std::string& a, const std::string& b, const std::string& c, const std::string& d) {
    return Op("Sub", {Op("Mul", {a, b}), Op("Mul", {c, d})});
  };
  const std::string b3 =
      Op("Concat", {cross(y1, z2, z1, y2), cross(z1, x2, x1, z2), cross(x1, y2, y1, x2)}, {Attr::Int("axis", 2)});
  const std::string rows = Op("Concat", {b1, b2, b3}, {Attr::Int("axis", 1)});  // [24, 3 vectors, xyz]
  const std::string columns = Op("Transpose", {rows}, {Attr::Ints("perm", {0, 2, 1})});  // the vectors as columns
  return Op("Reshape", {columns, Int64s("shape", {1, 24, 3, 3})}, {}, "rotmat");
}

}  // namespace posewatch::deploy::internal
