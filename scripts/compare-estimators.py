#!/usr/bin/env python3
"""compare-estimators.py — which training recipe gives the more accurate network, over runs and over sequences.

Usage (README "Mixed precision", the demo's schedule): every network predicts the same evaluation split (the same
`synth` flags, only --estimator changes), its true losses from `posewatch losses`, then

    posewatch synth --domain studio --sequences 150 --frames 4 --seed 1 --estimator A1.pt --out eval/A1
    posewatch losses --data eval/A1 --out eval/A1.csv
    ...
    /usr/bin/python3 scripts/compare-estimators.py --run A@1=eval/A1:eval/A1.csv --run A@2=eval/A2:eval/A2.csv \\
        --run B@1=eval/B1:eval/B1.csv --run B@2=eval/B2:eval/B2.csv [--bootstrap 1000] [--seed 0]

Each --run is RECIPE[@KEY]=SPLIT_DIR:LOSSES_CSV; several runs of one recipe are networks trained with different
seeds (or anything else the recipe leaves free). KEY (the training seed, say) pairs runs across recipes: a seed
that is hard for one recipe is often hard for the others, and pairing takes that out of the difference. Prints
markdown:
  - per run: N, sequences, median MPJPE with a 95 % percentile bootstrap interval over sequences (frames of one
    sequence are not independent; `seq_id` of SPLIT_DIR/dataset.npz), mean;
  - per recipe: the mean of its runs' medians, the spread between runs (standard deviation, range), and an interval
    that resamples both the runs (within the recipe) and the sequences — on a short schedule one run's float
    rounding moves the median by many mm, so the runs' spread, not the split's, is usually the wider part;
  - per recipe after the first: its mean median minus the first recipe's, with the same two-level interval (the
    sequences resampled once for both: every run saw the same frames); when both recipes have one run for each of
    the same KEYs, the difference is paired: the mean over keys of the two runs' difference, the keys resampled
    together.

Why the same frames: a recipe judged on each run's own held-out renders mixes the recipe with the difficulty of
the renders its seed drew (one seed's 500 held-out renders read ~20 mm harder than another's for every network);
so every run must have predicted the same split, checked on `imgname` and `seq_id`.

Contract: numpy only (Debian's /usr/bin/python3). A sample without an MPJPE (empty cell: no prediction) is left
out of its run. Errors (a malformed --run, a missing file or column, runs on different frames, a recipe without
runs) print one line naming the argument and exit 2.
"""
import argparse
import csv
import math
import os
import sys


class InputError(Exception):
    pass


def parse_run(text):
    head, sep, rest = text.partition("=")
    split, sep2, losses = rest.rpartition(":")
    recipe, at, key = head.partition("@")
    if not sep or not sep2 or not recipe or not split or not losses or (at and not key):
        raise InputError(f"--run '{text}': expected RECIPE[@KEY]=SPLIT_DIR:LOSSES_CSV")
    return recipe, key, split, losses


