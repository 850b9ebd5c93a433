#include "posewatch/eval/conformal.h"

#include <algorithm>
#include <cctype>
#include <cfloat>
#include <cmath>
#include <map>
#include <sstream>
#include <stdexcept>

#include "posewatch/base/rng.h"

namespace posewatch::eval {
namespace {

std::string Lower(std::string_view s) {
  std::string out;
  for (char c : s) out.push_back(c == '-' ? '_' : static_cast<char>(std::tolower(static_cast<unsigned char>(c))));
  return out;
}

std::string Pct(double x) {
  std::ostringstream os;
  os << x * 100.0;
  return os.str() + " %";
}

/// NaN (invalid) and +inf are never accepted; the working value for both is +inf.
double Working(double s) { return std::isnan(s) ? kInf : s; }

/// Fills the calibration-set rates of "accept iff score <= max_score".
void FillRates(const std::vector<double>& score, const std::vector<uint8_t>& failure, ConformalThreshold* t) {
  int64_t n = 0, fails = 0, acc = 0, acc_fail = 0, good = 0, acc_good = 0;
  for (size_t i = 0; i < score.size(); ++i) {
    const bool a = Working(score[i]) <= t->max_score;
    const bool f = failure[i] != 0;
    ++n;
    fails += f;
    good += !f;
    acc += a;
    acc_fail += a && f;
    acc_good += a && !f;
  }
  t->num_samples = n;
  t->num_failures = fails;
  t->coverage = n > 0 ? double(acc) / double(n) : kNaN;
  t->good_coverage = good > 0 ? double(acc_good) / double(good) : kNaN;
  t->failure_miss_rate = fails > 0 ? double(acc_fail) / double(fails) : kNaN;
  t->selective_risk = acc > 0 ? double(acc_fail) / double(acc) : kNaN;
}

/// Dense sequence groups: group[i] in 0..G-1. Empty `sequence` = one group per sample.
std::vector<int64_t> Groups(const std::vector<int64_t>& sequence, size_t n, int64_t* num_groups) {
  std::vector<int64_t> g(n);
  if (sequence.empty()) {
    for (size_t i = 0; i < n; ++i) g[i] = static_cast<int64_t>(i);
    *num_groups = static_cast<int64_t>(n);
    return g;
  }
  std::map<int64_t, int64_t> ids;
  for (size_t i = 0; i < n; ++i) {
    auto it = ids.emplace(sequence[i], static_cast<int64_t>(ids.size())).first;
    g[i] = it->second;
  }
  *num_groups = static_cast<int64_t>(ids.size());
  return g;
}

// Failure recall by conformal risk control: each unit u (a failure, or a sequence with failures) carries
// weight 1/F_u per failure; returns the largest cut c (accept iff score < c) with (L(c) + 1)/(n + 1) <= eps.
void FailureRecall(const std::vector<double>& score, const std::vector<uint8_t>& failure,
                   const std::vector<int64_t>& group, bool per_sequence, double epsilon, ConformalThreshold* t) {
  std::vector<std::pair<double, double>> fails;  // (working score, weight)
  std::map<int64_t, int64_t> per_group;
  for (size_t i = 0; i < score.size(); ++i) {
    if (failure[i] != 0) ++per_group[group[i]];
  }
  for (size_t i = 0; i < score.size(); ++i) {
    if (failure[i] == 0) continue;
    const double w = per_sequence ? 1.0 / static_cast<double>(per_group[group[i]]) : 1.0;
    fails.emplace_back(Working(score[i]), w);
  }
  const int64_t n = per_sequence ? static_cast<int64_t>(per_group.size()) : static_cast<int64_t>(fails.size());
  t->num_units = n;
  std::sort(fails.begin(), fails.end());
  const double limit = epsilon * static_cast<double>(n + 1) - 1.0;  // feasible iff L(c) <= limit
  const double tol = 1e-9 * static_cast<double>(n + 1);              // sums of 1/F_u are not exact
  if (n == 0 || limit < -tol) {
    t->max_score = -kInf;
    t->fallback = true;
    std::ostringstream why;
    why << n << (per_sequence ? " calibration sequences with failures" : " calibration failures")
        << "; failure recall >= " << Pct(1.0 - epsilon) << " needs at least " << std::ceil(1.0 / epsilon - 1.0 - 1e-9)
        << " (the (n+1) correction)";
    t->fallback_reason = why.str();
    return;
  }
  // Walk the distinct failure scores upwards; L(c) = weight strictly below c.
  double below = 0.0;
  double best_cut = fails.front().first;  // L = 0 here, feasible
  size_t i = 0;
  while (i < fails.size()) {
    const double v = fails[i].first;
    if (std::isinf(v) && v > 0) break;  // +inf failures are never accepted
    // candidate c = v has L = below (feasible, already recorded); the next candidate adds this group's weight
    size_t j = i;
    double w = 0.0;
    while (j < fails.size() && fails[j].first == v) w += fails[j++].second;
    below += w;
    const double next = j < fails.size() ? fails[j].first : kInf;
    if (below > limit + tol) break;
    best_cut = next;
    i = j;
  }
  t->max_score = std::isinf(best_cut) && best_cut > 0 ? DBL_MAX : std::nextafter(best_cut, -kInf);
}

// The accepted count / failures at each grid threshold, in grid order, for unit frame.
void SelectiveRiskFrames(const std::vector<double>& score, const std::vector<uint8_t>& failure,
                         const ConformalOptions& o, ConformalThreshold* t) {
  std::vector<std::pair<double, uint8_t>> s;
  s.reserve(score.size());
  for (size_t i = 0; i < score.size(); ++i) s.emplace_back(Working(score[i]), failure[i] != 0);
  std::sort(s.begin(), s.end());
  std::vector<int64_t> fail_prefix(s.size() + 1, 0);
  for (size_t i = 0; i < s.size(); ++i) fail_prefix[i + 1] = fail_prefix[i] + s[i].second;
  t->num_units = static_cast<int64_t>(s.size());
  for (double lambda : o.grid) {
    const size_t acc = static_cast<size_t>(
        std::upper_bound(s.begin(), s.end(), std::make_pair(lambda, uint8_t{255})) - s.begin());
    const double p = acc == 0 ? 1.0 : BinomialCdf(fail_prefix[acc], static_cast<int64_t>(acc), o.alpha);
    if (!(p <= o.delta)) break;
    t->max_score = lambda;
    t->p_value = p;
  }
}

void SelectiveRiskSequences(const std::vector<double>& score, const std::vector<uint8_t>& failure,
                            const std::vector<int64_t>& group, int64_t num_groups, const ConformalOptions& o,
                            ConformalThreshold* t) {
  std::vector<int64_t> frames(static_cast<size_t>(num_groups), 0);
  for (int64_t g : group) ++frames[static_cast<size_t>(g)];
  int64_t used = 0;
  for (int64_t f : frames) used += f > 0;
  t->num_units = used;
  std::vector<double> acc(frames.size()), acc_fail(frames.size());
  for (double lambda : o.grid) {
    std::fill(acc.begin(), acc.end(), 0.0);
    std::fill(acc_fail.begin(), acc_fail.end(), 0.0);
    for (size_t i = 0; i < score.size(); ++i) {
      if (Working(score[i]) <= lambda) {
        acc[static_cast<size_t>(group[i])] += 1.0;
        if (failure[i] != 0) acc_fail[static_cast<size_t>(group[i])] += 1.0;
      }
    }
    double sum = 0.0;
    for (size_t g = 0; g < frames.size(); ++g) {
      if (frames[g] == 0) continue;
      sum += (acc_fail[g] - o.alpha * acc[g]) / static_cast<double>(frames[g]) + o.alpha;
    }
    (void)sum;
    double p = 1.0;
    if (o.sequence_p_value == SequencePValue::kHoeffdingBentkus) {
      const double mean = used > 0 ? std::clamp(sum / static_cast<double>(used), 0.0, 1.0) : 1.0;
      p = used > 0 ? HoeffdingBentkusPValue(mean, used, o.alpha) : 1.0;
    } else {
      std::vector<double> y;
      y.reserve(static_cast<size_t>(used));
      for (size_t g = 0; g < frames.size(); ++g) {
        if (frames[g] == 0) continue;
        y.push_back(std::clamp((acc_fail[g] - o.alpha * acc[g]) / static_cast<double>(frames[g]) + o.alpha, 0.0, 1.0));
      }
      p = BettingPValue(y, o.alpha, o.delta);
    }
    if (!(p <= o.delta)) break;
    t->max_score = lambda;
    t->p_value = p;
  }
}

std::string GuaranteeText(const ConformalOptions& o, const ConformalThreshold& t) {
  std::ostringstream g;
  const bool seq = o.unit == SamplingUnit::kSequence;
  if (o.guarantee == GuaranteeKind::kFailureRecall) {
    if (seq) {
      g << "for a new sequence exchangeable with the " << t.num_units
        << " calibration sequences that contain failures, the expected share of its failures that are accepted "
           "is <= "
        << Pct(o.epsilon) << " (conformal risk control over sequences)";
    } else {
      g << "a new failure exchangeable with the " << t.num_units << " calibration failures"
        << (o.unit == SamplingUnit::kOneFramePerSequence ? " (one random frame per sequence)" : "")
        << " is accepted with probability <= " << Pct(o.epsilon) << " (split conformal, (n+1) correction)";
    }
  } else {
    if (seq) {
      g << "with probability >= " << Pct(1.0 - o.delta) << " over the " << t.num_units
        << " calibration sequences, the failure rate among accepted frames of new sequences (each sequence "
           "weighted equally) is <= "
        << Pct(o.alpha) << " (Learn-then-Test, Hoeffding-Bentkus, fixed sequence)";
    } else {
      g << "with probability >= " << Pct(1.0 - o.delta) << " over the " << t.num_units << " calibration samples"
        << (o.unit == SamplingUnit::kOneFramePerSequence ? " (one random frame per sequence)" : "")
        << ", the failure rate among accepted new outputs is <= " << Pct(o.alpha)
        << " (Learn-then-Test, binomial, fixed sequence)";
    }
  }
  if (t.fallback) g << "; fallback: reject all (" << t.fallback_reason << ")";
  g << "; invalid outputs are rejected";
  return g.str();
}

}  // namespace

std::string_view ToString(GuaranteeKind kind) {
  switch (kind) {
    case GuaranteeKind::kFailureRecall: return "failure_recall";
    case GuaranteeKind::kSelectiveRisk: return "selective_risk";
  }
  return "unknown";
}

base::StatusOr<GuaranteeKind> GuaranteeKindFromString(std::string_view name) {
  const std::string n = Lower(name);
  for (GuaranteeKind k : {GuaranteeKind::kFailureRecall, GuaranteeKind::kSelectiveRisk}) {
    if (n == ToString(k)) return k;
  }
  return base::InvalidArgumentError("unknown guarantee '" + std::string(name) +
                                    "'; expected failure_recall or selective_risk");
}

std::string_view ToString(SamplingUnit unit) {
  switch (unit) {
    case SamplingUnit::kFrame: return "frame";
    case SamplingUnit::kOneFramePerSequence: return "one_per_sequence";
    case SamplingUnit::kSequence: return "sequence";
  }
  return "unknown";
}

base::StatusOr<SamplingUnit> SamplingUnitFromString(std::string_view name) {
  const std::string n = Lower(name);
  for (SamplingUnit u : {SamplingUnit::kFrame, SamplingUnit::kOneFramePerSequence, SamplingUnit::kSequence}) {
    if (n == ToString(u)) return u;
  }
  return base::InvalidArgumentError("unknown sampling unit '" + std::string(name) +
                                    "'; expected frame, one_per_sequence or sequence");
}

base::Status ConformalOptions::Validate() const {
  auto open01 = [](const char* field, double v) -> base::Status {
    if (v > 0.0 && v < 1.0) return base::Status::Ok();
    return base::InvalidArgumentError(std::string("ConformalOptions.") + field + ": expected a value in (0, 1), found " +
                                      std::to_string(v));
  };
  if (guarantee == GuaranteeKind::kFailureRecall) {
    POSEWATCH_RETURN_IF_ERROR(open01("epsilon", epsilon));
  } else {
    POSEWATCH_RETURN_IF_ERROR(open01("alpha", alpha));
    POSEWATCH_RETURN_IF_ERROR(open01("delta", delta));
    if (grid.empty()) {
      return base::InvalidArgumentError(
          "ConformalOptions.grid: selective risk needs a threshold grid chosen without the calibration labels "
          "(see QuantileGrid), found none");
    }
    for (size_t i = 0; i < grid.size(); ++i) {
      if (std::isnan(grid[i])) {
        return base::InvalidArgumentError("ConformalOptions.grid[" + std::to_string(i) + "]: is NaN");
      }
    }
  }
  return base::Status::Ok();
}

std::string ConformalOptions::DescribeTarget() const {
  if (guarantee == GuaranteeKind::kFailureRecall) return "failure recall >= " + Pct(1.0 - epsilon);
  return "selective risk <= " + Pct(alpha) + " w.p. >= " + Pct(1.0 - delta);
}

base::Status MondrianOptions::Validate() const { return conformal.Validate().WithContext("MondrianOptions"); }

base::StatusOr<ConformalThreshold> CalibrateConformal(const std::vector<double>& score,
                                                      const std::vector<uint8_t>& failure,
                                                      const std::vector<int64_t>& sequence,
                                                      const ConformalOptions& options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  if (failure.size() != score.size()) {
    return base::InvalidArgumentError("CalibrateConformal: score has " + std::to_string(score.size()) +
                                      " entries but failure has " + std::to_string(failure.size()));
  }
  if (!sequence.empty() && sequence.size() != score.size()) {
    return base::InvalidArgumentError("CalibrateConformal: score has " + std::to_string(score.size()) +
                                      " entries but sequence has " + std::to_string(sequence.size()) +
                                      " (or pass none)");
  }
  int64_t num_groups = 0;
  std::vector<int64_t> group = Groups(sequence, score.size(), &num_groups);
  std::vector<double> s = score;
  std::vector<uint8_t> f = failure;
  if (options.unit == SamplingUnit::kOneFramePerSequence) {
    // One frame per sequence, uniformly, with a seeded generator (reservoir sampling in index order).
    std::vector<int64_t> pick(static_cast<size_t>(num_groups), -1), seen(static_cast<size_t>(num_groups), 0);
    base::Rng rng(options.seed);
    for (size_t i = 0; i < score.size(); ++i) {
      const size_t g = static_cast<size_t>(group[i]);
      ++seen[g];
      if (rng.UniformInt(static_cast<uint64_t>(seen[g])) == 0) pick[g] = static_cast<int64_t>(i);
    }
    s.clear();
    f.clear();
    for (int64_t i : pick) {
      s.push_back(score[static_cast<size_t>(i)]);
      f.push_back(failure[static_cast<size_t>(i)]);
    }
    group = Groups({}, s.size(), &num_groups);
  }
  ConformalThreshold t;
  const bool per_sequence = options.unit == SamplingUnit::kSequence;
  if (options.guarantee == GuaranteeKind::kFailureRecall) {
    FailureRecall(s, f, group, per_sequence, options.epsilon, &t);
  } else {
    t.max_score = -kInf;
    if (per_sequence) {
      SelectiveRiskSequences(s, f, group, num_groups, options, &t);
    } else {
      SelectiveRiskFrames(s, f, options, &t);
    }
    if (t.max_score == -kInf) {
      t.fallback = true;
      std::ostringstream why;
      why << "no grid threshold certified at level delta = " << options.delta << " on " << t.num_units
          << (per_sequence ? " sequences" : " samples");
      t.fallback_reason = why.str();
    }
  }
  FillRates(s, f, &t);
  t.guarantee = GuaranteeText(options, t);
  return t;
}

base::StatusOr<std::vector<ConformalThreshold>> CalibrateMondrian(const std::vector<double>& score,
                                                                  const std::vector<uint8_t>& failure,
                                                                  const std::vector<int64_t>& sequence,
                                                                  const std::vector<int>& bin, int num_bins,
                                                                  const MondrianOptions& options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  if (num_bins < 1) {
    return base::InvalidArgumentError("CalibrateMondrian: num_bins must be >= 1, found " + std::to_string(num_bins));
  }
  if (bin.size() != score.size() || failure.size() != score.size() ||
      (!sequence.empty() && sequence.size() != score.size())) {
    return base::InvalidArgumentError("CalibrateMondrian: score has " + std::to_string(score.size()) +
                                      " entries, failure " + std::to_string(failure.size()) + ", bin " +
                                      std::to_string(bin.size()) + ", sequence " + std::to_string(sequence.size()) +
                                      " (expected equal lengths; sequence may be empty)");
  }
  ConformalOptions o = options.conformal;
  if (options.bonferroni) o.delta /= static_cast<double>(num_bins);
  std::vector<ConformalThreshold> out;
  for (int b = 0; b < num_bins; ++b) {
    std::vector<double> s;
    std::vector<uint8_t> f;
    std::vector<int64_t> q;
    for (size_t i = 0; i < score.size(); ++i) {
      if (bin[i] >= num_bins) {
        return base::InvalidArgumentError("CalibrateMondrian: bin[" + std::to_string(i) + "] = " +
                                          std::to_string(bin[i]) + ", expected < " + std::to_string(num_bins));
      }
      if (bin[i] != b) continue;
      s.push_back(score[i]);
      f.push_back(failure[i]);
      if (!sequence.empty()) q.push_back(sequence[i]);
    }
    POSEWATCH_ASSIGN_OR_RETURN(ConformalThreshold t, CalibrateConformal(s, f, q, o));
    if (s.empty()) {
      t.fallback = true;
      t.max_score = -kInf;
      t.fallback_reason = "no calibration sample in this bin";
      t.guarantee = GuaranteeText(o, t);
    }
    out.push_back(std::move(t));
  }
  return out;
}

double ZeroFailureShare(const ConformalOptions& o, int64_t num_samples, int64_t num_sequences);

std::vector<double> QuantileGrid(const std::vector<double>& reference, int points, double q0) {
  if (points < 2) throw std::invalid_argument("QuantileGrid: points must be >= 2, found " + std::to_string(points));
  if (!(q0 >= 0.0 && q0 <= 1.0)) throw std::invalid_argument("QuantileGrid: q0 must be in [0, 1]");
  std::vector<double> ref;
  for (double v : reference) {
    if (std::isfinite(v)) ref.push_back(v);
  }
  if (ref.empty()) return {};
  std::sort(ref.begin(), ref.end());
  std::vector<double> grid;
  const double r = static_cast<double>(ref.size());
  for (int j = 0; j < points; ++j) {
    const double q = q0 + (1.0 - q0) * j / (points - 1);
    const size_t k = static_cast<size_t>(std::clamp(std::ceil(q * r - 1e-9) - 1.0, 0.0, r - 1.0));
    if (grid.empty() || ref[k] > grid.back()) grid.push_back(ref[k]);
  }
  if (grid.back() < DBL_MAX) grid.push_back(DBL_MAX);  // finally: accept every valid output
  return grid;
}

double GridStart(const ConformalOptions& o, int64_t num_samples, int64_t num_sequences) {
  // Twice the share at which a failure-free acceptance would be just significant: a first test that is only
  // borderline in the best case stops the fixed sequence on noise (the start does not affect validity).
  return std::min(1.0, 2.0 * ZeroFailureShare(o, num_samples, num_sequences));
}

double ZeroFailureShare(const ConformalOptions& o, int64_t num_samples, int64_t num_sequences) {
  if (o.unit == SamplingUnit::kSequence) {
    if (num_sequences <= 0) return 1.0;
    const double s = static_cast<double>(num_sequences);
    if (o.sequence_p_value == SequencePValue::kBetting) {
      const double lambda_max = 0.75 / (1.0 - o.alpha);
      return std::clamp((std::pow(1.0 / o.delta, 1.0 / s) - 1.0) / (lambda_max * o.alpha), 0.0, 1.0);
    }
    for (int k = 0; k <= 100; ++k) {  // HB with the constant Y = alpha·(1 − c)
      const double c = k / 100.0;
      if (HoeffdingBentkusPValue(o.alpha * (1.0 - c), num_sequences, o.alpha) <= o.delta) return c;
    }
    return 1.0;
  }
  const int64_t n = o.unit == SamplingUnit::kOneFramePerSequence ? num_sequences : num_samples;
  if (n <= 0) return 1.0;
  const double m_min = std::ceil(std::log(o.delta) / std::log1p(-o.alpha));
  return std::min(1.0, m_min / static_cast<double>(n));
}

double BinomialCdf(int64_t k, int64_t n, double p) {
  if (k < 0) return 0.0;
  if (k >= n) return 1.0;
  if (p <= 0.0) return 1.0;
  if (p >= 1.0) return 0.0;
  // log P(X = i) via lgamma, summed with a running max for stability.
  const double lp = std::log(p), lq = std::log1p(-p);
  const double lgn = std::lgamma(static_cast<double>(n) + 1.0);
  std::vector<double> terms(static_cast<size_t>(k + 1));
  double mx = -kInf;
  for (int64_t i = 0; i <= k; ++i) {
    const double di = static_cast<double>(i);
    terms[static_cast<size_t>(i)] = lgn - std::lgamma(di + 1.0) - std::lgamma(static_cast<double>(n - i) + 1.0) +
                                    di * lp + static_cast<double>(n - i) * lq;
    mx = std::max(mx, terms[static_cast<size_t>(i)]);
  }
  double sum = 0.0;
  for (double t : terms) sum += std::exp(t - mx);
  return std::min(1.0, std::exp(mx) * sum);
}

double HoeffdingBentkusPValue(double mean, int64_t n, double alpha) {
  if (n <= 0) return 1.0;
  const double a = std::min(std::max(mean, 0.0), alpha);
  auto kl = [](double x, double y) {
    double r = 0.0;
    if (x > 0.0) r += x * std::log(x / y);
    if (x < 1.0) r += (1.0 - x) * std::log((1.0 - x) / (1.0 - y));
    return r;
  };
  const double hoeffding = std::exp(-static_cast<double>(n) * kl(a, alpha));
  const int64_t k = static_cast<int64_t>(std::ceil(static_cast<double>(n) * mean - 1e-9));
  const double bentkus = std::exp(1.0) * BinomialCdf(k, n, alpha);
  return std::min({1.0, hoeffding, bentkus});
}

double BettingPValue(const std::vector<double>& y, double alpha, double delta) {
  if (y.empty()) return 1.0;
  const double n = static_cast<double>(y.size());
  const double lambda_max = 0.75 / (1.0 - alpha);
  const double log_term = 2.0 * std::log(1.0 / delta);
  double capital = 1.0, best = 1.0;
  double sum = 0.0, sq = 0.0;  // running mean / variance estimates with the WSR priors 1/2 and 1/4
  for (size_t t = 0; t < y.size(); ++t) {
    const double tt = static_cast<double>(t);
    const double var = (0.25 + sq) / (tt + 1.0);
    const double lambda = std::min(lambda_max, std::sqrt(log_term / (n * var)));
    capital *= 1.0 + lambda * (alpha - y[t]);
    best = std::max(best, capital);
    sum += y[t];
    const double mu = (0.5 + sum) / (tt + 2.0);
    sq += (y[t] - mu) * (y[t] - mu);
  }
  return std::min(1.0, 1.0 / best);
}

base::StatusOr<JointScore> JointScore::Create(const std::vector<std::vector<double>>& reference) {
  if (reference.empty()) return base::InvalidArgumentError("JointScore: no monitor given");
  std::vector<std::vector<double>> sorted;
  for (size_t j = 0; j < reference.size(); ++j) {
    std::vector<double> r;
    for (double v : reference[j]) {
      if (std::isfinite(v)) r.push_back(v);
    }
    if (r.empty()) {
      return base::InvalidArgumentError("JointScore: reference[" + std::to_string(j) +
                                        "] has no finite badness (the monitor judged no reference sample)");
    }
    std::sort(r.begin(), r.end());
    sorted.push_back(std::move(r));
  }
  return JointScore(std::move(sorted));
}

std::vector<double> JointScore::Scores(const std::vector<std::vector<double>>& badness) const {
  if (badness.size() != sorted_.size()) {
    throw std::invalid_argument("JointScore::Scores: " + std::to_string(badness.size()) + " monitors, expected " +
                                std::to_string(sorted_.size()));
  }
  const size_t n = badness.front().size();
  std::vector<double> out(n, 0.0);
  for (size_t j = 0; j < sorted_.size(); ++j) {
    if (badness[j].size() != n) throw std::invalid_argument("JointScore::Scores: monitors have different lengths");
    const std::vector<double>& r = sorted_[j];
    for (size_t i = 0; i < n; ++i) {
      const double b = badness[j][i];
      if (std::isnan(b) || b == kInf) {
        out[i] = kInf;
        continue;
      }
      const double f = static_cast<double>(std::upper_bound(r.begin(), r.end(), b) - r.begin()) /
                       static_cast<double>(r.size());
      out[i] = std::max(out[i], f);
    }
  }
  return out;
}

std::vector<double> JointScore::MonitorThresholds(double t) const {
  std::vector<double> out;
  for (const std::vector<double>& r : sorted_) {
    if (!(t >= 0.0)) {
      out.push_back(-kInf);
      continue;
    }
    // Largest count k with k / R <= t; accept iff #{ref <= b} <= k iff b < r[k].
    const double rn = static_cast<double>(r.size());
    int64_t k = static_cast<int64_t>(std::floor(std::min(t, 1.0) * rn));
    while (k + 1 <= static_cast<int64_t>(r.size()) && static_cast<double>(k + 1) / rn <= t) ++k;
    while (k > 0 && static_cast<double>(k) / rn > t) --k;
    out.push_back(k >= static_cast<int64_t>(r.size()) ? DBL_MAX : std::nextafter(r[static_cast<size_t>(k)], -kInf));
  }
  return out;
}

}  // namespace posewatch::eval
