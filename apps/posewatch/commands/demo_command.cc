// `posewatch demo` — the paper's whole study on the embedded synthetic benchmark, in one command.
//
// The demo is a thin orchestrator over the CLI's own subcommands, run as child processes of the same binary,
// so every stage is exactly what a user would type (each stage's command line is printed and recorded):
//   0. train-estimator (with --estimator learned, the default): posewatch-hmr, the network the demo watches,
//      trained on its own renders of the train background pool (the preset's `estimator` schedule);
//   1. synth: studio (in-distribution) and street (out-of-distribution) splits — their predictions.npz written by
//      the learned estimator from the rendered images and boxes (--estimator learned or FILE.pt) or by
//      sim-graphcmr (--estimator sim) — and a segmenter training set drawn from the `train` background pool with
//      other seeds; with a learned estimator also extra labelled studio splits (train pool, seeds of their own)
//      for the probe;
//   2. train-segmenter: the built-in person segmenter (SegIoU's mask source);
//   3. train: the paper's ATOM (--arch paper) and its ablations noAug, noMask, noJoint on the studio split's
//      first 50 % (+10 % validation); with a learned estimator also the probes (learn/probe_training.h), white-box
//      (`probe`, the estimator's features) and black-box (`probe_outputs`), on the same parts plus the extra splits;
//   4. score: every monitor on every split;
//   5. evaluate: Tables I–III, the extended metrics and the HTML report.
// A stage whose outputs exist and whose command line is unchanged is reused (its stamp in OUT/.stages/);
// --force recomputes everything. A build without LibTorch skips the learned stages, watches sim-graphcmr and
// says so.
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "../command.h"
#include "posewatch/base/file.h"
#include "posewatch/base/logging.h"
#include "posewatch/base/progress.h"

