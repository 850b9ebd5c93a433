// posewatch/pipeline/naming.h — how monitors are named in tables: the paper's names for ours.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "posewatch/eval/results.h"

namespace posewatch::pipeline {

/// "feature" -> "FeatureM", "canny" -> "CannyM", "time" -> "TimeM", "seg" -> "SegIoU (MRcnnM)", "atom" -> "ATOM",
/// "atom_noaug" -> "noAug", "atom_nomask" -> "noMask", "atom_nojoint" -> "noJoint".
const std::map<std::string, std::string>& PaperDisplayNames();

/// Table layout for the monitors present: main rows = feature, canny, time, seg, atom (those present), then any
/// other monitor except the ablations; Table II rows = atom, atom_noaug, atom_nomask, atom_nojoint when at least
/// one ablation is present.
eval::TableOptions PaperTableLayout(const std::vector<std::string>& monitors_present);

}  // namespace posewatch::pipeline
