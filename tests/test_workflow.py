"""The workflow end to end on a small cohort with one corrupt subject."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from waistmodel.demo import synth
from waistmodel.provenance import sha256_file

ROOT = Path(__file__).resolve().parents[1]
SNAKEMAKE = [sys.executable, "-m", "snakemake"]


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """A copy of the workflow with a 3-subject cohort: two good subjects and one corrupt C3D."""
    work = tmp_path_factory.mktemp("workflow")
    shutil.copy(ROOT / "Snakefile", work)
    shutil.copytree(ROOT / "workflow", work / "workflow", ignore=shutil.ignore_patterns("src"))
    shutil.copytree(ROOT / "config", work / "config")
    synth.write_demo_cohort(work / "raw" / "demo", n_subjects=2, seed=2023)
    (work / "raw" / "demo" / "BAD.c3d").write_bytes(b"not a c3d file at all" * 20)
    rows = [
        "subject\traw\tnotes",
        "S01\traw/demo/S01.c3d\tSYNTHETIC",
        "S02\traw/demo/S02.trc\tSYNTHETIC",
        "BAD\traw/demo/BAD.c3d\tcorrupt on purpose",
    ]
    (work / "config" / "subjects.tsv").write_text("\n".join(rows) + "\n")
    return work


def run(work: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*SNAKEMAKE, "--cores", "2", *args], cwd=work, capture_output=True, text=True, timeout=900
    )


@pytest.mark.slow
def test_cohort_with_a_corrupt_subject(workdir):
    raw_before = {p.name: sha256_file(p) for p in (workdir / "raw" / "demo").iterdir()}
    done = run(workdir, "--keep-going")
    assert done.returncode != 0  # BAD failed ...
    for subject in ("S01", "S02"):  # ... and every other subject finished
        assert (workdir / "results" / subject / "report.html").stat().st_size > 100_000
    assert (workdir / "results" / "paper" / "comparison.csv").exists()
    assert not (workdir / "results" / "BAD").exists() or not any(
        (workdir / "results" / "BAD").iterdir()
    )  # no partial output
    log = (workdir / "results" / "logs" / "BAD" / "ingest.log").read_text().strip().splitlines()
    assert len(log) == 1 and log[0].startswith("waistmodel ingest: error: raw/demo/BAD.c3d")
    summary = pd.read_csv(workdir / "results" / "cohort" / "summary.csv")
    assert list(summary["status"]) == ["complete", "complete", "failed"]
    assert summary.loc[2, "reason"].startswith("ingest: raw/demo/BAD.c3d")
    assert {p.name: sha256_file(p) for p in (workdir / "raw" / "demo").iterdir()} == raw_before
    record = json.loads((workdir / "results" / "provenance.json").read_text())
    assert record["inputs"]["raw/demo/S01.c3d"] == raw_before["S01.c3d"]
    assert record["cohort_sheet"]["sha256"] == sha256_file(workdir / "config" / "subjects.tsv")
    assert record["dependencies"]["snakemake"].startswith("9.")
    assert "--keep-going" in record["command_line"] and record["created"]

    # nothing left to do for the good subjects; Snakemake's own report builds offline
    dry = run(workdir, "--dry-run", "results/S01/report.html", "results/S02/report.html")
    assert "Nothing to be done" in dry.stdout + dry.stderr
    targets = ["results/S01/report.html", "results/S02/report.html", "results/paper/report.html"]
    report = run(workdir, "--report", "report.html", *targets)
    assert report.returncode == 0, report.stderr[-2000:]
    assert (workdir / "report.html").stat().st_size > 100_000


def test_bad_sheet_stops_the_workflow_with_every_problem(tmp_path):
    shutil.copy(ROOT / "Snakefile", tmp_path)
    shutil.copytree(ROOT / "workflow", tmp_path / "workflow", ignore=shutil.ignore_patterns("src"))
    shutil.copytree(ROOT / "config", tmp_path / "config")
    (tmp_path / "raw").mkdir()
    (tmp_path / "config" / "subjects.tsv").write_text(
        "subject\traw\nS01\traw/none.c3d\nS01\t../outside.c3d\nbad/id\traw/x.c3d\n"
    )
    done = run(tmp_path, "--dry-run")
    assert done.returncode != 0
    text = done.stdout + done.stderr
    assert "4 problem(s)" in text
    assert "line 3: raw path '../outside.c3d' is outside" in text
    assert "line 4: subject: 'bad/id' is not allowed" in text
