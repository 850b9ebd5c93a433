// posewatch/learn/probe_monitor.h — the probe (learn/probe_model.h) behind the monitor interface.
//
//   POSEWATCH_ASSIGN_OR_RETURN(auto probe, learn::ProbeMonitor::Load("out/demo/models/probe.pt", {}));
//   monitors::MonitorOutput out = probe->Evaluate(preparer.Prepare(frame), nullptr);  // badness = MPJPE (mm)
//
// `posewatch score --monitors atom --atom FILE` and `watch --atom FILE` create it when FILE is a probe file (the
// `atom` factory of learn/registry.h dispatches on the file's kind), under the name "atom" unless told otherwise.
//
// Validity: the frame needs a valid mesh (for the joints), a usable camera and Frame::pred_rotmat; a white-box
// (features) probe also needs Frame::pred_features of the length it was trained on. Otherwise valid = false with
// the reason — never an exception, and never a guess from a partial input. It does not read the image. A probe
// trained with the motion cue (ProbeArchitecture::motion) follows each person id in the StreamState like MotionM
// (a frame without a state or an id gets the cue "not judged", as a standing person does).
//
// Thread-safety: immutable; Evaluate may be called concurrently.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/learn/probe_model.h"
#include "posewatch/monitors/monitor.h"
#include "posewatch/monitors/motion_monitor.h"

namespace posewatch::learn {

class ProbeMonitor : public monitors::Monitor {
 public:
  struct Options {
    /// Which prediction is the badness. Default kMpjpe (the paper's headline error; IoU enters as 1 - IoU).
    Target badness_target = Target::kMpjpe;
    /// Monitor name (CSV column prefix). Default "atom": the probe is the default learned monitor.
    std::string name = "atom";
    base::Status Validate() const;
  };
  /// Errors: kInvalidArgument (null model, empty name).
  static base::StatusOr<std::unique_ptr<ProbeMonitor>> Create(std::shared_ptr<const ProbeModel> model,
                                                              Options options);
  /// ProbeModel::Load, then Create.
  static base::StatusOr<std::unique_ptr<ProbeMonitor>> Load(const std::string& path, Options options);

  std::string name() const override { return options_.name; }
  monitors::MonitorOutput Evaluate(const monitors::PreparedFrame& frame,
                                   monitors::StreamState* state) const noexcept override;
  /// One forward pass over the frames of one image; outputs equal Evaluate's one by one to float rounding.
  std::vector<monitors::MonitorOutput> EvaluateBatch(const std::vector<const monitors::PreparedFrame*>& frames,
                                                     const std::vector<monitors::StreamState*>& states) const
      noexcept override;
  bool batches() const override { return true; }
  bool reads_estimator_features() const override {
    return model_->info().architecture.inputs == ProbeInputs::kFeatures;
  }

  const ProbeModel& model() const { return *model_; }

 private:
  ProbeMonitor(std::shared_ptr<const ProbeModel> model, Options options, std::optional<monitors::MotionMonitor> motion)
      : model_(std::move(model)), options_(std::move(options)), motion_(std::move(motion)) {}
  std::shared_ptr<const ProbeModel> model_;
  Options options_;
  std::optional<monitors::MotionMonitor> motion_;  // the motion cue's track memory (ProbeArchitecture::motion)
};

}  // namespace posewatch::learn
