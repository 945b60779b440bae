"""Vicon Nexus CSV exports: :func:`is_nexus_export` and :func:`read_nexus_csv`.

Nexus writes one or more sections, separated by a blank line, each made of

1. a title line: ``Trajectories``, ``Model Outputs``, ``Devices``, ``Joints`` or ``Segments``;
2. the section's rate in Hz;
3. a line of names, each once over its columns (``,,Sub01:LASI,,,Sub01:RASI,,,``);
4. ``Frame,Sub Frame,X,Y,Z,X,Y,Z,…``;
5. a units line (``,,mm,mm,mm,…``);
6. the rows, one per frame (empty cells where a marker is missing).

Only the ``Trajectories`` section is read (whatever the order of the sections); its frame
numbers and rate give the times, a jump in the frame numbers is frames absent from the file
(missing samples). Subject prefixes are removed as for every format
(:func:`waistmodel.labels.strip_prefixes`).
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
from waistmodel.ingest.csvrows import CsvTable, check_rows, read_numbers
from waistmodel.ingest.textio import (
    LineTable,
    TextSource,
    check_header_cells,
    head_lines,
    line_table,
    quoted,
)
from waistmodel.labels import strip_prefixes

__all__ = ["NEXUS_SECTIONS", "is_nexus_export", "read_nexus_csv"]

#: the section titles Nexus writes (lower case)
NEXUS_SECTIONS = ("trajectories", "model outputs", "devices", "joints", "segments")
_TITLE_LINES = 5  # title, rate, names, Frame/Sub Frame/X/Y/Z, units


def _title(line: str) -> str | None:
    """The section title a line holds (lower case), or None."""
    cells = [cell.strip() for cell in line.split(",")]
    name = cells[0].strip('"').lower() if cells else ""
    if name in NEXUS_SECTIONS and not any(cells[1:]):
        return name
    return None


def is_nexus_export(source: TextSource, encoding: str) -> bool:
    """Whether a CSV file's first non-blank line is a Nexus section title."""
    head, _ = head_lines(source, encoding, 16)
    first = next((line for line in head if line.strip()), "")
    return _title(first) is not None


def _sections(source: TextSource, encoding: str, lines: LineTable) -> dict[str, int]:
    """{title: index of its title line}: the first line, and each line after a blank one."""
    starts = np.flatnonzero(lines.content & ~np.concatenate(([False], lines.content[:-1])))
    found: dict[str, int] = {}
    for index in starts:
        text = source.read(int(lines.starts[index]), int(lines.ends[index]))
        text = text.decode(encoding, errors="replace")
        title = _title(text)
        if title is not None:
            found.setdefault(title, int(index))
    return found


def _section_header(
    path: Path, source: TextSource, encoding: str, lines: LineTable, title_line: int
):
    """(rate or None, names line cells, axis line cells, units line cells, data offset)."""
    if title_line + _TITLE_LINES > lines.n_lines:
        raise InputError(
            f"{path}: line {title_line + 1}: the Trajectories section ends before its rows "
            "(a rate, names, Frame/Sub Frame/X/Y/Z and units line are expected); export again"
        )
    text, offset = head_lines(source, encoding, _TITLE_LINES, int(lines.starts[title_line]))
    number = title_line + 1  # the file's line number of the title
    rate_cell = text[1].split(",")[0].strip()
    try:
        rate = float(rate_cell)
    except ValueError:
        raise InputError(
            f"{path}: line {number + 1}: {quoted(rate_cell)} is not the Trajectories section's "
            "rate in Hz; export again"
        ) from None
    names = [cell.strip() for cell in text[2].split(",")]
    check_header_cells(path, [name for name in names if name], f"line {number + 2} (the names)")
    axes = [cell.strip() for cell in text[3].split(",")]
    check_header_cells(path, [f"{k}" for k in range(len(axes))], f"line {number + 3}")
    units = [cell.strip() for cell in text[4].split(",")]
    if [a.lower() for a in axes[:2]] != ["frame", "sub frame"]:
        raise InputError(
            f"{path}: line {number + 3}: a Nexus section's columns start with Frame, Sub Frame, "
            f"not {quoted(', '.join(axes[:2]))}; export again"
        )
    return rate, names, axes, units, offset


