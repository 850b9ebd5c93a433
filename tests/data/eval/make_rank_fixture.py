#!/usr/bin/python3
"""Reference values for posewatch's eval tests (correlations with ties, AUROC, average precision).

Run from the repository root:  /usr/bin/python3 tests/data/eval/make_rank_fixture.py
Writes tests/data/eval/rank_fixture.json. Deterministic (seeded); needs numpy and scipy, not the test suite.
Pairs with a NaN on either side are dropped before computing, as posewatch does.
"""
import json
import math
import os

import numpy as np
from scipy import stats


def average_precision(score, positive):
    """Step-wise average precision over distinct thresholds, highest first (sklearn's definition)."""
    order = np.argsort(-score, kind="mergesort")
    s, p = score[order], positive[order]
    total_pos = p.sum()
    ap, prev_recall, tp, fp, i = 0.0, 0.0, 0, 0, 0
    while i < len(s):
        j = i
        while j < len(s) and s[j] == s[i]:
            tp += int(p[j])
            fp += int(1 - p[j])
            j += 1
        recall = tp / total_pos
        ap += (recall - prev_recall) * (tp / (tp + fp))
        prev_recall = recall
        i = j
    return ap


def case(name, x, y, threshold=None):
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    keep = ~(np.isnan(x) | np.isnan(y))
    xs, ys = x[keep], y[keep]
    out = {
        "name": name,
        "x": [None if math.isnan(v) else v for v in x.tolist()],
        "y": [None if math.isnan(v) else v for v in y.tolist()],
        "pearson": float(stats.pearsonr(xs, ys)[0]),
        "spearman": float(stats.spearmanr(xs, ys)[0]),
        "kendall_tau_b": float(stats.kendalltau(xs, ys, variant="b")[0]),
    }
    if threshold is not None:
        # x is the score, y the loss; failure = y > threshold.
        positive = (ys > threshold).astype(int)
        pos, neg = xs[positive == 1], xs[positive == 0]
        u = stats.mannwhitneyu(pos, neg, alternative="two-sided").statistic
        out["failure_threshold"] = threshold
        out["auroc"] = float(u / (len(pos) * len(neg)))
        out["aupr"] = float(average_precision(xs, positive))
    return out


def main():
    rng = np.random.default_rng(20200920)
    cases = []
    cases.append(case("hand_ties",
                      [1, 2, 2, 3, 4, 4, 4, 5, 6, 7],
                      [2, 1, 3, 3, 5, 4, 6, 6, 8, 7], threshold=5.5))
    xi = rng.integers(0, 6, size=60)
    yi = np.clip(xi + rng.integers(-2, 3, size=60), 0, 6)
    cases.append(case("integer_ties_60", xi, yi, threshold=3.5))
    xn = rng.normal(size=40)
    yn = 0.5 * xn + rng.normal(size=40)
    xn[[3, 17]] = np.nan
    yn[[5, 17, 30]] = np.nan
    cases.append(case("with_nan_40", xn, yn, threshold=0.5))
    xc = rng.normal(size=300)
    yc = np.exp(0.8 * xc + 0.6 * rng.normal(size=300))
    cases.append(case("continuous_300", np.round(xc, 2), yc, threshold=2.0))
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "rank_fixture.json")
    with open(path, "w") as f:
        json.dump({"generator": "tests/data/eval/make_rank_fixture.py", "scipy": __import__("scipy").__version__,
                   "cases": cases}, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
