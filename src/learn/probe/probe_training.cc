// src/learn/probe/probe_training.cc — labelled examples from datasets, the compatibility checks, the training loop.
#include "posewatch/learn/probe_training.h"

#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <sstream>
#include <unordered_map>

#include "learn/nn/atom_net.h"  // TorchError
#include "learn/nn/json_fields.h"
#include "learn/probe/probe_net.h"
#include "learn/training/fused_adamw.h"
#include "learn/training/training_loop.h"
#include "posewatch/base/logging.h"
#include "posewatch/base/progress.h"
#include "posewatch/base/range_check.h"
#include "posewatch/base/rng.h"
#include "posewatch/base/threads.h"
#include "posewatch/data/true_losses.h"
#include "posewatch/eval/correlation.h"
#include "posewatch/io/image_header.h"
#include "posewatch/learn/torch_runtime.h"
#include "posewatch/monitors/motion_monitor.h"

namespace posewatch::learn {
namespace {

using json = nlohmann::json;

// Which network labelled a split: meta.json beside a synthetic split's dataset.npz ("" where unknown).
struct Labeller {
  std::string estimator, fingerprint, features_layout;
};

Labeller ReadLabeller(const data::Dataset& ds) {
  Labeller l;
  const std::filesystem::path meta = std::filesystem::path(ds.spec().dataset_npz).parent_path() / "meta.json";
  std::error_code ec;
  if (!std::filesystem::exists(meta, ec)) return l;
  // Read with the caps every outside JSON gets; a meta.json that cannot be read names no labeller.
  base::StatusOr<json> parsed = base::ReadJsonFile(meta.string());
  if (!parsed.ok() || !parsed->is_object()) return l;
  const json& j = *parsed;
  l.estimator = internal::JsonStringOr(j, "estimator", "");
  l.fingerprint = internal::JsonStringOr(j, "estimator_fingerprint", "");
  l.features_layout = internal::JsonStringOr(j, "features_layout", "");
  return l;
}

// The labelled examples of some samples of one dataset.
struct Examples {
  std::vector<float> x;       // [n, D] unstandardised
  std::vector<float> y;       // [n, 4] transformed targets (NaN = missing)
  std::vector<int64_t> seq;   // [n] sequence key (unique across datasets)
  int64_t n = 0;
  int64_t skipped = 0;
};

// The motion cue of every sample, its sequence replayed in time order as a stream would deliver it (the same
// MotionMonitor the probe runs online; the focal length is the images' width, as online).
base::StatusOr<std::vector<monitors::MotionCue>> MotionCues(const data::Dataset& ds) {
  std::vector<monitors::MotionCue> cues(static_cast<size_t>(ds.size()));
  if (ds.size() == 0) return cues;
  monitors::MotionMonitor::Options mo;
  const std::string first = ds.spec().image_root + "/" + ds.sample(0).imgname;
  base::StatusOr<io::ImageSize> size = io::ReadImageSize(first);
  if (!size.ok()) return size.status().WithContext("the probe's motion cue needs the image width");
  mo.focal_px = size->width;
  POSEWATCH_ASSIGN_OR_RETURN(monitors::MotionMonitor motion, monitors::MotionMonitor::Create(mo));
  monitors::StreamState stream;
  for (int64_t i : ds.SequenceOrder()) {
    const data::Sample& s = ds.sample(i);
    if (s.seq_id < 0) continue;
    POSEWATCH_ASSIGN_OR_RETURN(data::Prediction p, ds.prediction(i));
    if (!p.rotmat) continue;
    monitors::Frame f;
    f.person_id = s.seq_id;
    f.crop = s.crop;
    f.pred_rotmat = p.rotmat;
    base::StatusOr<monitors::MotionCue> c = motion.Cue(f, &stream);
    if (c.ok()) cues[static_cast<size_t>(i)] = *c;
  }
  return cues;
}

base::Status AddExamples(const data::Dataset& ds, const std::vector<int64_t>& samples, const ProbeArchitecture& arch,
                         int64_t seq_offset, Examples* out) {
  if (!ds.has_predictions()) {
    return base::InvalidArgumentError(ds.spec().dataset_npz + ": the dataset has no predictions (the probe learns "
                                      "from the estimator's outputs)");
  }
  POSEWATCH_ASSIGN_OR_RETURN(const int64_t F, ds.NumPredictionFeatures());
  if (arch.inputs == ProbeInputs::kFeatures && F != arch.num_features) {
    return base::InvalidArgumentError(
        ds.spec().predictions + ": " +
        (F == 0 ? std::string("no 'pred_features' array (a features probe reads the estimator's features: write the "
                              "predictions with `posewatch estimate` or `synth --estimator` of posewatch-hmr, or "
                              "train with --arch outputs)")
                : "'pred_features' has " + std::to_string(F) + " values per sample, expected " +
                      std::to_string(arch.num_features) + " (another estimator)"));
  }
  const body::BodyModel& model = ds.body_model();
  if (!model.HasRegressor("h36m")) {
    return base::InvalidArgumentError(ds.spec().dataset_npz + ": body model '" + model.name() +
                                      "' has no 'h36m' regressor (the probe reads H36M-17 joints)");
  }
  data::DatasetLossOptions lo;
  POSEWATCH_ASSIGN_OR_RETURN(data::DatasetLosses losses, data::ComputeDatasetLosses(ds, lo));
  std::vector<monitors::MotionCue> cues;
  if (arch.motion) {
    POSEWATCH_ASSIGN_OR_RETURN(cues, MotionCues(ds));
  }
  const int64_t D = arch.input_size();
  std::vector<float> row(static_cast<size_t>(D));
  for (int64_t i : samples) {
    POSEWATCH_ASSIGN_OR_RETURN(data::Prediction p, ds.prediction(i));
    const data::TrueLosses& t = losses.per_sample[static_cast<size_t>(i)];
    if (!p.rotmat || !std::isfinite(p.camera.s) || !std::isfinite(t.mpjpe_mm)) {
      ++out->skipped;
      continue;
    }
    ProbeInput in;
    in.rotmat = *p.rotmat;
    if (p.betas) in.betas = *p.betas;
    in.camera = {static_cast<float>(p.camera.s), static_cast<float>(p.camera.tx), static_cast<float>(p.camera.ty)};
    base::StatusOr<geometry::Points3f> j17 = model.Regress("h36m", p.vertices);
    if (!j17.ok()) return j17.status().WithContext(ds.spec().dataset_npz);
    in.joints_h36m = std::move(*j17);
    const Eigen::RowVector3f pelvis = in.joints_h36m.row(0);
    in.joints_h36m.rowwise() -= pelvis;
    if (p.features) in.features = std::move(*p.features);
    if (arch.motion && cues[static_cast<size_t>(i)].judged) {
      const monitors::MotionCue& c = cues[static_cast<size_t>(i)];
      in.motion = {1.f, static_cast<float>(c.cosine), static_cast<float>(c.speed)};
    }
    if (!BuildProbeVector(arch, in, row.data()).ok()) {  // a NaN row of an invalid output
      ++out->skipped;
      continue;
    }
    out->x.insert(out->x.end(), row.begin(), row.end());
    const double v[kNumTargets] = {t.mask_iou, t.mpjpe_mm, t.rec_mm, t.shape_mm};
    for (int k = 0; k < kNumTargets; ++k) {
      out->y.push_back(std::isfinite(v[k]) ? static_cast<float>(ProbeTargetTransform(static_cast<Target>(k), v[k]))
                                           : std::numeric_limits<float>::quiet_NaN());
    }
    const int64_t seq = ds.sample(i).seq_id;
    out->seq.push_back(seq_offset + (seq >= 0 ? seq : (int64_t{1} << 40) + i));
    ++out->n;
  }
  return base::Status::Ok();
}

// Sequences in order of first appearance, each with its samples.
std::vector<std::vector<int64_t>> Sequences(const data::Dataset& ds) {
  std::vector<std::vector<int64_t>> groups;
  std::unordered_map<int64_t, size_t> group_of;
  for (int64_t i = 0; i < ds.size(); ++i) {
    const int64_t s = ds.sample(i).seq_id;
    if (s < 0) {
      groups.push_back({i});
      continue;
    }
    auto it = group_of.find(s);
    if (it == group_of.end()) {
      group_of[s] = groups.size();
      groups.push_back({i});
    } else {
      groups[it->second].push_back(i);
    }
  }
  return groups;
}

base::Status CheckCompatible(const data::Dataset& main, const Labeller& main_l, const data::Dataset& extra) {
  const std::string& a = main.spec().dataset_npz;
  const std::string& b = extra.spec().dataset_npz;
  if (main.body_model().num_vertices() != extra.body_model().num_vertices()) {
    return base::InvalidArgumentError("--extra-data " + b + ": its body model has " +
                                      std::to_string(extra.body_model().num_vertices()) + " vertices, the main "
                                      "split's (" + a + ") " + std::to_string(main.body_model().num_vertices()));
  }
  // The same vertex count is not the same body: the losses the probe learns are measured on the model's mesh.
  if (main.body_model().name() != extra.body_model().name()) {
    return base::InvalidArgumentError("--extra-data " + b + ": its body model is '" + extra.body_model().name() +
                                      "', the main split's (" + a + ") '" + main.body_model().name() + "'");
  }
  const Labeller l = ReadLabeller(extra);
  if (!main_l.estimator.empty() && !l.estimator.empty() && main_l.estimator != l.estimator) {
    return base::InvalidArgumentError("--extra-data " + b + ": labelled by estimator '" + l.estimator +
                                      "', the main split (" + a + ") by '" + main_l.estimator + "'");
  }
  if (!main_l.fingerprint.empty() && !l.fingerprint.empty() && main_l.fingerprint != l.fingerprint) {
    return base::InvalidArgumentError("--extra-data " + b + ": labelled by another " + l.estimator +
                                      " network (estimator_fingerprint " + l.fingerprint + ", the main split's " +
                                      main_l.fingerprint + ")");
  }
  if (!main_l.features_layout.empty() && !l.features_layout.empty() && main_l.features_layout != l.features_layout) {
    return base::InvalidArgumentError("--extra-data " + b + ": features_layout '" + l.features_layout +
                                      "', the main split's '" + main_l.features_layout + "'");
  }
  return base::Status::Ok();
}

// Pearson r per target of predictions against labels (both transformed back to raw units), NaN without labels.
TargetVector Correlations(const std::vector<float>& pred_std, const Examples& ex, const TargetStats& st) {
  TargetVector r = NaNTargets();
  for (int t = 0; t < kNumTargets; ++t) {
    std::vector<double> p, y;
    for (int64_t i = 0; i < ex.n; ++i) {
      const float label = ex.y[static_cast<size_t>(i * kNumTargets + t)];
      if (!std::isfinite(label)) continue;
      const size_t u = static_cast<size_t>(t);
      p.push_back(ProbeTargetInverse(static_cast<Target>(t), pred_std[static_cast<size_t>(i * kNumTargets + t)] *
                                                                  st.stddev[u] + st.mean[u]));
      y.push_back(ProbeTargetInverse(static_cast<Target>(t), label));
    }
    if (p.size() >= 3) r[static_cast<size_t>(t)] = eval::Pearson(p, y);
  }
  return r;
}

}  // namespace

base::Status ProbeTrainOptions::Validate() const {
  const char* o = "ProbeTrainOptions";
  POSEWATCH_RETURN_IF_ERROR(base::CheckIntRange(o, "epochs", epochs, 1, 10000));
  POSEWATCH_RETURN_IF_ERROR(base::CheckIntRange(o, "batch_size", batch_size, 2, 65536));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "learning_rate", learning_rate, 0.0, 1.0, base::Bounds::kOpenLow));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "weight_decay", weight_decay, 0.0, 1.0));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "ranking_weight", ranking_weight, 0.0, 100.0));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "ranking_margin", ranking_margin, 0.0, 10.0));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "selection_start_fraction", selection_start_fraction, 0.0, 0.999));
  POSEWATCH_RETURN_IF_ERROR(base::CheckRange(o, "extra_validation_fraction", extra_validation_fraction, 0.0, 0.999));
  POSEWATCH_RETURN_IF_ERROR(base::CheckIntRange(o, "min_validation_sequences", min_validation_sequences, 0, 1000000));
  ProbeArchitecture a = architecture;
  if (a.inputs == ProbeInputs::kFeatures && a.num_features == 0) a.num_features = 1;  // taken from the data
  return a.Validate();
}

