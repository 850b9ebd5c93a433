"""rejection-outcome.py: shares of good outputs kept and failures passed, intervals over sequences, refusals."""
import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "rejection-outcome.py"


def write_split(tmp, mpjpe, decisions, seq):
    d = tmp / "split"
    d.mkdir()
    np.savez(d / "dataset.npz", seq_id=np.array(seq, dtype=np.int64), frame=np.arange(len(seq)))
    with open(tmp / "losses.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["index", "mask_iou", "mpjpe_mm", "rec_mm", "shape_mm"])
        for i, v in enumerate(mpjpe):
            w.writerow([i, 0.5, "" if v is None else v, 10, 10])
    with open(tmp / "scores.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["index", "probe_badness", "decision", "decision_reason"])
        for i, dcs in enumerate(decisions):
            w.writerow([i, 1.0, dcs, "why"])
    return d


def run(args):
    return subprocess.run(["/usr/bin/python3", str(SCRIPT)] + args, capture_output=True, text=True)


def test_counts_good_kept_and_failures_passed_by_hand(tmp_path):
    # 6 outputs: 2 failures (one rejected, one passed), 4 good (3 kept, one rejected); one without a loss.
    mpjpe = [200, 300, 50, 60, 70, 80, None]
    decisions = ["reject", "accept", "accept", "no_threshold", "accept", "reject", "accept"]
    d = write_split(tmp_path, mpjpe, decisions, [0, 0, 1, 1, 2, 2, 3])
    r = run(["--data", str(d), "--losses", str(tmp_path / "losses.csv"), "--scores", str(tmp_path / "scores.csv"),
             "--bootstrap", "50"])
    assert r.returncode == 0, r.stderr
    assert "6 outputs (3 sequences), 2 failures" in r.stdout
    assert "good kept 0.750" in r.stdout
    assert "failures passed 0.500" in r.stdout
    assert "rejected 0.333" in r.stdout
    assert "bootstrap over sequences" in r.stdout


def test_the_interval_is_reproducible_and_contains_the_point(tmp_path):
    rng = np.random.default_rng(1)
    n = 200
    mpjpe = list(rng.uniform(50, 250, n))
    decisions = ["reject" if rng.uniform() < (0.8 if v > 180 else 0.2) else "accept" for v in mpjpe]
    d = write_split(tmp_path, mpjpe, decisions, list(np.arange(n) // 10))
    args = ["--data", str(d), "--losses", str(tmp_path / "losses.csv"), "--scores", str(tmp_path / "scores.csv")]
    a, b = run(args), run(args)
    assert a.returncode == 0 and a.stdout == b.stdout
    kept = a.stdout.split("good kept ")[1]
    point, lo, hi = float(kept.split(" ")[0]), float(kept.split("[")[1].split(",")[0]), float(kept.split(", ")[1].split("]")[0])
    assert lo <= point <= hi and lo < hi


@pytest.mark.parametrize("change,needle", [
    ("no_decision", "no 'decision' column"),
    ("shard", "score shard"),
    ("bad_failure", "--failure"),
    ("no_data", "no dataset.npz"),
])
def test_refusals_name_the_argument(tmp_path, change, needle):
    d = write_split(tmp_path, [100, 200], ["accept", "reject"], [0, 1])
    scores = tmp_path / "scores.csv"
    failure = "mpjpe_mm>150"
    if change == "no_decision":
        scores.write_text("index,probe_badness\n0,1\n1,2\n")
    if change == "shard":
        scores.write_text('#{"schema":"posewatch.score_shard/1"}\n' + scores.read_text())
    if change == "bad_failure":
        failure = "mpjpe>>1"
    if change == "no_data":
        d = tmp_path / "nowhere"
    r = run(["--data", str(d), "--losses", str(tmp_path / "losses.csv"), "--scores", str(scores),
             "--failure", failure])
    assert r.returncode == 2
    assert needle in r.stderr and r.stderr.count("\n") == 1
