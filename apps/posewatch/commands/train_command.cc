// `posewatch train` — train a learned monitor on a dataset split: the probe (learn/probe_training.h; white-box on
// the estimator's features when the predictions carry them) or the paper's ATOM (§IV: image, mesh augmentation,
// checkpoints and resume).
//
//   posewatch train --data out/demo/studio --out out/demo/probe.pt --extra-data out/demo/labels1   # the default
//   posewatch train --data out/demo/studio --out out/demo/atom.pt --arch paper
//   posewatch train --data out/demo/studio --out out/demo/atom_noaug.pt --ablation noAug            # implies paper
//   posewatch train --data out/demo/studio --out atom.pt --preset full --device cuda     # ResNet-50 at 224
//   posewatch train --data out/demo/studio --out atom.pt --resume                        # after Ctrl-C
//   posewatch launch --nproc 2 -- train --data out/demo/studio --out atom.pt             # 2 ranks (data-parallel)
//
// Writes MODEL (the model file), MODEL's stem + ".train.json" (the training summary, per-epoch table included) and,
// while running, MODEL + ".ckpt" (removed when training finishes). The per-epoch table goes to stdout.
// This file also registers the learn module's monitor and segmentation factories (learn/registry.h), so that
// `posewatch score --monitors ...,atom --atom FILE` and `--seg-model FILE` work in LibTorch builds.
#include <filesystem>
#include <iostream>

#include "../command.h"
#include "../distributed_flags.h"
#include "../precision_flag.h"
#include "posewatch/base/file.h"
#include "posewatch/base/logging.h"
#include "posewatch/data/dataset.h"
#include "posewatch/data/dataset_flags.h"
#include "posewatch/learn/atom_train_dataset.h"
#include "posewatch/learn/precision.h"
#include "posewatch/learn/probe_training.h"
#include "posewatch/learn/registry.h"
#include "posewatch/learn/torch_runtime.h"

