// src/learn/atom/atom_train_loop.cc — the ATOM training loop (learn/atom_train_loop.h): an AtomTrainer object whose
// named steps are the loop — load the unaugmented data, resume, then per epoch: prepare batches (ahead, in worker
// threads), train the steps, validate, select and decide whether to stop, checkpoint.
#include "posewatch/learn/atom_train_loop.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <future>
#include <iomanip>
#include <limits>
#include <sstream>

#include "learn/atom/atom_train_json.h"
#include "learn/distributed/process_group.h"
#include "learn/distributed/sync_batch_norm.h"
#include "learn/nn/atom_net.h"
#include "learn/nn/channels_last.h"
#include "learn/nn/json_fields.h"
#include "learn/training/checkpoint.h"
#include "learn/training/fused_adamw.h"
#include "learn/training/training_loop.h"
#include "posewatch/base/file.h"
#include "posewatch/base/logging.h"
#include "posewatch/base/threads.h"
#include "posewatch/eval/correlation.h"
#include "posewatch/learn/atom_image_augment.h"
#include "posewatch/learn/torch_runtime.h"

namespace posewatch::learn {
namespace {

using nlohmann::json;
using internal::Clock;
using internal::FormatR;
using internal::Seconds;

constexpr uint64_t kOrderStreamSalt = 0x41544f4d4f524452ULL;  // "ATOMORDR"
constexpr uint64_t kImageStream = 0x494d4147u;  // "IMAG": photometric augmentation, independent of the mesh's
constexpr const char* kCheckpointFormat = "posewatch-atom-checkpoint";

// Which AtomTrainOptions::ToJson fields must match for a checkpoint to resume (checkpoint.h).
const internal::FingerprintFields kFingerprintFields = {
    /*trajectory=*/{"architecture", "ablation", "augmentation", "image_augmentation", "epochs", "batch_size",
                    "learning_rate", "weight_decay", "final_lr_fraction", "early_stopping_patience",
                    "selection_start_fraction", "selection_targets", "seed"},
    /*bookkeeping=*/{"checkpoint_path", "resume", "remove_checkpoint_when_done", "prepare_threads",
                     "max_train_seconds", "eval_batch_size", "distributed", "precision"}};

TargetStats ComputeTargetStats(const std::vector<TargetVector>& targets) {
  TargetStats stats;
  for (int t = 0; t < kNumTargets; ++t) {
    double sum = 0.0, sq = 0.0;
    int64_t n = 0;
    for (const TargetVector& v : targets) {
      if (!std::isfinite(v[t])) continue;
      sum += v[t];
      ++n;
    }
    const double mean = n > 0 ? sum / static_cast<double>(n) : 0.0;
    for (const TargetVector& v : targets) {
      if (std::isfinite(v[t])) sq += (v[t] - mean) * (v[t] - mean);
    }
    const double sd = n > 1 ? std::sqrt(sq / static_cast<double>(n - 1)) : 0.0;
    stats.mean[t] = mean;
    stats.stddev[t] = (sd > 1e-9 && std::isfinite(sd)) ? sd : 1.0;
  }
  return stats;
}

// Standardised targets [B,4] (0 where missing) and their mask [B,4].
std::pair<torch::Tensor, torch::Tensor> CollateTargets(const std::vector<const TargetVector*>& targets,
                                                       const TargetStats& stats) {
  const int64_t b = static_cast<int64_t>(targets.size());
  torch::Tensor t = torch::zeros({b, kNumTargets}, torch::kFloat32);
  torch::Tensor m = torch::zeros({b, kNumTargets}, torch::kFloat32);
  float* tp = t.data_ptr<float>();
  float* mp = m.data_ptr<float>();
  for (int64_t i = 0; i < b; ++i) {
    for (int k = 0; k < kNumTargets; ++k) {
      const double y = (*targets[static_cast<size_t>(i)])[k];
      if (!std::isfinite(y)) continue;
      tp[i * kNumTargets + k] = static_cast<float>((y - stats.mean[k]) / stats.stddev[k]);
      mp[i * kNumTargets + k] = 1.0f;
    }
  }
  return {t, m};
}

torch::Tensor MaskedMse(const torch::Tensor& pred, const torch::Tensor& target, const torch::Tensor& mask) {
  torch::Tensor diff = (pred - target) * mask;
  return diff.pow(2).sum() / mask.sum().clamp_min(1.0);
}

// The distributed form of MaskedMse: this rank's squared errors over the *global* number of targets, times the
// world size, so that the ranks' averaged gradients are those of MaskedMse over the global batch.
base::StatusOr<torch::Tensor> GlobalMaskedMse(internal::Communicator* comm, const torch::Tensor& pred,
                                              const torch::Tensor& target, const torch::Tensor& mask) {
  if (comm == nullptr) return MaskedMse(pred, target, mask);
  POSEWATCH_ASSIGN_OR_RETURN(const std::vector<double> count,
                             internal::SumAcrossRanks(comm, {mask.sum().item<double>()}, "counting the batch's targets"));
  torch::Tensor diff = (pred - target) * mask;
  return diff.pow(2).sum() * (static_cast<double>(comm->world_size()) / std::max(1.0, count[0]));
}

// Validation loss (standardised), per-target Pearson correlation in raw units, and the selection score.
struct Validation {
  double loss = 0.0;
  TargetVector pearson = NaNTargets();
  double score = 0.0;
};

Validation ScoreValidation(const std::vector<TargetVector>& predictions, const std::vector<TargetVector>& truth,
                           const TargetStats& stats, const std::vector<Target>& selection) {
  Validation v;
  double sq = 0.0;
  int64_t n = 0;
  for (size_t i = 0; i < truth.size(); ++i) {
    for (int t = 0; t < kNumTargets; ++t) {
      if (!std::isfinite(truth[i][t])) continue;
      const double d = (predictions[i][t] - truth[i][t]) / stats.stddev[t];
      sq += d * d;
      ++n;
    }
  }
  v.loss = n > 0 ? sq / static_cast<double>(n) : std::nan("");
  for (int t = 0; t < kNumTargets; ++t) {
    std::vector<double> a, b;
    for (size_t i = 0; i < truth.size(); ++i) {
      a.push_back(predictions[i][t]);
      b.push_back(truth[i][t]);
    }
    v.pearson[t] = eval::Pearson(a, b);
  }
  std::vector<Target> used = selection;
  if (used.empty()) {
    for (int t = 0; t < kNumTargets; ++t) used.push_back(static_cast<Target>(t));
  }
  double sum = 0.0;
  int count = 0;
  for (Target t : used) {
    const double r = v.pearson[static_cast<int>(t)];
    if (std::isfinite(r)) {
      sum += r;
      ++count;
    }
  }
  // Without a computable correlation the score falls back to the negative validation loss.
  v.score = count > 0 ? sum / count : (std::isfinite(v.loss) ? -v.loss : 0.0);
  return v;
}

// This rank's part of a global batch, ready for the network.
struct Batch {
  torch::Tensor images, vector, targets, mask;
  int64_t augmented = 0;
  int64_t global_count = 0;  // examples of the step over every rank
  base::Status status;
};

// Everything a checkpoint restores.
struct TrainerState {
  int epoch = 0;             // 0-based epoch to run next
  int64_t step = 0;          // next step within that epoch
  double loss_sum = 0.0;     // over the steps of the current epoch so far
  int64_t loss_steps = 0;
  int64_t augmented = 0;     // examples perturbed so far in the current epoch
  int64_t seen = 0;          // examples trained so far in the current epoch
  double train_seconds = 0.0;
  double best_score = -std::numeric_limits<double>::infinity();
  int best_epoch = 0;
  int since_best = 0;
  std::vector<AtomEpochRecord> history;
  std::vector<torch::Tensor> best_state;

