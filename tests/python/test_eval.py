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