std::string ProbeTrainOptions::ToJson() const {
  json j = {{"inputs", std::string(ToString(architecture.inputs))},
            {"motion", architecture.motion},
            {"hidden", architecture.hidden},
            {"dropout", architecture.dropout},
            {"epochs", epochs},
            {"batch_size", batch_size},
            {"learning_rate", learning_rate},
            {"weight_decay", weight_decay},
            {"ranking_weight", ranking_weight},
            {"ranking_margin", ranking_margin},
            {"selection_start_fraction", selection_start_fraction},
            {"extra_validation_fraction", extra_validation_fraction},
            {"min_validation_sequences", min_validation_sequences},
            {"train_fraction", split.train_fraction},
            {"validation_fraction", split.validation_fraction},
            {"seed", seed}};
  return j.dump();
}

std::string ProbeTrainSummary::BriefReport() const {
  std::ostringstream s;
  s << "probe: " << train_samples << " training outputs, " << validation_samples << " validation outputs ("
    << validation_sequences << " sequences), " << skipped_samples << " skipped; best epoch " << best_epoch;
  if (best_epoch >= 1 && best_epoch <= static_cast<int>(epochs.size())) {
    const ProbeEpoch& e = epochs[static_cast<size_t>(best_epoch - 1)];
    s << " (validation MPJPE r " << e.validation_r[static_cast<size_t>(Target::kMpjpe)] << ", mean r "
      << e.validation_score << ")";
  }
  s << "; labels " << label_seconds << " s, training " << train_seconds << " s";
  return s.str();
}

