#!/usr/bin/env python3
"""rejection-outcome.py — what calibrated reject rules did on a split they never saw.

Usage (README "Calibrated rejection on posewatch-hmr"):

    posewatch calibrate --data CAL --scores CAL.csv --monitor probe --failure 'mpjpe_mm>150' --epsilon 0.2 \\
        --split all --out rules.json
    posewatch score --data TEST --monitors canny --atom probe=probe.pt --reject rules.json --out scored.csv
    posewatch losses --data TEST --out losses.csv
    /usr/bin/python3 scripts/rejection-outcome.py --data TEST --losses losses.csv --scores scored.csv \\
        --failure 'mpjpe_mm>150' [--bootstrap 1000] [--seed 0]

Reads the `decision` column that `score --reject` writes (accept / reject / no_threshold) and the true losses,
and prints one line: the outputs, the failures, the share of good outputs kept (accepted), the share of failures
that passed (accepted although failing: what the guarantee bounds), and the share rejected — each with a 95 %
percentile bootstrap interval over sequences (frames of one sequence are not independent; `seq_id` of
DIR/dataset.npz). A sample without the loss is left out; `no_threshold` counts as accepted (nothing stopped it).

Contract: numpy only (Debian's /usr/bin/python3). Errors (a missing file or column, a malformed --failure, a
scores file without decisions) print one line naming the argument and exit 2.
"""
import argparse
import csv
import math
import os
import re
import sys


class InputError(Exception):
    pass


def parse_failure(text):
    m = re.fullmatch(r"\s*(mask_iou|mpjpe_mm|rec_mm|shape_mm)\s*([<>])\s*([-+0-9.eE]+)\s*", text)
    if not m:
        raise InputError(f"--failure '{text}': expected LOSS>T or LOSS<T with LOSS one of mask_iou, mpjpe_mm, "
                         "rec_mm, shape_mm")
    return m.group(1), m.group(2), float(m.group(3))


def read_csv(path, what):
    if not os.path.isfile(path):
        raise InputError(f"{what} {path}: no such file")
    with open(path, newline="") as f:
        first = f.readline()
        if first.startswith("#"):
            raise InputError(f"{what} {path}: a score shard (join the shards with `posewatch merge-scores`)")
        f.seek(0)
        rows = list(csv.DictReader(f))
    if not rows or "index" not in rows[0]:
        raise InputError(f"{what} {path}: expected a CSV with an 'index' column")
    return {int(r["index"]): r for r in rows}


def outcome(accepted, failing, groups, b, seed):
    """Shares over frames, with intervals from resampling whole sequences."""
    import numpy as np
    accepted = np.asarray(accepted, dtype=float)
    failing = np.asarray(failing, dtype=float)
    good = 1.0 - failing

    def stats(w):
        kept = np.sum(w * good * accepted) / max(np.sum(w * good), 1e-12)
        passed = np.sum(w * failing * accepted) / np.sum(w * failing) if np.sum(w * failing) > 0 else float("nan")
        rejected = 1.0 - np.sum(w * accepted) / np.sum(w)
        return np.array([kept, passed, rejected])

    point = stats(np.ones_like(accepted))
    uniq, inverse = np.unique(groups, return_inverse=True)
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(b):
        counts = np.bincount(rng.integers(0, len(uniq), len(uniq)), minlength=len(uniq))
        draws.append(stats(counts[inverse].astype(float)))
    draws = np.array(draws)
    lo = np.nanpercentile(draws, 2.5, axis=0)
    hi = np.nanpercentile(draws, 97.5, axis=0)
    return point, lo, hi, len(uniq)


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--losses", required=True)
    ap.add_argument("--scores", required=True)
    ap.add_argument("--failure", default="mpjpe_mm>150")
    ap.add_argument("--bootstrap", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    try:
        import numpy as np
    except ImportError:
        raise InputError("rejection-outcome.py needs numpy: run it with /usr/bin/python3 (Debian's python3-numpy)")
    loss, op, threshold = parse_failure(a.failure)
    npz = os.path.join(a.data, "dataset.npz")
    if not os.path.isfile(npz):
        raise InputError(f"--data {a.data}: no dataset.npz")
    seq = np.load(npz)["seq_id"].astype(np.int64)
    losses = read_csv(a.losses, "--losses")
    scores = read_csv(a.scores, "--scores")
    first = next(iter(scores.values()))
    if "decision" not in first:
        raise InputError(f"--scores {a.scores}: no 'decision' column (score it with --reject RULES.json)")
    if loss not in next(iter(losses.values())):
        raise InputError(f"--losses {a.losses}: no '{loss}' column")
    accepted, failing, groups = [], [], []
    for i, row in sorted(scores.items()):
        cell = losses.get(i, {}).get(loss, "")
        if cell == "" or i >= len(seq):
            continue
        v = float(cell)
        if math.isnan(v):
            continue
        accepted.append(row["decision"] != "reject")
        failing.append(v > threshold if op == ">" else v < threshold)
        groups.append(seq[i] if seq[i] >= 0 else -1 - i)
    if not accepted:
        raise InputError(f"--losses {a.losses}: no sample with a {loss}")
    point, lo, hi, nseq = outcome(accepted, failing, np.array(groups), a.bootstrap, a.seed)
    f = int(sum(failing))
    print(f"{len(accepted)} outputs ({nseq} sequences), {f} failures ({a.failure}); "
          f"good kept {point[0]:.3f} [{lo[0]:.3f}, {hi[0]:.3f}], "
          f"failures passed {point[1]:.3f} [{lo[1]:.3f}, {hi[1]:.3f}], "
          f"rejected {point[2]:.3f} [{lo[2]:.3f}, {hi[2]:.3f}] (95 % bootstrap over sequences)")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main(sys.argv[1:]))
    except InputError as e:
        print(f"rejection-outcome.py: {e}", file=sys.stderr)
        sys.exit(2)
