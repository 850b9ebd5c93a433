// src/learn/hmr/hmr_training.cc — training posewatch-hmr (see learn/hmr_training.h).
#include "posewatch/learn/hmr_training.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <sstream>

#include "learn/distributed/process_group.h"
#include "learn/distributed/sync_batch_norm.h"
#include "learn/hmr/hmr_data.h"
#include "learn/hmr/hmr_loss.h"
#include "learn/hmr/hmr_net.h"
#include "learn/nn/channels_last.h"
#include "learn/nn/json_fields.h"
#include "learn/training/checkpoint.h"
#include "learn/training/fused_adamw.h"
#include "learn/training/training_loop.h"
#include "posewatch/base/file.h"
#include "posewatch/base/logging.h"
#include "posewatch/base/range_check.h"
#include "posewatch/base/rng.h"
#include "posewatch/body/joint_sets.h"
#include "posewatch/learn/torch_runtime.h"
#include "posewatch/metrics/losses.h"

namespace posewatch::learn {
namespace {

// kAuto trains in bf16 where the CPU has it (HmrTrainOptions::precision); ResolvePrecision falls back to fp32.
Precision TrainingPrecision(Precision requested) {
  return requested == Precision::kAuto ? Precision::kBf16 : requested;
}


using json = nlohmann::json;
using internal::Clock;
using internal::Seconds;

constexpr const char* kCheckpointFormat = "posewatch-hmr-checkpoint-1";
constexpr uint64_t kValidationSalt = 0x76616c6964617465ULL;  // "validate"
constexpr uint64_t kOrderSalt = 0x6f72646572ULL;             // "order"
constexpr uint64_t kAugmentSalt = 0x61756700ULL;             // "aug"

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
          {"samples_seen", r.samples_seen},
          {"grad_norm_median", NumberOrNull(r.grad_norm_median)},
          {"grad_norm_max", NumberOrNull(r.grad_norm_max)},
          {"clipped_fraction", NumberOrNull(r.clipped_fraction)}};
}

