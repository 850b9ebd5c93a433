"""Tests of scripts/monitor-diagnostics.py on split directories, loss and score CSVs written here."""
import csv
import importlib.util
import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

SCRIPT = pathlib.Path(__file__).resolve().parents[2] / "scripts" / "monitor-diagnostics.py"
PYTHON = "/usr/bin/python3"  # Debian's, which has numpy; the shebang's python3 may not
spec = importlib.util.spec_from_file_location("monitor_diagnostics", SCRIPT)
md = importlib.util.module_from_spec(spec)
spec.loader.exec_module(md)

SUFFIXES = ("_badness", "_valid", "_ms", "_pred_mask_iou", "_pred_mpjpe_mm", "_pred_rec_mm", "_pred_shape_mm")


def cell(v):
    return "" if v is None or (isinstance(v, float) and np.isnan(v)) else repr(float(v))


def write_split(directory, seq_id, frame=None, failure_mode=None):
    directory.mkdir(parents=True, exist_ok=True)
    seq_id = np.asarray(seq_id, dtype=np.int64)
    if frame is None:  # frames numbered 0.. within each sequence, in row order
        frame = np.zeros(len(seq_id), dtype=np.int64)
        for s in np.unique(seq_id):
            frame[seq_id == s] = np.arange((seq_id == s).sum())
    arrays = {"seq_id": seq_id, "frame": np.asarray(frame, dtype=np.int64)}
    if failure_mode is not None:
        arrays["failure_mode"] = np.asarray(failure_mode)
    np.savez(directory / "dataset.npz", **arrays)
    return str(directory)


def write_losses(path, mpjpe, mask_iou=None):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["index", "mask_iou", "mpjpe_mm", "rec_mm", "shape_mm"])
        for i, v in enumerate(mpjpe):
            w.writerow([i, cell(None if mask_iou is None else mask_iou[i]), cell(v), "", ""])
    return str(path)


def write_scores(path, monitors, first_line=None):
    """monitors: {name: {"badness": [...], optional "valid", "pred_mpjpe_mm", "pred_mask_iou"}}."""
    n = len(next(iter(monitors.values()))["badness"])
    with open(path, "w", newline="") as f:
        if first_line is not None:
            f.write(first_line + "\n")
        w = csv.writer(f)
        w.writerow(["index"] + [m + s for m in monitors for s in SUFFIXES] + ["decision", "decision_reason"])
        for i in range(n):
            row = [i]
            for cols in monitors.values():
                valid = cols.get("valid", [1] * n)[i]
                row += [cell(cols["badness"][i]), int(valid), "0.5"]
                row += [cell(cols[k][i]) if k in cols else "" for k in ("pred_mask_iou", "pred_mpjpe_mm")]
                row += ["", ""]
            w.writerow(row + ["accept", ""])
    return str(path)


def run(args, expect=0):
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    p = subprocess.run([PYTHON, str(SCRIPT)] + args, capture_output=True, text=True, env=env, timeout=120)
    assert p.returncode == expect, p.stderr
    return p


def diagnostics(tmp_path, data, losses, scores, *extra):
    out = tmp_path / "diag.json"
    p = run(["--data", data, "--losses", losses, "--scores", scores, "--json", str(out)] + list(extra))
    doc = json.loads(out.read_text())
    return doc, {m["name"]: m for m in doc["monitors"]}, p.stdout


def est(monitor, key):
    return monitor["stats"][key]["estimate"]


def varied_losses(num_seq, length, rng):
    """MPJPE with a sequence level and frame noise; a third of the frames above 150 mm."""
    level = rng.uniform(40, 220, num_seq)
    return np.repeat(level, length) + rng.normal(0, 25, num_seq * length)


def test_a_monitor_equal_to_the_true_loss_is_perfect_on_every_statistic(tmp_path):
    rng = np.random.default_rng(1)
    seq = np.repeat(np.arange(8), 6)
    loss = varied_losses(8, 6, rng)
    data = write_split(tmp_path / "d", seq)
    scores = write_scores(tmp_path / "s.csv", {"oracle": {"badness": rng.normal(size=len(loss)),
                                                           "pred_mpjpe_mm": loss}})
    _, mons, stdout = diagnostics(tmp_path, data, write_losses(tmp_path / "l.csv", loss), scores,
                                  "--split", "all", "--bootstrap", "50")
    m = mons["oracle"]
    # The prediction column, not the (random) badness, is what is judged.
    assert m["score_source"] == "oracle_pred_mpjpe_mm"
    assert est(m, "r") == pytest.approx(1.0, abs=1e-12)
    assert est(m, "rho") == pytest.approx(1.0, abs=1e-12)
    assert est(m, "per_seq_r") == pytest.approx(1.0, abs=1e-12)
    assert est(m, "within_seq_r") == pytest.approx(1.0, abs=1e-12)
    assert est(m, "auroc_failure") == 1.0
    assert est(m, "reject_ratio") == pytest.approx(1.0, abs=1e-12)
    assert est(m, "reject_pct") == pytest.approx(est(m, "oracle_pct"), abs=1e-9) and est(m, "reject_pct") > 10
    assert "| oracle | pred | 48 (8) | 0 | 1.00 [1.00, 1.00] |" in stdout


