"""The cohort sheet (``config/subjects.tsv``): one row per trial, checked all at once.

Columns: ``subject`` and ``raw`` (required); optional, each may be absent or empty in any row:
``session`` (a free label; rows with the same subject and session are one model unit), ``trial``
(a label; default the row's order within its unit), ``static`` (a standing trial for the subject
frame and H), ``exclude_cycles`` (``3;7``: cycles of that row's trial excluded by hand),
``markers`` (explicit waist markers, as the CLI's ``--markers``), ``rate_hz`` (frame rate of a
CSV without time), ``leg_length_mm`` (H), ``up`` (the lab's up axis, as ``--up``) and ``notes``.
A relative ``raw`` (or ``static``) path is
a file inside the raw folder, written either from the repository (``raw/mine/S01.c3d``) or from
the raw folder itself (``mine/S01.c3d``). Problems are collected and reported together, each with
its line number.

A unit of one trial keeps today's layout (``results/{subject}/``); a unit of several trials keeps
each trial's ingest outputs apart (``results/{unit}/trials/{trial}/``); a unit with a session
writes under ``results/{subject}/{session}/``.
"""

from __future__ import annotations

import collections
import csv
import errno
import functools
import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from waistmodel.errors import InputError
from waistmodel.labels import parse_marker_mapping
from waistmodel.outputs import trial_folder
from waistmodel.settings import SCHEMAS_DIR
from waistmodel.settings import problems as schema_problems

__all__ = [
    "LABEL",
    "SHEET_COLUMNS",
    "SUBJECT_ID",
    "Trial",
    "Unit",
    "inside_root",
    "load_cohort",
    "raw_path",
    "sheet_arguments",
]

SUBJECT_ID = re.compile(r"[A-Za-z0-9_-]+")
LABEL = re.compile(r"[A-Za-z0-9_-]+")
SHEET_COLUMNS = tuple(
    "subject session trial raw static exclude_cycles markers rate_hz leg_length_mm notes".split()
)
"""The cohort sheet's columns, in the order a written sheet gives them."""
_REQUIRED = ("subject", "raw")
_OPTIONAL = (
    "session",
    "trial",
    "static",
    "exclude_cycles",
    "markers",
    "rate_hz",
    "leg_length_mm",
    "notes",
    "up",
)
_POSITIVE = ("rate_hz", "leg_length_mm")
_RESERVED = {"trials", "plan", "cohort", "logs", "benchmarks", "paper"}  # results/ folders


@dataclass
class Trial:
    """One sheet row: a trial of a unit (``dir``: where its ingest outputs live in results/)."""

    label: str
    raw: str
    line: int
    dir: str = ""
    static: str | None = None
    exclude_cycles: tuple[int, ...] = ()
    markers: dict[str, str] | None = None
    rate_hz: float | None = None
    leg_length_mm: float | None = None
    notes: str = ""
    up: str | None = None


@dataclass
class Unit:
    """A model unit: one subject's trials of one session (``id``: ``S01`` or ``S01/pre``)."""

    id: str
    subject: str
    session: str | None
    trials: list[Trial] = field(default_factory=list)

    @property
    def notes(self) -> str:
        """The trials' notes, each part once (a second trial's note often repeats the first's
        and adds to it: ``…volunteer; second trial``)."""
        parts = [p.strip() for t in self.trials for p in t.notes.split(";") if p.strip()]
        return "; ".join(dict.fromkeys(parts))

    @property
    def ingest_dirs(self) -> list[str]:
        return [t.dir for t in self.trials]

    @property
    def raw_files(self) -> list[str]:
        files = [t.raw for t in self.trials] + [t.static for t in self.trials if t.static]
        return list(dict.fromkeys(files))


def inside_root(path: Path, root: Path) -> bool:
    """Whether ``path`` lies inside the folder ``root`` (both resolved)."""
    try:
        path.resolve().relative_to(root.resolve())
    except ValueError:
        return False
    return True