namespace posewatch::cli {
namespace {

/// MODEL.pt -> MODEL.train.json (beside the model).
std::string SummaryPath(const std::string& model_path) {
  std::filesystem::path p(model_path);
  return (p.parent_path() / (p.stem().string() + ".train.json")).string();
}

class TrainCommand : public Command {
 public:
  std::string name() const override { return "train"; }
  std::string help() const override {
    return "Train a learned monitor: the probe (the estimator's outputs, and its features when the predictions carry "
           "them -> the four losses) or, with --arch paper, ATOM (ResNet on grey crop + predicted silhouette, joints "
           "and camera, with mesh augmentation)";
  }
  void Configure(CLI::App& app) override {
    const learn::AtomDatasetTrainOptions d;
    app.add_option("--data", data_, "Dataset directory, posewatch.json or dataset .npz (with predictions)")
        ->required();
    data::AddDatasetOverrideFlags(app, &overrides_);
    app.add_option("--out", out_, "Model file to write (atomically); the summary goes to <stem>.train.json beside it")
        ->required();
    app.add_option("--arch", arch_,
                   "auto (default): features when the predictions carry pred_features, else paper; features: the "
                   "white-box probe (outputs + the estimator's features); outputs: the black-box probe (outputs "
                   "only); paper: the paper's image ATOM")
        ->check(CLI::IsMember({"auto", "features", "outputs", "paper"}))
        ->capture_default_str();
    app.add_option("--extra-data", extra_data_,
                   "Probe: additional labelled splits of the same estimator (synth --estimator, seeds of their own); "
                   "every sequence is used, the last 20 % of each for validation; repeatable")
        ->expected(1, -1);
    app.add_flag("--no-probe-motion", no_probe_motion_,
                 "Probe: leave out the track's motion cue (MotionM: does the mesh face the way the person walks), "
                 "which the probe reads by default and for which it follows each person id over time");
    app.add_option("--ranking-weight", ranking_weight_,
                   "Probe: weight of a pairwise ranking term on the MPJPE output beside the MSE (0 = MSE alone)")
        ->check(CLI::Range(0.0, 100.0))
        ->capture_default_str();
    app.add_option("--preset", preset_, "cpu: ResNet-18 at 128 px (default); full: ResNet-50 at 224 px, as the paper")
        ->check(CLI::IsMember({"cpu", "full"}))
        ->capture_default_str();
    backbone_opt_ = app.add_option("--backbone", backbone_, "resnet18, resnet34 or resnet50 (default: the preset's)")
                        ->check(CLI::IsMember({"resnet18", "resnet34", "resnet50"}));
    input_opt_ = app.add_option("--input-size", input_size_,
                                "Network input side in px, a multiple of 32 (default: the preset's; 128 / 224)")
                     ->check(CLI::Range(32, 512));
    epochs_opt_ = app.add_option("--epochs", epochs_, "Maximum epochs (default: the preset's; 8 / 30)")
                      ->check(CLI::Range(1, 10000));
    batch_opt_ = app.add_option("--batch", batch_, "Batch size (probe default 256)")
                     ->check(CLI::Range(2, 65536))
                     ->capture_default_str();
    lr_opt_ = app.add_option("--lr", lr_, "Initial learning rate of Adam (cosine schedule)")
                  ->check(CLI::Range(1e-7, 1.0))
                  ->capture_default_str();
    app.add_option("--ablation", ablation_, "none, noAug (no augmentation), noJoint (no joints), noMask (no silhouette)")
        ->check(CLI::IsMember({"none", "noAug", "noJoint", "noMask"}))
        ->capture_default_str();
    app.add_option("--seed", seed_, "Seed of initialisation, batch order and augmentation")->capture_default_str();
    app.add_option("--aug-prob", aug_prob_, "Probability of perturbing a training sample per epoch (paper: 0.6)")
        ->check(CLI::Range(0.0, 1.0))
        ->capture_default_str();
    app.add_option("--aug-turn", aug_turn_,
                   "Probability that a perturbed sample's body is also turned by ~180 degrees about its vertical "
                   "axis (front/back confusion; 0 = the paper's augmentation)")
        ->check(CLI::Range(0.0, 1.0))
        ->capture_default_str();
    selection_start_opt_ = app.add_option("--selection-start", selection_start_,
                                          "Fraction of the epochs before which no epoch is selected as best "
                                          "(default 0.5)")
                               ->check(CLI::Range(0.0, 1.0));
    patience_opt_ = app.add_option("--patience", patience_,
                                   "Early stopping: epochs without validation improvement (0 = off)")
                        ->check(CLI::Range(0, 1000));
    app.add_option("--time-budget", time_budget_s_,
                   "Stop after the epoch that passes this many seconds of training (0 = none)")
        ->check(CLI::Range(0.0, 1e9))
        ->capture_default_str();
    app.add_option("--max-train-samples", max_train_, "Use at most this many training samples (0 = all)")
        ->check(CLI::Range(int64_t{0}, int64_t{1} << 40))
        ->capture_default_str();
    app.add_flag("--resume", resume_, "Continue from MODEL.ckpt if it exists (same data and options)");
    app.add_option("--device", device_, "cpu, cuda or cuda:N (CUDA needs a CUDA build of LibTorch)")
        ->capture_default_str();
    precision_.Add(app, "ATOM's training and validation (the probe, a small MLP, always runs in fp32)");
    distributed_.Add(app);
  }