std::string ProbeTrainSummary::FullReport() const {
  std::ostringstream s;
  s << "| epoch | train loss | val r mask_iou | val r mpjpe | val r rec | val r shape | score |\n"
    << "|---:|---:|---:|---:|---:|---:|---:|\n";
  char line[256];
  for (const ProbeEpoch& e : epochs) {
    std::snprintf(line, sizeof(line), "| %d%s | %.4f | %.3f | %.3f | %.3f | %.3f | %.3f |\n", e.epoch,
                  e.epoch == best_epoch ? "*" : "", e.train_loss, e.validation_r[0], e.validation_r[1],
                  e.validation_r[2], e.validation_r[3], e.validation_score);
    s << line;
  }
  s << BriefReport() << "\n";
  return s.str();
}

std::string ProbeTrainSummary::ToJson() const {
  json rows = json::array();
  for (const ProbeEpoch& e : epochs) {
    json r = json::array();
    for (double v : e.validation_r) r.push_back(std::isfinite(v) ? json(v) : json(nullptr));
    rows.push_back({{"epoch", e.epoch}, {"train_loss", e.train_loss}, {"validation_r", r},
                    {"validation_score", std::isfinite(e.validation_score) ? json(e.validation_score) : json(nullptr)}});
  }
  json j = {{"epochs", rows},
            {"best_epoch", best_epoch},
            {"train_samples", train_samples},
            {"validation_samples", validation_samples},
            {"validation_sequences", validation_sequences},
            {"skipped_samples", skipped_samples},
            {"label_seconds", label_seconds},
            {"train_seconds", train_seconds}};
  return j.dump(2);
}

