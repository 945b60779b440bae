"""OptiTrack Motive CSV exports: :func:`is_motive_export` and :func:`read_motive_csv`.

Motive (1.x to 3.x, export format versions 1.2x) writes

1. a line of settings, names and values in turn: ``Format Version,1.23,Take Name,…,Capture
   Frame Rate,120.000000,Export Frame Rate,120.000000,…,Rotation Type,Quaternion,Length
   Units,Millimeters,Coordinate Space,Global``;
2. a blank line;
3. header rows named in their first or second cell, one cell per column: ``Type`` (``Rigid
   Body``, ``Rigid Body Marker``, ``Marker``, ``Bone``, ``Bone Marker``), ``Name``, ``ID``,
   ``Parent`` (skeletons); then a row of what each column holds (``Rotation``, ``Position``,
   ``Mean Marker Error``, ``Marker Quality``);
4. ``Frame,Time (Seconds),X,Y,Z,W,X,Y,Z,…`` (a ``TimeCode`` column may follow the time);
5. the rows, one per frame, numbered from 0 (empty cells where a marker is not seen).

Read: the X, Y, Z of every ``Position`` of a named marker (Type ``Marker``, and a rigid body's
or skeleton's marker, ``Rigid Body Marker`` / ``Bone Marker``, when no ``Marker`` has its
name; the body's own pivot position and rotations are no markers), in the ``Length Units``
of line 1, at the ``Export Frame Rate`` (``Capture Frame Rate`` when the export states none);
a jump in the Frame column is frames absent (missing samples).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from waistmodel.errors import InputError
from waistmodel.ingest.capture import (
    Capture,
    finish_points,
    insert_absent_frames,
    reconcile_rate,
    unit_scale,
)
from waistmodel.ingest.clock import check_increasing
from waistmodel.ingest.csvrows import CsvTable, check_rows, read_numbers
from waistmodel.ingest.textio import (
    TextSource,
    check_header_cells,
    head_lines,
    iter_lines,
    line_table,
    quoted,
)
from waistmodel.labels import strip_prefixes

__all__ = ["is_motive_export", "read_motive_csv"]

_HEADER_ROWS = ("type", "name", "id", "parent")
_MARKER_TYPES = ("marker", "rigid body marker", "bone marker")  # in order of preference
_UNITS = {"millimeters": "mm", "centimeters": "cm", "meters": "m"}
_MAX_HEADER_LINES = 16  # settings, blank, Type, Name, ID, Parent, kinds, Frame/Time


def is_motive_export(source: TextSource, encoding: str) -> bool:
    """Whether a CSV file's first line is a Motive settings line (``Format Version,…``)."""
    head, _ = head_lines(source, encoding, 1)
    return bool(head) and head[0].split(",")[0].strip().strip('"').lower() == "format version"


def _settings(line: str) -> dict[str, str]:
    """{name (lower case): value} of line 1, whose cells are names and values in turn."""
    cells = [cell.strip() for cell in line.split(",")]
    return {cells[k].lower(): cells[k + 1] for k in range(0, len(cells) - 1, 2) if cells[k]}


def _header(path: Path, source: TextSource, encoding: str):
    """({row name: cells}, the Frame/Time row's cells, its line number, offset after it)."""
    rows: dict[str, list[str]] = {}
    kinds: list[str] | None = None
    for number, (line, after) in enumerate(iter_lines(source, encoding), start=1):
        if number == 1:
            continue
        if number > _MAX_HEADER_LINES:
            break
        cells = [cell.strip() for cell in line.split(",")]
        label = next((c.lower() for c in cells[:2] if c), "")
        if label == "frame":
            rows["kind"] = kinds if kinds is not None else []
            return rows, cells, number, after
        if label in _HEADER_ROWS:
            rows[label] = cells
        elif any(cells):
            kinds = cells  # the row of Rotation / Position, its first two cells empty
    raise InputError(
        f"{path}: a Motive CSV export without its 'Frame,Time (Seconds),X,Y,Z,…' line in its "
        f"first {_MAX_HEADER_LINES} lines; export again from Motive"
    )


def _cell(row: list[str], index: int) -> str:
    return row[index] if index < len(row) else ""


