"""Tests of scripts/compare-reports.py on results files written here (schema posewatch.eval.results/1)."""
import importlib.util
import json
import os
import pathlib

import pytest

SCRIPT = pathlib.Path(__file__).resolve().parents[2] / "scripts" / "compare-reports.py"
spec = importlib.util.spec_from_file_location("compare_reports", SCRIPT)
cr = importlib.util.module_from_spec(spec)
spec.loader.exec_module(cr)


def stat(est, lo, hi):
    return {"estimate": est, "lo": lo, "hi": hi, "finite_replicates": 1000}


def results(datasets):
    return {"schema": "posewatch.eval.results/1", "options": {},
            "datasets": [{"name": name, "monitors": [{"name": m, "losses": {"mpjpe": {"pearson": s}}}
                                                     for m, s in mons]} for name, mons in datasets]}


def write(tmp_path, name, doc):
    p = tmp_path / name
    p.write_text(json.dumps(doc))
    return str(p)


def test_cells_are_the_reports_estimates_with_their_intervals_side_by_side(tmp_path, capsys):
    a = write(tmp_path, "a.json", results([("studio", [("atom", stat(0.57, 0.5, 0.63)), ("time", stat(0.48, 0.4, 0.55))])]))
    b = write(tmp_path, "b.json", results([("studio", [("atom", stat(0.21, 0.14, 0.29))])]))
    assert cr.main([f"sim={a}", f"hmr={b}"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0] == "| Monitor | studio: sim | studio: hmr |"
    assert lines[2] == "| ATOM | 0.57 [0.50, 0.63] | 0.21 [0.14, 0.29] |"
    # A monitor the second report lacks is a dash, not a number.
    assert lines[3] == "| TimeM | 0.48 [0.40, 0.55] | — |"


def test_undefined_statistic_is_na(tmp_path, capsys):
    a = write(tmp_path, "a.json", results([("street", [("canny", stat(None, None, None))])]))
    assert cr.main([f"x={a}"]) == 0
    assert "| CannyM | n/a |" in capsys.readouterr().out


@pytest.mark.parametrize("args, message", [
    (["nolabel"], "expected LABEL=PATH"),
    (["x=/nonexistent/results.json"], "no such file"),
    (["--loss", "nope", "x=y"], "--loss: expected one of"),
])
def test_bad_arguments_exit_2_with_a_message_naming_them(args, message, capsys):
    assert cr.main(args) == 2
    assert message in capsys.readouterr().err


def test_a_file_of_another_schema_is_rejected(tmp_path, capsys):
    p = write(tmp_path, "other.json", {"schema": "something/2", "datasets": []})
    assert cr.main([f"x={p}"]) == 2
    assert "field 'schema': expected 'posewatch.eval.results/1', found 'something/2'" in capsys.readouterr().err
