// `posewatch losses` — the ground-truth losses of every estimator output of a dataset (GraphCMR definitions).
//
//   posewatch losses --data out/demo/studio --out losses.csv
//   posewatch losses --data h36m_p2.json --out h36m_losses.csv
//   posewatch losses --data h36m_valid_protocol2.npz --predictions graphcmr_h36m.npz
//       --body-model SMPL_NEUTRAL.npz --regressor J_regressor_h36m.npy --out h36m_losses.csv   (one line)
//
// CSV: one row per sample, columns index, mask_iou, mpjpe_mm, rec_mm, shape_mm; an empty cell where the
// sample lacks that ground truth. stdout: a summary (means, and GraphCMR's LSP mask accuracy / F1).
#include <cmath>
#include <cstdio>

#include "../command.h"
#include "posewatch/data/dataset.h"
#include "posewatch/data/dataset_flags.h"
#include "posewatch/data/true_losses.h"
#include "posewatch/pipeline/losses_table.h"

namespace posewatch::cli {
namespace {

double Mean(const std::vector<data::TrueLosses>& v, double data::TrueLosses::*field, int64_t* count) {
  double sum = 0;
  *count = 0;
  for (const auto& l : v) {
    if (std::isfinite(l.*field)) {
      sum += l.*field;
      ++*count;
    }
  }
  return *count > 0 ? sum / static_cast<double>(*count) : std::nan("");
}

class LossesCommand : public Command {
 public:
  std::string name() const override { return "losses"; }
  std::string help() const override {
    return "Compute the true losses (Mask IoU, MPJPE, REC, shape error) of each estimator output of a dataset";
  }
  void Configure(CLI::App& app) override {
    app.add_option("--data", data_,
                   "Dataset: a synthetic split directory, a posewatch.json, or a GraphCMR/SPIN dataset .npz")
        ->required();
    app.add_option("--out", out_, "Output CSV: index, mask_iou, mpjpe_mm, rec_mm, shape_mm (empty = no GT)")
        ->required();
    data::AddDatasetOverrideFlags(app, &overrides_);
  }
  base::Status Run(const GlobalFlags& global) override {
    POSEWATCH_ASSIGN_OR_RETURN(data::Dataset ds, data::Dataset::Open(data_, overrides_));
    base::ConsoleProgressBar bar(ProgressOptions(global));
    data::DatasetLossOptions options;
    options.progress = bar.Callback();
    POSEWATCH_ASSIGN_OR_RETURN(data::DatasetLosses losses, data::ComputeDatasetLosses(ds, options));
    bar.Finish();
    POSEWATCH_RETURN_IF_ERROR(pipeline::WriteLossesCsv(out_, losses.per_sample));
    // Summary on stdout: per-loss means over samples that have the ground truth.
    std::printf("dataset %s: %lld samples, mesh %s, body model %s (%d vertices) -> %s\n", ds.spec().name.c_str(),
                static_cast<long long>(ds.size()), std::string(data::ToString(ds.mesh_source())).c_str(),
                ds.body_model().name().c_str(), ds.body_model().num_vertices(), out_.c_str());
    struct Field {
      const char* name;
      double data::TrueLosses::*ptr;
      const char* unit;
    };
    for (const Field f : {Field{"mask_iou", &data::TrueLosses::mask_iou, ""},
                          Field{"mpjpe_mm", &data::TrueLosses::mpjpe_mm, " mm"},
                          Field{"rec_mm", &data::TrueLosses::rec_mm, " mm"},
                          Field{"shape_mm", &data::TrueLosses::shape_mm, " mm"}}) {
      int64_t count = 0;
      const double m = Mean(losses.per_sample, f.ptr, &count);
      if (count > 0) {
        std::printf("  %-9s mean %.4g%s over %lld samples\n", f.name, m, f.unit, static_cast<long long>(count));
      } else {
        std::printf("  %-9s no ground truth\n", f.name);
      }
    }
    if (losses.samples_with_mask > 0) {
      const metrics::MaskConfusion& c = losses.mask_confusion;
      std::printf("  GraphCMR mask evaluation over %lld images: accuracy %.4f, F1 %.4f (person %.4f, background "
                  "%.4f)\n",
                  static_cast<long long>(losses.samples_with_mask), c.Accuracy(), c.MeanF1(), c.PersonF1(),
                  c.BackgroundF1());
    }
    return base::Status::Ok();
  }

 private:
  std::string data_;
  std::string out_;
  data::DatasetOverrides overrides_;
};

}  // namespace
POSEWATCH_REGISTER_COMMAND(LossesCommand)
}  // namespace posewatch::cli
