"""The TRC reader, :func:`read_trc`.

Motion Analysis Cortex, OpenSim, Nokov and Pose2Sim layouts: line 1 ``PathFileType``, lines 2-3
header keys and values (``DataRate`` and ``Units`` are required; NumFrames and NumMarkers are
ignored), line 4 the marker names, line 5 ``X1 Y1 Z1 ...``, which locates the coordinate columns
(so an extra timestamp column is fine). Tab-separated data (whitespace also accepted), CRLF,
trailing tabs, a UTF-8 BOM or GB18030 text. A cell that is empty or holds only spaces (Kaydara's
rows end in a tab and a space) is a missing value. Times are the Time column's first value plus
frame steps of 1/DataRate (the printed Time column is rounded).
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from waistmodel.errors import InputError
from waistmodel.ingest.capture import (
    Capture,
    finish_points,
    frame_steps_from_times,
    insert_absent_frames,
    printed_resolution,
    reconcile_rate,
    unit_scale,
)
from waistmodel.ingest.textio import (
    MISSING_WORDS,
    TextSource,
    check_header_cells,
    head_lines,
    line_table,
    open_text_file,
    quoted,
    text_encoding,
)
from waistmodel.labels import strip_prefixes

__all__ = ["header_values", "read_trc"]

_COORDINATE = re.compile(r"^([XYZ])(\d+)$", re.IGNORECASE)
# a number as pandas reads one (no digit separators, no hexadecimal), or a NaN/inf word
_NUMBER = re.compile(
    r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?|[-+]?(nan|inf|infinity)|-?1\.#(ind|inf|qnan)",
    re.IGNORECASE,
)


def _split_cells(line: str, separator: str = "\t") -> list[str]:
    if separator == ",":
        return line.split(",")
    return line.split("\t") if "\t" in line else line.split()


def _separator(first_line: str) -> str:
    """The column separator of a TRC: a tab, or a comma when line 1 holds commas and no tab
    (a TRC saved from a spreadsheet, as pyomeca's test data is)."""
    return "," if "," in first_line and "\t" not in first_line else "\t"


def _first_bad_cell(
    path: Path,
    lines: Sequence[str],
    line_numbers: Sequence[int],
    columns: Sequence[int],
    problem,
    separator: str = "\t",
):
    """Raise the InputError naming the first data cell that is not a number (blank is missing)."""
    for line, number in zip(lines, line_numbers, strict=True):
        cells = _split_cells(line.rstrip("\r\n"), separator)
        for column in columns:
            cell = cells[column].strip() if column < len(cells) else ""
            if cell and not _NUMBER.fullmatch(cell):
                raise InputError(
                    f"{path}: row {number}, column {column + 1}: {cell[:40]!r} is not a number; "
                    "fix or re-export the file"
                )
    said = " ".join(str(problem).split())[:200]
    raise InputError(f"{path}: data rows could not be read as numbers ({said}); re-export the file")


def _header_lines(path: Path, source: TextSource, encoding: str) -> tuple[list[str], int]:
    """The five header lines (a blank line after line 3 skipped) and the offset after them."""
    head, _ = head_lines(source, encoding, 1)
    if not head or not any(block.strip() for _, block in source.blocks()):
        raise InputError(f"{path}: empty file (only blank space); export the capture again")
    lines: list[str] = []
    position = 0
    blank = " \t\r" + ("," if _separator(head[0]) == "," else "")
    while len(lines) < 5 and position < source.size:
        (line,), position = head_lines(source, encoding, 1, position)
        if len(lines) >= 3 and not line.strip(blank):
            continue  # a blank line inside the header
        lines.append(line)
    if not lines[0].lstrip().lower().startswith("pathfiletype"):
        looks = "; it looks like a CSV file" if "," in lines[0] else ""
        raise InputError(
            f"{path}: not a TRC file: line 1 does not start with 'PathFileType'{looks}; "
            "check the export or the file's extension"
        )
    if len(lines) < 5:
        raise InputError(
            f"{path}: TRC header incomplete: expected 5 header lines (PathFileType, keys, "
            f"values, marker names, X1 Y1 Z1 ...), found {len(lines)}"
        )
    return lines, position


def header_values(
    path: Path, keys_line: str, values_line: str, separator: str = "\t"
) -> dict[str, str]:
    """{key (lower case): value} of header lines 2 and 3, matched by name.

    Both lines are split on runs of tabs and spaces (Cortex pads with runs of tabs, others with
    spaces), so the n-th key names the n-th value whatever the padding. A line of values that
    does not hold one value per key is refused, unless its tab-separated cells line up with the
    keys' (an empty value in its column). In a comma-separated TRC a key and its value share a
    column (trailing empty cells are ignored).

    >>> header_values(Path("t.trc"), "DataRate\t\tUnits", "100\t\t\t\tmm")
    {'datarate': '100', 'units': 'mm'}
    >>> header_values(Path("t.trc"), "DataRate,Units,,", "100,mm,,", ",")
    {'datarate': '100', 'units': 'mm'}
    """
    if separator == ",":
        key_cells = [cell.strip() for cell in keys_line.split(",")]
        value_cells = [cell.strip() for cell in values_line.split(",")]
        value_cells += [""] * max(0, len(key_cells) - len(value_cells))
        if any(value_cells[len(key_cells) :]):
            raise InputError(
                f"{path}: header line 3 holds values beyond the {len(key_cells)} columns of "
                "the keys of line 2 (DataRate, CameraRate, NumFrames, ...); fix the header"
            )
        pairs = zip(key_cells, value_cells[: len(key_cells)], strict=True)
        return {key.lower(): value for key, value in pairs if key}
    keys, values = keys_line.split(), values_line.split()
    if len(keys) != len(values):
        key_cells = [cell.strip() for cell in keys_line.split("\t")]
        value_cells = [cell.strip() for cell in values_line.split("\t")]
        if len(key_cells) != len(value_cells) or "\t" not in keys_line:
            raise InputError(
                f"{path}: header line 3 holds {len(values)} values for the {len(keys)} keys of "
                "line 2 (DataRate, CameraRate, NumFrames, NumMarkers, Units, ...); fix the header"
            )
        keys, values = key_cells, value_cells
    return {key.lower(): value for key, value in zip(keys, values, strict=True) if key}


@dataclass
class _Layout:
    """Where a TRC's columns are: marker names, the column of each marker's X, and the Frame#
    and Time columns (None when absent)."""

    names: list[str]
    x_columns: list[int]
    frame_column: int | None
    time_column: int | None
    leading: list[str]  # the names of the columns before the markers' (Frame#, Time, ...)

    @property
    def needed(self) -> int:
        """Cells a data row must hold."""
        return self.x_columns[-1] + 3


def _leading_columns(cells: Sequence[str]) -> tuple[int | None, int | None]:
    lowered = [cell.strip().lower() for cell in cells]
    frame_column = next((i for i, c in enumerate(lowered) if c.startswith("frame")), None)
    time_column = next((i for i, c in enumerate(lowered) if c == "time"), None)
    return frame_column, time_column


def _coordinate_columns(path: Path, lines: list[str], separator: str) -> _Layout:
    """The :class:`_Layout` that header lines 4 and 5 give, by position."""
    name_cells = lines[3].split(separator)
    coordinate_cells = [cell.strip() for cell in lines[4].split(separator)]
    check_header_cells(path, [str(k) for k in range(len(coordinate_cells))], "header line 5")
    x_columns = []
    for index, cell in enumerate(coordinate_cells):
        match = _COORDINATE.match(cell)
        if match and match.group(1).upper() == "X":
            following = [c.upper() for c in coordinate_cells[index + 1 : index + 3]]
            number = match.group(2)
            if following != [f"Y{number}", f"Z{number}"]:
                raise InputError(
                    f"{path}: header line 5: {quoted(cell)} is not followed by Y{number} "
                    f"Z{number}; fix the coordinate names"
                )
            x_columns.append(index)
    if not x_columns:
        raise InputError(
            f"{path}: no marker data: header line 5 names no X1 Y1 Z1 coordinate columns"
        )
    frame_column, time_column = _leading_columns(name_cells)
    lead = 1 + max((c for c in (frame_column, time_column) if c is not None), default=-1)
    if x_columns[0] < lead:  # line 5 written without the cells of Frame# and Time: shift it
        x_columns = [index + lead - x_columns[0] for index in x_columns]
    aligned = [name_cells[i].strip() if i < len(name_cells) else "" for i in x_columns]
    if all(aligned):
        names = aligned
    else:
        listed = [cell.strip() for cell in name_cells[x_columns[0] :] if cell.strip()]
        if len(listed) != len(x_columns):
            raise InputError(
                f"{path}: header line 4 names {len(listed)} markers but line 5 has "
                f"{len(x_columns)} X/Y/Z column groups; fix the header"
            )
        names = listed
    named = [cell.strip() for cell in name_cells if cell.strip()]
    leading = named[: max(len(named) - len(names), 0)]
    frame_column, time_column = _leading_columns(name_cells[: x_columns[0]])
    return _Layout(names, x_columns, frame_column, time_column, leading)


def _settle_layout(layout: _Layout, row_cells: np.ndarray, trailing: np.ndarray) -> _Layout:
    """The layout the data rows hold: the header's positions, or, when its lines 4 and 5 hold
    separators more than the rows (OpenSim writes a tab too many after ``Time``), the leading
    columns line 4 names followed by 3 columns per marker.

    The rows decide: their usual number of cells (a trailing separator not counted, or counted
    when the last marker's cells are empty) less 3 per marker is the number of leading columns.
    Positions that are not 3 apart, or rows that agree with neither count, keep the header's
    positions (and a row that is short is refused)."""
    n_markers, first_x = len(layout.names), layout.x_columns[0]
    regular = layout.x_columns == [first_x + 3 * j for j in range(n_markers)]
    lead = len(layout.leading)
    if not regular or lead >= first_x or row_cells.size == 0:
        return layout
    held = int(np.median(row_cells - trailing)) - 3 * n_markers
    if held != lead:  # a last marker left empty (its cells before a final tab) is no trailer
        held = int(np.median(row_cells)) - 3 * n_markers
        if held == first_x or held != lead:
            return layout
    frame_column, time_column = _leading_columns(layout.leading)
    x_columns = [lead + 3 * j for j in range(n_markers)]
    return _Layout(layout.names, x_columns, frame_column, time_column, layout.leading)


def _row_lines(path: Path, source: TextSource, position: int, separator: str):
    """The line table of the data rows, the index of each row among the lines (lines of blanks
    and separators only are no frame) and each row's cell count."""
    lines = line_table(source, position, separator, separator_blank=True)
    data_lines = np.flatnonzero(lines.content)
    if data_lines.size == 0:
        raise InputError(f"{path}: no marker data: the TRC has a header but no data rows")
    tab_separated = separator == "," or bool(lines.separators[data_lines[0]])
    if tab_separated:
        cells = lines.separators[data_lines] + 1
    else:  # whitespace-separated: count the runs of non-blank characters
        cells = lines.tokens[data_lines]
    return lines, data_lines, tab_separated, cells


def _data_rows(
    path: Path,
    source: TextSource,
    position: int,
    rows: tuple,
    layout: _Layout,
    separator: str,
):
    """The layout's columns of the data rows (float64), each row's line number and the columns
    read (in the order of the array's)."""
    lines, data_lines, tab_separated, cells = rows
    usecols = sorted(
        {c for c in (layout.frame_column, layout.time_column) if c is not None}
        | {x + k for x in layout.x_columns for k in range(3)}
    )
    # line numbers in the file of each data row (1-based)
    line_numbers = source.read(0, position).count(b"\n") + 1 + data_lines
    needed = layout.needed
    short = np.flatnonzero(cells < needed)
    if short.size:
        row = int(short[0])
        raise InputError(
            f"{path}: row {int(line_numbers[row])} has {int(cells[row])} cells but the header "
            f"names {needed} ({len(layout.names)} markers); the file is cut short or damaged"
        )
    handle = source.open()
    handle.seek(position)
    try:
        frame = pd.read_csv(
            handle,
            sep=separator if tab_separated else r"\s+",
            header=None,
            names=range(max(int(cells.max()), usecols[-1] + 1)),
            usecols=usecols,
            dtype=np.float64,
            engine="c",
            skip_blank_lines=True,
            skipinitialspace=True,  # a cell of spaces is empty: a missing value
            na_values=list(MISSING_WORDS),  # NaN in any letter case, MSVC's 1.#IND, ...
            quoting=csv.QUOTE_NONE,  # TRC cells are never quoted
            encoding="latin-1",  # data rows are numbers; any byte decodes
        )
    except (ValueError, pd.errors.ParserError) as exc:
        text_lines = (
            source.read(int(lines.starts[i]), int(lines.ends[i])).decode("latin-1")
            for i in data_lines
        )
        _first_bad_cell(path, text_lines, [int(n) for n in line_numbers], usecols, exc, separator)
    finally:
        handle.close()
    table = frame.to_numpy(dtype=np.float64)
    del frame
    # pandas skips empty lines only: drop the rows of lines that hold blanks or separators only
    read = lines.ends > lines.starts
    if table.shape[0] == int(np.count_nonzero(read)) and table.shape[0] != data_lines.size:
        table = table[lines.content[read]]
    return table, line_numbers, usecols


def _frames(path: Path, frames, times, rate: float, line_numbers) -> tuple[np.ndarray, str]:
    """Frame index of each row from the first. Frame# must increase and Time must not go back;
    a step is as many frames as the longer of the two says (a Time step longer than 1.5
    frames skips frames), so rows deleted from a file are found by either column."""
    steps = np.ones(max(len(line_numbers) - 1, 0))
    where = []
    if frames is not None and np.isfinite(frames).all():
        frame_steps = np.diff(frames)
        if frame_steps.size and not (frame_steps > 0).all():
            row = int(np.flatnonzero(~(frame_steps > 0))[0]) + 1
            raise InputError(
                f"{path}: row {int(line_numbers[row])}: Frame# does not increase "
                f"({frames[row - 1]:g} then {frames[row]:g}); sort or fix the rows"
            )
        steps = np.maximum(steps, np.round(frame_steps))
        where.append("Frame#")
    if times is not None and np.isfinite(times).all() and times.size > 1:
        # a printed time is off by half its resolution at most, a step by the resolution
        slack = printed_resolution(times) + 1e-9
        if not (np.diff(times) > -slack).all():
            row = int(np.flatnonzero(~(np.diff(times) > -slack))[0]) + 1
            raise InputError(
                f"{path}: row {int(line_numbers[row])}: Time decreases ({times[row - 1]:g} then "
                f"{times[row]:g}); sort or fix the rows"
            )
        typical_s = float(np.median(np.diff(times)))
        if not typical_s <= 1.5 / rate + slack:
            raise InputError(
                f"{path}: the Time column steps {typical_s:g} s from row to row "
                f"({1 / typical_s:g} Hz) but DataRate says {rate:g} Hz; fix DataRate on "
                "header line 3 (or give the rate with --rate) or the Time column"
            )
        steps = np.maximum(steps, np.diff(frame_steps_from_times(times, 1 / rate, slack)))
        where.append("Time")
    shown = " and ".join(where) + " column" + ("s" if len(where) > 1 else "")
    return np.concatenate(([0.0], np.cumsum(steps))), shown if where else "rows"


def read_trc(path: Path, rate_hz: float | None) -> Capture:
    """Read a TRC file into a :class:`~waistmodel.ingest.capture.Capture`.

    Parameters
    ----------
    path
        The TRC file.
    rate_hz
        A given frame rate (already checked, see
        :func:`~waistmodel.ingest.capture.check_rate_argument`); it must agree with the
        header's DataRate within 0.5 %, and is used when the header lacks one.

    Raises
    ------
    InputError
        For any bad input; the message is one line naming the file.

    Notes
    -----
    :func:`waistmodel.ingest.readers.read_capture` calls this after checking the path (it exists,
    is a file, is not empty) and the rate; use that unless the checks are done.
    """
    source = open_text_file(path, "TRC")
    encoding = text_encoding(path, source, "TRC")
    header, position = _header_lines(path, source, encoding)
    separator = _separator(header[0])
    meta = header_values(path, header[1], header[2], separator)
    try:
        file_rate = float(meta["datarate"]) if "datarate" in meta else None
    except ValueError:
        file_rate = None
    rate = reconcile_rate(path, file_rate, rate_hz, "DataRate on header line 3")
    units = meta.get("units", "")
    scale = unit_scale(path, units, "Units on header line 3")
    layout = _coordinate_columns(path, header, separator)
    rows = _row_lines(path, source, position, separator)
    lines, data_lines = rows[0], rows[1]
    trailing = lines.last[data_lines] == ord(separator)
    layout = _settle_layout(layout, rows[3], trailing)
    table, line_numbers, usecols = _data_rows(path, source, position, rows, layout, separator)
    del rows, lines, data_lines, trailing
    names, x_columns = layout.names, layout.x_columns
    frame_column, time_column = layout.frame_column, layout.time_column
    position_of = {column: i for i, column in enumerate(usecols)}
    coordinate_positions = [position_of[x + k] for x in x_columns for k in range(3)]
    n_rows = table.shape[0]
    points = np.ascontiguousarray(table[:, coordinate_positions]).reshape(n_rows, len(names), 3)
    frames = table[:, position_of[frame_column]] if frame_column is not None else None
    times = table[:, position_of[time_column]] if time_column is not None else None
    del table
    finish_points(points, scale, None)
    start_s = float(times[0]) if times is not None and math.isfinite(times[0]) else 0.0
    first_frame = 1
    if frames is not None and np.isfinite(frames).all():
        first_frame = round(float(frames[0]))
    steps, where = _frames(path, frames, times, rate, line_numbers)
    points, _, note = insert_absent_frames(path, steps, points, rate, where)
    labels, prefix = strip_prefixes(names)
    notes = [note] if note else []
    stated = meta.get("numframes", "").strip()
    if stated.isdigit() and int(stated) != n_rows:  # the rows decide, as ezc3d's data do a C3D's
        notes.append(f"header NumFrames says {int(stated)}; the file holds {n_rows} rows (read)")
    return Capture(
        path=path,
        format="trc",
        rate_hz=rate,
        units=units,
        labels=labels,
        prefix=prefix,
        first_frame=first_frame,
        time_s=start_s + np.arange(points.shape[0], dtype=np.float64) / rate,
        points_mm=points,
        notes=tuple(notes),
    )
