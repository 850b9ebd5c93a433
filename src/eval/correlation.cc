#include "posewatch/eval/correlation.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>

#include "posewatch/base/rng.h"
#include "posewatch/base/threads.h"

namespace posewatch::eval {
namespace {

void CheckLengths(const std::vector<double>& x, const std::vector<double>& y, const char* fn) {
  if (x.size() != y.size()) {
    throw std::invalid_argument(std::string(fn) + ": length mismatch, x has " + std::to_string(x.size()) +
                                " values, y has " + std::to_string(y.size()));
  }
}

// Pairs where neither value is NaN (finite_only: neither is NaN nor ±inf).
void KeepPairs(const std::vector<double>& x, const std::vector<double>& y, bool finite_only, std::vector<double>* xs,
               std::vector<double>* ys) {
  xs->clear();
  ys->clear();
  xs->reserve(x.size());
  ys->reserve(y.size());
  for (size_t i = 0; i < x.size(); ++i) {
    const bool keep = finite_only ? (std::isfinite(x[i]) && std::isfinite(y[i]))
                                  : (!std::isnan(x[i]) && !std::isnan(y[i]));
    if (keep) {
      xs->push_back(x[i]);
      ys->push_back(y[i]);
    }
  }
}

double PearsonOfFinite(const std::vector<double>& x, const std::vector<double>& y) {
  const size_t n = x.size();
  if (n < 3) return kNaN;
  long double mx = 0, my = 0;
  for (size_t i = 0; i < n; ++i) {
    mx += x[i];
    my += y[i];
  }
  mx /= n;
  my /= n;
  long double sxx = 0, syy = 0, sxy = 0;
  for (size_t i = 0; i < n; ++i) {
    const long double dx = x[i] - mx, dy = y[i] - my;
    sxx += dx * dx;
    syy += dy * dy;
    sxy += dx * dy;
  }
  if (sxx <= 0 || syy <= 0) return kNaN;
  const double r = static_cast<double>(sxy / std::sqrt(sxx * syy));
  return std::clamp(r, -1.0, 1.0);
}

// Ranks of a NaN-free array.
std::vector<double> RanksNoNaN(const std::vector<double>& v) {
  const size_t n = v.size();
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return v[a] < v[b]; });
  std::vector<double> rank(n);
  size_t i = 0;
  while (i < n) {
    size_t j = i + 1;
    while (j < n && v[order[j]] == v[order[i]]) ++j;
    const double avg = 0.5 * static_cast<double>(i + 1 + j);  // mean of ranks i+1 .. j
    for (size_t k = i; k < j; ++k) rank[order[k]] = avg;
    i = j;
  }
  return rank;
}

// Pairs tied within runs of equal keys of a sorted sequence: sum t(t-1)/2.
template <typename Eq>
int64_t TiedPairs(size_t n, Eq equal_to_previous) {
  int64_t pairs = 0, run = 1;
  for (size_t i = 1; i < n; ++i) {
    if (equal_to_previous(i)) {
      ++run;
    } else {
      pairs += run * (run - 1) / 2;
      run = 1;
    }
  }
  pairs += run * (run - 1) / 2;
  return pairs;
}

// Stable merge sort of `a` counting inversions (pairs i < j with a[i] > a[j]).
int64_t SortCountInversions(std::vector<double>* a) {
  const size_t n = a->size();
  std::vector<double> buf(n);
  int64_t inversions = 0;
  for (size_t width = 1; width < n; width *= 2) {
    for (size_t lo = 0; lo < n; lo += 2 * width) {
      const size_t mid = std::min(lo + width, n), hi = std::min(lo + 2 * width, n);
      size_t i = lo, j = mid, k = lo;
      while (i < mid && j < hi) {
        if ((*a)[j] < (*a)[i]) {
          inversions += static_cast<int64_t>(mid - i);
          buf[k++] = (*a)[j++];
        } else {
          buf[k++] = (*a)[i++];
        }
      }
      while (i < mid) buf[k++] = (*a)[i++];
      while (j < hi) buf[k++] = (*a)[j++];
    }
    a->swap(buf);
  }
  return inversions;
}

}  // namespace

double Pearson(const std::vector<double>& x, const std::vector<double>& y) {
  CheckLengths(x, y, "Pearson");
  std::vector<double> xs, ys;
  KeepPairs(x, y, /*finite_only=*/true, &xs, &ys);
  return PearsonOfFinite(xs, ys);
}

double Spearman(const std::vector<double>& x, const std::vector<double>& y) {
  CheckLengths(x, y, "Spearman");
  std::vector<double> xs, ys;
  KeepPairs(x, y, /*finite_only=*/false, &xs, &ys);
  if (xs.size() < 3) return kNaN;
  return PearsonOfFinite(RanksNoNaN(xs), RanksNoNaN(ys));
}