def _markers(path: Path, names: list[str], axes: list[str], units: list[str], line: int):
    """([marker name], [column of x, y, z per marker], units) of a Trajectories section."""
    found, columns, unit_cells = [], [], []
    for index, cell in enumerate(axes):
        if cell.upper() != "X":
            continue
        if [a.upper() for a in axes[index + 1 : index + 3]] != ["Y", "Z"]:
            raise InputError(
                f"{path}: line {line + 3}: column {index + 1} X is not followed by Y and Z; "
                "export again"
            )
        name = names[index] if index < len(names) else ""
        if not name:
            raise InputError(
                f"{path}: line {line + 2}: no marker name above the X of column {index + 1}; "
                "export again"
            )
        found.append(name)
        columns += [index, index + 1, index + 2]
        unit_cells += [units[k] if k < len(units) else "" for k in (index, index + 1, index + 2)]
    if not found:
        raise InputError(f"{path}: no marker data: the Trajectories section has no X, Y, Z columns")
    if len(set(unit_cells)) > 1:
        shown = ", ".join(quoted(u, 10) for u in sorted(set(unit_cells)))
        raise InputError(
            f"{path}: line {line + 4}: the Trajectories columns mix units ({shown}); export again"
        )
    return found, columns, unit_cells[0]


def read_nexus_csv(path: Path, source: TextSource, encoding: str, rate_hz: float | None) -> Capture:
    """Read the Trajectories section of a Vicon Nexus CSV export (bytes already decoded-checked).

    ``rate_hz`` (already checked) must agree with the section's rate within 0.5 %.
    """
    everything = line_table(source, 0, ",")
    sections = _sections(source, encoding, everything)
    if "trajectories" not in sections:
        shown = ", ".join(title.title() for title in sections)
        raise InputError(
            f"{path}: a Vicon Nexus CSV export without a Trajectories section (sections: "
            f"{shown}); export the marker trajectories"
        )
    title_line = sections["trajectories"]
    file_rate, names, axes, units, offset = _section_header(
        path, source, encoding, everything, title_line
    )
    labels, columns, unit = _markers(path, names, axes, units, title_line + 1)
    scale = unit_scale(path, unit, f"units line {title_line + 5} of the Trajectories section")
    rate = reconcile_rate(path, file_rate, rate_hz, "the rate line of its Trajectories section")
    lines = line_table(source, offset, ",")
    blank = np.flatnonzero(~lines.content)
    n_rows = int(blank[0]) if blank.size else lines.n_lines
    if n_rows == 0:
        raise InputError(f"{path}: no marker data: the Trajectories section has no rows")
    table = CsvTable(path, source, encoding, ",", axes, offset, title_line + 6, lines)
    check_rows(table, n_rows)
    values, clock = read_numbers(table, columns, [0], n_rows)
    numbers = clock[:, 0]
    rows = table.row_lines[:n_rows]
    if not np.isfinite(numbers).all() or not (np.diff(numbers) > 0).all():
        bad = ~np.isfinite(numbers)
        bad[1:] |= ~(np.diff(numbers) > 0)
        row = int(np.flatnonzero(bad)[0])
        raise InputError(
            f"{path}: row {rows[row]}: the frame number is missing or does not increase; "
            "export again"
        )
    points = values.reshape(n_rows, len(labels), 3)
    finish_points(points, scale, None)
    frames = np.round(numbers - numbers[0])
    points, _, note = insert_absent_frames(path, frames, points, rate, "Frame column")
    stripped, prefix = strip_prefixes(labels)
    notes = ["Vicon Nexus CSV export: its Trajectories section read"]
    return Capture(
        path=path,
        format="csv",
        rate_hz=float(rate),
        units=unit,
        labels=stripped,
        prefix=prefix,
        first_frame=round(float(numbers[0])),
        time_s=np.arange(points.shape[0], dtype=np.float64) / rate,
        points_mm=np.ascontiguousarray(points),
        notes=tuple(notes + ([note] if note else [])),
    )
