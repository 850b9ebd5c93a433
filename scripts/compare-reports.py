#!/usr/bin/env python3
"""compare-reports.py — one loss's monitor correlations across several evaluation reports, side by side.

Usage (README "Results": each monitor's MPJPE correlation on sim-graphcmr and on posewatch-hmr):

    scripts/compare-reports.py sim-graphcmr=out/demo-sim/report/results.json \
                               posewatch-hmr=out/demo/report/results.json [--loss mpjpe] [--stat pearson]

Each argument is LABEL=PATH to the results.json that `posewatch evaluate` (and so `posewatch demo`) writes. The
output is a Markdown table: one row per monitor, one column per (dataset, label), each cell the statistic's
estimate with its bootstrap 95 % interval as evaluate computed it ("0.21 [0.14, 0.29]"); "—" where a report has
no such monitor or dataset, "n/a" where the statistic was undefined. Nothing is recomputed: the numbers are those
of the reports. Rows follow the first report's monitor order; monitors only in later reports come after.

Contract: stdlib only (runs with any python3). Errors (a missing file, a file that is not a posewatch results
file, an unknown loss or statistic, a malformed LABEL=PATH) print one line naming the argument and exit 2.
"""
import argparse
import json
import math
import sys

SCHEMA = "posewatch.eval.results/1"
LOSSES = ("mpjpe", "rec", "mask_iou", "shape")
STATS = ("pearson", "spearman", "kendall")
# Display names as evaluate's tables print them.
NAMES = {"feature": "FeatureM", "canny": "CannyM", "time": "TimeM", "seg": "SegIoU (MRcnnM)", "atom": "ATOM",
         "atom_noaug": "ATOM noAug", "atom_nomask": "ATOM noMask", "atom_nojoint": "ATOM noJoint"}


class InputError(Exception):
    pass


def load(arg):
    if "=" not in arg:
        raise InputError(f"{arg}: expected LABEL=PATH (e.g. posewatch-hmr=out/demo/report/results.json)")
    label, path = arg.split("=", 1)
    if not label or not path:
        raise InputError(f"{arg}: expected LABEL=PATH with a non-empty label and path")
    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file (argument '{arg}')")
    except (OSError, ValueError) as e:
        raise InputError(f"{path}: not readable JSON: {e}")
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        found = doc.get("schema") if isinstance(doc, dict) else type(doc).__name__
        raise InputError(f"{path}: field 'schema': expected '{SCHEMA}', found {found!r}")
    if not isinstance(doc.get("datasets"), list):
        raise InputError(f"{path}: field 'datasets': expected a list")
    return label, doc


def cell(monitor, loss, stat):
    s = monitor.get("losses", {}).get(loss, {}).get(stat)
    if not isinstance(s, dict):
        return "n/a"
    est, lo, hi = s.get("estimate"), s.get("lo"), s.get("hi")
    if not isinstance(est, (int, float)) or not math.isfinite(est):
        return "n/a"
    if all(isinstance(v, (int, float)) and math.isfinite(v) for v in (lo, hi)):
        return f"{est:.2f} [{lo:.2f}, {hi:.2f}]"
    return f"{est:.2f}"


def table(reports, loss, stat):
    datasets = []
    for _, doc in reports:
        for d in doc["datasets"]:
            if d.get("name") not in datasets:
                datasets.append(d.get("name"))
    monitors = []
    for _, doc in reports:
        for d in doc["datasets"]:
            for m in d.get("monitors", []):
                if m.get("name") not in monitors:
                    monitors.append(m.get("name"))
    header = "| Monitor | " + " | ".join(f"{d}: {label}" for d in datasets for label, _ in reports) + " |"
    lines = [header, "|---|" + "---:|" * (len(datasets) * len(reports))]
    for name in monitors:
        row = []
        for d in datasets:
            for _, doc in reports:
                ds = next((x for x in doc["datasets"] if x.get("name") == d), None)
                m = next((x for x in ds.get("monitors", []) if x.get("name") == name), None) if ds else None
                row.append(cell(m, loss, stat) if m else "—")
        lines.append(f"| {NAMES.get(name, name)} | " + " | ".join(row) + " |")
    return "\n".join(lines)


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("reports", nargs="+", metavar="LABEL=PATH", help="results.json of posewatch evaluate")
    p.add_argument("--loss", default="mpjpe", help="one of " + ", ".join(LOSSES) + " (default mpjpe)")
    p.add_argument("--stat", default="pearson", help="one of " + ", ".join(STATS) + " (default pearson)")
    a = p.parse_args(argv)
    try:
        if a.loss not in LOSSES:
            raise InputError(f"--loss: expected one of {', '.join(LOSSES)}, found '{a.loss}'")
        if a.stat not in STATS:
            raise InputError(f"--stat: expected one of {', '.join(STATS)}, found '{a.stat}'")
        reports = [load(r) for r in a.reports]
    except InputError as e:
        print(f"compare-reports: {e}", file=sys.stderr)
        return 2
    print(table(reports, a.loss, a.stat))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
