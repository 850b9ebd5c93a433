// `posewatch train-estimator` — train posewatch-hmr, the mesh estimator the demo watches (README "posewatch-hmr").
//
//   posewatch train-estimator --out out/models/estimator.pt                 # renders its own training data
//   posewatch train-estimator --out est.pt --data h36m_train.json           # or trains on datasets
//
// Without --data it renders --samples studio people from the synthetic benchmark's *train* background pool with
// seeds of its own (never an evaluation pool) and holds --validation-samples more out for the learning curve
// (rendered with --validation-seed, default --seed).
// Writes EST.pt, <stem>.train.json (the learning curve, also printed) and, while it runs, EST.pt.ckpt (atomic,
// every epoch); Ctrl-C saves the checkpoint and exits with 130, --resume continues to the same weights.
#include <filesystem>
#include <iostream>
#include <optional>

#include "../command.h"
#include "../distributed_flags.h"
#include "../precision_flag.h"
#include "posewatch/base/file.h"
#include "posewatch/base/logging.h"
#include "posewatch/data/dataset.h"
#include "posewatch/data/dataset_flags.h"
#include "posewatch/learn/hmr_training.h"
#include "posewatch/learn/precision.h"
#include "posewatch/learn/torch_runtime.h"

namespace posewatch::cli {
namespace {

namespace fs = std::filesystem;

class TrainEstimatorCommand : public Command {
 public:
  std::string name() const override { return "train-estimator"; }
  std::string help() const override {
    return "Train posewatch-hmr, the mesh estimator the monitors watch (renders its own studio training data)";
  }
  void Configure(CLI::App& app) override {
    const learn::HmrTrainOptions d;
    app.add_option("--out", out_, "Estimator model file to write; the learning curve goes to <stem>.train.json")
        ->required();
    app.add_option("--data", data_, "Training dataset(s) with S, part, pose, shape (repeatable); default: render");
    app.add_option("--samples", samples_, "Rendered training samples")
        ->check(CLI::Range(int64_t{32}, int64_t{100000000}))
        ->capture_default_str();
    app.add_option("--validation-samples", validation_samples_, "Rendered held-out samples (learning curve)")
        ->check(CLI::Range(int64_t{0}, int64_t{100000}))
        ->capture_default_str();
    app.add_option("--frames", frames_, "Frames per rendered sequence")->check(CLI::Range(1, 100))->capture_default_str();
    app.add_option("--backbone", backbone_, "resnet18 | resnet34 | resnet50")->capture_default_str();
    app.add_option("--input-size", input_size_, "Network input side in px (multiple of 32)")
        ->check(CLI::Range(32, 512))
        ->capture_default_str();
    app.add_option("--epochs", epochs_, "Epochs")->check(CLI::Range(1, 1000))->capture_default_str();
    app.add_option("--batch", batch_, "Batch size")->check(CLI::Range(2, 1024))->capture_default_str();
    app.add_option("--lr", lr_, "Peak learning rate (warm-up, then cosine)")
        ->check(CLI::Range(1e-7, 1.0))
        ->capture_default_str();
    app.add_option("--clip-grad-norm", clip_grad_norm_, "Largest global gradient norm of a step (0 = no clipping)")
        ->check(CLI::Range(0.0, 1e6))
        ->capture_default_str();
    app.add_option("--time-budget", time_budget_, "Optimisation budget in seconds (0 = none): the cosine schedule "
                                                  "is fitted to the steps that fit")
        ->check(CLI::Range(0.0, 1e7))
        ->capture_default_str();
    app.add_flag("--no-augment", no_augment_, "Train on the crops as rendered (no jitter, rotation, colour, blur)");
    app.add_option("--seed", seed_, "Seed of data, initialisation, order and augmentation")->capture_default_str();
    app.add_option("--validation-seed", validation_seed_,
                   "Hold out the renders a run with this seed holds out (default: --seed), so that runs of "
                   "different seeds print comparable learning curves");
    app.add_flag("--resume", resume_, "Continue from <out>.ckpt when it exists");
    app.add_flag("--procedural-backgrounds", procedural_, "Render over procedural rooms, not the opencv-doc photos");
    app.add_option("--body-model", body_model_, "builtin or an SMPL-layout .npz with J_regressor_h36m")
        ->capture_default_str();
    precision_.Add(app, "training (the encoder's forward and backward; the default schedule was measured in bf16, "
                        "see README \"Mixed precision\")");
    distributed_.Add(app);
  }

