"""compare-estimators.py: per-run medians over sequences, recipes over runs, the same frames required, refusals."""
import csv
import subprocess
from pathlib import Path

import numpy as np

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "compare-estimators.py"


def write_run(tmp, name, mpjpe, seq, imgnames=None):
    d = tmp / name
    d.mkdir()
    names = imgnames if imgnames is not None else [f"images/{i:05d}.png" for i in range(len(seq))]
    np.savez(d / "dataset.npz", seq_id=np.array(seq, dtype=np.int64), imgname=np.array(names))
    losses = tmp / f"{name}.csv"
    with open(losses, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["index", "mask_iou", "mpjpe_mm", "rec_mm", "shape_mm"])
        for i, v in enumerate(mpjpe):
            w.writerow([i, 0.5, "" if v is None else v, 10, 10])
    return f"{d}:{losses}"


def run(args):
    return subprocess.run(["/usr/bin/python3", str(SCRIPT)] + args, capture_output=True, text=True)


def row(stdout, first_cells):
    for line in stdout.splitlines():
        if line.startswith("| " + first_cells):
            return [c.strip() for c in line.strip("|").split("|")]
    raise AssertionError(f"no row starting with {first_cells!r} in\n{stdout}")


def test_medians_means_and_differences_by_hand(tmp_path):
    seq = [0, 0, 1, 1, 2, 2]
    a1 = write_run(tmp_path, "a1", [100, 110, 120, 130, 140, 150], seq)  # median 125
    a2 = write_run(tmp_path, "a2", [90, 100, 110, 120, 130, 140], seq)   # median 115
    b1 = write_run(tmp_path, "b1", [80, 85, 90, 95, 100, None], seq)     # median 90 (no prediction left out)
    r = run(["--run", f"A={a1}", "--run", f"A={a2}", "--run", f"B={b1}", "--bootstrap", "200"])
    assert r.returncode == 0, r.stderr
    assert "the same 6 frames of 3 sequences" in r.stdout
    assert row(r.stdout, "A | a1")[3].startswith("125.0 [")
    assert row(r.stdout, "B | b1")[2] == "5"
    assert row(r.stdout, "B | b1")[3].startswith("90.0 [")
    a = row(r.stdout, "A | 2")
    assert a[2].startswith("120.0 [") and a[3] == "7.1, 115.0–125.0" and a[4] == "—"
    b = row(r.stdout, "B | 1")
    assert b[4].startswith("-30.0 [")


def test_intervals_are_reproducible_and_contain_the_point(tmp_path):
    rng = np.random.default_rng(3)
    seq = list(np.arange(200) // 4)
    runs = []
    for k in range(3):
        runs += ["--run", "R=" + write_run(tmp_path, f"r{k}", list(rng.uniform(60, 250, 200)), seq)]
    a, b = run(runs), run(runs)
    assert a.returncode == 0 and a.stdout == b.stdout
    for k in range(3):
        cell = row(a.stdout, f"R | r{k}")[3]
        point = float(cell.split(" ")[0])
        lo, hi = (float(x) for x in cell.split("[")[1].rstrip("]").split(","))
        assert lo <= point <= hi and lo < hi
    other = run(runs + ["--seed", "5"])
    assert other.returncode == 0 and other.stdout != a.stdout


def test_an_interval_over_sequences_is_wider_than_over_frames_would_be(tmp_path):
    # Ten sequences, each of 20 frames at one value: the median's interval spans the sequences' values.
    seq = list(np.repeat(np.arange(10), 20))
    values = list(np.repeat(np.linspace(80, 170, 10), 20))
    r = run(["--run", "R=" + write_run(tmp_path, "r", values, seq), "--bootstrap", "500"])
    assert r.returncode == 0, r.stderr
    cell = row(r.stdout, "R | r")[3]
    lo, hi = (float(x) for x in cell.split("[")[1].rstrip("]").split(","))
    assert hi - lo >= 30.0


def test_runs_on_different_frames_are_refused(tmp_path):
    seq = [0, 0, 1, 1]
    a = write_run(tmp_path, "a", [1, 2, 3, 4], seq)
    b = write_run(tmp_path, "b", [1, 2, 3, 4], seq, imgnames=["x0", "x1", "x2", "x3"])
    r = run(["--run", f"A={a}", "--run", f"B={b}"])
    assert r.returncode == 2
    assert "B=b: expected the same frames as A=a" in r.stderr


def test_bad_arguments_exit_2_naming_them(tmp_path):
    assert "expected RECIPE[@KEY]=SPLIT_DIR:LOSSES_CSV" in run(["--run", "nonsense"]).stderr
    r = run(["--run", f"A={tmp_path}/missing:{tmp_path}/missing.csv"])
    assert r.returncode == 2 and "dataset.npz: no such file" in r.stderr
    d = tmp_path / "s"
    d.mkdir()
    np.savez(d / "dataset.npz", seq_id=np.array([0, 1]))
    (tmp_path / "bad.csv").write_text("index,score\n0,1\n")
    r = run(["--run", f"A={d}:{tmp_path}/bad.csv"])
    assert r.returncode == 2 and "expected the columns 'index' and 'mpjpe_mm'" in r.stderr
    assert run([]).returncode == 2


def test_runs_keyed_alike_are_compared_in_pairs(tmp_path):
    # Seed 2 is hard for both recipes; B is 5 mm better than A on every frame of every seed.
    rng = np.random.default_rng(0)
    seq = list(np.arange(80) // 4)
    base = {1: rng.uniform(60, 160, 80), 2: rng.uniform(120, 260, 80)}
    args = []
    for key, v in base.items():
        args += ["--run", f"A@{key}=" + write_run(tmp_path, f"a{key}", list(v), seq)]
        args += ["--run", f"B@{key}=" + write_run(tmp_path, f"b{key}", list(v - 5.0), seq)]
    paired = run(args + ["--bootstrap", "300"])
    assert paired.returncode == 0, paired.stderr
    assert row(paired.stdout, "A | a1 (1)")[1] == "a1 (1)"
    assert row(paired.stdout, "B | 2")[4] == "-5.0 [-5.0, -5.0], paired by 2 keys"
    # Without keys the same runs are compared as two independent samples: the seeds' spread widens the interval.
    unkeyed = [a.replace("@1=", "=").replace("@2=", "=") for a in args]
    loose = run(unkeyed + ["--bootstrap", "300"])
    cell = row(loose.stdout, "B | 2")[4]
    assert cell.startswith("-5.0 [") and "paired" not in cell
    lo, hi = (float(x) for x in cell.split("[")[1].split("]")[0].split(","))
    assert hi - lo > 20.0