HmrEpochRecord EpochFrom(const json& j) {
  const double nan = std::nan("");
  HmrEpochRecord r;
  r.epoch = internal::JsonInteger<int>(j.at("epoch"));
  r.learning_rate = j.at("learning_rate").get<double>();
  r.train_loss = NumberOr(j.at("train_loss"), nan);
  r.train_mpjpe_mm = NumberOr(j.at("train_mpjpe_mm"), nan);
  r.val_mpjpe_median_mm = NumberOr(j.at("val_mpjpe_median_mm"), nan);
  r.val_mpjpe_mean_mm = NumberOr(j.at("val_mpjpe_mean_mm"), nan);
  r.val_rec_median_mm = NumberOr(j.at("val_rec_median_mm"), nan);
  r.seconds = j.at("seconds").get<double>();
  r.samples_seen = internal::JsonInteger<int64_t>(j.at("samples_seen"));
  r.grad_norm_median = NumberOr(j.at("grad_norm_median"), nan);
  r.grad_norm_max = NumberOr(j.at("grad_norm_max"), nan);
  r.clipped_fraction = NumberOr(j.at("clipped_fraction"), nan);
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

// Which HmrTrainOptions::ToJson fields must match for a checkpoint to resume (checkpoint.h). The time budget is
// part of the run: it fixes the planned steps after the first 20.
const internal::FingerprintFields kFingerprintFields = {
    /*trajectory=*/{"architecture", "samples", "frames_per_sequence", "validation_samples", "validation_fraction",
                    "context", "epochs", "batch_size", "learning_rate", "weight_decay", "warmup_fraction",
                    "final_lr_fraction", "gradient_clip_norm", "time_budget_s", "seed", "validation_seed",
                    "body_model", "loss", "augment", "procedural_backgrounds"},
    /*bookkeeping=*/{"checkpoint_path", "resume", "distributed", "precision"}};

struct TrainerState {
  int64_t step = 0;         // global steps done
  int64_t total_steps = 0;  // planned (fixed after the first epoch when a time budget is set)
  double train_seconds = 0.0;
  double epoch_loss_sum = 0.0;
  double epoch_mpjpe_sum = 0.0;
  int64_t epoch_steps = 0;
  std::vector<double> epoch_grad_norms;  // this epoch's, before clipping
  int64_t epoch_clipped = 0;
  int64_t seen = 0;
  std::vector<HmrEpochRecord> history;
};

// Held-out MPJPE / REC (GraphCMR's 14 joints) of the current weights, without augmentation.
// Distributed: each rank measures its slice of the held-out samples and the per-sample losses are summed across
// ranks (the other ranks' entries are zero), so every rank gets the same record.
base::Status Validate(internal::HmrNetImpl& net, const internal::TorchBody& body, const internal::HmrSampleSet& set,
                      int input_size, internal::Communicator* comm, HmrEpochRecord* r) {
  r->val_mpjpe_median_mm = r->val_mpjpe_mean_mm = r->val_rec_median_mm = std::nan("");
  if (set.samples.empty()) return base::Status::Ok();
  net.eval();
  const int64_t n = static_cast<int64_t>(set.samples.size());
  const internal::Slice mine = internal::RankSlice(comm, 0, n);
  std::vector<double> mpjpe(static_cast<size_t>(n), 0.0), rec(static_cast<size_t>(n), 0.0);
  const int nb = net.arch.num_betas;
  {
    torch::NoGradGuard no_grad;
    for (int64_t start = mine.begin; start < mine.begin + mine.count; start += 64) {
      std::vector<int64_t> idx(static_cast<size_t>(std::min<int64_t>(64, mine.begin + mine.count - start)));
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
        mpjpe[static_cast<size_t>(idx[static_cast<size_t>(k)])] = jl.mpjpe_mm;
        rec[static_cast<size_t>(idx[static_cast<size_t>(k)])] = jl.rec_mm;
      }
    }
  }
  net.train();
  if (comm != nullptr) {
    std::vector<double> both = mpjpe;
    both.insert(both.end(), rec.begin(), rec.end());
    POSEWATCH_ASSIGN_OR_RETURN(both, internal::SumAcrossRanks(comm, both, "gathering validation losses"));
    std::copy(both.begin(), both.begin() + n, mpjpe.begin());
    std::copy(both.begin() + n, both.end(), rec.begin());
  }
  r->val_mpjpe_median_mm = Median(mpjpe);
  double sum = 0.0;
  for (double v : mpjpe) sum += v;
  r->val_mpjpe_mean_mm = sum / static_cast<double>(mpjpe.size());
  r->val_rec_median_mm = Median(rec);
  return base::Status::Ok();
}

json StateToJson(const json& fingerprint, const TrainerState& s, const HmrMeanParameters& mean) {
  json state;
  state["fingerprint"] = fingerprint;
  state["step"] = s.step;
  state["total_steps"] = s.total_steps;
  state["train_seconds"] = s.train_seconds;
  state["epoch_loss_sum"] = s.epoch_loss_sum;
  state["epoch_mpjpe_sum"] = s.epoch_mpjpe_sum;
  state["epoch_steps"] = s.epoch_steps;
  state["epoch_grad_norms"] = s.epoch_grad_norms;
  state["epoch_clipped"] = s.epoch_clipped;
  state["seen"] = s.seen;
  state["mean"] = {{"rot6d", std::vector<float>(mean.rot6d.begin(), mean.rot6d.end())},
                   {"betas", mean.betas},
                   {"camera", std::vector<float>(mean.camera.begin(), mean.camera.end())}};
  json hist = json::array();
  for (const HmrEpochRecord& r : s.history) hist.push_back(EpochJson(r));
  state["history"] = hist;
  return state;
}

// Throws nlohmann::json::exception on a missing field.
void StateFromJson(const json& state, TrainerState* s) {
  s->step = internal::JsonInteger<int64_t>(state.at("step"));
  s->total_steps = internal::JsonInteger<int64_t>(state.at("total_steps"));
  s->train_seconds = state.at("train_seconds").get<double>();
  s->epoch_loss_sum = state.at("epoch_loss_sum").get<double>();
  s->epoch_mpjpe_sum = state.at("epoch_mpjpe_sum").get<double>();
  s->epoch_steps = internal::JsonInteger<int64_t>(state.at("epoch_steps"));
  s->epoch_grad_norms = state.at("epoch_grad_norms").get<std::vector<double>>();
  s->epoch_clipped = internal::JsonInteger<int64_t>(state.at("epoch_clipped"));
  s->seen = internal::JsonInteger<int64_t>(state.at("seen"));
  s->history.clear();
  for (const json& r : state.at("history")) s->history.push_back(EpochFrom(r));
}

}  // namespace

