// `posewatch estimate` — run the learned estimator over a dataset and write its predictions in GraphCMR's names.
//
//   posewatch estimate --model out/demo/models/estimator.pt --data out/demo/street --out street_hmr.npz
//   posewatch score --data out/demo/street --predictions street_hmr.npz --out scores.csv     # then as usual
//   posewatch estimate --model est.pt --data h36m_valid_protocol2.npz --image-root /data/h36m --out h36m_hmr.npz
//
// Reads only each sample's image (`imgname`) and box (`center`, `scale`); the output's row i is sample i
// (data/predictions_file.h: pred_vertices, pred_camera, pred_rotmat, pred_betas, pred_pose; a sample whose
// image cannot be decoded is a row of NaN, counted on stdout). The dataset flags are those of `losses`.
#include <cstdio>

#include "../command.h"
#include "../precision_flag.h"
#include "posewatch/base/file.h"
#include "posewatch/data/dataset.h"
#include "posewatch/data/dataset_flags.h"
#include "posewatch/data/estimate_dataset.h"
#include "posewatch/data/predictions_file.h"
#include "posewatch/learn/hmr_estimator.h"

namespace posewatch::cli {
namespace {

class EstimateCommand : public Command {
 public:
  std::string name() const override { return "estimate"; }
  std::string help() const override {
    return "Run a posewatch-hmr estimator over a dataset's images and boxes and write its predictions (.npz, "
           "GraphCMR names) for --predictions";
  }
  void Configure(CLI::App& app) override {
    app.add_option("--model", model_, "Estimator model file written by train-estimator (.pt)")->required();
    app.add_option("--data", data_,
                   "Dataset: a synthetic split directory, a posewatch.json, or a GraphCMR/SPIN dataset .npz")
        ->required();
    app.add_option("--out", out_,
                   "Output .npz: pred_vertices, pred_camera, pred_rotmat, pred_betas, pred_pose (row i = sample i)")
        ->required();
    app.add_option("--batch", batch_, "Images per network call (0 = the estimator's default, 32)")
        ->check(CLI::Range(0, 4096))
        ->capture_default_str();
    app.add_option("--device", device_, "cpu, cuda or cuda:N")->capture_default_str();
    data::AddDatasetOverrideFlags(app, &overrides_);
    precision_.Add(app, "the estimator's encoder");
  }
  base::Status Run(const GlobalFlags& global) override {
    // Before the work: an --out that cannot be written fails now, not after every sample was estimated.
    if (base::Status out = base::CheckOutputFile(out_); !out.ok()) return out.WithContext("--out");
    learn::HmrEstimator::LoadOptions load;
    load.device = device_;
    POSEWATCH_ASSIGN_OR_RETURN(load.precision, learn::PrecisionFromString(precision_.text()));
    base::StatusOr<std::unique_ptr<learn::HmrEstimator>> est = learn::HmrEstimator::Load(model_, load);
    if (!est.ok()) {
      return base::Status(est.status().code(), "--model " + model_ + ": cannot load a posewatch-hmr estimator: " +
                                                   est.status().message());
    }
    POSEWATCH_ASSIGN_OR_RETURN(data::Dataset ds, data::Dataset::Open(data_, overrides_));
    base::ConsoleProgressBar bar(ProgressOptions(global));
    data::EstimateDatasetOptions options;
    options.batch = batch_;
    options.threads = global.threads;
    options.progress = bar.Callback();
    base::StatusOr<data::DatasetEstimates> r = data::EstimateDataset(ds, **est, options);
    bar.Finish();
    if (!r.ok()) return r.status();
    // The shape of the outputs; from the model when no output is valid, so that such a dataset still gives a
    // (NaN) file.
    data::PredictionsShape shape{(*est)->body_model().num_vertices(), (*est)->info().architecture.num_betas};
    if (r->invalid < static_cast<int64_t>(r->estimates.size())) {
      POSEWATCH_ASSIGN_OR_RETURN(shape, data::InferPredictionsShape(r->estimates));
    }
    POSEWATCH_RETURN_IF_ERROR(data::WritePredictionsNpz(out_, r->estimates, shape));
    std::printf("%s -> %s\n", r->BriefReport().c_str(), out_.c_str());
    std::printf("dataset %s (%lld samples), model %s, body model %s (%d vertices)\n", ds.spec().name.c_str(),
                static_cast<long long>(ds.size()), model_.c_str(), (*est)->body_model().name().c_str(),
                (*est)->body_model().num_vertices());
    return base::Status::Ok();
  }

 private:
  std::string model_;
  std::string data_;
  std::string out_;
  int batch_ = 0;
  std::string device_ = "cpu";
  data::DatasetOverrides overrides_;
  PrecisionFlag precision_;
};

}  // namespace
POSEWATCH_REGISTER_COMMAND(EstimateCommand)
}  // namespace posewatch::cli
