"""Shared fixtures of the posewatch Python tests: the CLI, small synthetic splits made with it, temp folders.

Every test file runs as its own ctest test (label ``python``) with ``PYTHONPATH=build/python`` and
``POSEWATCH_CLI=build/bin/posewatch``. Splits are generated once per pytest session into a temporary folder
that is removed at the end.
"""
import os
import pathlib
import shutil
import subprocess
import tempfile

import numpy as np
import pytest

import posewatch

ROOT = pathlib.Path(__file__).resolve().parents[2]


def cli_path():
    path = os.environ.get("POSEWATCH_CLI") or str(ROOT / "build" / "bin" / "posewatch")
    if not os.path.exists(path):
        pytest.fail(f"posewatch CLI not found at {path} (build the posewatch_cli target or set POSEWATCH_CLI)")
    return path


def run_cli(*args, check=True):
    """Runs the CLI quietly with one thread; returns the CompletedProcess (text)."""
    cmd = [cli_path(), "--quiet", "--threads", "1", *map(str, args)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if check and proc.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr}")
    return proc


def cli_error(*args):
    """The CLI's error message for a failing command: the text after '<command>: error: '."""
    proc = run_cli(*args, check=False)
    assert proc.returncode == 1, proc.stderr
    line = [l for l in proc.stderr.splitlines() if ": error: " in l][-1]
    return line.split(": error: ", 1)[1]


def read_csv(path):
    """A CSV written by the CLI as {column: float64 array} (empty cell = NaN)."""
    with open(path) as f:
        header = f.readline().rstrip("\n").split(",")
        rows = [line.rstrip("\n").split(",") for line in f if line.strip()]
    return {name: np.array([float(r[k]) if r[k] != "" else np.nan for r in rows]) for k, name in enumerate(header)}


@pytest.fixture(scope="session")
def tmp_root():
    d = tempfile.mkdtemp(prefix="posewatch_pytest_")
    yield pathlib.Path(d)
    shutil.rmtree(d, ignore_errors=True)


def _make_split(root, domain, sequences, frames, seed):
    out = root / f"{domain}_{seed}"
    run_cli("synth", "--domain", domain, "--sequences", sequences, "--frames", frames, "--seed", seed,
            "--out", out, "--procedural-backgrounds")
    return out


@pytest.fixture(scope="session")
def studio_split(tmp_root):
    """6 sequences x 5 frames of the studio domain (640 x 480), seed 5."""
    return _make_split(tmp_root, "studio", 6, 5, 5)


@pytest.fixture(scope="session")
def street_split(tmp_root):
    """3 sequences x 5 frames of the street domain, seed 6 (the out-of-distribution column group)."""
    return _make_split(tmp_root, "street", 3, 5, 6)


@pytest.fixture(scope="session")
def studio(studio_split):
    return posewatch.Dataset.open(str(studio_split))


@pytest.fixture()
def tmp_dir(tmp_root):
    d = pathlib.Path(tempfile.mkdtemp(dir=tmp_root))
    yield d
    shutil.rmtree(d, ignore_errors=True)


def assert_same(a, b, what, rtol=1e-6, atol=1e-9):
    """Equal to rtol/atol with NaN at the same places."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    assert a.shape == b.shape, f"{what}: shapes {a.shape} vs {b.shape}"
    assert np.array_equal(np.isnan(a), np.isnan(b)), f"{what}: NaN at different places\n{a}\n{b}"
    np.testing.assert_allclose(a, b, rtol=rtol, atol=atol, equal_nan=True, err_msg=what)