def raw_path(cell: str, root: Path) -> Path:
    """The raw file a sheet cell names: relative cells not already under ``root`` are in it."""
    path = Path(cell)
    if path.is_absolute() or inside_root(path, root):
        return path
    return root / path


def sheet_arguments(unit: Unit) -> dict[str, Any]:
    """What the sheet gives each stage's command, as the command line parses it (None where
    the sheet is empty): ``{"ingest": {trial dir: {"file", "markers", "rate", "leg_length",
    "static", "up"}}, "model": {"trials", "exclude"}, "report": {"note"}}``. The rules build their
    options from it; the summary checks each stage ran with it."""
    ingest = {
        t.dir: {
            "file": t.raw,
            "markers": t.markers,
            "rate": t.rate_hz,
            "leg_length": t.leg_length_mm,
            "static": t.static,
            "up": t.up,
        }
        for t in unit.trials
    }
    labels = [t.label for t in unit.trials]
    exclude = [f"{t.label}:{';'.join(map(str, t.exclude_cycles))}" for t in unit.trials]
    return {
        "ingest": ingest,
        "model": {
            "session": unit.session,
            "trials": labels if labels != ["1"] else None,
            "exclude": [e for e, t in zip(exclude, unit.trials, strict=True) if t.exclude_cycles]
            or None,
        },
        "report": {"note": unit.notes or None},
    }


def _sheet_lines(sheet_path: Path) -> list[tuple[int, str]]:
    """The sheet's lines that hold a header or a row, with their line numbers (blank lines and
    ``#`` comment lines left out); one line naming the file when it is absent or not UTF-8."""
    try:
        data = sheet_path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{sheet_path}: cohort sheet not found") from None
    except OSError as exc:
        raise InputError(f"{sheet_path}: cohort sheet cannot be read ({exc.strerror})") from None
    data = data.removeprefix(b"\xef\xbb\xbf")  # the byte-order mark some spreadsheets write
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise InputError(
            f"{sheet_path}: line {line}: byte 0x{data[exc.start]:02x} is not UTF-8 text; save "
            "the sheet as UTF-8 (a spreadsheet's 'Text, UTF-8' or 'CSV UTF-8')"
        ) from None
    numbered = enumerate((line.removesuffix("\r") for line in text.split("\n")), start=1)
    return [(n, line) for n, line in numbered if line.strip() and not line.lstrip().startswith("#")]


def _separator(sheet_path: Path, number: int, header: str) -> str:
    """The sheet's column separator, from its header line: tabs, else commas."""
    if "\t" in header:
        return "\t"
    if "," in header:
        return ","
    raise InputError(
        f"{sheet_path}: line {number}: the header {header.strip()[:60]!r} has neither tabs nor "
        "commas between its columns; use tabs or commas (save the sheet as TSV or CSV)"
    )


def _cells(line: str, separator: str) -> list[str]:
    """A line's cells. Tab-separated: every cell is text, quotes included. Comma-separated: a
    cell may be quoted as spreadsheets write it (``"a, b"``); :class:`csv.Error` when a quote
    is not closed on its line."""
    if separator == "\t":
        return [cell.strip() for cell in line.split("\t")]
    return [cell.strip() for cell in next(csv.reader([line], strict=True))]


def _header(sheet_path: Path, number: int, line: str, separator: str) -> list[str]:
    """The header's column names, checked: the required ones there, none unknown or twice."""
    try:
        columns = _cells(line, separator)
    except csv.Error as exc:
        raise InputError(f"{sheet_path}: line {number}: header: {exc}") from None
    missing = [c for c in _REQUIRED if c not in columns]
    unknown = [c for c in columns if c not in _REQUIRED + _OPTIONAL]
    twice = sorted({c for c, n in collections.Counter(columns).items() if n > 1} - set(unknown))
    if missing or unknown or twice:
        parts = []
        if missing:
            parts.append(f"missing column(s) {', '.join(missing)}")
        if unknown:
            parts.append(f"unknown column(s) {', '.join(c[:40] for c in unknown[:10])}")
        if twice:
            parts.append(f"column(s) given twice: {', '.join(twice)}")
        raise InputError(
            f"{sheet_path}: {'; '.join(parts)}; columns are {', '.join(_REQUIRED + _OPTIONAL)}"
        )
    return columns


