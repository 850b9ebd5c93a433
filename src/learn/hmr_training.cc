// src/learn/hmr_training.cc — training posewatch-hmr (see learn/hmr_training.h).
#include "posewatch/learn/hmr_training.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <sstream>

#include "hmr_data.h"
#include "hmr_loss.h"
#include "hmr_net.h"
#include "posewatch/base/file.h"
#include "posewatch/base/logging.h"
#include "posewatch/base/rng.h"
#include "posewatch/body/joint_sets.h"
#include "posewatch/learn/torch_runtime.h"
#include "posewatch/metrics/losses.h"

namespace posewatch::learn {
namespace {

using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

constexpr const char* kCheckpointFormat = "posewatch-hmr-checkpoint-1";
constexpr uint64_t kValidationSalt = 0x76616c6964617465ULL;  // "validate"
constexpr uint64_t kOrderSalt = 0x6f72646572ULL;             // "order"
constexpr uint64_t kAugmentSalt = 0x61756700ULL;             // "aug"

base::Status Range(const char* owner, const char* field, double v, double lo, double hi) {
  if (!(v >= lo && v <= hi)) {
    return base::InvalidArgumentError(std::string(owner) + "." + field + ": expected a value in [" +
                                      std::to_string(lo) + ", " + std::to_string(hi) + "], found " +
                                      std::to_string(v));
  }
  return base::Status::Ok();
}

double Seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

double NumberOr(const json& j, double fallback) { return j.is_number() ? j.get<double>() : fallback; }
json NumberOrNull(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json EpochJson(const HmrEpochRecord& r) {
  return {{"epoch", r.epoch},
          {"learning_rate", r.learning_rate},
          {"train_loss", NumberOrNull(r.train_loss)},
          {"train_mpjpe_mm", NumberOrNull(r.train_mpjpe_mm)},
          {"val_mpjpe_median_mm", NumberOrNull(r.val_mpjpe_median_mm)},
          {"val_mpjpe_mean_mm", NumberOrNull(r.val_mpjpe_mean_mm)},
          {"val_rec_median_mm", NumberOrNull(r.val_rec_median_mm)},
          {"seconds", r.seconds},
          {"samples_seen", r.samples_seen}};
}

HmrEpochRecord EpochFrom(const json& j) {
  const double nan = std::nan("");
  HmrEpochRecord r;
  r.epoch = j.at("epoch").get<int>();
  r.learning_rate = j.at("learning_rate").get<double>();
  r.train_loss = NumberOr(j.at("train_loss"), nan);
  r.train_mpjpe_mm = NumberOr(j.at("train_mpjpe_mm"), nan);
  r.val_mpjpe_median_mm = NumberOr(j.at("val_mpjpe_median_mm"), nan);
  r.val_mpjpe_mean_mm = NumberOr(j.at("val_mpjpe_mean_mm"), nan);
  r.val_rec_median_mm = NumberOr(j.at("val_rec_median_mm"), nan);
  r.seconds = j.at("seconds").get<double>();
  r.samples_seen = j.at("samples_seen").get<int64_t>();
  return r;
}

double Median(std::vector<double> v) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); }), v.end());
  if (v.empty()) return std::nan("");
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + m, v.end());
  double hi = v[m];
  if (v.size() % 2 == 1) return hi;
  const double lo = *std::max_element(v.begin(), v.begin() + m);
  return 0.5 * (lo + hi);
}

// Learning rate at a global step: linear warm-up, then cosine to final_lr_fraction of the peak.
double LearningRate(const HmrTrainOptions& o, int64_t step, int64_t total) {
  const int64_t warm = static_cast<int64_t>(std::llround(o.warmup_fraction * total));
  if (step < warm) return o.learning_rate * static_cast<double>(step + 1) / static_cast<double>(warm);
  const double t = total > warm ? static_cast<double>(step - warm) / static_cast<double>(total - warm) : 1.0;
  const double lo = o.learning_rate * o.final_lr_fraction;
  return lo + 0.5 * (o.learning_rate - lo) * (1.0 + std::cos(M_PI * std::min(1.0, t)));
}

