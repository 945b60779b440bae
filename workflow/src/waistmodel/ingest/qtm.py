"""Qualisys Track Manager (QTM) 3D TSV exports: :func:`is_qtm_export` and :func:`read_qtm_tsv`.

QTM writes a tab-separated file of

1. header lines, a key in capitals and its values: ``NO_OF_FRAMES``, ``NO_OF_CAMERAS``,
   ``NO_OF_MARKERS``, ``FREQUENCY``, ``NO_OF_ANALOG``, ``ANALOG_FREQUENCY``, ``DESCRIPTION``,
   ``TIME_STAMP``, ``DATA_INCLUDED`` (``3D``), ``MARKER_NAMES`` (one name per cell),
   ``TRAJECTORY_TYPES``;
2. (QTM 2.x and later) a line of column names, ``Frame``, ``Time``, ``<marker> X``, ``<marker>
   Y``, ``<marker> Z``, …;
3. the rows: a frame number and a time (when line 2 names them), then X, Y, Z of each marker
   in mm (0, 0, 0 or empty cells where a marker is not seen).

Read: every marker of ``MARKER_NAMES``, at ``FREQUENCY``, in millimetres (QTM's unit for 3D
data); a jump in the Frame column is frames absent (missing samples). NO_OF_FRAMES is not
trusted (the rows decide). A 6D (rigid body) or analog-only export is refused.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from waistmodel.errors import InputError
from waistmodel.ingest.capture import (
    Capture,
    finish_points,
    insert_absent_frames,
    reconcile_rate,
)
from waistmodel.ingest.clock import check_increasing
from waistmodel.ingest.csvrows import CsvTable, check_rows, read_numbers
from waistmodel.ingest.textio import (
    TextSource,
    check_header_cells,
    head_lines,
    iter_lines,
    line_table,
    open_text_file,
    quoted,
    text_encoding,
)
from waistmodel.labels import strip_prefixes

__all__ = ["is_qtm_export", "read_qtm_tsv"]

_KEY = re.compile(r"^[A-Z][A-Z0-9_]*$")
_MAX_HEADER_LINES = 64


def is_qtm_export(path: Path) -> bool:
    """Whether a file's first line is QTM's ``NO_OF_FRAMES`` header line."""
    try:
        with path.open("rb") as handle:
            head = handle.read(64)
    except OSError:
        return False
    return head.lstrip(b"\xef\xbb\xbf").split(b"\t")[0].strip() == b"NO_OF_FRAMES"


def _header(path: Path, source: TextSource, encoding: str):
    """({key: [values]}, the column-names line or None, offset of the data, its line number)."""
    keys: dict[str, list[str]] = {}
    before = 0  # the offset of the line
    for number, (line, after) in enumerate(iter_lines(source, encoding), start=1):
        cells = line.rstrip("\t ").split("\t")
        key = cells[0].strip()
        if _KEY.fullmatch(key):
            keys[key] = [cell.strip() for cell in cells[1:]]
            before = after
            if number < _MAX_HEADER_LINES:
                continue
        if number >= _MAX_HEADER_LINES or not line.strip():
            raise InputError(
                f"{path}: QTM TSV header: line {number} is neither a header line (a KEY and its "
                "values) nor the data; export again from QTM"
            )
        if key.lower() == "frame":
            return keys, [cell.strip() for cell in cells], after, number + 1
        return keys, None, before, number
    raise InputError(f"{path}: no marker data: the QTM TSV has a header but no data rows")


def _layout(path: Path, keys: dict[str, list[str]], columns: list[str] | None, first_cells: int):
    """(marker names, column of each X, the Frame column or None, column names)."""
    included = " ".join(keys.get("DATA_INCLUDED", ["3D"])).upper()
    if "3D" not in included:
        raise InputError(
            f"{path}: a QTM TSV export of {quoted(included, 20)} data, not 3D marker "
            "trajectories; export the 3D data (File > Export > To TSV, 3D data)"
        )
    names = [name for name in keys.get("MARKER_NAMES", []) if name]
    if not names:
        raise InputError(
            f"{path}: no marker data: the QTM TSV header has no MARKER_NAMES line; export the "
            "3D data with its header"
        )
    check_header_cells(path, names, "MARKER_NAMES")
    if columns is not None:
        wanted = f"{names[0]} X".lower()
        lowered = [cell.lower() for cell in columns]
        lead = lowered.index(wanted) if wanted in lowered else len(columns) - 3 * len(names)
        frame = lowered.index("frame") if "frame" in lowered[:lead] else None
    else:  # QTM 1.x: no names line; the rows hold the coordinates only (or frame and time)
        lead, frame = max(first_cells - 3 * len(names), 0), None
        columns = [f"{k + 1}" for k in range(lead)]
        columns += [f"{name} {axis}" for name in names for axis in "XYZ"]
    if lead < 0 or lead + 3 * len(names) > len(columns):
        raise InputError(
            f"{path}: the QTM TSV names {len(names)} markers in MARKER_NAMES but its columns "
            f"hold {len(columns)} cells; export again from QTM"
        )
    return names, [lead + 3 * m for m in range(len(names))], frame, columns[: lead + 3 * len(names)]


def read_qtm_tsv(path: Path, rate_hz: float | None) -> Capture:
    """Read a QTM 3D TSV export into a :class:`~waistmodel.ingest.capture.Capture`.

    ``rate_hz`` (already checked) must agree with the header's FREQUENCY within 0.5 %.
    """
    source = open_text_file(path, "QTM TSV")
    encoding = text_encoding(path, source, "QTM TSV")
    keys, columns, offset, first_line = _header(path, source, encoding)
    try:
        file_rate = float(keys.get("FREQUENCY", [""])[0])
    except (ValueError, IndexError):
        file_rate = None
    rate = reconcile_rate(path, file_rate, rate_hz, "FREQUENCY header line")
    (first_row,), _ = head_lines(source, encoding, 1, offset)
    names, x_columns, frame, columns = _layout(
        path, keys, columns, len(first_row.rstrip("\t ").split("\t"))
    )
    lines = line_table(source, offset, "\t")
    table = CsvTable(path, source, encoding, "\t", columns, offset, first_line, lines)
    check_rows(table)
    wanted = [x + k for x in x_columns for k in range(3)]
    values, clock = read_numbers(table, wanted, [frame] if frame is not None else [])
    n_rows = values.shape[0]
    points = values.reshape(n_rows, len(names), 3)
    finish_points(points, 1.0, None)  # QTM writes 3D data in mm
    first_frame, note = 1, None
    if frame is not None:
        numbers = clock[:, 0]
        check_increasing(path, numbers, table.row_lines[:n_rows], "the frame number")
        first_frame = round(float(numbers[0]))
        steps = np.round(numbers - numbers[0])
        points, _, note = insert_absent_frames(path, steps, points, rate, "Frame column")
    labels, prefix = strip_prefixes(names)
    notes = ["Qualisys QTM TSV export: its 3D marker trajectories read (mm)"]
    return Capture(
        path=path,
        format="tsv",
        rate_hz=float(rate),
        units="mm",
        labels=labels,
        prefix=prefix,
        first_frame=first_frame,
        time_s=np.arange(points.shape[0], dtype=np.float64) / rate,
        points_mm=np.ascontiguousarray(points),
        notes=tuple(notes + ([note] if note else [])),
    )
