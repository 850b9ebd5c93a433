#!/usr/bin/env python3
"""monitor-diagnostics.py — why a monitor does or does not predict the estimator's error, split into its parts.

Usage (the files of `posewatch synth`/`demo`, `posewatch losses` and `posewatch score`):

    posewatch losses --data out/demo/studio --out studio_losses.csv
    scripts/monitor-diagnostics.py --data out/demo/studio --losses studio_losses.csv \
        --scores out/demo/scores_studio.csv [--scores more_scores.csv] [--split test|all] \
        [--loss mpjpe|rec|mask_iou|shape] [--threshold T] [--bootstrap 1000] [--seed 0] [--ema-alpha 0.3] \
        [--json diagnostics.json]

A frame-level correlation mixes several things: whether the monitor tells bad sequences from good ones, whether it
follows the error within a sequence, and whether a few gross failures (a body turned by 180°) carry most of the
loss's variance. This script separates them. Per monitor (one Markdown table row on stdout):

  n (seq)        frames used and the sequences they come from; "left out" = frames of the split not used
  r, rho         frame-level Pearson and Spearman (ties: mid-ranks) of the monitor's score vs the true loss
  per-seq r      Pearson of the per-sequence mean score vs the per-sequence mean loss
  within-seq r   Pearson of (score − its sequence mean) vs (loss − its sequence mean), pooled over all frames
  EMA r          Pearson of a causal exponential moving average of the score (per sequence, in `frame` order:
                 ema_0 = s_0, ema_t = a·s_t + (1 − a)·ema_{t−1}) vs the loss; running-mean r: the same with the
                 mean of frames 0..t. Both see only the past, as an online monitor would.
  AUROC fail     failure = loss > --threshold (Mask IoU: IoU < threshold; default: posewatch evaluate's,
                 MPJPE 150 mm, REC 100 mm, shape 150 mm, Mask IoU 0.5); AUROC turned: positives = the
                 `turned` failure class of dataset.npz's failure_mode ("n/a" without one). Ties count half.
  rej 20 %       % of the mean loss removed by rejecting the 20 % of frames the monitor rates worst (ties at the
                 cut: the expectation over their order, as `posewatch evaluate` does); oracle: the same rejecting
                 by the true loss; rej/oracle: their ratio.
Above the table: the share of the loss variance that is between sequences (one number for the split), and, where
failure_mode exists, each failure class's count, share and mean loss and the share of the loss's variance the
`turned` class carries.

Score and orientation, as `posewatch evaluate`: a monitor's score is its `<m>_pred_<loss>` column where that column
has any finite value, else its `<m>_badness`; both oriented so that higher = worse (a predicted IoU is negated), and
the true loss likewise (Mask IoU as 1 − IoU, also for the rejection percentages), so that a good monitor has a
positive correlation and an AUROC above 0.5 for every loss. A frame is left out of a monitor's statistics when the
monitor is invalid there (`_valid` 0, or no row), has no score (NaN) or the frame has no true loss; the causal
averages skip the frames without a score and carry on.

Split: `test` = the paper's test split as posewatch computes it (samples grouped by seq_id in order of first
appearance, a seq_id < 0 being a group of its own; a group goes to train, validation or test by the number of
samples in the groups before it: < 0.5·N, < 0.6·N, else test); `all` = every sample (the out-of-distribution
split). The sequences are those groups.

Intervals: 95 % percentile bootstrap OVER SEQUENCES — each of --bootstrap resamples draws the split's sequences with
replacement (whole sequences, because frames of one sequence are not independent: resampling frames would make the
intervals too narrow) and recomputes every statistic on it. numpy's default_rng(--seed) draws them, the same
resamples for every monitor, so the output is reproducible and monitors are compared on the same resamples. An
interval is left out ("0.41" alone) when fewer than half of the resamples give a finite value.

Contract: python3 with numpy, nothing else (Debian: /usr/bin/python3 with python3-numpy). Reads
DIR/dataset.npz (seq_id (N,) int, frame (N,) int, optional failure_mode (N,) str), the losses CSV (`index`, one
column per loss, empty = NaN) and score CSVs (`index`, then per monitor `<m>_badness, <m>_valid, <m>_ms,
<m>_pred_...`; columns of several files are joined by `index`; other columns are ignored). Writes the table to
stdout and, with --json, every number (NaN as null) to OUT.json, atomically (temp file + rename). Errors (a missing
file or column, a score shard, a cell that is not a number, an unknown --loss or --split, an out-of-range option)
print one line naming the file or the argument and exit 2.
"""
import argparse
import csv
import json
import math
import os
import sys
import tempfile

