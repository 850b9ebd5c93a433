#include "posewatch/learn/atom_monitor.h"

#include <chrono>
#include <cmath>
#include <sstream>

#include "learn/atom/target_losses.h"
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

bool AnyWeight(const TargetVector& weights) {
  bool weighted = false;
  for (double w : weights) weighted = weighted || w != 0.0;
  return weighted;
}

// Why frame i of a batch cannot be judged ("" when it can): the batch's shape, a null frame, or a frame without
// a grey crop, a valid mesh or a finite camera.
std::string WhyNotJudged(const monitors::PreparedFrame* pf, size_t i, size_t num_frames, size_t num_states) {
  if (num_states != num_frames) {
    return "EvaluateBatch: " + std::to_string(num_frames) + " frames but " + std::to_string(num_states) + " states";
  }
  if (pf == nullptr) return "EvaluateBatch: frame " + std::to_string(i) + " is null";
  const monitors::PreparedFrame& frame = *pf;
  const bool camera_finite = frame.frame != nullptr && frame.frame->pred_camera.IsFinite();
  if (!frame.has_image || !frame.crop_ok || !frame.mesh_ok || !camera_finite || frame.crop_grey.empty()) {
    std::string reason = frame.reason;
    if (reason.empty()) reason = "the frame lacks a grey crop, a valid mesh or a finite camera";
    return reason;
  }
  return "";
}

AtomInput InputOf(const monitors::PreparedFrame& frame) {
  const geometry::WeakPerspectiveCamera& cam = frame.frame->pred_camera;
  AtomInput in;
  in.crop_grey = frame.crop_grey;
  in.silhouette = frame.silhouette;
  in.joints_h36m = frame.joints_h36m;
  in.camera = {static_cast<float>(cam.s), static_cast<float>(cam.tx), static_cast<float>(cam.ty)};
  return in;
}

// The frames of a batch that can be judged, packed: `batch` points into `packed` (one slot per frame) and
// `index` is each one's frame.
struct PackedBatch {
  std::vector<PackedInput> packed;
  std::vector<const PackedInput*> batch;
  std::vector<size_t> index;
};

// Packs the frames that can be judged; the others' outputs get their reason now.
PackedBatch PackJudgeable(const std::vector<const monitors::PreparedFrame*>& frames, size_t num_states,
                          const std::string& name, const AtomArchitecture& arch,
                          std::vector<monitors::MonitorOutput>* outs) {
  PackedBatch b;
  b.packed.resize(frames.size());
  b.batch.reserve(frames.size());
  b.index.reserve(frames.size());
  for (size_t i = 0; i < frames.size(); ++i) {
    const std::string why = WhyNotJudged(frames[i], i, frames.size(), num_states);
    if (!why.empty()) {
      (*outs)[i] = Invalid(name, why);
      continue;
    }
    const base::Status s = PackInput(InputOf(*frames[i]), arch.input_size, arch.use_mask, &b.packed[i]);
    if (!s.ok()) {
      (*outs)[i] = Invalid(name, s.message());
      continue;
    }
    b.batch.push_back(&b.packed[i]);
    b.index.push_back(i);
  }
  return b;
}

// The output of a prediction p: the predicted losses, the badness and (unweighted) the score; invalid when the
// badness is not finite.
monitors::MonitorOutput OutputOf(const AtomMonitor& monitor, const TargetVector& p, bool weighted) {
  const AtomMonitor::Options& options = monitor.options();
  monitors::MonitorOutput out;
  out.monitor = options.name;
  out.valid = true;
  out.predicted = internal::PredictedLossesOf(p);
  out.badness = monitor.Badness(p);
  out.score = weighted ? monitors::kNaN : p[static_cast<int>(options.badness_target)];
  if (!std::isfinite(out.badness)) out = Invalid(options.name, "the network's prediction is not finite");
  return out;
}

// NaN badness and score for the invalid outputs; the call's time spread evenly over them all.
void FinishOutputs(double ms, std::vector<monitors::MonitorOutput>* outs) {
  for (monitors::MonitorOutput& out : *outs) {
    if (!out.valid) {
      out.badness = monitors::kNaN;
      out.score = monitors::kNaN;
    }
    out.time_ms = ms / static_cast<double>(outs->size());
  }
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
    const PackedBatch in = PackJudgeable(frames, states.size(), options_.name, model_->info().architecture, &outs);
    // One forward pass over all of them.
    if (!in.batch.empty()) {
      std::unique_lock<std::mutex> lock(inference_mutex_, std::defer_lock);
      if (options_.serialize_inference) {
        // Time spent waiting for another thread's inference is not this prediction's cost.
        const auto wait_start = std::chrono::steady_clock::now();
        lock.lock();
        waited = std::chrono::steady_clock::now() - wait_start;
      }
      base::StatusOr<std::vector<TargetVector>> pred = model_->PredictPacked(in.batch);
      if (lock.owns_lock()) lock.unlock();
      const bool weighted = AnyWeight(options_.weights);
      for (size_t k = 0; k < in.batch.size(); ++k) {
        outs[in.index[k]] =
            pred.ok() ? OutputOf(*this, (*pred)[k], weighted) : Invalid(options_.name, pred.status().message());
      }
    }
  } catch (const std::exception& e) {
    outs.assign(frames.size(), Invalid(options_.name, std::string("internal error: ") + e.what()));
  } catch (...) {
    outs.assign(frames.size(), Invalid(options_.name, "internal error: unknown exception"));
  }
  FinishOutputs(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start - waited).count(),
                &outs);
  return outs;
}

}  // namespace posewatch::learn
