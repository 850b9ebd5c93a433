#!/usr/bin/env python3
"""posewatch inside a GraphCMR-style evaluation loop.

    PYTHONPATH=build/python /usr/bin/python3 examples/python/graphcmr_eval_loop.py --data out/demo/studio

The loop is GraphCMR's eval.py shape: a loader yields batches (images, person boxes, ground truth), the network
runs on the batch, and — new — posewatch judges every output right after the forward pass, per frame, with one
StreamState per person track, and rejects outputs its rule does not trust. The network here is a stand-in that
reads the estimator's predictions stored with the split (DIR/predictions.npz); the line marked MODEL is where
`model(images)` of a real GraphCMR goes. At the end the script prints the true error of all outputs against the
outputs posewatch kept (`posewatch.losses` on the batch, GraphCMR's definitions).
With --estimator FILE (LibTorch builds) the network is posewatch's own learned `posewatch-hmr`
(posewatch.HmrEstimator, e.g. out/demo/models/estimator.pt), run on the images and boxes only.
Uses PyTorch tensors when Debian's python3-torch is installed (the outputs then go through `.numpy()`), numpy
arrays otherwise.
"""
import argparse

import numpy as np

import posewatch

try:
    import torch
except ImportError:  # numpy-only run
    torch = None


class StandInGraphCMR:
    """Returns the stored predictions of the samples in the batch, in GraphCMR's output order."""

    def __init__(self, dataset):
        self.dataset = dataset

    def __call__(self, indices):
        preds = [self.dataset.prediction(int(i)) for i in indices]
        stack = lambda key: np.stack([p[key] for p in preds]).astype(np.float32)
        out = (stack("vertices"), stack("vertices"), stack("camera"), stack("rotmat"), stack("betas"))
        return tuple(torch.from_numpy(o) for o in out) if torch is not None else out


class HmrNetwork:
    """posewatch's learned estimator in the network's place: the full BGR frames and the boxes in, GraphCMR's
    outputs out (pred_vertices twice, as GraphCMR returns the mesh and its SMPL fit)."""

    def __init__(self, path):
        self.estimator = posewatch.HmrEstimator.load(path)

    def __call__(self, images, centers, scales):
        out = self.estimator.estimate_batch(images, centers, scales)
        keys = ("pred_vertices", "pred_vertices", "pred_camera", "pred_rotmat", "pred_betas")
        return tuple(torch.from_numpy(out[k]) if torch is not None else out[k] for k in keys)


def batches(dataset, batch_size):
    """A loader in stream order (sequence, frame): what a camera delivers."""
    order = dataset.sequence_order()
    for start in range(0, len(order), batch_size):
        idx = order[start:start + batch_size]
        samples = [dataset.sample(int(i)) for i in idx]
        yield {
            "index": idx,
            "img_orig": [dataset.image(int(i)) for i in idx],          # full BGR frames, [H,W,3] uint8
            "center": np.stack([s["center"] for s in samples]),
            "scale": np.array([s["scale"] for s in samples]),
            "track": np.array([s["seq_id"] for s in samples]),
            "gt_joints": (np.stack([s["joints3d"] for s in samples])
                          if all(s["joints3d"] is not None for s in samples) else None),
            "gt_mask": [dataset.mask(int(i)) if s["maskname"] else None for i, s in zip(idx, samples)],
        }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True, help="a split directory (posewatch synth) or posewatch.json")
    ap.add_argument("--monitors", default="feature,canny,time")
    ap.add_argument("--reject", default="canny=0.6", help="MONITOR=MAX_BADNESS rule")
    ap.add_argument("--estimator", help="a posewatch-hmr model file: run it instead of the stand-in")
    ap.add_argument("--batch-size", type=int, default=16)
    args = ap.parse_args()

    dataset = posewatch.Dataset.open(args.data)
    name, limit = args.reject.split("=")
    suite = posewatch.MonitorSuite(monitors=args.monitors, body_model=dataset.body_model,
                                   reject={name: float(limit)})
    network = HmrNetwork(args.estimator) if args.estimator else None
    model = StandInGraphCMR(dataset)
    streams = {}                                   # one StreamState per person track (TimeM's memory)
    kept, mpjpe, iou, times = [], [], [], []
    for batch in batches(dataset, args.batch_size):
        # MODEL: pred_vertices, pred_vertices_smpl, pred_camera, pred_rotmat, pred_betas = model(images)
        if network is not None:
            pred_vertices, _, pred_camera, _, pred_betas = network(batch["img_orig"], batch["center"],
                                                                   batch["scale"])
        else:
            pred_vertices, _, pred_camera, _, pred_betas = model(batch["index"])
        if torch is not None:                      # GraphCMR's outputs are tensors: hand posewatch numpy views
            pred_vertices, pred_camera, pred_betas = (t.detach().cpu().numpy()
                                                      for t in (pred_vertices, pred_camera, pred_betas))
        for i in range(len(batch["index"])):
            track = int(batch["track"][i])
            verdict = suite.evaluate(batch["img_orig"][i], batch["center"][i], batch["scale"][i],
                                     pred_vertices[i], pred_camera[i], pred_betas[i], track,
                                     streams.setdefault(track, posewatch.StreamState()))
            kept.append(not verdict.rejected)
            times.append(verdict.total_ms)
        # The evaluation script's own numbers, GraphCMR's definitions, on the whole batch at once.
        losses = posewatch.losses(pred_vertices, pred_camera, batch["center"], batch["scale"],
                                  gt_joints=batch["gt_joints"], gt_mask=batch["gt_mask"],
                                  body_model=dataset.body_model)
        mpjpe.extend(losses["mpjpe_mm"])
        iou.extend(losses["mask_iou"])
    kept, mpjpe, iou = np.array(kept), np.array(mpjpe), np.array(iou)
    print(f"{len(kept)} frames of '{dataset.name}', suite {suite.monitor_names}, reject {args.reject}: "
          f"{(~kept).sum()} rejected ({100 * (~kept).mean():.1f} %), monitors {np.mean(times):.2f} ms/frame")
    print(f"  MPJPE    all {np.nanmean(mpjpe):7.1f} mm   kept {np.nanmean(mpjpe[kept]):7.1f} mm   "
          f"rejected {np.nanmean(mpjpe[~kept]) if (~kept).any() else float('nan'):7.1f} mm")
    print(f"  Mask IoU all {np.nanmean(iou):7.3f}      kept {np.nanmean(iou[kept]):7.3f}      "
          f"rejected {np.nanmean(iou[~kept]) if (~kept).any() else float('nan'):7.3f}")


if __name__ == "__main__":
    main()