// The options that shape the trajectory: everything but bookkeeping. An allow-list, so a new field must be
// added here deliberately to take part in resume checks.
json Fingerprint(const HmrTrainOptions& o) {
  json j = json::parse(o.ToJson());
  json f;
  for (const char* k : {"architecture", "samples", "frames_per_sequence", "validation_samples", "validation_fraction",
                        "context", "epochs", "batch_size", "learning_rate", "weight_decay", "warmup_fraction",
                        "final_lr_fraction", "time_budget_s", "seed", "body_model", "loss", "augment",
                        "procedural_backgrounds"}) {
    if (j.contains(k)) f[k] = j[k];
  }
  return f;
}

struct TrainerState {
  int64_t step = 0;         // global steps done
  int64_t total_steps = 0;  // planned (fixed after the first epoch when a time budget is set)
  double train_seconds = 0.0;
  double epoch_loss_sum = 0.0;
  double epoch_mpjpe_sum = 0.0;
  int64_t epoch_steps = 0;
  int64_t seen = 0;
  std::vector<HmrEpochRecord> history;
};

// Held-out MPJPE / REC (GraphCMR's 14 joints) of the current weights, without augmentation.
void Validate(internal::HmrNetImpl& net, const internal::TorchBody& body, const internal::HmrSampleSet& set,
              int input_size, HmrEpochRecord* r) {
  r->val_mpjpe_median_mm = r->val_mpjpe_mean_mm = r->val_rec_median_mm = std::nan("");
  if (set.samples.empty()) return;
  net.eval();
  std::vector<double> mpjpe, rec;
  const int nb = net.arch.num_betas;
  {
    torch::NoGradGuard no_grad;
    const int64_t n = static_cast<int64_t>(set.samples.size());
    for (int64_t start = 0; start < n; start += 64) {
      std::vector<int64_t> idx(static_cast<size_t>(std::min<int64_t>(64, n - start)));
      std::iota(idx.begin(), idx.end(), start);
      const internal::HmrBatch b = internal::MakeBatch(set, idx, input_size, nullptr, 0, 0);
      const int64_t B = b.images.size(0);
      const torch::Tensor p = net.forward(internal::ImagesToFloat(b.images, torch::Device(torch::kCPU))).back();
      const torch::Tensor R = internal::SixDToRotmat(p.narrow(1, 0, internal::kRot6dSize).reshape({B, 24, 6}));
      const torch::Tensor j17 = body.RegressH36m(body.Forward(R, p.narrow(1, internal::kRot6dSize, nb)).vertices).contiguous();
      const float* jp = j17.data_ptr<float>();
      for (int64_t k = 0; k < B; ++k) {
        geometry::Points3f pred(17, 3);
        metrics::GtJoints24 gt = metrics::GtJoints24::Zero();
        const internal::HmrSample& s = set.samples[static_cast<size_t>(idx[static_cast<size_t>(k)])];
        for (int j = 0; j < 17; ++j) {
          for (int c = 0; c < 3; ++c) pred(j, c) = jp[k * 51 + 3 * j + c];
          const int g = body::kH36mToGt24[static_cast<size_t>(j)];
          for (int c = 0; c < 3; ++c) gt(g, c) = s.joints3d[static_cast<size_t>(3 * j + c)];
          gt(g, 3) = 1.f;
        }
        const metrics::JointLosses jl = metrics::ComputeJointLosses(pred, gt);
        mpjpe.push_back(jl.mpjpe_mm);
        rec.push_back(jl.rec_mm);
      }
    }
  }
  net.train();
  r->val_mpjpe_median_mm = Median(mpjpe);
  double sum = 0.0;
  for (double v : mpjpe) sum += v;
  r->val_mpjpe_mean_mm = sum / static_cast<double>(mpjpe.size());
  r->val_rec_median_mm = Median(rec);
}

