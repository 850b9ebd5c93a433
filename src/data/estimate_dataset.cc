#include "posewatch/data/estimate_dataset.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <sstream>

#include "posewatch/base/threads.h"

namespace posewatch::data {

base::Status EstimateDatasetOptions::Validate() const {
  if (batch < 0) {
    return base::InvalidArgumentError("EstimateDatasetOptions.batch: expected >= 0 (0 = the estimator's max_batch), "
                                      "found " + std::to_string(batch));
  }
  if (threads < 0) {
    return base::InvalidArgumentError("EstimateDatasetOptions.threads: expected >= 0 (0 = all), found " +
                                      std::to_string(threads));
  }
  return base::Status::Ok();
}

std::string DatasetEstimates::BriefReport() const {
  char buf[160];
  std::snprintf(buf, sizeof(buf), "estimate: %lld samples by %s in %.1f s (%.1f samples/s), %lld invalid",
                static_cast<long long>(estimates.size()), estimator_name.c_str(), seconds, samples_per_second,
                static_cast<long long>(invalid));
  std::string s = buf;
  if (invalid > 0) s += " (first: " + first_invalid_reason + ")";
  return s;
}

base::StatusOr<DatasetEstimates> EstimateDataset(const Dataset& dataset, const estimator::ImageEstimator& estimator,
                                                 const EstimateDatasetOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  if (dataset.body_model().num_vertices() != estimator.body_model().num_vertices()) {
    return base::InvalidArgumentError(
        dataset.spec().dataset_npz + ": the dataset's body model '" + dataset.body_model().name() + "' has " +
        std::to_string(dataset.body_model().num_vertices()) + " vertices, the estimator " + estimator.name() +
        "'s '" + estimator.body_model().name() + "' has " + std::to_string(estimator.body_model().num_vertices()) +
        ": give the estimator's body model with --body-model so that its predictions can be read back");
  }
  POSEWATCH_RETURN_IF_ERROR(dataset.CheckImagesExist());
  const int64_t n = dataset.size();
  const int64_t batch = options.batch > 0 ? options.batch : std::max(1, estimator.max_batch());
  DatasetEstimates out;
  out.estimator_name = estimator.name();
  out.estimates.reserve(static_cast<size_t>(n));
  std::vector<estimator::EstimateRequest> requests;
  std::vector<std::string> load_errors;
  for (int64_t begin = 0; begin < n; begin += batch) {
    if (base::CancellationRequested()) {
      return base::CancelledError("estimate: cancelled after " + std::to_string(begin) + " samples");
    }
    const int64_t count = std::min(batch, n - begin);
    requests.assign(static_cast<size_t>(count), estimator::EstimateRequest{});
    load_errors.assign(static_cast<size_t>(count), std::string());
    // Only the image and the box: the estimator's whole view of a sample.
    base::ParallelFor(
        count,
        [&](int64_t k) {
          const int64_t i = begin + k;
          requests[static_cast<size_t>(k)].box = dataset.sample(i).crop;
          base::StatusOr<cv::Mat> image = dataset.LoadImage(i);
          if (image.ok()) {
            requests[static_cast<size_t>(k)].image = std::move(*image);
          } else {
            load_errors[static_cast<size_t>(k)] = image.status().message();
          }
        },
        options.threads);
    std::vector<estimator::Estimate> got = estimator.EstimateBatch(requests);
    if (static_cast<int64_t>(got.size()) != count) {
      return base::InternalError("estimate: " + estimator.name() + " returned " + std::to_string(got.size()) +
                                 " outputs for " + std::to_string(count) + " requests (samples " +
                                 std::to_string(begin) + ".." + std::to_string(begin + count - 1) + ")");
    }
    for (int64_t k = 0; k < count; ++k) {
      estimator::Estimate& e = got[static_cast<size_t>(k)];
      const std::string& load_error = load_errors[static_cast<size_t>(k)];
      if (!load_error.empty()) {  // the estimator saw an empty image; say why it was empty
        e = estimator::Estimate{};
        e.reason = "image: " + load_error;
      }
      if (!e.valid) {
        if (e.reason.empty()) e.reason = "the estimator gave no reason";
        if (out.invalid++ == 0) out.first_invalid_reason = "sample " + std::to_string(begin + k) + ": " + e.reason;
      }
      out.estimates.push_back(std::move(e));
    }
    if (!base::ReportProgress(options.progress, {"estimate", begin + count, n, ""})) {
      return base::CancelledError("estimate: cancelled after " + std::to_string(begin + count) + " samples");
    }
  }
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  out.samples_per_second = static_cast<double>(n) / std::max(1e-9, out.seconds);
  return out;
}

}  // namespace posewatch::data