  json ToJson(const json& fingerprint, const TargetStats& stats) const {
    json j;
    j["fingerprint"] = fingerprint;
    j["epoch"] = epoch;
    j["step"] = step;
    j["loss_sum"] = loss_sum;
    j["loss_steps"] = loss_steps;
    j["augmented"] = augmented;
    j["seen"] = seen;
    j["train_seconds"] = train_seconds;
    j["best_score"] = internal::NumberOrNull(best_score);
    j["best_epoch"] = best_epoch;
    j["since_best"] = since_best;
    j["target_mean"] = internal::TargetsToJson(stats.mean);
    j["target_stddev"] = internal::TargetsToJson(stats.stddev);
    json hist = json::array();
    for (const AtomEpochRecord& r : history) hist.push_back(internal::AtomEpochToJson(r));
    j["history"] = hist;
    return j;
  }
  // Throws nlohmann::json::exception on a missing field.
  void FromJson(const json& j, TargetStats* stats) {
    epoch = internal::JsonInteger<int>(j.at("epoch"));
    step = internal::JsonInteger<int64_t>(j.at("step"));
    loss_sum = j.at("loss_sum").get<double>();
    loss_steps = internal::JsonInteger<int64_t>(j.at("loss_steps"));
    augmented = internal::JsonInteger<int64_t>(j.at("augmented"));
    seen = internal::JsonInteger<int64_t>(j.at("seen"));
    train_seconds = j.at("train_seconds").get<double>();
    best_score = internal::NumberOr(j.at("best_score"), -std::numeric_limits<double>::infinity());
    best_epoch = internal::JsonInteger<int>(j.at("best_epoch"));
    since_best = internal::JsonInteger<int>(j.at("since_best"));
    stats->mean = internal::TargetsFromJson(j.at("target_mean"));
    stats->stddev = internal::TargetsFromJson(j.at("target_stddev"));
    history.clear();
    for (const json& r : j.at("history")) history.push_back(internal::AtomEpochFromJson(r));
  }
};

base::Status CheckInputs(const AtomExampleSource& train, const AtomExampleSource& validation,
                         const AtomTrainOptions& options, const AtomModel* model) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  if (model == nullptr) return base::InvalidArgumentError("TrainOnExamples: model is null");
  if (model->info().architecture != options.architecture) {
    return base::InvalidArgumentError("TrainOnExamples: the model's architecture differs from "
                                      "AtomTrainOptions.architecture");
  }
  if (train.size() < 2) {
    return base::InvalidArgumentError("TrainOnExamples: the training split has " + std::to_string(train.size()) +
                                      " example(s), expected >= 2");
  }
  if (validation.size() < 1) return base::InvalidArgumentError("TrainOnExamples: the validation split is empty");
  return base::Status::Ok();
}

// Every example of `source`, unaugmented (in parallel).
base::StatusOr<std::vector<AtomExample>> LoadUnaugmented(const AtomExampleSource& source, const char* what) {
  const int64_t n = source.size();
  std::vector<AtomExample> examples(static_cast<size_t>(n));
  std::vector<base::Status> st(static_cast<size_t>(n));
  base::ParallelFor(n, [&](int64_t i) {
    base::Rng rng(0);
    st[i] = source.Get(i, false, rng, &examples[i]);
  });
  for (const base::Status& s : st) POSEWATCH_RETURN_IF_ERROR(s.WithContext(what));
  return examples;
}

// The unaugmented targets of every example of `source` (in parallel; the inputs are not kept).
base::StatusOr<std::vector<TargetVector>> LoadTargets(const AtomExampleSource& source, const char* what) {
  const int64_t n = source.size();
  std::vector<TargetVector> targets(static_cast<size_t>(n));
  std::vector<base::Status> st(static_cast<size_t>(n));
  base::ParallelFor(n, [&](int64_t i) {
    base::Rng rng(0);
    AtomExample ex;
    st[i] = source.Get(i, false, rng, &ex);
    targets[i] = ex.targets;
  });
  for (const base::Status& s : st) POSEWATCH_RETURN_IF_ERROR(s.WithContext(what));
  return targets;
}

std::vector<TargetVector> TargetsOf(const std::vector<AtomExample>& examples) {
  std::vector<TargetVector> t;
  t.reserve(examples.size());
  for (const AtomExample& e : examples) t.push_back(e.targets);
  return t;
}

// One training run. The public TrainOnExamples drives it: Resume, then RunEpoch until it says stop, then Finish.
class AtomTrainer {
 public:
  AtomTrainer(const AtomExampleSource& train, const AtomTrainOptions& options, AtomModel* model,
              std::vector<AtomExample> validation, const TargetStats& stats, internal::Communicator* comm)
      : comm_(comm),
        world_(comm != nullptr ? comm->world_size() : 1),
        train_(train),
        options_(options),
        model_(model),
        impl_(internal::AtomModelAccess::impl(*model)),
        net_(*impl_.net),
        validation_(std::move(validation)),
        validation_targets_(TargetsOf(validation_)),
        stats_(stats),
        plan_(internal::PlanEpoch(train.size(), static_cast<int64_t>(options.batch_size) * world_, world_)),
        overlap_preparation_(options.prepare_threads > 0 || base::NumThreads() > at::get_num_threads()),
        prepare_threads_(options.prepare_threads > 0 ? options.prepare_threads
                         : overlap_preparation_      ? base::NumThreads() - at::get_num_threads()
                                                     : base::NumThreads()),
        fingerprint_(MakeFingerprint(options, train.size(), static_cast<int64_t>(validation_.size()))),
        optimizer_(net_.parameters(),
                   torch::optim::AdamWOptions(options.learning_rate).weight_decay(options.weight_decay)),
        averager_(comm, net_.parameters()) {
    summary_.train_examples = train.size();
    summary_.validation_examples = static_cast<int64_t>(validation_.size());
  }

