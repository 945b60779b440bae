"""The CSV reader, :func:`read_csv`, for plain marker tables and Vicon Nexus CSV exports.

Plain tables: one row per frame, separated by commas, semicolons or tabs (Excel's ``sep=;``
first line names the separator). Decimal commas are accepted with semicolons or tabs, and with
commas when the cells are quoted (``"1,5"``); the decimal mark is decided from the whole file,
not its first row. Coordinates in columns ``<marker>_x/_y/_z`` or ``<marker>.X/.Y/.Z``,
optionally with a unit suffix (``LASI_x_mm``, ``LASI_x_m``, ``LASI_x_cm``). Units: the suffix, or
a first line ``# units: m``; both absent means millimetres. Time in a column ``time``,
``time_s``, ``Time`` or ``t`` (seconds); the rate is the number of frame steps over the time
span, so a rounded time column (3 decimals at 120 Hz) gives the true rate; without one, rows are
frames at the rate given by ``rate_hz`` (numbered by a ``frame`` column when there is one).

Vicon Nexus exports (:mod:`waistmodel.ingest.nexus`) are recognised by their section title
lines and read from their ``Trajectories`` section; OptiTrack Motive exports
(:mod:`waistmodel.ingest.motive`) by their first line ``Format Version,…``.

A jump in the time (or frame-number) column is frames absent from the file: they are read as
missing samples (:func:`~waistmodel.ingest.capture.insert_absent_frames`). The file is read in
chunks into one float64 array: peak memory stays near twice the file's size.
"""

from __future__ import annotations

import csv
import re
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
from waistmodel.ingest.clock import check_increasing, time_column_clock
from waistmodel.ingest.csvrows import CsvTable, check_rows, read_numbers
from waistmodel.ingest.motive import is_motive_export, read_motive_csv
from waistmodel.ingest.nexus import is_nexus_export, read_nexus_csv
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

__all__ = ["CsvTable", "read_csv", "read_numbers"]

_CSV_COORDINATE = re.compile(
    r"^(?P<marker>.+?)[._ ](?P<axis>[xyz])(?:[_ ]?[\[(]?(?P<unit>mm|cm|m)[\])]?)?$",
    re.IGNORECASE,
)
_CSV_UNITS_LINE = re.compile(r"^#\s*units?\s*[:=]\s*(?P<unit>\S+)", re.IGNORECASE)
_CSV_TIME = ("time", "time_s", "t")
_CSV_FRAME = ("frame", "frame#", "frames", "frame_number")
#: the channels an inertial sensor's export names (APDM, Xsens, Noraxon, Delsys, ...)
_INERTIAL = (
    ("acceleration", re.compile(r"acc(el|eleration|_|\b)")),
    ("angular rate", re.compile(r"gyr|angular")),
    ("magnetic field", re.compile(r"magnet")),
    ("orientation", re.compile(r"quat|orientation")),
)
_SEP_LINE = re.compile(r'^"?sep=(?P<sep>[^"\w\r\n ])"?[,;\t ]*$', re.IGNORECASE)  # Excel's


# --------------------------------------------------------------------------- the layout


def _header_row(
    path: Path, source: TextSource, encoding: str
) -> tuple[int, int, str, str, str | None]:
    """(line index of the header row, offset after it, the row, column separator, units of a
    ``# units:`` line or None), reading the lines one at a time.

    Blank and ``#`` lines before the header are skipped; Excel's first line ``sep=;`` names the
    separator, else it is the one of comma, semicolon and tab the header row holds most.
    """
    stated_units, declared, header = None, None, None
    skip, offset = 0, 0
    for skip, (line, after) in enumerate(iter_lines(source, encoding)):
        offset = after
        if skip == 0 and (declared := _SEP_LINE.match(line.strip(" \r\n"))):
            continue
        if not line.strip() or line.lstrip().startswith("#"):
            match = _CSV_UNITS_LINE.match(line.strip())
            stated_units = match.group("unit") if match else stated_units
            continue
        header = line
        break
    if header is None:
        raise InputError(f"{path}: empty file (no header row); export the capture again")
    if header.lstrip().lower().startswith("pathfiletype"):
        raise InputError(
            f"{path}: not a CSV file: it looks like a TRC file (line 1 'PathFileType'); "
            "rename it to .trc"
        )
    separator = declared.group("sep") if declared else max((",", ";", "\t"), key=header.count)
    if header.count(separator) == 0:
        raise InputError(
            f"{path}: no marker data: the header row has one column; separate columns with "
            "commas, semicolons or tabs"
        )
    return skip, offset, header, separator, stated_units


