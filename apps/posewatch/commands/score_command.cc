// `posewatch score` — run the monitors over every sample of a dataset and write one CSV row per sample.
//
//   posewatch score --data out/demo/studio --monitors feature,canny,time,seg --seg-masks masks/ --out scores.csv
//   posewatch score --data out/demo/studio --shard 1/4 --no-times --out scores.1.csv   # machine 1 of 0..3
//
// --shard K/N scores the whole sequences of shard K (pipeline/score_shard.h: the rule, the file's metadata line);
// `posewatch merge-scores` joins the N files. The shard line records the flags below that change the numbers
// (ShardSettingsJson) so that merge refuses shards scored differently; paths are not recorded (each machine may
// mount the data elsewhere) — the same model and rules files on every machine are the caller's part.
//
// Extending: BuildSuiteFromFlags() below puts the flags into a monitors::SuiteSpec and the library builds the
// suite (monitors/suite_spec.h, the same function Python and `watch` use). Any name in --monitors that is not
// built in (e.g. "atom") and --seg-model go through the factories of posewatch/monitors/registry.h, which the
// learn module registers (LibTorch builds). Adding a learned monitor therefore needs no change to this file
// unless it needs a flag of its own: add it to ScoreFlags and to SuiteSpec.
#include <opencv2/core.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>

#include <nlohmann/json.hpp>

#include "../command.h"
#include "../precision_flag.h"
#include "posewatch/base/file.h"
#include "posewatch/base/logging.h"
#include "posewatch/base/threads.h"
#include "posewatch/data/dataset.h"
#include "posewatch/data/dataset_flags.h"
#include "posewatch/monitors/registry.h"
#include "posewatch/monitors/suite_spec.h"
#include "posewatch/monitors/temporal_monitor.h"
#include "posewatch/monitors/reject_rules.h"
#include "posewatch/pipeline/score_dataset.h"
#include "posewatch/pipeline/score_shard.h"
#include "posewatch/monitors/segmentation.h"
#include "posewatch/monitors/suite.h"

