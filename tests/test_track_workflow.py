"""The demo's SIMULATED robot runs through the workflow: a track job per run of the runs sheet,
an Execution section in the unit's report, a column in the cohort summary; a refused run is the
unit's failing stage, with its one-line reason."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from helpers import copy_repo, run_snakemake
from waistmodel.demo.robot_run import write_demo_runs

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def demo(tmp_path_factory) -> Path:
    root = copy_repo(tmp_path_factory.mktemp("runs"), n_subjects=3)
    write_demo_runs(root / "raw" / "demo", root / "config" / "robot.yaml")
    (root / "config" / "subjects.tsv").write_text(
        "subject\tsession\traw\nS01\t\traw/demo/S01.c3d\nS03\tpre\traw/demo/S03.csv\n"
    )
    runs = (root / "raw" / "demo" / "runs.tsv").read_text().splitlines()
    log = pd.read_csv(root / "raw/demo/runs/S01_r1/log.csv")
    log.iloc[: len(log) // 2].to_csv(root / "raw/demo/runs/S01_half.csv", index=False)
    runs.append("S01\t\tr2\traw/demo/runs/S01_half.csv\t\ta log that stops early")
    (root / "config" / "runs.tsv").write_text("\n".join(runs) + "\n")
    done = run_snakemake(root, "--config", "runs=config/runs.tsv")
    assert done.returncode != 0  # the run whose log stops early fails its job
    return root


def test_the_demo_runs_produce_their_execution_files(demo):
    results = demo / "results"
    for unit in ("S01", "S03/pre"):
        execution = json.loads((results / unit / "runs/r1/execution.json").read_text())
        assert execution["verdict"] == "pass" and len(execution["cables"]) == 4
        assert execution["platform"]["max_error_mm"] < 10.0
        truth = json.loads(
            (demo / "raw/demo/runs" / f"{unit.replace('/', '_')}_r1" / "truth.json").read_text()
        )
        assert execution["log_offset_s"] == pytest.approx(truth["log_offset_s"], abs=3e-3)
    assert (
        json.loads((results / "S03/pre/runs/r1/execution.json").read_text())["log"]["form"]
        == "ros2 bag"
    )
    report = (results / "S03/pre/report.html").read_text(encoding="utf-8")
    assert "Execution: recorded robot runs" in report and 'data-figure="execution-r1"' in report


def test_the_summary_has_the_runs_verdict_and_names_a_refused_run(demo):
    summary = pd.read_csv(demo / "results/cohort/summary.csv", keep_default_na=False)
    rows = {(r.subject, r.session): r for r in summary.itertuples()}
    assert rows[("S03", "pre")].execution_verdict == "pass"
    refused = rows[("S01", "")]
    assert refused.status == "failed" and refused.stage == "track-r2"
    assert "S01_half.csv" in refused.reason and "stops early" in refused.reason
    assert not (demo / "results/S01/runs/r2").exists()
