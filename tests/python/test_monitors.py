"""MonitorSuite / StreamState / FrameVerdict / score() against `posewatch score` on a synthetic split."""
import numpy as np
import pytest

import posewatch
from conftest import assert_same, cli_error, read_csv, run_cli

CLASSICAL = ["feature", "canny", "time"]


def value_columns(table):
    """Every column except the measured times."""
    return [c for c in table if not c.endswith("_ms")]


@pytest.fixture(scope="module")
def cli_scores(studio_split, tmp_root):
    out = tmp_root / "cli_scores.csv"
    run_cli("score", "--data", studio_split, "--monitors", "feature,canny,time,seg", "--seg-masks",
            studio_split / "masks", "--out", out)
    return read_csv(out)


@pytest.fixture(scope="module")
def py_scores(studio, studio_split):
    return posewatch.score(studio, monitors=CLASSICAL + ["seg"], seg_masks=studio_split / "masks", threads=2)


def test_score_equals_the_cli_score_csv(cli_scores, py_scores):
    assert list(py_scores) == list(cli_scores)
    assert py_scores.monitors == CLASSICAL + ["seg"]
    for c in value_columns(cli_scores):
        assert_same(py_scores[c], cli_scores[c], c)
    assert py_scores["canny_valid"].dtype == np.uint8 and py_scores["canny_valid"].sum() > 20
    assert np.isfinite(py_scores["seg_pred_mask_iou"]).sum() > 20


def test_score_table_writes_the_cli_csv(py_scores, cli_scores, tmp_dir):
    py_scores.write_csv(tmp_dir / "again.csv")
    again = read_csv(tmp_dir / "again.csv")
    for c in value_columns(cli_scores):
        assert_same(again[c], cli_scores[c], c, rtol=0, atol=0)
    assert py_scores.num_samples == 30 and "30 samples" in repr(py_scores)


def same_badness(a, b):
    return a.keys() == b.keys() and all(a[k] == b[k] or (np.isnan(a[k]) and np.isnan(b[k])) for k in a)


def frame_args(ds, i):
    s, p = ds.sample(i), ds.prediction(i)
    return dict(image=ds.image(i), center=s["center"], scale=s["scale"], pred_vertices=p["vertices"],
                pred_camera=p["camera"], pred_betas=p["betas"], person_id=s["seq_id"])


def test_evaluate_in_stream_order_equals_score(studio, py_scores):
    suite = posewatch.MonitorSuite(monitors=CLASSICAL, body_model=studio.body_model)
    assert suite.monitor_names == CLASSICAL
    states = {}
    for i in studio.sequence_order():
        a = frame_args(studio, i)
        state = states.setdefault(a["person_id"], posewatch.StreamState())
        v = suite.evaluate(state=state, **a)
        assert v.monitors == CLASSICAL and v.decision == "no_threshold" and not v.rejected
        for m in CLASSICAL:
            b = py_scores[f"{m}_badness"][i]
            assert (np.isnan(b) and np.isnan(v.badness[m])) or v.badness[m] == b, (m, i)
            assert v.valid[m] == bool(py_scores[f"{m}_valid"][i])
            assert v[m].valid == v.valid[m] and v[m].monitor == m
        assert v.total_ms >= v.prepare_ms > 0
        assert set(v.predicted["canny"]) == {"mask_iou", "mpjpe_mm", "rec_mm", "shape_mm"}


def test_evaluate_gives_the_same_verdict_for_any_memory_layout(studio):
    suite = posewatch.MonitorSuite(monitors=["feature", "canny"])
    a = frame_args(studio, 4)
    ref = suite.evaluate(**a)
    img = a["image"]
    padded = np.zeros((img.shape[0], img.shape[1] * 2, 3), np.uint8)
    padded[:, ::2] = img
    variants = [
        dict(image=np.asfortranarray(img)),              # copied (pixels not contiguous)
        dict(image=padded[:, ::2]),                      # strided columns: copied
        dict(image=np.ascontiguousarray(np.pad(img, ((0, 0), (0, 5), (0, 0))))[:, :-5]),  # row stride: a view
        dict(pred_vertices=np.asfortranarray(a["pred_vertices"]).astype(np.float64)),
        dict(center=list(a["center"]), pred_camera=tuple(a["pred_camera"])),
    ]
    for change in variants:
        v = suite.evaluate(**{**a, **change})
        assert same_badness(v.badness, ref.badness), change.keys()


