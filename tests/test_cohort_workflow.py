"""Real cohorts through the workflow: trials pooled into a unit, sessions with a progress page,
exclusions by hand; a sheet without the new columns gives the same outputs; adding a trial
re-runs only its unit."""

from __future__ import annotations

import dataclasses
import json
import shutil
import sys
from pathlib import Path

import pandas as pd
import pytest

from helpers import copy_repo, run_snakemake
from waistmodel.demo import synth
from waistmodel.demo.writers import write_trial

sys.path.insert(0, str(Path(__file__).resolve().parent / "slurm"))
from compare_outputs import compare_trees

pytestmark = pytest.mark.slow

COLUMNS = "subject\tsession\ttrial\traw\tstatic\texclude_cycles\tnotes"


def _sheet(root: Path, rows: list[str], name: str = "subjects.tsv") -> None:
    (root / "config" / name).write_text("\n".join([COLUMNS, *rows]) + "\n", encoding="utf-8")


@pytest.fixture(scope="module")
def cohort(tmp_path_factory) -> Path:
    root = copy_repo(tmp_path_factory.mktemp("cohort"), n_subjects=3)
    demo = root / "raw" / "demo"
    spec = synth.demo_specs(3)[0]  # S01: a second trial of the same volunteer, another seed
    again = synth.simulate(dataclasses.replace(spec, seed=spec.seed + 100))
    write_trial(demo / "S01_t2.c3d", again["time_s"], again["labels"], again["points_mm"])
    _sheet(
        root,
        [
            "S01\t\tt1\traw/demo/S01.c3d\t\t3\tfirst trial",
            "S01\t\tt2\traw/demo/S01_t2.c3d\t\t\t",
            "S02\tpre\t\traw/demo/S02.trc\t\t\t",
            "S02\tpost\t\traw/demo/S02_t2.trc\traw/demo/S02_static.trc\t2;4\tafter four weeks",
        ],
    )
    done = run_snakemake(root)
    assert done.returncode == 0, done.stderr[-3000:]
    return root


def test_trials_of_a_unit_are_pooled_and_sessions_get_a_progress_page(cohort):
    results = cohort / "results"
    for trial in ("t1", "t2"):
        assert (results / "S01" / "trials" / trial / "pelvis.parquet").is_file()
    assert not (results / "S01" / "pelvis.parquet").exists()
    model = json.loads((results / "S01" / "model.json").read_text())
    assert model["trials"] == ["t1", "t2"] and model["excluded_cycles"] == {"t1": [3]}
    cycles = pd.read_csv(results / "S01" / "cycles.csv", dtype={"trial": str})
    assert set(cycles["trial"]) == {"t1", "t2"}
    excluded = cycles[(cycles["trial"] == "t1") & (cycles["cycle"] == 3)]
    assert (excluded["reason"] == "excluded in the cohort sheet").all()
    for session in ("pre", "post"):
        assert (results / "S02" / session / "report.html").stat().st_size > 100_000
    page = (results / "S02" / "progress.html").read_text(encoding="utf-8")
    assert '<a href="pre/report.html">pre</a>' in page and '<a href="post/report.html">post' in page
    # the post session's trial starts in motion: its subject frame came from the static trial
    from waistmodel.outputs import read_parquet

    pelvis, meta = read_parquet(results / "S02" / "post" / "pelvis.parquet")
    assert (
        meta["frame_source"]["path"] == "raw/demo/S02_static.trc" and not pelvis["standing"].any()
    )
    summary = pd.read_csv(results / "cohort" / "summary.csv", keep_default_na=False)
    assert list(zip(summary["subject"], summary["session"], strict=True)) == [
        ("S01", ""),
        ("S02", "pre"),
        ("S02", "post"),
    ]
    assert list(summary["status"]) == ["complete"] * 3 and list(summary["trials"]) == [2, 1, 1]
    report = (results / "S01" / "report.html").read_text(encoding="utf-8")
    assert "Trial t1" in report and "Trial t2" in report and "coordinator" in report


def test_adding_a_trial_reruns_only_its_unit(cohort):
    shutil.copy(cohort / "raw/demo/S03.csv", cohort / "raw/demo/S02_pre2.csv")
    sheet = (cohort / "config/subjects.tsv").read_text().splitlines()
    sheet.insert(4, "S02\tpre\t2\traw/demo/S02_pre2.csv\t\t\t")
    (cohort / "config/subjects.tsv").write_text("\n".join(sheet) + "\n")
    dry = run_snakemake(cohort, "--dry-run")
    jobs = [line.split("=")[-1] for line in dry.stdout.splitlines() if "wildcards:" in line]
    # the unit's two trials (a unit of two trials keeps them apart) and its later stages
    assert "S02/pre/trials/2" in jobs and "S02/pre" in jobs, jobs
    assert all(job.startswith("S02/pre") for job in jobs), jobs


def test_a_sheet_without_the_new_columns_gives_the_same_outputs(tmp_path):
    (tmp_path / "old").mkdir()
    (tmp_path / "new").mkdir()
    old = copy_repo(tmp_path / "old", n_subjects=1)
    new = copy_repo(tmp_path / "new", n_subjects=1)
    (old / "config/subjects.tsv").write_text("subject\traw\tnotes\nS01\traw/demo/S01.c3d\tn\n")
    _sheet(new, ["S01\t\t\traw/demo/S01.c3d\t\t\tn"])
    for root in (old, new):
        done = run_snakemake(root, "--until", "report")
        assert done.returncode == 0, done.stderr[-3000:]
        shutil.rmtree(root / "results" / "cohort", ignore_errors=True)  # names its sheet
    (old / "results/provenance.json").unlink(missing_ok=True)
    (new / "results/provenance.json").unlink(missing_ok=True)
    compared, problems = compare_trees(old / "results", new / "results")
    assert problems == [] and compared > 10