double KendallTauB(const std::vector<double>& x, const std::vector<double>& y) {
  CheckLengths(x, y, "KendallTauB");
  std::vector<double> xs, ys;
  KeepPairs(x, y, /*finite_only=*/false, &xs, &ys);
  const size_t n = xs.size();
  if (n < 3) return kNaN;
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), size_t{0});
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return xs[a] < xs[b] || (xs[a] == xs[b] && ys[a] < ys[b]);
  });
  std::vector<double> sx(n), sy(n);
  for (size_t i = 0; i < n; ++i) {
    sx[i] = xs[order[i]];
    sy[i] = ys[order[i]];
  }
  const int64_t ties_x = TiedPairs(n, [&](size_t i) { return sx[i] == sx[i - 1]; });
  const int64_t ties_xy = TiedPairs(n, [&](size_t i) { return sx[i] == sx[i - 1] && sy[i] == sy[i - 1]; });
  const int64_t discordant = SortCountInversions(&sy);  // sy is now sorted
  const int64_t ties_y = TiedPairs(n, [&](size_t i) { return sy[i] == sy[i - 1]; });
  const int64_t total = static_cast<int64_t>(n) * static_cast<int64_t>(n - 1) / 2;
  const double denom_x = static_cast<double>(total - ties_x);
  const double denom_y = static_cast<double>(total - ties_y);
  if (denom_x <= 0 || denom_y <= 0) return kNaN;
  const double con_minus_dis = static_cast<double>(total - ties_x - ties_y + ties_xy - 2 * discordant);
  return std::clamp(con_minus_dis / std::sqrt(denom_x * denom_y), -1.0, 1.0);
}

std::vector<double> AverageRanks(const std::vector<double>& values) {
  std::vector<double> kept;
  std::vector<size_t> where;
  for (size_t i = 0; i < values.size(); ++i) {
    if (!std::isnan(values[i])) {
      kept.push_back(values[i]);
      where.push_back(i);
    }
  }
  const std::vector<double> r = RanksNoNaN(kept);
  std::vector<double> out(values.size(), kNaN);
  for (size_t k = 0; k < where.size(); ++k) out[where[k]] = r[k];
  return out;
}

std::vector<double> Take(const std::vector<double>& values, const std::vector<int64_t>& indices) {
  std::vector<double> out(indices.size());
  for (size_t i = 0; i < indices.size(); ++i) out[i] = values.at(static_cast<size_t>(indices[i]));
  return out;
}

double SortedQuantile(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return kNaN;
  const double pos = std::clamp(q, 0.0, 1.0) * static_cast<double>(sorted.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, sorted.size() - 1);
  const double frac = pos - static_cast<double>(lo);
  return sorted[lo] + frac * (sorted[hi] - sorted[lo]);
}

base::Status BootstrapOptions::Validate() const {
  if (replicates < 1) {
    return base::InvalidArgumentError("BootstrapOptions.replicates must be >= 1, found " + std::to_string(replicates));
  }
  if (!(confidence > 0.0 && confidence < 1.0)) {
    return base::InvalidArgumentError("BootstrapOptions.confidence must be in (0, 1), found " +
                                      std::to_string(confidence));
  }
  if (threads < 0) {
    return base::InvalidArgumentError("BootstrapOptions.threads must be >= 0, found " + std::to_string(threads));
  }
  if (!(min_finite_fraction > 0.0 && min_finite_fraction <= 1.0)) {
    return base::InvalidArgumentError("BootstrapOptions.min_finite_fraction must be in (0, 1], found " +
                                      std::to_string(min_finite_fraction));
  }
  return base::Status::Ok();
}

base::StatusOr<std::vector<Interval>> BootstrapCI(int64_t n, int num_stats, const MultiStatistic& statistic,
                                                  const BootstrapOptions& options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  if (n < 1) return base::InvalidArgumentError("BootstrapCI: n must be >= 1, found " + std::to_string(n));
  if (num_stats < 1) {
    return base::InvalidArgumentError("BootstrapCI: num_stats must be >= 1, found " + std::to_string(num_stats));
  }
  std::vector<Interval> out(static_cast<size_t>(num_stats));
  {
    std::vector<int64_t> identity(static_cast<size_t>(n));
    std::iota(identity.begin(), identity.end(), int64_t{0});
    std::vector<double> est(static_cast<size_t>(num_stats), kNaN);
    statistic(identity, est.data());
    for (int s = 0; s < num_stats; ++s) out[s].estimate = est[s];
  }
  const int b_count = options.replicates;
  std::vector<double> values(static_cast<size_t>(b_count) * num_stats, kNaN);
  const base::Rng root(options.seed);
  base::ParallelFor(
      b_count,
      [&](int64_t b) {
        base::Rng rng = root.Fork(static_cast<uint64_t>(b));
        std::vector<int64_t> idx(static_cast<size_t>(n));
        for (auto& i : idx) i = static_cast<int64_t>(rng.UniformInt(static_cast<uint64_t>(n)));
        statistic(idx, &values[static_cast<size_t>(b) * num_stats]);
      },
      options.threads);
  const double alpha = 1.0 - options.confidence;
  for (int s = 0; s < num_stats; ++s) {
    std::vector<double> finite;
    finite.reserve(static_cast<size_t>(b_count));
    for (int b = 0; b < b_count; ++b) {
      const double v = values[static_cast<size_t>(b) * num_stats + s];
      if (std::isfinite(v)) finite.push_back(v);
    }
    out[s].finite_replicates = static_cast<int>(finite.size());
    if (std::isnan(out[s].estimate) ||
        static_cast<double>(finite.size()) < options.min_finite_fraction * b_count || finite.empty()) {
      continue;
    }
    std::sort(finite.begin(), finite.end());
    out[s].lo = SortedQuantile(finite, alpha / 2);
    out[s].hi = SortedQuantile(finite, 1.0 - alpha / 2);
  }
  return out;
}

base::StatusOr<Interval> BootstrapCI(int64_t n, const std::function<double(const std::vector<int64_t>&)>& statistic,
                                     const BootstrapOptions& options) {
  POSEWATCH_ASSIGN_OR_RETURN(
      std::vector<Interval> v,
      BootstrapCI(n, 1, [&](const std::vector<int64_t>& idx, double* out) { out[0] = statistic(idx); }, options));
  return v[0];
}

}  // namespace posewatch::eval