def header_cells(path: Path, line: str, separator: str, where: str) -> list[str]:
    """The cells of a header line as a CSV reader reads them (quoted names may hold quotes or
    separators); an unclosed quote, too many cells or a name twice are refused."""
    if line.count('"') % 2:
        raise InputError(
            f'{path}: {where} holds an unclosed quote ("); remove it or close the quoted name'
        )
    cells = [cell.strip() for cell in next(csv.reader([line], delimiter=separator))]
    check_header_cells(path, cells, where)
    return cells


def _decimal_mark(source: TextSource, offset: int, separator: str) -> str:
    """``","`` when the data rows hold decimal commas (anywhere in the file), else ``"."``.

    With semicolons or tabs between the columns a comma between digits is a decimal comma; with
    commas, only inside a quoted cell (``"1,5"``). Searched block by block (the blocks overlap
    by a line's worth, so a match across a block boundary is found).
    """
    if separator != ",":
        pattern = re.compile(rb"\d,\d")
    else:
        pattern = re.compile(rb'"[ \t]*[-+]?\d*,\d+(?:[eE][-+]?\d+)?[ \t]*"')
    tail = b""
    for _, block in source.blocks(offset):
        joined = tail + block
        if pattern.search(joined):
            return ","
        tail = joined[-256:]
    return "."


def _plain_table(path: Path, source: TextSource, encoding: str) -> tuple[CsvTable, str | None]:
    """The layout of a plain CSV table, and the units of a ``# units:`` line."""
    skip, offset, header, separator, stated_units = _header_row(path, source, encoding)
    columns = header_cells(path, header, separator, "the header row")
    table = CsvTable(
        path=path,
        source=source,
        encoding=encoding,
        separator=separator,
        columns=columns,
        offset=offset,
        first_line=skip + 2,
        lines=line_table(source, offset, separator),
    )
    check_rows(table)
    table.decimal = _decimal_mark(source, offset, separator)
    if table.decimal == ",":
        table.notes.append("decimal commas (read as decimal points)")
    return table, stated_units


def _no_marker_columns(path: Path, columns: list[str], inertial: list[str]) -> None:
    """Refuse a table without coordinate columns, saying what it holds: the words of an
    inertial sensor's channels (``inertial``, found on its first lines) or its first columns."""
    if inertial:
        raise InputError(
            f"{path}: no marker positions (an IMU export? columns of "
            f"{', '.join(inertial)}): the waist model needs marker trajectories; export them "
            "from the motion capture system (C3D, TRC, or a CSV of <marker>_x/_y/_z columns)"
        )
    named = [cell for cell in columns if cell]
    shown = ", ".join(quoted(c, 20) for c in named[:6]) + (", …" if len(named) > 6 else "")
    raise InputError(
        f"{path}: no marker data: none of its {len(columns)} columns ({shown}) is named "
        "<marker>_x/_y/_z or <marker>.X/.Y/.Z; name the coordinate columns so, or export C3D "
        "or TRC"
    )


def _inertial_channels(source: TextSource, encoding: str, offset: int, header: str) -> list[str]:
    """The kinds of inertial-sensor channel (acceleration, angular rate, ...) that the header
    row and the two lines after it name; empty for a marker table."""
    following, _ = head_lines(source, encoding, 2, offset)
    text = " ".join([header, *following]).lower()
    return [kind for kind, pattern in _INERTIAL if pattern.search(text)]


def _marker_columns(
    path: Path, columns: list[str], stated_units: str | None, inertial: list[str] = ()
):
    """({marker: [column index of x, y, z]}, units) of a plain table's header."""
    markers: dict[str, dict[str, int]] = {}
    units_seen: set[str | None] = set()
    for index, column in enumerate(columns):
        match = _CSV_COORDINATE.match(column)
        if match:
            axes = markers.setdefault(match.group("marker"), {})
            axes[match.group("axis").lower()] = index
            units_seen.add(match.group("unit").lower() if match.group("unit") else None)
    if not markers:
        _no_marker_columns(path, columns, inertial)
    incomplete = {name: sorted(axes) for name, axes in markers.items() if len(axes) != 3}
    if incomplete:
        name, axes = next(iter(incomplete.items()))
        raise InputError(
            f"{path}: marker {quoted(name)} has columns for {', '.join(axes)} only; every "
            "marker needs x, y and z"
        )
    suffix_units = units_seen - {None}
    if len(suffix_units) > 1 or (suffix_units and None in units_seen):
        found = ", ".join(sorted(unit or "none" for unit in units_seen))
        raise InputError(
            f"{path}: coordinate columns mix units ({found}); give every coordinate column "
            "the same unit suffix"
        )
    if suffix_units and stated_units and stated_units.lower() not in suffix_units:
        raise InputError(
            f"{path}: '# units: {quoted(stated_units, 10)[1:-1]}' contradicts the column suffix "
            f"_{next(iter(suffix_units))}; make them agree"
        )
    units = next(iter(suffix_units)) if suffix_units else (stated_units or "mm")
    return {name: [axes[a] for a in "xyz"] for name, axes in markers.items()}, units


