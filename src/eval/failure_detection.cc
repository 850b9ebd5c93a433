#include "posewatch/eval/failure_detection.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>

#include "posewatch/eval/correlation.h"

namespace posewatch::eval {
namespace {

struct Scored {
  std::vector<double> score;
  std::vector<uint8_t> positive;
  int64_t num_pos = 0;
  int64_t num_neg = 0;
};

Scored Filter(const std::vector<double>& score, const std::vector<uint8_t>& positive, const char* fn) {
  if (score.size() != positive.size()) {
    throw std::invalid_argument(std::string(fn) + ": length mismatch, " + std::to_string(score.size()) +
                                " scores and " + std::to_string(positive.size()) + " labels");
  }
  Scored s;
  for (size_t i = 0; i < score.size(); ++i) {
    if (std::isnan(score[i])) continue;
    s.score.push_back(score[i]);
    const uint8_t p = positive[i] ? 1 : 0;
    s.positive.push_back(p);
    if (p) ++s.num_pos; else ++s.num_neg;
  }
  return s;
}

// Visits tie groups from the highest score down; calls fn(tp, fp) with the cumulative counts after each group.
template <typename Fn>
void SweepDescending(const Scored& s, Fn fn) {
  std::vector<size_t> order(s.score.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return s.score[a] > s.score[b]; });
  int64_t tp = 0, fp = 0;
  size_t i = 0;
  while (i < order.size()) {
    size_t j = i;
    while (j < order.size() && s.score[order[j]] == s.score[order[i]]) {
      if (s.positive[order[j]]) ++tp; else ++fp;
      ++j;
    }
    if (!fn(tp, fp)) return;
    i = j;
  }
}

}  // namespace

double Auroc(const std::vector<double>& score, const std::vector<uint8_t>& positive) {
  const Scored s = Filter(score, positive, "Auroc");
  if (s.num_pos == 0 || s.num_neg == 0) return kNaN;
  const std::vector<double> rank = AverageRanks(s.score);
  long double rank_sum = 0;
  for (size_t i = 0; i < rank.size(); ++i) {
    if (s.positive[i]) rank_sum += rank[i];
  }
  const long double p = static_cast<long double>(s.num_pos), q = static_cast<long double>(s.num_neg);
  const long double u = rank_sum - p * (p + 1) / 2;
  return static_cast<double>(u / (p * q));
}

double Aupr(const std::vector<double>& score, const std::vector<uint8_t>& positive) {
  const Scored s = Filter(score, positive, "Aupr");
  if (s.num_pos == 0 || s.num_neg == 0) return kNaN;
  double ap = 0.0, prev_recall = 0.0;
  SweepDescending(s, [&](int64_t tp, int64_t fp) {
    const double recall = static_cast<double>(tp) / static_cast<double>(s.num_pos);
    const double precision = static_cast<double>(tp) / static_cast<double>(tp + fp);
    ap += (recall - prev_recall) * precision;
    prev_recall = recall;
    return true;
  });
  return ap;
}

double FprAtTpr(const std::vector<double>& score, const std::vector<uint8_t>& positive, double tpr) {
  if (!(tpr > 0.0 && tpr <= 1.0)) {
    throw std::invalid_argument("FprAtTpr: tpr must be in (0, 1], found " + std::to_string(tpr));
  }
  const Scored s = Filter(score, positive, "FprAtTpr");
  if (s.num_pos == 0 || s.num_neg == 0) return kNaN;
  double result = kNaN;
  // A relative tolerance so that e.g. 19/20 counts as reaching 0.95 despite rounding.
  const double target = tpr - 1e-12;
  SweepDescending(s, [&](int64_t tp, int64_t fp) {
    if (static_cast<double>(tp) / static_cast<double>(s.num_pos) >= target) {
      result = static_cast<double>(fp) / static_cast<double>(s.num_neg);
      return false;
    }
    return true;
  });
  return result;
}

}  // namespace posewatch::eval