  // Continues from the checkpoint when asked and it exists. Decides whether anything is left to do.
  base::Status Resume() {
    if (options_.resume && base::PathExists(options_.checkpoint_path)) {
      POSEWATCH_ASSIGN_OR_RETURN(const json loaded,
                                 internal::LoadCheckpoint(options_.checkpoint_path, kCheckpointFormat,
                                                          "an ATOM checkpoint", fingerprint_, Parts()));
      try {
        state_.FromJson(loaded, &stats_);
      } catch (const std::exception& e) {
        return base::DataLossError(options_.checkpoint_path + ": checkpoint is incomplete or corrupt: " + e.what());
      }
      summary_.resumed = true;
      POSEWATCH_LOG(kInfo) << "resuming ATOM training from " << options_.checkpoint_path << " at epoch "
                           << state_.epoch + 1 << " step " << state_.step;
    }
    impl_.info.target_stats = stats_;
    POSEWATCH_RETURN_IF_ERROR(AgreeOnStart());
    // bf16 in one process trains in channels-last (learn/nn/channels_last.h); distributed, the collectives want
    // the default layout. After the checkpoint is read, which may bring either layout back.
    channels_last_ = comm_ == nullptr && net_.bf16;
    if (channels_last_) internal::SetConvolutionLayout(net_, torch::MemoryFormat::ChannelsLast);
    summary_.stop_reason = StopReason::kCompleted;
    stop_ = state_.epoch >= options_.epochs;
    // A checkpoint taken after an early stop: nothing left to do.
    if (!stop_ && !state_.history.empty() && PatienceExhausted() && state_.step == 0) {
      stop_ = true;
      summary_.stop_reason = StopReason::kEarlyStopping;
    }
    return base::Status::Ok();
  }

