"""Trust, second pass, end to end: two people pooled into one unit, a raw file changed behind the
workflow's back, what a failure leaves behind, and start-up errors in one line.

The runs share one copy of the repository with a two-subject demo cohort and follow each other
(as a coordinator's runs do): S01 alone, S01 pooled with another person, S01 alone again.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pandas as pd
import pytest

from helpers import run_snakemake
from waistmodel.demo import synth

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]


def _summary(root: Path) -> pd.DataFrame:
    return pd.read_csv(root / "results/cohort/summary.csv", keep_default_na=False)


def _sheet(root: Path, *rows: str) -> None:
    (root / "config/subjects.tsv").write_text("subject\traw\n" + "".join(f"{r}\n" for r in rows))


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("trust2")
    shutil.copy2(REPO / "Snakefile", root / "Snakefile")
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info")
    for folder in ("workflow", "config"):
        shutil.copytree(REPO / folder, root / folder, ignore=ignore)
    synth.write_demo_cohort(root / "raw" / "demo", n_subjects=2, seed=2023)
    _sheet(root, "S01\traw/demo/S01.c3d")
    done = run_snakemake(root)
    assert done.returncode == 0, done.stderr[-3000:]
    assert list(_summary(root)["status"]) == ["complete"]
    return root


def test_two_people_in_one_unit_fail_it_in_one_line_and_leave_nothing_behind(work):
    """Item 1 and 7: the same subject ID on another person's trial."""
    results = work / "results"
    _sheet(work, "S01\traw/demo/S01.c3d", "S01\traw/demo/S02.trc")
    failed = run_snakemake(work)
    assert failed.returncode != 0
    row = _summary(work).iloc[0]
    assert (row["status"], row["stage"]) == ("failed", "model")
    reason = row["reason"]
    assert "trials 1 (raw/demo/S01.c3d) and 2 (raw/demo/S02.trc) cannot be one person" in reason
    assert "different waist marker sets (corners vs cross layout)" in reason
    assert "\n" not in reason
    log = (results / "logs/S01/model.log").read_text().strip().splitlines()
    assert len(log) == 1 and "cannot be one person" in log[0]
    # nothing of the earlier single-trial run is left to read as current: results, logs, timings
    for path in (
        "S01/model.json",
        "S01/report.html",
        "S01/cables.csv",
        "S01/pelvis.parquet",  # the one-trial layout's: this unit's trials are in trials/
        "logs/S01/plan.log",
        "logs/S01/cables.log",
        "logs/S01/report.log",
        "logs/S01/ingest.log",
        "benchmarks/S01/plan.tsv",
        "benchmarks/S01/cables.tsv",
        "benchmarks/S01/report.tsv",
        "benchmarks/S01/model.tsv",
    ):
        assert not (results / path).exists(), path
    assert (results / "S01/trials/2/pelvis.parquet").is_file()

    _sheet(work, "S01\traw/demo/S01.c3d")  # back to one person
    fixed = run_snakemake(work)
    assert fixed.returncode == 0, fixed.stderr[-3000:]
    assert list(_summary(work)["status"]) == ["complete"]
    for base in ("S01", "logs/S01", "benchmarks/S01"):  # another person's trial is gone
        assert not (results / base / "trials").exists(), base


def test_a_raw_file_changed_behind_the_workflow_s_back_is_redone_and_marked_until_then(work):
    """Item 2: new content, same modification time."""
    raw = work / "raw/demo/S01.c3d"
    before = raw.stat()
    good = raw.read_bytes()
    changed = bytearray(good)
    changed[-1000] ^= 1  # one bit of one coordinate
    raw.write_bytes(bytes(changed))
    os.utime(raw, ns=(before.st_atime_ns, before.st_mtime_ns))
    try:
        planned = run_snakemake(work, "--dry-run")
        assert re.search(r"rule ingest:\n(.*\n){0,6}\s*reason: Params have changed", planned.stdout)
        # a run that does not redo it (Snakemake's mtime trigger alone cannot see the change)
        kept = run_snakemake(work, "--rerun-triggers", "mtime", "--forcerun", "run_marker")
        assert kept.returncode == 0, kept.stderr[-3000:]
        row = _summary(work).iloc[0]
        assert (row["status"], row["stage"]) == ("stale", "ingest")
        report = (work / "results/S01/report.html").read_text(encoding="utf-8")
        body = report[report.index("<body>") :]
        assert body.startswith('<body><main><div class="stale" data-stale>STALE: ')
        assert body.index("STALE") < body.index('class="verdict')  # above the green PASS
        cables = (work / "results/S01/cables.json").read_text(encoding="utf-8")
        assert cables.startswith('{\n  "stale": "STALE: these results no longer follow')
        # the documented re-run clears it
        redone = run_snakemake(work)
        assert redone.returncode == 0, redone.stderr[-3000:]
        assert "rule ingest:" in redone.stdout + redone.stderr
        assert list(_summary(work)["status"]) == ["complete"]
        assert "data-stale" not in (work / "results/S01/report.html").read_text(encoding="utf-8")
        assert '"stale"' not in (work / "results/S01/cables.json").read_text(encoding="utf-8")
    finally:
        raw.write_bytes(good)
        os.utime(raw, ns=(before.st_atime_ns, before.st_mtime_ns))


