"""posewatch.evaluate against `posewatch evaluate`: the same tables, results.json and report."""
import json
import pathlib

import numpy as np
import pytest

import posewatch
from conftest import run_cli

MONITORS = ["feature", "canny", "time"]


@pytest.fixture(scope="module")
def score_tables(studio_split, street_split):
    return [posewatch.score(str(split), monitors=MONITORS, threads=2) for split in (studio_split, street_split)]


@pytest.fixture(scope="module")
def cli_report(studio_split, street_split, score_tables, tmp_root):
    """`posewatch evaluate` on the CSVs of the same score tables."""
    out = tmp_root / "cli_report"
    csvs = []
    for k, t in enumerate(score_tables):
        csvs.append(tmp_root / f"eval_scores_{k}.csv")
        t.write_csv(csvs[-1])
    run_cli("evaluate", "--data", studio_split, "--data", street_split, "--scores", csvs[0], "--scores", csvs[1],
            "--out", out, "--bootstrap", 50, "--no-report")
    return out, csvs


def test_evaluate_gives_the_cli_tables_and_results(studio_split, street_split, cli_report, tmp_dir):
    cli_out, csvs = cli_report
    r = posewatch.evaluate([str(studio_split), street_split], [str(csvs[0]), csvs[1]], out=tmp_dir / "py",
                           bootstrap=50, report=False)
    assert r["markdown"] == (cli_out / "tables.md").read_text()
    assert r["results"] == json.loads((cli_out / "results.json").read_text())
    assert r["report"] is None and pathlib.Path(r["results_json"]).exists()
    t1 = r["tables"]["table1"]
    assert "Pearson" in t1["title"] and t1["rows"][:3] == ["FeatureM", "CannyM", "TimeM"]
    for col in t1["columns"]:
        values = t1["values"][col]
        assert values.dtype == np.float64 and len(values) == len(t1["rows"]) == len(t1["text"][col])
        assert t1["best"][col].dtype == bool
    # Table I's cell = the Pearson estimate of results.json, rounded to the table's 2 decimals.
    studio = r["results"]["datasets"][0]
    canny = [m for m in studio["monitors"] if m["name"] == "canny"][0]
    col = [c for c in t1["columns"] if c.startswith(studio["name"]) and c.endswith("MPJPE")][0]
    assert t1["values"][col][1] == pytest.approx(round(canny["losses"]["mpjpe"]["pearson"]["estimate"], 2))
    assert "Table III" in r["brief_markdown"]


def test_evaluate_takes_score_tables_and_datasets_and_writes_the_report(studio, street_split, score_tables,
                                                                        cli_report, tmp_dir):
    cli_out, _ = cli_report
    r = posewatch.evaluate([studio, street_split], score_tables, out=tmp_dir / "report", bootstrap=50,
                           gallery=2, run_info={"who": "pytest"})
    assert r["markdown"] == (cli_out / "tables.md").read_text()
    html = pathlib.Path(r["report"]).read_text()
    assert "pytest" in html and "Table I" in html
    assert sorted(p.name for p in (tmp_dir / "report" / "scores").iterdir()) == ["data1_1.csv", "data2_1.csv"]


def test_evaluate_argument_errors(studio_split, score_tables, tmp_dir):
    with pytest.raises(posewatch.InvalidArgumentError, match=r"scores: expected one entry per dataset \(2\), found 1"):
        posewatch.evaluate([studio_split, studio_split], [score_tables[0]], out=tmp_dir)
    with pytest.raises(posewatch.InvalidArgumentError, match="has 15 rows, the dataset has 30 samples"):
        posewatch.evaluate(studio_split, score_tables[1], out=tmp_dir, report=False)
    with pytest.raises(posewatch.InvalidArgumentError, match="worst"):
        posewatch.evaluate(studio_split, score_tables[0], out=tmp_dir, invalid="sometimes", report=False)


# evaluate()'s keyword defaults are those of the library's EvaluateRequest (evaluate_defaults()), and so are the
# defaults `posewatch evaluate --help` shows: the three front ends read one struct.
FLAG_OF_KEYWORD = {"reject_fraction": "--reject-fraction", "mpjpe_fail_mm": "--mpjpe-fail-mm", "iou_fail": "--iou-fail",
                   "bootstrap": "--bootstrap", "seed": "--seed", "invalid": "--invalid", "gallery": "--gallery",
                   "gallery_monitor": "--gallery-monitor"}


def keyword_defaults(doc):
    """{keyword: default} of the signature on the first line of a pybind11 docstring (builtins have no
    inspect.signature)."""
    import ast
    first = doc.strip().splitlines()[0]
    tree = ast.parse("def " + first + ": pass")
    args = tree.body[0].args
    out = {}
    positional = args.posonlyargs + args.args
    for a, d in zip(positional[len(positional) - len(args.defaults):], args.defaults):
        out[a.arg] = ast.literal_eval(d)
    for a, d in zip(args.kwonlyargs, args.kw_defaults):
        if d is not None:
            out[a.arg] = ast.literal_eval(d)
    return out


def default_mismatches(doc, defaults):
    """{keyword: (signature's default, library's default)} where they differ or the signature lacks one."""
    signature = keyword_defaults(doc)
    missing = object()
    return {k: (signature.get(k, missing), v) for k, v in defaults.items() if signature.get(k, missing) != v}


def test_evaluate_keyword_defaults_are_the_library_request_defaults():
    defaults = posewatch.evaluate_defaults()
    assert set(defaults) == set(FLAG_OF_KEYWORD) | {"report"}
    assert defaults["reject_fraction"] == 0.2 and defaults["invalid"] == "worst" and defaults["report"] is True
    assert default_mismatches(posewatch.evaluate.__doc__, defaults) == {}


def test_a_keyword_default_that_drifts_from_the_library_is_reported():
    import re
    doc = re.sub(r"(reject_fraction: float = )[^,]+", r"\g<1>0.25", posewatch.evaluate.__doc__, count=1)
    assert doc != posewatch.evaluate.__doc__
    mismatches = default_mismatches(doc, posewatch.evaluate_defaults())
    assert list(mismatches) == ["reject_fraction"] and mismatches["reject_fraction"][0] == 0.25


def test_the_cli_shows_the_library_request_defaults():
    import re
    text = run_cli("evaluate", "--help").stdout
    defaults = posewatch.evaluate_defaults()
    for keyword, flag in FLAG_OF_KEYWORD.items():
        m = re.search(re.escape(flag) + r" [^\n]*?=(\S+)", text)
        assert m, f"{flag} shows no default in:\n{text}"
        assert type(defaults[keyword])(m.group(1)) == defaults[keyword], (flag, m.group(1))
