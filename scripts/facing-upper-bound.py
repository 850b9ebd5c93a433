#!/usr/bin/env python3
"""facing-upper-bound.py — how much of the estimator's error a facing-direction check could see, from the image.

Usage (splits of `posewatch synth --estimator`; needs Debian's python3-torch and python3-opencv, which
`POSEWATCH_DEPS_ANALYSIS=1 scripts/install-deps.sh` installs):

    scripts/facing-upper-bound.py --train out/m24/labels1 ... out/m24/street1 ... \
        --eval studio=out/m24/studio --eval street=out/m24/street --out-dir out/facing [--epochs 6] [--size 64]
    scripts/monitor-diagnostics.py --data out/m24/studio --losses ... --scores out/facing/studio_facing.csv
    scripts/monitor-diagnostics.py --data out/m24/street --split all --losses ... --scores out/facing/street_facing.csv

The dominant failure of posewatch-hmr is a body turned by ~180° about its vertical axis. This script measures what
an image-based monitor can hope to learn of it: it trains a small CNN (four conv blocks, --width channels) to classify the person's facing direction
(its yaw in the camera's ground plane, 8 bins of 45°) from the rendered crop, with ground-truth labels from each
training split's SMPL pose (every sample of the --train splits; their seeds and background frames are not those
of the --eval splits), and writes, per --eval split, a `posewatch score`-style CSV with two monitors:

  facing_cnn     badness = the angle (degrees, 0..180) between the classifier's facing (the circular mean of its
                 bin probabilities) and the facing of the estimator's predicted global orientation
  facing_oracle  badness = the same angle against the true facing: what a perfect facing classifier would give,
                 the upper bound of the cue itself

Facing = R_0 · (0, 0, 1) (the body's forward axis in the camera frame: x right, y down, z forward), its yaw
atan2(x, z). The crop is GraphCMR's window (side 200·scale around the box centre) resampled to --size px.
Also prints the classifier's accuracy (bin, and toward / away from the camera) on every --eval split.
"""

import argparse
import csv
import math
import os
import sys
import time

import cv2
import numpy as np
import torch
import torch.nn as nn

BINS = 8


def rodrigues(aa):
    """(N,3) axis-angle -> (N,3,3)."""
    theta = np.linalg.norm(aa, axis=1, keepdims=True)
    k = aa / np.maximum(theta, 1e-12)
    kx, ky, kz = k[:, 0], k[:, 1], k[:, 2]
    zero = np.zeros_like(kx)
    K = np.stack([zero, -kz, ky, kz, zero, -kx, -ky, kx, zero], axis=1).reshape(-1, 3, 3)
    t = theta[:, :, None]
    return np.eye(3)[None] + np.sin(t) * K + (1 - np.cos(t)) * (K @ K)


def yaw_of(R):
    """(N,3,3) global orientations -> (N,) facing yaw in radians."""
    f = R[:, :, 2]  # R · (0, 0, 1)
    return np.arctan2(f[:, 0], f[:, 2])


def angle_between(a, b):
    d = np.abs((a - b + math.pi) % (2 * math.pi) - math.pi)
    return np.degrees(d)


def load_split(directory, size, cache_dir=None):
    cache = os.path.join(cache_dir, os.path.basename(os.path.normpath(directory)) + f"_{size}.npz") if cache_dir else None
    if cache and os.path.isfile(cache):
        with np.load(cache) as c:
            return {k: c[k] for k in c.files} | {"n": int(len(c["true_yaw"]))}
    d = _load_split(directory, size)
    if cache:
        np.savez(cache + ".tmp.npz", crops=d["crops"], true_yaw=d["true_yaw"], pred_yaw=d["pred_yaw"])
        os.replace(cache + ".tmp.npz", cache)
    return d