base::Status HmrLossWeights::Validate() const {
  const char* o = "HmrLossWeights";
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "joints3d", joints3d, 0, 1e6));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "joints2d", joints2d, 0, 1e6));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "vertices", vertices, 0, 1e6));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "rotations", rotations, 0, 1e6));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "betas", betas, 0, 1e6));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "camera", camera, 0, 1e6));
  if (joints3d + joints2d + vertices + rotations + betas + camera <= 0.0) {
    return base::InvalidArgumentError("HmrLossWeights: expected at least one weight > 0, found all 0");
  }
  return base::Status::Ok();
}

base::Status HmrAugmentOptions::Validate() const {
  const char* o = "HmrAugmentOptions";
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "scale_jitter", scale_jitter, 0, 0.49));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "translation_jitter", translation_jitter, 0, 0.49));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "rotation_probability", rotation_probability, 0, 1));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "rotation_deg", rotation_deg, 0, 90));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "colour_jitter", colour_jitter, 0, 0.99));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "blur_probability", blur_probability, 0, 1));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "max_blur_px", max_blur_px, 0, 10));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "downsample_probability", downsample_probability, 0, 1));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "min_downsample", min_downsample, 0.05, 1));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "max_noise", max_noise, 0, 50));
  return base::Status::Ok();
}

base::Status HmrTrainOptions::Validate() const {
  const char* o = "HmrTrainOptions";
  POSEWATCH_RETURN_IF_ERROR(architecture.Validate());
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "samples", static_cast<double>(samples), 32, 1e8));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "frames_per_sequence", frames_per_sequence, 1, 100));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "validation_samples", static_cast<double>(validation_samples), 0, 100000));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "validation_fraction", validation_fraction, 0, 0.5));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "context", context, 1, 2));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "epochs", epochs, 1, 1000));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "batch_size", batch_size, 2, 1024));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "learning_rate", learning_rate, 0.0, 1.0, base::Bounds::kOpenLow));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "weight_decay", weight_decay, 0, 1));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "warmup_fraction", warmup_fraction, 0, 0.5));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "final_lr_fraction", final_lr_fraction, 0, 1));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "gradient_clip_norm", gradient_clip_norm, 0, 1e6));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "time_budget_s", time_budget_s, 0, 1e7));
  if (body_model.empty()) return base::InvalidArgumentError("HmrTrainOptions.body_model: expected 'builtin' or a path, found ''");
  POSEWATCH_RETURN_IF_ERROR(loss.Validate());
  POSEWATCH_RETURN_IF_ERROR(distributed.Validate());
  POSEWATCH_RETURN_IF_ERROR(augment.Validate());
  POSEWATCH_RETURN_IF_ERROR(CheckPrecision(o, precision));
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
  j["gradient_clip_norm"] = gradient_clip_norm;
  j["time_budget_s"] = time_budget_s;
  j["seed"] = seed;
  // Only when set, so that the files and checkpoints of runs without it are unchanged.
  if (validation_seed) j["validation_seed"] = *validation_seed;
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
  j["precision"] = std::string(ToString(precision));
  j["checkpoint_path"] = checkpoint_path;
  j["resume"] = resume;
  // Only a distributed run records it, so that single-process files are unchanged.
  if (distributed.enabled()) j["distributed"] = json::parse(distributed.ToJson());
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
  j["stop_reason"] = std::string(ToString(stop_reason));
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
                seconds_train, images_per_second, std::string(ToString(stop_reason)).c_str());
  out << line;
  return out.str();
}

