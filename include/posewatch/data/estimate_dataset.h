// posewatch/data/estimate_dataset.h — batched inference of an ImageEstimator over a whole dataset.
//
// What `posewatch estimate` does: for every sample, in row order, the image named by `imgname` and the box
// (`center`, `scale`) go to the estimator; nothing else of the sample is read. The estimator sees exactly what it
// would see online — no ground-truth array (S, part, pose, shape, masks) is touched, which the tests check by
// zeroing all of them and asking for bit-identical outputs.
//
//   POSEWATCH_ASSIGN_OR_RETURN(data::Dataset ds, data::Dataset::Open("out/demo/street"));
//   POSEWATCH_ASSIGN_OR_RETURN(auto est, learn::HmrEstimator::Load("out/demo/models/estimator.pt"));
//   data::EstimateDatasetOptions o;
//   o.progress = bar.Callback();
//   POSEWATCH_ASSIGN_OR_RETURN(data::DatasetEstimates r, data::EstimateDataset(ds, *est, o));
//   POSEWATCH_RETURN_IF_ERROR(data::WritePredictionsNpz("street_pred.npz", r.estimates));
//
// A sample whose image cannot be decoded, or whose box is unusable, is not an error: its Estimate has
// valid = false and a reason, and the run carries on (an online loop would do the same). Images that do not exist
// at all are an error before any work (a wrong --image-root is the usual cause, not a bad frame).
//
// Thread-safety: EstimateDataset may be called concurrently (the estimator is const); it decodes the images of a
// batch on base::ParallelFor threads and runs one EstimateBatch per batch from the calling thread.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "posewatch/base/progress.h"
#include "posewatch/base/status.h"
#include "posewatch/data/dataset.h"
#include "posewatch/estimator/image_estimator.h"

namespace posewatch::data {

struct EstimateDatasetOptions {
  /// Samples per EstimateBatch call, >= 0; 0 = the estimator's max_batch() (32 for posewatch-hmr). Larger
  /// batches amortise the per-call overhead; the outputs do not depend on it beyond float rounding (the
  /// ImageEstimator contract).
  int batch = 0;
  /// Threads that decode a batch's images; 0 = base::NumThreads(). Results do not depend on it.
  int threads = 0;
  /// Called after every batch with stage "estimate" and done / total samples; returning false cancels
  /// (EstimateDataset then returns kCancelled). base::CancellationRequested() is honoured too.
  base::ProgressCallback progress;

  /// kInvalidArgument naming the field and the value found.
  base::Status Validate() const;
};

/// The estimates of a dataset and what the run cost.
struct DatasetEstimates {
  /// One per sample, row i = sample i (not SequenceOrder).
  std::vector<estimator::Estimate> estimates;
  /// The estimator's name() ("posewatch-hmr").
  std::string estimator_name;
  /// Samples with valid = false, and the first such sample's reason ("" when none).
  int64_t invalid = 0;
  std::string first_invalid_reason;
  double seconds = 0.0;
  double samples_per_second = 0.0;

  /// One line: "estimate: N samples by NAME in 12.3 s (45.6 samples/s), K invalid (first: ...)".
  std::string BriefReport() const;
};

/// Runs `estimator` over every sample of `dataset`. Reads only Dataset::LoadImage(i) (the `imgname` image) and
/// sample(i).crop. Errors: options' Validate(); kNotFound from Dataset::CheckImagesExist() (naming the image root,
/// the first missing image and the count); kInvalidArgument when the dataset's body model and the estimator's
/// have different vertex counts (the predictions could not be read back with this dataset); kCancelled;
/// kInternal when the estimator breaks its contract (returns another number of outputs than requests).
base::StatusOr<DatasetEstimates> EstimateDataset(const Dataset& dataset, const estimator::ImageEstimator& estimator,
                                                 const EstimateDatasetOptions& options = {});

}  // namespace posewatch::data
