#include "posewatch/monitors/suite_spec.h"

#include <algorithm>
#include <cstdlib>

#include "posewatch/base/logging.h"
#include "posewatch/monitors/registry.h"
#include "posewatch/monitors/temporal_monitor.h"

namespace posewatch::monitors {
namespace {

std::string Quoted(const AtomSpec& a) { return "'" + a.name + "=" + a.path + "'"; }

FactoryArgs Factory(const SuiteSpec& spec, const std::string& model_path) {
  FactoryArgs f;
  f.model_path = model_path;
  f.body_model = spec.body_model;
  f.crop_size = spec.crop_size;
  f.precision = spec.precision;
  f.device = spec.device;
  return f;
}

base::StatusOr<std::shared_ptr<const SegmentationSource>> Segmentation(const SuiteSpec& spec) {
  const SuiteSpecNames& n = spec.names;
  const int sources = (!spec.seg_masks.empty()) + (!spec.seg_model.empty()) + (spec.segmentation != nullptr);
  if (sources > 1) {
    return base::InvalidArgumentError(n.seg_masks + ", " + n.seg_model + ": give one of them, not both");
  }
  if (spec.segmentation != nullptr) return spec.segmentation;
  if (!spec.seg_masks.empty()) {
    POSEWATCH_ASSIGN_OR_RETURN(MaskSpace space, MaskSpaceFromString(spec.seg_mask_space));
    return OpenPrecomputedMasks(spec.seg_masks, space);
  }
  if (!spec.seg_model.empty()) return MakeRegisteredSegmentation("model", Factory(spec, spec.seg_model));
  return base::InvalidArgumentError(n.monitors + ": 'seg' needs " + n.seg_usage);
}

}  // namespace

SuiteSpecNames SuiteSpecNames::CommandLine() {
  SuiteSpecNames n;
  n.monitors = "--monitors";
  n.atom = "--atom";
  n.atom_usage = "--atom FILE";
  n.ema = "--ema";
  n.seg_masks = "--seg-masks";
  n.seg_model = "--seg-model";
  n.seg_usage = "--seg-masks PATH or --seg-model FILE";
  n.reject = "--reject";
  return n;
}

base::StatusOr<AtomSpec> ParseAtomSpec(const std::string& text, const std::string& field) {
  AtomSpec a;
  const size_t eq = text.find('=');
  if (eq == std::string::npos || eq == 0) {
    a.path = text;
  } else {
    a.name = text.substr(0, eq);
    a.path = text.substr(eq + 1);
  }
  if (a.path.empty()) return base::InvalidArgumentError(field + " '" + text + "': expected FILE or NAME=FILE");
  return a;
}

base::StatusOr<EmaSpec> ParseEmaSpec(const std::string& text, const std::string& field) {
  EmaSpec e;
  const size_t eq = text.find('=');
  e.name = text.substr(0, eq);
  if (eq != std::string::npos) {
    const std::string value = text.substr(eq + 1);
    char* end = nullptr;
    e.alpha = std::strtod(value.c_str(), &end);
    if (value.empty() || end == nullptr || *end != '\0') {
      return base::InvalidArgumentError(field + " '" + text + "': expected NAME or NAME=ALPHA with ALPHA in (0, 1]");
    }
  }
  if (e.name.empty()) return base::InvalidArgumentError(field + " '" + text + "': expected NAME or NAME=ALPHA");
  return e;
}

base::StatusOr<MonitorSuite> BuildSuite(const SuiteSpec& spec) {
  const SuiteSpecNames& n = spec.names;
  MonitorSuite::Options o;
  o.body_model = spec.body_model;
  o.monitors.clear();
  for (const std::string& name : spec.monitors) {
    if (name.empty()) continue;
    if (std::count(spec.monitors.begin(), spec.monitors.end(), name) > 1) {
      return base::InvalidArgumentError(n.monitors + ": '" + name + "' is listed twice");
    }
    if (IsBuiltinMonitor(name)) {
      o.monitors.push_back(name);
    } else if (name == "atom") {
      if (spec.atoms.empty()) return base::InvalidArgumentError(n.monitors + ": 'atom' needs " + n.atom_usage);
    } else {
      POSEWATCH_ASSIGN_OR_RETURN(std::shared_ptr<const Monitor> m, MakeRegisteredMonitor(name, Factory(spec, "")));
      o.extra_monitors.push_back(std::move(m));
    }
  }
  std::vector<std::string> atom_names;
  for (const AtomSpec& a : spec.atoms) {
    if (a.path.empty()) return base::InvalidArgumentError(n.atom + " " + Quoted(a) + ": expected a model file");
    if (a.name.empty() || IsBuiltinMonitor(a.name) ||
        std::count(atom_names.begin(), atom_names.end(), a.name) > 0) {
      return base::InvalidArgumentError(n.atom + " " + Quoted(a) + ": monitor name '" + a.name +
                                        "' is already used; give each model its own NAME=FILE");
    }
    atom_names.push_back(a.name);
    base::StatusOr<std::shared_ptr<const Monitor>> made = MakeRegisteredMonitor("atom", Factory(spec, a.path));
    if (!made.ok()) return made.status().WithContext(n.atom + " " + Quoted(a));
    std::shared_ptr<const Monitor> m = std::move(made).value();
    if (a.name != m->name()) m = std::make_shared<RenamedMonitor>(std::move(m), a.name);
    o.extra_monitors.push_back(std::move(m));
  }
  for (const EmaSpec& e : spec.ema) {
    const std::string what = n.ema + " '" + e.name + "'";
    auto inner = std::find_if(o.extra_monitors.begin(), o.extra_monitors.end(),
                              [&](const auto& m) { return m->name() == e.name; });
    if (inner == o.extra_monitors.end()) {
      return base::InvalidArgumentError(what + ": '" + e.name + "' is not a running " + n.atom + " monitor (" +
                                        std::to_string(o.extra_monitors.size()) + " given)");
    }
    TemporalMonitor::Options to;
    if (!std::isnan(e.alpha)) to.alpha = e.alpha;
    base::StatusOr<std::shared_ptr<const TemporalMonitor>> t = TemporalMonitor::Create(*inner, to);
    if (!t.ok()) return t.status().WithContext(what);
    o.extra_monitors.push_back(std::move(t).value());
  }
  if (o.monitors.empty() && o.extra_monitors.empty()) {
    return base::InvalidArgumentError(n.monitors + ": expected at least one of feature, canny, time, seg, motion, atom");
  }
  if (std::find(o.monitors.begin(), o.monitors.end(), "seg") != o.monitors.end()) {
    POSEWATCH_ASSIGN_OR_RETURN(o.segmentation, Segmentation(spec));
  } else if (!spec.seg_masks.empty() || !spec.seg_model.empty()) {
    POSEWATCH_LOG(kWarning) << n.seg_masks << " / " << n.seg_model << " given but 'seg' is not in " << n.monitors
                            << "; ignored";
  }
  o.feature.orb_levels = spec.feature_orb_levels;
  o.time.history = spec.time_history;
  POSEWATCH_ASSIGN_OR_RETURN(o.time.shape_average, ShapeAverageFromString(spec.time_shape_average));
  o.prepare.crop_size = spec.crop_size;
  o.prepare.expected_image_size = spec.expected_image_size;
  o.reject = spec.reject;
  o.domain = spec.domain;
  base::StatusOr<MonitorSuite> suite = MonitorSuite::Create(std::move(o));
  if (!suite.ok() && !spec.reject.empty()) {
    return suite.status().WithContext(n.reject + (spec.reject_source.empty() ? "" : " " + spec.reject_source));
  }
  return suite;
}

}  // namespace posewatch::monitors