def _read_sheet(sheet_path: Path) -> tuple[list[dict[str, str]], list[int], list[str]]:
    """The sheet's rows (every column, empty where the row has no cell), their line numbers, and
    the problems of rows whose cells cannot be split (each with its line number)."""
    lines = _sheet_lines(sheet_path)
    if not lines:
        raise InputError(f"{sheet_path}: the sheet is empty; its first line names the columns")
    (header_number, header_line), body = lines[0], lines[1:]
    separator = _separator(sheet_path, header_number, header_line)
    columns = _header(sheet_path, header_number, header_line, separator)
    rows, numbers, problems = [], [], []
    for number, line in body:
        try:
            cells = _cells(line, separator)
        except csv.Error as exc:
            problems.append(f"line {number}: {exc} (a quote that is not closed?)")
            continue
        extra = [c for c in cells[len(columns) :] if c]
        if extra:
            problems.append(
                f"line {number}: {len(cells)} cells but the header names {len(columns)} columns"
                + (
                    " (a comma inside a cell? quote the cell)"
                    if separator == ","
                    else " (a tab inside a cell?)"
                )
            )
            continue
        values = dict(zip(columns, cells, strict=False))
        rows.append({k: values.get(k, "") for k in _REQUIRED + _OPTIONAL})
        numbers.append(number)
    return rows, numbers, problems


def _file_problem(cell: str, what: str, line: int, root: Path, check_files: bool) -> str | None:
    path = raw_path(cell, root)
    if not check_files:
        return None
    try:
        if not inside_root(path, root):
            return f"line {line}: {what} path {cell[:80]!r} is outside {str(root)!r}/"
        if not path.is_file():
            return f"line {line}: {what} file {str(path)[:120]!r} does not exist"
    except OSError as exc:
        longest = max(len(part) for part in path.parts)
        if exc.errno == errno.ENAMETOOLONG:
            return (
                f"line {line}: {what} path is too long for the file system ({len(str(path))} "
                f"characters, a name of {longest}); rename the file or its folders"
            )
        return f"line {line}: {what} file {str(path)[:120]!r} cannot be checked ({exc.strerror})"
    return None


@functools.cache
def _sheet_schema() -> dict:

    return json.loads((SCHEMAS_DIR / "subjects.schema.json").read_text(encoding="utf-8"))


def _record(row: dict[str, str]) -> dict[str, Any]:
    """A row's non-empty cells as the schema types them (numbers where it asks for numbers)."""
    record: dict[str, Any] = {}
    for column, text in row.items():
        if not text:
            continue
        record[column] = text
        if column in _POSITIVE:
            try:
                record[column] = float(text)
            except ValueError:
                pass  # the schema names it: not a number
    return record


def _trial(row: dict[str, str], line: int, root: Path, check: bool, problems: list[str]) -> Trial:
    """A checked row (problems appended, each with its line number): the sheet's schema
    (``subjects.schema.json``), then what a schema cannot say (files, marker roles, names of
    results folders)."""

    record = _record(row)
    if not row["raw"]:
        problems.append(f"line {line}: empty raw path")
        record.pop("raw", None)
    found = schema_problems(record, _sheet_schema())
    problems += [f"line {line}: {p}" for p in found if not p.startswith("raw: missing")]
    bad = {p.split(":", 1)[0] for p in found}
    for column in ("subject", "session"):
        if row[column] in _RESERVED:
            problems.append(f"line {line}: {column} {row[column]!r} is a reserved results folder")
    for column in ("raw", "static"):
        if row[column] and (why := _file_problem(row[column], column, line, root, check)):
            problems.append(why)
    numbers = {c: record[c] if c in record and c not in bad else None for c in _POSITIVE}
    markers = None
    if row["markers"] and "markers" not in bad:
        try:
            markers = parse_marker_mapping(row["markers"])
        except InputError as exc:
            problems.append(f"line {line}: markers: {exc}")
    excluded: tuple[int, ...] = ()
    if row["exclude_cycles"] and "exclude_cycles" not in bad:
        excluded = tuple(sorted({int(p) for p in re.split(r"[;,]", row["exclude_cycles"])}))
    return Trial(
        label=row["trial"],
        raw=str(raw_path(row["raw"], root)) if row["raw"] else "",
        line=line,
        static=str(raw_path(row["static"], root)) if row["static"] else None,
        exclude_cycles=excluded,
        markers=markers,
        rate_hz=numbers["rate_hz"],
        leg_length_mm=numbers["leg_length_mm"],
        notes=row["notes"],
        up=row["up"] or None,
    )


