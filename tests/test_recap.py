"""Every run ends with its recap: one line per failed or stale unit (the unit, stage, one-line
reason and log) and the summary page, printed after Snakemake's own output, from the workflow and
from ``make run``.

The tests run the real workflow (Snakefile, rules, local profile) in a copy of the repository on
two synthetic subjects, one of them with a wrong marker name.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from waistmodel.demo import synth

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
TIMEOUT_S = 900
SUMMARY = "summary: results/cohort/summary.html"


@pytest.fixture(scope="module")
def repo(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("recap")
    for name in ("Snakefile", "Makefile", "pyproject.toml"):
        shutil.copy2(REPO / name, root / name)
    os.utime(root / "pyproject.toml", (0, 0))  # never newer than the shared venv's stamp
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info")
    for folder in ("workflow", "config"):
        shutil.copytree(REPO / folder, root / folder, ignore=ignore)
    (root / ".venv").symlink_to(Path(sys.executable).parents[1])  # the venv running the tests
    synth.write_demo_cohort(root / "raw" / "demo", n_subjects=2, seed=2023)
    (root / "config/two.tsv").write_text(
        "subject\traw\tmarkers\n"
        "S01\tdemo/S01.c3d\t\n"
        "S02\tdemo/S02.trc\tfront=WaistFrnt,back=WaistBack,left=WaistLeft,right=WaistRight\n"
    )
    return root


def _env() -> dict[str, str]:
    return {
        **os.environ,
        "PYTHONPATH": str(REPO / "workflow" / "src"),
        "PATH": "/usr/bin:/bin",  # nothing activated
    }


def _run(root: Path, *command: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        list(command), cwd=root, env=_env(), capture_output=True, text=True, timeout=TIMEOUT_S
    )


def _last_lines(done: subprocess.CompletedProcess, n: int) -> list[str]:
    return [line for line in done.stderr.splitlines() if line.strip()][-n:]


def test_a_failed_unit_ends_the_run_with_its_recap(repo):
    done = _run(
        repo,
        sys.executable, "-m", "snakemake", "--profile", "workflow/profiles/local",
        "--config", "cohort=config/two.tsv",
    )  # fmt: skip
    assert done.returncode != 0
    failed, counts = _last_lines(done, 2)
    assert counts == f"1 of 2 units complete, 1 failed, 0 stale; {SUMMARY}"
    assert failed.startswith("S02: failed at ingest: ")
    assert "WaistFrnt" in failed and failed.endswith("(log: results/logs/S02/ingest.log)")
    assert (repo / "results/logs/S02/ingest.log").is_file()
    assert "WorkflowError" in done.stderr  # Snakemake's own words come before the recap


def test_make_run_ends_with_the_recap_too(repo):
    done = _run(repo, "make", "run", "COHORT=config/two.tsv")
    assert done.returncode != 0
    lines = _last_lines(done, 3)
    # "make:" or, when the tests themselves run under make (make test), "make[1]:"
    assert re.match(r"make(\[\d+\])?: \*\*\* \[Makefile", lines[-1]) and lines[-1].endswith(
        "Error 1"
    )
    assert lines[0].startswith("S02: failed at ingest: ")
    assert lines[1] == f"1 of 2 units complete, 1 failed, 0 stale; {SUMMARY}"


def test_a_complete_run_says_so_last(repo):
    sheet = repo / "config/two.tsv"
    sheet.write_text("subject\traw\nS01\tdemo/S01.c3d\nS02\tdemo/S02.trc\n")
    done = _run(repo, "make", "run", "COHORT=config/two.tsv")
    assert done.returncode == 0, done.stderr[-3000:]
    assert _last_lines(done, 1) == [f"2 units complete; {SUMMARY}"]


def test_a_failed_job_outside_the_units_is_named_first(repo):
    (repo / "config/two.tsv").write_text("subject\traw\nS01\tdemo/S01.c3d\nS02\tdemo/S02.trc\n")
    table = repo / "config/paper/table1_x.csv"
    good = table.read_bytes()
    try:
        table.write_text("not,the,paper\n1,2\n")  # the paper re-run fails; the units are done
        done = _run(
            repo,
            sys.executable, "-m", "snakemake", "--profile", "workflow/profiles/local",
            "--config", "cohort=config/two.tsv",
        )  # fmt: skip
        assert done.returncode != 0
        first, counts = _last_lines(done, 2)
        assert first.startswith(
            "a job outside the units failed: see its error above (Snakemake's log: "
        )
        assert counts == f"2 units complete; {SUMMARY}"
    finally:
        table.write_bytes(good)


def test_a_stale_unit_gets_its_line(repo):
    (repo / "config/two.tsv").write_text("subject\traw\nS01\tdemo/S01.c3d\nS02\tdemo/S02.trc\n")
    snakemake = (sys.executable, "-m", "snakemake", "--profile", "workflow/profiles/local")
    assert _run(repo, *snakemake, "--config", "cohort=config/two.tsv").returncode == 0
    model = repo / "results/S01/model.json"
    text = model.read_text(encoding="utf-8")
    try:
        model.write_text(text.replace('"cycles_kept"', '"cycles_kept" ', 1), encoding="utf-8")
        done = _run(
            repo, *snakemake, "--config", "cohort=config/two.tsv", "--rerun-triggers", "input"
        )
        assert _last_lines(done, 2) == [
            "S01: stale at model: results/S01/model.json changed after model ran "
            "(log: results/logs/S01/model.log)",
            f"1 of 2 units complete, 0 failed, 1 stale; {SUMMARY}",
        ]
    finally:
        model.write_text(text, encoding="utf-8")
