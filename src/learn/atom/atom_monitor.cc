#include "posewatch/learn/atom_monitor.h"

#include <chrono>
#include <cmath>
#include <sstream>

#include "posewatch/learn/torch_runtime.h"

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

base::Status AtomMonitor::Options::Validate() const {
  for (int t = 0; t < kNumTargets; ++t) {
    if (!std::isfinite(weights[t])) {
      return base::InvalidArgumentError("AtomMonitor::Options.weights[" + std::string(ToString(static_cast<Target>(t))) +
                                        "] is not finite");
    }
  }
  if (name.empty()) return base::InvalidArgumentError("AtomMonitor::Options.name: expected a name, found ''");
  POSEWATCH_RETURN_IF_ERROR(CheckPrecision("AtomMonitor::Options", precision));
  return CheckDevice(device).code() == base::StatusCode::kInvalidArgument ? CheckDevice(device) : base::Status::Ok();
}

base::StatusOr<std::unique_ptr<AtomMonitor>> AtomMonitor::Create(std::shared_ptr<const AtomModel> model,
                                                                 Options options) {
  if (model == nullptr) return base::InvalidArgumentError("AtomMonitor::Create: model is null");
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  EnsureTorchThreadsConfigured();
  return std::unique_ptr<AtomMonitor>(new AtomMonitor(std::move(model), std::move(options)));
}

base::StatusOr<std::unique_ptr<AtomMonitor>> AtomMonitor::Load(const std::string& path, Options options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  POSEWATCH_ASSIGN_OR_RETURN(AtomModel model, AtomModel::Load(path, {options.device, options.precision}));
  return Create(std::make_shared<const AtomModel>(std::move(model)), std::move(options));
}

double AtomMonitor::Badness(const TargetVector& p) const {
  bool weighted = false;
  for (double w : options_.weights) weighted = weighted || w != 0.0;
  const int iou = static_cast<int>(Target::kMaskIou);
  if (!weighted) {
    const int t = static_cast<int>(options_.badness_target);
    return t == iou ? 1.0 - p[t] : p[t];
  }
  const TargetStats& st = model_->info().target_stats;
  double sum = 0.0;
  for (int t = 0; t < kNumTargets; ++t) {
    if (options_.weights[t] == 0.0) continue;
    double z = (p[t] - st.mean[t]) / st.stddev[t];
    if (t == iou) z = -z;
    sum += options_.weights[t] * z;
  }
  return sum;
}

monitors::MonitorOutput AtomMonitor::Evaluate(const monitors::PreparedFrame& frame,
                                              monitors::StreamState* state) const noexcept {
  try {
    std::vector<monitors::MonitorOutput> outs = EvaluateBatch({&frame}, {state});
    if (outs.size() == 1) return std::move(outs[0]);
  } catch (...) {
  }
  monitors::MonitorOutput out = Invalid(options_.name, "internal error: no output");
  out.badness = out.score = monitors::kNaN;
  return out;
}

std::vector<monitors::MonitorOutput> AtomMonitor::EvaluateBatch(
    const std::vector<const monitors::PreparedFrame*>& frames,
    const std::vector<monitors::StreamState*>& states) const noexcept {
  const auto start = std::chrono::steady_clock::now();
  std::chrono::steady_clock::duration waited{0};
  std::vector<monitors::MonitorOutput> outs;
  try {
    outs.resize(frames.size());
    const AtomArchitecture& arch = model_->info().architecture;
    // Pack the frames that can be judged; the others get their reason now.
    std::vector<PackedInput> packed(frames.size());
    std::vector<const PackedInput*> batch;
    std::vector<size_t> batch_index;
    batch.reserve(frames.size());
    batch_index.reserve(frames.size());
    for (size_t i = 0; i < frames.size(); ++i) {
      const monitors::PreparedFrame* pf = frames[i];
      if (states.size() != frames.size()) {
        outs[i] = Invalid(options_.name, "EvaluateBatch: " + std::to_string(frames.size()) + " frames but " +
                                             std::to_string(states.size()) + " states");
        continue;
      }
      if (pf == nullptr) {
        outs[i] = Invalid(options_.name, "EvaluateBatch: frame " + std::to_string(i) + " is null");
        continue;
      }
      const monitors::PreparedFrame& frame = *pf;
      const bool camera_finite = frame.frame != nullptr && frame.frame->pred_camera.IsFinite();
      if (!frame.has_image || !frame.crop_ok || !frame.mesh_ok || !camera_finite || frame.crop_grey.empty()) {
        std::string reason = frame.reason;
        if (reason.empty()) reason = "the frame lacks a grey crop, a valid mesh or a finite camera";
        outs[i] = Invalid(options_.name, reason);
        continue;
      }
      const geometry::WeakPerspectiveCamera& cam = frame.frame->pred_camera;
      AtomInput in;
      in.crop_grey = frame.crop_grey;
      in.silhouette = frame.silhouette;
      in.joints_h36m = frame.joints_h36m;
      in.camera = {static_cast<float>(cam.s), static_cast<float>(cam.tx), static_cast<float>(cam.ty)};
      const base::Status s = PackInput(in, arch.input_size, arch.use_mask, &packed[i]);
      if (!s.ok()) {
        outs[i] = Invalid(options_.name, s.message());
        continue;
      }
      batch.push_back(&packed[i]);
      batch_index.push_back(i);
    }
    // One forward pass over all of them.
    if (!batch.empty()) {
      std::unique_lock<std::mutex> lock(inference_mutex_, std::defer_lock);
      if (options_.serialize_inference) {
        // Time spent waiting for another thread's inference is not this prediction's cost.
        const auto wait_start = std::chrono::steady_clock::now();
        lock.lock();
        waited = std::chrono::steady_clock::now() - wait_start;
      }
      base::StatusOr<std::vector<TargetVector>> pred = model_->PredictPacked(batch);
      if (lock.owns_lock()) lock.unlock();
      bool weighted = false;
      for (double w : options_.weights) weighted = weighted || w != 0.0;
      for (size_t k = 0; k < batch.size(); ++k) {
        monitors::MonitorOutput& out = outs[batch_index[k]];
        if (!pred.ok()) {
          out = Invalid(options_.name, pred.status().message());
          continue;
        }
        const TargetVector& p = (*pred)[k];
        out.monitor = options_.name;
        out.valid = true;
        out.predicted.mask_iou = p[static_cast<int>(Target::kMaskIou)];
        out.predicted.mpjpe_mm = p[static_cast<int>(Target::kMpjpe)];
        out.predicted.rec_mm = p[static_cast<int>(Target::kRec)];
        out.predicted.shape_mm = p[static_cast<int>(Target::kShape)];
        out.badness = Badness(p);
        out.score = weighted ? monitors::kNaN : p[static_cast<int>(options_.badness_target)];
        if (!std::isfinite(out.badness)) out = Invalid(options_.name, "the network's prediction is not finite");
      }
    }
  } catch (const std::exception& e) {
    outs.assign(frames.size(), Invalid(options_.name, std::string("internal error: ") + e.what()));
  } catch (...) {
    outs.assign(frames.size(), Invalid(options_.name, "internal error: unknown exception"));
  }
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start - waited).count();
  for (monitors::MonitorOutput& out : outs) {
    if (!out.valid) {
      out.badness = monitors::kNaN;
      out.score = monitors::kNaN;
    }
    out.time_ms = ms / static_cast<double>(outs.size());
  }
  return outs;
}

}  // namespace posewatch::learn