def _line_of(problem: str) -> int:
    """The line number a problem starts with (problems of the whole sheet last)."""
    found = re.match(r"line (\d+):", problem)
    return int(found.group(1)) if found else 1 << 62


def load_cohort(
    sheet_path: str | os.PathLike, raw_root: str | os.PathLike = "raw", check_files: bool = True
) -> dict[str, Unit]:
    """Read and check the cohort sheet; return ``{unit id: Unit}`` in sheet order.

    Raw (and static) paths must lie inside ``raw_root`` and exist; ``check_files=False`` skips
    both checks (for reading back the sheet of a run whose paths were checked when it started).
    Raises :class:`InputError` listing every problem with its line number.
    """
    sheet_path = Path(sheet_path)
    rows, lines, problems = _read_sheet(sheet_path)
    root = Path(raw_root)
    if check_files and not root.is_dir():
        raise InputError(
            f"raw_root {str(root)!r}: no such folder, so no raw file of {sheet_path} can be "
            "inside it; set raw_root (config/config.yaml or --config raw_root=...) to the folder "
            "that holds the raw marker files"
        )
    units: dict[str, Unit] = {}
    for row, line in zip(rows, lines, strict=True):
        trial = _trial(row, line, root, check_files, problems)
        unit_id = f"{row['subject']}/{row['session']}" if row["session"] else row["subject"]
        unit = units.setdefault(unit_id, Unit(unit_id, row["subject"], row["session"] or None))
        unit.trials.append(trial)
    for unit in units.values():
        seen: dict[str, int] = {}
        for position, trial in enumerate(unit.trials, start=1):
            trial.label = trial.label or str(position)
            if trial.label in seen:
                session = f", session {unit.session!r}" if unit.session else ""
                problems.append(
                    f"line {trial.line}: duplicate trial {trial.label!r} of subject "
                    f"{unit.subject!r}{session} (first on line {seen[trial.label]})"
                )
            seen.setdefault(trial.label, trial.line)
            trial.dir = trial_folder(unit.id, trial.label, len(unit.trials))
        legs = {t.leg_length_mm for t in unit.trials if t.leg_length_mm}
        if len(legs) > 1:
            problems.append(
                f"line {unit.trials[0].line}: the trials of {unit.id} give different leg lengths "
                f"({', '.join(f'{v:g}' for v in sorted(legs))} mm); one unit has one H"
            )
    sessions: dict[str, set] = {}
    for unit in units.values():
        sessions.setdefault(unit.subject, set()).add(unit.session)
    for subject, labels in sessions.items():
        if None in labels and len(labels) > 1:
            problems.append(
                f"subject {subject!r} has rows with and without a session; give every row of it "
                "a session"
            )
    if not problems and not units:
        problems.append("no subjects")
    outside = [p for p in problems if "path" in p and f"is outside {str(root)!r}/" in p]
    if len(outside) > 1 and len(outside) == len(rows):
        raise InputError(
            f"{sheet_path}: every raw path lies outside raw_root {str(root)!r} (line "
            f"{lines[0]}: {rows[0]['raw']!r}); is raw_root right? Sheet paths are inside raw_root, "
            "written from the repository (raw/mine/P01.c3d) or from raw_root itself (mine/P01.c3d)"
        )
    if problems:
        problems.sort(key=_line_of)
        raise InputError(f"{sheet_path}: {len(problems)} problem(s): " + "; ".join(problems))
    return units
