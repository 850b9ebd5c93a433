#include "posewatch/monitors/monitor.h"

#include <exception>
#include <string>

#include "monitors/monitor_util.h"

namespace posewatch::monitors {

std::vector<MonitorOutput> Monitor::EvaluateBatch(const std::vector<const PreparedFrame*>& frames,
                                                  const std::vector<StreamState*>& states) const noexcept {
  std::vector<MonitorOutput> outs(frames.size());
  for (size_t i = 0; i < frames.size(); ++i) {
    if (states.size() != frames.size()) {
      outs[i] = internal::InvalidOutput(name(), "EvaluateBatch: " + std::to_string(frames.size()) + " frames but " +
                                                    std::to_string(states.size()) + " states");
    } else if (frames[i] == nullptr) {
      outs[i] = internal::InvalidOutput(name(), "EvaluateBatch: frame " + std::to_string(i) + " is null");
    } else {
      outs[i] = Evaluate(*frames[i], states[i]);
    }
  }
  return outs;
}

}  // namespace posewatch::monitors
