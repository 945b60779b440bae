"""Incremental runs of the workflow: new subjects, changed thresholds, interrupted runs.

Each test runs the real Snakefile (with the local profile) in a copy of the repository on a
3-subject synthetic cohort, only up to the ingest stage (``--until ingest``) so that it stays fast
whichever later stages exist. What was scheduled is read from Snakemake's dry-run output; what was
(not) redone, from the outputs' modification times.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from helpers import copy_repo, package_env, run_snakemake

pytestmark = pytest.mark.slow  # end-to-end workflow runs, about 40 s for the file

REPO = Path(__file__).resolve().parents[1]
N_SUBJECTS = 3
RUN_TIMEOUT_S = 120


def _copy_repo(dest: Path) -> Path:
    """The workflow's files in ``dest`` with a 3-subject demo cohort."""
    return copy_repo(dest, n_subjects=N_SUBJECTS)


def _write_sheet(root: Path, subjects: list[str]) -> None:
    """config/subjects.tsv with the demo generator's rows for ``subjects``, in that order."""
    lines = (root / "raw/demo/subjects.tsv").read_text(encoding="utf-8").splitlines()
    rows = {line.split("\t", 1)[0]: line for line in lines[1:]}
    text = "\n".join([lines[0], *(rows[s] for s in subjects)]) + "\n"
    (root / "config/subjects.tsv").write_text(text, encoding="utf-8")


def _snakemake(root: Path, *args: str, check: bool = True) -> subprocess.CompletedProcess:
    """The workflow in the copy ``root``, run by the copy's own package (a test edits it)."""
    result = run_snakemake(root, *args, timeout_s=RUN_TIMEOUT_S, package=root)
    if check and result.returncode != 0:
        pytest.fail(f"{' '.join(args)} failed ({result.returncode}):\n{result.stderr[-4000:]}")
    return result


def _planned(root: Path, *targets: str) -> dict[tuple[str, str], str]:
    """Dry run: {(rule, subject): reason} of every per-subject job Snakemake would run."""
    text = _snakemake(root, "--dry-run", *targets).stdout
    planned: dict[tuple[str, str], str] = {}
    rule, reason = None, ""
    for line in text.splitlines():
        if match := re.match(r"^\s*(?:local)?rule (\w+):", line):
            rule, reason = match.group(1), ""
        elif match := re.match(r"^\s*reason: (.*)", line):
            reason = match.group(1)
        elif (match := re.match(r"^\s*wildcards: .*\b(?:unit|folder)=([\w/-]+)", line)) and rule:
            planned[(rule, match.group(1))] = reason
    return planned


def _outputs(root: Path, subject: str) -> dict[str, int]:
    """{file: mtime_ns} of a subject's ingest outputs."""
    folder = root / "results" / subject
    return {p.name: p.stat().st_mtime_ns for p in sorted(folder.glob("*.parquet"))}


def _set_config_value(root: Path, section: str, key: str, value: str) -> None:
    """Change one ``key:`` line inside ``section:`` of the copy's config/config.yaml."""
    path = root / "config/config.yaml"
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    inside = False
    for i, line in enumerate(lines):
        if re.match(r"^\w", line):
            inside = line.startswith(f"{section}:")
        elif inside and re.match(rf"^\s+{key}:", line):
            indent = line[: len(line) - len(line.lstrip())]
            lines[i] = f"{indent}{key}: {value}\n"
            path.write_text("".join(lines), encoding="utf-8")
            return
    raise AssertionError(f"no {section}.{key} in {path}")


@pytest.fixture
def cohort(tmp_path: Path) -> tuple[Path, list[str]]:
    root = _copy_repo(tmp_path)
    lines = (root / "raw/demo/subjects.tsv").read_text(encoding="utf-8").splitlines()
    subjects = [line.split("\t", 1)[0] for line in lines[1:]]
    assert len(subjects) == N_SUBJECTS
    return root, subjects