namespace posewatch::cli {
namespace {

/// Everything `posewatch score` can be told.
struct ScoreFlags {
  std::string data;
  std::string out;
  std::vector<std::string> monitors = {"feature", "canny", "time"};
  std::string seg_masks;                 ///< directory of PNGs or an .npz (precomputed masks)
  std::string seg_mask_space = "original";
  std::string seg_model;                 ///< model file for the registered "model" segmentation factory
  /// ATOM models for the registered "atom" factory: "FILE" (monitor "atom") or "NAME=FILE" (monitor NAME, e.g.
  /// "atom_noaug=noaug.pt" for the ablations of Table II). Each one runs; "atom" in --monitors is optional.
  std::vector<std::string> atom;
  /// Causal per-track averages (monitors/temporal_monitor.h): "NAME" or "NAME=ALPHA" of an --atom monitor; each
  /// adds the monitor NAME_ema beside NAME.
  std::vector<std::string> ema;
  int feature_levels = monitors::SuiteSpec{}.feature_orb_levels;
  int time_history = monitors::TimeMonitor::Options{}.history;
  std::string time_shape_average = "paper_half";
  std::string reject;  ///< rules file from `posewatch calibrate` ("" = no decisions)
  std::string domain;  ///< deployment domain for domain-binned rules ("" = the dataset's domain)
  std::string shard;   ///< "K/N" ("" = the whole dataset)
  bool no_times = false;  ///< leave the _ms columns empty (byte-identical output across runs and shards)
  std::string precision = "auto";  ///< the learned monitors' and segmenter's arithmetic (fp32, bf16, auto)
};

/// The flags that change the numbers, for a shard's metadata line (merge-scores compares them). Paths are left
/// out on purpose: the machines of one run may mount the data, models and rules in different places.
std::string ShardSettingsJson(const ScoreFlags& flags, const data::DatasetOverrides& overrides) {
  std::vector<std::string> atom_names;
  for (const std::string& a : flags.atom) {
    base::StatusOr<monitors::AtomSpec> spec = monitors::ParseAtomSpec(a, "--atom");
    atom_names.push_back(spec.ok() ? spec->name : a);
  }
  nlohmann::json j = {
      {"monitors", flags.monitors},
      {"atom", atom_names},
      {"seg", !flags.seg_masks.empty() ? "masks" : !flags.seg_model.empty() ? "model" : "none"},
      {"seg_mask_space", flags.seg_mask_space},
      {"time_history", flags.time_history},
      {"time_shape_average", flags.time_shape_average},
      {"reject", !flags.reject.empty()},
      {"domain", flags.domain},
      {"mesh", overrides.mesh},
      {"times", !flags.no_times},
  };
  if (!flags.ema.empty()) j["ema"] = flags.ema;
  // Listed only when changed, so that shards at the default keep their settings line as it was.
  if (flags.feature_levels != monitors::SuiteSpec{}.feature_orb_levels) j["feature_levels"] = flags.feature_levels;
  // bf16 changes a network's numbers; shards without a network keep their settings line as it was.
  if (!flags.atom.empty() || !flags.seg_model.empty()) j["precision"] = flags.precision;
  return j.dump();
}

/// Flags -> suite: the flags as a monitors::SuiteSpec, built by the library (the checks live there once).
base::StatusOr<monitors::MonitorSuite> BuildSuiteFromFlags(const ScoreFlags& flags, const data::Dataset& dataset) {
  monitors::SuiteSpec spec;
  spec.names = monitors::SuiteSpecNames::CommandLine();
  spec.monitors = flags.monitors;
  for (const std::string& flag : flags.atom) {
    POSEWATCH_ASSIGN_OR_RETURN(monitors::AtomSpec a, monitors::ParseAtomSpec(flag, "--atom"));
    spec.atoms.push_back(std::move(a));
  }
  for (const std::string& flag : flags.ema) {
    POSEWATCH_ASSIGN_OR_RETURN(monitors::EmaSpec e, monitors::ParseEmaSpec(flag, "--ema"));
    spec.ema.push_back(std::move(e));
  }
  spec.seg_masks = flags.seg_masks;
  spec.seg_mask_space = flags.seg_mask_space;
  spec.seg_model = flags.seg_model;
  spec.feature_orb_levels = flags.feature_levels;
  spec.time_history = flags.time_history;
  spec.time_shape_average = flags.time_shape_average;
  if (!flags.reject.empty()) {
    base::StatusOr<std::vector<monitors::RejectRule>> rules = monitors::ReadRejectRules(flags.reject);
    if (!rules.ok()) return rules.status().WithContext("--reject");
    spec.reject = std::move(rules).value();
    spec.reject_source = flags.reject;
    spec.domain = flags.domain.empty() ? dataset.spec().domain : flags.domain;
  }
  spec.body_model = dataset.body_model_ptr();
  spec.precision = flags.precision;
  return monitors::BuildSuite(spec);
}

class ScoreCommand : public Command {
 public:
  std::string name() const override { return "score"; }
  std::string help() const override {
    return "Run the monitors on every sample of a dataset (in sequence order) and write a per-sample CSV";
  }
  void Configure(CLI::App& app) override {
    app.add_option("--data", f_.data, "Dataset directory or posewatch.json")->required();
    data::AddDatasetOverrideFlags(app, &overrides_);
    app.add_option("--out", f_.out,
                   "Output CSV: index, then per monitor <m>_badness, <m>_valid, <m>_ms, <m>_pred_mask_iou, "
                   "<m>_pred_mpjpe_mm, <m>_pred_rec_mm, <m>_pred_shape_mm (with --reject: then decision, "
                   "decision_reason)")
        ->required();
    app.add_option("--reject", f_.reject,
                   "Rules file from `posewatch calibrate`: adds the columns decision (accept/reject) and "
                   "decision_reason (which rule, its bin and its guarantee)");
    app.add_option("--domain", f_.domain,
                   "Deployment domain for domain-binned rules (default: the dataset's domain)");
    app.add_option("--monitors", f_.monitors,
                   "Comma-separated monitors: feature, canny, time, seg (needs --seg-masks or --seg-model), motion, "
                   "atom (needs --atom)")
        ->delimiter(',')
        ->capture_default_str();
    auto* masks = app.add_option("--seg-masks", f_.seg_masks,
                                 "Precomputed person masks for seg: a directory of PNGs (one per image, named like "
                                 "the image; binary or instance-labelled) or an .npz with 'masks' [K,H,W]");
    app.add_option("--seg-mask-space", f_.seg_mask_space,
                   "Grid of the precomputed masks: original (full image) or crop (the 224 crop)")
        ->check(CLI::IsMember({"original", "crop"}))
        ->capture_default_str();
    auto* model = app.add_option("--seg-model", f_.seg_model,
                                 "Segmentation model file for seg (TorchScript or posewatch's segmenter; LibTorch "
                                 "builds)");
    masks->excludes(model);
    app.add_option("--atom", f_.atom,
                   "ATOM model: FILE (monitor 'atom') or NAME=FILE (e.g. atom_noaug=noaug.pt); repeatable; "
                   "LibTorch builds");
    PrecisionFlag::AddTo(app, &f_.precision, "the learned networks (--atom, --seg-model)");
    app.add_option("--ema", f_.ema,
                   "NAME or NAME=ALPHA: also run the causal per-track moving average of the --atom monitor NAME "
                   "(alpha default 0.3) as the monitor NAME_ema; repeatable")
        ->expected(1, -1);
    app.add_option("--feature-levels", f_.feature_levels,
                   "FeatureM's ORB pyramid levels (fewer: faster; scores and calibrated thresholds hold for the "
                   "level count they were computed with)")
        ->check(CLI::Range(1, 16))
        ->capture_default_str();
    app.add_option("--time-history", f_.time_history, "TimeM history length h (frames)")
        ->check(CLI::Range(1, 1000))
        ->capture_default_str();
    app.add_option("--time-shape-average", f_.time_shape_average,
                   "TimeM shape average: paper_half (the paper's (new + avg) / 2) or cumulative_mean")
        ->check(CLI::IsMember({"paper_half", "cumulative_mean"}))
        ->capture_default_str();
    app.add_option("--shard", f_.shard,
                   "K/N: score only shard K of N (K is 0-based, like a torch.distributed rank: 0/2 and 1/2), "
                   "whole sequences cut contiguously and balanced by frame count; the file starts with a "
                   "metadata line, and `posewatch merge-scores` joins the N files into the unsharded table")
        ->check(CLI::Validator(
            [](std::string& value) {
              base::StatusOr<pipeline::ScoreShard> shard = pipeline::ParseScoreShard(value);
              return shard.ok() ? std::string() : shard.status().message();
            },
            "K/N"));
    app.add_flag("--no-times", f_.no_times,
                 "Leave the <m>_ms columns empty: the file is then the same bytes for any --threads, machine and "
                 "--shard split (merged shards cmp-equal to an unsharded run)");
  }

