#include "posewatch/learn/registry.h"

#include <algorithm>
#include <cctype>

#include "posewatch/learn/atom_monitor.h"
#include "posewatch/learn/probe_monitor.h"
#include "posewatch/learn/segmentation_sources.h"
#include "posewatch/monitors/registry.h"

namespace posewatch::learn {

std::string AtomMonitorName(const std::string& ablation) {
  std::string a = ablation;
  std::transform(a.begin(), a.end(), a.begin(), [](unsigned char c) { return std::tolower(c); });
  if (a.empty() || a == "none") return "atom";
  return "atom_" + a;
}

bool RegisterLearnFactories() {
  monitors::RegisterMonitorFactory(
      "atom", [](const monitors::FactoryArgs& args) -> base::StatusOr<std::shared_ptr<const monitors::Monitor>> {
        if (args.model_path.empty()) return base::InvalidArgumentError("atom: no model file given (--atom FILE)");
        // The file says its kind: a probe (outputs / features) or the paper's image ATOM.
        if (ProbeModel::IsProbeFile(args.model_path)) {
          POSEWATCH_ASSIGN_OR_RETURN(ProbeModel probe, ProbeModel::Load(args.model_path));
          if (args.body_model != nullptr && probe.info().body_model_vertices > 0 &&
              probe.info().body_model_vertices != args.body_model->num_vertices()) {
            return base::InvalidArgumentError(
                args.model_path + ": the probe was trained on meshes of " +
                std::to_string(probe.info().body_model_vertices) + " vertices, the data's body model '" +
                args.body_model->name() + "' has " + std::to_string(args.body_model->num_vertices()));
          }
          POSEWATCH_ASSIGN_OR_RETURN(std::unique_ptr<ProbeMonitor> m,
                                     ProbeMonitor::Create(std::make_shared<const ProbeModel>(std::move(probe)), {}));
          return std::shared_ptr<const monitors::Monitor>(std::move(m));
        }
        POSEWATCH_ASSIGN_OR_RETURN(const Precision precision, PrecisionFromString(args.precision));
        POSEWATCH_ASSIGN_OR_RETURN(AtomModel model, AtomModel::Load(args.model_path, {args.device, precision}));
        if (args.body_model != nullptr && model.info().body_model_vertices > 0 &&
            model.info().body_model_vertices != args.body_model->num_vertices()) {
          return base::InvalidArgumentError(
              args.model_path + ": ATOM was trained on meshes of " + std::to_string(model.info().body_model_vertices) +
              " vertices, the data's body model '" + args.body_model->name() + "' has " +
              std::to_string(args.body_model->num_vertices()));
        }
        if (model.info().crop_size != args.crop_size) {
          return base::InvalidArgumentError(args.model_path + ": ATOM was trained on " +
                                            std::to_string(model.info().crop_size) + " px crops, the frames are " +
                                            std::to_string(args.crop_size) + " px");
        }
        AtomMonitor::Options options;
        options.name = AtomMonitorName(model.info().ablation);
        POSEWATCH_ASSIGN_OR_RETURN(std::unique_ptr<AtomMonitor> m,
                                   AtomMonitor::Create(std::make_shared<const AtomModel>(std::move(model)), options));
        return std::shared_ptr<const monitors::Monitor>(std::move(m));
      });
  monitors::RegisterSegmentationFactory(
      "model",
      [](const monitors::FactoryArgs& args) -> base::StatusOr<std::shared_ptr<const monitors::SegmentationSource>> {
        if (args.model_path.empty()) return base::InvalidArgumentError("seg: no model file given (--seg-model FILE)");
        POSEWATCH_ASSIGN_OR_RETURN(const Precision precision, PrecisionFromString(args.precision));
        return OpenSegmentationModel(args.model_path, "cpu", precision);
      });
  return true;
}

}  // namespace posewatch::learn
