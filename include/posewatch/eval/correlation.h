// posewatch/eval/correlation.h — Pearson, Spearman and Kendall tau-b correlations and the paired bootstrap.
//
// All correlations take two equally long arrays and use only the pairs where neither value is NaN (a missing
// true loss or an unjudged sample is NaN upstream; see evaluate.h for the invalid-output policy). They return
// NaN — printed "n/a" — when fewer than 3 pairs remain or when either side is constant over those pairs.
// Ties are handled exactly: Spearman is Pearson's r of average ranks, Kendall is tau-b (Knight's O(n log n)
// algorithm), both identical to scipy.stats.spearmanr / kendalltau on the same data.
//
//   double r   = eval::Pearson(predicted_mpjpe, true_mpjpe);
//   double rho = eval::Spearman(badness, true_mpjpe);
//   eval::BootstrapOptions bo;  bo.replicates = 1000;  bo.seed = 7;
//   POSEWATCH_ASSIGN_OR_RETURN(eval::Interval ci, eval::BootstrapCI(n,
//       [&](const std::vector<int64_t>& idx) { return eval::Spearman(Take(x, idx), Take(y, idx)); }, bo));
//
// Thread-safety: pure functions; BootstrapCI calls the statistic concurrently when threads != 1.
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <vector>

#include "posewatch/base/status.h"

namespace posewatch::eval {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
inline constexpr double kInf = std::numeric_limits<double>::infinity();

/// Pearson's product-moment correlation of the pairs where both values are finite (NaN and ±inf pairs are
/// skipped: the value-based statistic cannot use an infinite stand-in). [N] each; throws std::invalid_argument
/// when the lengths differ (a programming error). NaN when < 3 pairs or either side is constant.
double Pearson(const std::vector<double>& x, const std::vector<double>& y);

/// Spearman's rho: Pearson's r of the average ranks (ties share the mean of their ranks) of the pairs where
/// neither value is NaN. ±inf are legal and rank at the ends (this is how "unjudged = worst" enters).
/// NaN when < 3 pairs or either side is constant. Throws std::invalid_argument on a length mismatch.
double Spearman(const std::vector<double>& x, const std::vector<double>& y);

/// Kendall's tau-b = (n_c - n_d) / sqrt((n0 - n1)(n0 - n2)), n0 = n(n-1)/2, n1/n2 = pairs tied in x/y, over the
/// pairs where neither value is NaN (±inf legal). O(n log n). NaN when < 3 pairs or either side is constant.
/// Throws std::invalid_argument on a length mismatch.
double KendallTauB(const std::vector<double>& x, const std::vector<double>& y);

/// Average ranks, 1-based, of the non-NaN values; NaN entries get rank NaN. [N] -> [N].
/// Example: {10, 20, 20, 5} -> {2, 3.5, 3.5, 1}.
std::vector<double> AverageRanks(const std::vector<double>& values);

/// `values[indices[i]]` for each i: the resampled array of one bootstrap replicate.
std::vector<double> Take(const std::vector<double>& values, const std::vector<int64_t>& indices);

struct BootstrapOptions {
  /// Number of bootstrap replicates B. Default 1000 (percentile intervals need several hundred to be stable
  /// at 95 %). Valid: >= 1.
  int replicates = 1000;
  /// Two-sided coverage of the interval. Default 0.95. Valid: (0, 1).
  double confidence = 0.95;
  /// Seed of the resampling. Replicate b draws from base::Rng(seed).Fork(b), so the result does not depend on
  /// the thread count. Default 0.
  uint64_t seed = 0;
  /// Threads running replicates: 0 = base::NumThreads(), 1 = the calling thread only. Default 1 (callers such
  /// as EvaluateMonitor parallelise one level up). Valid: >= 0.
  int threads = 1;
  /// An interval needs at least this fraction of replicates with a finite statistic, else it is NaN
  /// (e.g. resamples of a nearly constant input). Default 0.5. Valid: (0, 1].
  double min_finite_fraction = 0.5;

  base::Status Validate() const;
};

/// A point estimate with a percentile bootstrap interval. lo/hi are NaN when the estimate is NaN or too few
/// replicates were finite.
struct Interval {
  double estimate = kNaN;
  double lo = kNaN;
  double hi = kNaN;
  /// Replicates whose statistic was finite (the interval is built from these).
  int finite_replicates = 0;
};

/// A statistic over a resample: `indices` holds n indices into the caller's arrays (with repetitions); the
/// function writes `num_stats` values into `out`. Must be safe to call concurrently when threads != 1.
using MultiStatistic = std::function<void(const std::vector<int64_t>& indices, double* out)>;

/// Paired percentile bootstrap of several statistics on the same resamples. The estimate is the statistic on
/// the identity resample 0..n-1; each replicate draws n indices uniformly with replacement; lo/hi are the
/// (1-c)/2 and (1+c)/2 quantiles (linear interpolation between order statistics, numpy's default) of the
/// finite replicate values. Deterministic for a seed. Errors: kInvalidArgument for invalid options,
/// n < 1 or num_stats < 1.
base::StatusOr<std::vector<Interval>> BootstrapCI(int64_t n, int num_stats, const MultiStatistic& statistic,
                                                  const BootstrapOptions& options);

/// Single-statistic convenience form of the above.
base::StatusOr<Interval> BootstrapCI(int64_t n, const std::function<double(const std::vector<int64_t>&)>& statistic,
                                     const BootstrapOptions& options);

/// Linear-interpolation quantile of a sorted, non-empty array, q in [0, 1] (numpy.quantile's default).
double SortedQuantile(const std::vector<double>& sorted, double q);

}  // namespace posewatch::eval