def test_a_monitor_that_knows_only_the_sequence_means_separates_sequences_but_not_frames(tmp_path):
    # Loss = sequence level + (+a, −a, +a, −a); monitor = the same level + (+b, +b, −b, −b). The jitter has mean 0
    # in each sequence and is orthogonal to the loss's, so the per-sequence means agree exactly and the
    # within-sequence parts do not covary at all. (A monitor equal to the mean would have no within-sequence
    # variance: r undefined.)
    level = np.array([60.0, 200.0, 90.0, 300.0, 120.0, 30.0])
    seq = np.repeat(np.arange(len(level)), 4)
    loss = level[seq] + np.tile([20.0, -20.0, 20.0, -20.0], len(level))
    pred = level[seq] + np.tile([7.0, 7.0, -7.0, -7.0], len(level))
    data = write_split(tmp_path / "d", seq)
    scores = write_scores(tmp_path / "s.csv", {"seqmean": {"badness": pred}})
    _, mons, _ = diagnostics(tmp_path, data, write_losses(tmp_path / "l.csv", loss), scores,
                             "--split", "all", "--bootstrap", "0")
    m = mons["seqmean"]
    assert m["score_source"] == "seqmean_badness"
    assert est(m, "per_seq_r") == pytest.approx(1.0, abs=1e-12)
    assert est(m, "within_seq_r") == pytest.approx(0.0, abs=1e-9)
    assert 0.5 < est(m, "r") < 0.999  # the frame-level r comes from the sequence level alone


def test_causal_ema_does_not_change_earlier_values_when_future_frames_change():
    v = np.array([4.0, 1.0, 7.0, 2.0, 9.0, 3.0])
    ema = md.causal_ema(v, 0.3)
    # Unrolled: ema_t = (1 − a)^t·v_0 + sum over 1 <= k <= t of a·(1 − a)^(t − k)·v_k.
    unrolled = [0.7 ** t * v[0] + sum(0.3 * 0.7 ** (t - k) * v[k] for k in range(1, t + 1)) for t in range(len(v))]
    np.testing.assert_allclose(ema, unrolled, rtol=1e-12)
    for t in range(len(v) - 1):
        w = v.copy()
        w[t + 1:] = [100.0 + k for k in range(len(v) - t - 1)]
        changed = md.causal_ema(w, 0.3)
        np.testing.assert_array_equal(changed[:t + 1], ema[:t + 1])
        assert changed[t + 1] != ema[t + 1]
    run_mean = md.causal_running_mean(v)
    np.testing.assert_allclose(run_mean, [np.mean(v[:t + 1]) for t in range(len(v))])


def test_causal_averages_follow_the_frame_column_when_rows_are_shuffled():
    values = np.array([1.0, 5.0, 2.0, 8.0, 3.0, 6.0, 4.0])
    group = np.array([0, 0, 0, 1, 1, 1, 1])
    frame = np.array([0, 1, 2, 0, 1, 2, 3])
    in_order = md.per_sequence_causal(lambda x: md.causal_ema(x, 0.5), values, group, frame)
    np.testing.assert_allclose(in_order[:3], md.causal_ema(values[:3], 0.5))
    np.testing.assert_allclose(in_order[3:], md.causal_ema(values[3:], 0.5))
    perm = np.array([5, 2, 6, 0, 3, 1, 4])
    shuffled = md.per_sequence_causal(lambda x: md.causal_ema(x, 0.5), values[perm], group[perm], frame[perm])
    np.testing.assert_allclose(shuffled, in_order[perm])


