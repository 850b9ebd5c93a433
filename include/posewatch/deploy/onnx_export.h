// posewatch/deploy/onnx_export.h — every posewatch network as an ONNX file that runs without posewatch, and the
// check that it computes what posewatch computes.
//
//   deploy::OnnxExportRequest req;
//   req.model_path = "out/demo/models/atom.pt";  req.out_path = "atom.onnx";
//   POSEWATCH_ASSIGN_OR_RETURN(deploy::OnnxExportResult r, deploy::ExportOnnx(req));   // r.metadata: how to feed it
//   deploy::OnnxVerifyRequest v;
//   v.model_path = req.model_path;  v.onnx_path = req.out_path;  v.data_dir = "out/demo/studio";
//   POSEWATCH_ASSIGN_OR_RETURN(deploy::OnnxVerifyResult check, deploy::VerifyOnnx(v));  // check.max_relative
//
// Contract:
//  - The file's kind is read from the model file itself: an ATOM model (every architecture and ablation), a
//    posewatch-hmr estimator, the built-in segmenter or a probe. Anything else is refused by name.
//  - The graph is written with ONNX's own protobuf classes (Debian's libonnx), opset 11, batch 1 fixed (what
//    OpenCV 4.6's cv::dnn imports most reliably), float32. BatchNorm is folded into the convolution before it;
//    the model's fixed pre- and postprocessing that are tensor arithmetic (input normalisation, target
//    de-standardisation, HMR's mean parameters and iterations, the probe's input standardisation) are inside the
//    graph, so the outputs are in the units posewatch reports. What cannot be a tensor operation (cropping,
//    resizing, building the probe's vector) is written as text into the file's metadata_props, under "posewatch.*"
//    keys, with the model's whole posewatch record under "posewatch.model_info".
//  - Before writing, the model passes onnx::checker::check_model and ONNX shape inference; the file is written
//    atomically (nothing half-written is left; an existing file is replaced only by a complete one).
//  - posewatch-hmr's export ends at its parameters (rotation matrices, betas, camera, and the pooled features a
//    white-box probe reads); the body model is `posewatch body export-builtin`'s .npz.
//  - VerifyOnnx runs the file through cv::dnn::readNetFromONNX on real samples of a dataset and compares every
//    output with LibTorch's (the model's float32 path), one sample at a time.
//
// Thread-safety: pure functions (each call loads its own copies).
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "posewatch/base/status.h"

namespace posewatch::deploy {

/// The kinds of posewatch network file there are.
enum class ModelKind { kAtom, kHmr, kSegmenter, kProbe };
/// "atom", "hmr", "segmenter", "probe".
std::string ToString(ModelKind kind);

/// Reads which kind of network `path` holds. Errors: kNotFound (no such file), kDataLoss naming the file when
/// it is not a LibTorch archive, kInvalidArgument naming the file when it is a LibTorch archive of no exportable
/// kind (a training checkpoint, a TorchScript module, another program's weights).
base::StatusOr<ModelKind> DetectModelKind(const std::string& path);

struct OnnxExportRequest {
  /// The posewatch model file (.pt). Required.
  std::string model_path;
  /// Where the .onnx goes (written atomically). Required.
  std::string out_path;
  /// Export format; only "onnx" exists. Default "onnx".
  std::string format = "onnx";

  /// Errors: kInvalidArgument naming the field (empty path, another format).
  base::Status Validate() const;
};

/// One graph input or output: name, shape, and what it holds (units, layout).
struct OnnxTensorSpec {
  std::string name;
  std::vector<int64_t> shape;
  std::string meaning;
};

struct OnnxExportResult {
  ModelKind kind = ModelKind::kAtom;
  std::vector<OnnxTensorSpec> inputs, outputs;
  /// The file's metadata_props, in file order ("posewatch.kind", "posewatch.preprocessing", ...).
  std::vector<std::pair<std::string, std::string>> metadata;
  int64_t nodes = 0;
  int64_t parameters = 0;  ///< float values in the initialisers
  int64_t bytes = 0;       ///< size of the file written
};

/// Writes `request.model_path`'s network as ONNX. Errors: Validate's; DetectModelKind's; the model loaders'
/// (kDataLoss naming the file); kInternal when the graph fails the ONNX checker or shape inference (a bug: the
/// message names the node); the output file's errors (kNotFound for a missing directory).
base::StatusOr<OnnxExportResult> ExportOnnx(const OnnxExportRequest& request);

struct OnnxVerifyRequest {
  /// The posewatch model and the ONNX file exported from it. Required.
  std::string model_path, onnx_path;
  /// A dataset folder (dataset.npz, images, and predictions.npz for the monitors) whose samples feed both runs.
  /// Required.
  std::string data_dir;
  /// Samples compared, the first ones in dataset order with what the model needs. [1, 100000]. Default 100.
  int samples = 100;

  base::Status Validate() const;
};

/// The comparison of one output over the samples.
struct OnnxOutputDiff {
  std::string name;
  /// Largest |ONNX - LibTorch| over every element of every sample.
  double max_abs = 0.0;
  /// Largest, over the samples, of max |ONNX - LibTorch| / max |LibTorch| for that sample's output tensor (the
  /// error relative to the output's own scale; an element-wise ratio is meaningless near zero).
  double max_relative = 0.0;
};

struct OnnxVerifyResult {
  ModelKind kind = ModelKind::kAtom;
  int64_t samples = 0;
  std::vector<OnnxOutputDiff> outputs;
  /// The worst max_relative of all outputs.
  double max_relative = 0.0;
  /// Mean wall time of one batch-1 forward pass: OpenCV's cv::dnn (default backend, CPU) and LibTorch (posewatch's
  /// inference path, float32), ms, after one warm-up pass each.
  double opencv_ms = 0.0;
  double libtorch_ms = 0.0;
  /// What the samples were (e.g. "100 samples of out/m24/studio: the 224 crop of each box, resized to 128").
  std::string inputs_note;
};

/// Errors: Validate's; kNotFound / kDataLoss for the files; kInvalidArgument when the ONNX file's metadata names
/// another kind than the model (not exported from it) or its inputs do not match the model; kFailedPrecondition
/// when the dataset has no sample the model can read (a monitor needs predictions; a white-box probe needs
/// pred_features); kInternal when cv::dnn cannot import or run the file (its message).
base::StatusOr<OnnxVerifyResult> VerifyOnnx(const OnnxVerifyRequest& request);

}  // namespace posewatch::deploy