# The work is a few million element-wise operations; a multi-threaded BLAS would only compete with whatever else
# the machine runs. The user's own setting wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

try:
    import numpy as np
except ImportError:  # checked again in main() so that the error is one line, not a traceback
    np = None

LOSSES = ("mpjpe", "rec", "mask_iou", "shape")
SPLITS = ("test", "all")
LOSS_COLUMN = {"mpjpe": "mpjpe_mm", "rec": "rec_mm", "mask_iou": "mask_iou", "shape": "shape_mm"}
LOSS_NAME = {"mpjpe": "MPJPE", "rec": "REC", "mask_iou": "Mask IoU", "shape": "Shape"}
LOSS_UNIT = {"mpjpe": "mm", "rec": "mm", "mask_iou": "", "shape": "mm"}
# posewatch evaluate's default failure thresholds (EvaluateOptions::failure_thresholds), so that the AUROC here
# is the one of its tables.
DEFAULT_THRESHOLD = {"mpjpe": 150.0, "rec": 100.0, "mask_iou": 0.5, "shape": 150.0}
FAILURE_CLASSES = ("none", "turned", "left_right_swap", "collapsed_pose", "misplaced_camera")
# posewatch's split fractions (data::SplitOptions defaults): train 0.5, validation 0.1, test the rest.
TRAIN_FRACTION = 0.5
VALIDATION_FRACTION = 0.1
REJECT_FRACTION = 0.2
# Below this share of finite resamples an interval says more about the resampling than about the monitor
# (posewatch's BootstrapOptions::min_finite_fraction).
MIN_FINITE_FRACTION = 0.5
SCHEMA = "posewatch.monitor_diagnostics/1"

# Statistic keys in table order, with their column headings.
STATS = (("r", "r"), ("rho", "rho"), ("per_seq_r", "per-seq r"), ("within_seq_r", "within-seq r"),
         ("ema_r", "EMA r"), ("running_mean_r", "running-mean r"), ("auroc_failure", "AUROC fail"),
         ("auroc_turned", "AUROC turned"), ("reject_pct", "rej 20 %"), ("oracle_pct", "oracle"),
         ("reject_ratio", "rej/oracle"))


class InputError(Exception):
    pass


# ---------------------------------------------------------------------------------------------------------------
# Split and sequences


def sequence_groups(seq_id):
    """Group index per sample, groups numbered in order of first appearance; a seq_id < 0 is a group of its own."""
    seq_id = np.asarray(seq_id, dtype=np.int64)
    group = np.empty(len(seq_id), dtype=np.int64)
    first = {}
    count = 0
    for i, s in enumerate(seq_id.tolist()):
        if s < 0:
            group[i] = count
            count += 1
        elif s in first:
            group[i] = first[s]
        else:
            first[s] = count
            group[i] = count
            count += 1
    return group


def split_mask(seq_id, split):
    """Boolean mask of the samples in `split` ("test" or "all"), exactly posewatch's data::SplitBySequence."""
    n = len(seq_id)
    if split == "all" or n == 0:
        return np.ones(n, dtype=bool)
    group = sequence_groups(seq_id)
    sizes = np.bincount(group)
    # Same expression as posewatch, so that a boundary that falls exactly on a sample falls the same way.
    val_end = (TRAIN_FRACTION + VALIDATION_FRACTION) * float(n)
    assigned = np.concatenate([[0], np.cumsum(sizes)[:-1]])  # samples in the groups before each group
    # A group goes where its first sample's position falls: train, validation, or test from val_end on.
    return (assigned >= val_end)[group]


# ---------------------------------------------------------------------------------------------------------------
# Causal averages


def causal_ema(values, alpha):
    """ema_0 = v_0, ema_t = alpha·v_t + (1 − alpha)·ema_{t−1}: output t depends on values[0..t] only."""
    out = np.empty(len(values), dtype=float)
    acc = 0.0
    for t, v in enumerate(np.asarray(values, dtype=float).tolist()):
        acc = v if t == 0 else alpha * v + (1.0 - alpha) * acc
        out[t] = acc
    return out


def causal_running_mean(values):
    """Mean of values[0..t] at t."""
    v = np.asarray(values, dtype=float)
    return np.cumsum(v) / np.arange(1, len(v) + 1)


