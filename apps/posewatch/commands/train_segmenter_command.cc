// `posewatch train-segmenter` — train the built-in person segmenter that SegIoU uses out of the box (our stand-in
// for the paper's Mask R-CNN, §III-E).
//
//   posewatch train-segmenter --out out/demo/segmenter.pt                  # generates its own training data
//   posewatch train-segmenter --out seg.pt --data segdata/studio --data segdata/street
//
// Without --data it generates a studio and a street split (`--images` samples each) from the *train* background
// pool with seeds of its own (never those of an evaluation split) into --work (default: <out dir>/segmenter_data),
// reusing splits already there. The last --heldout fraction of each split's sequences is held out and its IoU
// reported per domain (stdout, and in <stem>.train.json beside the model).
#include <filesystem>
#include <iostream>
#include <memory>

#include "../command.h"
#include "../precision_flag.h"
#include "posewatch/base/file.h"
#include "posewatch/base/logging.h"
#include "posewatch/base/rng.h"
#include "posewatch/data/dataset.h"
#include "posewatch/learn/precision.h"
#include "posewatch/learn/segmenter_model.h"
#include "posewatch/learn/segmenter_training.h"
#include "posewatch/learn/torch_runtime.h"
#include "posewatch/synth/generate.h"

namespace posewatch::cli {
namespace {

namespace fs = std::filesystem;

// Seeds of the segmenter's own training splits: derived from --seed with a salt, so that they differ from the small
// seeds evaluation splits use.
uint64_t SegmenterDataSeed(uint64_t seed, synth::Domain domain) {
  return base::Mix64(seed ^ 0x5365674d61736b73ULL) + static_cast<uint64_t>(domain);
}

class TrainSegmenterCommand : public Command {
 public:
  std::string name() const override { return "train-segmenter"; }
  std::string help() const override {
    return "Train the built-in person segmenter for the SegIoU monitor on synthetic data (train background pool)";
  }
  void Configure(CLI::App& app) override {
    const learn::SegmenterTrainOptions d;
    app.add_option("--out", out_, "Segmenter file to write; the summary goes to <stem>.train.json beside it")
        ->required();
    app.add_option("--data", data_, "Training split(s) with GT masks (repeatable); default: generate them");
    app.add_option("--work", work_, "Where generated training splits go (default: <out dir>/segmenter_data)");
    app.add_option("--images", images_, "Samples per generated domain split")
        ->check(CLI::Range(int64_t{10}, int64_t{10000000}))
        ->capture_default_str();
    app.add_option("--epochs", epochs_, "Epochs")->check(CLI::Range(1, 1000))->capture_default_str();
    app.add_option("--batch", batch_, "Batch size")->check(CLI::Range(2, 1024))->capture_default_str();
    app.add_option("--lr", lr_, "Initial learning rate (cosine schedule)")
        ->check(CLI::Range(1e-7, 1.0))
        ->capture_default_str();
    app.add_option("--input-size", input_size_, "Network input side in px (multiple of 16)")
        ->check(CLI::Range(32, 512))
        ->capture_default_str();
    app.add_option("--width", width_, "Channels of the first level (multiple of 4)")
        ->check(CLI::Range(4, 128))
        ->capture_default_str();
    app.add_option("--heldout", heldout_, "Share of each split's sequences held out for the IoU report")
        ->check(CLI::Range(0.01, 0.9))
        ->capture_default_str();
    app.add_option("--seed", seed_, "Seed of the generated data, initialisation and jitter")->capture_default_str();
    app.add_flag("--force", force_, "Regenerate the training splits even when they exist");
    precision_.Add(app, "training (the whole U-Net)");
  }

