#include "posewatch/learn/atom_trainer.h"

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <future>
#include <iomanip>
#include <sstream>

#include "learn/atom_net.h"
#include "posewatch/base/file.h"
#include "posewatch/base/logging.h"
#include "posewatch/base/threads.h"
#include "posewatch/learn/torch_runtime.h"

namespace posewatch::learn {
namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

constexpr uint64_t kExampleStreamSalt = 0x41544f4d41554721ULL;  // "ATOMAUG!"
constexpr uint64_t kOrderStreamSalt = 0x41544f4d4f524452ULL;    // "ATOMORDR"
constexpr uint64_t kImageStream = 0x494d4147u;  // "IMAG": photometric augmentation, independent of the mesh's
constexpr const char* kCheckpointFormat = "posewatch-atom-checkpoint";

double Seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

json NumberOrNull(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }
double NumberOr(const json& j, double fallback) { return j.is_number() ? j.get<double>() : fallback; }

json TargetsJson(const TargetVector& v) {
  json a = json::array();
  for (double x : v) a.push_back(NumberOrNull(x));
  return a;
}
TargetVector TargetsFrom(const json& a) {
  TargetVector v = NaNTargets();
  for (int t = 0; t < kNumTargets && t < static_cast<int>(a.size()); ++t) v[t] = NumberOr(a[t], v[t]);
  return v;
}

json EpochJson(const EpochRecord& r) {
  return {{"epoch", r.epoch},
          {"learning_rate", r.learning_rate},
          {"train_loss", NumberOrNull(r.train_loss)},
          {"validation_loss", NumberOrNull(r.validation_loss)},
          {"validation_pearson", TargetsJson(r.validation_pearson)},
          {"validation_score", NumberOrNull(r.validation_score)},
          {"augmented_fraction", r.augmented_fraction},
          {"images_per_s", r.images_per_s},
          {"seconds", r.seconds},
          {"best", r.best}};
}

EpochRecord EpochFrom(const json& j) {
  EpochRecord r;
  r.epoch = j.at("epoch").get<int>();
  r.learning_rate = j.at("learning_rate").get<double>();
  r.train_loss = NumberOr(j.at("train_loss"), std::nan(""));
  r.validation_loss = NumberOr(j.at("validation_loss"), std::nan(""));
  r.validation_pearson = TargetsFrom(j.at("validation_pearson"));
  r.validation_score = NumberOr(j.at("validation_score"), std::nan(""));
  r.augmented_fraction = j.at("augmented_fraction").get<double>();
  r.images_per_s = j.at("images_per_s").get<double>();
  r.seconds = j.at("seconds").get<double>();
  r.best = j.at("best").get<bool>();
  return r;
}

// The options that determine the trajectory of a run; a checkpoint resumes only a run with the same ones.
json Fingerprint(const TrainOptions& options, int64_t train_size, int64_t validation_size) {
  json j = json::parse(options.ToJson());
  for (const char* k : {"checkpoint_path", "resume", "remove_checkpoint_when_done", "prepare_threads",
                        "max_train_seconds", "eval_batch_size"}) {
    j.erase(k);
  }
  j["train_examples"] = train_size;
  j["validation_examples"] = validation_size;
  return j;
}

// A status message listing the first key whose values differ.
std::string FirstDifference(const json& a, const json& b, const std::string& prefix = "") {
  if (a.is_object() && b.is_object()) {
    for (auto it = a.begin(); it != a.end(); ++it) {
      if (!b.contains(it.key())) return prefix + it.key() + " (missing in the checkpoint)";
      std::string d = FirstDifference(it.value(), b.at(it.key()), prefix + it.key() + ".");
      if (!d.empty()) return d;
    }
    for (auto it = b.begin(); it != b.end(); ++it) {
      if (!a.contains(it.key())) return prefix + it.key() + " (only in the checkpoint)";
    }
    return "";
  }
  if (a != b) {
    std::string key = prefix.empty() ? std::string("value") : prefix.substr(0, prefix.size() - 1);
    return key + ": this run has " + a.dump() + ", the checkpoint " + b.dump();
  }
  return "";
}

double CosineLearningRate(const TrainOptions& o, int epoch) {
  if (o.epochs <= 1) return o.learning_rate;
  const double lo = o.learning_rate * o.final_lr_fraction;
  const double t = static_cast<double>(epoch) / static_cast<double>(o.epochs - 1);
  return lo + 0.5 * (o.learning_rate - lo) * (1.0 + std::cos(M_PI * t));
}

// A batch ready for the network.
struct Batch {
  torch::Tensor images, vector, targets, mask;
  int64_t augmented = 0;
  base::Status status;
};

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
  std::vector<EpochRecord> history;
  std::vector<torch::Tensor> best_state;
};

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

// Validation loss (standardised) and per-target Pearson correlation in raw units.
struct Validation {
  double loss = 0.0;
  TargetVector pearson = NaNTargets();
  double score = 0.0;
};