namespace {

// The body model of a run: the first dataset's, or options.body_model ("builtin" or an .npz path).
base::StatusOr<std::shared_ptr<const body::BodyModel>> RunBodyModel(const HmrTrainOptions& options,
                                                                    const std::vector<const data::Dataset*>& datasets) {
  std::shared_ptr<const body::BodyModel> model;
  if (!datasets.empty()) {
    model = datasets.front()->body_model_ptr();
  } else {
    POSEWATCH_ASSIGN_OR_RETURN(model, body::BodyModel::LoadShared(options.body_model));
  }
  if (options.architecture.num_betas > model->num_betas()) {
    return base::InvalidArgumentError("HmrArchitecture.num_betas: expected at most the body model's " +
                                      std::to_string(model->num_betas()) + ", found " +
                                      std::to_string(options.architecture.num_betas));
  }
  return model;
}

// The training and held-out samples of one dataset: the last validation_fraction of its sequences (in order of
// first appearance) are held out.
base::Status LoadDatasetSamples(const data::Dataset& ds, const HmrTrainOptions& options, int64_t sequence_offset,
                                internal::HmrSampleSet* train, internal::HmrSampleSet* validation) {
  const HmrArchitecture& arch = options.architecture;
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
  train->context_px = a.context_px;
  train->context = a.context;
  train->num_betas = a.num_betas;
  validation->context_px = b.context_px;
  validation->context = b.context;
  validation->num_betas = b.num_betas;
  for (auto& smp : a.samples) {
    smp.sequence += sequence_offset;
    train->samples.push_back(std::move(smp));
  }
  for (auto& smp : b.samples) validation->samples.push_back(std::move(smp));
  return base::Status::Ok();
}

// The run's samples: rendered (no datasets) or loaded from every dataset.
base::Status PrepareHmrSamples(const HmrTrainOptions& options, const std::vector<const data::Dataset*>& datasets,
                               const body::BodyModel& model, internal::HmrSampleSet* train,
                               internal::HmrSampleSet* validation) {
  const HmrArchitecture& arch = options.architecture;
  if (datasets.empty()) {
    POSEWATCH_ASSIGN_OR_RETURN(*train, internal::RenderHmrSamples(model, options.samples, options.frames_per_sequence,
                                                                   options.seed, arch.input_size, options.context,
                                                                   arch.num_betas, options.procedural_backgrounds,
                                                                   options.progress));
    const uint64_t validation_seed = options.validation_seed.value_or(options.seed) ^ kValidationSalt;
    POSEWATCH_ASSIGN_OR_RETURN(*validation,
                               internal::RenderHmrSamples(model, options.validation_samples,
                                                          options.frames_per_sequence, validation_seed,
                                                          arch.input_size, options.context, arch.num_betas,
                                                          options.procedural_backgrounds, options.progress));
    return base::Status::Ok();
  }
  for (size_t d = 0; d < datasets.size(); ++d) {
    const data::Dataset& ds = *datasets[d];
    if (ds.body_model().num_vertices() != model.num_vertices()) {
      return base::InvalidArgumentError(ds.spec().name + ": body model with " +
                                        std::to_string(ds.body_model().num_vertices()) + " vertices, expected " +
                                        std::to_string(model.num_vertices()) + " as the first dataset's");
    }
    POSEWATCH_RETURN_IF_ERROR(LoadDatasetSamples(ds, options, static_cast<int64_t>(d) << 40, train, validation));
  }
  return base::Status::Ok();
}

// One run's optimisation: Resume, then Step until done() (or kCancelled), then the summary's totals.
class HmrTrainer {
 public:
  HmrTrainer(const HmrTrainOptions& options, const internal::HmrSampleSet& train,
             const internal::HmrSampleSet& validation, HmrEstimator& estimator, const HmrMeanParameters& mean,
             internal::Communicator* comm)
      : comm_(comm),
        world_(comm != nullptr ? comm->world_size() : 1),
        global_batch_(static_cast<int64_t>(options.batch_size) * world_),
        options_(options),
        train_(train),
        validation_(validation),
        impl_(internal::HmrAccess::impl(estimator)),
        net_(*impl_.net),
        body_(*impl_.body),
        mean_(mean),
        n_(static_cast<int64_t>(train.samples.size())),
        steps_per_epoch_(n_ / global_batch_),
        fingerprint_(MakeFingerprint(options)),
        optimizer_(net_.parameters(),
                   torch::optim::AdamWOptions(options.learning_rate).weight_decay(options.weight_decay)),
        averager_(comm, net_.parameters()) {
    st_.total_steps = steps_per_epoch_ * options.epochs;
    total_samples_hint_ = st_.total_steps * global_batch_;
    net_.train();
  }