# --------------------------------------------------------------------------- the numbers


# --------------------------------------------------------------------------- the reader


def _timed_frames(
    table: CsvTable, clock: np.ndarray | None, n_rows: int, names, rate_hz: float | None
):
    """(rate, time of each row, frame index of each row) from a time column, or from a frame
    column and the given rate, or from the given rate alone (``clock``: the time column, else
    the frame column, else None)."""
    path, rows = table.path, table.row_lines[:n_rows]
    time_name, frame_name = names
    if rows.size < n_rows:
        rows = np.arange(n_rows) + table.first_line
    if time_name is not None:
        time_s = clock
        check_increasing(path, time_s, rows, "time")
        file_rate, resolution_hz, frames, clock_notes = time_column_clock(time_s)
        table.notes += clock_notes
        what = f"from its {quoted(time_name, 20)} column"
        rate = reconcile_rate(path, file_rate, rate_hz, what, resolution_hz=resolution_hz)
        return rate, time_s, frames
    if rate_hz is None:
        raise InputError(
            f"{path}: no time column ({', '.join(_CSV_TIME)}) and no frame rate; add a time "
            "column in seconds or give the rate (--rate HZ or the sheet's rate_hz)"
        )
    if frame_name is None:
        return rate_hz, np.arange(n_rows) / rate_hz, np.arange(n_rows)
    numbers = clock
    check_increasing(path, numbers, rows, "the frame number")
    frames = np.round(numbers - numbers[0])
    return rate_hz, frames / rate_hz, frames


def read_csv(path: Path, rate_hz: float | None) -> Capture:
    """Read a CSV marker table (or a Vicon Nexus CSV export) into a
    :class:`~waistmodel.ingest.capture.Capture`.

    Parameters
    ----------
    path
        The CSV file.
    rate_hz
        A given frame rate (already checked, see
        :func:`~waistmodel.ingest.capture.check_rate_argument`): needed without a time
        column, else it must agree with the rate of the times within 0.5 %; within the
        rounding of the printed times it is the rate used.

    Raises
    ------
    InputError
        For any bad input; the message is one line naming the file.

    Notes
    -----
    :func:`waistmodel.ingest.readers.read_capture` calls this after checking the path (it exists,
    is a file, is not empty) and the rate; use that unless the checks are done.
    """
    source = open_text_file(path, "CSV")
    encoding = text_encoding(path, source, "CSV")
    if is_nexus_export(source, encoding):
        return read_nexus_csv(path, source, encoding, rate_hz)
    if is_motive_export(source, encoding):
        return read_motive_csv(path, source, encoding, rate_hz)
    table, stated_units = _plain_table(path, source, encoding)
    header = table.separator.join(table.columns)
    inertial = _inertial_channels(source, encoding, table.offset, header)
    markers, units = _marker_columns(path, table.columns, stated_units, inertial)
    scale = unit_scale(path, units, "'# units:' line or column suffix")
    lower = {c.lower(): i for i, c in enumerate(table.columns)}
    time_index = next((lower[n] for n in _CSV_TIME if n in lower), None)
    frame_index = next((lower[n] for n in _CSV_FRAME if n in lower), None)
    ordered = [index for axes in markers.values() for index in axes]
    clock = [c for c in (time_index, frame_index) if c is not None]
    values, clocks = read_numbers(table, ordered, clock)
    n_frames = values.shape[0]
    first_frame = 1
    if frame_index is not None and np.isfinite(clocks[0, -1]):
        first_frame = round(float(clocks[0, -1]))
    names = (
        table.columns[time_index] if time_index is not None else None,
        table.columns[frame_index] if frame_index is not None else None,
    )
    rate, time_s, frames = _timed_frames(
        table, clocks[:, 0] if clock else None, n_frames, names, rate_hz
    )
    points = values.reshape(n_frames, len(markers), 3)
    finish_points(points, scale, None)
    where = "time column" if time_index is not None else "frame column"
    points, present, note = insert_absent_frames(path, frames, points, rate, where)
    if note is not None:
        table.notes.append(note)
        time_s = np.interp(np.arange(points.shape[0]), present, time_s)
    labels, prefix = strip_prefixes(list(markers))
    return Capture(
        path=path,
        format="csv",
        rate_hz=float(rate),
        units=units,
        labels=labels,
        prefix=prefix,
        first_frame=first_frame,
        time_s=np.ascontiguousarray(time_s, dtype=np.float64),
        points_mm=np.ascontiguousarray(points),
        notes=tuple(table.notes),
    )
