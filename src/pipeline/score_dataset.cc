// src/pipeline/score_dataset.cc — a MonitorSuite over every sample of a dataset (pipeline/score_dataset.h).
#include "posewatch/pipeline/score_dataset.h"

#include <opencv2/core/utility.hpp>

#include <atomic>
#include <cmath>
#include <limits>
#include <mutex>
#include <optional>

#include "posewatch/base/progress.h"
#include "posewatch/base/threads.h"

namespace posewatch::pipeline {

base::Status ScoreOptions::Validate() const {
  if (threads < 0 || threads > 4096) {
    return base::InvalidArgumentError("ScoreOptions.threads: expected an integer in [0, 4096], found " +
                                      std::to_string(threads));
  }
  if (shard.has_value()) {
    base::Status s = shard->Validate();
    if (!s.ok()) return base::InvalidArgumentError("ScoreOptions.shard: " + s.message());
  }
  return base::Status::Ok();
}

namespace {

// Sets OpenCV's thread count for a scope and restores the previous one (cv::setNumThreads is process-wide).
class ScopedOpenCvThreads {
 public:
  explicit ScopedOpenCvThreads(int threads) : previous_(cv::getNumThreads()) { cv::setNumThreads(threads); }
  ~ScopedOpenCvThreads() { cv::setNumThreads(previous_); }
  ScopedOpenCvThreads(const ScopedOpenCvThreads&) = delete;
  ScopedOpenCvThreads& operator=(const ScopedOpenCvThreads&) = delete;

 private:
  int previous_;
};

}  // namespace

base::StatusOr<monitors::Frame> FrameFromSample(const data::Dataset& dataset, int64_t i) {
  const data::Sample& s = dataset.sample(i);
  POSEWATCH_ASSIGN_OR_RETURN(data::Prediction pred, dataset.prediction(i));
  POSEWATCH_ASSIGN_OR_RETURN(cv::Mat image, dataset.LoadImage(i));
  monitors::Frame frame;
  frame.image = std::move(image);
  frame.crop = s.crop;
  frame.pred_vertices = std::move(pred.vertices);
  frame.pred_camera = pred.camera;
  frame.pred_rotmat = std::move(pred.rotmat);
  frame.pred_betas = std::move(pred.betas);
  frame.pred_features = std::move(pred.features);
  frame.person_id = s.seq_id;
  frame.index = i;
  frame.image_name = s.imgname;
  return frame;
}

base::StatusOr<ScoreTable> ScoreDataset(const data::Dataset& dataset, const monitors::MonitorSuite& suite,
                                        const ScoreOptions& options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  if (!dataset.has_predictions()) {
    return base::FailedPreconditionError("score: dataset '" + dataset.spec().name +
                                         "' has no predictions (predictions.npz) to monitor");
  }
  if (options.check_images) POSEWATCH_RETURN_IF_ERROR(dataset.CheckImagesExist());

  ScoreTable table;
  table.monitors = suite.monitor_names();
  table.has_decisions = !suite.options().reject.empty();

  // Sequences: runs of equal seq_id >= 0 in sequence order; a sample without a sequence is alone.
  const std::vector<int64_t> order = dataset.SequenceOrder();
  std::vector<std::pair<size_t, size_t>> groups = SequenceGroups(dataset, order);  // [begin, end) into order

  // A shard keeps its own sequences (whole); its rows are its samples in index order.
  std::vector<int64_t> row_of(order.size());  // sample index -> position in table.rows (-1: another shard's)
  if (options.shard.has_value()) {
    std::vector<int64_t> frames;
    frames.reserve(groups.size());
    for (const auto& [b, e] : groups) frames.push_back(static_cast<int64_t>(e - b));
    const std::vector<int> shard_of = AssignSequencesToShards(frames, options.shard->count);
    ScoreShardInfo info;
    info.shard = *options.shard;
    info.dataset = dataset.spec().name;
    info.samples = dataset.size();
    info.fingerprint = DatasetFingerprint(dataset);
    info.settings_json = options.shard_settings_json;
    std::vector<std::pair<size_t, size_t>> mine;
    std::fill(row_of.begin(), row_of.end(), -1);
    for (size_t g = 0; g < groups.size(); ++g) {
      if (shard_of[g] != options.shard->index) continue;
      mine.push_back(groups[g]);
      const int64_t seq = dataset.sample(order[groups[g].first]).seq_id;
      if (seq >= 0) info.sequences.push_back(seq);
      for (size_t k = groups[g].first; k < groups[g].second; ++k) row_of[static_cast<size_t>(order[k])] = 0;
    }
    groups = std::move(mine);
    int64_t next = 0;
    for (int64_t& r : row_of) {
      if (r >= 0) r = next++;
    }
    info.rows = next;
    table.shard = std::move(info);
  } else {
    for (size_t i = 0; i < row_of.size(); ++i) row_of[i] = static_cast<int64_t>(i);
  }
  const int64_t n = table.shard.has_value() ? table.shard->rows : dataset.size();
  table.rows.resize(static_cast<size_t>(n));

  std::atomic<int64_t> done{0};
  std::atomic<bool> stop{false};
  std::mutex error_mutex;
  base::Status first_error;
  std::mutex progress_mutex;
  const std::string stage =
      "score " + dataset.spec().name + (options.shard ? " shard " + options.shard->ToString() : std::string());
  const int64_t report_every = std::max<int64_t>(1, n / 1000);

  // Parallel sequences: OpenCV's own pool off inside them (restored on return), whoever calls us.
  const int workers = options.threads > 0 ? options.threads : base::NumThreads();
  std::optional<ScopedOpenCvThreads> opencv_threads;
  if (workers > 1 && groups.size() > 1) opencv_threads.emplace(1);

  base::ParallelFor(
      static_cast<int64_t>(groups.size()),
      [&](int64_t g) {
        monitors::StreamState state;
        monitors::PreparedFrame prepared;
        for (size_t k = groups[static_cast<size_t>(g)].first; k < groups[static_cast<size_t>(g)].second; ++k) {
          if (stop.load(std::memory_order_relaxed)) return;
          const int64_t i = order[k];
          base::StatusOr<monitors::Frame> frame = FrameFromSample(dataset, i);
          if (!frame.ok()) {
            std::lock_guard<std::mutex> lock(error_mutex);
            if (first_error.ok()) first_error = frame.status().WithContext("score: sample " + std::to_string(i));
            stop.store(true);
            return;
          }
          monitors::FrameVerdict verdict = suite.Evaluate(*frame, &state, &prepared);
          ScoreRow& row = table.rows[static_cast<size_t>(row_of[static_cast<size_t>(i)])];
          row.index = i;
          row.outputs = std::move(verdict.outputs);
          if (!options.record_times) {
            for (monitors::MonitorOutput& o : row.outputs) o.time_ms = std::numeric_limits<double>::quiet_NaN();
          }
          row.frame_reason = std::move(verdict.frame_reason);
          row.decision = verdict.decision;
          row.decision_reason = std::move(verdict.decision_reason);
          const int64_t d = done.fetch_add(1) + 1;
          if (options.progress && (d % report_every == 0 || d == n)) {
            std::lock_guard<std::mutex> lock(progress_mutex);
            if (!options.progress({stage, d, n, ""})) stop.store(true);
          }
          if (base::CancellationRequested()) stop.store(true);
        }
      },
      options.threads);

  if (!first_error.ok()) return first_error;
  if (stop.load()) return base::CancelledError("score: cancelled after " + std::to_string(done.load()) + " of " +
                                               std::to_string(n) + " samples");
  return table;
}

}  // namespace posewatch::pipeline