def test_evaluate_batch_equals_evaluate_one_frame_at_a_time(studio):
    suite = posewatch.MonitorSuite(monitors=CLASSICAL)
    order = list(studio.sequence_order())
    frames = [frame_args(studio, i) for i in order]
    seq_states = {}
    serial = []
    for f in frames:
        serial.append(suite.evaluate(state=seq_states.setdefault(f["person_id"], posewatch.StreamState()), **f))
    batch_states = {k: posewatch.StreamState() for k in seq_states}
    batch = suite.evaluate_batch(
        [f["image"] for f in frames], np.stack([f["center"] for f in frames]),
        np.array([f["scale"] for f in frames]), np.stack([f["pred_vertices"] for f in frames]),
        np.stack([f["pred_camera"] for f in frames]), np.stack([f["pred_betas"] for f in frames]),
        np.array([f["person_id"] for f in frames]), [batch_states[f["person_id"]] for f in frames], threads=2)
    assert len(batch) == len(serial)
    for a, b in zip(serial, batch):
        assert a.badness.keys() == b.badness.keys()
        for m in a.badness:
            assert a.valid[m] == b.valid[m] and (a.badness[m] == b.badness[m] or not a.valid[m])


def test_evaluate_batch_without_person_ids_treats_every_person_as_unknown(studio):
    suite = posewatch.MonitorSuite(monitors=["time"])
    frames = [frame_args(studio, i) for i in range(6)]
    out = suite.evaluate_batch([f["image"] for f in frames], np.stack([f["center"] for f in frames]),
                               np.array([f["scale"] for f in frames]), np.stack([f["pred_vertices"] for f in frames]),
                               np.stack([f["pred_camera"] for f in frames]),
                               states=[posewatch.StreamState() for _ in frames])
    assert all(not v.valid["time"] and "person id" in v.reason["time"] for v in out)


def test_reject_rules_decide_and_say_why(studio):
    a = frame_args(studio, 0)
    v = posewatch.MonitorSuite(monitors=["canny"], reject={"canny": -1.0}).evaluate(**a)
    assert v.decision == "reject" and v.rejected and "canny" in v.decision_reason
    v = posewatch.MonitorSuite(monitors=["canny"], reject=[("canny", 2.0)]).evaluate(**a)
    assert v.decision == "accept" and not v.rejected
    # TimeM without a state cannot judge: invalid with a reason, and rejected by a rule on it.
    v = posewatch.MonitorSuite(monitors=["time"], reject={"time": 1.0}).evaluate(**a)
    assert not v.valid["time"] and v.reason["time"] and np.isnan(v.badness["time"]) and v.rejected


def test_evaluate_image_equals_evaluate_person_by_person(studio):
    # Five people in one image (the boxes and meshes of five samples over sample 0's image), twice in a row so that
    # TimeM compares each person with their own previous frame.
    suite = posewatch.MonitorSuite(monitors=CLASSICAL)
    image = studio.image(0)
    people = [frame_args(studio, i) for i in (0, 1, 2, 3, 5)]
    ids = np.arange(len(people)) + 10
    serial_states = [posewatch.StreamState() for _ in people]
    batch_states = [posewatch.StreamState() for _ in people]
    for _ in range(2):
        serial = [suite.evaluate(**{**a, "image": image, "person_id": int(ids[k])}, state=serial_states[k])
                  for k, a in enumerate(people)]
        batch = suite.evaluate_image(image, np.stack([a["center"] for a in people]),
                                     np.array([a["scale"] for a in people]),
                                     np.stack([a["pred_vertices"] for a in people]),
                                     np.stack([a["pred_camera"] for a in people]),
                                     np.stack([a["pred_betas"] for a in people]), ids, batch_states, threads=2)
        assert len(batch) == len(people)
        for a, b in zip(serial, batch):
            for m in CLASSICAL:
                assert a.valid[m] == b.valid[m], m
                if a.valid[m]:
                    assert abs(a.badness[m] - b.badness[m]) <= 1e-6 * max(1.0, abs(a.badness[m])), m
    assert all(v.valid["time"] for v in batch), "the second frame of each track is judged"
    with pytest.raises(posewatch.InvalidArgumentError, match="states: expected 5"):
        suite.evaluate_image(image, np.stack([a["center"] for a in people]), np.array([a["scale"] for a in people]),
                             np.stack([a["pred_vertices"] for a in people]),
                             np.stack([a["pred_camera"] for a in people]), states=[posewatch.StreamState()])