  // Resume when asked; distributed, every rank must start at the same step, with rank 0's weights.
  base::Status Resume() {
    POSEWATCH_RETURN_IF_ERROR(ResumeFromCheckpoint());
    POSEWATCH_RETURN_IF_ERROR(
        internal::StartTogether(comm_, net_, {static_cast<double>(st_.step), static_cast<double>(st_.total_steps)},
                                "step " + std::to_string(st_.step) + " of " + std::to_string(st_.total_steps),
                                options_.checkpoint_path));
    // bf16 in one process trains in channels-last (learn/nn/channels_last.h); distributed, the collectives want
    // the default layout. After the checkpoint is read, which may bring either layout back.
    channels_last_ = comm_ == nullptr && net_.bf16;
    if (channels_last_) internal::SetConvolutionLayout(net_, torch::MemoryFormat::ChannelsLast);
    return base::Status::Ok();
  }

  base::Status ResumeFromCheckpoint() {
    if (!options_.resume || !base::PathExists(options_.checkpoint_path)) return base::Status::Ok();
    POSEWATCH_ASSIGN_OR_RETURN(const json state,
                               internal::LoadCheckpoint(options_.checkpoint_path, kCheckpointFormat,
                                                        "a posewatch-hmr checkpoint", fingerprint_, Parts()));
    try {
      StateFromJson(state, &st_);
    } catch (const std::exception& e) {
      return base::DataLossError(options_.checkpoint_path + ": checkpoint is incomplete or corrupt: " + e.what());
    }
    POSEWATCH_LOG(kInfo) << "resuming posewatch-hmr training from " << options_.checkpoint_path << " at step "
                         << st_.step << " of " << st_.total_steps;
    return base::Status::Ok();
  }

  bool done() const { return st_.step >= st_.total_steps; }

  // One optimisation step; at an epoch's end validation, the learning-curve row and the checkpoint.
  base::Status Step() {
    const int64_t epoch = st_.step / steps_per_epoch_;  // 0-based
    const auto t0 = Clock::now();
    internal::HmrBatch batch = internal::MakeBatch(train_, BatchIndices(epoch), options_.architecture.input_size,
                                                         &options_.augment, options_.seed ^ kAugmentSalt,
                                                         static_cast<int>(epoch),
                                                         channels_last_ ? torch::MemoryFormat::ChannelsLast
                                                                        : torch::MemoryFormat::Contiguous);
    const double lr = internal::WarmupCosineLearningRate(options_.learning_rate, options_.final_lr_fraction,
                                                         options_.warmup_fraction, st_.step, st_.total_steps);
    internal::SetLearningRate(optimizer_, lr);
    double visible_per_rank = -1.0;  // one process: the batch's own count
    if (comm_ != nullptr) {
      const double mine = batch.joints2d.narrow(2, 2, 1).sum().item<double>();
      POSEWATCH_ASSIGN_OR_RETURN(const std::vector<double> total,
                                 internal::SumAcrossRanks(comm_, {mine}, "counting the batch's visible joints"));
      visible_per_rank = total[0] / world_;
    }
    const internal::HmrLoss l = internal::ComputeHmrLoss(options_.loss, net_, body_, batch, visible_per_rank);
    optimizer_.zero_grad();
    l.total.backward();
    POSEWATCH_RETURN_IF_ERROR(averager_.Finish());
    // After the averaging: every rank sees the same gradient, so every rank clips alike.
    const double grad_norm = internal::ClipGradientNorm(net_.parameters(), options_.gradient_clip_norm);
    st_.epoch_grad_norms.push_back(grad_norm);
    if (options_.gradient_clip_norm > 0.0 && grad_norm > options_.gradient_clip_norm) ++st_.epoch_clipped;
    optimizer_.step();
    // Distributed: the ranks' mean loss and MPJPE, and one vote to go on (Ctrl-C here, or the callback's false
    // at the previous step), so that every rank stops after the same step.
    double loss_value = l.total.item<double>(), mpjpe = l.mpjpe_mm;
    bool go_on = !base::CancellationRequested() && !pending_stop_;
    if (comm_ != nullptr) {
      POSEWATCH_ASSIGN_OR_RETURN(const std::vector<double> sum,
                                 internal::SumAcrossRanks(comm_, {loss_value, mpjpe, go_on ? 0.0 : 1.0},
                                                          "ending a step"));
      loss_value = sum[0] / world_;
      mpjpe = sum[1] / world_;
      go_on = sum[2] == 0.0;
    }
    ++st_.step;
    st_.seen += global_batch_;
    st_.epoch_loss_sum += loss_value;
    st_.epoch_mpjpe_sum += mpjpe;
    ++st_.epoch_steps;
    st_.train_seconds += Seconds(t0, Clock::now());
    POSEWATCH_RETURN_IF_ERROR(PlanBudget());
    char detail[160];
    std::snprintf(detail, sizeof(detail), "loss %.3f  MPJPE %.0f mm  lr %.1e", loss_value, mpjpe, lr);
    const bool callback_go = internal::ContinueTraining(
        options_.progress, {"train-estimator epoch " + std::to_string(epoch + 1) + "/" +
                                std::to_string((st_.total_steps + steps_per_epoch_ - 1) / steps_per_epoch_),
                            st_.seen, std::max(total_samples_hint_, st_.total_steps * global_batch_), detail});
    if (comm_ != nullptr && !callback_go) pending_stop_ = true;  // voted at the next step
    const bool go = comm_ != nullptr ? go_on : (go_on && callback_go);
    if (st_.step % steps_per_epoch_ == 0 || st_.step == st_.total_steps) {
      POSEWATCH_RETURN_IF_ERROR(EndEpoch(static_cast<int>(epoch), lr));
      POSEWATCH_RETURN_IF_ERROR(SaveCheckpoint());
    }
    if (!go) {
      POSEWATCH_RETURN_IF_ERROR(SaveCheckpoint());
      return base::CancelledError("estimator training cancelled at step " + std::to_string(st_.step) + " of " +
                                  std::to_string(st_.total_steps) + internal::CheckpointHint(options_.checkpoint_path));
    }
    return base::Status::Ok();
  }