namespace posewatch::cli {
namespace {
namespace fs = std::filesystem;

// The schedule of the demo's train-estimator stage (the flags of `posewatch train-estimator`).
struct EstimatorSchedule {
  int samples = 0;        ///< --samples: training images rendered
  int epochs = 0;         ///< --epochs
  int time_budget_s = 0;  ///< --time-budget in seconds; 0 = no budget (the flag is not passed)
  double learning_rate = 0.0;  ///< --lr (peak); 0 = train-estimator's default (the flag is not passed)
  double gradient_clip_norm = -1.0;  ///< --clip-grad-norm (0 = none); < 0 = train-estimator's default (not passed)
};

// The sizes and schedules of one demo run. Every field is set by name in QuickPreset() / FullPreset().
struct Preset {
  EstimatorSchedule estimator;  ///< the train-estimator stage (with --estimator learned)
  int studio_sequences = 0;     ///< synth studio (evaluation split): --sequences
  int studio_frames = 0;        ///< synth studio: --frames per sequence
  int street_sequences = 0;     ///< synth street (evaluation split): --sequences
  int street_frames = 0;        ///< synth street: --frames per sequence
  int seg_sequences = 0;        ///< segmenter training splits, per domain: --sequences
  int seg_frames = 0;           ///< segmenter training splits: --frames per sequence
  std::string backbone;         ///< train (ATOM and its ablations): --backbone
  int input_size = 0;           ///< train: --input-size, px
  int atom_epochs = 0;          ///< train: --epochs
  int seg_epochs = 0;           ///< train-segmenter: --epochs
  bool atom_ablations = false;  ///< also train ATOM's three ablations (noAug, noMask, noJoint: Table II)
  int label_splits = 0;         ///< extra labelled studio splits for the probe (a learned estimator only)
  int street_label_splits = 0;  ///< extra labelled street splits for the probe (train background pool)
  int label_sequences = 0;      ///< each: --sequences
  int label_frames = 0;         ///< each: --frames per sequence
};

// quick: the CPU default; a 2 000-sample studio split (ATOM trains on its first 1 000) and 800 street samples.
// The whole demo must fit 18 minutes on a 2-core CPU. The estimator is what the rest is judged on, so it gets
// the largest share: 5 000 renders, 15 epochs within a 780 s optimisation budget (its learning-rate schedule is
// fitted to the budget, so a slower CPU trains fewer steps rather than overrunning), in bf16 where the CPU has
// it, at a 1.2e-3 peak learning rate without clipping. On so short a schedule the network under-fits (its
// training error is as high as its held-out one): the higher rate took the held-out median from 128 mm (10 epochs
// at 6e-4) to 107 mm, and 15 epochs rather than 12 lowered the mean of five seeds' medians on a common split by
// 5 mm — within the runs' spread, which is tens of mm (README "What the demo's short schedule reaches"). ATOM's
// three ablations (Table II) would cost as much again and are trained by the full preset only.
// `train-estimator`'s own defaults are the longer schedule that meets the accuracy goal; `demo --estimator
// FILE.pt` watches such a model instead.
Preset QuickPreset() {
  Preset p;
  p.estimator.samples = 5000;
  p.estimator.epochs = 15;
  p.estimator.time_budget_s = 780;
  p.estimator.learning_rate = 1.2e-3;
  p.estimator.gradient_clip_norm = 0;  // the schedule above was measured without clipping
  p.studio_sequences = 100;
  p.studio_frames = 20;
  p.street_sequences = 40;
  p.street_frames = 20;
  p.seg_sequences = 25;
  p.seg_frames = 16;
  p.backbone = "resnet18";
  p.input_size = 128;
  p.atom_epochs = 8;
  p.seg_epochs = 8;
  // 900 more sequences labelled by the network for the probe (180 of them select its epoch): more labelled
  // outputs, and outputs of the street domain (other seeds, the train background pool), are what raised its
  // correlation most (README "Catching posewatch-hmr's failures"); each split costs ~15 s here.
  p.label_splits = 6;
  p.street_label_splits = 3;
  p.label_sequences = 100;
  p.label_frames = 10;
  return p;
}

// full: the paper's scale (ResNet-50 at 224 px, larger splits), for a bigger machine or a GPU.
Preset FullPreset() {
  Preset p;
  p.estimator.samples = 40000;
  p.estimator.epochs = 30;
  p.estimator.time_budget_s = 0;
  p.studio_sequences = 250;
  p.studio_frames = 20;
  p.street_sequences = 100;
  p.street_frames = 20;
  p.seg_sequences = 150;
  p.seg_frames = 20;
  p.backbone = "resnet50";
  p.input_size = 224;
  p.atom_epochs = 30;
  p.seg_epochs = 20;
  p.atom_ablations = true;
  p.label_splits = 6;
  p.street_label_splits = 6;
  p.label_sequences = 250;
  p.label_frames = 20;
  return p;
}

// "0.0012", not std::to_string's "0.001200" (six significant digits are more than these flags need).
std::string FormatFlagNumber(double v) {
  std::ostringstream out;
  out << v;
  return out.str();
}

std::string Quote(const std::string& s) {
  if (s.find_first_of(" \t\"'\\$`") == std::string::npos) return s;
  std::string q = "'";
  for (char c : s) q += (c == '\'') ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

std::string SelfPath() {
  std::error_code ec;
  fs::path p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string("posewatch") : p.string();
}

struct Stage {
  std::string name;
  std::vector<std::string> args;     // after the program name
  std::vector<std::string> outputs;  // must all exist for the stage to be reused
  std::string skipped_reason;        // non-empty: not run
  std::string stamp_extra;           // also recorded in the stamp (e.g. an input file's size and time)
};

// Size and modification time of a file the command line names but does not describe (a given model file).
std::string FileStamp(const std::string& path) {
  std::error_code ec;
  const auto size = fs::file_size(path, ec);
  if (ec) return "missing " + path;
  const auto time = fs::last_write_time(path, ec).time_since_epoch().count();
  return path + " " + std::to_string(size) + " bytes, time " + std::to_string(time);
}

struct StageTime {
  std::string name;
  std::string what;  // "ran", "reused", "skipped: ..."
  double seconds = 0;
};

constexpr const char kNoTorch[] = "this build has no LibTorch (learn module); ATOM and the segmenter are skipped";

// What the demo runs, planned before anything runs: the stages in order and what they share.
struct DemoPlan {
  std::vector<Stage> stages;
  bool learned = false;  ///< the build has the learned stages (LibTorch): the segmenter, ATOM, the probes
  /// Who predicts on the evaluation splits: "" = sim-graphcmr, else a posewatch-hmr model file.
  std::string estimator_file;
  std::string estimator_note;  ///< non-empty: why the demo watches sim-graphcmr although asked for learned
  std::vector<std::string> label_dirs;                      ///< the probe's extra labelled splits
  std::string seg_model;                                    ///< the segmenter's model file
  std::vector<std::pair<std::string, std::string>> atoms;   ///< (model name, --ablation)
  std::vector<std::pair<std::string, std::string>> probes;  ///< (model name, --arch)
};

class DemoCommand : public Command {
 public:
  std::string name() const override { return "demo"; }
  std::string help() const override {
    return "Reproduce the paper's study on the embedded synthetic benchmark and write the report";
  }
  void Configure(CLI::App& app) override {
    app.add_option("--out", out_, "Output directory")->capture_default_str();
    app.add_flag("--force", force_, "Recompute every stage even when its outputs exist");
    app.add_option("--preset", preset_, "quick (this machine, ~15 min) or full (the paper's scale: bigger machine/GPU)")
        ->check(CLI::IsMember({"quick", "full"}))
        ->capture_default_str();
    app.add_option("--seed", seed_, "Base seed of every stage")->capture_default_str();
    app.add_flag("--dry-run", dry_run_, "Print the stages' command lines without running them");
    app.add_option("--estimator", estimator_,
                   "The network the demo watches: learned (train posewatch-hmr first), sim (the simulated "
                   "sim-graphcmr) or a posewatch-hmr model file trained earlier (.pt)")
        ->capture_default_str();
  }

  base::Status Run(const GlobalFlags& global) override {
    const Preset p = preset_ == "full" ? FullPreset() : QuickPreset();
    POSEWATCH_RETURN_IF_ERROR(base::CreateDirectories(out_ + "/.stages"));
    POSEWATCH_RETURN_IF_ERROR(base::CreateDirectories(out_ + "/models"));
    DemoPlan plan;
    plan.learned = CommandAvailable("train") && CommandAvailable("train-segmenter");
    POSEWATCH_RETURN_IF_ERROR(PlanEstimator(p, &plan));
    PlanSplits(p, &plan);
    PlanTraining(p, &plan);
    PlanScoring(&plan);
    PlanEvaluation(&plan);

    const std::string watched = Watched(plan);
    std::cerr << "posewatch demo: preset " << preset_ << ", output " << out_ << ", watching " << watched << "\n";
    if (!plan.learned) std::cerr << "posewatch demo: note: " << kNoTorch << "\n";
    if (!plan.estimator_note.empty()) std::cerr << "posewatch demo: note: " << plan.estimator_note << "\n";
    std::vector<StageTime> times;
    POSEWATCH_RETURN_IF_ERROR(RunStages(global, plan, watched, &times));
    if (dry_run_) return base::Status::Ok();
    PrintSummary(plan, watched, times);
    return base::Status::Ok();
  }

 private:
  std::string Seed(int k) const { return std::to_string(seed_ * 1000 + k); }

  // Who predicts on the evaluation splits; with --estimator learned, the train-estimator stage that makes it.
  base::Status PlanEstimator(const Preset& p, DemoPlan* plan) const {
    if (estimator_ == "learned") {
      if (CommandAvailable("train-estimator")) {
        plan->estimator_file = out_ + "/models/estimator.pt";
        const EstimatorSchedule& e = p.estimator;
        std::vector<std::string> args = {"train-estimator", "--out", plan->estimator_file, "--samples",
                                         std::to_string(e.samples), "--epochs", std::to_string(e.epochs)};
        if (e.time_budget_s > 0) args.insert(args.end(), {"--time-budget", std::to_string(e.time_budget_s)});
        if (e.learning_rate > 0) args.insert(args.end(), {"--lr", FormatFlagNumber(e.learning_rate)});
        if (e.gradient_clip_norm >= 0) {
          args.insert(args.end(), {"--clip-grad-norm", FormatFlagNumber(e.gradient_clip_norm)});
        }
        // bf16 explicitly, as the schedules were measured (`auto` would fall back to fp32 on a CPU without it
        // just the same, with one info line).
        args.insert(args.end(), {"--seed", Seed(5), "--precision", "bf16"});
        plan->stages.push_back(
            {"train-estimator", args,
             {plan->estimator_file, (fs::path(plan->estimator_file).replace_extension("").string() + ".train.json")},
             "", ""});
      } else {
        plan->estimator_note = "this build has no train-estimator (LibTorch); the demo watches sim-graphcmr";
      }
    } else if (estimator_ != "sim") {
      if (!CommandAvailable("estimate")) {
        return base::UnimplementedError("--estimator " + estimator_ +
                                        ": this build has no LibTorch (learn module); use --estimator sim");
      }
      if (!base::PathExists(estimator_)) {
        return base::NotFoundError("--estimator " + estimator_ +
                                   ": no such model file (expected learned, sim or a posewatch-hmr .pt file)");
      }
      plan->estimator_file = estimator_;
    }
    return base::Status::Ok();
  }

  // One synth stage. `evaluation`: labelled by the watched network (evaluation splits and the probe's extra
  // splits).
  void AddSynth(const std::string& name, const std::string& domain, int seqs, int frames, int k,
                const std::string& pool, bool evaluation, DemoPlan* plan) const {
    const std::string& o = out_;
    std::vector<std::string> args = {"synth", "--domain", domain, "--sequences", std::to_string(seqs), "--frames",
                                     std::to_string(frames), "--seed", Seed(k), "--bg-pool", pool, "--out",
                                     o + "/" + name, "--force"};
    const bool by_network = evaluation && !plan->estimator_file.empty();
    if (by_network) args.insert(args.end(), {"--estimator", plan->estimator_file});
    plan->stages.push_back({"synth " + name, args,
                            {o + "/" + name + "/dataset.npz", o + "/" + name + "/predictions.npz"}, "",
                            // A given model file may change under the same path; a trained one is the stage before.
                            by_network && estimator_ != "learned" ? FileStamp(plan->estimator_file) : ""});
  }

  // The evaluation splits, the segmenter's training splits and, with a network watched, the probe's extra
  // labelled splits: studio and street people over the train background pool, seeds of their own.
  void PlanSplits(const Preset& p, DemoPlan* plan) const {
    AddSynth("studio", "studio", p.studio_sequences, p.studio_frames, 1, "eval", true, plan);
    AddSynth("street", "street", p.street_sequences, p.street_frames, 2, "eval", true, plan);
    AddSynth("segtrain_studio", "studio", p.seg_sequences, p.seg_frames, 101, "train", false, plan);
    AddSynth("segtrain_street", "street", p.seg_sequences, p.seg_frames, 102, "train", false, plan);
    if (plan->estimator_file.empty()) return;
    for (int k = 0; k < p.label_splits; ++k) {
      const std::string name = "labels" + std::to_string(k + 1);
      AddSynth(name, "studio", p.label_sequences, p.label_frames, 201 + k, "train", true, plan);
      plan->label_dirs.push_back(out_ + "/" + name);
    }
    for (int k = 0; k < p.street_label_splits; ++k) {
      const std::string name = "labels_street" + std::to_string(k + 1);
      AddSynth(name, "street", p.label_sequences, p.label_frames, 251 + k, "train", true, plan);
      plan->label_dirs.push_back(out_ + "/" + name);
    }
  }

  // The segmenter, ATOM (and its ablations with the full preset) and the probes.
  void PlanTraining(const Preset& p, DemoPlan* plan) const {
    const std::string& o = out_;
    const std::string skipped = plan->learned ? "" : kNoTorch;
    plan->seg_model = o + "/models/segmenter.pt";
    plan->stages.push_back({"train-segmenter",
                            {"train-segmenter", "--data", o + "/segtrain_studio", "--data", o + "/segtrain_street",
                             "--out", plan->seg_model, "--epochs", std::to_string(p.seg_epochs), "--seed", Seed(3)},
                            {plan->seg_model},
                            skipped, ""});
    plan->atoms = {{"atom", "none"}};
    if (p.atom_ablations) {
      plan->atoms.insert(plan->atoms.end(),
                         {{"atom_noaug", "noAug"}, {"atom_nomask", "noMask"}, {"atom_nojoint", "noJoint"}});
    }
    for (const auto& [mname, ablation] : plan->atoms) {
      const std::string path = o + "/models/" + mname + ".pt";
      plan->stages.push_back({"train " + mname,
                              {"train", "--data", o + "/studio", "--out", path, "--backbone", p.backbone,
                               "--input-size", std::to_string(p.input_size), "--epochs", std::to_string(p.atom_epochs),
                               "--arch", "paper", "--ablation", ablation, "--seed", Seed(4)},
                              {path},
                              skipped, ""});
    }
    // The probes watch what the network computed (white-box) or only what it output (black-box); they need the
    // network's predictions files, so a sim-graphcmr demo has none.
    if (!plan->estimator_file.empty()) plan->probes = {{"probe", "features"}, {"probe_outputs", "outputs"}};
    for (const auto& [mname, arch] : plan->probes) {
      const std::string path = o + "/models/" + mname + ".pt";
      std::vector<std::string> args = {"train", "--data", o + "/studio", "--out", path, "--arch", arch, "--seed",
                                       Seed(6)};
      for (const std::string& d : plan->label_dirs) args.insert(args.end(), {"--extra-data", d});
      plan->stages.push_back({"train " + mname, args, {path}, skipped, ""});
    }
  }

  // Every monitor on both evaluation splits: the learned ones where the build has them.
  void PlanScoring(DemoPlan* plan) const {
    const std::string& o = out_;
    for (const std::string split : {"studio", "street"}) {
      std::vector<std::string> args = {"score", "--data", o + "/" + split, "--out", o + "/scores_" + split + ".csv"};
      if (plan->learned) {
        args.insert(args.end(), {"--monitors", std::string("feature,canny,time,seg,") +
                                                   (plan->estimator_file.empty() ? "" : "motion,") + "atom",
                                 "--seg-model", plan->seg_model});
        for (const auto& [mname, ablation] : plan->atoms) {
          args.insert(args.end(), {"--atom", mname == "atom" ? o + "/models/atom.pt"
                                                             : mname + "=" + o + "/models/" + mname + ".pt"});
        }
        for (const auto& [mname, arch] : plan->probes) {
          args.insert(args.end(), {"--atom", mname + "=" + o + "/models/" + mname + ".pt"});
        }
        if (!plan->probes.empty()) args.insert(args.end(), {"--ema", "probe"});
      } else {
        args.insert(args.end(), {"--monitors", "feature,canny,time"});
      }
      plan->stages.push_back({"score " + split, args, {o + "/scores_" + split + ".csv"}, "", ""});
    }
  }

  void PlanEvaluation(DemoPlan* plan) const {
    const std::string& o = out_;
    plan->stages.push_back({"evaluate",
                            {"evaluate", "--data", o + "/studio", "--data", o + "/street", "--scores",
                             o + "/scores_studio.csv", "--scores", o + "/scores_street.csv", "--out", o + "/report"},
                            {o + "/report/index.html", o + "/report/tables.md", o + "/report/results.json"},
                            "", ""});
  }

  std::string Watched(const DemoPlan& plan) const {
    return plan.estimator_file.empty() ? "sim-graphcmr"
           : estimator_ == "learned"   ? "posewatch-hmr (trained by the demo)"
                                       : "posewatch-hmr from " + plan.estimator_file;
  }

  // Runs (or, with --dry-run, prints) every stage in order, reusing a stage whose outputs exist and whose
  // command line is the one recorded in its stamp.
  base::Status RunStages(const GlobalFlags& global, const DemoPlan& plan, const std::string& watched,
                         std::vector<StageTime>* times) const {
    const std::string self = SelfPath();
    bool force_rest = force_;
    for (Stage st : plan.stages) {
      if (st.name == "evaluate" && !dry_run_) AddRunInfo(*times, watched, &st);
      std::string line = Quote(self);
      if (global.threads > 0) line += " --threads " + std::to_string(global.threads);
      if (global.quiet) line += " --quiet";
      for (const auto& a : st.args) line += " " + Quote(a);
      if (!st.skipped_reason.empty()) {
        times->push_back({st.name, "skipped (" + st.skipped_reason + ")", 0});
        continue;
      }
      const std::string stamp = out_ + "/.stages/" + StampName(st.name);
      if (dry_run_) {
        std::cout << line << "\n";
        continue;
      }
      bool outputs_exist = true;
      for (const auto& f : st.outputs) outputs_exist = outputs_exist && base::PathExists(f);
      const std::string stamp_text = line + "\n" + (st.stamp_extra.empty() ? "" : st.stamp_extra + "\n");
      auto old = base::ReadFileToString(stamp);
      if (!force_rest && outputs_exist && old.ok() && *old == stamp_text) {
        std::cerr << "posewatch demo: [" << st.name << "] reused (outputs exist; --force recomputes)\n";
        times->push_back({st.name, "reused", 0});
        continue;
      }
      force_rest = true;  // everything after a recomputed stage depends on it
      std::cerr << "posewatch demo: [" << st.name << "] " << line << "\n";
      const auto t0 = std::chrono::steady_clock::now();
      // Evaluate's stdout (Tables I-III) is the demo's result; other stages' stdout goes to stderr.
      const bool keep_stdout = st.name == "evaluate";
      POSEWATCH_RETURN_IF_ERROR(RunChild(self, global, st.args, keep_stdout).WithContext("stage '" + st.name + "'"));
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      POSEWATCH_RETURN_IF_ERROR(base::WriteFileAtomically(stamp, stamp_text));
      times->push_back({st.name, "ran", s});
    }
    return base::Status::Ok();
  }

  // The report's header says what was run: the preset and the time of every stage before evaluation.
  void AddRunInfo(const std::vector<StageTime>& times, const std::string& watched, Stage* evaluate) const {
    std::string timing;
    for (const auto& t : times) {
      timing += (timing.empty() ? "" : "; ") + t.name + " " +
                (t.what == "ran" ? base::FormatDuration(t.seconds) : t.what);
    }
    evaluate->args.insert(evaluate->args.end(),
                          {"--run-info", "demo=preset " + preset_ + ", seed " + std::to_string(seed_) +
                                             ", estimator " + watched,
                           "--run-info", "demo stages=" + timing});
  }

  // After the evaluate stage's tables: what was missing, what was watched, where the report is, every stage's time.
  void PrintSummary(const DemoPlan& plan, const std::string& watched, const std::vector<StageTime>& times) const {
    if (!plan.learned) {
      // The evaluate stage printed the tables; say again what is missing.
      std::cout << "\nNote: " << kNoTorch << ".\n";
    }
    if (!plan.estimator_note.empty()) std::cout << "\nNote: " << plan.estimator_note << ".\n";
    std::cout << "\nEstimator watched: " << watched << "\n";
    std::cout << "\nReport: " << out_ << "/report/index.html (tables.md and results.json beside it)\n\n";
    std::cout << "| stage | status | time |\n|---|---|---|\n";
    double total = 0;
    for (const auto& t : times) {
      total += t.seconds;
      std::cout << "| " << t.name << " | " << t.what << " | " << base::FormatDuration(t.seconds) << " |\n";
    }
    std::cout << "| total | | " << base::FormatDuration(total) << " |\n";
  }

  static std::string StampName(const std::string& stage) {
    std::string s;
    for (char c : stage) s += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
    return s + ".cmd";
  }

  static base::Status RunChild(const std::string& self, const GlobalFlags& global,
                               const std::vector<std::string>& args, bool keep_stdout) {
    std::vector<std::string> argv_s = {self};
    if (global.threads > 0) argv_s.insert(argv_s.end(), {"--threads", std::to_string(global.threads)});
    if (global.quiet) argv_s.push_back("--quiet");
    argv_s.insert(argv_s.end(), {"--log-level", global.log_level});
    argv_s.insert(argv_s.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& a : argv_s) argv.push_back(a.data());
    argv.push_back(nullptr);
    std::fflush(stdout);
    std::fflush(stderr);
    const pid_t pid = fork();
    if (pid < 0) return base::InternalError("fork failed");
    if (pid == 0) {
      if (!keep_stdout) dup2(STDERR_FILENO, STDOUT_FILENO);
      execv(self.c_str(), argv.data());
      std::perror("posewatch demo: exec");
      _exit(127);
    }
    int status = 0;
    while (waitpid(pid, &status, 0) < 0) {
      if (errno != EINTR) return base::InternalError("waitpid failed");
    }
    if (base::CancellationRequested() || (WIFEXITED(status) && WEXITSTATUS(status) == 130) ||
        (WIFSIGNALED(status) && WTERMSIG(status) == SIGINT)) {
      return base::CancelledError("interrupted; rerun `posewatch demo` to continue where it stopped");
    }
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
      return base::InternalError("the command failed with " +
                                 (WIFEXITED(status) ? "exit code " + std::to_string(WEXITSTATUS(status))
                                                    : "signal " + std::to_string(WTERMSIG(status))) +
                                 " (its error is printed above)");
    }
    return base::Status::Ok();
  }

  std::string out_ = "out/demo";
  bool force_ = false;
  std::string preset_ = "quick";
  uint64_t seed_ = 1;
  bool dry_run_ = false;
  std::string estimator_ = "learned";
};

}  // namespace
POSEWATCH_REGISTER_COMMAND(DemoCommand)
}  // namespace posewatch::cli