  base::Status Run(const GlobalFlags& global) override {
    learn::ConfigureTorchThreads();
    learn::SegmenterTrainOptions o;
    o.architecture.input_size = input_size_;
    o.architecture.base_width = width_;
    o.epochs = epochs_;
    o.batch_size = batch_;
    o.learning_rate = lr_;
    o.heldout_fraction = heldout_;
    o.seed = seed_;
    POSEWATCH_ASSIGN_OR_RETURN(o.precision, learn::PrecisionFromString(precision_.text()));
    POSEWATCH_RETURN_IF_ERROR(o.Validate());
    const fs::path out_dir = fs::path(out_).parent_path();
    if (!out_dir.empty()) POSEWATCH_RETURN_IF_ERROR(base::CreateDirectories(out_dir.string()));
    base::ConsoleProgressBar bar(ProgressOptions(global));

    std::vector<std::string> dirs = data_;
    if (dirs.empty()) {
      const std::string work = work_.empty() ? (out_dir / "segmenter_data").string() : work_;
      POSEWATCH_RETURN_IF_ERROR(base::CreateDirectories(work));
      for (synth::Domain domain : {synth::Domain::kStudio, synth::Domain::kStreet}) {
        const std::string dir = (fs::path(work) / std::string(synth::ToString(domain))).string();
        dirs.push_back(dir);
        if (!force_ && base::PathExists(dir + "/dataset.npz")) {
          POSEWATCH_LOG(kInfo) << "reusing segmenter training split " << dir;
          continue;
        }
        synth::SynthOptions so;
        so.domain = domain;
        so.samples = images_;
        so.seed = SegmenterDataSeed(seed_, domain);
        so.bg_pool = synth::BackgroundPool::kTrain;
        so.force = true;
        so.progress = bar.Callback();
        base::StatusOr<synth::SynthSummary> s = synth::GenerateSplit(so, dir);
        bar.Finish();
        if (!s.ok()) return s.status().WithContext("generating the segmenter's " + std::string(synth::ToString(domain)) +
                                                   " split");
        POSEWATCH_LOG(kInfo) << s->BriefReport();
      }
    }
    std::vector<data::Dataset> datasets;
    for (const std::string& d : dirs) {
      POSEWATCH_ASSIGN_OR_RETURN(data::Dataset ds, data::Dataset::Open(d));
      datasets.push_back(std::move(ds));
    }
    std::vector<const data::Dataset*> ptrs;
    for (const data::Dataset& ds : datasets) ptrs.push_back(&ds);
    o.progress = bar.Callback();
    base::StatusOr<learn::SegmenterTrainResult> r = learn::TrainSegmenter(ptrs, o);
    bar.Finish();
    if (!r.ok()) return r.status();
    POSEWATCH_RETURN_IF_ERROR(r->model.Save(out_));
    const fs::path p(out_);
    const std::string summary_path = (p.parent_path() / (p.stem().string() + ".train.json")).string();
    POSEWATCH_RETURN_IF_ERROR(base::WriteFileAtomically(summary_path, r->summary.ToJson()));
    std::cout << r->summary.FullReport();
    std::cout << "segmenter written to " << out_ << " (" << r->model.NumParameters() << " parameters), summary to "
              << summary_path << "\n";
    return base::Status::Ok();
  }

 private:
  std::string out_;
  std::vector<std::string> data_;
  std::string work_;
  int64_t images_ = 1200;
  int epochs_ = learn::SegmenterTrainOptions{}.epochs;
  int batch_ = learn::SegmenterTrainOptions{}.batch_size;
  double lr_ = learn::SegmenterTrainOptions{}.learning_rate;
  int input_size_ = learn::SegmenterArchitecture{}.input_size;
  int width_ = learn::SegmenterArchitecture{}.base_width;
  double heldout_ = learn::SegmenterTrainOptions{}.heldout_fraction;
  uint64_t seed_ = 0;
  bool force_ = false;
  PrecisionFlag precision_;
};

}  // namespace
POSEWATCH_REGISTER_COMMAND(TrainSegmenterCommand)
}  // namespace posewatch::cli
