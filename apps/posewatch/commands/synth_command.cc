// `posewatch synth` — generate a synthetic benchmark split, or draw a contact sheet of one.
//
//   posewatch synth --domain street --sequences 50 --frames 10 --seed 1 --out out/street
//   posewatch synth --domain street --seed 1 --estimator out/demo/models/estimator.pt --out out/street_hmr
//   posewatch synth --preview out/street --out docs/synth_street.png
//   posewatch synth --preview out/street_hmr --worst 12 --out docs/hmr_worst_street.png
//   posewatch synth --stats out/studio out/street --out docs/synth_errors.png   # table on stdout
//
// --estimator picks who writes predictions.npz: `sim` (sim-graphcmr, the default) or a posewatch-hmr model file,
// which predicts from the rendered image and the box (a LibTorch build; see synth/generate.h).
#include <iostream>
#include <memory>

#include "../command.h"
#include "../precision_flag.h"
#include "posewatch/base/progress.h"
#ifdef POSEWATCH_CLI_HAS_LEARN
#include "posewatch/learn/hmr_estimator.h"
#endif
#include "posewatch/synth/generate.h"
#include "posewatch/synth/statistics.h"

namespace posewatch::cli {
namespace {

class SynthCommand : public Command {
 public:
  std::string name() const override { return "synth"; }
  std::string help() const override {
    return "Generate a synthetic pedestrian split (images, GT, sim-graphcmr or learned-estimator predictions), or "
           "--preview a contact sheet of one";
  }
  void Configure(CLI::App& app) override {
    app.add_option("--out", out_,
                   "Output directory of the split (must be empty unless --force); with --preview: the sheet PNG")
        ->required();
    auto* preview = app.add_option("--preview", preview_, "Draw a contact sheet of this split directory into --out (PNG)");
    auto* stats = app.add_option("--stats", stats_,
                                 "Error statistics of these split directories: a markdown table on stdout and "
                                 "MPJPE / mask IoU histograms into --out (PNG)")
                      ->expected(1, 16);
    preview->excludes(stats);
    auto* domain = app.add_option("--domain", domain_, "studio (in-distribution) or street (out-of-distribution)")
                       ->check(CLI::IsMember({"studio", "street"}))
                       ->capture_default_str();
    auto* seqs = app.add_option("--sequences", sequences_, "Number of sequences (person tracks)")
                     ->check(CLI::Range(1, 10000000))
                     ->capture_default_str();
    auto* frames = app.add_option("--frames", frames_, "Frames per sequence (10 fps)")
                       ->check(CLI::Range(1, 10000))
                       ->capture_default_str();
    auto* samples = app.add_option("--samples", samples_,
                                   "Exactly this many samples (sequences = ceil(samples / frames)); overrides --sequences")
                        ->check(CLI::Range(int64_t{1}, int64_t{1} << 31));
    auto* seed = app.add_option("--seed", seed_, "Random seed (same seed and options = identical files)")
                     ->capture_default_str();
    auto* model = app.add_option("--body-model", body_model_,
                                 "builtin, or an SMPL-layout .npz (with J_regressor_h36m)")
                      ->capture_default_str();
    auto* pool = app.add_option("--bg-pool", bg_pool_,
                                "Background pool: eval (evaluation splits) or train (segmenter training data)")
                     ->check(CLI::IsMember({"train", "eval"}))
                     ->capture_default_str();
    auto* w = app.add_option("--image-width", width_, "Image width in px (default: studio 640, street 768)")
                  ->check(CLI::Range(64, 4096));
    auto* h = app.add_option("--image-height", height_, "Image height in px (default: studio 480, street 576)")
                  ->check(CLI::Range(64, 4096));
    auto* procedural = app.add_flag("--procedural-backgrounds", procedural_,
                                    "Use procedural backgrounds even when opencv-doc's photos and video are installed");
    auto* data_dir = app.add_option("--background-dir", background_dir_,
                                    "Directory with the opencv-doc photos and vtest.avi")
                         ->capture_default_str();
    auto* force = app.add_flag("--force", force_, "Overwrite the outputs in a non-empty --out directory");
    auto* sim = app.add_option("--sim-option", sim_options_,
                               "Change one parameter of the sim-graphcmr error model, NAME=VALUE (repeatable; names "
                               "as in meta.json's \"estimator\" object, e.g. correlated_fraction=0.9)");
    auto* est = app.add_option("--estimator", estimator_,
                               "Who writes predictions.npz: sim (the simulated sim-graphcmr) or a posewatch-hmr model "
                               "file (.pt from train-estimator), which predicts from the rendered image and box")
                    ->capture_default_str();
    sim->excludes(est);
    // The same default as `estimate`, so that a split labelled here and predictions written there agree.
    precision_.Add(app, "a posewatch-hmr --estimator's encoder");
    app.add_option("--worst", worst_,
                   "With --preview: show the N worst samples by MPJPE (labelled with what went wrong) instead of "
                   "N evenly spread ones")
        ->check(CLI::Range(1, 200))
        ->needs(preview);
    app.add_option("--preview-samples", preview_samples_, "Samples on the contact sheet")
        ->check(CLI::Range(1, 200))
        ->capture_default_str();
    app.add_option("--preview-height", preview_height_, "Panel height of the contact sheet, px")
        ->check(CLI::Range(16, 1024))
        ->capture_default_str();
    for (CLI::Option* o : {domain, seqs, frames, samples, seed, model, pool, w, h, procedural, data_dir, force, sim, est}) {
      o->excludes("--preview");
      o->excludes("--stats");
    }
  }