base::Status SaveCheckpoint(const std::string& path, const json& fingerprint, const TrainerState& s,
                            const HmrMeanParameters& mean, internal::HmrNetImpl& net, torch::optim::Optimizer& opt) {
  POSEWATCH_ASSIGN_OR_RETURN(base::AtomicFile file, base::AtomicFile::Create(path));
  try {
    torch::serialize::OutputArchive archive, model_archive, optimizer_archive;
    net.save(model_archive);
    opt.save(optimizer_archive);
    archive.write("model", model_archive);
    archive.write("optimizer", optimizer_archive);
    json state;
    state["format"] = kCheckpointFormat;
    state["fingerprint"] = fingerprint;
    state["step"] = s.step;
    state["total_steps"] = s.total_steps;
    state["train_seconds"] = s.train_seconds;
    state["epoch_loss_sum"] = s.epoch_loss_sum;
    state["epoch_mpjpe_sum"] = s.epoch_mpjpe_sum;
    state["epoch_steps"] = s.epoch_steps;
    state["seen"] = s.seen;
    state["mean"] = {{"rot6d", std::vector<float>(mean.rot6d.begin(), mean.rot6d.end())},
                     {"betas", mean.betas},
                     {"camera", std::vector<float>(mean.camera.begin(), mean.camera.end())}};
    json hist = json::array();
    for (const HmrEpochRecord& r : s.history) hist.push_back(EpochJson(r));
    state["history"] = hist;
    archive.write("state", c10::IValue(state.dump()));
    archive.save_to(file.temp_path());
  } catch (const std::exception& e) {
    return internal::TorchError(path + ": writing the checkpoint", e);
  }
  return file.Commit();
}

base::Status LoadCheckpoint(const std::string& path, const json& fingerprint, TrainerState* s,
                            internal::HmrNetImpl& net, torch::optim::Optimizer& opt) {
  torch::serialize::InputArchive archive;
  POSEWATCH_ASSIGN_OR_RETURN(const std::string text, internal::OpenCheckpoint(path, kCheckpointFormat,
                                                                              "a posewatch-hmr checkpoint", &archive));
  json state = json::parse(text);
  // OpenCheckpoint checked the format only: a missing fingerprint would throw out of here (issue 15).
  if (!state.contains("fingerprint") || !state.at("fingerprint").is_object()) {
    return base::DataLossError(path + ": checkpoint is incomplete or corrupt: key 'state.fingerprint' missing");
  }
  if (state.at("fingerprint") != fingerprint) {
    std::string diff;
    for (auto it = fingerprint.begin(); it != fingerprint.end(); ++it) {
      if (!state["fingerprint"].contains(it.key()) || state["fingerprint"][it.key()] != it.value()) {
        diff = it.key() + ": this run has " + it.value().dump() + ", the checkpoint " +
               (state["fingerprint"].contains(it.key()) ? state["fingerprint"][it.key()].dump() : "nothing");
        break;
      }
    }
    return base::FailedPreconditionError(path + ": the checkpoint belongs to a different run: " + diff +
                                         " (remove it or run without --resume)");
  }
  try {
    s->step = state.at("step").get<int64_t>();
    s->total_steps = state.at("total_steps").get<int64_t>();
    s->train_seconds = state.at("train_seconds").get<double>();
    s->epoch_loss_sum = state.at("epoch_loss_sum").get<double>();
    s->epoch_mpjpe_sum = state.at("epoch_mpjpe_sum").get<double>();
    s->epoch_steps = state.at("epoch_steps").get<int64_t>();
    s->seen = state.at("seen").get<int64_t>();
    s->history.clear();
    for (const json& r : state.at("history")) s->history.push_back(EpochFrom(r));
    torch::serialize::InputArchive model_archive, optimizer_archive;
    archive.read("model", model_archive);
    archive.read("optimizer", optimizer_archive);
    net.load(model_archive);
    opt.load(optimizer_archive);
  } catch (const std::exception& e) {
    return base::DataLossError(path + ": checkpoint is incomplete or corrupt: " + internal::TorchError("", e).message());
  }
  return base::Status::Ok();
}

}  // namespace

