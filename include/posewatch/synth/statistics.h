// posewatch/synth/statistics.h — error statistics of a generated split: GraphCMR's per-sample losses of the
// split's predictions (sim-graphcmr's or a learned estimator's), failure rates, histograms (the README's calibration figures).
//
//   POSEWATCH_ASSIGN_OR_RETURN(auto studio, synth::ComputeSplitStatistics("out/studio"));
//   POSEWATCH_ASSIGN_OR_RETURN(auto street, synth::ComputeSplitStatistics("out/street"));
//   std::cout << synth::StatisticsTableMarkdown({studio, street});
//   POSEWATCH_ASSIGN_OR_RETURN(cv::Mat png, synth::DrawErrorHistograms({studio, street}));
//
// Losses follow graphcmr-conventions.md §5 (MPJPE and reconstruction error over the 14 evaluation joints of the
// body model's H36M regressor, mask IoU of the weak-perspective silhouette rendered in the 224 crop and uncropped
// against the GT mask at original resolution). They are computed directly from the split's files with the
// metrics and render modules, independently of the data module. The table's medians carry 95 % intervals over
// the split's sequences (its frames are not independent: a hard pose or background spans a whole sequence).
//
// Thread-safety: pure functions (ComputeSplitStatistics uses base::ParallelFor internally).
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/synth/failure_classes.h"

namespace posewatch::synth {

struct SplitStatistics {
  std::string dir;
  std::string domain;                 ///< from meta.json ("" if absent)
  std::string estimator;              ///< from meta.json ("sim-graphcmr", "posewatch-hmr"; "" if absent)
  std::vector<double> mpjpe_mm;       ///< [N]
  std::vector<double> rec_mm;         ///< [N] reconstruction error (PA-MPJPE)
  std::vector<double> mask_iou;       ///< [N] (NaN where both silhouettes are empty)
  /// [N] what went wrong: sim-graphcmr's drawn failure_mode for its splits, the post-hoc class (failure_class)
  /// for any other estimator's; empty when the split has neither.
  std::vector<std::string> failure;
  /// [N] the post-hoc class of every prediction (failure_classes.h), for every split with pose and pred_rotmat.
  std::vector<std::string> failure_class;
  std::map<std::string, int64_t> failure_counts;
  /// [N] the sequence of each sample (dataset.npz's seq_id); empty when the split has none.
  std::vector<int64_t> sequence;

  int64_t size() const { return static_cast<int64_t>(mpjpe_mm.size()); }
  /// Whether the failures are post-hoc classes: the estimator is known and is not sim-graphcmr.
  bool posthoc() const { return !estimator.empty() && estimator != "sim-graphcmr"; }
  /// q-quantile (nearest rank) of a loss vector, NaNs ignored; NaN for no data.
  static double Quantile(const std::vector<double>& values, double q);
  /// Fraction of samples whose failure mode is not "none".
  double FailureRate() const;
};

/// A median with a percentile bootstrap interval over sequences.
struct MedianInterval {
  double median = std::numeric_limits<double>::quiet_NaN();  ///< Quantile(values, 0.5)
  /// The 2.5 % and 97.5 % quantiles of the median over `replicates` resamples of whole sequences (drawn with
  /// replacement, as many as there are); NaN with fewer than two sequences or no sequence ids.
  double lo = std::numeric_limits<double>::quiet_NaN();
  double hi = std::numeric_limits<double>::quiet_NaN();
  int64_t sequences = 0;  ///< distinct sequence ids among the non-NaN values
};

/// The median of `values` (NaNs ignored) and its interval over the sequences `sequence` names ([N], or empty:
/// no interval). Deterministic for a seed. Throws std::invalid_argument when both are non-empty and differ in
/// length.
MedianInterval MedianOverSequences(const std::vector<double>& values, const std::vector<int64_t>& sequence,
                                   int replicates = 1000, uint64_t seed = 0);

/// Reads dataset.npz, predictions.npz, meta.json and the masks of a split directory and computes the losses and
/// the post-hoc failure class of each prediction (`classes`' thresholds; the split's mean GT pose as the
/// collapse reference, as GenerateSplit does). `body_model` "" = the one in meta.json.
/// Errors: classes' Validate(); kNotFound / kDataLoss / kInvalidArgument naming the file.
base::StatusOr<SplitStatistics> ComputeSplitStatistics(const std::string& split_dir, const std::string& body_model = "",
                                                      const FailureClassOptions& classes = {});

/// A markdown table: per split (named by its domain, "domain (estimator)" for a learned estimator's), N,
/// MPJPE / REC quantiles (50/90/99 %), median mask IoU (the MPJPE and IoU medians with MedianOverSequences'
/// interval where the split has sequence ids; a line under the table says so) and the rate of each failure
/// mode — sim-graphcmr's modes when a sim split is listed, the post-hoc classes when a learned estimator's split
/// is (both when mixed).
std::string StatisticsTableMarkdown(const std::vector<SplitStatistics>& splits);

/// Histograms of MPJPE (0-400 mm, last bin = overflow) and mask IoU (0-1), one colour per split, with a legend
/// and medians marked. CV_8UC3, width x height px (>= 320 x 200). Errors: kInvalidArgument (no splits, bad size).
base::StatusOr<cv::Mat> DrawErrorHistograms(const std::vector<SplitStatistics>& splits, int width = 900,
                                            int height = 320);

}  // namespace posewatch::synth