  base::Status Run(const GlobalFlags& global) override {
    if (!stats_.empty()) {
      std::vector<synth::SplitStatistics> splits;
      for (const std::string& dir : stats_) {
        POSEWATCH_ASSIGN_OR_RETURN(synth::SplitStatistics s, synth::ComputeSplitStatistics(dir));
        splits.push_back(std::move(s));
      }
      std::cout << synth::StatisticsTableMarkdown(splits);
      POSEWATCH_ASSIGN_OR_RETURN(cv::Mat png, synth::DrawErrorHistograms(splits));
      POSEWATCH_RETURN_IF_ERROR(synth::WritePng(out_, png));
      std::cout << "histograms written to " << out_ << "\n";
      return base::Status::Ok();
    }
    if (!preview_.empty()) {
      synth::ContactSheetOptions sheet;
      sheet.max_samples = worst_ > 0 ? worst_ : preview_samples_;
      sheet.worst = worst_ > 0;
      sheet.panel_height = preview_height_;
      POSEWATCH_RETURN_IF_ERROR(synth::WriteContactSheet(preview_, out_, sheet));
      std::cout << "contact sheet of " << preview_ << " written to " << out_ << "\n";
      return base::Status::Ok();
    }
    synth::SynthOptions o;
    POSEWATCH_ASSIGN_OR_RETURN(o.domain, synth::DomainFromString(domain_));
    POSEWATCH_ASSIGN_OR_RETURN(o.bg_pool, synth::BackgroundPoolFromString(bg_pool_));
    o.sequences = sequences_;
    o.frames = frames_;
    o.samples = samples_;
    o.seed = seed_;
    o.body_model = body_model_;
    o.image_width = width_;
    o.image_height = height_;
    o.force = force_;
    o.threads = global.threads;
    o.backgrounds.data_dir = background_dir_;
    o.backgrounds.force_procedural = procedural_;
    for (const std::string& a : sim_options_) POSEWATCH_RETURN_IF_ERROR(o.estimator.Set(a));
    std::unique_ptr<estimator::ImageEstimator> learned;
    if (estimator_ != "sim") {
      POSEWATCH_ASSIGN_OR_RETURN(learned, LoadEstimator(estimator_, precision_.text()));
      o.image_estimator = learned.get();
    }
    base::ConsoleProgressBar bar(ProgressOptions(global));
    o.progress = bar.Callback();
    base::StatusOr<synth::SynthSummary> summary = synth::GenerateSplit(o, out_);
    bar.Finish();
    if (!summary.ok()) return summary.status();
    std::cout << summary->FullReport();
    if (!summary->real_backgrounds) {
      std::cout << "note: procedural backgrounds were used; " << synth::BackgroundLibrary::InstallHint() << "\n";
    }
    return base::Status::Ok();
  }

 private:
  static base::StatusOr<std::unique_ptr<estimator::ImageEstimator>> LoadEstimator(const std::string& path,
                                                                                  const std::string& precision) {
#ifdef POSEWATCH_CLI_HAS_LEARN
    learn::HmrEstimator::LoadOptions load;
    POSEWATCH_ASSIGN_OR_RETURN(load.precision, learn::PrecisionFromString(precision));
    base::StatusOr<std::unique_ptr<learn::HmrEstimator>> est = learn::HmrEstimator::Load(path, load);
    if (!est.ok()) return est.status().WithContext("--estimator " + path);
    return std::unique_ptr<estimator::ImageEstimator>(std::move(*est));
#else
    (void)precision;
    return base::UnimplementedError("--estimator " + path +
                                    ": this build has no LibTorch (learn module), so only --estimator sim is available");
#endif
  }

  PrecisionFlag precision_;
  std::string out_;
  std::string preview_;
  std::vector<std::string> stats_;
  std::string domain_ = "studio";
  int sequences_ = 20;
  int frames_ = 10;
  int64_t samples_ = 0;
  uint64_t seed_ = 0;
  std::string body_model_ = "builtin";
  std::string bg_pool_ = "eval";
  int width_ = 0;
  int height_ = 0;
  bool procedural_ = false;
  std::string background_dir_ = synth::kOpenCvDocDataDir;
  bool force_ = false;
  std::vector<std::string> sim_options_;
  std::string estimator_ = "sim";
  int worst_ = 0;
  int preview_samples_ = 12;
  int preview_height_ = 180;
};

}  // namespace
POSEWATCH_REGISTER_COMMAND(SynthCommand)
}  // namespace posewatch::cli