base::Status HmrLossWeights::Validate() const {
  const char* o = "HmrLossWeights";
  POSEWATCH_RETURN_IF_ERROR(Range(o, "joints3d", joints3d, 0, 1e6));
  POSEWATCH_RETURN_IF_ERROR(Range(o, "joints2d", joints2d, 0, 1e6));
  POSEWATCH_RETURN_IF_ERROR(Range(o, "vertices", vertices, 0, 1e6));
  POSEWATCH_RETURN_IF_ERROR(Range(o, "rotations", rotations, 0, 1e6));
  POSEWATCH_RETURN_IF_ERROR(Range(o, "betas", betas, 0, 1e6));
  POSEWATCH_RETURN_IF_ERROR(Range(o, "camera", camera, 0, 1e6));
  if (joints3d + joints2d + vertices + rotations + betas + camera <= 0.0) {
    return base::InvalidArgumentError("HmrLossWeights: expected at least one weight > 0, found all 0");
  }
  return base::Status::Ok();
}

base::Status HmrAugmentOptions::Validate() const {
  const char* o = "HmrAugmentOptions";
  POSEWATCH_RETURN_IF_ERROR(Range(o, "scale_jitter", scale_jitter, 0, 0.49));
  POSEWATCH_RETURN_IF_ERROR(Range(o, "translation_jitter", translation_jitter, 0, 0.49));
  POSEWATCH_RETURN_IF_ERROR(Range(o, "rotation_probability", rotation_probability, 0, 1));
  POSEWATCH_RETURN_IF_ERROR(Range(o, "rotation_deg", rotation_deg, 0, 90));
  POSEWATCH_RETURN_IF_ERROR(Range(o, "colour_jitter", colour_jitter, 0, 0.99));
  POSEWATCH_RETURN_IF_ERROR(Range(o, "blur_probability", blur_probability, 0, 1));
  POSEWATCH_RETURN_IF_ERROR(Range(o, "max_blur_px", max_blur_px, 0, 10));
  POSEWATCH_RETURN_IF_ERROR(Range(o, "downsample_probability", downsample_probability, 0, 1));
  POSEWATCH_RETURN_IF_ERROR(Range(o, "min_downsample", min_downsample, 0.05, 1));
  POSEWATCH_RETURN_IF_ERROR(Range(o, "max_noise", max_noise, 0, 50));
  return base::Status::Ok();
}

base::Status HmrTrainOptions::Validate() const {
  const char* o = "HmrTrainOptions";
  POSEWATCH_RETURN_IF_ERROR(architecture.Validate());
  POSEWATCH_RETURN_IF_ERROR(Range(o, "samples", static_cast<double>(samples), 32, 1e8));
  POSEWATCH_RETURN_IF_ERROR(Range(o, "frames_per_sequence", frames_per_sequence, 1, 100));
  POSEWATCH_RETURN_IF_ERROR(Range(o, "validation_samples", static_cast<double>(validation_samples), 0, 100000));
  POSEWATCH_RETURN_IF_ERROR(Range(o, "validation_fraction", validation_fraction, 0, 0.5));
  POSEWATCH_RETURN_IF_ERROR(Range(o, "context", context, 1, 2));
  POSEWATCH_RETURN_IF_ERROR(Range(o, "epochs", epochs, 1, 1000));
  POSEWATCH_RETURN_IF_ERROR(Range(o, "batch_size", batch_size, 2, 1024));
  if (!(learning_rate > 0.0 && learning_rate <= 1.0)) {
    return base::InvalidArgumentError("HmrTrainOptions.learning_rate: expected a value in (0, 1], found " +
                                      std::to_string(learning_rate));
  }
  POSEWATCH_RETURN_IF_ERROR(Range(o, "weight_decay", weight_decay, 0, 1));
  POSEWATCH_RETURN_IF_ERROR(Range(o, "warmup_fraction", warmup_fraction, 0, 0.5));
  POSEWATCH_RETURN_IF_ERROR(Range(o, "final_lr_fraction", final_lr_fraction, 0, 1));
  POSEWATCH_RETURN_IF_ERROR(Range(o, "time_budget_s", time_budget_s, 0, 1e7));
  if (body_model.empty()) return base::InvalidArgumentError("HmrTrainOptions.body_model: expected 'builtin' or a path, found ''");
  POSEWATCH_RETURN_IF_ERROR(loss.Validate());
  POSEWATCH_RETURN_IF_ERROR(augment.Validate());
  if (resume && checkpoint_path.empty()) {
    return base::InvalidArgumentError("HmrTrainOptions.resume: requires a checkpoint_path");
  }
  return base::Status::Ok();
}

