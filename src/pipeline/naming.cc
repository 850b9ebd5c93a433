#include "posewatch/pipeline/naming.h"

#include <algorithm>

namespace posewatch::pipeline {

const std::map<std::string, std::string>& PaperDisplayNames() {
  static const std::map<std::string, std::string> names = {
      {"feature", "FeatureM"},  {"canny", "CannyM"},        {"time", "TimeM"},
      {"seg", "SegIoU (MRcnnM)"}, {"atom", "ATOM"},         {"atom_noaug", "noAug"},
      {"atom_nomask", "noMask"}, {"atom_nojoint", "noJoint"}, {"oracle", "oracle"},
      {"probe", "Probe (white-box)"}, {"probe_outputs", "Probe (black-box)"}, {"motion", "MotionM"},
      {"probe_ema", "Probe (white-box), causal EMA"}};
  return names;
}

eval::TableOptions PaperTableLayout(const std::vector<std::string>& present) {
  eval::TableOptions t;
  t.display_names = PaperDisplayNames();
  auto has = [&](const std::string& n) { return std::find(present.begin(), present.end(), n) != present.end(); };
  static const std::vector<std::string> kMain = {"feature", "canny", "time", "seg", "atom"};
  static const std::vector<std::string> kAblations = {"atom_noaug", "atom_nomask", "atom_nojoint"};
  for (const auto& n : kMain) {
    if (has(n)) t.main_monitors.push_back(n);
  }
  for (const auto& n : present) {
    const bool known = std::find(kMain.begin(), kMain.end(), n) != kMain.end() ||
                       std::find(kAblations.begin(), kAblations.end(), n) != kAblations.end();
    if (!known && std::find(t.main_monitors.begin(), t.main_monitors.end(), n) == t.main_monitors.end()) {
      t.main_monitors.push_back(n);
    }
  }
  const bool any_ablation = std::any_of(kAblations.begin(), kAblations.end(), has);
  if (any_ablation) {
    if (has("atom")) t.ablation_monitors.push_back("atom");
    for (const auto& n : kAblations) {
      if (has(n)) t.ablation_monitors.push_back(n);
    }
  }
  return t;
}

}  // namespace posewatch::pipeline
