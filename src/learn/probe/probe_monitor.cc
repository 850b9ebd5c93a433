#include "posewatch/learn/probe_monitor.h"

#include <chrono>
#include <cmath>

#include "learn/atom/target_losses.h"

namespace posewatch::learn {
namespace {

monitors::MonitorOutput Invalid(const std::string& name, std::string reason) {
  monitors::MonitorOutput out;
  out.monitor = name;
  out.valid = false;
  out.reason = std::move(reason);
  return out;
}

}  // namespace

base::Status ProbeMonitor::Options::Validate() const {
  if (name.empty()) return base::InvalidArgumentError("ProbeMonitor::Options.name: expected a name, found ''");
  return base::Status::Ok();
}

base::StatusOr<std::unique_ptr<ProbeMonitor>> ProbeMonitor::Create(std::shared_ptr<const ProbeModel> model,
                                                                   Options options) {
  if (model == nullptr) return base::InvalidArgumentError("ProbeMonitor::Create: model is null");
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  std::optional<monitors::MotionMonitor> motion;
  if (model->info().architecture.motion) {
    monitors::MotionMonitor::Options mo;
    mo.name = options.name + "/motion";  // its own state slot
    POSEWATCH_ASSIGN_OR_RETURN(monitors::MotionMonitor m, monitors::MotionMonitor::Create(mo));
    motion = std::move(m);
  }
  return std::unique_ptr<ProbeMonitor>(new ProbeMonitor(std::move(model), std::move(options), std::move(motion)));
}

base::StatusOr<std::unique_ptr<ProbeMonitor>> ProbeMonitor::Load(const std::string& path, Options options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  POSEWATCH_ASSIGN_OR_RETURN(ProbeModel model, ProbeModel::Load(path));
  return Create(std::make_shared<const ProbeModel>(std::move(model)), std::move(options));
}

monitors::MonitorOutput ProbeMonitor::Evaluate(const monitors::PreparedFrame& frame,
                                               monitors::StreamState* state) const noexcept {
  try {
    std::vector<monitors::MonitorOutput> outs = EvaluateBatch({&frame}, {state});
    if (outs.size() == 1) return std::move(outs[0]);
  } catch (...) {
  }
  return Invalid(options_.name, "internal error: no output");
}

std::vector<monitors::MonitorOutput> ProbeMonitor::EvaluateBatch(
    const std::vector<const monitors::PreparedFrame*>& frames,
    const std::vector<monitors::StreamState*>& states) const noexcept {
  const auto start = std::chrono::steady_clock::now();
  std::vector<monitors::MonitorOutput> outs;
  try {
    outs.resize(frames.size());
    const ProbeArchitecture& arch = model_->info().architecture;
    std::vector<ProbeInput> batch;
    std::vector<size_t> batch_index;
    for (size_t i = 0; i < frames.size(); ++i) {
      if (states.size() != frames.size()) {
        outs[i] = Invalid(options_.name, "EvaluateBatch: " + std::to_string(frames.size()) + " frames but " +
                                             std::to_string(states.size()) + " states");
        continue;
      }
      if (frames[i] == nullptr) {
        outs[i] = Invalid(options_.name, "EvaluateBatch: frame " + std::to_string(i) + " is null");
        continue;
      }
      base::StatusOr<ProbeInput> in = ProbeInputFromFrame(*frames[i], arch);
      if (!in.ok()) {
        outs[i] = Invalid(options_.name, in.status().message());
        continue;
      }
      if (motion_) {
        base::StatusOr<monitors::MotionCue> cue = motion_->Cue(*frames[i]->frame, states[i]);
        if (cue.ok() && cue->judged) {
          in->motion = {1.f, static_cast<float>(cue->cosine), static_cast<float>(cue->speed)};
        }
      }
      std::vector<float> check(static_cast<size_t>(arch.input_size()));
      const base::Status s = BuildProbeVector(arch, *in, check.data());
      if (!s.ok()) {
        outs[i] = Invalid(options_.name, s.message());
        continue;
      }
      batch.push_back(std::move(*in));
      batch_index.push_back(i);
    }
    if (!batch.empty()) {
      base::StatusOr<std::vector<TargetVector>> pred = model_->Predict(batch);
      const int t = static_cast<int>(options_.badness_target);
      for (size_t k = 0; k < batch.size(); ++k) {
        monitors::MonitorOutput& out = outs[batch_index[k]];
        if (!pred.ok()) {
          out = Invalid(options_.name, pred.status().message());
          continue;
        }
        const TargetVector& p = (*pred)[k];
        out.monitor = options_.name;
        out.valid = true;
        out.predicted = internal::PredictedLossesOf(p);
        out.score = p[static_cast<size_t>(t)];
        out.badness = options_.badness_target == Target::kMaskIou ? 1.0 - out.score : out.score;
        if (!std::isfinite(out.badness)) out = Invalid(options_.name, "the probe's prediction is not finite");
      }
    }
  } catch (const std::exception& e) {
    outs.assign(frames.size(), Invalid(options_.name, std::string("internal error: ") + e.what()));
  } catch (...) {
    outs.assign(frames.size(), Invalid(options_.name, "internal error: unknown exception"));
  }
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  for (monitors::MonitorOutput& out : outs) {
    if (!out.valid) out.badness = out.score = monitors::kNaN;
    out.time_ms = outs.empty() ? 0.0 : ms / static_cast<double>(outs.size());
  }
  return outs;
}

}  // namespace posewatch::learn