  void Finish(HmrTrainSummary* summary) {
    // The model leaves training in the default layout, which every reader of its weights expects.
    if (channels_last_) internal::SetConvolutionLayout(net_, torch::MemoryFormat::Contiguous);
    net_.eval();
    summary->stop_reason = st_.total_steps < steps_per_epoch_ * options_.epochs ? StopReason::kTimeBudget
                                                                                 : StopReason::kCompleted;
    summary->epochs = st_.history;
    summary->seconds_train = st_.train_seconds;
    summary->images_per_second = st_.train_seconds > 0 ? static_cast<double>(st_.seen) / st_.train_seconds : 0.0;
  }

 private:
  internal::CheckpointParts Parts() { return {&net_, &optimizer_, nullptr}; }

  static json MakeFingerprint(const HmrTrainOptions& options) {
    json j = internal::Fingerprint(json::parse(options.ToJson()), kFingerprintFields);
    // The world size sets the global batch; a single-process fingerprint stays what it always was.
    if (options.distributed.enabled()) j["world_size"] = options.distributed.world_size;
    if (options.distributed.enabled() && !options.distributed.sync_batch_norm) j["sync_batch_norm"] = false;
    // What the run computes in, not what was asked ("auto" means different things on different CPUs); an fp32
    // fingerprint stays what it always was.
    if (ResolvePrecision(TrainingPrecision(options.precision)) == Precision::kBf16) j["precision"] = "bf16";
    return j;
  }

  base::Status SaveCheckpoint() {
    if (options_.checkpoint_path.empty() || (comm_ != nullptr && comm_->rank() != 0)) return base::Status::Ok();
    return internal::SaveCheckpoint(options_.checkpoint_path, kCheckpointFormat,
                                    StateToJson(fingerprint_, st_, mean_), Parts());
  }