def per_sequence_causal(fn, values, group, frame):
    """Applies a causal fn (array in time order -> array) to each sequence in `frame` order; result in row order."""
    values = np.asarray(values, dtype=float)
    group = np.asarray(group)
    frame = np.asarray(frame)
    # Sort by sequence, then frame, then row, so that shuffled rows give the same per-frame values.
    order = np.lexsort((np.arange(len(values)), frame, group))
    out = np.empty(len(values), dtype=float)
    g = group[order]
    bounds = np.flatnonzero(np.r_[True, g[1:] != g[:-1], True]) if len(g) else np.array([0])
    for a, b in zip(bounds[:-1], bounds[1:]):
        idx = order[a:b]
        out[idx] = fn(values[idx])
    return out


# ---------------------------------------------------------------------------------------------------------------
# Weighted statistics. Weights are (R, n) multiplicities: row 0 all ones gives the plain statistic, the other rows
# are bootstrap resamples (a frame's weight = how often its sequence was drawn). One code path for the estimate and
# its resamples, so that an interval is always about the number printed beside it.


def _rows(w):
    return np.atleast_2d(np.asarray(w, dtype=float))


def weighted_pearson(x, y, w):
    """(R,) Pearson of x, y ((n,) or (R, n)) under weights w (R, n); NaN with fewer than 3 frames or a constant."""
    w = _rows(w)
    x = np.broadcast_to(np.asarray(x, dtype=float), w.shape)
    y = np.broadcast_to(np.asarray(y, dtype=float), w.shape)
    sw = w.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        dx = x - ((w * x).sum(axis=1) / sw)[:, None]
        dy = y - ((w * y).sum(axis=1) / sw)[:, None]
        sxx = (w * dx * dx).sum(axis=1)
        syy = (w * dy * dy).sum(axis=1)
        sxy = (w * dx * dy).sum(axis=1)
        r = np.clip(sxy / np.sqrt(sxx * syy), -1.0, 1.0)
    # A constant leaves rounding residue in the centred values, not an exact 0: compare with the values' scale.
    def flat(s, v):
        scale = np.abs(v).max(axis=1) if v.shape[1] else np.zeros(len(s))
        return ~(s > sw * (1e-10 * scale) ** 2)
    r[(sw < 3) | flat(sxx, x) | flat(syy, y)] = np.nan
    return r


def _tie_groups(sorted_values):
    """Start of each run of equal values and the run index of each position."""
    new = np.r_[True, sorted_values[1:] != sorted_values[:-1]] if len(sorted_values) else np.zeros(0, dtype=bool)
    return np.flatnonzero(new), np.cumsum(new) - 1


def weighted_midranks(x, w):
    """(R, n) mid-ranks of x (n,) in the sample where frame i appears w[r, i] times."""
    w = _rows(w)
    x = np.asarray(x, dtype=float)
    order = np.argsort(x, kind="stable")
    starts, run = _tie_groups(x[order])
    ranks = np.empty_like(w)
    if len(x) == 0:
        return ranks
    gw = np.add.reduceat(w[:, order], starts, axis=1)
    before = np.cumsum(gw, axis=1) - gw
    ranks[:, order] = (before + (gw + 1.0) / 2.0)[:, run]
    return ranks


def weighted_spearman(x, y, w):
    w = _rows(w)
    return weighted_pearson(weighted_midranks(x, w), weighted_midranks(y, w), w)


def weighted_auroc(score, positive, w):
    """(R,) AUROC = P(score of a positive > score of a negative) + ½·P(tie) (Mann–Whitney); NaN without both."""
    w = _rows(w)
    score = np.asarray(score, dtype=float)
    pos = np.asarray(positive, dtype=bool)
    if len(score) == 0:
        return np.full(w.shape[0], np.nan)
    order = np.argsort(score, kind="stable")
    starts, _ = _tie_groups(score[order])
    wo = w[:, order]
    wp = np.add.reduceat(wo * pos[order], starts, axis=1)
    wn = np.add.reduceat(wo * ~pos[order], starts, axis=1)
    neg_below = np.cumsum(wn, axis=1) - wn
    u = (wp * (neg_below + 0.5 * wn)).sum(axis=1)
    p, q = wp.sum(axis=1), wn.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        auc = u / (p * q)
    auc[(p == 0) | (q == 0)] = np.nan
    return auc


def auroc(score, positive):
    return float(weighted_auroc(score, positive, np.ones(len(score)))[0])


