#include "eval/weighted_correlations.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

namespace posewatch::eval::internal {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::vector<int32_t> DenseRanks(const std::vector<double>& v, int32_t* count) {
  std::vector<int32_t> order(v.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int32_t a, int32_t b) { return v[a] < v[b]; });
  std::vector<int32_t> rank(v.size());
  int32_t r = -1;
  for (size_t k = 0; k < order.size(); ++k) {
    if (k == 0 || v[order[k]] != v[order[k - 1]]) ++r;
    rank[order[k]] = r;
  }
  *count = r + 1;
  return rank;
}

// Weighted Pearson over pairs with weight w[i] (pairs with w = 0 or non-finite values are left out).
double WeightedPearson(const std::vector<double>& x, const std::vector<double>& y, const std::vector<int32_t>& w) {
  long double sw = 0, mx = 0, my = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    if (w[i] == 0 || !std::isfinite(x[i]) || !std::isfinite(y[i])) continue;
    sw += w[i];
    mx += static_cast<long double>(w[i]) * x[i];
    my += static_cast<long double>(w[i]) * y[i];
  }
  if (sw < 3) return kNaN;
  mx /= sw;
  my /= sw;
  long double sxx = 0, syy = 0, sxy = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    if (w[i] == 0 || !std::isfinite(x[i]) || !std::isfinite(y[i])) continue;
    const long double dx = x[i] - mx, dy = y[i] - my;
    sxx += w[i] * dx * dx;
    syy += w[i] * dy * dy;
    sxy += w[i] * dx * dy;
  }
  if (sxx <= 0 || syy <= 0) return kNaN;
  return std::clamp(static_cast<double>(sxy / std::sqrt(sxx * syy)), -1.0, 1.0);
}

// Average rank (1-based) of each dense-rank group given the total weight per group.
std::vector<double> GroupAverageRanks(const std::vector<int64_t>& group_weight) {
  std::vector<double> avg(group_weight.size());
  int64_t before = 0;
  for (size_t g = 0; g < group_weight.size(); ++g) {
    avg[g] = static_cast<double>(before) + 0.5 * static_cast<double>(group_weight[g] + 1);
    before += group_weight[g];
  }
  return avg;
}

int64_t TiedPairs(const std::vector<int64_t>& group_weight) {
  int64_t t = 0;
  for (int64_t w : group_weight) t += w * (w - 1) / 2;
  return t;
}

}  // namespace

WeightedCorrelations::WeightedCorrelations(std::vector<double> pearson_x, const std::vector<double>& rank_x,
                                           std::vector<double> y)
    : pearson_x_(std::move(pearson_x)), y_(std::move(y)) {
  if (pearson_x_.size() != y_.size() || rank_x.size() != y_.size()) {
    throw std::invalid_argument("WeightedCorrelations: arrays of different lengths");
  }
  rank_x_ = DenseRanks(rank_x, &num_x_);
  rank_y_ = DenseRanks(y_, &num_y_);
  order_xy_.resize(y_.size());
  std::iota(order_xy_.begin(), order_xy_.end(), 0);
  std::sort(order_xy_.begin(), order_xy_.end(), [&](int32_t a, int32_t b) {
    return rank_x_[a] < rank_x_[b] || (rank_x_[a] == rank_x_[b] && rank_y_[a] < rank_y_[b]);
  });
  joint_start_.resize(y_.size());
  for (size_t k = 0; k < order_xy_.size(); ++k) {
    joint_start_[k] = k == 0 || rank_x_[order_xy_[k]] != rank_x_[order_xy_[k - 1]] ||
                      rank_y_[order_xy_[k]] != rank_y_[order_xy_[k - 1]];
  }
}

void WeightedCorrelations::Compute(const std::vector<int32_t>& counts, double out[3]) const {
  const size_t n = y_.size();
  out[0] = WeightedPearson(pearson_x_, y_, counts);
  std::vector<int64_t> wx(static_cast<size_t>(num_x_), 0), wy(static_cast<size_t>(num_y_), 0);
  int64_t total = 0;
  for (size_t i = 0; i < n; ++i) {
    wx[static_cast<size_t>(rank_x_[i])] += counts[i];
    wy[static_cast<size_t>(rank_y_[i])] += counts[i];
    total += counts[i];
  }
  if (total < 3) {
    out[1] = out[2] = kNaN;
    return;
  }
  // Spearman: Pearson of the (weighted) average ranks.
  const std::vector<double> ax = GroupAverageRanks(wx), ay = GroupAverageRanks(wy);
  {
    const double mean = 0.5 * static_cast<double>(total + 1);
    long double sxx = 0, syy = 0, sxy = 0;
    for (size_t i = 0; i < n; ++i) {
      if (counts[i] == 0) continue;
      const long double dx = ax[static_cast<size_t>(rank_x_[i])] - mean, dy = ay[static_cast<size_t>(rank_y_[i])] - mean;
      sxx += counts[i] * dx * dx;
      syy += counts[i] * dy * dy;
      sxy += counts[i] * dx * dy;
    }
    out[1] = sxx <= 0 || syy <= 0 ? kNaN : std::clamp(static_cast<double>(sxy / std::sqrt(sxx * syy)), -1.0, 1.0);
  }
  // Kendall tau-b: in (x, y) order, a pair is discordant when an earlier element has a strictly larger y.
  std::vector<int64_t> fenwick(static_cast<size_t>(num_y_) + 1, 0);
  int64_t seen = 0, discordant = 0, joint_ties = 0, joint_w = 0;
  for (size_t k = 0; k < n; ++k) {
    const int32_t i = order_xy_[k];
    if (joint_start_[k]) {
      joint_ties += joint_w * (joint_w - 1) / 2;
      joint_w = 0;
    }
    const int64_t c = counts[static_cast<size_t>(i)];
    joint_w += c;
    if (c == 0) continue;
    int64_t not_greater = 0;  // weight seen with rank_y <= rank_y[i]
    for (int32_t p = rank_y_[i] + 1; p > 0; p -= p & -p) not_greater += fenwick[static_cast<size_t>(p)];
    discordant += c * (seen - not_greater);
    for (int32_t p = rank_y_[i] + 1; p <= num_y_; p += p & -p) fenwick[static_cast<size_t>(p)] += c;
    seen += c;
  }
  joint_ties += joint_w * (joint_w - 1) / 2;
  const int64_t n0 = total * (total - 1) / 2;
  const int64_t n1 = TiedPairs(wx), n2 = TiedPairs(wy);
  const double dx = static_cast<double>(n0 - n1), dy = static_cast<double>(n0 - n2);
  if (dx <= 0 || dy <= 0) {
    out[2] = kNaN;
    return;
  }
  const double num = static_cast<double>(n0 - n1 - n2 + joint_ties - 2 * discordant);
  out[2] = std::clamp(num / std::sqrt(dx * dy), -1.0, 1.0);
}

}  // namespace posewatch::eval::internal
