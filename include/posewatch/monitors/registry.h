// posewatch/monitors/registry.h — factories for monitors and segmentation sources that live in other modules.
//
// The monitors module does not depend on LibTorch. ATOM and the TorchScript / built-in segmenters are
// implemented in `learn` on top of the Monitor and SegmentationSource interfaces; they make themselves
// available to generic front ends (such as `posewatch score --monitors ...,atom --atom FILE` or
// `--seg-model FILE`) by registering a factory under a name:
//
//   // in a file of the learn module that is linked into the program (e.g. a CLI command's .cc):
//   const bool kAtomRegistered = monitors::RegisterMonitorFactory(
//       "atom", [](const monitors::FactoryArgs& a) -> base::StatusOr<std::shared_ptr<const monitors::Monitor>> {
//         return learn::LoadAtomMonitor(a.model_path, a.body_model);
//       });
//   const bool kSegRegistered = monitors::RegisterSegmentationFactory("model", ...);   // --seg-model FILE
//
//   // a front end:
//   POSEWATCH_ASSIGN_OR_RETURN(auto atom, monitors::MakeRegisteredMonitor("atom", {path, model}));
//
// Names: monitors use their CSV name ("atom"); segmentation factories use "model" for `--seg-model FILE`
// (the factory decides from the file whether it is a TorchScript model or posewatch's built-in segmenter).
// Registering a name twice replaces the earlier factory.
//
// Thread-safety: registration and lookup are serialised by a mutex; factories themselves must be reentrant.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/body/body_model.h"
#include "posewatch/monitors/monitor.h"
#include "posewatch/monitors/segmentation.h"

namespace posewatch::monitors {

/// What a factory gets.
struct FactoryArgs {
  /// The model file named on the command line ("" when none was given).
  std::string model_path;
  /// The body model of the data being monitored.
  std::shared_ptr<const body::BodyModel> body_model;
  /// The crop side of the frames it will see (FramePreparer::Options::crop_size).
  int crop_size = geometry::kDefaultCropSize;
  /// Arithmetic of a learned monitor's network: "fp32" (default), "bf16" or "auto" (learn/precision.h; a
  /// factory of a network that has no bf16 path ignores it).
  std::string precision = "fp32";
  /// Where a learned monitor's network runs: "cpu" (default), "cuda" or "cuda:N" (a factory of a network that
  /// runs only on the CPU ignores it).
  std::string device = "cpu";
};

using MonitorFactory = std::function<base::StatusOr<std::shared_ptr<const Monitor>>(const FactoryArgs&)>;
using SegmentationFactory =
    std::function<base::StatusOr<std::shared_ptr<const SegmentationSource>>(const FactoryArgs&)>;

/// Registers (or replaces) a monitor factory. Returns true, for use in static initialisers.
bool RegisterMonitorFactory(const std::string& name, MonitorFactory factory);
/// Registers (or replaces) a segmentation-source factory. Returns true.
bool RegisterSegmentationFactory(const std::string& name, SegmentationFactory factory);

/// Sorted names of the registered factories.
std::vector<std::string> RegisteredMonitorFactories();
std::vector<std::string> RegisteredSegmentationFactories();

/// Runs the factory `name`. Errors: kUnavailable when no factory has that name (the message lists the
/// registered ones and says that learned monitors need a LibTorch build), else the factory's own errors.
base::StatusOr<std::shared_ptr<const Monitor>> MakeRegisteredMonitor(const std::string& name, const FactoryArgs& args);
base::StatusOr<std::shared_ptr<const SegmentationSource>> MakeRegisteredSegmentation(const std::string& name,
                                                                                     const FactoryArgs& args);

}  // namespace posewatch::monitors