def _markers(path: Path, rows: dict[str, list[str]], axes: list[str], line: int):
    """([marker name], [column of x, y, z per marker]) of the Position columns of named
    markers; a ``Marker`` wins over a rigid body's or skeleton's marker of the same name."""
    if "type" not in rows or "name" not in rows:
        raise InputError(
            f"{path}: a Motive CSV export without its Type and Name rows above line {line}; "
            "export again from Motive with the header information"
        )
    found: dict[str, tuple[int, list[int]]] = {}
    for index, axis in enumerate(axes):
        kind = _cell(rows["kind"], index).lower()
        what = _cell(rows["type"], index).lower()
        if axis.upper() != "X" or what not in _MARKER_TYPES or kind not in ("position", ""):
            continue
        name = _cell(rows["name"], index)
        trio = [a.upper() for a in axes[index : index + 3]]
        same = {_cell(rows["name"], k) for k in range(index, index + 3)}
        if trio != ["X", "Y", "Z"] or same != {name} or not name:
            continue
        rank = _MARKER_TYPES.index(what)
        if name in found and found[name][0] == rank:
            raise InputError(
                f"{path}: marker {quoted(name)} has two {what} position columns (columns "
                f"{found[name][1][0] + 1} and {index + 1}); rename one in Motive and export again"
            )
        if name not in found or rank < found[name][0]:
            found[name] = (rank, [index, index + 1, index + 2])
    if not found:
        types = sorted({t for t in rows["type"][2:] if t})
        raise InputError(
            f"{path}: no marker positions in this Motive CSV export (column types: "
            f"{', '.join(quoted(t, 20) for t in types[:5]) or 'none'}); export the markers "
            "(Markers, or Rigid Body Markers) from Motive"
        )
    names = list(found)
    return names, [column for name in names for column in found[name][1]]


def _units(path: Path, settings: dict[str, str]) -> tuple[str, float]:
    stated = settings.get("length units", "")
    units = _UNITS.get(stated.lower(), stated)
    return stated, unit_scale(path, units, "Length Units on line 1 of the Motive export")


def _rate(settings: dict[str, str]) -> float | None:
    for key in ("export frame rate", "capture frame rate"):
        try:
            return float(settings[key])
        except (KeyError, ValueError):
            continue
    return None


def read_motive_csv(
    path: Path, source: TextSource, encoding: str, rate_hz: float | None
) -> Capture:
    """Read the marker positions of an OptiTrack Motive CSV export (bytes already checked).

    ``rate_hz`` (already checked) must agree with the export's frame rate within 0.5 %.
    """
    (first,), _ = head_lines(source, encoding, 1)
    settings = _settings(first)
    stated_units, scale = _units(path, settings)
    rate = reconcile_rate(path, _rate(settings), rate_hz, "Export Frame Rate on line 1")
    rows, axes, line, offset = _header(path, source, encoding)
    check_header_cells(path, [f"{k}" for k in range(len(axes))], f"line {line}")
    names, columns = _markers(path, rows, axes, line)
    table = CsvTable(
        path, source, encoding, ",", axes, offset, line + 1, line_table(source, offset, ",")
    )
    check_rows(table)
    values, clock = read_numbers(table, columns, [0])
    numbers = clock[:, 0]
    check_increasing(path, numbers, table.row_lines[: numbers.size], "the frame number")
    n_rows = values.shape[0]
    points = values.reshape(n_rows, len(names), 3)
    finish_points(points, scale, None)
    points, _, note = insert_absent_frames(
        path, np.round(numbers - numbers[0]), points, rate, "Frame column"
    )
    labels, prefix = strip_prefixes(names)
    version = settings.get("format version", "?")
    notes = [f"OptiTrack Motive CSV export (format version {version}): its marker positions read"]
    return Capture(
        path=path,
        format="csv",
        rate_hz=float(rate),
        units=stated_units,
        labels=labels,
        prefix=prefix,
        first_frame=round(float(numbers[0])) + 1,  # Motive numbers frames from 0
        time_s=np.arange(points.shape[0], dtype=np.float64) / rate,
        points_mm=np.ascontiguousarray(points),
        notes=tuple(notes + ([note] if note else [])),
    )