def write_rules(path, rules):
    import json
    path.write_text(json.dumps({"schema": "posewatch.reject_rules/1", "rules": rules}))
    return path


def test_a_rules_file_decides_as_score_reject_and_its_domain_bins_follow_the_domain(studio, studio_split, tmp_dir,
                                                                                   py_scores):
    canny = float(np.nanmedian(py_scores["canny_badness"]))
    feature = float(np.nanmedian(py_scores["feature_badness"]))
    rules = write_rules(tmp_dir / "rules.json", [
        {"monitor": "canny", "max_badness": canny, "reject_if_invalid": True, "bin": {"feature": "all"},
         "guarantee": "test"},
        {"monitor": "feature", "max_badness": feature, "reject_if_invalid": True,
         "bin": {"feature": "domain", "domain": "street"}, "guarantee": ""}])
    run_cli("score", "--data", studio_split, "--monitors", ",".join(CLASSICAL), "--reject", rules,
            "--out", tmp_dir / "cli.csv")
    import csv
    with open(tmp_dir / "cli.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    cli = {"decision": [r["decision"] for r in rows], "decision_reason": [r["decision_reason"] for r in rows]}
    loaded = posewatch.RejectRules.load(rules)
    assert len(loaded) == 2 and loaded.rules[1]["bin"] == "domain street" and "2 rule(s)" in repr(loaded)
    for reject in (rules, loaded):
        table = posewatch.score(studio, monitors=CLASSICAL, reject=reject, threads=2)
        assert list(table["decision"]) == list(cli["decision"])
        assert list(table["decision_reason"]) == list(cli["decision_reason"])
    # The same rules in a suite, frame by frame in stream order: the CLI's decision for every frame.
    suite = posewatch.MonitorSuite(monitors=CLASSICAL, reject=loaded, domain="studio")
    states = {}
    for i in studio.sequence_order():
        a = frame_args(studio, i)
        v = suite.evaluate(state=states.setdefault(a["person_id"], posewatch.StreamState()), **a)
        assert v.decision == cli["decision"][i], i
    # In the street domain the feature rule applies as well: never fewer rejections, here more.
    street = posewatch.score(studio, monitors=CLASSICAL, reject=rules, domain="street", threads=2)
    n_studio = sum(d == "reject" for d in cli["decision"])
    n_street = sum(d == "reject" for d in street["decision"])
    assert n_street > n_studio > 0


def test_rules_file_errors_name_the_file(tmp_dir):
    with pytest.raises(posewatch.NotFoundError, match="no_rules.json"):
        posewatch.RejectRules.load(tmp_dir / "no_rules.json")
    bad = write_rules(tmp_dir / "bad_rules.json", [{"monitor": "canny", "max_badness": "high"}])
    with pytest.raises(posewatch.Error, match="bad_rules.json"):
        posewatch.RejectRules.load(bad)
    with pytest.raises(posewatch.Error, match="bad_rules.json"):
        posewatch.MonitorSuite(monitors=["canny"], reject=bad)


def test_bad_frames_are_verdicts_not_errors(studio):
    suite = posewatch.MonitorSuite(monitors=["canny"])
    a = frame_args(studio, 0)
    v = suite.evaluate(**{**a, "pred_camera": [-0.5, 0.0, 0.0]})
    assert not v.frame_valid and "camera" in v.frame_reason and not v.valid["canny"]
    v = suite.evaluate(**{**a, "image": None})
    assert not v.valid["canny"]


def test_evaluate_argument_errors_name_the_argument(studio):
    suite = posewatch.MonitorSuite(monitors=CLASSICAL)
    a = frame_args(studio, 0)
    V = studio.body_model.num_vertices
    cases = [
        (dict(pred_vertices=a["pred_vertices"][:100]),
         f"pred_vertices: expected a float array of shape [{V},3], found float32 array of shape (100, 3)"),
        (dict(image=a["image"].astype(np.float32)), "image: expected a uint8 image of shape [H,W] or [H,W,C]"),
        (dict(pred_camera=np.zeros(4)), "pred_camera: expected a float array of shape [3], found float64 array "
                                        "of shape (4,)"),
        (dict(pred_betas=np.zeros((2, 10), np.float32)), "pred_betas: expected a float array of shape [B]"),
        (dict(state="stream 1"), "state: expected a posewatch.StreamState or None, found str"),
        (dict(scale="big"), "scale: expected a number"),
    ]
    for change, message in cases:
        with pytest.raises(posewatch.InvalidArgumentError) as e:
            suite.evaluate(**{**a, **change})
        assert message in str(e.value), (message, str(e.value))
    with pytest.raises(posewatch.InvalidArgumentError, match="images: expected 3 images"):
        suite.evaluate_batch([a["image"]] * 2, np.zeros((3, 2)), np.ones(3), np.stack([a["pred_vertices"]] * 3),
                             np.zeros((3, 3)))


def test_suite_configuration_errors_are_the_cli_messages(studio_split, tmp_dir):
    with pytest.raises(posewatch.StatusError) as e:
        posewatch.MonitorSuite(monitors=["feature", "bogus"])
    assert e.value.code == "UNAVAILABLE"
    cli = cli_error("score", "--data", studio_split, "--monitors", "feature,bogus", "--out", tmp_dir / "s.csv")
    assert str(e.value) == cli
    with pytest.raises(posewatch.InvalidArgumentError, match="'seg' needs seg_masks=PATH or seg_model=FILE"):
        posewatch.MonitorSuite(monitors=["seg"])
    with pytest.raises(posewatch.InvalidArgumentError, match="monitors: 'canny' is listed twice"):
        posewatch.MonitorSuite(monitors="canny,canny")
    with pytest.raises(posewatch.InvalidArgumentError, match="INVALID_ARGUMENT"):
        posewatch.MonitorSuite(monitors=["canny"], reject={"feature": 0.5})
    with pytest.raises(posewatch.NotFoundError):
        posewatch.MonitorSuite(monitors=["seg"], seg_masks=tmp_dir / "no_masks")


def test_atom_needs_a_model_file_and_without_libtorch_says_so(tmp_dir):
    with pytest.raises(posewatch.InvalidArgumentError, match="'atom' needs atom=FILE"):
        posewatch.MonitorSuite(monitors=["atom"])
    if posewatch.WITH_LEARN:
        with pytest.raises(posewatch.Error):
            posewatch.MonitorSuite(monitors=["canny"], atom=str(tmp_dir / "missing.pt"))
    else:
        with pytest.raises(posewatch.StatusError) as e:
            posewatch.MonitorSuite(monitors=["canny"], atom=str(tmp_dir / "missing.pt"))
        assert e.value.code == "UNAVAILABLE" and "LibTorch" in str(e.value)


def test_ema_takes_the_clis_names_and_says_what_is_wrong_in_python_terms():
    with pytest.raises(posewatch.InvalidArgumentError, match="ema 'canny': 'canny' is not a running atom monitor"):
        posewatch.MonitorSuite(monitors=["canny"], ema=["canny"])
    with pytest.raises(posewatch.InvalidArgumentError, match="expected NAME or NAME=ALPHA"):
        posewatch.MonitorSuite(monitors=["canny"], ema="probe=fast")
    with pytest.raises(posewatch.InvalidArgumentError, match="'probe' is not a running atom monitor"):
        posewatch.MonitorSuite(monitors=["canny"], ema={"probe": 0.5})


def test_feature_levels_score_as_the_cli_does(studio, studio_split, tmp_dir):
    out = tmp_dir / "levels3.csv"
    run_cli("score", "--data", studio_split, "--monitors", "feature", "--feature-levels", "3", "--out", out)
    cli = read_csv(out)
    py = posewatch.score(studio, monitors=["feature"], feature_levels=3)
    assert_same(py["feature_badness"], cli["feature_badness"], "feature_badness")
    default = posewatch.score(studio, monitors=["feature"])
    assert not np.array_equal(np.nan_to_num(default["feature_badness"]), np.nan_to_num(py["feature_badness"]))
    with pytest.raises(posewatch.InvalidArgumentError, match="orb_levels"):
        posewatch.MonitorSuite(monitors=["feature"], feature_levels=0)