Validation Validate(const std::vector<TargetVector>& predictions, const std::vector<TargetVector>& truth,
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
    v.pearson[t] = PearsonCorrelation(a, b);
  }
  double sum = 0.0;
  int count = 0;
  if (selection.empty()) {
    for (int t = 0; t < kNumTargets; ++t) {
      if (std::isfinite(v.pearson[t])) {
        sum += v.pearson[t];
        ++count;
      }
    }
  } else {
    for (Target t : selection) {
      const double r = v.pearson[static_cast<int>(t)];
      if (std::isfinite(r)) {
        sum += r;
        ++count;
      }
    }
  }
  // Without a computable correlation the score falls back to the negative validation loss.
  v.score = count > 0 ? sum / count : (std::isfinite(v.loss) ? -v.loss : 0.0);
  return v;
}

class CheckpointIo {
 public:
  static base::Status Save(const std::string& path, const json& fingerprint, const TrainerState& s,
                           const TargetStats& stats, internal::AtomNetImpl& net, torch::optim::Optimizer& opt) {
    POSEWATCH_ASSIGN_OR_RETURN(base::AtomicFile file, base::AtomicFile::Create(path));
    try {
      torch::serialize::OutputArchive archive;
      torch::serialize::OutputArchive model_archive, optimizer_archive, best_archive;
      net.save(model_archive);
      opt.save(optimizer_archive);
      for (size_t i = 0; i < s.best_state.size(); ++i) best_archive.write("t" + std::to_string(i), s.best_state[i]);
      archive.write("model", model_archive);
      archive.write("optimizer", optimizer_archive);
      archive.write("best", best_archive);
      json state;
      state["format"] = kCheckpointFormat;
      state["fingerprint"] = fingerprint;
      state["epoch"] = s.epoch;
      state["step"] = s.step;
      state["loss_sum"] = s.loss_sum;
      state["loss_steps"] = s.loss_steps;
      state["augmented"] = s.augmented;
      state["seen"] = s.seen;
      state["train_seconds"] = s.train_seconds;
      state["best_score"] = NumberOrNull(s.best_score);
      state["best_epoch"] = s.best_epoch;
      state["since_best"] = s.since_best;
      state["best_tensors"] = s.best_state.size();
      state["target_mean"] = TargetsJson(stats.mean);
      state["target_stddev"] = TargetsJson(stats.stddev);
      json hist = json::array();
      for (const EpochRecord& r : s.history) hist.push_back(EpochJson(r));
      state["history"] = hist;
      archive.write("state", c10::IValue(state.dump()));
      archive.save_to(file.temp_path());
    } catch (const std::exception& e) {
      return internal::TorchError(path + ": writing the checkpoint", e);
    }
    return file.Commit();
  }

  static base::Status Load(const std::string& path, const json& fingerprint, TrainerState* s, TargetStats* stats,
                           internal::AtomNetImpl& net, torch::optim::Optimizer& opt) {
    torch::serialize::InputArchive archive;
    POSEWATCH_ASSIGN_OR_RETURN(const std::string text,
                               internal::OpenCheckpoint(path, kCheckpointFormat, "an ATOM checkpoint", &archive));
    const json state = json::parse(text);
    // OpenCheckpoint checked the format only: a missing fingerprint would throw out of here (issue 15).
    if (!state.contains("fingerprint") || !state.at("fingerprint").is_object()) {
      return base::DataLossError(path + ": checkpoint is incomplete or corrupt: key 'state.fingerprint' missing");
    }
    const std::string diff = FirstDifference(fingerprint, state.at("fingerprint"));
    if (!diff.empty()) {
      return base::FailedPreconditionError(path + ": the checkpoint belongs to a different run: " + diff +
                                           " (remove it or run without --resume)");
    }
    try {
      s->epoch = state.at("epoch").get<int>();
      s->step = state.at("step").get<int64_t>();
      s->loss_sum = state.at("loss_sum").get<double>();
      s->loss_steps = state.at("loss_steps").get<int64_t>();
      s->augmented = state.at("augmented").get<int64_t>();
      s->seen = state.at("seen").get<int64_t>();
      s->train_seconds = state.at("train_seconds").get<double>();
      s->best_score = NumberOr(state.at("best_score"), -std::numeric_limits<double>::infinity());
      s->best_epoch = state.at("best_epoch").get<int>();
      s->since_best = state.at("since_best").get<int>();
      stats->mean = TargetsFrom(state.at("target_mean"));
      stats->stddev = TargetsFrom(state.at("target_stddev"));
      s->history.clear();
      for (const json& r : state.at("history")) s->history.push_back(EpochFrom(r));
      const size_t best_tensors = state.at("best_tensors").get<size_t>();
      torch::serialize::InputArchive model_archive, optimizer_archive, best_archive;
      archive.read("model", model_archive);
      archive.read("optimizer", optimizer_archive);
      archive.read("best", best_archive);
      net.load(model_archive);
      opt.load(optimizer_archive);
      s->best_state.clear();
      for (size_t i = 0; i < best_tensors; ++i) {
        torch::Tensor t;
        best_archive.read("t" + std::to_string(i), t, /*is_buffer=*/false);
        s->best_state.push_back(t.detach().clone());
      }
    } catch (const std::exception& e) {
      return base::DataLossError(path + ": checkpoint is incomplete or corrupt: " +
                                 internal::TorchError("", e).message());
    }
    return base::Status::Ok();
  }
};

