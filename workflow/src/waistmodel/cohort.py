"""The cohort sheet (``config/subjects.tsv``): one row per subject, checked all at once.

Columns: ``subject`` and ``raw`` (required); ``markers`` (explicit waist markers, as the CLI's
``--markers``), ``rate_hz`` (frame rate of a CSV without time), ``leg_length_mm`` (H) and ``notes``
(optional: any of them may be absent, or empty in any row). A relative ``raw`` path is a file
inside the raw folder, written either from the repository (``raw/mine/S01.c3d``) or from the raw
folder itself (``mine/S01.c3d``). Problems are collected and reported together, each with its line
number.
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path
from typing import Any

import pandas as pd

from waistmodel.errors import InputError
from waistmodel.ingest.labels import parse_marker_mapping

__all__ = ["SUBJECT_ID", "load_cohort", "sheet_arguments"]

SUBJECT_ID = re.compile(r"[A-Za-z0-9_-]+")
_REQUIRED = ("subject", "raw")
_OPTIONAL = ("markers", "rate_hz", "leg_length_mm", "notes")
_POSITIVE = ("rate_hz", "leg_length_mm")


def _inside(path: Path, root: Path) -> bool:
    try:
        path.resolve().relative_to(root.resolve())
    except ValueError:
        return False
    return True


def _raw_path(cell: str, root: Path) -> Path:
    """The raw file a sheet cell names: relative cells not already under ``root`` are in it."""
    path = Path(cell)
    if path.is_absolute() or _inside(path, root):
        return path
    return root / path


def sheet_arguments(row: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """What a checked sheet row gives each stage's command, as the command line parses it:
    ``{"ingest": {"file", "markers", "rate", "leg_length"}, "report": {"note"}}`` (None where
    the sheet is empty). The rules build their options from it; the summary checks each stage
    ran with it."""
    return {
        "ingest": {
            "file": row["raw"],
            "markers": row["markers"],
            "rate": row["rate_hz"],
            "leg_length": row["leg_length_mm"],
        },
        "report": {"note": row["notes"] or None},
    }


def load_cohort(
    sheet_path: str | os.PathLike, raw_root: str | os.PathLike = "raw", check_files: bool = True
) -> dict[str, dict[str, Any]]:
    """Read and check the cohort sheet; return ``{subject: row}`` in sheet order.

    Raw paths must lie inside ``raw_root`` and exist; ``check_files=False`` skips both checks
    (for reading back the sheet of a run whose paths were checked when it started).

    Each row dict holds ``raw`` (the file's path from the working folder), ``markers`` (the waist
    mapping as a dict), ``rate_hz``, ``leg_length_mm`` (each None when empty) and ``notes``.
    Raises :class:`InputError` listing every problem with its line number.
    """
    sheet_path = Path(sheet_path)
    try:
        table = pd.read_csv(sheet_path, sep="\t", dtype=str, keep_default_na=False, comment="#")
    except FileNotFoundError:
        raise InputError(f"{sheet_path}: cohort sheet not found") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputError(f"{sheet_path}: not a readable tab-separated sheet ({exc})") from None
    table.columns = [str(c).strip() for c in table.columns]
    missing = [c for c in _REQUIRED if c not in table.columns]
    unknown = [c for c in table.columns if c not in _REQUIRED + _OPTIONAL]
    if missing or unknown:
        parts = []
        if missing:
            parts.append(f"missing column(s) {', '.join(missing)}")
        if unknown:
            parts.append(f"unknown column(s) {', '.join(unknown)}")
        raise InputError(
            f"{sheet_path}: {'; '.join(parts)}; columns are {', '.join(_REQUIRED + _OPTIONAL)}"
        )
    text_lines = sheet_path.read_text(encoding="utf-8-sig", errors="replace").splitlines()
    data_lines = [
        number
        for number, text in enumerate(text_lines, start=1)
        if text.strip() and not text.lstrip().startswith("#")
    ][1:]  # the first is the header
    problems: list[str] = []
    cohort: dict[str, dict[str, Any]] = {}
    first_line: dict[str, int] = {}
    root = Path(raw_root)
    for index, record in enumerate(table.to_dict("records")):
        line = data_lines[index] if index < len(data_lines) else index + 2
        row = {k: str(record.get(k, "")).strip() for k in _REQUIRED + _OPTIONAL}
        subject = row["subject"]
        if not SUBJECT_ID.fullmatch(subject):
            problems.append(f"line {line}: subject ID {subject!r} must match [A-Za-z0-9_-]+")
        elif subject in first_line:
            problems.append(
                f"line {line}: duplicate subject ID {subject!r} "
                f"(first on line {first_line[subject]})"
            )
        else:
            first_line[subject] = line
        raw = _raw_path(row["raw"], root)
        if not row["raw"]:
            problems.append(f"line {line}: empty raw path")
        elif not check_files:
            pass
        elif not _inside(raw, root):
            problems.append(f"line {line}: raw path {row['raw']!r} is outside {str(root)!r}/")
        elif not raw.is_file():
            problems.append(f"line {line}: raw file {str(raw)!r} does not exist")
        numbers: dict[str, float | None] = {}
        for column in _POSITIVE:
            text = row[column]
            numbers[column] = None
            if not text:
                continue
            try:
                value = float(text)
            except ValueError:
                problems.append(f"line {line}: {column} {text!r} is not a number")
                continue
            if not (math.isfinite(value) and value > 0):
                problems.append(f"line {line}: {column} must be positive, got {text}")
            numbers[column] = value
        markers = None
        if row["markers"]:
            try:
                markers = parse_marker_mapping(row["markers"])
            except InputError as exc:
                problems.append(f"line {line}: markers: {exc}")
        if SUBJECT_ID.fullmatch(subject) and subject not in cohort:
            cohort[subject] = {
                "raw": str(raw) if row["raw"] else "",
                "markers": markers,
                "rate_hz": numbers["rate_hz"],
                "leg_length_mm": numbers["leg_length_mm"],
                "notes": row["notes"],
            }
    if not problems and not cohort:
        problems.append("no subjects")
    if problems:
        raise InputError(f"{sheet_path}: {len(problems)} problem(s): " + "; ".join(problems))
    return cohort