def weighted_rejection(risk, score, w, fraction=REJECT_FRACTION):
    """(R,) % of the mean risk removed by rejecting the round(fraction·n) frames of highest score.

    Frames tied at the cut are kept in proportion (the expected mean over their order), as posewatch's
    eval::RejectionImprovement; at most n − 1 frames are rejected."""
    w = _rows(w)
    risk = np.asarray(risk, dtype=float)
    score = np.asarray(score, dtype=float)
    if len(risk) == 0:
        return np.full(w.shape[0], np.nan)
    order = np.argsort(-score, kind="stable")
    starts, _ = _tie_groups(score[order])
    wo = w[:, order]
    gw = np.add.reduceat(wo, starts, axis=1)
    gl = np.add.reduceat(wo * risk[order], starts, axis=1)
    sw = w.sum(axis=1)
    cut = np.clip(np.floor(fraction * sw + 0.5), 0, np.maximum(sw - 1, 0))  # llround, not banker's rounding
    kept = np.clip(np.cumsum(gw, axis=1) - cut[:, None], 0, gw)
    with np.errstate(invalid="ignore", divide="ignore"):
        sum_kept = (gl * np.where(gw > 0, kept / np.where(gw > 0, gw, 1), 0)).sum(axis=1)
        before = (w * risk).sum(axis=1) / sw
        after = sum_kept / (sw - cut)
        pct = np.where(before != 0, (before - after) / before * 100.0, np.where(after == before, 0.0, -np.inf))
    pct[sw == 0] = np.nan
    return pct


def weighted_between_share(loss, group, counts):
    """(R,) between-sequence sum of squares / total sum of squares of `loss` (n,) under sequence counts (R, S)."""
    counts = _rows(counts)
    loss = np.asarray(loss, dtype=float)
    s = counts.shape[1]
    size = np.bincount(group, minlength=s).astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.bincount(group, weights=loss, minlength=s) / size
        w = counts[:, group]
        sw = w.sum(axis=1)
        grand = (w * loss).sum(axis=1) / sw
        total = (w * (loss - grand[:, None]) ** 2).sum(axis=1)
        between = (counts * size * (np.nan_to_num(mean) - grand[:, None]) ** 2).sum(axis=1)
        share = between / total
    share[~(total > 0)] = np.nan
    return share


def interval(values, b):
    """(estimate, lo, hi, finite) from row 0 = estimate and rows 1.. = resamples; 95 % percentile interval."""
    est = float(values[0])
    rep = values[1:]
    finite = rep[np.isfinite(rep)]
    lo = hi = float("nan")
    if b > 0 and math.isfinite(est) and finite.size > 0 and finite.size >= MIN_FINITE_FRACTION * b:
        lo, hi = (float(v) for v in np.percentile(finite, [2.5, 97.5]))
    return {"estimate": est, "lo": lo, "hi": hi, "finite_replicates": int(finite.size)}


# ---------------------------------------------------------------------------------------------------------------
# Inputs


def load_dataset(directory):
    if not os.path.isdir(directory):
        raise InputError(f"--data {directory}: no such directory")
    path = os.path.join(directory, "dataset.npz")
    if not os.path.isfile(path):
        raise InputError(f"--data {directory}: no dataset.npz in it (is it a `posewatch synth` split directory?)")
    try:
        with np.load(path, allow_pickle=False) as npz:
            keys = set(npz.files)
            for key in ("seq_id", "frame"):
                if key not in keys:
                    raise InputError(f"{path}: no array '{key}'")
            seq_id = np.asarray(npz["seq_id"]).reshape(-1)
            frame = np.asarray(npz["frame"]).reshape(-1)
            failure = np.asarray(npz["failure_mode"]).reshape(-1) if "failure_mode" in keys else None
    except InputError:
        raise
    except (OSError, ValueError) as e:
        raise InputError(f"{path}: not a readable .npz: {e}")
    n = len(seq_id)
    for key, a in (("seq_id", seq_id), ("frame", frame)):
        if a.dtype.kind not in "iu":
            raise InputError(f"{path}: array '{key}': expected integers, found dtype {a.dtype}")
    if len(frame) != n:
        raise InputError(f"{path}: array 'frame' has {len(frame)} entries, 'seq_id' has {n}")
    if failure is not None:
        if len(failure) != n:
            raise InputError(f"{path}: array 'failure_mode' has {len(failure)} entries, 'seq_id' has {n}")
        if failure.dtype.kind == "S":
            failure = np.array([s.decode("utf-8", "replace").rstrip("\x00") for s in failure.tolist()])
        elif failure.dtype.kind == "U":
            failure = np.array([s.rstrip("\x00") for s in failure.tolist()])
        else:
            raise InputError(f"{path}: array 'failure_mode': expected strings, found dtype {failure.dtype}")
    return {"path": path, "seq_id": seq_id.astype(np.int64), "frame": frame.astype(np.int64), "failure": failure}