std::string FormatR(double r) {
  if (!std::isfinite(r)) return "  n/a";
  std::ostringstream os;
  os << std::fixed << std::setprecision(3) << r;
  return os.str();
}

}  // namespace

std::string_view ToString(Ablation ablation) {
  switch (ablation) {
    case Ablation::kNone: return "none";
    case Ablation::kNoAug: return "noAug";
    case Ablation::kNoJoint: return "noJoint";
    case Ablation::kNoMask: return "noMask";
  }
  return "unknown";
}

base::StatusOr<Ablation> AblationFromString(std::string_view name) {
  std::string n(name);
  std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return std::tolower(c); });
  if (n == "none") return Ablation::kNone;
  if (n == "noaug") return Ablation::kNoAug;
  if (n == "nojoint") return Ablation::kNoJoint;
  if (n == "nomask") return Ablation::kNoMask;
  return base::InvalidArgumentError("ablation '" + std::string(name) + "' is not one of none, noAug, noJoint, noMask");
}

base::Rng ExampleRng(uint64_t seed, int epoch, int64_t index) {
  return base::Rng(base::Mix64(seed ^ kExampleStreamSalt))
      .Fork(static_cast<uint64_t>(epoch))
      .Fork(static_cast<uint64_t>(index));
}

base::Status AugmentOptions::Validate() const {
  auto range = [](const char* name, double v, double lo, double hi) -> base::Status {
    if (!(v >= lo && v <= hi)) {
      std::ostringstream os;
      os << "AugmentOptions." << name << ": expected a value in [" << lo << ", " << hi << "], found " << v;
      return base::InvalidArgumentError(os.str());
    }
    return base::Status::Ok();
  };
  POSEWATCH_RETURN_IF_ERROR(range("probability", probability, 0.0, 1.0));
  POSEWATCH_RETURN_IF_ERROR(range("pose_sigma_rad", pose_sigma_rad, 0.0, 1.0));
  POSEWATCH_RETURN_IF_ERROR(range("global_sigma_rad", global_sigma_rad, 0.0, 1.0));
  POSEWATCH_RETURN_IF_ERROR(range("betas_sigma", betas_sigma, 0.0, 3.0));
  POSEWATCH_RETURN_IF_ERROR(range("camera_scale_sigma", camera_scale_sigma, 0.0, 1.0));
  POSEWATCH_RETURN_IF_ERROR(range("camera_translation_sigma", camera_translation_sigma, 0.0, 1.0));
  POSEWATCH_RETURN_IF_ERROR(range("turn_probability", turn_probability, 0.0, 1.0));
  POSEWATCH_RETURN_IF_ERROR(range("turn_jitter_rad", turn_jitter_rad, 0.0, 0.5 * M_PI));
  return base::Status::Ok();
}

base::Status ImageAugmentOptions::Validate() const {
  auto range = [](const char* name, double v, double lo, double hi, bool open_lo = false) -> base::Status {
    if (!(v <= hi && (open_lo ? v > lo : v >= lo))) {
      std::ostringstream os;
      os << "ImageAugmentOptions." << name << ": expected a value in " << (open_lo ? "(" : "[") << lo << ", " << hi
         << "], found " << v;
      return base::InvalidArgumentError(os.str());
    }
    return base::Status::Ok();
  };
  POSEWATCH_RETURN_IF_ERROR(range("probability", probability, 0.0, 1.0));
  POSEWATCH_RETURN_IF_ERROR(range("min_scale", min_scale, 0.0, 1.0, true));
  POSEWATCH_RETURN_IF_ERROR(range("contrast", contrast, 0.0, 0.999));
  POSEWATCH_RETURN_IF_ERROR(range("brightness", brightness, 0.0, 1.0));
  POSEWATCH_RETURN_IF_ERROR(range("noise_max", noise_max, 0.0, 64.0));
  return base::Status::Ok();
}