def test_the_cli_ema_is_the_same_for_shuffled_rows(tmp_path):
    rng = np.random.default_rng(4)
    seq = np.repeat(np.arange(6), 8)
    frame = np.tile(np.arange(8), 6)
    loss = varied_losses(6, 8, rng)
    pred = loss + rng.normal(0, 40, len(loss))
    perm = rng.permutation(len(loss))
    results = []
    for name, order in (("sorted", np.arange(len(loss))), ("shuffled", perm)):
        data = write_split(tmp_path / name, seq[order], frame[order])
        scores = write_scores(tmp_path / f"{name}.csv", {"m": {"badness": pred[order]}})
        _, mons, _ = diagnostics(tmp_path, data, write_losses(tmp_path / f"{name}_l.csv", loss[order]), scores,
                                 "--split", "all", "--bootstrap", "0")
        results.append(mons["m"])
    for key in ("ema_r", "running_mean_r"):
        assert est(results[0], key) == pytest.approx(est(results[1], key), abs=1e-12)
    # The smoothing is real: the EMA's r is not the frame-level r.
    assert abs(est(results[0], "ema_r") - est(results[0], "r")) > 1e-3


def test_the_test_split_is_posewatchs_rule_on_sequences_of_unequal_length(tmp_path):
    # N = 12: train until 6 samples are assigned, validation until 7.2, test after. Groups in order of first
    # appearance: seq 4 (rows 0,1,3; starts at 0: train), seq 2 (rows 2,4,5; starts at 3 < 6: train, though it ends
    # past 6), seq 9 (rows 6,7; starts at 6: validation), the two seq −1 rows (each its own group, at 8 and 9:
    # test), seq 6 (rows 10,11; test). A sort by seq_id would put seq 2 first and give another split.
    seq = [4, 4, 2, 4, 2, 2, 9, 9, -1, -1, 6, 6]
    expected = [False] * 8 + [True] * 4
    assert md.split_mask(np.array(seq), "test").tolist() == expected
    assert md.split_mask(np.array(seq), "all").tolist() == [True] * 12
    assert md.sequence_groups(np.array(seq)).tolist() == [0, 0, 1, 0, 1, 1, 2, 2, 3, 4, 5, 5]
    # The CLI uses the same rows: 4 samples in 3 sequences.
    rng = np.random.default_rng(0)
    loss = rng.uniform(50, 250, len(seq))
    data = write_split(tmp_path / "d", seq)
    scores = write_scores(tmp_path / "s.csv", {"m": {"badness": loss}})
    doc, mons, _ = diagnostics(tmp_path, data, write_losses(tmp_path / "l.csv", loss), scores, "--bootstrap", "0")
    assert (doc["split"]["samples"], doc["split"]["sequences"]) == (4, 3)
    assert (mons["m"]["n_used"], mons["m"]["sequences_used"]) == (4, 3)


def test_auroc_of_the_turned_class_counts_ties_half():
    # Positives 0.4 and 0.8 against negatives 0.1, 0.4, 0.4: (1 + ½ + ½) + (1 + 1 + 1) = 5 of 6 pairs.
    score = np.array([0.1, 0.4, 0.4, 0.8, 0.4])
    turned = np.array([False, True, False, True, False])
    assert md.auroc(score, turned) == pytest.approx(5 / 6)
    assert np.isnan(md.auroc(score, np.zeros(5, dtype=bool)))


def test_the_cli_auroc_of_the_turned_class_and_na_without_failure_mode(tmp_path):
    seq = [0, 0, 1, 1, 2]
    loss = [100.0, 400.0, 80.0, 390.0, 120.0]
    modes = np.array(["none", "turned", "none", "turned", "collapsed_pose"], dtype="S16")  # bytes, as |S
    scores = write_scores(tmp_path / "s.csv", {"m": {"badness": [0.1, 0.4, 0.4, 0.8, 0.4]}})
    losses = write_losses(tmp_path / "l.csv", loss)
    doc, mons, stdout = diagnostics(tmp_path, write_split(tmp_path / "with", seq, failure_mode=modes), losses,
                                    scores, "--split", "all", "--bootstrap", "0")
    assert est(mons["m"], "auroc_turned") == pytest.approx(5 / 6)
    assert [(c["class"], c["count"]) for c in doc["failure_classes"]] == [("none", 2), ("turned", 2),
                                                                           ("collapsed_pose", 1)]
    assert doc["failure_classes"][1]["mean_loss"] == pytest.approx(395.0)
    lv = np.array(loss)
    assert doc["turned"]["variance_without"] == pytest.approx(np.var(lv[[0, 2, 4]]))
    assert doc["turned"]["sum_of_squares_share"] == pytest.approx(
        ((lv[[1, 3]] - lv.mean()) ** 2).sum() / ((lv - lv.mean()) ** 2).sum())
    _, mons, stdout = diagnostics(tmp_path, write_split(tmp_path / "without", seq), losses, scores,
                                  "--split", "all", "--bootstrap", "0")
    assert est(mons["m"], "auroc_turned") is None
    assert "(dataset.npz has no failure_mode)" in stdout
    row = next(line for line in stdout.splitlines() if line.startswith("| m |"))
    assert row.split(" | ")[11] == "n/a"  # the AUROC turned column


