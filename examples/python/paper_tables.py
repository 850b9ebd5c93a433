#!/usr/bin/env python3
"""Tables I-III of the paper from Python: true losses, monitor scores, evaluation, report.

    PYTHONPATH=build/python /usr/bin/python3 examples/python/paper_tables.py \
        --data out/demo/studio --data out/demo/street --out out/py_report [--seg] [--atom atom.pt]

The same numbers as `posewatch losses` / `score` / `evaluate` (the bindings call the same C++): per dataset
the true losses (`Dataset.losses`) and the monitors' outputs (`posewatch.score`), then `posewatch.evaluate`
writes results.json, tables.md and index.html into --out and returns the tables as dicts of numpy arrays.
`--seg` adds SegIoU with the split's ground-truth masks as the "segmenter" (an upper bound, not Mask R-CNN);
`--atom FILE` adds ATOM (LibTorch builds).
"""
import argparse
import os

import numpy as np

import posewatch


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", action="append", required=True, help="split directory or posewatch.json (repeat)")
    ap.add_argument("--out", required=True, help="report folder")
    ap.add_argument("--seg", action="store_true", help="add SegIoU with the split's GT masks")
    ap.add_argument("--atom", help="an ATOM model file (LibTorch builds)")
    ap.add_argument("--bootstrap", type=int, default=1000)
    args = ap.parse_args()

    monitors = ["feature", "canny", "time"] + (["seg"] if args.seg else [])
    scores = []
    for path in args.data:
        ds = posewatch.Dataset.open(path)
        losses = ds.losses()
        print(f"{ds.name}: {len(ds)} samples, mean MPJPE {np.nanmean(losses['mpjpe_mm']):.1f} mm, "
              f"mean Mask IoU {np.nanmean(losses['mask_iou']):.3f}")
        table = posewatch.score(ds, monitors=monitors, atom=args.atom,
                                seg_masks=os.path.join(path, "masks") if args.seg else None)
        for line in table.invalid_summary():
            print("  " + line)
        scores.append(table)
    result = posewatch.evaluate(args.data, scores, out=args.out, bootstrap=args.bootstrap)
    print()
    print(result["brief_markdown"])
    t1 = result["tables"]["table1"]
    print("Table I as arrays:")
    for column in t1["columns"]:
        cells = ", ".join(f"{row} {value:+.2f}" for row, value in zip(t1["rows"], t1["values"][column]))
        print(f"  {column}: {cells}")
    print(f"report: {result['report']}")


if __name__ == "__main__":
    main()