void AugmentImage(const ImageAugmentOptions& o, base::Rng& rng, PackedInput* input) {
  const int s = input->size;
  if (s < 2 || input->pixels.size() < static_cast<size_t>(s) * s) return;
  cv::Mat grey(s, s, CV_8UC1, input->pixels.data());
  const double scale = rng.Uniform(o.min_scale, 1.0);
  const double contrast = 1.0 + o.contrast * rng.Uniform(-1.0, 1.0);
  const double brightness = 255.0 * o.brightness * rng.Uniform(-1.0, 1.0);
  const double noise = o.noise_max * rng.Uniform();
  const int small = std::max(2, static_cast<int>(std::lround(s * scale)));
  if (small < s) {
    cv::Mat low;
    cv::resize(grey, low, cv::Size(small, small), 0, 0, cv::INTER_AREA);
    cv::resize(low, grey, cv::Size(s, s), 0, 0, cv::INTER_LINEAR);
  }
  const double mean = cv::mean(grey)[0];
  base::Rng noise_rng = rng.Fork(1);
  for (int k = 0; k < s * s; ++k) {
    double v = (grey.data[k] - mean) * contrast + mean + brightness;
    if (noise > 0.0) v += noise * noise_rng.Normal();
    grey.data[k] = static_cast<uint8_t>(std::clamp(std::lround(v), 0L, 255L));
  }
}

base::Status TrainOptions::Validate() const {
  POSEWATCH_RETURN_IF_ERROR(architecture.Validate());
  POSEWATCH_RETURN_IF_ERROR(augmentation.Validate());
  POSEWATCH_RETURN_IF_ERROR(image_augmentation.Validate());
  auto fail = [](const std::string& field, const std::string& expected, double found) {
    std::ostringstream os;
    os << "TrainOptions." << field << ": expected " << expected << ", found " << found;
    return base::InvalidArgumentError(os.str());
  };
  if (epochs < 1 || epochs > 10000) return fail("epochs", "an integer in [1, 10000]", epochs);
  if (batch_size < 2 || batch_size > 4096) return fail("batch_size", "an integer in [2, 4096]", batch_size);
  if (!(learning_rate > 0.0 && learning_rate <= 1.0)) return fail("learning_rate", "a value in (0, 1]", learning_rate);
  if (!(weight_decay >= 0.0 && weight_decay < 1.0)) return fail("weight_decay", "a value in [0, 1)", weight_decay);
  if (!(final_lr_fraction >= 0.0 && final_lr_fraction <= 1.0)) {
    return fail("final_lr_fraction", "a value in [0, 1]", final_lr_fraction);
  }
  if (early_stopping_patience < 0 || early_stopping_patience > 1000) {
    return fail("early_stopping_patience", "an integer in [0, 1000]", early_stopping_patience);
  }
  if (!(selection_start_fraction >= 0.0 && selection_start_fraction <= 1.0)) {
    return fail("selection_start_fraction", "a value in [0, 1]", selection_start_fraction);
  }
  if (!(max_train_seconds >= 0.0) || !std::isfinite(max_train_seconds)) {
    return fail("max_train_seconds", "a finite value >= 0", max_train_seconds);
  }
  if (prepare_threads < 0 || prepare_threads > 256) return fail("prepare_threads", "an integer in [0, 256]", prepare_threads);
  if (eval_batch_size < 1 || eval_batch_size > 4096) return fail("eval_batch_size", "an integer in [1, 4096]", eval_batch_size);
  if (resume && checkpoint_path.empty()) {
    return base::InvalidArgumentError("TrainOptions.resume: requires a checkpoint_path");
  }
  if (ablation == Ablation::kNoMask && architecture.use_mask) {
    return base::InvalidArgumentError("TrainOptions.ablation: noMask requires architecture.use_mask = false "
                                      "(call ApplyAblation)");
  }
  if (ablation == Ablation::kNoJoint && architecture.use_joints) {
    return base::InvalidArgumentError("TrainOptions.ablation: noJoint requires architecture.use_joints = false "
                                      "(call ApplyAblation)");
  }
  if (ablation == Ablation::kNoAug && augmentation.probability != 0.0) {
    return base::InvalidArgumentError("TrainOptions.ablation: noAug requires augmentation.probability = 0 "
                                      "(call ApplyAblation)");
  }
  return base::Status::Ok();
}

std::string TrainOptions::ToJson() const {
  json j;
  j["architecture"] = {{"backbone", std::string(ToString(architecture.backbone))},
                       {"input_size", architecture.input_size},
                       {"base_width", architecture.base_width},
                       {"use_mask", architecture.use_mask},
                       {"use_joints", architecture.use_joints},
                       {"head_hidden", architecture.head_hidden}};
  j["ablation"] = std::string(ToString(ablation));
  j["augmentation"] = {{"probability", augmentation.probability},
                       {"pose_sigma_rad", augmentation.pose_sigma_rad},
                       {"global_sigma_rad", augmentation.global_sigma_rad},
                       {"betas_sigma", augmentation.betas_sigma},
                       {"random_strength", augmentation.random_strength},
                       {"camera_scale_sigma", augmentation.camera_scale_sigma},
                       {"camera_translation_sigma", augmentation.camera_translation_sigma},
                       {"turn_probability", augmentation.turn_probability},
                       {"turn_jitter_rad", augmentation.turn_jitter_rad}};
  j["image_augmentation"] = {{"probability", image_augmentation.probability},
                             {"min_scale", image_augmentation.min_scale},
                             {"contrast", image_augmentation.contrast},
                             {"brightness", image_augmentation.brightness},
                             {"noise_max", image_augmentation.noise_max}};
  j["epochs"] = epochs;
  j["batch_size"] = batch_size;
  j["learning_rate"] = learning_rate;
  j["weight_decay"] = weight_decay;
  j["final_lr_fraction"] = final_lr_fraction;
  j["early_stopping_patience"] = early_stopping_patience;
  j["selection_start_fraction"] = selection_start_fraction;
  j["max_train_seconds"] = max_train_seconds;
  json sel = json::array();
  for (Target t : selection_targets) sel.push_back(std::string(ToString(t)));
  j["selection_targets"] = sel;
  j["seed"] = seed;
  j["prepare_threads"] = prepare_threads;
  j["eval_batch_size"] = eval_batch_size;
  j["checkpoint_path"] = checkpoint_path;
  j["resume"] = resume;
  j["remove_checkpoint_when_done"] = remove_checkpoint_when_done;
  return j.dump();
}

