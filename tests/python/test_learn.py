"""posewatch.HmrEstimator against `posewatch estimate`, with a tiny untrained network made in the test.

LibTorch builds only (posewatch.WITH_LEARN); the module is skipped otherwise. The network is
HmrEstimator.create(...) at the size of tests/learn/hmr_estimator_test.cc's TinyInfo (base width 8, 32 px input,
32 hidden units), saved, and run by the CLI on the same split: the bindings must give the CLI's .npz.
"""
import threading
import time

import numpy as np
import pytest

import posewatch
from conftest import assert_same, cli_error, run_cli

pytestmark = pytest.mark.skipif(not posewatch.WITH_LEARN, reason="posewatch built without LibTorch")

KEYS = ("pred_vertices", "pred_camera", "pred_rotmat", "pred_betas", "pred_pose")
TINY = dict(base_width=8, input_size=32, regressor_hidden=32)


@pytest.fixture(scope="module")
def tiny(tmp_root):
    """(the created estimator, its saved file)."""
    posewatch.set_threads(1)  # the CLI runs with --threads 1
    est = posewatch.HmrEstimator.create(seed=7, **TINY)
    path = tmp_root / "tiny_hmr.pt"
    est.save(path)
    return est, path


def dataset_requests(ds):
    return ([ds.image(i) for i in range(len(ds))], np.stack([ds.sample(i)["center"] for i in range(len(ds))]),
            np.array([ds.sample(i)["scale"] for i in range(len(ds))]))


def test_estimate_batch_equals_the_cli_predictions(tiny, studio, studio_split, tmp_dir):
    est, path = tiny
    run_cli("estimate", "--model", path, "--data", studio_split, "--out", tmp_dir / "pred.npz")
    cli = np.load(tmp_dir / "pred.npz")
    loaded = posewatch.HmrEstimator.load(path)
    out = loaded.estimate_batch(*dataset_requests(studio))
    assert out["valid"].all() and out["reason"] == [""] * len(studio)
    for k in KEYS:
        assert out[k].dtype == np.float32 and out[k].shape == cli[k].shape, k
        assert_same(out[k], cli[k], k, rtol=1e-6, atol=1e-6)
    # The numbers move with the image: an untrained network still sees its input.
    assert np.abs(out["pred_vertices"][0] - out["pred_vertices"][1]).max() > 0


def test_precision_defaults_to_the_clis_and_fp32_is_exact_on_request(tiny, studio, studio_split, tmp_dir):
    _, path = tiny
    run_cli("estimate", "--model", path, "--data", studio_split, "--out", tmp_dir / "fp32.npz",
            "--precision", "fp32")
    cli = np.load(tmp_dir / "fp32.npz")
    fp32 = posewatch.HmrEstimator.load(path, precision="fp32")
    assert fp32.precision == "fp32"
    assert posewatch.HmrEstimator.load(path).precision in ("fp32", "bf16")  # auto: what this CPU has
    out = fp32.estimate_batch(*dataset_requests(studio))
    for k in KEYS:
        assert_same(out[k], cli[k], k, rtol=1e-6, atol=1e-6)
    with pytest.raises(posewatch.InvalidArgumentError) as e:
        posewatch.HmrEstimator.load(path, precision="fp16")
    assert "fp16" in str(e.value)


def test_created_and_loaded_estimators_agree_and_one_request_equals_its_batch_row(tiny, studio):
    est, path = tiny
    loaded = posewatch.HmrEstimator.load(path, precision="fp32")  # create() runs in fp32
    assert est.precision == "fp32"
    assert loaded.architecture == est.architecture and loaded.num_parameters == est.num_parameters
    assert loaded.architecture["input_size"] == 32 and loaded.name == "posewatch-hmr"
    images, centers, scales = dataset_requests(studio)
    a = est.estimate_batch(images[:4], centers[:4], scales[:4])
    b = loaded.estimate_batch(images[:4], centers[:4], scales[:4])
    for k in KEYS:
        assert np.array_equal(a[k], b[k]), k
    one = loaded.estimate(images[2], centers[2], float(scales[2]))
    assert one["valid"] is True and one["reason"] == ""
    assert one["pred_vertices"].shape == (loaded.body_model.num_vertices, 3) and one["pred_camera"].shape == (3,)
    for k in KEYS:
        # ImageEstimator's contract: a request's result does not depend on the rest of its batch (to rounding).
        assert_same(one[k], b[k][2], k, rtol=1e-5, atol=1e-5)
    # Another seed, other weights.
    other = posewatch.HmrEstimator.create(seed=8, **TINY).estimate(images[2], centers[2], scales[2])
    assert np.abs(other["pred_vertices"] - one["pred_vertices"]).max() > 1e-4