def read_table(path, what, n):
    """Reads a posewatch CSV (`what` = its option) and where each dataset index's row is; refuses score shards."""
    try:
        with open(path, encoding="utf-8", newline="") as f:
            first = f.readline()
            if what == "--scores" and first.startswith("#"):
                raise InputError(f"{path}: is one shard of `posewatch score --shard K/N` (its first line is the shard "
                                 "metadata); join the shards with `posewatch merge-scores --out FILE.csv SHARD.csv...` "
                                 "first")
            f.seek(0)
            rows = list(csv.reader(f))
    except FileNotFoundError:
        raise InputError(f"{what} {path}: no such file")
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise InputError(f"{what} {path}: not a readable CSV: {e}")
    if not rows:
        raise InputError(f"{path}: empty file, expected a header line")
    header = [c.strip() for c in rows[0]]
    if "index" not in header:
        raise InputError(f"{path}: no 'index' column (header: {','.join(header)[:80]})")
    k = header.index("index")
    row_of = np.full(n, -1, dtype=np.int64)
    for r, cells in enumerate(rows[1:], start=2):
        if len(cells) != len(header):
            raise InputError(f"{path}: line {r}: {len(cells)} cells, the header has {len(header)}")
        try:
            idx = float(cells[k])
        except ValueError:
            idx = float("nan")
        if not (math.isfinite(idx) and idx == int(idx) and 0 <= idx < n):
            raise InputError(f"{path}: line {r}: column 'index' is '{cells[k]}', expected an integer in [0, {n}) "
                             "(the dataset's sample count)")
        if row_of[int(idx)] >= 0:
            raise InputError(f"{path}: line {r}: index {int(idx)} appears twice")
        row_of[int(idx)] = r - 1
    return {"path": path, "header": header, "rows": rows, "row_of": row_of}


def column(table, name):
    """(n,) float column by dataset index; NaN for an empty cell or a sample without a row."""
    j = table["header"].index(name)
    out = np.full(len(table["row_of"]), np.nan)
    for i, r in enumerate(table["row_of"].tolist()):
        if r < 0:
            continue
        cell = table["rows"][r][j].strip()
        if cell == "":
            continue
        try:
            out[i] = float(cell)
        except ValueError:
            raise InputError(f"{table['path']}: line {r + 1}, column '{name}': '{cell}' is not a number")
    return out


def load_monitors(paths, n, loss):
    """Per monitor: its oriented score (n,), valid (n,) bool, the score's source column and its file."""
    monitors = []
    seen = {}
    for path in paths:
        t = read_table(path, "--scores", n)
        names = [c[: -len("_badness")] for c in t["header"] if c.endswith("_badness") and len(c) > len("_badness")]
        if not names:
            raise InputError(f"{path}: no '<monitor>_badness' column; is this a `posewatch score` CSV?")
        present = t["row_of"] >= 0
        for m in names:
            if m in seen:
                raise InputError(f"{path}: monitor '{m}' is also in {seen[m]} (give each monitor once)")
            seen[m] = path
            source = f"{m}_pred_{LOSS_COLUMN[loss]}"
            score = column(t, source) if source in t["header"] else np.full(n, np.nan)
            # As posewatch's score reader: a prediction column with no finite value means "predicts none".
            if not np.isfinite(score).any():
                source = f"{m}_badness"
                score = column(t, source)
            elif loss == "mask_iou":
                score = -score  # a predicted IoU: higher = better, so negate to rank the worst first
            valid = present.copy()
            if f"{m}_valid" in t["header"]:
                v = column(t, f"{m}_valid")
                valid &= np.isfinite(v) & (v != 0)
            monitors.append({"name": m, "file": path, "source": source, "score": score, "valid": valid})
    return monitors


# ---------------------------------------------------------------------------------------------------------------
# The diagnostics


def bootstrap_counts(num_sequences, b, seed):
    """(1 + b, S): row 0 all ones (the estimate), then b resamples of the S sequences with replacement."""
    rng = np.random.default_rng(seed)
    counts = np.ones((1 + b, num_sequences))
    if b > 0 and num_sequences > 0:
        draws = rng.integers(0, num_sequences, size=(b, num_sequences))
        flat = (draws + num_sequences * np.arange(b)[:, None]).ravel()
        counts[1:] = np.bincount(flat, minlength=b * num_sequences).reshape(b, num_sequences)
    return counts


