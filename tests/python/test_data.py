"""posewatch.losses and posewatch.Dataset against `posewatch losses` on a synthetic split."""
import numpy as np
import pytest

import posewatch
from conftest import assert_same, cli_error, read_csv, run_cli

LOSSES = ("mask_iou", "mpjpe_mm", "rec_mm", "shape_mm")


def test_dataset_losses_equal_the_cli_losses_csv(studio, studio_split, tmp_dir):
    run_cli("losses", "--data", studio_split, "--out", tmp_dir / "losses.csv")
    cli = read_csv(tmp_dir / "losses.csv")
    py = studio.losses()
    assert list(py) == ["index", *LOSSES]
    assert py["index"].dtype == np.int64 and np.array_equal(py["index"], np.arange(len(studio)))
    for k in LOSSES:
        assert_same(py[k], cli[k], k)
    assert np.isfinite(py["mpjpe_mm"]).all() and np.isfinite(py["mask_iou"]).all()


def sample_arrays(ds):
    """Per-sample ground truth and predictions of a dataset, stacked, as a user would pass them."""
    n = len(ds)
    s = [ds.sample(i) for i in range(n)]
    p = [ds.prediction(i) for i in range(n)]
    return dict(
        pred_vertices=np.stack([q["vertices"] for q in p]),
        pred_camera=np.stack([q["camera"] for q in p]),
        center=np.stack([x["center"] for x in s]),
        scale=np.array([x["scale"] for x in s]),
        gt_joints=np.stack([x["joints3d"] for x in s]),
        gt_pose=np.stack([x["pose"] for x in s]),
        gt_betas=np.stack([x["betas"] for x in s]),
        gt_mask=[ds.mask(i) for i in range(n)],
    )


def test_losses_of_arrays_equal_the_dataset_losses_batched_and_per_sample(studio):
    ref = studio.losses()
    a = sample_arrays(studio)
    batched = posewatch.losses(a["pred_vertices"], a["pred_camera"], a["center"], a["scale"],
                               gt_joints=a["gt_joints"], gt_pose=a["gt_pose"], gt_betas=a["gt_betas"],
                               gt_mask=a["gt_mask"], body_model=studio.body_model)
    for k in LOSSES:
        assert_same(batched[k], ref[k], k, rtol=0, atol=0)
    i = 3
    one = posewatch.losses(a["pred_vertices"][i], a["pred_camera"][i], a["center"][i], float(a["scale"][i]),
                           gt_joints=a["gt_joints"][i], gt_pose=a["gt_pose"][i], gt_betas=a["gt_betas"][i],
                           gt_mask=a["gt_mask"][i])
    assert all(isinstance(one[k], float) for k in LOSSES)
    for k in LOSSES:
        assert one[k] == ref[k][i]
    # Missing ground truth is NaN, never 0; a [N,H,W] mask stack is the same as a list.
    no_gt = posewatch.losses(a["pred_vertices"], a["pred_camera"], a["center"], a["scale"])
    assert all(np.isnan(no_gt[k]).all() for k in LOSSES)
    # has_smpl switches the SMPL ground truth (shape error) off per sample; without it every sample has it.
    flags = np.arange(len(studio)) % 2 == 0
    some = posewatch.losses(a["pred_vertices"], a["pred_camera"], a["center"], a["scale"], gt_pose=a["gt_pose"],
                            gt_betas=a["gt_betas"], has_smpl=flags)
    assert np.array_equal(np.isfinite(some["shape_mm"]), flags)
    assert_same(some["shape_mm"][flags], ref["shape_mm"][flags], "has_smpl", 0, 0)
    stack = posewatch.losses(a["pred_vertices"], a["pred_camera"], a["center"], a["scale"],
                             gt_mask=np.stack(a["gt_mask"]))
    assert_same(stack["mask_iou"], ref["mask_iou"], "stack", 0, 0)
    # Fortran-ordered and float64 inputs give the same numbers.
    fort = posewatch.losses(np.asfortranarray(a["pred_vertices"].astype(np.float64)),
                            np.asfortranarray(a["pred_camera"]), a["center"], a["scale"],
                            gt_joints=np.asfortranarray(a["gt_joints"]))
    assert_same(fort["mpjpe_mm"], ref["mpjpe_mm"], "fortran", 0, 0)


def test_losses_argument_errors_name_the_argument(studio):
    a = sample_arrays(studio)
    n, v = a["pred_vertices"].shape[:2]
    cases = [
        (dict(pred_camera=a["pred_camera"][:, :2]),
         f"pred_camera: expected a float array of shape [{n},3], found float64 array of shape ({n}, 2)"),
        (dict(gt_joints=a["gt_joints"][:, :, :3]),
         f"gt_joints: expected a float array of shape [{n},24,4], found float32 array of shape ({n}, 24, 3)"),
        (dict(gt_mask=a["gt_mask"][:2]), f"gt_mask: expected {n} masks (one per sample, None = no mask), found 2"),
        (dict(pred_vertices=a["pred_vertices"][:, :100]),
         f"pred_vertices: expected a float array of shape [N,{v},3], found float32 array of shape ({n}, 100, 3)"),
        (dict(pred_vertices=a["pred_vertices"].astype(np.int32)), "found int32 array"),
        (dict(gt_mask=[m.astype(np.float32) for m in a["gt_mask"]]), "gt_mask[0]: expected a uint8 image"),
    ]
    for change, message in cases:
        args = dict(pred_vertices=a["pred_vertices"], pred_camera=a["pred_camera"], center=a["center"],
                    scale=a["scale"])
        kw = {}
        for k, val in change.items():
            (args if k in args else kw)[k] = val
        with pytest.raises(posewatch.InvalidArgumentError) as e:
            posewatch.losses(**args, **kw)
        assert message in str(e.value), (message, str(e.value))


def test_dataset_accessors(studio, studio_split):
    n = len(studio)
    assert n == 30 and studio.name and studio.has_predictions and studio.spec["domain"] == "studio"
    img = studio.image(0)
    assert img.shape == (480, 640, 3) and img.dtype == np.uint8
    assert studio.mask(0).shape == (480, 640)
    assert studio.prediction(-1)["vertices"].shape == (studio.body_model.num_vertices, 3)
    assert sorted(studio.sequence_order().tolist()) == list(range(n))
    split = studio.split()
    assert set(split) == {"train", "val", "test"} and len(split) == n
    assert studio.hidden_factors and all(len(v) == n for v in studio.hidden_factors.values())
    with pytest.raises(IndexError):
        studio.sample(n)


def test_dataset_open_errors_are_the_cli_messages(tmp_dir, studio_split):
    missing = tmp_dir / "missing"
    with pytest.raises(FileNotFoundError) as e:
        posewatch.Dataset.open(missing)
    assert str(e.value) == cli_error("losses", "--data", missing, "--out", tmp_dir / "x.csv")
    with pytest.raises(posewatch.InvalidArgumentError) as e:
        posewatch.Dataset.open(studio_split, mesh="bogus")
    assert str(e.value) == cli_error("losses", "--data", studio_split, "--mesh", "bogus", "--out", tmp_dir / "x.csv")
    with pytest.raises(TypeError, match="unexpected keyword argument 'predicitons'"):
        posewatch.Dataset.open(studio_split, predicitons="x.npz")
    renamed = posewatch.Dataset.open(str(studio_split), name="renamed")
    assert renamed.name == "renamed"