std::string HmrTrainOptions::ToJson() const {
  json j;
  j["architecture"] = {{"backbone", std::string(ToString(architecture.backbone))},
                       {"input_size", architecture.input_size},
                       {"base_width", architecture.base_width},
                       {"iterations", architecture.iterations},
                       {"regressor_hidden", architecture.regressor_hidden},
                       {"num_betas", architecture.num_betas}};
  j["samples"] = samples;
  j["frames_per_sequence"] = frames_per_sequence;
  j["validation_samples"] = validation_samples;
  j["validation_fraction"] = validation_fraction;
  j["context"] = context;
  j["epochs"] = epochs;
  j["batch_size"] = batch_size;
  j["learning_rate"] = learning_rate;
  j["weight_decay"] = weight_decay;
  j["warmup_fraction"] = warmup_fraction;
  j["final_lr_fraction"] = final_lr_fraction;
  j["time_budget_s"] = time_budget_s;
  j["seed"] = seed;
  j["body_model"] = body_model;
  j["procedural_backgrounds"] = procedural_backgrounds;
  j["loss"] = {{"joints3d", loss.joints3d}, {"joints2d", loss.joints2d}, {"vertices", loss.vertices},
               {"rotations", loss.rotations}, {"betas", loss.betas},       {"camera", loss.camera}};
  j["augment"] = {{"enabled", augment.enabled},
                  {"scale_jitter", augment.scale_jitter},
                  {"translation_jitter", augment.translation_jitter},
                  {"rotation_probability", augment.rotation_probability},
                  {"rotation_deg", augment.rotation_deg},
                  {"colour_jitter", augment.colour_jitter},
                  {"blur_probability", augment.blur_probability},
                  {"max_blur_px", augment.max_blur_px},
                  {"downsample_probability", augment.downsample_probability},
                  {"min_downsample", augment.min_downsample},
                  {"max_noise", augment.max_noise}};
  j["checkpoint_path"] = checkpoint_path;
  j["resume"] = resume;
  return j.dump();
}

std::string HmrTrainSummary::ToJson() const {
  json j;
  json e = json::array();
  for (const HmrEpochRecord& r : epochs) e.push_back(EpochJson(r));
  j["epochs"] = e;
  j["train_samples"] = train_samples;
  j["validation_samples"] = validation_samples;
  j["seconds_data"] = seconds_data;
  j["seconds_train"] = seconds_train;
  j["images_per_second"] = images_per_second;
  j["stop_reason"] = stop_reason;
  j["options"] = options_json.empty() ? json(nullptr) : json::parse(options_json, nullptr, false);
  return j.dump(2);
}

std::string HmrTrainSummary::FullReport() const {
  std::ostringstream out;
  out << "posewatch-hmr training: " << train_samples << " training samples, " << validation_samples
      << " held out\n";
  out << "epoch      lr   loss  train MPJPE  val MPJPE median / mean  val REC median   time (s)   samples\n";
  char line[256];
  for (const HmrEpochRecord& r : epochs) {
    std::snprintf(line, sizeof(line), "%5d  %.1e  %5.3f  %8.1f mm  %10.1f / %6.1f mm  %11.1f mm  %9.0f  %8lld\n",
                  r.epoch, r.learning_rate, r.train_loss, r.train_mpjpe_mm, r.val_mpjpe_median_mm,
                  r.val_mpjpe_mean_mm, r.val_rec_median_mm, r.seconds, static_cast<long long>(r.samples_seen));
    out << line;
  }
  std::snprintf(line, sizeof(line), "data %.0f s, training %.0f s (%.1f images/s), stop: %s\n", seconds_data,
                seconds_train, images_per_second, stop_reason.c_str());
  out << line;
  return out.str();
}