  bool stopped() const { return stop_; }

  // One epoch: train its remaining steps, validate, select, checkpoint. kCancelled when the user stopped it.
  base::Status RunEpoch() {
    const int epoch = state_.epoch;
    const Clock::time_point epoch_start = Clock::now();
    const double lr = internal::CosineLearningRate(options_.learning_rate, options_.final_lr_fraction, epoch,
                                                   options_.epochs);
    internal::SetLearningRate(optimizer_, lr);
    const std::string stage = "train epoch " + std::to_string(epoch + 1) + "/" + std::to_string(options_.epochs);
    StepTimes times;
    POSEWATCH_RETURN_IF_ERROR(TrainSteps(epoch, stage, &times));
    POSEWATCH_ASSIGN_OR_RETURN(const Validation v, ValidateEpoch());
    AtomEpochRecord rec = MakeRecord(epoch, lr, v, times, epoch_start);
    Select(v, &rec);
    state_.history.push_back(rec);
    LogEpoch(rec);
    StartNextEpoch();
    POSEWATCH_RETURN_IF_ERROR(DecideStopOnEveryRank());
    POSEWATCH_RETURN_IF_ERROR(SaveCheckpoint());
    std::ostringstream detail;
    detail << "val r " << FormatR(v.score) << (rec.best ? " (best)" : "");
    bool go = internal::ContinueTraining(options_.progress,
                                         {stage + " validated", plan_.examples, plan_.examples, detail.str()}) &&
              !pending_stop_;
    if (comm_ != nullptr) {
      POSEWATCH_ASSIGN_OR_RETURN(const StepAgreement agreed, Agree(go, 0.0, 0));
      go = agreed.go;
      pending_stop_ = false;
    }
    if (!go && !stop_) {
      return Cancel("after epoch " + std::to_string(epoch + 1), /*save=*/false);  // saved above
    }
    return base::Status::Ok();
  }

  // The model gets the best epoch's weights, the summary and the options.
  AtomTrainSummary Finish() {
    // The model leaves training in the default layout, which every reader of its weights expects.
    if (channels_last_) internal::SetConvolutionLayout(net_, torch::MemoryFormat::Contiguous);
    if (!state_.best_state.empty()) internal::RestoreState(net_, state_.best_state);
    net_.eval();
    summary_.epochs = state_.history;
    summary_.best_epoch = state_.best_epoch;
    summary_.best_validation_score = state_.best_epoch > 0 ? state_.best_score : std::nan("");
    summary_.total_seconds = Seconds(run_start_, Clock::now());
    impl_.info.training_options_json = options_.ToJson();
    impl_.info.training_summary_json = summary_.ToJson();
    return summary_;
  }

 private:
  struct StepTimes {
    double seconds = 0.0;  // in training steps this epoch (this run)
    int64_t examples = 0;
  };

  static json MakeFingerprint(const AtomTrainOptions& options, int64_t n_train, int64_t n_val) {
    json j = internal::Fingerprint(json::parse(options.ToJson()), kFingerprintFields);
    j["train_examples"] = n_train;
    j["validation_examples"] = n_val;
    // The world size sets the global batch; a single-process fingerprint stays what it always was.
    if (options.distributed.enabled()) j["world_size"] = options.distributed.world_size;
    if (options.distributed.enabled() && !options.distributed.sync_batch_norm) j["sync_batch_norm"] = false;
    // What the run computes in, not what was asked ("auto" differs between CPUs); fp32 fingerprints unchanged.
    if (ResolvePrecision(options.precision) == Precision::kBf16) j["precision"] = "bf16";
    return j;
  }