namespace {

// The extra datasets must be given and compatible with the main one, which must have predictions.
base::Status CheckDatasets(const data::Dataset& main, const Labeller& main_l,
                           const std::vector<const data::Dataset*>& extra) {
  for (const data::Dataset* e : extra) {
    if (e == nullptr) return base::InvalidArgumentError("TrainProbe: a null extra dataset");
    POSEWATCH_RETURN_IF_ERROR(CheckCompatible(main, main_l, *e));
  }
  if (!main.has_predictions()) {
    return base::InvalidArgumentError(main.spec().dataset_npz + ": the dataset has no predictions");
  }
  return base::Status::Ok();
}

// The sizes the data decides: the estimator's features (a features probe only) and the number of betas.
base::Status SizeArchitectureFromData(const data::Dataset& main, ProbeArchitecture* arch) {
  POSEWATCH_ASSIGN_OR_RETURN(const int64_t F, main.NumPredictionFeatures());
  if (arch->inputs == ProbeInputs::kFeatures) {
    if (F == 0) {
      return base::InvalidArgumentError(
          main.spec().predictions + ": no 'pred_features' array (a features probe reads the estimator's features: "
                                    "write the predictions with `posewatch estimate` or `synth --estimator` of "
                                    "posewatch-hmr, or train with --arch outputs)");
    }
    arch->num_features = static_cast<int>(F);
  } else {
    arch->num_features = 0;
  }
  int betas = 10;
  POSEWATCH_ASSIGN_OR_RETURN(data::Prediction p0, main.prediction(0));
  if (p0.betas && !p0.betas->empty()) betas = static_cast<int>(p0.betas->size());
  arch->num_betas = std::clamp(betas, 1, 300);
  return arch->Validate();
}

// The training and validation samples of the main dataset: its split by sequence.
std::pair<std::vector<int64_t>, std::vector<int64_t>> SplitMainSamples(const data::Dataset& main,
                                                                       const ProbeTrainOptions& options) {
  const std::vector<data::Split> split = data::SplitBySequence(main, options.split);
  std::vector<int64_t> tr, va;
  for (int64_t i = 0; i < main.size(); ++i) {
    if (split[static_cast<size_t>(i)] == data::Split::kTrain) tr.push_back(i);
    if (split[static_cast<size_t>(i)] == data::Split::kValidation) va.push_back(i);
  }
  return {std::move(tr), std::move(va)};
}

// The training and validation samples of an extra dataset: its last validation_fraction of sequences validate.
std::pair<std::vector<int64_t>, std::vector<int64_t>> SplitExtraSamples(const data::Dataset& ds,
                                                                        double validation_fraction) {
  const std::vector<std::vector<int64_t>> seqs = Sequences(ds);
  const size_t n_val = static_cast<size_t>(std::floor(validation_fraction * seqs.size()));
  std::vector<int64_t> tr, va;
  for (size_t s = 0; s < seqs.size(); ++s) {
    std::vector<int64_t>& dst = s + n_val >= seqs.size() ? va : tr;
    dst.insert(dst.end(), seqs[s].begin(), seqs[s].end());
  }
  return {std::move(tr), std::move(va)};
}

// Which samples train and which select the epoch, as labelled examples; extra dataset k's sequence keys are
// offset by (k + 1) << 44 so that they are unique across datasets.
base::Status SplitExamples(const data::Dataset& main, const std::vector<const data::Dataset*>& extra,
                           const ProbeTrainOptions& options, Examples* train, Examples* val) {
  const ProbeArchitecture& arch = options.architecture;
  {
    const auto [tr, va] = SplitMainSamples(main, options);
    POSEWATCH_RETURN_IF_ERROR(AddExamples(main, tr, arch, 0, train));
    POSEWATCH_RETURN_IF_ERROR(AddExamples(main, va, arch, 0, val));
  }
  for (size_t k = 0; k < extra.size(); ++k) {
    const auto [tr, va] = SplitExtraSamples(*extra[k], options.extra_validation_fraction);
    const int64_t offset = static_cast<int64_t>(k + 1) << 44;
    POSEWATCH_RETURN_IF_ERROR(AddExamples(*extra[k], tr, arch, offset, train));
    POSEWATCH_RETURN_IF_ERROR(AddExamples(*extra[k], va, arch, offset, val));
  }
  return base::Status::Ok();
}

// The summary's counts of the examples, with a warning when few sequences select the epoch.
ProbeTrainSummary SummariseExamples(const Examples& train, const Examples& val, const ProbeTrainOptions& options) {
  ProbeTrainSummary summary;
  summary.train_samples = train.n;
  summary.validation_samples = val.n;
  summary.skipped_samples = train.skipped + val.skipped;
  std::vector<int64_t> s = val.seq;
  std::sort(s.begin(), s.end());
  summary.validation_sequences = std::unique(s.begin(), s.end()) - s.begin();
  if (summary.validation_sequences < options.min_validation_sequences) {
    POSEWATCH_LOG(kWarning) << "probe: the epoch is selected on " << summary.validation_sequences
                            << " validation sequences (fewer than " << options.min_validation_sequences
                            << "): add --extra-data splits";
  }
  return summary;
}

// Standardisation of the inputs from the training outputs: mean and stddev per input (1 for a constant one).
void SetInputStandardisation(const Examples& train, ProbeModelInfo* info) {
  const int64_t D = info->architecture.input_size();
  info->input_mean.assign(static_cast<size_t>(D), 0.f);
  info->input_std.assign(static_cast<size_t>(D), 1.f);
  for (int64_t d = 0; d < D; ++d) {
    double sum = 0.0, sq = 0.0;
    for (int64_t i = 0; i < train.n; ++i) sum += train.x[static_cast<size_t>(i * D + d)];
    const double mean = sum / static_cast<double>(train.n);
    for (int64_t i = 0; i < train.n; ++i) sq += std::pow(train.x[static_cast<size_t>(i * D + d)] - mean, 2);
    const double sd = std::sqrt(sq / static_cast<double>(train.n));
    info->input_mean[static_cast<size_t>(d)] = static_cast<float>(mean);
    info->input_std[static_cast<size_t>(d)] = sd > 1e-6 ? static_cast<float>(sd) : 1.f;
  }
}

// Standardisation of the targets from the training labels they have (stddev 1 for fewer than two or a constant).
void SetTargetStandardisation(const Examples& train, ProbeModelInfo* info) {
  for (int t = 0; t < kNumTargets; ++t) {
    double sum = 0.0, sq = 0.0;
    int64_t c = 0;
    for (int64_t i = 0; i < train.n; ++i) {
      const float y = train.y[static_cast<size_t>(i * kNumTargets + t)];
      if (std::isfinite(y)) sum += y, ++c;
    }
    const double mean = c > 0 ? sum / static_cast<double>(c) : 0.0;
    for (int64_t i = 0; i < train.n; ++i) {
      const float y = train.y[static_cast<size_t>(i * kNumTargets + t)];
      if (std::isfinite(y)) sq += (y - mean) * (y - mean);
    }
    const double sd = c > 1 ? std::sqrt(sq / static_cast<double>(c)) : 0.0;
    info->target_stats.mean[static_cast<size_t>(t)] = mean;
    info->target_stats.stddev[static_cast<size_t>(t)] = sd > 1e-9 ? sd : 1.0;
  }
}

// What the model records of the data and the options it was trained with.
void SetProvenance(const data::Dataset& main, const std::vector<const data::Dataset*>& extra,
                   const Labeller& main_l, const ProbeTrainOptions& options, ProbeModelInfo* info) {
  info->body_model = main.spec().body_model;
  info->body_model_vertices = main.body_model().num_vertices();
  info->estimator = main_l.estimator;
  info->estimator_fingerprint = main_l.fingerprint;
  info->features_layout = main_l.features_layout;
  info->dataset_name = main.spec().name;
  info->dataset_path = main.spec().dataset_npz;
  info->dataset_samples = main.size();
  for (const data::Dataset* e : extra) info->extra_datasets.push_back(e->spec().dataset_npz);
  info->training_options_json = options.ToJson();
}

// Examples standardised as the model's info says, as tensors: x [n, D], y [n, kNumTargets] (0 where missing) and
// mask [n, kNumTargets] (1 where a label is).
struct ExampleTensors {
  torch::Tensor x, y, mask;
};

ExampleTensors Standardise(const Examples& ex, const ProbeModelInfo& info) {
  const int64_t D = info.architecture.input_size();
  std::vector<float> z(ex.x.size()), yy(ex.y.size()), mm(ex.y.size());
  for (int64_t i = 0; i < ex.n; ++i) {
    for (int64_t d = 0; d < D; ++d) {
      const size_t k = static_cast<size_t>(i * D + d);
      z[k] = (ex.x[k] - info.input_mean[static_cast<size_t>(d)]) / info.input_std[static_cast<size_t>(d)];
    }
    for (int t = 0; t < kNumTargets; ++t) {
      const size_t k = static_cast<size_t>(i * kNumTargets + t);
      const bool ok = std::isfinite(ex.y[k]);
      yy[k] = ok ? static_cast<float>((ex.y[k] - info.target_stats.mean[static_cast<size_t>(t)]) /
                                      info.target_stats.stddev[static_cast<size_t>(t)])
                 : 0.f;
      mm[k] = ok ? 1.f : 0.f;
    }
  }
  ExampleTensors out;
  out.x = torch::tensor(z).reshape({ex.n, D});
  out.y = torch::tensor(yy).reshape({ex.n, kNumTargets});
  out.mask = torch::tensor(mm).reshape({ex.n, kNumTargets});
  return out;
}

// The optimisation of a probe's network: AdamW on a cosine learning rate over shuffled batches, the epoch chosen
// on the validation examples (from selection_start_fraction of the epochs on), one method per step. May throw
// LibTorch's exceptions.
class ProbeTrainer {
 public:
  ProbeTrainer(internal::ProbeNet& net, const ProbeTrainOptions& options, const ProbeModelInfo& info,
               const Examples& train, const Examples& val)
      : net_(net),
        options_(options),
        info_(info),
        train_(train),
        val_(val),
        train_tensors_(Standardise(train, info)),
        val_tensors_(val.n > 0 ? Standardise(val, info) : ExampleTensors{}),
        opt_(net->parameters(),
             torch::optim::AdamWOptions(options.learning_rate).weight_decay(options.weight_decay)),
        rng_(options.seed ^ 0x9e3779b97f4a7c15ull),
        batch_size_(std::min<int64_t>(options.batch_size, train.n)),
        steps_per_epoch_(std::max<int64_t>(1, train.n / batch_size_)),
        total_steps_(steps_per_epoch_ * options.epochs),
        selection_start_(static_cast<int>(std::floor(options.selection_start_fraction * options.epochs)) + 1) {}

