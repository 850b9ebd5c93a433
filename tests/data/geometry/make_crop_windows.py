#!/usr/bin/python3
"""Reference crop windows computed the way GraphCMR/SPIN's utils/imutils.py does it (numpy matrix inverse,
astype(int) truncation, the +1/-1 of `transform`), for tests/geometry. Re-implemented here from the
description in ../../../../shared/reference/graphcmr-conventions.md §2 and the published algorithm.

Run: /usr/bin/python3 tests/data/geometry/make_crop_windows.py  (writes crop_windows.txt next to this file)
Columns: center_x center_y scale crop_size x0 y0 x1 y1 direct_differs
(direct_differs = 1 where trunc(c -/+ h/2) evaluated directly gives a different window).
"""
import os
import numpy as np


def crop_transform(center, scale, res):
    h = 200.0 * scale
    t = np.zeros((3, 3))
    t[0, 0] = float(res) / h
    t[1, 1] = float(res) / h
    t[0, 2] = res * (-float(center[0]) / h + 0.5)
    t[1, 2] = res * (-float(center[1]) / h + 0.5)
    t[2, 2] = 1.0
    return t


def to_original(pt, center, scale, res):
    """GraphCMR's transform(pt, ..., invert=1): 1-based in, 1-based integer out."""
    t = np.linalg.inv(crop_transform(center, scale, res))
    p = np.dot(t, np.array([pt[0] - 1.0, pt[1] - 1.0, 1.0]))
    return p[:2].astype(int) + 1


def window(center, scale, res):
    ul = to_original([1, 1], center, scale, res) - 1
    br = to_original([res + 1, res + 1], center, scale, res) - 1
    return ul, br


def main():
    rng = np.random.default_rng(20240601)
    rows = []
    cases = []
    # Integer centres and two-decimal scales, as many dataset files store them (where rounding bites).
    for _ in range(150):
        cases.append((rng.integers(-50, 1200, 2).astype(float), rng.integers(20, 600) / 100.0,
                      int(rng.choice([224, 256, 64]))))
    # Arbitrary float boxes.
    for _ in range(100):
        cases.append((rng.uniform(-200.0, 1500.0, 2), rng.uniform(0.05, 8.0), 224))
    # Hand-picked exact ties: c - h/2 and c + h/2 integers.
    for c, s in [((100.0, 100.0), 1.0), ((112.0, 112.0), 1.12), ((0.0, 0.0), 0.5), ((300.0, 150.0), 1.5),
                 ((-20.0, 35.0), 0.7)]:
        cases.append((np.array(c), s, 224))
    for c, s, res in cases:
        ul, br = window(c, s, res)
        h = 200.0 * s
        direct_ul = np.trunc(c - h / 2).astype(int)
        direct_br = np.trunc(c + h / 2).astype(int)
        differs = int((direct_ul != ul).any() or (direct_br != br).any())
        rows.append("%.17g %.17g %.17g %d %d %d %d %d %d" % (c[0], c[1], s, res, ul[0], ul[1], br[0], br[1], differs))
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "crop_windows.txt")
    with open(out, "w") as f:
        f.write("# center_x center_y scale crop_size x0 y0 x1 y1 direct_differs  (make_crop_windows.py)\n")
        f.write("\n".join(rows) + "\n")
    print("wrote %d windows (%d where the direct formula differs) to %s" %
          (len(rows), sum(int(r.split()[-1]) for r in rows), out))


if __name__ == "__main__":
    main()