  // Distributed: every rank resumed at the same point (the checkpoint must be visible to all), then rank 0's
  // weights everywhere.
  base::Status AgreeOnStart() {
    return internal::StartTogether(comm_, net_, {static_cast<double>(state_.epoch), static_cast<double>(state_.step)},
                                   "epoch " + std::to_string(state_.epoch + 1) + " step " + std::to_string(state_.step),
                                   options_.checkpoint_path);
  }

  bool IsRankZero() const { return comm_ == nullptr || comm_->rank() == 0; }

  // Every rank's vote (true = go on) and this step's loss and augmented count summed over the ranks.
  struct StepAgreement {
    bool go = true;
    double loss = 0.0;       // mean over the ranks
    int64_t augmented = 0;   // over the ranks
  };
  base::StatusOr<StepAgreement> Agree(bool go, double loss, int64_t augmented) {
    if (comm_ == nullptr) return StepAgreement{go, loss, augmented};
    POSEWATCH_ASSIGN_OR_RETURN(
        const std::vector<double> sum,
        internal::SumAcrossRanks(comm_, {go ? 0.0 : 1.0, loss, static_cast<double>(augmented)}, "ending a step"));
    return StepAgreement{sum[0] == 0.0, sum[1] / world_, static_cast<int64_t>(std::llround(sum[2]))};
  }

  internal::CheckpointParts Parts() { return {&net_, &optimizer_, &state_.best_state}; }

  base::Status SaveCheckpoint() {
    if (options_.checkpoint_path.empty() || !IsRankZero()) return base::Status::Ok();
    return internal::SaveCheckpoint(options_.checkpoint_path, kCheckpointFormat,
                                    state_.ToJson(fingerprint_, stats_), Parts());
  }

  // Saves (unless just saved), finishes with the best weights so far, and returns kCancelled.
  base::Status Cancel(const std::string& where, bool save = true) {
    if (save) POSEWATCH_RETURN_IF_ERROR(SaveCheckpoint());
    summary_.stop_reason = StopReason::kCancelled;
    Finish();
    return base::CancelledError("ATOM training interrupted " + where +
                                internal::CheckpointHint(options_.checkpoint_path));
  }

  bool PatienceExhausted() const {
    return options_.early_stopping_patience > 0 && state_.since_best >= options_.early_stopping_patience;
  }

  std::vector<int64_t> ExampleOrder(int epoch) const {
    return base::Rng(base::Mix64(options_.seed ^ kOrderStreamSalt)).Fork(static_cast<uint64_t>(epoch))
        .Permutation(train_.size());
  }

  // Prepares (augments, in worker threads) and collates the examples of one step.
  Batch PrepareBatch(const std::vector<int64_t>& order, int epoch, int64_t step) const {
    Batch batch;
    const int64_t global_batch = static_cast<int64_t>(options_.batch_size) * world_;
    const int64_t global_begin = step * global_batch;
    batch.global_count = std::min<int64_t>(global_batch, train_.size() - global_begin);
    const internal::Slice mine = internal::RankSlice(comm_, global_begin, batch.global_count);
    const int64_t begin = mine.begin;
    const int64_t count = mine.count;
    std::vector<AtomExample> ex(static_cast<size_t>(count));
    std::vector<base::Status> st(static_cast<size_t>(count));
    base::ParallelFor(
        count, [&](int64_t k) { st[k] = PrepareExample(order[static_cast<size_t>(begin + k)], epoch, &ex[k]); },
        prepare_threads_);
    std::vector<const PackedInput*> inputs;
    std::vector<const TargetVector*> targets;
    for (int64_t k = 0; k < count; ++k) {
      if (!st[k].ok()) {
        batch.status = st[k].WithContext("training example " + std::to_string(order[begin + k]));
        return batch;
      }
      inputs.push_back(&ex[k].input);
      targets.push_back(&ex[k].targets);
      batch.augmented += ex[k].augmented ? 1 : 0;
    }
    const AtomArchitecture& arch = options_.architecture;
    try {
      auto [images, vector] = internal::CollateInputs(inputs, arch.input_size, arch.image_channels(), impl_.device);
      auto [t, m] = CollateTargets(targets, stats_);
      batch.images = images;
      batch.vector = vector;
      batch.targets = t.to(impl_.device);
      batch.mask = m.to(impl_.device);
    } catch (const std::invalid_argument& e) {
      batch.status = base::InvalidArgumentError(std::string("training batch: ") + e.what());
    }
    return batch;
  }

