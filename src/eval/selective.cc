#include "posewatch/eval/selective.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>

namespace posewatch::eval {
namespace {

struct Pairs {
  std::vector<double> badness;
  std::vector<double> value;
};

Pairs Filter(const std::vector<double>& badness, const std::vector<double>& value, const char* fn) {
  if (badness.size() != value.size()) {
    throw std::invalid_argument(std::string(fn) + ": length mismatch, " + std::to_string(badness.size()) +
                                " badness values and " + std::to_string(value.size()) + " loss values");
  }
  Pairs p;
  for (size_t i = 0; i < badness.size(); ++i) {
    if (std::isnan(badness[i]) || std::isnan(value[i])) continue;
    p.badness.push_back(badness[i]);
    p.value.push_back(value[i]);
  }
  return p;
}

// S[k] = expected sum of the risk of the k least-bad samples, k = 0..n, random order within tie groups.
std::vector<double> ExpectedPrefixSums(const Pairs& p) {
  const size_t n = p.badness.size();
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), size_t{0});
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return p.badness[a] < p.badness[b]; });
  std::vector<double> s(n + 1, 0.0);
  size_t i = 0;
  long double base = 0;
  while (i < n) {
    size_t j = i;
    long double group = 0;
    while (j < n && p.badness[order[j]] == p.badness[order[i]]) group += p.value[order[j++]];
    const long double m = static_cast<long double>(j - i);
    for (size_t k = i + 1; k <= j; ++k) s[k] = static_cast<double>(base + static_cast<long double>(k - i) * group / m);
    base += group;
    i = j;
  }
  return s;
}

double AurcOf(const Pairs& p) {
  const size_t n = p.badness.size();
  if (n == 0) return kNaN;
  const std::vector<double> s = ExpectedPrefixSums(p);
  long double area = 0;
  for (size_t k = 1; k <= n; ++k) area += s[k] / static_cast<long double>(k);
  return static_cast<double>(area / static_cast<long double>(n));
}

Curve SparsificationOf(const Pairs& p, int steps, bool normalize) {
  if (steps < 2) throw std::invalid_argument("SparsificationCurve: steps must be >= 2, found " + std::to_string(steps));
  Curve c;
  const size_t n = p.badness.size();
  if (n == 0) return c;
  const std::vector<double> s = ExpectedPrefixSums(p);
  const double all = s[n] / static_cast<double>(n);
  if (normalize && !(all != 0.0)) return c;
  for (int j = 0; j < steps; ++j) {
    const double f = static_cast<double>(j) / steps;
    const int64_t removed = std::llround(f * static_cast<double>(n));
    const size_t kept = static_cast<size_t>(std::max<int64_t>(1, static_cast<int64_t>(n) - removed));
    double y = s[kept] / static_cast<double>(kept);
    if (normalize) y /= all;
    c.x.push_back(f);
    c.y.push_back(y);
  }
  return c;
}

int64_t NumRejected(double fraction, int64_t n) {
  if (n <= 0) return 0;
  return std::clamp<int64_t>(std::llround(fraction * static_cast<double>(n)), 0, n - 1);
}

}  // namespace

Curve RiskCoverageCurve(const std::vector<double>& badness, const std::vector<double>& risk, int num_points) {
  if (num_points < 0 || num_points == 1) {
    throw std::invalid_argument("RiskCoverageCurve: num_points must be 0 or >= 2, found " + std::to_string(num_points));
  }
  const Pairs p = Filter(badness, risk, "RiskCoverageCurve");
  Curve c;
  const size_t n = p.badness.size();
  if (n == 0) return c;
  const std::vector<double> s = ExpectedPrefixSums(p);
  auto add = [&](size_t k) {
    c.x.push_back(static_cast<double>(k) / static_cast<double>(n));
    c.y.push_back(s[k] / static_cast<double>(k));
  };
  if (num_points == 0) {
    for (size_t k = 1; k <= n; ++k) add(k);
    return c;
  }
  size_t last = 0;
  for (int j = 0; j < num_points; ++j) {
    const double cov = 1.0 / n + (1.0 - 1.0 / n) * static_cast<double>(j) / (num_points - 1);
    const size_t k = static_cast<size_t>(std::clamp<int64_t>(std::llround(cov * n), 1, static_cast<int64_t>(n)));
    if (k == last) continue;
    add(k);
    last = k;
  }
  return c;
}