  // The sample indices of the current step: epoch `epoch`'s shuffled order (a Fisher-Yates shuffle of its own
  // stream), cached per epoch.
  std::vector<int64_t> BatchIndices(int64_t epoch) {
    if (order_epoch_ != epoch) {
      order_.resize(static_cast<size_t>(n_));
      std::iota(order_.begin(), order_.end(), 0);
      base::Rng rng = base::Rng(options_.seed ^ kOrderSalt).Fork(static_cast<uint64_t>(epoch));
      for (int64_t i = n_ - 1; i > 0; --i) {
        const int64_t j = static_cast<int64_t>(rng.NextU64() % static_cast<uint64_t>(i + 1));
        std::swap(order_[static_cast<size_t>(i)], order_[static_cast<size_t>(j)]);
      }
      order_epoch_ = epoch;
    }
    // This rank's slice of the step's global batch.
    const int64_t in_epoch = st_.step % steps_per_epoch_;
    const internal::Slice mine = internal::RankSlice(comm_, in_epoch * global_batch_, global_batch_);
    return std::vector<int64_t>(order_.begin() + mine.begin, order_.begin() + mine.begin + mine.count);
  }

  // A time budget fixes the plan once, after 20 steps of the first run: the steps that fit, at most the epochs.
  // The speed is that of steps 6-20 when this process ran them: the first steps also create oneDNN's kernels and
  // touch fresh memory, and counting them made the plan stop schedules early with part of the budget unused.
  // Distributed, rank 0's clock decides for every rank.
  base::Status PlanBudget() {
    if (st_.step == kWarmupSteps) seconds_after_warmup_ = st_.train_seconds;
    if (!(options_.time_budget_s > 0.0) || st_.step != 20 || !st_.history.empty()) return base::Status::Ok();
    const double per_step = seconds_after_warmup_ >= 0.0
                                ? (st_.train_seconds - seconds_after_warmup_) / static_cast<double>(20 - kWarmupSteps)
                                : st_.train_seconds / 20.0;
    const int64_t fit = static_cast<int64_t>(options_.time_budget_s / (per_step * 1.04));  // 4 % for validation
    st_.total_steps = std::max<int64_t>(20, std::min(st_.total_steps, fit));
    if (comm_ != nullptr) {
      POSEWATCH_ASSIGN_OR_RETURN(
          const std::vector<double> planned,
          internal::SumAcrossRanks(comm_, {comm_->rank() == 0 ? static_cast<double>(st_.total_steps) : 0.0},
                                   "agreeing on the time budget's steps"));
      st_.total_steps = static_cast<int64_t>(planned[0]);
    }
    POSEWATCH_LOG(kInfo) << "time budget " << options_.time_budget_s << " s: " << st_.total_steps << " steps ("
                         << (static_cast<double>(st_.total_steps) / steps_per_epoch_) << " epochs) at " << per_step
                         << " s/step";
    return base::Status::Ok();
  }

  base::Status EndEpoch(int epoch, double lr) {
    const auto tv = Clock::now();
    HmrEpochRecord r;
    r.epoch = epoch + 1;
    r.learning_rate = lr;
    r.train_loss = st_.epoch_loss_sum / static_cast<double>(st_.epoch_steps);
    r.train_mpjpe_mm = st_.epoch_mpjpe_sum / static_cast<double>(st_.epoch_steps);
    r.grad_norm_median = Median(st_.epoch_grad_norms);
    r.grad_norm_max = st_.epoch_grad_norms.empty()
                          ? std::nan("")
                          : *std::max_element(st_.epoch_grad_norms.begin(), st_.epoch_grad_norms.end());
    r.clipped_fraction = static_cast<double>(st_.epoch_clipped) / static_cast<double>(st_.epoch_steps);
    if (!options_.distributed.sync_batch_norm) POSEWATCH_RETURN_IF_ERROR(internal::BroadcastBuffers(comm_, net_));
    POSEWATCH_RETURN_IF_ERROR(Validate(net_, body_, validation_, options_.architecture.input_size, comm_, &r));
    st_.train_seconds += Seconds(tv, Clock::now());
    r.seconds = st_.train_seconds;
    r.samples_seen = st_.seen;
    st_.history.push_back(r);
    st_.epoch_loss_sum = st_.epoch_mpjpe_sum = 0.0;
    st_.epoch_steps = 0;
    st_.epoch_grad_norms.clear();
    st_.epoch_clipped = 0;
    POSEWATCH_LOG(kInfo) << "train-estimator epoch " << r.epoch << ": loss " << r.train_loss
                         << ", held-out MPJPE median " << r.val_mpjpe_median_mm << " mm (mean " << r.val_mpjpe_mean_mm
                         << "), gradient norm median " << r.grad_norm_median << " (largest " << r.grad_norm_max
                         << ", " << 100.0 * r.clipped_fraction << " % clipped), " << r.seconds << " s";
    return base::Status::Ok();
  }