def _load_split(directory, size):
    ds = np.load(os.path.join(directory, "dataset.npz"), allow_pickle=False)
    pred = np.load(os.path.join(directory, "predictions.npz"), allow_pickle=False)
    names = [s.decode() if isinstance(s, bytes) else str(s) for s in ds["imgname"].tolist()]
    centers, scales = ds["center"], ds["scale"]
    crops = np.zeros((len(names), 3, size, size), dtype=np.uint8)
    for i, name in enumerate(names):
        img = cv2.imread(os.path.join(directory, name), cv2.IMREAD_COLOR)
        if img is None:
            raise SystemExit(f"{directory}/{name}: cannot read the image")
        side = 200.0 * float(scales[i])
        s = size / side
        cx, cy = float(centers[i][0]), float(centers[i][1])
        M = np.array([[s, 0, size / 2 - s * cx], [0, s, size / 2 - s * cy]], dtype=np.float64)
        crop = cv2.warpAffine(img, M, (size, size), flags=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR,
                              borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        crops[i] = cv2.cvtColor(crop, cv2.COLOR_BGR2RGB).transpose(2, 0, 1)
    true_yaw = yaw_of(rodrigues(ds["pose"][:, :3].astype(np.float64)))
    pred_yaw = yaw_of(pred["pred_rotmat"][:, 0].astype(np.float64))
    return {"crops": crops, "true_yaw": true_yaw, "pred_yaw": pred_yaw, "n": len(names)}


def bin_of(yaw):
    return (np.floor((yaw + math.pi) / (2 * math.pi / BINS) + 0.5).astype(np.int64)) % BINS


def bin_centres():
    return -math.pi + np.arange(BINS) * (2 * math.pi / BINS)


class FacingNet(nn.Module):
    def __init__(self, width):
        super().__init__()
        w = width
        def block(i, o):
            return nn.Sequential(nn.Conv2d(i, o, 3, padding=1, bias=False), nn.BatchNorm2d(o), nn.ReLU(inplace=True),
                                 nn.Conv2d(o, o, 3, padding=1, bias=False), nn.BatchNorm2d(o), nn.ReLU(inplace=True),
                                 nn.MaxPool2d(2))
        self.features = nn.Sequential(block(3, w), block(w, 2 * w), block(2 * w, 4 * w), block(4 * w, 4 * w))
        self.head = nn.Linear(4 * w, BINS)

    def forward(self, x):
        x = (x - 0.45) / 0.225
        return self.head(self.features(x).mean(dim=(2, 3)))


def to_float(crops):
    return torch.from_numpy(crops).float().div_(255.0)


def predict(net, crops, batch=256):
    net.eval()
    out = []
    with torch.no_grad():
        for k in range(0, len(crops), batch):
            out.append(torch.softmax(net(to_float(crops[k:k + batch])), dim=1).numpy())
    p = np.concatenate(out)
    c = bin_centres()
    return np.arctan2(p @ np.sin(c), p @ np.cos(c)), p


def write_scores(path, cnn_angle, oracle_angle):
    tmp = path + ".tmp"
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["index", "facing_cnn_badness", "facing_cnn_valid", "facing_oracle_badness", "facing_oracle_valid"])
        for i in range(len(cnn_angle)):
            w.writerow([i, f"{cnn_angle[i]:.6f}", 1, f"{oracle_angle[i]:.6f}", 1])
    os.replace(tmp, path)


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--train", nargs="+", required=True)
    ap.add_argument("--eval", action="append", required=True, help="NAME=DIR")
    ap.add_argument("--out-dir", required=True)
    ap.add_argument("--size", type=int, default=48)
    ap.add_argument("--width", type=int, default=16, help="channels of the first block (then 2x, 4x, 4x)")
    ap.add_argument("--cache-dir", default=None, help="keep the crops of each split here (re-runs skip decoding)")
    ap.add_argument("--epochs", type=int, default=5)
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    rng = np.random.default_rng(a.seed)
    os.makedirs(a.out_dir, exist_ok=True)
    t0 = time.time()
    train = [load_split(d, a.size, a.cache_dir) for d in a.train]
    x = np.concatenate([t["crops"] for t in train])
    y = np.concatenate([bin_of(t["true_yaw"]) for t in train])
    print(f"train: {len(x)} crops of {len(a.train)} splits ({time.time() - t0:.0f} s to load)", flush=True)
    net = FacingNet(a.width)
    opt = torch.optim.AdamW(net.parameters(), lr=2e-3, weight_decay=1e-4)
    steps = a.epochs * (len(x) // a.batch)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=2e-3, total_steps=steps)
    loss_fn = nn.CrossEntropyLoss()
    for epoch in range(a.epochs):
        net.train()
        order = rng.permutation(len(x))
        total, t1 = 0.0, time.time()
        for k in range(0, len(order) - a.batch + 1, a.batch):
            idx = order[k:k + a.batch]
            xb = to_float(x[idx])
            if rng.random() < 0.5:  # brightness jitter; no flips (a mirror image changes the facing's sign)
                xb = (xb * float(rng.uniform(0.7, 1.3))).clamp_(0, 1)
            loss = loss_fn(net(xb), torch.from_numpy(y[idx]))
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += float(loss) * len(idx)
        print(f"epoch {epoch + 1}: loss {total / len(order):.4f} ({time.time() - t1:.0f} s)", flush=True)
    for spec in a.eval:
        name, directory = spec.split("=", 1)
        d = load_split(directory, a.size, a.cache_dir)
        yaw_cnn, _ = predict(net, d["crops"])
        truth_bin = bin_of(d["true_yaw"])
        acc = float(np.mean(bin_of(yaw_cnn) == truth_bin))
        toward_true = np.cos(d["true_yaw"]) < 0  # the body's forward axis points at the camera
        toward_cnn = np.cos(yaw_cnn) < 0
        err = angle_between(yaw_cnn, d["true_yaw"])
        print(f"{name}: {d['n']} crops; bin accuracy {acc:.3f}, toward/away accuracy "
              f"{float(np.mean(toward_true == toward_cnn)):.3f}, median facing error {float(np.median(err)):.1f} deg, "
              f"share over 90 deg {float(np.mean(err > 90)):.3f}")
        path = os.path.join(a.out_dir, f"{name}_facing.csv")
        write_scores(path, angle_between(yaw_cnn, d["pred_yaw"]), angle_between(d["true_yaw"], d["pred_yaw"]))
        print(f"  wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
