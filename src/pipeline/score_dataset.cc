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

namespace {

// The sequences a run scores and the row each sample fills.
struct ScorePlan {
  std::vector<int64_t> order;                     // Dataset::SequenceOrder
  std::vector<std::pair<size_t, size_t>> groups;  // the sequences to score, [begin, end) into order
  std::vector<int64_t> row_of;  // sample index -> position in table.rows (-1: another shard's)
};

// A shard keeps its own sequences (whole); its rows are its samples in index order. Returns the shard's metadata.
ScoreShardInfo KeepShardSequences(const data::Dataset& dataset, const ScoreOptions& options, ScorePlan* plan) {
  const std::vector<int64_t>& order = plan->order;
  const std::vector<std::pair<size_t, size_t>>& groups = plan->groups;
  std::vector<int64_t>& row_of = plan->row_of;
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
  plan->groups = std::move(mine);
  int64_t next = 0;
  for (int64_t& r : row_of) {
    if (r >= 0) r = next++;
  }
  info.rows = next;
  return info;
}

// Every sequence with row = sample index, or a shard's own (then table->shard describes it).
ScorePlan PlanScoring(const data::Dataset& dataset, const ScoreOptions& options, ScoreTable* table) {
  ScorePlan plan;
  // Sequences: runs of equal seq_id >= 0 in sequence order; a sample without a sequence is alone.
  plan.order = dataset.SequenceOrder();
  plan.groups = SequenceGroups(dataset, plan.order);
  plan.row_of.resize(plan.order.size());
  if (options.shard.has_value()) {
    table->shard = KeepShardSequences(dataset, options, &plan);
  } else {
    for (size_t i = 0; i < plan.row_of.size(); ++i) plan.row_of[i] = static_cast<int64_t>(i);
  }
  return plan;
}

// The scoring of a plan's sequences into a table whose rows are sized: ScoreSequence runs one sequence in frame
// order on its own StreamState, from any thread; the first data error, a progress callback returning false or a
// cancellation stops every sequence at its next frame.
class ScoreRun {
 public:
  ScoreRun(const data::Dataset& dataset, const monitors::MonitorSuite& suite, const ScoreOptions& options,
           const ScorePlan& plan, ScoreTable& table)
      : dataset_(dataset),
        suite_(suite),
        options_(options),
        plan_(plan),
        table_(table),
        n_(static_cast<int64_t>(table.rows.size())),
        stage_("score " + dataset.spec().name +
               (options.shard ? " shard " + options.shard->ToString() : std::string())),
        report_every_(std::max<int64_t>(1, n_ / 1000)) {}

  void ScoreSequence(int64_t g) {
    monitors::StreamState state;
    monitors::PreparedFrame prepared;
    const auto [begin, end] = plan_.groups[static_cast<size_t>(g)];
    for (size_t k = begin; k < end; ++k) {
      if (stop_.load(std::memory_order_relaxed)) return;
      if (!ScoreSample(plan_.order[k], &state, &prepared)) return;
    }
  }

  // After every sequence ran: the first data error, else kCancelled when stopped, else OK.
  base::Status Outcome() const {
    if (!first_error_.ok()) return first_error_;
    if (stop_.load()) {
      return base::CancelledError("score: cancelled after " + std::to_string(done_.load()) + " of " +
                                  std::to_string(n_) + " samples");
    }
    return base::Status::Ok();
  }

 private:
  // Scores sample i into its row; false (and the run stops) when its frame cannot be read.
  bool ScoreSample(int64_t i, monitors::StreamState* state, monitors::PreparedFrame* prepared) {
    base::StatusOr<monitors::Frame> frame = FrameFromSample(dataset_, i);
    if (!frame.ok()) {
      std::lock_guard<std::mutex> lock(error_mutex_);
      if (first_error_.ok()) first_error_ = frame.status().WithContext("score: sample " + std::to_string(i));
      stop_.store(true);
      return false;
    }
    FillRow(i, suite_.Evaluate(*frame, state, prepared));
    CountDone();
    return true;
  }

  void FillRow(int64_t i, monitors::FrameVerdict verdict) {
    ScoreRow& row = table_.rows[static_cast<size_t>(plan_.row_of[static_cast<size_t>(i)])];
    row.index = i;
    row.outputs = std::move(verdict.outputs);
    if (!options_.record_times) {
      for (monitors::MonitorOutput& o : row.outputs) o.time_ms = std::numeric_limits<double>::quiet_NaN();
    }
    row.frame_reason = std::move(verdict.frame_reason);
    row.decision = verdict.decision;
    row.decision_reason = std::move(verdict.decision_reason);
  }

  // Counts a finished sample, reports progress and stops on request.
  void CountDone() {
    const int64_t d = done_.fetch_add(1) + 1;
    if (options_.progress && (d % report_every_ == 0 || d == n_)) {
      std::lock_guard<std::mutex> lock(progress_mutex_);
      if (!options_.progress({stage_, d, n_, ""})) stop_.store(true);
    }
    if (base::CancellationRequested()) stop_.store(true);
  }

  const data::Dataset& dataset_;
  const monitors::MonitorSuite& suite_;
  const ScoreOptions& options_;
  const ScorePlan& plan_;
  ScoreTable& table_;
  const int64_t n_;
  const std::string stage_;
  const int64_t report_every_;
  std::atomic<int64_t> done_{0};
  std::atomic<bool> stop_{false};
  std::mutex error_mutex_;
  base::Status first_error_;
  std::mutex progress_mutex_;
};

}  // namespace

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
  const ScorePlan plan = PlanScoring(dataset, options, &table);
  const int64_t n = table.shard.has_value() ? table.shard->rows : dataset.size();
  table.rows.resize(static_cast<size_t>(n));
  ScoreRun run(dataset, suite, options, plan, table);

  // Parallel sequences: OpenCV's own pool off inside them (restored on return), whoever calls us.
  const int workers = options.threads > 0 ? options.threads : base::NumThreads();
  std::optional<ScopedOpenCvThreads> opencv_threads;
  if (workers > 1 && plan.groups.size() > 1) opencv_threads.emplace(1);
  base::ParallelFor(
      static_cast<int64_t>(plan.groups.size()), [&](int64_t g) { run.ScoreSequence(g); }, options.threads);
  POSEWATCH_RETURN_IF_ERROR(run.Outcome());
  return table;
}

}  // namespace posewatch::pipeline