  // Example `index` of epoch `epoch`: mesh augmentation by the source, then the photometric one, each from its
  // own stream of ExampleRng(seed, epoch, index).
  base::Status PrepareExample(int64_t index, int epoch, AtomExample* out) const {
    base::Rng rng = ExampleRng(options_.seed, epoch, index);
    const bool augment = rng.Bernoulli(options_.augmentation.probability) && options_.augmentation.probability > 0.0;
    POSEWATCH_RETURN_IF_ERROR(train_.Get(index, augment, rng, out));
    if (options_.image_augmentation.probability > 0.0) {
      base::Rng image_rng = ExampleRng(options_.seed, epoch, index).Fork(kImageStream);
      if (image_rng.Bernoulli(options_.image_augmentation.probability)) {
        AugmentImage(options_.image_augmentation, image_rng, &out->input);
      }
    }
    return base::Status::Ok();
  }

  // The remaining steps of `epoch`, each batch prepared while the previous one trains (overlap_preparation_) or
  // just before its step.
  base::Status TrainSteps(int epoch, const std::string& stage, StepTimes* times) {
    const std::vector<int64_t> order = ExampleOrder(epoch);
    net_.train();
    auto prepare = [this, &order, epoch](int64_t step) { return PrepareBatch(order, epoch, step); };
    std::future<Batch> next;
    if (overlap_preparation_ && state_.step < plan_.steps) next = std::async(std::launch::async, prepare, state_.step);
    while (state_.step < plan_.steps) {
      const Clock::time_point t0 = Clock::now();
      Batch batch = overlap_preparation_ ? next.get() : prepare(state_.step);
      POSEWATCH_RETURN_IF_ERROR(batch.status);
      if (overlap_preparation_ && state_.step + 1 < plan_.steps) {
        next = std::async(std::launch::async, prepare, state_.step + 1);
      }
      POSEWATCH_ASSIGN_OR_RETURN(const double local_loss, OptimiseStep(batch));
      // Distributed, a stop (Ctrl-C, or the callback's false at the previous step) is this step's vote, so that
      // every rank stops after the same step.
      const bool local_go = !pending_stop_ && !base::CancellationRequested();
      POSEWATCH_ASSIGN_OR_RETURN(const StepAgreement agreed, Agree(local_go, local_loss, batch.augmented));
      state_.loss_sum += agreed.loss;
      state_.loss_steps += 1;
      state_.seen += batch.global_count;
      state_.augmented += agreed.augmented;
      state_.step += 1;
      times->seconds += Seconds(t0, Clock::now());
      times->examples += batch.global_count;
      state_.train_seconds += Seconds(t0, Clock::now());
      std::ostringstream detail;
      detail << "loss " << std::fixed << std::setprecision(3) << state_.loss_sum / state_.loss_steps;
      if (!state_.history.empty()) detail << " val r " << FormatR(state_.history.back().validation_score);
      detail << " " << std::setprecision(1) << (times->seconds > 0 ? times->examples / times->seconds : 0.0)
             << " img/s";
      const bool callback_go = internal::ContinueTraining(options_.progress,
                                                          {stage, state_.seen, plan_.examples, detail.str()});
      if (comm_ != nullptr && !callback_go) pending_stop_ = true;  // voted at the next agreement
      if (!agreed.go || (comm_ == nullptr && !callback_go)) {
        if (next.valid()) next.wait();
        return Cancel("in epoch " + std::to_string(epoch + 1) + " after step " + std::to_string(state_.step));
      }
    }
    return base::Status::Ok();
  }

  // One optimisation step; returns this rank's loss (distributed: its share scaled so that the ranks' mean is
  // the global batch's loss).
  base::StatusOr<double> OptimiseStep(const Batch& batch) {
    optimizer_.zero_grad();
    const torch::Tensor images =
        channels_last_ ? batch.images.contiguous(torch::MemoryFormat::ChannelsLast) : batch.images;
    torch::Tensor pred = net_.forward(images, batch.vector);
    POSEWATCH_ASSIGN_OR_RETURN(torch::Tensor loss, GlobalMaskedMse(comm_, pred, batch.targets, batch.mask));
    loss.backward();
    POSEWATCH_RETURN_IF_ERROR(averager_.Finish());
    optimizer_.step();
    return loss.item<double>();
  }