void ApplyAblation(Ablation ablation, TrainOptions* options) {
  options->ablation = ablation;
  switch (ablation) {
    case Ablation::kNone: break;
    case Ablation::kNoAug: options->augmentation.probability = 0.0; break;
    case Ablation::kNoJoint: options->architecture.use_joints = false; break;
    case Ablation::kNoMask: options->architecture.use_mask = false; break;
  }
}

double PearsonCorrelation(const std::vector<double>& a, const std::vector<double>& b) {
  const size_t n = std::min(a.size(), b.size());
  double sa = 0.0, sb = 0.0;
  int64_t m = 0;
  for (size_t i = 0; i < n; ++i) {
    if (!std::isfinite(a[i]) || !std::isfinite(b[i])) continue;
    sa += a[i];
    sb += b[i];
    ++m;
  }
  if (m < 3) return std::nan("");
  const double ma = sa / m, mb = sb / m;
  double cab = 0.0, caa = 0.0, cbb = 0.0;
  for (size_t i = 0; i < n; ++i) {
    if (!std::isfinite(a[i]) || !std::isfinite(b[i])) continue;
    cab += (a[i] - ma) * (b[i] - mb);
    caa += (a[i] - ma) * (a[i] - ma);
    cbb += (b[i] - mb) * (b[i] - mb);
  }
  if (caa <= 0.0 || cbb <= 0.0) return std::nan("");
  return cab / std::sqrt(caa * cbb);
}

std::string TrainSummary::BriefReport() const {
  std::ostringstream os;
  os << "ATOM training: " << epochs.size() << " epoch(s) on " << train_examples << " examples ("
     << validation_examples << " validation), best epoch " << best_epoch << " with validation score "
     << FormatR(best_validation_score) << ", stopped: " << stop_reason << ", " << std::fixed << std::setprecision(1)
     << total_seconds << " s" << (resumed ? " (resumed)" : "");
  return os.str();
}

std::string TrainSummary::FullReport() const {
  std::ostringstream os;
  os << "epoch        lr  train_loss  val_loss  r_iou r_mpjpe  r_rec r_shape  score  aug%   img/s  time_s\n";
  for (const EpochRecord& r : epochs) {
    char line[256];
    std::snprintf(line, sizeof(line), "%5d  %8.2e  %10.4f  %8.4f  %5s  %6s %6s  %6s %6s  %4.0f  %6.1f  %6.1f%s\n",
                  r.epoch, r.learning_rate, r.train_loss, r.validation_loss,
                  FormatR(r.validation_pearson[0]).c_str(), FormatR(r.validation_pearson[1]).c_str(),
                  FormatR(r.validation_pearson[2]).c_str(), FormatR(r.validation_pearson[3]).c_str(),
                  FormatR(r.validation_score).c_str(), 100.0 * r.augmented_fraction, r.images_per_s, r.seconds,
                  r.best ? "  *" : "");
    os << line;
  }
  os << BriefReport() << "\n";
  return os.str();
}

std::string TrainSummary::ToJson() const {
  json j;
  json rows = json::array();
  for (const EpochRecord& r : epochs) rows.push_back(EpochJson(r));
  j["epochs"] = rows;
  j["best_epoch"] = best_epoch;
  j["best_validation_score"] = NumberOrNull(best_validation_score);
  j["stop_reason"] = stop_reason;
  j["train_examples"] = train_examples;
  j["validation_examples"] = validation_examples;
  j["total_seconds"] = total_seconds;
  j["resumed"] = resumed;
  return j.dump();
}