def diagnose_monitor(m, d, counts, b, alpha):
    """Every statistic of one monitor on the split data d; returns the JSON-ready record."""
    judged = m["valid"] & np.isfinite(m["score"])
    used = judged & np.isfinite(d["truth"])
    invalid = int((~m["valid"]).sum())
    no_score = int((m["valid"] & ~np.isfinite(m["score"])).sum())
    no_loss = int((judged & ~np.isfinite(d["truth"])).sum())
    rec = {"name": m["name"], "file": m["file"], "score_source": m["source"], "n_used": int(used.sum()),
           "left_out": {"total": int((~used).sum()), "invalid": invalid, "no_score": no_score, "no_loss": no_loss}}
    g = d["group"][used]
    rec["sequences_used"] = int(len(np.unique(g)))
    s, t = m["score"][used], d["truth"][used]
    w = counts[:, g]
    stats = {}
    stats["r"] = weighted_pearson(s, t, w)
    stats["rho"] = weighted_spearman(s, t, w)

    seqs, local = np.unique(g, return_inverse=True)
    size = np.bincount(local, minlength=len(seqs)).astype(float)
    seq_s = np.bincount(local, weights=s, minlength=len(seqs)) / np.maximum(size, 1)
    seq_t = np.bincount(local, weights=t, minlength=len(seqs)) / np.maximum(size, 1)
    stats["per_seq_r"] = weighted_pearson(seq_s, seq_t, counts[:, seqs])
    stats["within_seq_r"] = weighted_pearson(s - seq_s[local], t - seq_t[local], w)

    # The causal averages run over every frame with a score (an online smoother sees those whether or not the
    # ground truth exists) and are judged where the loss exists.
    ema = np.full(len(judged), np.nan)
    run = np.full(len(judged), np.nan)
    ema[judged] = per_sequence_causal(lambda v: causal_ema(v, alpha), m["score"][judged], d["group"][judged],
                                      d["frame"][judged])
    run[judged] = per_sequence_causal(causal_running_mean, m["score"][judged], d["group"][judged],
                                      d["frame"][judged])
    stats["ema_r"] = weighted_pearson(ema[used], t, w)
    stats["running_mean_r"] = weighted_pearson(run[used], t, w)

    stats["auroc_failure"] = weighted_auroc(s, d["failed"][used], w)
    if d["failure"] is not None:
        stats["auroc_turned"] = weighted_auroc(s, d["failure"][used] == "turned", w)
    else:
        stats["auroc_turned"] = np.full(w.shape[0], np.nan)
    mine = weighted_rejection(t, s, w)
    oracle = weighted_rejection(t, t, w)
    stats["reject_pct"] = mine
    stats["oracle_pct"] = oracle
    with np.errstate(invalid="ignore", divide="ignore"):
        stats["reject_ratio"] = np.where(oracle != 0, mine / oracle, np.nan)
    rec["stats"] = {k: interval(v, b) for k, v in stats.items()}
    return rec