def test_a_stale_mark_comes_off_byte_for_byte_when_the_inputs_are_back(work):
    """The mark changes no result: with the old raw file back the unit is complete again."""
    raw = work / "raw/demo/S01.c3d"
    run_snakemake(work)  # the raw file is the original again: redo it
    report, cables = work / "results/S01/report.html", work / "results/S01/cables.json"
    original, mtime = report.read_bytes(), report.stat().st_mtime_ns
    verdict = cables.read_bytes()
    before = raw.stat()
    good = raw.read_bytes()
    raw.write_bytes(good[:-1] + bytes([good[-1] ^ 1]))
    os.utime(raw, ns=(before.st_atime_ns, before.st_mtime_ns))
    try:
        run_snakemake(work, "--rerun-triggers", "mtime", "--forcerun", "run_marker")
        assert _summary(work).iloc[0]["status"] == "stale"
        assert report.read_bytes() != original and report.stat().st_mtime_ns == mtime
    finally:
        raw.write_bytes(good)
        os.utime(raw, ns=(before.st_atime_ns, before.st_mtime_ns))
    run_snakemake(work, "--rerun-triggers", "mtime", "--forcerun", "run_marker")
    assert _summary(work).iloc[0]["status"] == "complete"
    assert report.read_bytes() == original and cables.read_bytes() == verdict


# the line after r2_min's: where the parser finds the bracket opened on r2_min's line unclosed
_AFTER_R2_MIN = 1 + next(
    n
    for n, line in enumerate((REPO / "config/config.yaml").read_text().splitlines(), start=1)
    if line.startswith("  r2_min:")
)


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        (("config/config.yaml", "cohort:", "cohrt:"),
         ["config/config.yaml: cohrt: unknown setting; did you mean cohort? (it is required)"]),
        (("config/config.yaml", "  r2_min: 0.985", "  r2_min: [0.985"),
         [f"config/config.yaml: line {_AFTER_R2_MIN}, column 3: not valid YAML (expected ',' or "
          "']', but got '<scalar>'); fix the file there"]),
        (("config/robot.yaml", "max_cable_speed_mm_s: 300.0", "max_cable_speed_mm_s: -3"),
         ["config/robot.yaml: 1 problem(s): max_cable_speed_mm_s: -3 is less than or equal to "
          "the minimum of 0"]),
        (("config/config.yaml", "robot: config/robot.yaml", "robot: config/none.yaml"),
         ["config/none.yaml: robot file not found; check the path (robot in config/config.yaml, "
          "or --robot for waistmodel cables)"]),
        (("config/config.yaml", "raw_root: raw", "raw_root: rwa"),
         ["raw_root 'rwa': no such folder, so no raw file of config/subjects.tsv can be inside "
          "it; set raw_root (config/config.yaml or --config raw_root=...) to the folder that "
          "holds the raw marker files"]),
    ],
)  # fmt: skip
def test_start_up_errors_are_one_line_naming_the_file_and_key(tmp_path, change, expected):
    """Items 4 and 5."""
    shutil.copy2(REPO / "Snakefile", tmp_path / "Snakefile")
    for folder in ("workflow", "config"):
        shutil.copytree(REPO / folder, tmp_path / folder, ignore=shutil.ignore_patterns("src"))
    (tmp_path / "raw/demo").mkdir(parents=True)
    (tmp_path / "raw/demo/S01.c3d").write_bytes(b"x")
    _sheet(tmp_path, "S01\traw/demo/S01.c3d", "S02\traw/demo/S01.c3d")
    path, old, new = change
    text = (tmp_path / path).read_text()
    assert old in text
    (tmp_path / path).write_text(text.replace(old, new, 1))
    done = run_snakemake(tmp_path, "--dry-run")
    assert done.returncode == 2
    lines = [line for line in done.stderr.splitlines() if not line.startswith(("Using ", "Config"))]
    assert lines == expected
    assert "Traceback" not in done.stderr


def test_make_run_with_a_config_that_is_not_key_value_is_one_line(tmp_path):
    shutil.copy2(REPO / "Makefile", tmp_path / "Makefile")
    done = subprocess.run(
        ["make", "run", "CONFIG=nonsense"], cwd=tmp_path, capture_output=True, text=True
    )
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "CONFIG='nonsense' is not key=value; use e.g. CONFIG=" in lines[0]
