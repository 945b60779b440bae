"""What the pages say is true: no stale result shown as current, no silent failure, a summary for
the run's own sheet, config problems named by key, README recipes that work as written.

Every test runs the real workflow (Snakefile, rules, local profile) in a copy of the repository on
one or two synthetic subjects.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pandas as pd
import pytest

from helpers import REPO, WORKFLOW_TIMEOUT_S, copy_repo, package_env, run_snakemake

pytestmark = pytest.mark.slow


def _summary(root: Path) -> pd.DataFrame:
    return pd.read_csv(root / "results/cohort/summary.csv", keep_default_na=False)


def _summary_headline(root: Path) -> str:
    html = (root / "results/cohort/summary.html").read_text(encoding="utf-8")
    return re.search(r'<div class="verdict[^"]*">([^<]*)', html).group(1)


CHAIN = ("model.json", "plan/plan.json", "cables.csv", "cables.json", "report.html")


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    root = copy_repo(tmp_path_factory.mktemp("trust"))
    # only the two required columns: every optional one absent (and so empty for every stage)
    (root / "config/subjects.tsv").write_text("subject\traw\nS01\traw/demo/S01.c3d\n")
    (root / "config/other.tsv").write_text("subject\traw\tnotes\nS02\tdemo/S02.trc\t\n")
    return root


def test_a_sheet_with_only_the_required_columns_runs_every_stage(work):
    done = run_snakemake(work)
    assert done.returncode == 0, done.stderr[-3000:]
    table = _summary(work)
    assert list(table["subject"]) == ["S01"] and list(table["status"]) == ["complete"]
    assert _summary_headline(work) == "1 complete, 0 failed, 0 stale"
    report = (work / "results/S01/report.html").read_text(encoding="utf-8")
    # the assumed geometry is inside the verdict box, as loud as the verdict
    verdict = re.search(r'<div class="verdict ok">(.*?)</div>', report).group(1)
    assert "PASS" in verdict and '<span class="warning">Warning: computed on the ASSUMED' in verdict
    html = (work / "results/cohort/summary.html").read_text(encoding="utf-8")
    assert "Robot geometry ASSUMED" in html and "pass (assumed geometry)" in html
    assert '<a href="../paper/report.html">' in html


def test_the_summary_belongs_to_the_run_s_sheet_even_with_nothing_to_do(work):
    other = run_snakemake(work, "--config", "cohort=config/other.tsv")  # an empty notes cell too
    assert other.returncode == 0, other.stderr[-3000:]
    assert list(_summary(work)["subject"]) == ["S02"]
    assert list(_summary(work)["status"]) == ["complete"]

    again = run_snakemake(work)  # every job of the default sheet is done already
    assert again.returncode == 0, again.stderr[-3000:]
    assert not re.search(r"^rule (ingest|model|plan|cables|report):", again.stderr, re.M)
    table = _summary(work)
    assert list(table["subject"]) == ["S01"] and list(table["status"]) == ["complete"]
    record = json.loads((work / "results/provenance.json").read_text())
    assert record["cohort_sheet"]["path"] == "config/subjects.tsv"


def test_a_failed_stage_leaves_no_stale_result_shown_as_current(work):
    raw = work / "raw/demo/S01.c3d"
    good = raw.read_bytes()
    try:
        raw.write_bytes(good[: len(good) // 3])  # the capture goes bad after a complete run
        failed = run_snakemake(work, "--keep-going")
        assert failed.returncode != 0
        row = _summary(work).iloc[0]
        assert (row["status"], row["stage"]) == ("failed", "ingest")
        assert row["reason"].startswith("ingest: raw/demo/S01.c3d: truncated or corrupt C3D")
        assert row["verdict"] == "" and row["amplitude_x_mm"] == ""
        assert _summary_headline(work) == "0 complete, 1 failed, 0 stale"
        # what came from the old capture is gone: nothing left to hand to the clinic
        for name in ("markers.parquet", "pelvis.parquet", *CHAIN):
            assert not (work / "results/S01" / name).exists(), name
        html = (work / "results/cohort/summary.html").read_text(encoding="utf-8")
        assert '<a href="../logs/S01/ingest.log">failed at ingest</a>' in html
        assert 'href="../S01/report.html"' not in html
    finally:
        raw.write_bytes(good)
    fixed = run_snakemake(work)
    assert fixed.returncode == 0, fixed.stderr[-3000:]
    assert list(_summary(work)["status"]) == ["complete"]


def test_results_changed_behind_the_workflow_s_back_are_stale(work):
    model = work / "results/S01/model.json"
    text = model.read_text()
    try:
        model.write_text(text.replace('"cycles_kept"', '"cycles_kept" ', 1))
        done = run_snakemake(work, "--rerun-triggers", "input")  # nothing re-runs on mtime
        row = _summary(work).iloc[0]
        assert row["status"] == "stale" and row["stage"] == "model", done.stderr[-2000:]
        assert row["reason"] == "model: results/S01/model.json changed after model ran"
        assert _summary_headline(work) == "0 complete, 0 failed, 1 stale"
    finally:
        model.write_text(text)


def test_config_problems_are_one_line_each_naming_the_key(work):
    bad = work / "config/bad.yaml"
    config = (work / "config/config.yaml").read_text()
    bad.write_text(
        config.replace("r2_min: 0.985", "r2_min: 1.5").replace(
            "drift_sigma: 3.0", "drift_sigma: 3.0\n  drift_sigmaa: 2"
        )
    )
    done = run_snakemake(work, "--configfile", "config/bad.yaml", "--dry-run")
    assert done.returncode == 2
    problems = [line for line in done.stderr.splitlines() if line.startswith("config/bad.yaml: ")]
    assert problems == [
        "config/bad.yaml: model.drift_sigmaa: unknown setting; did you mean drift_sigma?",
        "config/bad.yaml: model.r2_min: 1.5 is not allowed; use a number >= 0 and <= 1",
    ]
    assert "schema" not in done.stderr and "Traceback" not in done.stderr

    nested = run_snakemake(work, "--config", "model={r2_min: 0.99}", "--dry-run")
    assert nested.returncode == 0, nested.stderr[-2000:]
    assert "rule model:" in nested.stdout + nested.stderr  # the threshold's stage re-runs
    out_of_range = run_snakemake(work, "--config", "model={r2_min: 1.5}", "--dry-run")
    assert "--config: model.r2_min: 1.5 is not allowed" in out_of_range.stderr


def _recipe() -> list[str]:
    """The own-cohort recipe: the README's shell block after its ``recipe: own-cohort`` mark."""
    text = (REPO / "README.md").read_text(encoding="utf-8")
    block = re.search(r"<!-- recipe: own-cohort.*?-->\s*```sh\n(.*?)```", text, re.S)
    assert block, "README has no own-cohort recipe"
    return [line for line in block.group(1).splitlines() if line.strip()]