  internal::Communicator* const comm_;  // null: one process
  const int world_;
  const int64_t global_batch_;  // batch_size · world size
  const HmrTrainOptions& options_;
  const internal::HmrSampleSet& train_;
  const internal::HmrSampleSet& validation_;
  HmrEstimator::Impl& impl_;
  internal::HmrNetImpl& net_;
  const internal::TorchBody& body_;
  const HmrMeanParameters mean_;
  const int64_t n_;
  const int64_t steps_per_epoch_;
  const json fingerprint_;
  internal::FusedAdamW optimizer_;
  internal::GradientAverager averager_;
  bool pending_stop_ = false;  // distributed: the callback asked to stop; voted at the next step
  bool channels_last_ = false;  // the convolutions' weights and the images in NHWC (see Resume)
  // PlanBudget's clock: the training seconds after the first kWarmupSteps steps, when this process ran them.
  static constexpr int64_t kWarmupSteps = 5;
  double seconds_after_warmup_ = -1.0;
  TrainerState st_;
  int64_t total_samples_hint_ = 0;
  std::vector<int64_t> order_;
  int64_t order_epoch_ = -1;
};

}  // namespace

base::StatusOr<HmrTrainResult> TrainHmr(const HmrTrainOptions& options,
                                        const std::vector<const data::Dataset*>& datasets) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  EnsureTorchThreadsConfigured();
  POSEWATCH_ASSIGN_OR_RETURN(std::unique_ptr<internal::Communicator> comm,
                             internal::Communicator::Connect(options.distributed));
  const auto t_data0 = Clock::now();
  POSEWATCH_ASSIGN_OR_RETURN(std::shared_ptr<const body::BodyModel> model, RunBodyModel(options, datasets));
  internal::HmrSampleSet train, validation;
  POSEWATCH_RETURN_IF_ERROR(PrepareHmrSamples(options, datasets, *model, &train, &validation));
  const int64_t n = static_cast<int64_t>(train.samples.size());
  const int64_t global_batch = static_cast<int64_t>(options.batch_size) * options.distributed.world_size;
  if (n < global_batch) {
    return base::InvalidArgumentError("TrainHmr: " + std::to_string(n) + " training samples, fewer than a batch (" +
                                      std::to_string(global_batch) + (options.distributed.enabled() ? " over all ranks" : "") + ")");
  }
  HmrTrainResult result;
  result.summary.seconds_data = Seconds(t_data0, Clock::now());
  result.summary.train_samples = n;
  result.summary.validation_samples = static_cast<int64_t>(validation.samples.size());
  result.summary.options_json = options.ToJson();

  HmrModelInfo info;
  info.architecture = options.architecture;
  info.mean = internal::ComputeMeanParameters(train, options.architecture.num_betas);
  info.body_model = datasets.empty() ? options.body_model : datasets.front()->spec().body_model;
  info.training_options_json = options.ToJson();
  POSEWATCH_ASSIGN_OR_RETURN(std::unique_ptr<HmrEstimator> est, HmrEstimator::Create(info, model, options.seed));
  est->set_precision(TrainingPrecision(options.precision));
  try {
    internal::ScopedSyncBatchNorm sync_batch_norm(options.distributed.sync_batch_norm ? comm.get() : nullptr);
    HmrTrainer trainer(options, train, validation, *est, info.mean, comm.get());
    POSEWATCH_RETURN_IF_ERROR(trainer.Resume());
    while (!trainer.done()) POSEWATCH_RETURN_IF_ERROR(trainer.Step());
    trainer.Finish(&result.summary);
  } catch (const std::exception& e) {
    return internal::TorchError("TrainHmr", e);
  }
  est->mutable_info().training_summary_json = result.summary.ToJson();
  result.model = std::move(est);
  return result;
}

}  // namespace posewatch::learn