def read_run(recipe, key, split, losses):
    import numpy as np
    ds_path = os.path.join(split, "dataset.npz")
    if not os.path.isfile(ds_path):
        raise InputError(f"--run {recipe}={split}:{losses}: {ds_path}: no such file")
    ds = np.load(ds_path)
    if "seq_id" not in ds.files:
        raise InputError(f"--run {recipe}={split}:{losses}: {ds_path}: expected a 'seq_id' array")
    seq = np.asarray(ds["seq_id"]).astype(np.int64)
    names = np.asarray(ds["imgname"]).astype(str) if "imgname" in ds.files else None
    if not os.path.isfile(losses):
        raise InputError(f"--run {recipe}={split}:{losses}: {losses}: no such file")
    with open(losses, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows or "index" not in rows[0] or "mpjpe_mm" not in rows[0]:
        raise InputError(f"--run {recipe}={split}:{losses}: {losses}: expected the columns 'index' and 'mpjpe_mm' "
                         "(`posewatch losses`)")
    mpjpe = np.full(len(seq), np.nan)
    for r in rows:
        i = int(r["index"])
        if not 0 <= i < len(seq):
            raise InputError(f"--run {recipe}={split}:{losses}: {losses}: index {i} outside the split's {len(seq)} "
                             "samples")
        if r["mpjpe_mm"] != "":
            mpjpe[i] = float(r["mpjpe_mm"])
    return {"recipe": recipe, "key": key, "name": os.path.basename(os.path.normpath(split)), "seq": seq,
            "imgname": names, "mpjpe": mpjpe}


class RunMedian:
    """The median of one run's MPJPE over a resample of the sequences given as integer weights per sequence."""

    def __init__(self, mpjpe, seq_index):
        import numpy as np
        ok = ~np.isnan(mpjpe)
        order = np.argsort(mpjpe[ok], kind="stable")
        self.sorted = mpjpe[ok][order]
        self.seq_of_sorted = seq_index[ok][order]

    def __call__(self, seq_weights):
        import numpy as np
        w = seq_weights[self.seq_of_sorted]
        m = int(w.sum())
        if m == 0:
            return float("nan")
        cum = np.cumsum(w)
        # The median of the expanded sample (each frame repeated by its sequence's weight), numpy's definition.
        lo = self.sorted[np.searchsorted(cum, (m - 1) // 2, side="right")]
        hi = self.sorted[np.searchsorted(cum, m // 2, side="right")]
        return 0.5 * (lo + hi)


def interval(draws):
    import numpy as np
    d = np.asarray(draws, dtype=float)
    d = d[np.isfinite(d)]
    if len(d) == 0:
        return float("nan"), float("nan")
    return float(np.percentile(d, 2.5)), float(np.percentile(d, 97.5))


def paired_runs(runs, first, other):
    """[(index in first, index in other)] by KEY when both recipes have exactly one run per key, the same keys;
    else None (the difference is then unpaired)."""
    a = {runs[i]["key"]: i for i in first}
    o = {runs[i]["key"]: i for i in other}
    if "" in a or "" in o or len(a) != len(first) or len(o) != len(other) or set(a) != set(o):
        return None
    return [(a[k], o[k]) for k in sorted(a)]


def compare(runs, b, seed):
    import numpy as np
    first = runs[0]
    for r in runs[1:]:
        same = len(r["seq"]) == len(first["seq"]) and np.array_equal(r["seq"], first["seq"])
        if same and r["imgname"] is not None and first["imgname"] is not None:
            same = np.array_equal(r["imgname"], first["imgname"])
        if not same:
            raise InputError(f"--run {r['recipe']}={r['name']}: expected the same frames as {first['recipe']}="
                             f"{first['name']} (imgname and seq_id of dataset.npz), found a different split")
    uniq, seq_index = np.unique(first["seq"], return_inverse=True)
    S = len(uniq)
    medians = [RunMedian(r["mpjpe"], seq_index) for r in runs]
    ones = np.ones(S, dtype=np.int64)
    recipes = []
    for r in runs:
        if r["recipe"] not in recipes:
            recipes.append(r["recipe"])
    members = {k: [i for i, r in enumerate(runs) if r["recipe"] == k] for k in recipes}

    pairs = {k: paired_runs(runs, members[recipes[0]], members[k]) for k in recipes[1:]}

    rng = np.random.default_rng(seed)
    run_draws = [[] for _ in runs]
    recipe_draws = {k: [] for k in recipes}
    diff_draws = {k: [] for k in recipes[1:]}
    for _ in range(b):
        w = np.bincount(rng.integers(0, S, S), minlength=S)
        values = [m(w) for m in medians]
        for i, v in enumerate(values):
            run_draws[i].append(v)
        for k in recipes:
            pick = rng.choice(members[k], len(members[k]))
            recipe_draws[k].append(float(np.mean([values[i] for i in pick])))
        for k in recipes[1:]:
            if pairs[k] is None:
                diff_draws[k].append(recipe_draws[k][-1] - recipe_draws[recipes[0]][-1])
            else:
                pick = rng.integers(0, len(pairs[k]), len(pairs[k]))
                diff_draws[k].append(float(np.mean([values[pairs[k][j][1]] - values[pairs[k][j][0]] for j in pick])))

    out = []
    out.append(f"{len(runs)} runs, {len(recipes)} recipes; the same {len(first['seq'])} frames of {S} sequences; "
               f"95 % percentile intervals, {b} bootstrap replicates over sequences (and runs), seed {seed}")
    out.append("")
    out.append("| recipe | run | N | MPJPE median (mm) [95 % over sequences] | mean (mm) |")
    out.append("|---|---|---:|---|---:|")
    point = []
    for i, r in enumerate(runs):
        p = medians[i](ones)
        point.append(p)
        lo, hi = interval(run_draws[i])
        n = int(np.sum(~np.isnan(r["mpjpe"])))
        label = r["name"] + (f" ({r['key']})" if r["key"] else "")
        out.append(f"| {r['recipe']} | {label} | {n} | {p:.1f} [{lo:.1f}, {hi:.1f}] | "
                   f"{np.nanmean(r['mpjpe']):.1f} |")
    out.append("")
    out.append("| recipe | runs | mean of the runs' medians (mm) [95 % over runs and sequences] | between runs: sd, "
               "range (mm) | − " + recipes[0] + " (mm) [95 %] |")
    out.append("|---|---:|---|---|---|")
    for k in recipes:
        vals = [point[i] for i in members[k]]
        mean = float(np.mean(vals))
        sd = float(np.std(vals, ddof=1)) if len(vals) > 1 else float("nan")
        lo, hi = interval(recipe_draws[k])
        if k == recipes[0]:
            diff = "—"
        else:
            if pairs[k] is None:
                d = mean - float(np.mean([point[i] for i in members[recipes[0]]]))
                how = ""
            else:
                d = float(np.mean([point[j] - point[i] for i, j in pairs[k]]))
                how = f", paired by {len(pairs[k])} keys"
            dlo, dhi = interval(diff_draws[k])
            diff = f"{d:+.1f} [{dlo:+.1f}, {dhi:+.1f}]{how}"
        sd_text = "—" if math.isnan(sd) else f"{sd:.1f}"
        out.append(f"| {k} | {len(vals)} | {mean:.1f} [{lo:.1f}, {hi:.1f}] | {sd_text}, {min(vals):.1f}–{max(vals):.1f} "
                   f"| {diff} |")
    return "\n".join(out)


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run", action="append", default=[], help="RECIPE[@KEY]=SPLIT_DIR:LOSSES_CSV (repeatable)")
    ap.add_argument("--bootstrap", type=int, default=1000, help="bootstrap replicates (default 1000)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the resampling (default 0)")
    a = ap.parse_args(argv)
    try:
        if not a.run:
            raise InputError("--run: expected at least one RECIPE[@KEY]=SPLIT_DIR:LOSSES_CSV")
        if a.bootstrap < 1:
            raise InputError(f"--bootstrap: expected at least 1, found {a.bootstrap}")
        runs = [read_run(*parse_run(t)) for t in a.run]
        print(compare(runs, a.bootstrap, a.seed))
    except InputError as e:
        print(f"compare-estimators.py: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
