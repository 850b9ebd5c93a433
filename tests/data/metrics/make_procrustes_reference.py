#!/usr/bin/python3
"""Reference similarity-Procrustes alignments and joint errors, computed independently in numpy/scipy from the
definition in graphcmr-conventions.md §5, for tests/metrics and tests/geometry.

Run: /usr/bin/python3 tests/data/metrics/make_procrustes_reference.py  (writes procrustes_reference.txt here)
Format: first line "cases K"; then per case: "n N", N lines of P (x y z), N lines of G, "scale s",
3 lines of R, "t tx ty tz", "rec_mm v", "mpjpe_mm v". Values are %.17g.
"""
import os
import numpy as np
from scipy.spatial.transform import Rotation


def similarity_procrustes(P, G):
    """P, G: (N,3). Returns scale, R, t with G ~ scale * R @ p + t (conventions §5)."""
    X = P.T
    Y = G.T
    mu_x = X.mean(axis=1, keepdims=True)
    mu_y = Y.mean(axis=1, keepdims=True)
    X0 = X - mu_x
    Y0 = Y - mu_y
    var_x = np.sum(X0 ** 2)
    K = X0 @ Y0.T
    U, _, Vh = np.linalg.svd(K)
    V = Vh.T
    Z = np.eye(3)
    Z[-1, -1] *= np.sign(np.linalg.det(U @ V.T))
    R = V @ Z @ U.T
    scale = np.trace(R @ K) / var_x
    t = mu_y - scale * (R @ mu_x)
    return scale, R, t.ravel()


def main():
    rng = np.random.default_rng(7)
    cases = []
    for k in range(6):
        n = 14
        G = rng.normal(0.0, 0.25, (n, 3))
        if k == 0:  # exact similarity copy: REC must vanish
            Rt = Rotation.random(random_state=3).as_matrix()
            P = (G - 0.1) @ Rt.T * 0.8 + np.array([0.3, -0.2, 1.5])
        elif k == 1:  # mirrored copy: the best orthogonal map is a reflection; det(R) must stay +1
            P = G * np.array([-1.0, 1.0, 1.0]) + rng.normal(0.0, 0.01, (n, 3))
        elif k == 2:  # few points
            n = 4
            G = G[:n]
            P = G @ Rotation.random(random_state=5).as_matrix().T + rng.normal(0.0, 0.05, (n, 3))
        else:  # noisy predictions
            Rt = Rotation.random(random_state=10 + k).as_matrix()
            P = G @ Rt.T * rng.uniform(0.7, 1.3) + rng.normal(0.0, 0.05, (n, 3)) + rng.normal(0.0, 0.3, 3)
        scale, R, t = similarity_procrustes(P, G)
        aligned = scale * P @ R.T + t
        rec_mm = 1000.0 * np.linalg.norm(aligned - G, axis=1).mean()
        mpjpe_mm = 1000.0 * np.linalg.norm(P - G, axis=1).mean()
        cases.append((P, G, scale, R, t, rec_mm, mpjpe_mm))
    fmt = lambda v: " ".join("%.17g" % x for x in v)
    lines = ["cases %d" % len(cases)]
    for P, G, scale, R, t, rec_mm, mpjpe_mm in cases:
        lines.append("n %d" % len(P))
        lines += [fmt(r) for r in P]
        lines += [fmt(r) for r in G]
        lines.append("scale %.17g" % scale)
        lines += [fmt(r) for r in R]
        lines.append("t " + fmt(t))
        lines.append("rec_mm %.17g" % rec_mm)
        lines.append("mpjpe_mm %.17g" % mpjpe_mm)
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "procrustes_reference.txt")
    with open(out, "w") as f:
        f.write("\n".join(lines) + "\n")
    print("wrote %d cases to %s" % (len(cases), out))


if __name__ == "__main__":
    main()
