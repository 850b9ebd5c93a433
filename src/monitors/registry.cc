#include "posewatch/monitors/registry.h"

#include <exception>
#include <map>
#include <mutex>

namespace posewatch::monitors {
namespace {

template <typename Factory>
struct Registry {
  std::mutex mutex;
  std::map<std::string, Factory> factories;

  bool Add(const std::string& name, Factory f) {
    std::lock_guard<std::mutex> lock(mutex);
    factories[name] = std::move(f);
    return true;
  }
  std::vector<std::string> Names() {
    std::lock_guard<std::mutex> lock(mutex);
    std::vector<std::string> names;
    for (const auto& [n, f] : factories) names.push_back(n);
    return names;
  }
  Factory Find(const std::string& name) {
    std::lock_guard<std::mutex> lock(mutex);
    auto it = factories.find(name);
    return it == factories.end() ? Factory() : it->second;
  }
};

Registry<MonitorFactory>& Monitors() {
  static Registry<MonitorFactory> r;
  return r;
}
Registry<SegmentationFactory>& Segmentations() {
  static Registry<SegmentationFactory> r;
  return r;
}

std::string Join(const std::vector<std::string>& names) {
  if (names.empty()) return "none";
  std::string s;
  for (const std::string& n : names) s += (s.empty() ? "" : ", ") + n;
  return s;
}

template <typename Result, typename Factory>
base::StatusOr<Result> Run(Registry<Factory>& registry, const char* kind, const std::string& name,
                           const FactoryArgs& args) {
  Factory f = registry.Find(name);
  if (!f) {
    return base::UnavailableError(std::string("no ") + kind + " factory '" + name + "' in this build (registered: " +
                                  Join(registry.Names()) +
                                  "); learned monitors and segmenters come with the LibTorch build "
                                  "(POSEWATCH_WITH_TORCH=ON)");
  }
  try {
    base::StatusOr<Result> r = f(args);
    if (r.ok() && *r == nullptr) {
      return base::InternalError(std::string(kind) + " factory '" + name + "' returned null");
    }
    return r;
  } catch (const std::exception& e) {
    return base::InternalError(std::string(kind) + " factory '" + name + "' threw: " + e.what());
  }
}

}  // namespace

bool RegisterMonitorFactory(const std::string& name, MonitorFactory factory) {
  return Monitors().Add(name, std::move(factory));
}
bool RegisterSegmentationFactory(const std::string& name, SegmentationFactory factory) {
  return Segmentations().Add(name, std::move(factory));
}
std::vector<std::string> RegisteredMonitorFactories() { return Monitors().Names(); }
std::vector<std::string> RegisteredSegmentationFactories() { return Segmentations().Names(); }

base::StatusOr<std::shared_ptr<const Monitor>> MakeRegisteredMonitor(const std::string& name, const FactoryArgs& args) {
  return Run<std::shared_ptr<const Monitor>>(Monitors(), "monitor", name, args);
}

base::StatusOr<std::shared_ptr<const SegmentationSource>> MakeRegisteredSegmentation(const std::string& name,
                                                                                     const FactoryArgs& args) {
  return Run<std::shared_ptr<const SegmentationSource>>(Segmentations(), "segmentation", name, args);
}

}  // namespace posewatch::monitors