  base::Status Run(const GlobalFlags& all_ranks_global) override {
    POSEWATCH_ASSIGN_OR_RETURN(const learn::DistributedOptions dist, distributed_.Resolve());
    const GlobalFlags global = DistributedFlags::ForRank(all_ranks_global, dist);
    const bool writes = dist.rank == 0;  // only rank 0 writes the model and the curve
    learn::ConfigureTorchThreads();
    learn::HmrTrainOptions o;
    o.distributed = dist;
    POSEWATCH_ASSIGN_OR_RETURN(o.architecture.backbone, learn::BackboneFromString(backbone_));
    o.architecture.input_size = input_size_;
    o.samples = samples_;
    o.validation_samples = validation_samples_;
    o.frames_per_sequence = frames_;
    o.epochs = epochs_;
    o.batch_size = batch_;
    o.learning_rate = lr_;
    o.gradient_clip_norm = clip_grad_norm_;
    o.time_budget_s = time_budget_;
    o.augment.enabled = !no_augment_;
    o.seed = seed_;
    o.validation_seed = validation_seed_;
    o.body_model = body_model_;
    o.procedural_backgrounds = procedural_;
    o.checkpoint_path = out_ + ".ckpt";
    o.resume = resume_;
    POSEWATCH_ASSIGN_OR_RETURN(o.precision, learn::PrecisionFromString(precision_.text()));
    POSEWATCH_RETURN_IF_ERROR(o.Validate());
    // --out is checked before the work and its folders made only once the inputs opened; a run that fails
    // leaves none of them behind empty (a checkpoint in them is kept, for --resume).
    const fs::path out_dir = fs::path(out_).parent_path();
    if (!out_dir.empty()) {
      if (base::Status s = base::CheckOutputDirectory(out_dir.string()); !s.ok()) return s.WithContext("--out");
    }
    if (fs::is_directory(out_)) return base::InvalidArgumentError("--out " + out_ + ": is a directory, expected a file");
    std::vector<data::Dataset> datasets;
    for (const std::string& d : data_) {
      base::StatusOr<data::Dataset> ds = data::Dataset::Open(d);
      if (!ds.ok()) return ds.status().WithContext("--data " + d);
      datasets.push_back(std::move(ds).value());
    }
    base::CreatedDirectories made;
    if (!out_dir.empty()) POSEWATCH_RETURN_IF_ERROR(made.Create(out_dir.string()));
    std::vector<const data::Dataset*> ptrs;
    for (const data::Dataset& ds : datasets) ptrs.push_back(&ds);
    base::ConsoleProgressBar bar(ProgressOptions(global));
    o.progress = bar.Callback();
    base::StatusOr<learn::HmrTrainResult> r = learn::TrainHmr(o, ptrs);
    bar.Finish();
    if (!r.ok()) return r.status();
    made.Keep();  // also on ranks that write nothing: rank 0 writes into these folders
    if (!writes) return base::Status::Ok();
    POSEWATCH_RETURN_IF_ERROR(r->model->Save(out_));
    const fs::path p(out_);
    const std::string summary_path = (p.parent_path() / (p.stem().string() + ".train.json")).string();
    POSEWATCH_RETURN_IF_ERROR(base::WriteFileAtomically(summary_path, r->summary.ToJson()));
    std::error_code ec;
    fs::remove(o.checkpoint_path, ec);
    std::cout << r->summary.FullReport();
    std::cout << "estimator written to " << out_ << " (" << r->model->NumParameters() << " parameters), learning "
              << "curve to " << summary_path << "\n";
    return base::Status::Ok();
  }

 private:
  std::string out_;
  std::vector<std::string> data_;
  int64_t samples_ = learn::HmrTrainOptions{}.samples;
  int64_t validation_samples_ = learn::HmrTrainOptions{}.validation_samples;
  int frames_ = learn::HmrTrainOptions{}.frames_per_sequence;
  std::string backbone_ = "resnet18";
  int input_size_ = learn::HmrArchitecture{}.input_size;
  int epochs_ = learn::HmrTrainOptions{}.epochs;
  int batch_ = learn::HmrTrainOptions{}.batch_size;
  double lr_ = learn::HmrTrainOptions{}.learning_rate;
  double clip_grad_norm_ = learn::HmrTrainOptions{}.gradient_clip_norm;
  double time_budget_ = 0.0;
  bool no_augment_ = false;
  uint64_t seed_ = 0;
  std::optional<uint64_t> validation_seed_;
  bool resume_ = false;
  bool procedural_ = false;
  std::string body_model_ = "builtin";
  DistributedFlags distributed_;
  PrecisionFlag precision_;
};

}  // namespace
POSEWATCH_REGISTER_COMMAND(TrainEstimatorCommand)
}  // namespace posewatch::cli