def diagnose(dataset, losses, monitors, a):
    """Everything the report shows, as one JSON-ready dict."""
    mask = split_mask(dataset["seq_id"], a.split)
    if not mask.any():
        raise InputError(f"--split {a.split}: no sample of {dataset['path']} falls in it")
    loss = losses[mask]
    risk = 1.0 - loss if a.loss == "mask_iou" else loss  # oriented: higher = worse
    if not np.isfinite(loss).any():
        raise InputError(f"--loss {a.loss}: the losses file has no value of '{LOSS_COLUMN[a.loss]}' in the "
                         f"{a.split} split")
    group = sequence_groups(dataset["seq_id"][mask])
    num_seq = int(group.max()) + 1
    with np.errstate(invalid="ignore"):
        failed = loss < a.threshold if a.loss == "mask_iou" else loss > a.threshold
    failure = dataset["failure"][mask] if dataset["failure"] is not None else None
    d = {"truth": risk, "group": group, "frame": dataset["frame"][mask], "failed": failed, "failure": failure}
    counts = bootstrap_counts(num_seq, a.bootstrap, a.seed)

    has = np.isfinite(loss)
    out = {"schema": SCHEMA,
           "options": {"data": dataset["path"], "losses": a.losses, "scores": a.scores, "split": a.split,
                       "loss": a.loss, "threshold": a.threshold, "bootstrap": a.bootstrap, "seed": a.seed,
                       "ema_alpha": a.ema_alpha, "reject_fraction": REJECT_FRACTION,
                       "interval": "95 % percentile bootstrap over sequences"},
           "split": {"samples": int(mask.sum()), "dataset_samples": int(len(mask)), "sequences": num_seq,
                     "with_loss": int(has.sum()), "failures": int(failed.sum())}}
    lv = loss[has]
    grand = lv.mean()
    gh = group[has]
    size = np.bincount(gh, minlength=num_seq).astype(float)
    means = np.bincount(gh, weights=lv, minlength=num_seq) / np.maximum(size, 1)
    total = float(((lv - grand) ** 2).sum())
    between = float((size * (means - grand) ** 2).sum())
    share = interval(weighted_between_share(lv, gh, counts), a.bootstrap)
    out["variance"] = {"total": total / len(lv), "between": between / len(lv), "within": (total - between) / len(lv),
                       "between_share": share}
    if failure is not None:
        classes = [c for c in FAILURE_CLASSES if (failure == c).any()]
        classes += sorted(set(failure.tolist()) - set(FAILURE_CLASSES))
        out["failure_classes"] = []
        for c in classes:
            sel = failure == c
            vals = loss[sel & has]
            out["failure_classes"].append({"class": c, "count": int(sel.sum()), "share": float(sel.mean()),
                                           "mean_loss": float(vals.mean()) if vals.size else float("nan")})
        turned = (failure == "turned")[has]
        without = lv[~turned]
        out["turned"] = {"count": int(turned.sum()),
                         # Its part of the loss's sum of squares about the mean of all frames.
                         "sum_of_squares_share": float(((lv[turned] - grand) ** 2).sum() / total) if total > 0
                         else float("nan"),
                         "variance_with": float(lv.var()),
                         "variance_without": float(without.var()) if without.size else float("nan")}
    else:
        out["failure_classes"] = None
        out["turned"] = None
    out["monitors"] = [diagnose_monitor(dict(m, score=m["score"][mask], valid=m["valid"][mask]), d, counts,
                                        a.bootstrap, a.ema_alpha) for m in monitors]
    return out


# ---------------------------------------------------------------------------------------------------------------
# Output


def fmt(x):
    return f"{x:.2f}" if isinstance(x, float) and math.isfinite(x) else "n/a"


def cell(s):
    if not math.isfinite(s["estimate"]):
        return "n/a"
    if math.isfinite(s["lo"]) and math.isfinite(s["hi"]):
        return f"{s['estimate']:.2f} [{s['lo']:.2f}, {s['hi']:.2f}]"
    return f"{s['estimate']:.2f}"


def report(out):
    o, sp = out["options"], out["split"]
    name, unit = LOSS_NAME[o["loss"]], LOSS_UNIT[o["loss"]]
    u = f" {unit}" if unit else ""
    sq = f" {unit}²" if unit else ""
    op = "<" if o["loss"] == "mask_iou" else ">"
    lines = [f"{o['data']}, split {o['split']}: {sp['samples']} of {sp['dataset_samples']} samples, "
             f"{sp['sequences']} sequences ({sp['with_loss']} with a true {name}); failure = {name} {op} "
             f"{o['threshold']:g}{u} ({sp['failures']} frames)."]
    if o["bootstrap"] > 0:
        lines.append(f"Intervals: 95 % percentile bootstrap over sequences ({o['bootstrap']} resamples of the "
                     f"{sp['sequences']} sequences, seed {o['seed']}): frames of one sequence are not independent.")
    else:
        lines.append("No intervals (--bootstrap 0).")
    v = out["variance"]
    lines.append(f"{name} variance: total {fmt(v['total'])}{sq} = between sequences {fmt(v['between'])} + within "
                 f"{fmt(v['within'])}; between-sequence share {cell(v['between_share'])}.")
    if out["failure_classes"] is not None:
        parts = [f"{c['class']} {c['count']} ({100 * c['share']:.2f} %, mean {fmt(c['mean_loss'])}{u})"
                 for c in out["failure_classes"]]
        lines.append("Failure classes: " + "; ".join(parts) + ".")
        t = out["turned"]
        if t["count"] > 0:
            lines.append(f"turned: {t['count']} frames carry {100 * t['sum_of_squares_share']:.2f} % of the "
                         f"{name} sum of squares; variance {fmt(t['variance_with'])}{sq} with them, "
                         f"{fmt(t['variance_without'])}{sq} without.")
        else:
            lines.append("turned: no such frame in the split.")
    else:
        lines.append("Failure classes: n/a (dataset.npz has no failure_mode).")
    lines.append("")
    heads = [h if k != "ema_r" else f"EMA r (a={o['ema_alpha']:g})" for k, h in STATS]
    lines.append("| Monitor | score | n (seq) | left out | " + " | ".join(heads) + " |")
    lines.append("|---|---|---:|---:|" + "---:|" * len(STATS))
    notes = []
    for m in out["monitors"]:
        src = "pred" if "_pred_" in m["score_source"] else "badness"
        cells = [cell(m["stats"][k]) for k, _ in STATS]
        lines.append(f"| {m['name']} | {src} | {m['n_used']} ({m['sequences_used']}) | {m['left_out']['total']} | "
                     + " | ".join(cells) + " |")
        lo = m["left_out"]
        if lo["total"] > 0:
            notes.append(f"{m['name']}: {lo['total']} left out: {lo['invalid']} invalid, {lo['no_score']} without a "
                         f"score, {lo['no_loss']} without a true loss.")
    if notes:
        lines.append("")
        lines.extend(notes)
    return "\n".join(lines)