def test_the_readme_own_cohort_recipe_works_as_written(tmp_path):
    root = tmp_path / "repo"
    root.mkdir()
    shutil.copy2(REPO / "Makefile", root / "Makefile")
    shutil.copy2(REPO / "pyproject.toml", root / "pyproject.toml")
    os.utime(root / "pyproject.toml", (0, 0))  # never newer than the shared venv's stamp
    copy_repo(root, n_subjects=1)
    (root / ".venv").symlink_to(REPO / ".venv")  # the environment `make` would create
    capture = tmp_path / "from-the-lab" / "P01.c3d"
    capture.parent.mkdir()
    shutil.copy2(root / "raw/demo/S01.c3d", capture)
    env = package_env()
    env["PATH"] = "/usr/bin:/bin"  # nothing activated: make finds everything itself
    lines = _recipe()
    assert any("make run COHORT=" in line for line in lines)
    for line in lines:
        if "/path/to/" in line:  # the user's own capture: a demo one here
            line = line.replace("/path/to/", f"{capture.parent}/")
        done = subprocess.run(
            ["bash", "-c", line], cwd=root, env=env, capture_output=True, text=True,
            timeout=WORKFLOW_TIMEOUT_S,
        )  # fmt: skip
        assert done.returncode == 0, f"{line}\n{done.stderr[-3000:]}"
        if "CONFIG=" in line:  # the override reached the stage and the run's record
            model = json.loads((root / "results/P01/model.json").read_text())
            assert model["provenance"]["settings"]["r2_min"] == 0.99
            record = json.loads((root / "results/provenance.json").read_text())
            assert record["config"]["values"]["model"]["r2_min"] == 0.99
        if "make run" in line:
            table = _summary(root)
            assert list(table["subject"]) == ["P01"], line
            assert list(table["status"]) == ["complete"], line


def test_patient_captures_and_build_folders_are_git_ignored():
    def ignored(path: str) -> bool:
        check = subprocess.run(
            ["git", "check-ignore", "-q", "--no-index", path], cwd=REPO, capture_output=True
        )
        return check.returncode == 0

    for path in ("raw/patient.c3d", "raw/site-a/P01.trc", "raw/demo/S01.c3d", "build/x", "dist/x"):
        assert ignored(path), path
    assert not ignored("raw/README.md")