def test_outputs_are_the_body_model_at_the_predicted_rotations_and_betas(tiny, studio):
    est, _ = tiny
    images, centers, scales = dataset_requests(studio)
    out = est.estimate_batch(images[:3], centers[:3], scales[:3])
    R = out["pred_rotmat"]
    eye = np.broadcast_to(np.eye(3, dtype=np.float32), R.shape)
    assert np.abs(R @ np.swapaxes(R, -1, -2) - eye).max() < 1e-5
    assert np.abs(np.linalg.det(R) - 1).max() < 1e-5
    ref = est.body_model.forward(R, out["pred_betas"])
    assert np.abs(ref["vertices"] - out["pred_vertices"]).max() < 1e-6
    # pred_pose is the axis-angle of pred_rotmat.
    again = est.body_model.forward(out["pred_pose"], out["pred_betas"])
    assert np.abs(again["vertices"] - out["pred_vertices"]).max() < 1e-4


def test_estimates_carry_the_networks_features_for_a_white_box_probe(tiny, studio):
    est, _ = tiny
    image = studio.image(0)
    out = est.estimate_batch([image, image], np.array([[320.0, 240.0], [320.0, 240.0]]), np.array([1.2, -1.0]))
    f = out["pred_features"]
    assert f.dtype == np.float32 and f.ndim == 2 and f.shape[0] == 2 and f.shape[1] > 0
    assert np.isfinite(f[0]).all() and np.isnan(f[1]).all()  # the invalid request's row is NaN
    one = est.estimate(image, [320.0, 240.0], 1.2)
    assert np.abs(one["pred_features"] - f[0]).max() < 1e-4


def test_unusable_boxes_are_invalid_results_and_bad_arguments_raise(tiny, studio):
    est, _ = tiny
    image = studio.image(0)
    out = est.estimate_batch([image, image], np.array([[320.0, 240.0], [320.0, 240.0]]), np.array([1.2, -1.0]))
    assert out["valid"].tolist() == [True, False] and "box" in out["reason"][1]
    assert all(np.isnan(out[k][1]).all() for k in KEYS) and all(np.isfinite(out[k][0]).all() for k in KEYS)
    cases = [
        (lambda: est.estimate(image.astype(np.float32), [320.0, 240.0], 1.2), "image: expected a uint8 image"),
        (lambda: est.estimate(image[:, :, 0], [320.0, 240.0], 1.2),
         "image: expected a uint8 BGR image of shape [H,W,3]"),
        (lambda: est.estimate(image, [320.0, 240.0, 1.0], 1.2), "center: expected a float array of shape [2]"),
        (lambda: est.estimate_batch([image], np.zeros((2, 2)), np.ones(2)), "centers: expected a float array of "
                                                                            "shape [1,2]"),
        (lambda: posewatch.HmrEstimator.create(input_size=33), "input_size"),
        (lambda: posewatch.HmrEstimator.create(mean_betas=np.zeros(3)), "mean_betas: expected a float array of "
                                                                        "shape [10]"),
    ]
    for call, message in cases:
        with pytest.raises(posewatch.InvalidArgumentError) as e:
            call()
        assert message in str(e.value), (message, str(e.value))


def test_load_errors_are_the_cli_messages(tmp_dir, studio_split):
    missing = tmp_dir / "missing.pt"
    with pytest.raises(FileNotFoundError) as e:
        posewatch.HmrEstimator.load(missing)
    code, message = str(e.value).split(": ", 1)
    assert code == e.value.code == "NOT_FOUND" and str(missing) in message
    # The CLI puts the flag before the same message.
    cli = cli_error("estimate", "--model", missing, "--data", studio_split, "--out", tmp_dir / "p.npz")
    assert cli == f"NOT_FOUND: --model {missing}: cannot load a posewatch-hmr estimator: {message}"
    not_a_model = tmp_dir / "junk.pt"
    not_a_model.write_bytes(b"not a torch archive")
    with pytest.raises(posewatch.StatusError) as e:
        posewatch.HmrEstimator.load(not_a_model)
    assert e.value.code == "DATA_LOSS" and str(not_a_model) in str(e.value)


def test_other_python_threads_run_while_the_network_works(tiny, studio):
    est, _ = tiny
    images, centers, scales = dataset_requests(studio)
    images, centers, scales = images * 4, np.concatenate([centers] * 4), np.concatenate([scales] * 4)
    samples, stop = [], threading.Event()

    def spinner():
        while not stop.is_set():
            samples.append(time.perf_counter())
            for _ in range(200):
                pass

    t = threading.Thread(target=spinner)
    t.start()
    time.sleep(0.05)
    start = time.perf_counter()
    est.estimate_batch(images, centers, scales)
    end = time.perf_counter()
    stop.set()
    t.join()
    duration = end - start
    assert duration > 0.05, f"estimate_batch took only {duration:.3f} s: too short to tell"
    inside = [s for s in samples if start + 0.1 * duration < s < end - 0.1 * duration]
    assert inside, f"no Python thread ran during the {duration:.2f} s of estimate_batch: the GIL was held"
