"""posewatch.BodyModel against `posewatch body forward` / `body info`, views, argument checks."""
import numpy as np
import pytest

import posewatch
from conftest import assert_same, cli_error, run_cli


def random_params(n, seed=3):
    rng = np.random.default_rng(seed)
    pose = (rng.normal(size=(n, 72)) * 0.3).astype(np.float32)
    betas = rng.normal(size=(n, 10)).astype(np.float32)
    return pose, betas


def rodrigues(aa):
    """[..., 3] axis-angle -> [..., 3, 3] rotation matrices (numpy, float64)."""
    theta = np.linalg.norm(aa, axis=-1, keepdims=True)
    k = aa / np.maximum(theta, 1e-12)
    K = np.zeros(aa.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -k[..., 2], k[..., 1], -k[..., 0]
    K = K - np.swapaxes(K, -1, -2)
    t = theta[..., None]
    return np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * K @ K


def test_builtin_model_describes_itself():
    m = posewatch.BodyModel.builtin()
    assert m.name == "posewatch-body"
    assert m.num_betas == 10
    assert m.faces.shape == (m.num_faces, 3) and m.faces.dtype == np.int32
    assert m.v_template.shape == (m.num_vertices, 3)
    assert {"h36m", "lsp14"} <= set(m.regressor_names)
    assert "posewatch-body" in repr(m)


def test_faces_and_regressors_are_read_only_views_of_the_model():
    m = posewatch.BodyModel.builtin()
    f1, f2 = m.faces, m.faces
    assert np.shares_memory(f1, f2), "faces should be a view, not a copy"
    assert not f1.flags.writeable
    with pytest.raises(ValueError):
        f1[0, 0] = 1
    r = m.regressor("h36m")
    assert r.shape == (17, m.num_vertices) and r.dtype == np.float32 and not r.flags.writeable
    assert np.shares_memory(r, m.regressor("h36m"))
    del m  # the view keeps the model alive
    assert np.isfinite(r).all()


def test_forward_equals_cli_body_forward_for_axis_angle_and_rotmat(tmp_dir):
    m = posewatch.BodyModel.builtin()
    pose, betas = random_params(6)
    rotmat = rodrigues(pose.reshape(6, 24, 3).astype(np.float64)).astype(np.float32)
    for key, params in (("pose", pose), ("rotmat", rotmat)):
        np.savez(tmp_dir / f"{key}.npz", **{key: params, "betas": betas})
        run_cli("body", "forward", "--params", tmp_dir / f"{key}.npz", "--out", tmp_dir / f"{key}_out.npz")
        cli = np.load(tmp_dir / f"{key}_out.npz")
        py = m.forward(params, betas)
        assert set(py) == set(cli.files)
        for k in cli.files:
            assert py[k].dtype == np.float32
            assert_same(py[k], cli[k], f"{key}: {k}", rtol=0, atol=1e-6)


def test_forward_accepts_fortran_order_strided_float64_and_fewer_betas():
    m = posewatch.BodyModel.builtin()
    pose, betas = random_params(4)
    ref = m.forward(pose, betas)
    wide = np.zeros((4, 144), np.float32)
    wide[:, ::2] = pose
    for variant in (np.asfortranarray(pose), wide[:, ::2], pose.astype(np.float64), list(map(list, pose))):
        out = m.forward(variant, np.asfortranarray(betas))
        assert_same(out["vertices"], ref["vertices"], "variant", rtol=0, atol=1e-6)
    # Fewer betas: the missing ones are 0.
    padded = np.concatenate([betas[:, :3], np.zeros((4, 7), np.float32)], axis=1)
    assert_same(m.forward(pose, betas[:, :3])["vertices"], m.forward(pose, padded)["vertices"], "betas", 0, 1e-6)


def test_forward_accepts_torch_tensors_through_numpy():
    torch = pytest.importorskip("torch")
    m = posewatch.BodyModel.builtin()
    pose, betas = random_params(2)
    out = m.forward(torch.from_numpy(pose).numpy(), torch.from_numpy(betas).numpy())
    assert_same(out["vertices"], m.forward(pose, betas)["vertices"], "torch", 0, 0)
    out = m.forward(torch.from_numpy(pose), torch.from_numpy(betas))  # __array__ works too
    assert out["vertices"].shape == (2, m.num_vertices, 3)


@pytest.mark.parametrize("pose, betas, message", [
    (np.zeros((2, 71), np.float32), None,
     "pose: expected a float array of shape [N,72] (axis-angle) or [N,24,3,3] (rotation matrices), "
     "found float32 array of shape (2, 71)"),
    (np.zeros((2, 72), np.int64), None, "found int64 array of shape (2, 72)"),
    (np.zeros((2, 24, 3, 2), np.float32), None,
     "pose: expected a float array of shape [N,24,3,3], found float32 array of shape (2, 24, 3, 2)"),
    (np.zeros((2, 72), np.float32), np.zeros((3, 10), np.float32),
     "betas: expected a float array of shape [2,B], found float32 array of shape (3, 10)"),
    (np.zeros((2, 72), np.float32), np.zeros((2, 11), np.float32),
     "betas: expected at most 10 shape coefficients (the model's), found 11"),
    (np.full((1, 72), np.nan, np.float32), None, "pose: expected finite values, found nan at [0,0]"),
])
def test_forward_rejects_wrong_shapes_and_dtypes_naming_the_argument(pose, betas, message):
    with pytest.raises(posewatch.InvalidArgumentError) as e:
        posewatch.BodyModel.builtin().forward(pose, betas)
    assert message in str(e.value)
    assert isinstance(e.value, ValueError) and e.value.code == "INVALID_ARGUMENT"


def test_load_of_a_missing_file_raises_file_not_found_with_the_cli_message(tmp_dir):
    missing = tmp_dir / "nope.npz"
    with pytest.raises(FileNotFoundError) as e:
        posewatch.BodyModel.load(str(missing))
    assert isinstance(e.value, posewatch.NotFoundError) and e.value.code == "NOT_FOUND"
    assert str(e.value) == cli_error("body", "info", "--model", missing)


def test_save_then_load_gives_the_same_forward_pass_and_regress_equals_the_regressor_product(tmp_dir):
    m = posewatch.BodyModel.builtin()
    m.save(str(tmp_dir / "body.npz"))
    again = posewatch.BodyModel.load(str(tmp_dir / "body.npz"))
    pose, betas = random_params(2)
    a, b = m.forward(pose, betas), again.forward(pose, betas)
    assert_same(a["vertices"], b["vertices"], "round trip", 0, 0)
    j = m.regress("h36m", a["vertices"])
    assert j.shape == (2, 17, 3)
    assert_same(j, a["joints_h36m"], "regress", 0, 1e-6)
    assert_same(j[0], m.regressor("h36m").astype(np.float64) @ a["vertices"][0], "product", 1e-4, 1e-5)
    with pytest.raises(posewatch.NotFoundError) as e:
        m.regressor("nope")
    assert "h36m" in str(e.value)