def test_bootstrap_intervals_are_over_sequences_reproducible_and_contain_the_estimate(tmp_path):
    rng = np.random.default_rng(7)
    seq = np.repeat(np.arange(30), 10)
    loss = varied_losses(30, 10, rng)
    pred = loss + rng.normal(0, 60, len(loss))
    data = write_split(tmp_path / "d", seq)
    losses = write_losses(tmp_path / "l.csv", loss)
    scores = write_scores(tmp_path / "s.csv", {"m": {"badness": pred}})
    a, ma, stdout = diagnostics(tmp_path, data, losses, scores, "--split", "all", "--bootstrap", "200", "--seed", "3")
    b, mb, _ = diagnostics(tmp_path, data, losses, scores, "--split", "all", "--bootstrap", "200", "--seed", "3")
    c, mc, _ = diagnostics(tmp_path, data, losses, scores, "--split", "all", "--bootstrap", "200", "--seed", "4")
    assert ma == mb and a["variance"] == b["variance"]
    assert ma["m"]["stats"]["r"]["lo"] != mc["m"]["stats"]["r"]["lo"]  # the seed is used
    assert "bootstrap over sequences" in stdout and "over sequences" in a["options"]["interval"]
    for key in ("r", "rho", "per_seq_r", "within_seq_r", "ema_r", "auroc_failure", "reject_pct"):
        s = ma["m"]["stats"][key]
        assert s["lo"] <= s["estimate"] <= s["hi"] and s["lo"] < s["hi"], key
    share = a["variance"]["between_share"]
    assert share["lo"] <= share["estimate"] <= share["hi"]


def test_bootstrap_resamples_whole_sequences():
    counts = md.bootstrap_counts(5, 100, 0)
    assert counts.shape == (101, 5)
    np.testing.assert_array_equal(counts[0], np.ones(5))  # row 0 is the estimate
    np.testing.assert_array_equal(counts[1:].sum(axis=1), np.full(100, 5))  # 5 sequences drawn each time
    assert (counts[1:] == 0).any() and (counts[1:] > 1).any()


def test_weighted_statistics_equal_those_of_the_expanded_sample():
    rng = np.random.default_rng(2)
    x = np.round(rng.normal(size=40), 1)  # rounded, so that there are ties
    y = x + np.round(rng.normal(size=40), 1)
    w = rng.integers(0, 4, size=40).astype(float)
    idx = np.repeat(np.arange(40), w.astype(int))
    xe, ye = x[idx], y[idx]

    def midranks(v):
        return np.array([(v < a).sum() + ((v == a).sum() + 1) / 2 for a in v])

    assert md.weighted_pearson(x, y, w)[0] == pytest.approx(np.corrcoef(xe, ye)[0, 1], abs=1e-12)
    assert md.weighted_spearman(x, y, w)[0] == pytest.approx(np.corrcoef(midranks(xe), midranks(ye))[0, 1], abs=1e-12)
    pos = y > 0.3
    brute = np.mean([(p > q) + 0.5 * (p == q) for p in xe[pos[idx]] for q in xe[~pos[idx]]])
    assert md.weighted_auroc(x, pos, w)[0] == pytest.approx(brute, abs=1e-12)


def test_invalid_rows_are_left_out_and_counted(tmp_path):
    rng = np.random.default_rng(3)
    seq = np.repeat(np.arange(5), 6)
    loss = varied_losses(5, 6, rng)
    valid = np.ones(len(loss), dtype=int)
    valid[[2, 11, 17]] = 0
    pred = loss.copy()
    pred[[2, 11, 17]] = 1e6  # would wreck r = 1 if these rows were used
    scores = write_scores(tmp_path / "s.csv", {"m": {"badness": pred, "valid": valid}})
    _, mons, stdout = diagnostics(tmp_path, write_split(tmp_path / "d", seq), write_losses(tmp_path / "l.csv", loss),
                                  scores, "--split", "all", "--bootstrap", "0")
    m = mons["m"]
    assert m["n_used"] == 27
    assert m["left_out"] == {"total": 3, "invalid": 3, "no_score": 0, "no_loss": 0}
    assert est(m, "r") == pytest.approx(1.0, abs=1e-12)
    assert "m: 3 left out: 3 invalid, 0 without a score, 0 without a true loss." in stdout