  // The validation split's predictions (raw units) scored against its targets.
  base::StatusOr<Validation> ValidateEpoch() {
    if (!options_.distributed.sync_batch_norm) POSEWATCH_RETURN_IF_ERROR(internal::BroadcastBuffers(comm_, net_));
    net_.eval();
    const int64_t n_val = static_cast<int64_t>(validation_.size());
    // Distributed: each rank predicts its slice; the others' rows are zero, so the sum over ranks is every row.
    const internal::Slice mine = internal::RankSlice(comm_, 0, n_val);
    std::vector<TargetVector> predictions(static_cast<size_t>(n_val), TargetVector{});
    {
      c10::InferenceMode guard;
      for (int64_t start = mine.begin; start < mine.begin + mine.count; start += options_.eval_batch_size) {
        const int64_t n = std::min<int64_t>(options_.eval_batch_size, mine.begin + mine.count - start);
        std::vector<const PackedInput*> ptrs;
        for (int64_t k = 0; k < n; ++k) ptrs.push_back(&validation_[static_cast<size_t>(start + k)].input);
        POSEWATCH_ASSIGN_OR_RETURN(std::vector<TargetVector> p, model_->PredictPacked(ptrs));
        std::copy(p.begin(), p.end(), predictions.begin() + start);
      }
    }
    if (comm_ != nullptr) {
      std::vector<double> flat;
      for (const TargetVector& p : predictions) flat.insert(flat.end(), p.begin(), p.end());
      POSEWATCH_ASSIGN_OR_RETURN(flat, internal::SumAcrossRanks(comm_, flat, "gathering validation predictions"));
      for (size_t i = 0; i < predictions.size(); ++i) {
        for (int t = 0; t < kNumTargets; ++t) predictions[i][t] = flat[i * kNumTargets + t];
      }
    }
    return ScoreValidation(predictions, validation_targets_, stats_, options_.selection_targets);
  }

  AtomEpochRecord MakeRecord(int epoch, double lr, const Validation& v, const StepTimes& times,
                             Clock::time_point epoch_start) const {
    AtomEpochRecord rec;
    rec.epoch = epoch + 1;
    rec.learning_rate = lr;
    rec.train_loss = state_.loss_steps > 0 ? state_.loss_sum / state_.loss_steps : std::nan("");
    rec.validation_loss = v.loss;
    rec.validation_pearson = v.pearson;
    rec.validation_score = v.score;
    rec.augmented_fraction = state_.seen > 0 ? static_cast<double>(state_.augmented) / state_.seen : 0.0;
    rec.images_per_s = times.seconds > 0 ? times.examples / times.seconds : 0.0;
    rec.seconds = Seconds(epoch_start, Clock::now());
    return rec;
  }

  // Best-epoch selection from the selection start on (AtomTrainOptions::selection_start_fraction).
  void Select(const Validation& v, AtomEpochRecord* rec) {
    const int first_candidate =
        std::max(1, static_cast<int>(std::ceil(options_.selection_start_fraction * options_.epochs - 1e-9)));
    if (rec->epoch < first_candidate) return;  // too early to be selected; not counted for early stopping
    if (v.score > state_.best_score) {
      state_.best_score = v.score;
      state_.best_epoch = rec->epoch;
      state_.best_state = internal::SnapshotState(net_);
      state_.since_best = 0;
      rec->best = true;
    } else {
      state_.since_best += 1;
    }
  }

  void LogEpoch(const AtomEpochRecord& rec) const {
    const TargetVector& r = rec.validation_pearson;
    POSEWATCH_LOG(kInfo) << "ATOM epoch " << rec.epoch << "/" << options_.epochs << ": train loss "
                         << FormatR(rec.train_loss) << ", validation r (iou, mpjpe, rec, shape) " << FormatR(r[0])
                         << " " << FormatR(r[1]) << " " << FormatR(r[2]) << " " << FormatR(r[3]) << ", score "
                         << FormatR(rec.validation_score) << (rec.best ? " (best)" : "") << ", " << std::fixed
                         << std::setprecision(1) << rec.images_per_s << " img/s, " << rec.seconds << " s";
  }

  void StartNextEpoch() {
    state_.epoch += 1;
    state_.step = 0;
    state_.loss_sum = 0.0;
    state_.loss_steps = 0;
    state_.augmented = 0;
    state_.seen = 0;
  }

  // Rank 0's decision (its clock decides the time budget) on every rank.
  base::Status DecideStopOnEveryRank() {
    DecideStop();
    if (comm_ == nullptr) return base::Status::Ok();
    std::vector<double> decision = {IsRankZero() && stop_ ? 1.0 : 0.0,
                                    IsRankZero() ? static_cast<double>(summary_.stop_reason) : 0.0};
    POSEWATCH_ASSIGN_OR_RETURN(decision, internal::SumAcrossRanks(comm_, decision, "agreeing whether to stop"));
    stop_ = decision[0] != 0.0;
    summary_.stop_reason = static_cast<StopReason>(static_cast<int>(decision[1]));
    return base::Status::Ok();
  }

