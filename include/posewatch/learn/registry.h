// posewatch/learn/registry.h — makes ATOM and the torch-based segmenters available to generic front ends through
// the factories of posewatch/monitors/registry.h (`posewatch score --monitors ...,atom --atom FILE`,
// `--seg-model FILE`).
//
//   const bool kRegistered = learn::RegisterLearnFactories();   // once, e.g. in a static initialiser of the CLI
//
// Registered names:
//   monitor "atom"        learn::AtomMonitor loaded from FactoryArgs::model_path; its monitor name follows the
//                         model's ablation: "atom", "atom_noaug", "atom_nojoint", "atom_nomask" (pipeline/naming.h)
//   segmentation "model"  learn::OpenSegmentationModel(model_path): posewatch's segmenter or a TorchScript module
// Thread-safety: idempotent and thread-safe (the registry serialises).
#pragma once

#include <string>

namespace posewatch::learn {

/// Registers the factories above. Returns true (for static initialisers).
bool RegisterLearnFactories();

/// The monitor name of an ATOM model trained as `ablation` ("none" -> "atom", "noAug" -> "atom_noaug", ...).
std::string AtomMonitorName(const std::string& ablation);

}  // namespace posewatch::learn