  base::Status Run(const GlobalFlags& all_ranks_global) override {
    if (arch_ != "paper") {
      POSEWATCH_ASSIGN_OR_RETURN(data::Dataset probe_ds, data::Dataset::Open(data_, overrides_));
      std::string arch = arch_;
      if (arch == "auto") {
        POSEWATCH_ASSIGN_OR_RETURN(const int64_t features, probe_ds.NumPredictionFeatures());
        arch = ablation_ != "none" ? "paper" : features > 0 ? "features" : "paper";
        POSEWATCH_LOG(kInfo) << "--arch auto: " << arch
                             << (features > 0 ? " (the predictions carry pred_features)"
                                              : " (the predictions carry no pred_features)");
      } else if (ablation_ != "none") {
        return base::InvalidArgumentError("--ablation " + ablation_ + " is an ablation of the paper's ATOM: use it "
                                          "with --arch paper (or without --arch), not --arch " + arch_);
      }
      if (arch != "paper") return RunProbe(all_ranks_global, std::move(probe_ds), arch);
    }
    if (!extra_data_.empty()) {
      return base::InvalidArgumentError("--extra-data trains the probe; the paper's ATOM (--arch paper) trains on the "
                                        "--data split alone");
    }
    POSEWATCH_ASSIGN_OR_RETURN(const learn::DistributedOptions dist, distributed_.Resolve());
    const GlobalFlags global = DistributedFlags::ForRank(all_ranks_global, dist);
    const bool writes = dist.rank == 0;  // only rank 0 writes the model and the summary
    const int threads = learn::ConfigureTorchThreads();
    POSEWATCH_RETURN_IF_ERROR(learn::CheckDevice(device_));
    learn::AtomDatasetTrainOptions o =
        preset_ == "full" ? learn::AtomDatasetTrainOptions::PaperPreset() : learn::AtomDatasetTrainOptions{};
    learn::AtomTrainOptions& t = o.train;
    if (backbone_opt_->count() > 0) {
      POSEWATCH_ASSIGN_OR_RETURN(t.architecture.backbone, learn::BackboneFromString(backbone_));
    }
    if (input_opt_->count() > 0) t.architecture.input_size = input_size_;
    if (epochs_opt_->count() > 0) t.epochs = epochs_;
    if (patience_opt_->count() > 0) t.early_stopping_patience = patience_;
    if (selection_start_opt_->count() > 0) t.selection_start_fraction = selection_start_;
    t.batch_size = batch_;
    t.learning_rate = lr_;
    t.seed = seed_;
    t.augmentation.probability = aug_prob_;
    t.augmentation.turn_probability = aug_turn_;
    t.max_train_seconds = time_budget_s_;
    o.max_train_samples = max_train_;
    o.device = device_;
    POSEWATCH_ASSIGN_OR_RETURN(learn::Ablation ablation, learn::AblationFromString(ablation_));
    learn::ApplyAblation(ablation, &t);
    t.checkpoint_path = out_ + ".ckpt";
    t.resume = resume_;
    t.distributed = dist;
    POSEWATCH_ASSIGN_OR_RETURN(t.precision, learn::PrecisionFromString(precision_.text()));
    POSEWATCH_RETURN_IF_ERROR(o.Validate());
    const std::filesystem::path parent = std::filesystem::path(out_).parent_path();
    if (!parent.empty()) POSEWATCH_RETURN_IF_ERROR(base::CreateDirectories(parent.string()));
    if (writes && !resume_ && base::PathExists(t.checkpoint_path)) {
      POSEWATCH_LOG(kWarning) << t.checkpoint_path << " exists from an interrupted run; starting over "
                              << "(use --resume to continue it)";
    }

    POSEWATCH_ASSIGN_OR_RETURN(data::Dataset ds, data::Dataset::Open(data_, overrides_));
    base::ConsoleProgressBar bar(ProgressOptions(global));
    t.progress = bar.Callback();
    POSEWATCH_LOG(kInfo) << "training ATOM (" << learn::ToString(t.architecture.backbone) << " at "
                         << t.architecture.input_size << " px, ablation " << learn::ToString(ablation) << ") on "
                         << ds.spec().name << " (" << ds.size() << " samples), " << threads << " threads, " << device_
                         << (dist.enabled() ? ", rank 0 of " + std::to_string(dist.world_size) + " (global batch " +
                                                  std::to_string(t.batch_size * dist.world_size) + ")"
                                            : std::string());
    base::StatusOr<learn::AtomDatasetTrainResult> result = learn::TrainAtom(ds, o);
    bar.Finish();
    if (!result.ok()) return result.status();
    if (!writes) return base::Status::Ok();
    POSEWATCH_RETURN_IF_ERROR(result->model.Save(out_));
    const std::string summary_path = SummaryPath(out_);
    POSEWATCH_RETURN_IF_ERROR(base::WriteFileAtomically(summary_path, result->summary.ToJson()));
    std::cout << result->summary.FullReport();
    std::cout << "samples: " << result->train_samples << " train, " << result->validation_samples << " validation, "
              << result->skipped_samples << " skipped; cache " << result->cache_seconds << " s; augmentation "
              << result->augment_ms_per_example << " ms per perturbed example\n";
    std::cout << "model written to " << out_ << ", summary to " << summary_path << "\n";
    return base::Status::Ok();
  }