  // Trains every epoch into summary->epochs, leaves the network at the best epoch (summary->best_epoch) in eval
  // mode. Errors: kCancelled after an epoch.
  base::Status Run(ProbeTrainSummary* summary) {
    std::vector<torch::Tensor> best_state;
    double best_score = -std::numeric_limits<double>::infinity();
    for (int epoch = 1; epoch <= options_.epochs; ++epoch) {
      const std::vector<int64_t> order = ShuffledOrder();
      ProbeEpoch e;
      e.epoch = epoch;
      e.train_loss = TrainEpoch(order);
      ScoreOnValidation(&e);
      summary->epochs.push_back(e);
      if (epoch >= std::min(selection_start_, options_.epochs) && std::isfinite(e.validation_score) &&
          e.validation_score > best_score) {
        best_score = e.validation_score;
        summary->best_epoch = epoch;
        best_state = internal::SnapshotState(*net_);
      }
      if (!base::ReportProgress(options_.progress, {"probe", epoch, options_.epochs, ""})) {
        return base::CancelledError("probe training cancelled after epoch " + std::to_string(epoch));
      }
      if (base::CancellationRequested()) {
        return base::CancelledError("probe training cancelled after epoch " + std::to_string(epoch));
      }
    }
    if (!best_state.empty()) internal::RestoreState(*net_, best_state);
    if (summary->best_epoch == 0) summary->best_epoch = options_.epochs;
    net_->eval();
    return base::Status::Ok();
  }