def test_adding_subjects_runs_only_their_jobs(cohort):
    root, subjects = cohort
    first, new = subjects[:-1], subjects[-1]
    _write_sheet(root, first)
    _snakemake(root, "--until", "ingest")
    before = {s: _outputs(root, s) for s in first}
    assert all(before.values()), "the first run wrote no ingest outputs"
    assert _planned(root, "--until", "ingest") == {}, "a finished cohort is not up to date"
    pending = set(_planned(root))  # the later stages of the first subjects, if there are any

    _write_sheet(root, subjects)
    added = set(_planned(root)) - pending
    assert ("ingest", new) in added
    assert {s for _, s in added} == {new}, f"jobs of old subjects added: {sorted(added)}"
    assert pending <= set(_planned(root))
    assert set(_planned(root, "--until", "ingest")) == {("ingest", new)}

    _snakemake(root, "--until", "ingest")
    assert {s: _outputs(root, s) for s in first} == before, "finished subjects were redone"
    assert _outputs(root, new)


def test_changed_threshold_reruns_exactly_the_affected_stage(cohort):
    root, subjects = cohort
    _write_sheet(root, subjects)
    _snakemake(root, "--until", "ingest")

    # a later stage's threshold: no ingest job is affected (each stage's params carry only its
    # own config section)
    _set_config_value(root, "model", "r2_min", "0.9")
    assert not [job for job in _planned(root) if job[0] == "ingest"]

    # an ingest threshold: every subject's ingest job, because its params changed
    _set_config_value(root, "ingest", "lowpass_hz", "5.0")
    planned = _planned(root, "--until", "ingest")
    assert set(planned) == {("ingest", s) for s in subjects}
    assert all("Params have changed" in reason for reason in planned.values()), planned


def test_killed_run_resumes_without_redoing_finished_subjects(cohort):
    """kill -9 mid-way (the harshest interruption: no clean-up, stale lock, incomplete job)."""
    root, subjects = cohort
    _write_sheet(root, subjects)
    command = [sys.executable, "-m", "snakemake", "--profile", "workflow/profiles/local",
               "--cores", "1", "--until", "ingest"]  # fmt: skip
    run = subprocess.Popen(
        command, cwd=root, env=package_env(root), start_new_session=True,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    outputs = [root / "results" / s / "pelvis.parquet" for s in subjects]
    deadline = time.monotonic() + RUN_TIMEOUT_S
    try:
        while not any(p.exists() for p in outputs) and run.poll() is None:
            assert time.monotonic() < deadline, "no subject finished in time"
            time.sleep(0.05)
        assert any(p.exists() for p in outputs), "the run ended before any subject finished"
        time.sleep(0.5)  # the next subject's job is running now
        assert run.poll() is None, "the run ended before it could be interrupted"
        os.killpg(run.pid, signal.SIGKILL)  # Snakemake and its running job
        run.wait(timeout=60)
    finally:
        if run.poll() is None:
            os.killpg(run.pid, signal.SIGKILL)
            run.wait()
    written = {s for s, p in zip(subjects, outputs, strict=True) if p.exists()}

    _snakemake(root, "--unlock")  # a killed Snakemake leaves its lock behind
    planned = {s for _, s in _planned(root, "--until", "ingest")}
    done = set(subjects) - planned
    # every subject without its output is redone; so is the one whose job was killed after it
    # had written its output but before Snakemake saw it finish (at most one job ran: --cores 1)
    assert set(subjects) - written <= planned
    assert len(planned & written) <= 1, f"finished subjects planned again: {planned & written}"
    assert 1 <= len(done) < len(subjects), f"not interrupted mid-way: done {done}"
    before = {s: _outputs(root, s) for s in done}

    _snakemake(root, "--until", "ingest")
    assert {s: _outputs(root, s) for s in done} == before, "finished subjects were redone"
    assert all(_outputs(root, s) for s in subjects)
    assert _planned(root, "--until", "ingest") == {}