base::StatusOr<TrainSummary> TrainSummary::FromJson(const std::string& json_text) {
  json j = json::parse(json_text, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return base::DataLossError("training summary is not a JSON object");
  TrainSummary s;
  try {
    for (const json& r : j.at("epochs")) s.epochs.push_back(EpochFrom(r));
    s.best_epoch = j.at("best_epoch").get<int>();
    s.best_validation_score = NumberOr(j.at("best_validation_score"), std::nan(""));
    s.stop_reason = j.at("stop_reason").get<std::string>();
    s.train_examples = j.at("train_examples").get<int64_t>();
    s.validation_examples = j.at("validation_examples").get<int64_t>();
    s.total_seconds = j.at("total_seconds").get<double>();
    s.resumed = j.at("resumed").get<bool>();
  } catch (const json::exception& e) {
    return base::DataLossError(std::string("training summary: ") + e.what());
  }
  return s;
}

base::StatusOr<std::vector<TargetVector>> PredictExamples(const AtomModel& model, const AtomExampleSource& source,
                                                          int batch_size) {
  if (batch_size < 1) return base::InvalidArgumentError("PredictExamples: batch_size must be >= 1");
  std::vector<TargetVector> out;
  out.reserve(static_cast<size_t>(source.size()));
  base::Rng unused(0);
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

base::StatusOr<TrainSummary> TrainOnExamples(const AtomExampleSource& train, const AtomExampleSource& validation,
                                             const TrainOptions& options, AtomModel* model) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  if (model == nullptr) return base::InvalidArgumentError("TrainOnExamples: model is null");
  const AtomArchitecture& arch = model->info().architecture;
  if (arch != options.architecture) {
    return base::InvalidArgumentError("TrainOnExamples: the model's architecture differs from "
                                      "TrainOptions.architecture");
  }
  const int64_t n_train = train.size();
  const int64_t n_val = validation.size();
  if (n_train < 2) {
    return base::InvalidArgumentError("TrainOnExamples: the training split has " + std::to_string(n_train) +
                                      " example(s), expected >= 2");
  }
  if (n_val < 1) return base::InvalidArgumentError("TrainOnExamples: the validation split is empty");
  EnsureTorchThreadsConfigured();
  const Clock::time_point run_start = Clock::now();
  const int prepare_threads = options.prepare_threads > 0 ? options.prepare_threads
                                                          : std::max(1, base::NumThreads() / 2);

  // Unaugmented targets of both splits (for statistics and validation) and the validation inputs, once.
  std::vector<TargetVector> train_targets(static_cast<size_t>(n_train));
  {
    std::vector<base::Status> st(static_cast<size_t>(n_train));
    base::ParallelFor(n_train, [&](int64_t i) {
      base::Rng rng(0);
      AtomExample ex;
      st[i] = train.Get(i, false, rng, &ex);
      train_targets[i] = ex.targets;
    });
    for (const base::Status& s : st) POSEWATCH_RETURN_IF_ERROR(s.WithContext("training example"));
  }
  std::vector<AtomExample> val_examples(static_cast<size_t>(n_val));
  {
    std::vector<base::Status> st(static_cast<size_t>(n_val));
    base::ParallelFor(n_val, [&](int64_t i) {
      base::Rng rng(0);
      st[i] = validation.Get(i, false, rng, &val_examples[i]);
    });
    for (const base::Status& s : st) POSEWATCH_RETURN_IF_ERROR(s.WithContext("validation example"));
  }
  std::vector<TargetVector> val_targets;
  for (const AtomExample& e : val_examples) val_targets.push_back(e.targets);
  TargetStats stats = ComputeTargetStats(train_targets);

  internal::AtomModelAccess::impl(*model);
  AtomModel::Impl& impl = internal::AtomModelAccess::impl(*model);
  internal::AtomNetImpl& net = *impl.net;
  const torch::Device device = impl.device;
  const json fingerprint = Fingerprint(options, n_train, n_val);

  const int64_t full_steps = n_train / options.batch_size;
  const int64_t remainder = n_train % options.batch_size;
  const int64_t steps_per_epoch = full_steps + (remainder >= 2 ? 1 : 0);
  const int64_t examples_per_epoch = full_steps * options.batch_size + (remainder >= 2 ? remainder : 0);

  TrainSummary summary;
  summary.train_examples = n_train;
  summary.validation_examples = n_val;
  TrainerState state;

  try {
    torch::optim::AdamW optimizer(net.parameters(), torch::optim::AdamWOptions(options.learning_rate)
                                                        .weight_decay(options.weight_decay));
    if (options.resume && base::PathExists(options.checkpoint_path)) {
      TargetStats loaded_stats;
      POSEWATCH_RETURN_IF_ERROR(
          CheckpointIo::Load(options.checkpoint_path, fingerprint, &state, &loaded_stats, net, optimizer));
      stats = loaded_stats;
      summary.resumed = true;
      POSEWATCH_LOG(kInfo) << "resuming ATOM training from " << options.checkpoint_path << " at epoch "
                           << state.epoch + 1 << " step " << state.step;
    }
    impl.info.target_stats = stats;

    auto example_order = [&](int epoch) {
      return base::Rng(base::Mix64(options.seed ^ kOrderStreamSalt)).Fork(static_cast<uint64_t>(epoch))
          .Permutation(n_train);
    };
    // Prepares the examples of one step (in worker threads) and collates them; runs ahead of training.
    auto prepare = [&](const std::vector<int64_t>& order, int epoch, int64_t step) -> Batch {
      Batch batch;
      const int64_t begin = step * options.batch_size;
      const int64_t count = std::min<int64_t>(options.batch_size, n_train - begin);
      std::vector<AtomExample> ex(static_cast<size_t>(count));
      std::vector<base::Status> st(static_cast<size_t>(count));
      base::ParallelFor(
          count,
          [&](int64_t k) {
            const int64_t index = order[static_cast<size_t>(begin + k)];
            base::Rng rng = ExampleRng(options.seed, epoch, index);
            const bool augment = rng.Bernoulli(options.augmentation.probability) &&
                                 options.augmentation.probability > 0.0;
            st[k] = train.Get(index, augment, rng, &ex[k]);
            if (st[k].ok() && options.image_augmentation.probability > 0.0) {
              base::Rng image_rng = ExampleRng(options.seed, epoch, index).Fork(kImageStream);
              if (image_rng.Bernoulli(options.image_augmentation.probability)) {
                AugmentImage(options.image_augmentation, image_rng, &ex[k].input);
              }
            }
          },
          prepare_threads);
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
      try {
        auto [images, vector] = internal::CollateInputs(inputs, arch.input_size, arch.image_channels(), device);
        auto [t, m] = CollateTargets(targets, stats);
        batch.images = images;
        batch.vector = vector;
        batch.targets = t.to(device);
        batch.mask = m.to(device);
      } catch (const std::invalid_argument& e) {
        batch.status = base::InvalidArgumentError(std::string("training batch: ") + e.what());
      }
      return batch;
    };

    auto save_checkpoint = [&]() -> base::Status {
      if (options.checkpoint_path.empty()) return base::Status::Ok();
      return CheckpointIo::Save(options.checkpoint_path, fingerprint, state, stats, net, optimizer);
    };
    auto finish_with_best = [&]() {
      if (!state.best_state.empty()) internal::RestoreState(net, state.best_state);
      net.eval();
      summary.epochs = state.history;
      summary.best_epoch = state.best_epoch;
      summary.best_validation_score = state.best_epoch > 0 ? state.best_score : std::nan("");
      summary.total_seconds = Seconds(run_start, Clock::now());
      impl.info.training_options_json = options.ToJson();
      impl.info.training_summary_json = summary.ToJson();
    };

    summary.stop_reason = "completed";
    bool stop = state.epoch >= options.epochs;
    if (!stop && !state.history.empty()) {
      // A checkpoint taken after an early stop or a finished budget: nothing left to do.
      if (options.early_stopping_patience > 0 && state.since_best >= options.early_stopping_patience &&
          state.step == 0) {
        stop = true;
        summary.stop_reason = "early_stopping";
      }
    }
    while (!stop) {
      const int epoch = state.epoch;
      const Clock::time_point epoch_start = Clock::now();
      const double lr = CosineLearningRate(options, epoch);
      for (auto& group : optimizer.param_groups()) {
        static_cast<torch::optim::AdamWOptions&>(group.options()).lr(lr);
      }
      const std::vector<int64_t> order = example_order(epoch);
      net.train();
      const std::string stage = "train epoch " + std::to_string(epoch + 1) + "/" + std::to_string(options.epochs);
      std::future<Batch> next;
      if (state.step < steps_per_epoch) next = std::async(std::launch::async, prepare, order, epoch, state.step);
      double step_seconds = 0.0;
      int64_t step_examples = 0;
      while (state.step < steps_per_epoch) {
        const Clock::time_point t0 = Clock::now();
        Batch batch = next.get();
        POSEWATCH_RETURN_IF_ERROR(batch.status);
        if (state.step + 1 < steps_per_epoch) {
          next = std::async(std::launch::async, prepare, order, epoch, state.step + 1);
        }
        optimizer.zero_grad();
        torch::Tensor pred = net.forward(batch.images, batch.vector);
        torch::Tensor loss = MaskedMse(pred, batch.targets, batch.mask);
        loss.backward();
        optimizer.step();
        const double loss_value = loss.item<double>();
        state.loss_sum += loss_value;
        state.loss_steps += 1;
        state.seen += batch.images.size(0);
        state.augmented += batch.augmented;
        state.step += 1;
        step_seconds += Seconds(t0, Clock::now());
        step_examples += batch.images.size(0);
        state.train_seconds += Seconds(t0, Clock::now());
        std::ostringstream detail;
        detail << "loss " << std::fixed << std::setprecision(3) << state.loss_sum / state.loss_steps;
        if (!state.history.empty()) detail << " val r " << FormatR(state.history.back().validation_score);
        detail << " " << std::setprecision(1) << (step_seconds > 0 ? step_examples / step_seconds : 0.0)
               << " img/s";
        const bool go_on = base::ReportProgress(options.progress, {stage, state.seen, examples_per_epoch,
                                                                   detail.str()}) &&
                           !base::CancellationRequested();
        if (!go_on) {
          if (next.valid()) next.wait();
          POSEWATCH_RETURN_IF_ERROR(save_checkpoint());
          summary.stop_reason = "cancelled";
          finish_with_best();
          std::string where = options.checkpoint_path.empty()
                                  ? std::string(" (no checkpoint path: progress is lost)")
                                  : "; checkpoint saved to " + options.checkpoint_path + ", rerun with --resume";
          return base::CancelledError("ATOM training interrupted in epoch " + std::to_string(epoch + 1) +
                                      " after step " + std::to_string(state.step) + where);
        }
      }
      // Validation.
      net.eval();
      std::vector<TargetVector> predictions;
      {
        c10::InferenceMode guard;
        for (int64_t start = 0; start < n_val; start += options.eval_batch_size) {
          const int64_t n = std::min<int64_t>(options.eval_batch_size, n_val - start);
          std::vector<const PackedInput*> ptrs;
          for (int64_t k = 0; k < n; ++k) ptrs.push_back(&val_examples[static_cast<size_t>(start + k)].input);
          POSEWATCH_ASSIGN_OR_RETURN(std::vector<TargetVector> p, model->PredictPacked(ptrs));
          predictions.insert(predictions.end(), p.begin(), p.end());
        }
      }
      const Validation v = Validate(predictions, val_targets, stats, options.selection_targets);
      EpochRecord rec;
      rec.epoch = epoch + 1;
      rec.learning_rate = lr;
      rec.train_loss = state.loss_steps > 0 ? state.loss_sum / state.loss_steps : std::nan("");
      rec.validation_loss = v.loss;
      rec.validation_pearson = v.pearson;
      rec.validation_score = v.score;
      rec.augmented_fraction = state.seen > 0 ? static_cast<double>(state.augmented) / state.seen : 0.0;
      rec.images_per_s = step_seconds > 0 ? step_examples / step_seconds : 0.0;
      rec.seconds = Seconds(epoch_start, Clock::now());
      const int first_candidate =
          std::max(1, static_cast<int>(std::ceil(options.selection_start_fraction * options.epochs - 1e-9)));
      if (epoch + 1 < first_candidate) {
        // Too early to be selected (TrainOptions::selection_start_fraction); not counted for early stopping.
      } else if (v.score > state.best_score) {
        state.best_score = v.score;
        state.best_epoch = epoch + 1;
        state.best_state = internal::SnapshotState(net);
        state.since_best = 0;
        rec.best = true;
      } else {
        state.since_best += 1;
      }
      state.history.push_back(rec);
      POSEWATCH_LOG(kInfo) << "ATOM epoch " << rec.epoch << "/" << options.epochs << ": train loss "
                           << FormatR(rec.train_loss) << ", validation r (iou, mpjpe, rec, shape) "
                           << FormatR(v.pearson[0]) << " " << FormatR(v.pearson[1]) << " " << FormatR(v.pearson[2])
                           << " " << FormatR(v.pearson[3]) << ", score " << FormatR(v.score)
                           << (rec.best ? " (best)" : "") << ", " << std::fixed << std::setprecision(1)
                           << rec.images_per_s << " img/s, " << rec.seconds << " s";
      state.epoch += 1;
      state.step = 0;
      state.loss_sum = 0.0;
      state.loss_steps = 0;
      state.augmented = 0;
      state.seen = 0;
      if (state.epoch >= options.epochs) {
        stop = true;
      } else if (options.early_stopping_patience > 0 && state.since_best >= options.early_stopping_patience) {
        stop = true;
        summary.stop_reason = "early_stopping";
      } else if (options.max_train_seconds > 0 && state.train_seconds >= options.max_train_seconds) {
        stop = true;
        summary.stop_reason = "time_budget";
      }
      POSEWATCH_RETURN_IF_ERROR(save_checkpoint());
      std::ostringstream detail;
      detail << "val r " << FormatR(v.score) << (rec.best ? " (best)" : "");
      if (!base::ReportProgress(options.progress, {stage + " validated", examples_per_epoch, examples_per_epoch,
                                                   detail.str()}) ||
          base::CancellationRequested()) {
        if (!stop) {
          summary.stop_reason = "cancelled";
          finish_with_best();
          return base::CancelledError("ATOM training interrupted after epoch " + std::to_string(epoch + 1) +
                                      (options.checkpoint_path.empty()
                                           ? std::string(" (no checkpoint path: progress is lost)")
                                           : "; checkpoint saved to " + options.checkpoint_path +
                                                 ", rerun with --resume"));
        }
      }
    }
    finish_with_best();
  } catch (const std::exception& e) {
    return internal::TorchError("ATOM training", e);
  }
  if (options.remove_checkpoint_when_done && !options.checkpoint_path.empty()) {
    std::error_code ec;
    std::filesystem::remove(options.checkpoint_path, ec);
  }
  return summary;
}

}  // namespace posewatch::learn