double Aurc(const std::vector<double>& badness, const std::vector<double>& risk) {
  return AurcOf(Filter(badness, risk, "Aurc"));
}

double Eaurc(const std::vector<double>& badness, const std::vector<double>& risk) {
  const Pairs p = Filter(badness, risk, "Eaurc");
  if (p.badness.empty()) return kNaN;
  const Pairs oracle{p.value, p.value};
  // The oracle minimises every prefix mean, so the difference is >= 0 up to rounding; clamp the rounding.
  return std::max(0.0, AurcOf(p) - AurcOf(oracle));
}

Curve SparsificationCurve(const std::vector<double>& badness, const std::vector<double>& risk, int steps,
                          bool normalize) {
  return SparsificationOf(Filter(badness, risk, "SparsificationCurve"), steps, normalize);
}

double Ause(const std::vector<double>& badness, const std::vector<double>& risk, int steps) {
  const Pairs p = Filter(badness, risk, "Ause");
  const Curve mine = SparsificationOf(p, steps, true);
  if (mine.x.empty()) return kNaN;
  const Curve oracle = SparsificationOf(Pairs{p.value, p.value}, steps, true);
  long double area = 0;
  for (size_t j = 0; j + 1 < mine.x.size(); ++j) {
    const double d0 = mine.y[j] - oracle.y[j], d1 = mine.y[j + 1] - oracle.y[j + 1];
    area += 0.5L * (d0 + d1) * (mine.x[j + 1] - mine.x[j]);
  }
  return static_cast<double>(area);
}

namespace {

// The samples from most to least bad.
std::vector<size_t> OrderByBadnessDescending(const Pairs& p) {
  std::vector<size_t> order(p.badness.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return p.badness[a] > p.badness[b]; });
  return order;
}

// What the kept samples add up to when the first `cut` of `order` are rejected. The worst case is kept in the
// oriented value (higher = worse), the sum in natural units.
struct KeptSide {
  long double sum = 0;
  double worst_sure = -kInf;    // over groups kept entirely
  std::vector<double> partial;  // oriented values of the group straddling the cut
  int64_t partial_kept = 0;
};

KeptSide KeptAfterCut(const Pairs& p, LossKind kind, const std::vector<size_t>& order, size_t cut) {
  KeptSide kept;
  size_t i = 0;
  while (i < order.size()) {
    size_t j = i;
    while (j < order.size() && p.badness[order[j]] == p.badness[order[i]]) ++j;
    if (i >= cut) {  // kept entirely
      for (size_t k = i; k < j; ++k) {
        kept.sum += p.value[order[k]];
        kept.worst_sure = std::max(kept.worst_sure, Oriented(kind, p.value[order[k]]));
      }
    } else if (j > cut) {  // straddles: (j - cut) of its (j - i) members are kept, uniformly at random
      long double group = 0;
      for (size_t k = i; k < j; ++k) {
        group += p.value[order[k]];
        kept.partial.push_back(Oriented(kind, p.value[order[k]]));
      }
      kept.partial_kept = static_cast<int64_t>(j - cut);
      kept.sum += group * static_cast<long double>(kept.partial_kept) / static_cast<long double>(j - i);
    }
    i = j;
  }
  return kept;
}

// The expected oriented worst case of the kept samples over random order within the straddling group.
double ExpectedWorstKept(KeptSide kept) {
  if (kept.partial.empty()) return kept.worst_sure;
  // E[max(L, max of a uniform m-subset of g values)]: with v_1 >= ... >= v_g, P(max = v_j) =
  // C(g-j, m-1) / C(g, m); P_1 = m/g and P_{j+1} = P_j (g-j-m+1) / (g-j).
  std::vector<double>& partial = kept.partial;
  std::sort(partial.begin(), partial.end(), std::greater<double>());
  const int64_t g = static_cast<int64_t>(partial.size()), m = kept.partial_kept;
  long double prob = static_cast<long double>(m) / static_cast<long double>(g), expected = 0;
  for (int64_t jj = 1; jj <= g - m + 1; ++jj) {
    expected += prob * std::max(kept.worst_sure, partial[static_cast<size_t>(jj - 1)]);
    if (jj < g) prob *= static_cast<long double>(g - jj - m + 1) / static_cast<long double>(g - jj);
  }
  return static_cast<double>(expected);
}