  base::Status Run(const GlobalFlags& global) override {
    // Before the work: an --out that cannot be written fails now, not after every sample was scored.
    if (base::Status out = base::CheckOutputFile(f_.out); !out.ok()) return out.WithContext("--out");
    POSEWATCH_ASSIGN_OR_RETURN(data::Dataset ds, data::Dataset::Open(f_.data, overrides_));
    POSEWATCH_ASSIGN_OR_RETURN(monitors::MonitorSuite suite, BuildSuiteFromFlags(f_, ds));
    base::ConsoleProgressBar bar(ProgressOptions(global));
    pipeline::ScoreOptions options;
    options.progress = bar.Callback();
    options.record_times = !f_.no_times;
    if (!f_.shard.empty()) {
      base::StatusOr<pipeline::ScoreShard> shard = pipeline::ParseScoreShard(f_.shard);
      if (!shard.ok()) return shard.status().WithContext("--shard");
      options.shard = *shard;
      options.shard_settings_json = ShardSettingsJson(f_, overrides_);
    }
    base::StatusOr<pipeline::ScoreTable> table = pipeline::ScoreDataset(ds, suite, options);
    bar.Finish();
    if (!table.ok()) return table.status();
    POSEWATCH_RETURN_IF_ERROR(table->WriteCsv(f_.out));
    for (const std::string& line : table->InvalidSummary()) POSEWATCH_LOG(kInfo) << line;

    if (table->shard.has_value()) {
      std::printf("dataset %s shard %s: %zu of %lld samples (%zu sequences) -> %s\n", ds.spec().name.c_str(),
                  table->shard->shard.ToString().c_str(), table->rows.size(), static_cast<long long>(ds.size()),
                  table->shard->sequences.size(), f_.out.c_str());
    } else {
      std::printf("dataset %s: %lld samples -> %s\n", ds.spec().name.c_str(), static_cast<long long>(ds.size()),
                  f_.out.c_str());
    }
    for (size_t k = 0; k < table->monitors.size(); ++k) {
      int64_t valid = 0;
      double ms = 0.0;
      for (const pipeline::ScoreRow& row : table->rows) {
        valid += row.outputs[k].valid;
        ms += row.outputs[k].time_ms;
      }
      const double n = static_cast<double>(std::max<size_t>(1, table->rows.size()));
      if (f_.no_times) {
        std::printf("  %-8s valid %lld/%zu\n", table->monitors[k].c_str(), static_cast<long long>(valid),
                    table->rows.size());
      } else {
        std::printf("  %-8s valid %lld/%zu  mean %.3f ms/frame\n", table->monitors[k].c_str(),
                    static_cast<long long>(valid), table->rows.size(), ms / n);
      }
    }
    if (table->has_decisions) {
      int64_t accepted = 0;
      for (const pipeline::ScoreRow& row : table->rows) accepted += row.decision == monitors::Decision::kAccept;
      std::printf("  decisions (%s): accepted %lld/%zu (%.1f %%)\n", f_.reject.c_str(),
                  static_cast<long long>(accepted), table->rows.size(),
                  100.0 * static_cast<double>(accepted) / static_cast<double>(std::max<size_t>(1, table->rows.size())));
    }
    return base::Status::Ok();
  }

 private:
  ScoreFlags f_;
  data::DatasetOverrides overrides_;
};

}  // namespace
POSEWATCH_REGISTER_COMMAND(ScoreCommand)
}  // namespace posewatch::cli