 private:
  // A Fisher-Yates shuffle of the training examples.
  std::vector<int64_t> ShuffledOrder() {
    std::vector<int64_t> order(static_cast<size_t>(train_.n));
    std::iota(order.begin(), order.end(), 0);
    for (size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[rng_.UniformInt(static_cast<uint64_t>(i))]);
    return order;
  }

  // One pass over the batches of `order`; the mean batch loss.
  double TrainEpoch(const std::vector<int64_t>& order) {
    net_->train();
    double loss_sum = 0.0;
    for (int64_t s = 0; s < steps_per_epoch_; ++s, ++step_) {
      SetCosineLearningRate();
      const int64_t B = batch_size_;
      const torch::Tensor idx =
          torch::tensor(std::vector<int64_t>(order.begin() + s * B, order.begin() + (s + 1) * B));
      const torch::Tensor x = train_tensors_.x.index_select(0, idx), y = train_tensors_.y.index_select(0, idx),
                          m = train_tensors_.mask.index_select(0, idx);
      torch::Tensor loss = BatchLoss(net_->forward(x), y, m);
      opt_.zero_grad();
      loss.backward();
      opt_.step();
      loss_sum += loss.item<double>();
    }
    return loss_sum / static_cast<double>(steps_per_epoch_);
  }

