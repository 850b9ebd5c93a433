#!/usr/bin/python3
"""Cross-checks `posewatch body forward` against an independent numpy implementation of SMPL's linear blend
skinning (graphcmr-conventions.md section 4), on any SMPL-layout .npz (the built-in model by default).

    tools/check_body_forward.py build/bin/posewatch            # exports the built-in model, checks 8 random poses
    tools/check_body_forward.py build/bin/posewatch SMPL.npz   # the same on a user's model

Needs numpy only. Exit status 0 when the largest vertex difference is below 1e-4 m.
"""
import subprocess
import sys
import tempfile
import os

import numpy as np


def rodrigues(aa):
    theta = np.linalg.norm(aa)
    if theta < 1e-12:
        return np.eye(3)
    k = aa / theta
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * K @ K


def lbs(m, pose, betas):
    V = m["v_template"].shape[0]
    v_shaped = m["v_template"] + m["shapedirs"][:, :, : len(betas)] @ betas
    J = m["J_regressor"] @ v_shaped
    R = np.stack([rodrigues(pose[3 * k: 3 * k + 3]) for k in range(24)])
    feature = (R[1:] - np.eye(3)).reshape(-1)
    v_posed = v_shaped + m["posedirs"] @ feature if "posedirs" in m else v_shaped
    parents = m["kintree_table"][0].astype(np.int64)
    G = np.zeros((24, 4, 4))
    for k in range(24):
        local = np.eye(4)
        local[:3, :3] = R[k]
        p = parents[k]
        if k == 0 or p in (-1, 4294967295):
            local[:3, 3] = J[k]
            G[k] = local
        else:
            local[:3, 3] = J[k] - J[p]
            G[k] = G[p] @ local
    A = G.copy()
    for k in range(24):
        A[k, :3, 3] = G[k, :3, 3] - G[k, :3, :3] @ J[k]
    T = np.einsum("vk,kij->vij", m["weights"], A)
    v = np.einsum("vij,vj->vi", T[:, :3, :3], v_posed) + T[:, :3, 3]
    return v, G[:, :3, 3]


def main():
    cli = sys.argv[1]
    with tempfile.TemporaryDirectory() as tmp:
        model_path = sys.argv[2] if len(sys.argv) > 2 else os.path.join(tmp, "builtin.npz")
        if len(sys.argv) <= 2:
            subprocess.run([cli, "body", "export-builtin", "--out", model_path], check=True, stdout=subprocess.DEVNULL)
        m = {k: np.asarray(v, dtype=np.float64) if v.dtype.kind in "fiu" else v for k, v in np.load(model_path).items()}
        rng = np.random.default_rng(3)
        n = 8
        pose = rng.uniform(-0.6, 0.6, size=(n, 72))
        betas = rng.normal(size=(n, min(10, m["shapedirs"].shape[2])))
        params = os.path.join(tmp, "params.npz")
        out = os.path.join(tmp, "out.npz")
        np.savez(params, pose=pose, betas=betas)
        subprocess.run([cli, "body", "forward", "--model", model_path, "--params", params, "--out", out], check=True,
                       stdout=subprocess.DEVNULL)
        got = np.load(out)
        worst_v = worst_j = 0.0
        for i in range(n):
            v, j = lbs(m, pose[i], betas[i])
            worst_v = max(worst_v, np.abs(got["vertices"][i] - v).max())
            worst_j = max(worst_j, np.abs(got["joints"][i] - j).max())
        print(f"{model_path}: max |vertex difference| {worst_v:.2e} m, max |joint difference| {worst_j:.2e} m over {n} poses")
        return 0 if worst_v < 1e-4 and worst_j < 1e-4 else 1


if __name__ == "__main__":
    sys.exit(main())
