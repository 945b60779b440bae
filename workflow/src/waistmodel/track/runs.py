"""The runs sheet (config key ``runs``): recorded robot runs, each checked against the schedule of
its model unit by a ``track`` job. One row per run, tab-separated, ``#`` lines are comments.

Columns: ``subject``, ``run`` (a label, unique within the unit) and ``log`` (the controller log: a
CSV file or a ROS 2 bag folder) are required; ``session`` (for units with sessions),
``platform_trial`` (a marker trial of the platform) and ``notes`` are optional. Paths lie inside
the raw folder, written as in the cohort sheet (``raw/runs/S01_r1.csv`` or ``runs/S01_r1.csv``).
Every problem is reported at once, with its line number.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from waistmodel.cohort import LABEL, Unit, inside_root, raw_path
from waistmodel.errors import InputError

__all__ = ["EXECUTION_FILES", "RUNS_COLUMNS", "RUNS_DIR", "Run", "load_runs", "run_folder"]

RUNS_DIR = "runs"
"""A unit's recorded runs live in ``{unit}/runs/{run}/`` (:func:`run_folder`)."""

EXECUTION_FILES = {
    "execution": "execution.json",
    "execution_series": "execution.parquet",
    "execution_figure": "execution.png",
}
"""What ``waistmodel track`` writes into a run's folder (its ``--out``)."""

RUNS_COLUMNS = ("subject", "session", "run", "log", "platform_trial", "notes")
_REQUIRED = ("subject", "run", "log")


@dataclass(frozen=True)
class Run:
    """One row of the runs sheet: a run of the unit ``unit`` (``S01`` or ``S01/pre``)."""

    unit: str
    run: str
    log: str
    platform_trial: str | None
    notes: str
    line: int


def run_folder(unit: str, run: str) -> str:
    """Where a run's ``execution.*`` files live, relative to the results folder.

    >>> run_folder("S01/pre", "r1")
    'S01/pre/runs/r1'
    """
    return f"{unit}/{RUNS_DIR}/{run}"


def load_runs(
    sheet_path: str | os.PathLike, units: dict[str, Unit], raw_root: str | os.PathLike = "raw"
) -> dict[str, list[Run]]:
    """Read and check the runs sheet against the cohort's ``units``; ``{unit id: [Run, ...]}``.

    A row's unit must be one of the cohort sheet's; its log (a file, or a bag folder) and platform
    trial must exist inside ``raw_root``.
    """

    sheet_path, root = Path(sheet_path), Path(raw_root)
    try:
        table = pd.read_csv(sheet_path, sep="\t", dtype=str, keep_default_na=False, comment="#")
    except FileNotFoundError:
        raise InputError(f"{sheet_path}: runs sheet not found (config key runs)") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        detail = " ".join(str(exc).split())
        raise InputError(f"{sheet_path}: not a readable tab-separated sheet ({detail})") from None
    table.columns = [str(c).strip() for c in table.columns]
    missing = [c for c in _REQUIRED if c not in table.columns]
    unknown = [c for c in table.columns if c not in RUNS_COLUMNS]
    if missing or unknown:
        raise InputError(
            f"{sheet_path}: {'missing' if missing else 'unknown'} column(s) "
            f"{', '.join(missing or unknown)}; columns are {', '.join(RUNS_COLUMNS)}"
        )
    text = sheet_path.read_text(encoding="utf-8-sig", errors="replace").splitlines()
    lines = [n for n, t in enumerate(text, 1) if t.strip() and not t.lstrip().startswith("#")][1:]
    problems: list[str] = []
    runs: dict[str, list[Run]] = {}
    for record, line in zip(table.to_dict("records"), lines, strict=False):
        row = {c: str(record.get(c, "")).strip() for c in RUNS_COLUMNS}
        unit = f"{row['subject']}/{row['session']}" if row["session"] else row["subject"]
        if unit not in units:
            problems.append(
                f"line {line}: {unit!r} is not a unit of the cohort sheet (subject and session)"
            )
            continue
        if not LABEL.fullmatch(row["run"]):
            problems.append(f"line {line}: run {row['run']!r} must match [A-Za-z0-9_-]+")
            continue
        if any(r.run == row["run"] for r in runs.get(unit, [])):
            problems.append(f"line {line}: duplicate run {row['run']!r} of {unit}")
            continue
        paths = {}
        for column in ("log", "platform_trial"):
            if not row[column]:
                continue
            path = raw_path(row[column], root)
            if not inside_root(path, root):
                problems.append(f"line {line}: {column} {row[column]!r} is outside {root}/")
            elif not path.exists():
                problems.append(f"line {line}: {column} {str(path)!r} does not exist")
            paths[column] = str(path)
        if not row["log"]:
            problems.append(f"line {line}: empty log")
        if "log" in paths:
            runs.setdefault(unit, []).append(
                Run(unit, row["run"], paths["log"], paths.get("platform_trial"), row["notes"], line)
            )
    if problems:
        raise InputError(f"{sheet_path}: {len(problems)} problem(s): " + "; ".join(problems))
    return runs