def json_ready(x):
    if isinstance(x, dict):
        return {k: json_ready(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_ready(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def write_json_atomically(path, doc):
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".monitor-diagnostics.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(json_ready(doc), f, indent=1, allow_nan=False)
            f.write("\n")
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--data", required=True, metavar="DIR", help="split directory holding dataset.npz")
    p.add_argument("--losses", required=True, metavar="FILE.csv", help="`posewatch losses` CSV")
    p.add_argument("--scores", required=True, action="append", metavar="FILE.csv",
                   help="`posewatch score` CSV (repeatable: columns joined by index)")
    p.add_argument("--split", default="test", help="test (default: the paper's test sequences) or all")
    p.add_argument("--loss", default="mpjpe", help="one of " + ", ".join(LOSSES) + " (default mpjpe)")
    p.add_argument("--threshold", type=float, default=None,
                   help="failure threshold in the loss's units (default: posewatch evaluate's: MPJPE 150 mm, "
                        "REC 100 mm, shape 150 mm, Mask IoU 0.5)")
    p.add_argument("--bootstrap", type=int, default=1000, help="resamples of the sequences (default 1000; 0: none)")
    p.add_argument("--seed", type=int, default=0, help="seed of numpy's default_rng (default 0)")
    p.add_argument("--ema-alpha", type=float, default=0.3, help="EMA weight of the newest frame, (0, 1] (default 0.3)")
    p.add_argument("--json", metavar="OUT.json", help="also write every number as JSON")
    a = p.parse_args(argv)
    try:
        if np is None:
            raise InputError("needs numpy (Debian: python3-numpy); run it with /usr/bin/python3")
        if a.loss not in LOSSES:
            raise InputError(f"--loss: expected one of {', '.join(LOSSES)}, found '{a.loss}'")
        if a.split not in SPLITS:
            raise InputError(f"--split: expected one of {', '.join(SPLITS)}, found '{a.split}'")
        if a.threshold is None:
            a.threshold = DEFAULT_THRESHOLD[a.loss]
        elif not math.isfinite(a.threshold):
            raise InputError(f"--threshold: expected a finite number, found {a.threshold}")
        if a.bootstrap < 0:
            raise InputError(f"--bootstrap: expected >= 0, found {a.bootstrap}")
        if not 0.0 < a.ema_alpha <= 1.0:
            raise InputError(f"--ema-alpha: expected a value in (0, 1], found {a.ema_alpha}")
        if a.json and not os.path.isdir(os.path.dirname(os.path.abspath(a.json))):
            raise InputError(f"--json {a.json}: its directory does not exist")
        dataset = load_dataset(a.data)
        n = len(dataset["seq_id"])
        lt = read_table(a.losses, "--losses", n)
        if LOSS_COLUMN[a.loss] not in lt["header"]:
            raise InputError(f"{a.losses}: no '{LOSS_COLUMN[a.loss]}' column for --loss {a.loss}; is this a "
                             "`posewatch losses` CSV?")
        losses = column(lt, LOSS_COLUMN[a.loss])
        monitors = load_monitors(a.scores, n, a.loss)
        out = diagnose(dataset, losses, monitors, a)
    except InputError as e:
        print(f"monitor-diagnostics: {e}", file=sys.stderr)
        return 2
    print(report(out))
    if a.json:
        write_json_atomically(a.json, out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
