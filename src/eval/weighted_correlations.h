// src/eval/weighted_correlations.h — Pearson, Spearman and Kendall tau-b of a bootstrap resample without
// re-sorting it (private to the eval module).
//
// A resample is a multiset of the original pairs, given by the multiplicity counts[i] of each pair. Sorting is
// done once, on the original pairs; each resample then costs O(n) for Pearson and Spearman and O(n log n) with
// a Fenwick tree for Kendall, instead of three comparison sorts. Results equal eval::Pearson / Spearman /
// KendallTauB of the expanded resample up to floating-point summation order.
//
// Thread-safety: immutable after construction; Compute may run concurrently.
#pragma once

#include <cstdint>
#include <vector>

namespace posewatch::eval::internal {

class WeightedCorrelations {
 public:
  /// `pearson_x` [n]: values for Pearson (non-finite pairs are left out of it, as eval::Pearson does);
  /// `rank_x` [n]: values for the rank statistics (±inf allowed, no NaN); `y` [n]: no NaN.
  WeightedCorrelations(std::vector<double> pearson_x, const std::vector<double>& rank_x, std::vector<double> y);

  /// out[0..2] = Pearson, Spearman, Kendall tau-b of the resample with multiplicities `counts` [n].
  /// NaN where the statistic is undefined (< 3 pairs, a constant side).
  void Compute(const std::vector<int32_t>& counts, double out[3]) const;

  int64_t size() const { return static_cast<int64_t>(y_.size()); }

 private:
  std::vector<double> pearson_x_;
  std::vector<double> y_;
  std::vector<int32_t> rank_x_;   // dense rank of rank_x (0..num_x-1)
  std::vector<int32_t> rank_y_;   // dense rank of y (0..num_y-1)
  int32_t num_x_ = 0, num_y_ = 0;
  std::vector<int32_t> order_xy_;  // indices sorted by (rank_x, y)
  std::vector<uint8_t> joint_start_;  // order_xy_[k] starts a new (x, y) group
};

}  // namespace posewatch::eval::internal