def test_mask_iou_is_oriented_so_that_a_good_monitor_is_positive(tmp_path):
    rng = np.random.default_rng(5)
    seq = np.repeat(np.arange(6), 5)
    iou = rng.uniform(0.1, 0.95, 30)
    data = write_split(tmp_path / "d", seq)
    losses = write_losses(tmp_path / "l.csv", np.full(30, 50.0), mask_iou=iou)
    scores = write_scores(tmp_path / "s.csv", {"pred": {"badness": rng.normal(size=30), "pred_mask_iou": iou},
                                               "bad": {"badness": 1.0 - iou}})
    doc, mons, _ = diagnostics(tmp_path, data, losses, scores, "--split", "all", "--loss", "mask_iou",
                               "--bootstrap", "0")
    assert doc["options"]["threshold"] == 0.5  # posewatch evaluate's Mask IoU default, not 150
    for name in ("pred", "bad"):
        assert est(mons[name], "r") == pytest.approx(1.0, abs=1e-12), name
        assert est(mons[name], "auroc_failure") == 1.0, name
        assert est(mons[name], "reject_ratio") == pytest.approx(1.0, abs=1e-12), name


@pytest.fixture
def inputs(tmp_path):
    seq = np.repeat(np.arange(4), 3)
    loss = np.linspace(50, 300, 12)
    return {"data": write_split(tmp_path / "d", seq), "losses": write_losses(tmp_path / "l.csv", loss),
            "scores": write_scores(tmp_path / "s.csv", {"m": {"badness": loss}}), "tmp": tmp_path, "loss": loss}


def args_of(i, **override):
    a = {"--data": i["data"], "--losses": i["losses"], "--scores": i["scores"], "--split": "all"}
    a.update(override)
    return [x for k, v in a.items() for x in (k, v)]


def refused(capsys, argv):
    assert md.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def test_a_score_shard_is_refused_pointing_to_merge_scores(inputs, capsys):
    shard = write_scores(inputs["tmp"] / "shard.csv", {"m": {"badness": inputs["loss"]}},
                         first_line='#{"shard":"0/2"}')
    err = refused(capsys, args_of(inputs, **{"--scores": shard}))
    assert shard in err and "posewatch merge-scores" in err


def test_a_scores_file_without_index_is_refused(inputs, capsys):
    path = inputs["tmp"] / "noindex.csv"
    path.write_text("row,m_badness,m_valid\n0,1.0,1\n")
    err = refused(capsys, args_of(inputs, **{"--scores": str(path)}))
    assert str(path) in err and "no 'index' column" in err


def test_a_data_directory_without_dataset_npz_is_refused(inputs, capsys):
    empty = inputs["tmp"] / "empty"
    empty.mkdir()
    err = refused(capsys, args_of(inputs, **{"--data": str(empty)}))
    assert f"--data {empty}" in err and "no dataset.npz" in err


def test_an_unknown_loss_is_refused(inputs, capsys):
    err = refused(capsys, args_of(inputs, **{"--loss": "pck"}))
    assert "--loss: expected one of mpjpe, rec, mask_iou, shape, found 'pck'" in err


def test_the_cli_exits_2_on_a_refusal_and_accepts_the_good_inputs(inputs):
    # The same inputs pass, so each refusal above is caused by its one broken input.
    assert "| m | badness | 12 (4) | 0 |" in run(args_of(inputs)).stdout
    p = run(args_of(inputs, **{"--split": "train"}), expect=2)
    assert p.stderr.strip() == "monitor-diagnostics: --split: expected one of test, all, found 'train'"


def test_the_json_is_written_whole_and_nan_as_null(inputs):
    out = inputs["tmp"] / "out.json"
    run(args_of(inputs) + ["--bootstrap", "20", "--json", str(out)])
    doc = json.loads(out.read_text())
    assert doc["schema"] == "posewatch.monitor_diagnostics/1"
    assert doc["monitors"][0]["stats"]["auroc_turned"]["estimate"] is None
    assert [p.name for p in inputs["tmp"].iterdir() if p.name.startswith(".monitor-diagnostics.")] == []