 private:
  base::Status RunProbe(const GlobalFlags& global, data::Dataset ds, const std::string& arch) {
    learn::ProbeTrainOptions o;
    POSEWATCH_ASSIGN_OR_RETURN(o.architecture.inputs, learn::ProbeInputsFromString(arch));
    if (epochs_opt_->count() > 0) o.epochs = epochs_;
    o.seed = seed_;
    o.ranking_weight = ranking_weight_;
    o.architecture.motion = !no_probe_motion_;
    if (lr_opt_->count() > 0) o.learning_rate = lr_;
    if (batch_opt_->count() > 0) o.batch_size = batch_;
    POSEWATCH_RETURN_IF_ERROR(o.Validate());
    const std::filesystem::path parent = std::filesystem::path(out_).parent_path();
    if (!parent.empty() && !base::PathExists(parent.string())) {
      return base::NotFoundError("--out " + out_ + ": the folder " + parent.string() + " does not exist");
    }
    std::vector<data::Dataset> extra;
    for (const std::string& path : extra_data_) {
      base::StatusOr<data::Dataset> e = data::Dataset::Open(path);
      if (!e.ok()) return e.status().WithContext("--extra-data");
      extra.push_back(std::move(e).value());
    }
    std::vector<const data::Dataset*> extra_ptr;
    for (const data::Dataset& e : extra) extra_ptr.push_back(&e);
    base::ConsoleProgressBar bar(ProgressOptions(global));
    o.progress = bar.Callback();
    POSEWATCH_LOG(kInfo) << "training the " << arch << " probe on " << ds.spec().name << " (" << ds.size()
                         << " samples) and " << extra.size() << " extra split(s)";
    base::StatusOr<learn::ProbeTrainingResult> r = learn::TrainProbe(ds, extra_ptr, o);
    bar.Finish();
    if (!r.ok()) return r.status();
    POSEWATCH_RETURN_IF_ERROR(r->model.Save(out_));
    const std::string summary_path = SummaryPath(out_);
    POSEWATCH_RETURN_IF_ERROR(base::WriteFileAtomically(summary_path, r->summary.ToJson()));
    std::cout << r->summary.FullReport();
    std::cout << "model written to " << out_ << ", summary to " << summary_path << "\n";
    return base::Status::Ok();
  }

  std::string data_;
  std::string arch_ = "auto";
  std::vector<std::string> extra_data_;
  double ranking_weight_ = 0.0;
  bool no_probe_motion_ = false;
  data::DatasetOverrides overrides_;
  std::string out_;
  std::string preset_ = "cpu";
  std::string backbone_ = "resnet18";
  int input_size_ = 128;
  int epochs_ = 8;
  int batch_ = learn::AtomTrainOptions{}.batch_size;
  double lr_ = learn::AtomTrainOptions{}.learning_rate;
  std::string ablation_ = "none";
  uint64_t seed_ = 0;
  double aug_prob_ = learn::MeshAugmentOptions{}.probability;
  double aug_turn_ = learn::MeshAugmentOptions{}.turn_probability;
  int patience_ = 4;
  double time_budget_s_ = 0.0;
  int64_t max_train_ = 0;
  bool resume_ = false;
  std::string device_ = "cpu";
  DistributedFlags distributed_;
  PrecisionFlag precision_;
  CLI::Option* backbone_opt_ = nullptr;
  CLI::Option* batch_opt_ = nullptr;
  CLI::Option* lr_opt_ = nullptr;
  CLI::Option* input_opt_ = nullptr;
  CLI::Option* epochs_opt_ = nullptr;
  CLI::Option* patience_opt_ = nullptr;
  CLI::Option* selection_start_opt_ = nullptr;
  double selection_start_ = 0.5;
};

}  // namespace
POSEWATCH_REGISTER_COMMAND(TrainCommand)
}  // namespace posewatch::cli