  void SetCosineLearningRate() {
    const double lr =
        options_.learning_rate * 0.5 *
        (1.0 + std::cos(3.141592653589793 * static_cast<double>(step_) / static_cast<double>(total_steps_)));
    for (auto& group : opt_.param_groups()) static_cast<torch::optim::AdamWOptions&>(group.options()).lr(lr);
  }

  // The masked squared error of the standardised targets, plus the weighted MPJPE ranking hinge.
  torch::Tensor BatchLoss(const torch::Tensor& p, const torch::Tensor& y, const torch::Tensor& m) const {
    torch::Tensor loss = ((p - y).pow(2) * m).sum() / m.sum().clamp_min(1.0);
    if (options_.ranking_weight > 0.0) {
      // All ordered pairs of the batch with both MPJPE labels; the sign of the label difference says which
      // prediction should be larger.
      const int mpjpe = static_cast<int>(Target::kMpjpe);
      const torch::Tensor pm = p.select(1, mpjpe), ym = y.select(1, mpjpe), mm = m.select(1, mpjpe);
      const torch::Tensor dp = pm.unsqueeze(1) - pm.unsqueeze(0);
      const torch::Tensor dy = ym.unsqueeze(1) - ym.unsqueeze(0);
      const torch::Tensor pair = mm.unsqueeze(1) * mm.unsqueeze(0) * (dy.abs() > 1e-6).to(torch::kFloat32);
      const torch::Tensor hinge = torch::relu(options_.ranking_margin - torch::sign(dy) * dp) * pair;
      loss = loss + options_.ranking_weight * hinge.sum() / pair.sum().clamp_min(1.0);
    }
    return loss;
  }