  void DecideStop() {
    if (state_.epoch >= options_.epochs) {
      stop_ = true;
    } else if (PatienceExhausted()) {
      stop_ = true;
      summary_.stop_reason = StopReason::kEarlyStopping;
    } else if (options_.max_train_seconds > 0 && state_.train_seconds >= options_.max_train_seconds) {
      stop_ = true;
      summary_.stop_reason = StopReason::kTimeBudget;
    }
  }

  internal::Communicator* const comm_;  // null: one process
  const int world_;
  const AtomExampleSource& train_;
  const AtomTrainOptions& options_;
  AtomModel* model_;
  AtomModel::Impl& impl_;
  internal::AtomNetImpl& net_;
  const std::vector<AtomExample> validation_;
  const std::vector<TargetVector> validation_targets_;
  TargetStats stats_;
  const internal::EpochPlan plan_;
  // Whether the next batch is prepared while a step runs: only on cores that LibTorch's threads leave free. When
  // they use every core (the default), an overlapping preparation takes cores from the step's threads, which
  // then wait for each other at every operation, and the step slows by more than the preparation costs (README
  // "Mixed precision").
  const bool overlap_preparation_;
  const int prepare_threads_;
  const json fingerprint_;
  internal::FusedAdamW optimizer_;
  const Clock::time_point run_start_ = Clock::now();
  internal::GradientAverager averager_;
  TrainerState state_;
  AtomTrainSummary summary_;
  bool stop_ = false;
  bool pending_stop_ = false;  // distributed: the callback asked to stop; voted at the next agreement
  bool channels_last_ = false;  // the convolutions' weights and the images in NHWC (see Resume)
};

}  // namespace

base::StatusOr<std::vector<TargetVector>> PredictExamples(const AtomModel& model, const AtomExampleSource& source,
                                                          int batch_size) {
  if (batch_size < 1) return base::InvalidArgumentError("PredictExamples: batch_size must be >= 1");
  std::vector<TargetVector> out;
  out.reserve(static_cast<size_t>(source.size()));
  for (int64_t start = 0; start < source.size(); start += batch_size) {
    const int64_t n = std::min<int64_t>(batch_size, source.size() - start);
    std::vector<AtomExample> examples(static_cast<size_t>(n));
    std::vector<base::Status> status(static_cast<size_t>(n));
    base::ParallelFor(n, [&](int64_t k) {
      base::Rng rng(0);
      status[k] = source.Get(start + k, false, rng, &examples[k]);
    });
    std::vector<const PackedInput*> ptrs;
    for (int64_t k = 0; k < n; ++k) {
      POSEWATCH_RETURN_IF_ERROR(status[k]);
      ptrs.push_back(&examples[k].input);
    }
    POSEWATCH_ASSIGN_OR_RETURN(std::vector<TargetVector> pred, model.PredictPacked(ptrs));
    out.insert(out.end(), pred.begin(), pred.end());
  }
  return out;
}

base::StatusOr<AtomTrainSummary> TrainOnExamples(const AtomExampleSource& train, const AtomExampleSource& validation,
                                                 const AtomTrainOptions& options, AtomModel* model) {
  POSEWATCH_RETURN_IF_ERROR(CheckInputs(train, validation, options, model));
  EnsureTorchThreadsConfigured();
  POSEWATCH_ASSIGN_OR_RETURN(std::unique_ptr<internal::Communicator> comm,
                             internal::Communicator::Connect(options.distributed));
  // Unaugmented targets of both splits (for statistics and validation) and the validation inputs, once.
  POSEWATCH_ASSIGN_OR_RETURN(const std::vector<TargetVector> train_targets, LoadTargets(train, "training example"));
  const TargetStats stats = ComputeTargetStats(train_targets);
  POSEWATCH_ASSIGN_OR_RETURN(std::vector<AtomExample> val_examples, LoadUnaugmented(validation, "validation example"));
  AtomTrainSummary summary;
  model->set_precision(options.precision);
  try {
    internal::ScopedSyncBatchNorm sync_batch_norm(options.distributed.sync_batch_norm ? comm.get() : nullptr);
    AtomTrainer trainer(train, options, model, std::move(val_examples), stats, comm.get());
    POSEWATCH_RETURN_IF_ERROR(trainer.Resume());
    while (!trainer.stopped()) POSEWATCH_RETURN_IF_ERROR(trainer.RunEpoch());
    summary = trainer.Finish();
  } catch (const std::exception& e) {
    return internal::TorchError("ATOM training", e);
  }
  if (options.remove_checkpoint_when_done && !options.checkpoint_path.empty() && options.distributed.rank == 0) {
    std::error_code ec;
    std::filesystem::remove(options.checkpoint_path, ec);
  }
  return summary;
}

}  // namespace posewatch::learn
