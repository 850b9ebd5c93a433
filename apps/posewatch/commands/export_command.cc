// `posewatch export` — a posewatch network (ATOM, posewatch-hmr, the segmenter, a probe) as an ONNX file, and the
// check that OpenCV's ONNX importer computes what LibTorch computes.
//
//   posewatch export --model out/demo/models/atom.pt --format onnx --out atom.onnx
//   posewatch export --model out/est-cpu/estimator.pt --out hmr.onnx --verify --data out/m24/studio --samples 100
//
// Prints the graph's inputs, outputs and the metadata written into the file (how to crop, resize and normalise
// an input, the outputs' units); --verify runs both on real samples of --data and prints the largest difference
// and each side's time per sample. The library does the work (deploy/onnx_export.h).
#include <iomanip>
#include <iostream>

#include "../command.h"
#include "posewatch/deploy/onnx_export.h"
#include "posewatch/learn/torch_runtime.h"

namespace posewatch::cli {
namespace {

std::string Shape(const std::vector<int64_t>& s) {
  std::string t = "[";
  for (size_t i = 0; i < s.size(); ++i) t += (i ? "," : "") + std::to_string(s[i]);
  return t + "]";
}

class ExportCommand : public Command {
 public:
  std::string name() const override { return "export"; }
  std::string help() const override {
    return "Write a posewatch network (ATOM, posewatch-hmr, segmenter, probe) as ONNX; --verify checks it with "
           "OpenCV's importer";
  }
  void Configure(CLI::App& app) override {
    app.add_option("--model", request_.model_path, "posewatch model file (.pt) to export")->required();
    app.add_option("--out", request_.out_path, "ONNX file to write (atomically)")->required();
    app.add_option("--format", request_.format, "Export format (only onnx)")->capture_default_str();
    app.add_flag("--verify", verify_, "Run the written file through cv::dnn on real samples of --data and compare");
    app.add_option("--data", verify_request_.data_dir, "Dataset folder whose samples --verify uses");
    app.add_option("--samples", verify_request_.samples, "Samples --verify compares")
        ->check(CLI::Range(1, 100000))
        ->capture_default_str();
  }
  base::Status Run(const GlobalFlags& global) override {
    learn::ConfigureTorchThreads();
    if (verify_ && verify_request_.data_dir.empty()) {
      return base::InvalidArgumentError("--verify: expected --data DIR (a dataset whose samples feed both runs)");
    }
    POSEWATCH_ASSIGN_OR_RETURN(deploy::OnnxExportResult r, deploy::ExportOnnx(request_));
    std::cout << "export: " << deploy::ToString(r.kind) << " " << request_.model_path << " -> " << request_.out_path
              << " (" << r.nodes << " nodes, " << r.parameters << " parameters, " << r.bytes
              << " bytes; passed the ONNX checker and shape inference)\n";
    for (const auto& in : r.inputs) std::cout << "  input  " << in.name << " " << Shape(in.shape) << ": " << in.meaning << "\n";
    for (const auto& out : r.outputs) {
      std::cout << "  output " << out.name << " " << Shape(out.shape) << ": " << out.meaning << "\n";
    }
    for (const auto& [k, v] : r.metadata) {
      if (k == "posewatch.model_info") {
        std::cout << "  " << k << ": (the model's posewatch record, " << v.size() << " bytes of JSON)\n";
      } else {
        std::cout << "  " << k << ": " << v << "\n";
      }
    }
    if (!verify_) return base::Status::Ok();
    verify_request_.model_path = request_.model_path;
    verify_request_.onnx_path = request_.out_path;
    POSEWATCH_ASSIGN_OR_RETURN(deploy::OnnxVerifyResult v, deploy::VerifyOnnx(verify_request_));
    std::cout << "verify: " << v.inputs_note << "\n";
    for (const auto& d : v.outputs) {
      std::cout << "  " << std::left << std::setw(9) << d.name << std::right << " max |onnx - libtorch| "
                << std::setprecision(3) << std::scientific << d.max_abs << ", relative " << d.max_relative << "\n"
                << std::defaultfloat;
    }
    std::cout << std::fixed << std::setprecision(2) << "  time per sample: OpenCV cv::dnn " << v.opencv_ms
              << " ms, LibTorch " << v.libtorch_ms << " ms (batch 1, float32)\n"
              << std::defaultfloat;
    std::cout << "verify: largest relative difference " << std::scientific << std::setprecision(2) << v.max_relative
              << std::defaultfloat << (v.max_relative <= 1e-4 ? " (within 1e-4)" : " (ABOVE 1e-4)") << "\n";
    if (v.max_relative > 1e-4) {
      return base::InternalError(request_.out_path + ": cv::dnn's outputs differ from LibTorch's by " +
                                 std::to_string(v.max_relative) + " relative (above 1e-4)");
    }
    return base::Status::Ok();
  }

 private:
  deploy::OnnxExportRequest request_;
  deploy::OnnxVerifyRequest verify_request_;
  bool verify_ = false;
};

POSEWATCH_REGISTER_COMMAND(ExportCommand);

}  // namespace
}  // namespace posewatch::cli