  // The epoch's validation correlations and their mean (the selection score); without validation examples the
  // score is -train loss, so that the last epoch wins.
  void ScoreOnValidation(ProbeEpoch* e) {
    if (val_.n == 0) {
      e->validation_score = -e->train_loss;
      return;
    }
    net_->eval();
    torch::NoGradGuard no_grad;
    const torch::Tensor pv = net_->forward(val_tensors_.x).contiguous();
    const std::vector<float> pred(pv.data_ptr<float>(), pv.data_ptr<float>() + pv.numel());
    e->validation_r = Correlations(pred, val_, info_.target_stats);
    double sum = 0.0;
    int c = 0;
    for (double r : e->validation_r) {
      if (std::isfinite(r)) sum += r, ++c;
    }
    e->validation_score = c > 0 ? sum / c : std::numeric_limits<double>::quiet_NaN();
  }

  internal::ProbeNet& net_;
  const ProbeTrainOptions& options_;
  const ProbeModelInfo& info_;
  const Examples& train_;
  const Examples& val_;
  const ExampleTensors train_tensors_, val_tensors_;
  internal::FusedAdamW opt_;
  base::Rng rng_;
  const int64_t batch_size_, steps_per_epoch_, total_steps_;
  const int selection_start_;
  int64_t step_ = 0;
};

}  // namespace

base::StatusOr<ProbeTrainingResult> TrainProbe(const data::Dataset& main, const std::vector<const data::Dataset*>& extra,
                                               const ProbeTrainOptions& options_in) {
  POSEWATCH_RETURN_IF_ERROR(options_in.Validate());
  ProbeTrainOptions options = options_in;
  const auto t0 = std::chrono::steady_clock::now();
  const Labeller main_l = ReadLabeller(main);
  POSEWATCH_RETURN_IF_ERROR(CheckDatasets(main, main_l, extra));
  POSEWATCH_RETURN_IF_ERROR(SizeArchitectureFromData(main, &options.architecture));

  Examples train, val;
  POSEWATCH_RETURN_IF_ERROR(SplitExamples(main, extra, options, &train, &val));
  if (train.n < 2) {
    return base::InvalidArgumentError(main.spec().dataset_npz + ": fewer than 2 usable training outputs (" +
                                      std::to_string(train.n) + ")");
  }
  ProbeTrainSummary summary = SummariseExamples(train, val, options);
  summary.label_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  ProbeModelInfo info;
  info.architecture = options.architecture;
  SetInputStandardisation(train, &info);
  SetTargetStandardisation(train, &info);
  SetProvenance(main, extra, main_l, options, &info);
  POSEWATCH_ASSIGN_OR_RETURN(ProbeModel model, ProbeModel::Create(info, options.seed));

  const auto t_train = std::chrono::steady_clock::now();
  try {
    ProbeTrainer trainer(internal::ProbeAccess::impl(model).net, options, info, train, val);
    POSEWATCH_RETURN_IF_ERROR(trainer.Run(&summary));
  } catch (const std::exception& e) {
    return internal::TorchError("TrainProbe", e);
  }
  summary.train_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_train).count();
  model.mutable_info().training_summary_json = summary.ToJson();
  return ProbeTrainingResult{std::move(model), std::move(summary)};
}

}  // namespace posewatch::learn