// A relative change in percent. A worst case that starts at 0 (an IoU of 0: an empty silhouette) has no
// relative change: +inf for an improvement from 0, 0 for none.
double ChangePct(double num, double den) {
  if (den != 0.0) return num / den * 100.0;
  return num == 0.0 ? 0.0 : (num > 0 ? kInf : -kInf);
}

// The improvements of r's means and worst cases, each signed so that better is positive.
void SetImprovements(LossKind kind, RejectionResult& r) {
  if (HigherIsWorse(kind)) {
    r.avg_improvement_pct = ChangePct(r.mean_before - r.mean_after, r.mean_before);
    r.worst_improvement_pct = ChangePct(r.worst_before - r.worst_after, r.worst_before);
  } else {
    r.avg_improvement_pct = ChangePct(r.mean_after - r.mean_before, r.mean_before);
    r.worst_improvement_pct = ChangePct(r.worst_after - r.worst_before, r.worst_before);
  }
}

}  // namespace

RejectionResult RejectionImprovement(const std::vector<double>& loss, LossKind kind,
                                     const std::vector<double>& badness, double reject_fraction) {
  if (!(reject_fraction >= 0.0 && reject_fraction < 1.0)) {
    throw std::invalid_argument("RejectionImprovement: reject_fraction must be in [0, 1), found " +
                                std::to_string(reject_fraction));
  }
  const Pairs p = Filter(badness, loss, "RejectionImprovement");
  RejectionResult r;
  const int64_t n = static_cast<int64_t>(p.badness.size());
  r.num_samples = n;
  if (n == 0) return r;
  r.num_rejected = NumRejected(reject_fraction, n);

  long double sum_all = 0;
  double worst_all = -kInf;  // oriented
  for (size_t i = 0; i < p.value.size(); ++i) {
    sum_all += p.value[i];
    worst_all = std::max(worst_all, Oriented(kind, p.value[i]));
  }
  const KeptSide kept_side =
      KeptAfterCut(p, kind, OrderByBadnessDescending(p), static_cast<size_t>(r.num_rejected));
  const double worst_kept = ExpectedWorstKept(kept_side);
  const int64_t kept = n - r.num_rejected;
  r.mean_before = static_cast<double>(sum_all / n);
  r.mean_after = static_cast<double>(kept_side.sum / kept);
  r.worst_before = HigherIsWorse(kind) ? worst_all : -worst_all;
  r.worst_after = HigherIsWorse(kind) ? worst_kept : -worst_kept;
  SetImprovements(kind, r);
  return r;
}

std::vector<uint8_t> KeptMask(const std::vector<double>& badness, double reject_fraction) {
  if (!(reject_fraction >= 0.0 && reject_fraction < 1.0)) {
    throw std::invalid_argument("KeptMask: reject_fraction must be in [0, 1), found " + std::to_string(reject_fraction));
  }
  const int64_t n = static_cast<int64_t>(badness.size());
  std::vector<uint8_t> kept(badness.size(), 1);
  auto key = [&](size_t i) { return std::isnan(badness[i]) ? kInf : badness[i]; };
  std::vector<size_t> order(badness.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return key(a) > key(b); });
  const int64_t rejected = NumRejected(reject_fraction, n);
  for (int64_t k = 0; k < rejected; ++k) kept[order[static_cast<size_t>(k)]] = 0;
  return kept;
}

std::vector<int64_t> WorstIndices(const std::vector<double>& loss, LossKind kind, int64_t count,
                                  const std::vector<uint8_t>& mask) {
  if (!mask.empty() && mask.size() != loss.size()) {
    throw std::invalid_argument("WorstIndices: mask has " + std::to_string(mask.size()) + " entries, loss has " +
                                std::to_string(loss.size()));
  }
  std::vector<int64_t> idx;
  for (size_t i = 0; i < loss.size(); ++i) {
    if (std::isnan(loss[i]) || (!mask.empty() && !mask[i])) continue;
    idx.push_back(static_cast<int64_t>(i));
  }
  std::stable_sort(idx.begin(), idx.end(),
                   [&](int64_t a, int64_t b) { return Oriented(kind, loss[a]) > Oriented(kind, loss[b]); });
  if (count >= 0 && static_cast<int64_t>(idx.size()) > count) idx.resize(static_cast<size_t>(count));
  return idx;
}

}  // namespace posewatch::eval
