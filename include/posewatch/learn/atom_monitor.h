// posewatch/learn/atom_monitor.h — ATOM behind the monitor interface (paper §IV in the online loop).
//
//   POSEWATCH_ASSIGN_OR_RETURN(auto atom, learn::AtomMonitor::Load("out/demo/atom.pt", {}));
//   monitors::PreparedFrame pf = preparer.Prepare(frame);
//   monitors::MonitorOutput out = atom->Evaluate(pf, nullptr);   // out.badness = predicted MPJPE (mm)
//
// Evaluate packs the prepared frame (grey crop, predicted silhouette, H36M-17 joints, camera) at the model's input
// size and runs one batch-1 forward pass under inference mode on the model's device, with LibTorch's threads set
// for the machine; EvaluateBatch packs the persons of one image and runs one batch-N pass (what
// MonitorSuite::EvaluateBatch and `posewatch watch` use). `predicted` carries all four losses; `badness` is one of them (default MPJPE; IoU enters as
// 1 - IoU) or a weighted sum of standardised predictions; `score` is the raw prediction of the badness target
// (NaN for a weighted combination).
//
// Validity: the frame needs an image and a usable crop window (for the grey crop), a mesh of the model's size and
// a finite camera. An empty silhouette (e.g. camera scale below GraphCMR's 0.446 clip) is judged, not rejected:
// ATOM learned from such frames that they are bad. Otherwise valid = false with the preparer's reason.
//
// Thread-safety: immutable; Evaluate may be called concurrently (forward passes are serialised by default, see
// Options::serialize_inference).
#pragma once

#include <memory>
#include <mutex>
#include <string>

#include "posewatch/base/status.h"
#include "posewatch/learn/atom_model.h"
#include "posewatch/monitors/monitor.h"

namespace posewatch::learn {

class AtomMonitor : public monitors::Monitor {
 public:
  struct Options {
    /// Which prediction is the badness when `weights` is all zero. Default kMpjpe (the paper's headline error).
    Target badness_target = Target::kMpjpe;
    /// Weights of a combined badness sum_t w_t z_t over the standardised predictions z_t = (p_t - mean_t) / std_t
    /// (z of the IoU negated, so that higher is worse). All zero (default) = use badness_target. Each finite.
    TargetVector weights = {0.0, 0.0, 0.0, 0.0};
    /// Monitor name (CSV column prefix). Default "atom"; ablations are usually named "atom_noAug" etc.
    std::string name = "atom";
    /// Device of Load ("cpu", "cuda", "cuda:N"). Default "cpu".
    std::string device = "cpu";
    /// Arithmetic of Load's model (AtomModel::LoadOptions::precision). Default kFp32; Create keeps the model's own.
    Precision precision = Precision::kFp32;
    /// Run one forward pass at a time (a mutex around inference). Default true: callers that evaluate frames of
    /// several streams in parallel threads would otherwise start LibTorch's intra-op threads once per caller and
    /// oversubscribe the cores; serialised, each pass uses all intra-op threads.
    /// MonitorOutput::time_ms leaves out the time spent waiting for another thread's pass.
    bool serialize_inference = true;
    base::Status Validate() const;
  };

  /// Wraps a model. Errors: kInvalidArgument (null model, invalid options).
  static base::StatusOr<std::unique_ptr<AtomMonitor>> Create(std::shared_ptr<const AtomModel> model, Options options);
  /// Loads a model file (AtomModel::Load on options.device) and wraps it.
  static base::StatusOr<std::unique_ptr<AtomMonitor>> Load(const std::string& path, Options options);

  std::string name() const override { return options_.name; }
  monitors::MonitorOutput Evaluate(const monitors::PreparedFrame& frame,
                                   monitors::StreamState* state) const noexcept override;
  /// One batch-N forward pass over the frames that can be judged (the others invalid with their reason, as in
  /// Evaluate); `states` are unused (ATOM is stateless) but must have the frames' length. Outputs agree with
  /// Evaluate one by one to the float32 reassociation of a batch-N convolution (kBatchTolerance). time_ms is the
  /// call's time (packing and the pass) divided evenly over the frames. Never throws.
  std::vector<monitors::MonitorOutput> EvaluateBatch(const std::vector<const monitors::PreparedFrame*>& frames,
                                                     const std::vector<monitors::StreamState*>& states) const
      noexcept override;
  bool batches() const override { return true; }

  /// Largest difference between a batched and a one-by-one prediction, relative to max(1, |prediction|), that
  /// the tests accept: oneDNN picks its convolution kernels by batch size, so sums are taken in another order.
  static constexpr double kBatchTolerance = 1e-4;

  const AtomModel& model() const { return *model_; }
  const Options& options() const { return options_; }

  /// The badness of a prediction under these options (what Evaluate reports).
  double Badness(const TargetVector& predicted) const;

 private:
  AtomMonitor(std::shared_ptr<const AtomModel> model, Options options)
      : model_(std::move(model)), options_(std::move(options)) {}
  std::shared_ptr<const AtomModel> model_;
  Options options_;
  mutable std::mutex inference_mutex_;
};

}  // namespace posewatch::learn