base::StatusOr<HmrTrainResult> TrainHmr(const HmrTrainOptions& options,
                                        const std::vector<const data::Dataset*>& datasets) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  EnsureTorchThreadsConfigured();
  const HmrArchitecture& arch = options.architecture;
  const auto t_data0 = Clock::now();

  // Body model.
  std::shared_ptr<const body::BodyModel> model;
  if (!datasets.empty()) {
    model = datasets.front()->body_model_ptr();
  } else if (options.body_model == "builtin" || options.body_model == "posewatch-body") {
    model = std::shared_ptr<const body::BodyModel>(&body::BodyModel::Builtin(), [](const body::BodyModel*) {});
  } else {
    POSEWATCH_ASSIGN_OR_RETURN(body::BodyModel m, body::BodyModel::LoadNpz(options.body_model));
    model = std::make_shared<const body::BodyModel>(std::move(m));
  }
  if (arch.num_betas > model->num_betas()) {
    return base::InvalidArgumentError("HmrArchitecture.num_betas: expected at most the body model's " +
                                      std::to_string(model->num_betas()) + ", found " +
                                      std::to_string(arch.num_betas));
  }

  // Data.
  internal::HmrSampleSet train, validation;
  if (datasets.empty()) {
    POSEWATCH_ASSIGN_OR_RETURN(train, internal::RenderHmrSamples(*model, options.samples, options.frames_per_sequence,
                                                                  options.seed, arch.input_size, options.context,
                                                                  arch.num_betas, options.procedural_backgrounds,
                                                                  options.progress));
    POSEWATCH_ASSIGN_OR_RETURN(validation,
                               internal::RenderHmrSamples(*model, options.validation_samples,
                                                          options.frames_per_sequence, options.seed ^ kValidationSalt,
                                                          arch.input_size, options.context, arch.num_betas,
                                                          options.procedural_backgrounds, options.progress));
  } else {
    for (size_t d = 0; d < datasets.size(); ++d) {
      const data::Dataset& ds = *datasets[d];
      if (ds.body_model().num_vertices() != model->num_vertices()) {
        return base::InvalidArgumentError(ds.spec().name + ": body model with " +
                                          std::to_string(ds.body_model().num_vertices()) + " vertices, expected " +
                                          std::to_string(model->num_vertices()) + " as the first dataset's");
      }
      // Hold out the last validation_fraction of the sequences (in order of first appearance).
      std::vector<int64_t> seq_order;
      std::map<int64_t, size_t> seq_pos;
      for (int64_t i = 0; i < ds.size(); ++i) {
        const int64_t q = ds.sample(i).seq_id >= 0 ? ds.sample(i).seq_id : -1 - i;
        if (seq_pos.emplace(q, seq_order.size()).second) seq_order.push_back(q);
      }
      const size_t held = static_cast<size_t>(std::floor(options.validation_fraction * seq_order.size()));
      std::vector<int64_t> tr, va;
      for (int64_t i = 0; i < ds.size(); ++i) {
        const int64_t q = ds.sample(i).seq_id >= 0 ? ds.sample(i).seq_id : -1 - i;
        (seq_pos[q] >= seq_order.size() - held ? va : tr).push_back(i);
      }
      POSEWATCH_ASSIGN_OR_RETURN(internal::HmrSampleSet a, internal::LoadHmrSamples(ds, tr, arch.input_size,
                                                                                     options.context, arch.num_betas,
                                                                                     options.progress));
      POSEWATCH_ASSIGN_OR_RETURN(internal::HmrSampleSet b, internal::LoadHmrSamples(ds, va, arch.input_size,
                                                                                     options.context, arch.num_betas,
                                                                                     options.progress));
      train.context_px = a.context_px;
      train.context = a.context;
      train.num_betas = a.num_betas;
      validation.context_px = b.context_px;
      validation.context = b.context;
      validation.num_betas = b.num_betas;
      const int64_t offset = static_cast<int64_t>(d) << 40;
      for (auto& s : a.samples) {
        s.sequence += offset;
        train.samples.push_back(std::move(s));
      }
      for (auto& s : b.samples) validation.samples.push_back(std::move(s));
    }
  }
  const int64_t N = static_cast<int64_t>(train.samples.size());
  if (N < options.batch_size) {
    return base::InvalidArgumentError("TrainHmr: " + std::to_string(N) + " training samples, fewer than a batch (" +
                                      std::to_string(options.batch_size) + ")");
  }
  const double seconds_data = Seconds(t_data0, Clock::now());

  // Network.
  HmrModelInfo info;
  info.architecture = arch;
  info.mean = internal::ComputeMeanParameters(train, arch.num_betas);
  info.body_model = datasets.empty() ? options.body_model : datasets.front()->spec().body_model;
  info.training_options_json = options.ToJson();
  POSEWATCH_ASSIGN_OR_RETURN(std::unique_ptr<HmrEstimator> est, HmrEstimator::Create(info, model, options.seed));
  HmrEstimator::Impl& impl = internal::HmrAccess::impl(*est);
  internal::HmrNetImpl& net = *impl.net;
  const internal::TorchBody& body = *impl.body;
  net.train();

  const json fingerprint = Fingerprint(options);
  const int64_t steps_per_epoch = N / options.batch_size;
  TrainerState st;
  st.total_steps = steps_per_epoch * options.epochs;
  HmrTrainResult result;
  result.summary.train_samples = N;
  result.summary.validation_samples = static_cast<int64_t>(validation.samples.size());
  result.summary.seconds_data = seconds_data;
  result.summary.options_json = options.ToJson();
  try {
    torch::optim::AdamW optimizer(net.parameters(), torch::optim::AdamWOptions(options.learning_rate)
                                                        .weight_decay(options.weight_decay));
    if (options.resume && base::PathExists(options.checkpoint_path)) {
      POSEWATCH_RETURN_IF_ERROR(LoadCheckpoint(options.checkpoint_path, fingerprint, &st, net, optimizer));
      POSEWATCH_LOG(kInfo) << "resuming posewatch-hmr training from " << options.checkpoint_path << " at step "
                           << st.step << " of " << st.total_steps;
    }
    auto save = [&]() -> base::Status {
      if (options.checkpoint_path.empty()) return base::Status::Ok();
      return SaveCheckpoint(options.checkpoint_path, fingerprint, st, info.mean, net, optimizer);
    };
    const int64_t total_samples_hint = st.total_steps * options.batch_size;
    std::vector<int64_t> order;
    int64_t order_epoch = -1;
    const bool budget = options.time_budget_s > 0.0;
    while (st.step < st.total_steps) {
      const int64_t epoch = st.step / steps_per_epoch;  // 0-based
      if (order_epoch != epoch) {
        order.resize(static_cast<size_t>(N));
        std::iota(order.begin(), order.end(), 0);
        base::Rng rng = base::Rng(options.seed ^ kOrderSalt).Fork(static_cast<uint64_t>(epoch));
        for (int64_t i = N - 1; i > 0; --i) {
          const int64_t j = static_cast<int64_t>(rng.NextU64() % static_cast<uint64_t>(i + 1));
          std::swap(order[static_cast<size_t>(i)], order[static_cast<size_t>(j)]);
        }
        order_epoch = epoch;
      }
      const auto t0 = Clock::now();
      const int64_t in_epoch = st.step % steps_per_epoch;
      std::vector<int64_t> idx(order.begin() + in_epoch * options.batch_size,
                               order.begin() + (in_epoch + 1) * options.batch_size);
      const internal::HmrBatch batch = internal::MakeBatch(train, idx, arch.input_size, &options.augment,
                                                           options.seed ^ kAugmentSalt, static_cast<int>(epoch));
      const double lr = LearningRate(options, st.step, st.total_steps);
      for (auto& group : optimizer.param_groups()) static_cast<torch::optim::AdamWOptions&>(group.options()).lr(lr);
      const internal::HmrLoss l = internal::ComputeHmrLoss(options.loss, net, body, batch);
      optimizer.zero_grad();
      l.total.backward();
      optimizer.step();
      ++st.step;
      st.seen += options.batch_size;
      st.epoch_loss_sum += l.total.item<double>();
      st.epoch_mpjpe_sum += l.mpjpe_mm;
      ++st.epoch_steps;
      st.train_seconds += Seconds(t0, Clock::now());
      // A time budget fixes the plan once, after 20 steps of the first run: the steps that fit, at most the epochs.
      if (budget && st.step == 20 && st.history.empty()) {
        const double per_step = st.train_seconds / 20.0;
        const int64_t fit = static_cast<int64_t>(options.time_budget_s / (per_step * 1.04));  // 4 % for validation
        st.total_steps = std::max<int64_t>(20, std::min(st.total_steps, fit));
        POSEWATCH_LOG(kInfo) << "time budget " << options.time_budget_s << " s: " << st.total_steps << " steps ("
                             << (static_cast<double>(st.total_steps) / steps_per_epoch) << " epochs) at "
                             << per_step << " s/step";
      }
      const bool epoch_end = st.step % steps_per_epoch == 0 || st.step == st.total_steps;
      char detail[160];
      std::snprintf(detail, sizeof(detail), "loss %.3f  MPJPE %.0f mm  lr %.1e", l.total.item<double>(), l.mpjpe_mm, lr);
      const bool go = base::ReportProgress(
          options.progress, {"train-estimator epoch " + std::to_string(epoch + 1) + "/" +
                                 std::to_string((st.total_steps + steps_per_epoch - 1) / steps_per_epoch),
                             st.seen, std::max(total_samples_hint, st.total_steps * options.batch_size), detail});
      if (epoch_end) {
        const auto tv = Clock::now();
        HmrEpochRecord r;
        r.epoch = static_cast<int>(epoch + 1);
        r.learning_rate = lr;
        r.train_loss = st.epoch_loss_sum / static_cast<double>(st.epoch_steps);
        r.train_mpjpe_mm = st.epoch_mpjpe_sum / static_cast<double>(st.epoch_steps);
        Validate(net, body, validation, arch.input_size, &r);
        st.train_seconds += Seconds(tv, Clock::now());
        r.seconds = st.train_seconds;
        r.samples_seen = st.seen;
        st.history.push_back(r);
        st.epoch_loss_sum = st.epoch_mpjpe_sum = 0.0;
        st.epoch_steps = 0;
        POSEWATCH_LOG(kInfo) << "train-estimator epoch " << r.epoch << ": loss " << r.train_loss
                             << ", held-out MPJPE median " << r.val_mpjpe_median_mm << " mm (mean "
                             << r.val_mpjpe_mean_mm << "), " << r.seconds << " s";
        POSEWATCH_RETURN_IF_ERROR(save());
      }
      if (!go || base::CancellationRequested()) {
        POSEWATCH_RETURN_IF_ERROR(save());
        return base::CancelledError("estimator training cancelled at step " + std::to_string(st.step) + " of " +
                                    std::to_string(st.total_steps) +
                                    (options.checkpoint_path.empty()
                                         ? std::string(" (no checkpoint path: progress is lost)")
                                         : "; checkpoint saved to " + options.checkpoint_path +
                                               ", rerun with --resume"));
      }
    }
    result.summary.stop_reason =
        st.total_steps < steps_per_epoch * options.epochs ? "time budget" : "completed";
  } catch (const std::exception& e) {
    return internal::TorchError("TrainHmr", e);
  }
  net.eval();
  result.summary.epochs = st.history;
  result.summary.seconds_train = st.train_seconds;
  result.summary.images_per_second =
      st.train_seconds > 0 ? static_cast<double>(st.seen) / st.train_seconds : 0.0;
  est->mutable_info().training_summary_json = result.summary.ToJson();
  result.model = std::move(est);
  return result;
}

}  // namespace posewatch::learn
