// posewatch/eval/selective.h — selective prediction: what rejecting the outputs a monitor rates worst buys.
//
// Given per-sample badness (higher = the monitor thinks the output is worse) and the true per-sample risk
// (higher = worse, 0 = perfect; eval::ToRisk), these functions measure the loss of the outputs that are kept:
//   - risk–coverage: keep the k least-bad samples, coverage = k/n, risk = mean risk of the kept ones;
//     AURC = (1/n) Σ_k risk(k/n); E-AURC = AURC − AURC of the oracle (which orders by the true risk) >= 0.
//   - sparsification (Ilg et al., ECCV 2018): remove the fraction f of most-bad samples, plot the mean risk of
//     the rest normalised by the mean risk of all; AUSE = area between the monitor's and the oracle's curve.
//   - rejection (the paper's Table III): drop the `reject_fraction` worst-rated samples and report the %
//     improvement of the average and of the worst-case true loss of the kept samples.
// Ties in badness are resolved by expectation over a uniformly random order within each tie group, so a
// constant (uninformative) monitor gets exactly the random-rejection value and no arbitrary index order leaks in.
//
// Pairs with a NaN in either array are skipped; ±inf badness is legal (an unjudged sample under
// InvalidPolicy::kWorst is +inf and is rejected first). Lengths must match (std::invalid_argument otherwise).
// Thread-safety: pure functions.
#pragma once

#include <cstdint>
#include <vector>

#include "posewatch/eval/correlation.h"
#include "posewatch/eval/loss_kind.h"

namespace posewatch::eval {

/// A sampled curve: x[i], y[i], same length.
struct Curve {
  std::vector<double> x;
  std::vector<double> y;
};

/// Risk–coverage curve. x = coverage k/n, y = expected mean risk of the k least-bad samples.
/// `num_points` = 0 gives all n points (k = 1..n); otherwise coverages are num_points values evenly spaced
/// in [1/n, 1] (k rounded), for compact storage and plotting. Empty when no pair remains.
Curve RiskCoverageCurve(const std::vector<double>& badness, const std::vector<double>& risk, int num_points = 0);

/// Area under the risk–coverage curve, (1/n) Σ_{k=1..n} risk(k/n), in the unit of the risk (mm, or 1 − IoU).
/// Equals the mean risk for a constant monitor. NaN when no pair remains.
double Aurc(const std::vector<double>& badness, const std::vector<double>& risk);

/// Excess AURC: Aurc(badness, risk) − Aurc(risk, risk). 0 for the oracle, >= 0 always.
double Eaurc(const std::vector<double>& badness, const std::vector<double>& risk);

/// Sparsification curve. x = fraction removed f_j = j/steps for j = 0..steps-1, y = mean risk of the samples
/// left after removing round(f_j·n) most-bad ones (at least one sample is always left), divided by the mean
/// risk of all samples when `normalize` (so the curve starts at 1). Empty when no pair remains or, with
/// `normalize`, when the mean risk is 0. steps >= 2.
Curve SparsificationCurve(const std::vector<double>& badness, const std::vector<double>& risk, int steps = 100,
                          bool normalize = true);

/// Area between the normalised sparsification curves of the monitor and of the oracle (trapezoid rule over
/// f in [0, (steps-1)/steps]). 0 for the oracle; NaN when the curve is empty.
double Ause(const std::vector<double>& badness, const std::vector<double>& risk, int steps = 100);

/// One Table III cell set: the true loss before and after rejecting the worst-rated samples.
struct RejectionResult {
  int64_t num_samples = 0;   ///< pairs used
  int64_t num_rejected = 0;  ///< round(reject_fraction · num_samples), at most num_samples − 1
  double mean_before = kNaN;
  double mean_after = kNaN;   ///< expected over random order within tie groups
  double worst_before = kNaN;  ///< max for errors, min for Mask IoU
  double worst_after = kNaN;   ///< expected over random order within tie groups
  /// Errors: (mean_before − mean_after) / mean_before · 100 (the paper's "avg ↓"); NaN without samples.
  /// Mask IoU: (mean_after − mean_before) / mean_before · 100 ("avg ↑"). When the denominator is 0: 0 if
  /// nothing changed, else ±inf (shown "∞").
  double avg_improvement_pct = kNaN;
  /// Errors: (max_before − max_after) / max_before · 100 ("max ↓"). Denominator 0 as for the mean.
  /// Mask IoU: (min_after − min_before) / min_before · 100 ("min ↑"). Denominator 0 (a sample with IoU 0, e.g.
  /// an empty silhouette, which real data usually has): 0 if the minimum stays 0, else +inf.
  double worst_improvement_pct = kNaN;
};

/// Rejects the round(reject_fraction·n) samples with the highest badness and compares the kept samples' true
/// `loss` (natural units: IoU or mm) with all samples'. reject_fraction in [0, 1). The oracle's row is
/// RejectionImprovement(loss, kind, oriented loss). Empty input gives num_samples = 0 and NaNs.
RejectionResult RejectionImprovement(const std::vector<double>& loss, LossKind kind,
                                     const std::vector<double>& badness, double reject_fraction);

/// A concrete kept set for display (histograms, galleries): 1 = kept. Rejects the round(reject_fraction·n)
/// highest-badness samples among those with non-NaN badness (NaN badness counts as +inf, i.e. rejected
/// first); ties are broken by index (the lower index is rejected first), so the set is deterministic.
std::vector<uint8_t> KeptMask(const std::vector<double>& badness, double reject_fraction);

/// Indices of the `count` samples with the worst true loss (highest error / lowest IoU) among those with
/// mask[i] != 0 (empty mask = all) and a non-NaN loss, worst first, ties by index. For the Fig. 3 gallery.
std::vector<int64_t> WorstIndices(const std::vector<double>& loss, LossKind kind, int64_t count,
                                  const std::vector<uint8_t>& mask = {});

}  // namespace posewatch::eval
