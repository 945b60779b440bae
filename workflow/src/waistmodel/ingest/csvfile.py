"""The CSV reader, :func:`read_csv`.

One row per frame, separated by commas, semicolons or tabs (Excel's ``sep=;`` first line names
the separator). Decimal commas are accepted with semicolons or tabs, and with commas when the
cells are quoted (``"1,5"``); the decimal mark is decided from the whole file, not its first row.
Coordinates in columns ``<marker>_x/_y/_z`` or ``<marker>.X/.Y/.Z``, optionally with a unit suffix
(``LASI_x_mm``, ``LASI_x_m``, ``LASI_x_cm``). Units: the suffix, or a first line ``# units: m``;
both absent means millimetres. Time in a column ``time``, ``time_s``, ``Time`` or ``t``
(seconds); the rate is the number of frame steps over the time span, so a rounded time column
(3 decimals at 120 Hz) gives the true rate; without one, rows are frames at the rate given by
``rate_hz`` (numbered by a ``frame`` column when there is one).
"""

from __future__ import annotations

import csv
import io
import re
from pathlib import Path

import numpy as np
import pandas as pd

from waistmodel.errors import InputError
from waistmodel.ingest.capture import (
    Capture,
    decode_text,
    finish_points,
    reconcile_rate,
    unit_scale,
)
from waistmodel.labels import strip_prefixes

__all__ = ["read_csv"]

_CSV_COORDINATE = re.compile(
    r"^(?P<marker>.+?)[._ ](?P<axis>[xyz])(?:[_ ]?[\[(]?(?P<unit>mm|cm|m)[\])]?)?$",
    re.IGNORECASE,
)
_CSV_UNITS_LINE = re.compile(r"^#\s*units?\s*[:=]\s*(?P<unit>\S+)", re.IGNORECASE)
_CSV_TIME = ("time", "time_s", "t")
_CSV_FRAME = ("frame", "frame#", "frames", "frame_number")


def _printed_resolution(time_s: np.ndarray) -> float:
    """The step (s) the times are printed to: 10^-d for the fewest decimals d (0 to 9) that
    hold every value; 0 when they need more (full precision)."""
    elapsed = time_s - time_s[0]  # printed to the same step as the times, and smaller
    for decimals in range(10):
        scaled = elapsed * 10.0**decimals
        if np.all(np.abs(scaled - np.round(scaled)) <= 1e-3):
            return 10.0**-decimals
    return 0.0


def _clock(time_s: np.ndarray) -> tuple[float | None, float, list[str]]:
    """The frame rate of increasing times, how far it may be off, and notes on the clock.

    Rate = frame steps over the time span (frames - 1 over the span when no frame is
    dropped; a step longer than 1.5 frames counts the frames it skips). The times' printed
    resolution bounds the error of the span, so the rate is known to within rate x resolution /
    span; it is given with the fewest decimals (0 to 3) that lie that close (1 ppm at least).
    """
    if time_s.size < 2:
        return None, 0.0, []
    steps = np.diff(time_s)
    span = float(time_s[-1] - time_s[0])
    resolution = _printed_resolution(time_s)
    median = float(np.median(steps))
    long = steps > 1.5 * median + resolution
    period = float(steps[~long].mean())
    spanned = np.round(steps[long] / period)  # frame steps within each long step
    n_steps = np.count_nonzero(~long) + int(spanned.sum())
    rate = n_steps / span
    tolerance = max(rate * resolution / span, 1e-6 * rate)
    value = next(
        (round(rate, d) for d in range(4) if abs(round(rate, d) - rate) <= tolerance), rate
    )
    notes = []
    if resolution >= 1e-4 and np.ptp(steps[~long]) > 0.01 * period:
        notes.append(
            f"time column printed to {resolution:g} s (uneven steps): rate {value:g} Hz from "
            f"{n_steps} frame steps over {span:g} s"
        )
    if long.any():
        notes.append(
            f"time column: {int(long.sum())} step(s) longer than 1.5 frames "
            f"({int(spanned.sum()) - int(long.sum())} frame(s) missing from the file?); the rows "
            "are read as consecutive frames"
        )
    return value, tolerance + abs(value - rate), notes


_SEP_LINE = re.compile(r'^"?sep=(?P<sep>[^"\w\r\n ])"?[,;\t ]*$', re.IGNORECASE)  # Excel's


def _header_row(path: Path, lines: list[str]) -> tuple[int, str, str | None]:
    """(index of the header row, column separator, units of a ``# units:`` line or None).

    Blank and ``#`` lines before the header are skipped; Excel's first line ``sep=;`` names the
    separator, else it is the one of comma, semicolon and tab the header row holds most.
    """
    stated_units = None
    declared = _SEP_LINE.match(lines[0].strip(" \r\n")) if lines else None
    skip = 1 if declared else 0
    while skip < len(lines) and (not lines[skip].strip() or lines[skip].lstrip().startswith("#")):
        match = _CSV_UNITS_LINE.match(lines[skip].strip())
        if match:
            stated_units = match.group("unit")
        skip += 1
    if skip >= len(lines):
        raise InputError(f"{path}: empty file (no header row); export the capture again")
    header = lines[skip]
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
    return skip, separator, stated_units


def _check_rows(path: Path, lines: list[str], skip: int, separator: str, n_columns: int) -> None:
    """Refuse a data row with fewer cells than the header names, or with more that hold values
    (empty cells after the last column, as a trailing separator leaves, are fine)."""
    for number, line in enumerate(lines[skip + 1 :], start=skip + 2):
        count = line.count(separator) + 1
        if count == n_columns or not line.strip():
            continue
        cells = next(csv.reader([line], delimiter=separator)) if '"' in line else None
        if cells is not None:
            count = len(cells)
        if count < n_columns:
            raise InputError(
                f"{path}: row {number} has {count} cells but the header names {n_columns}; "
                "the file is cut short or damaged"
            )
        extra = (cells or line.split(separator))[n_columns:]
        if count > n_columns and any(cell.strip() for cell in extra):
            why = "; check the separators, or remove the extra cells"
            if separator == "," and re.search(r"\d,\d", line):
                why = (
                    ": decimal commas in a comma-separated file? The commas cannot both separate "
                    "the columns and mark the decimals: export with semicolons (or tabs) between "
                    "the columns, or with decimal points"
                )
            raise InputError(
                f"{path}: row {number} has {count} cells but the header names {n_columns}{why}"
            )


def _decimal_mark(body: str, separator: str) -> str:
    """``","`` when the data rows hold decimal commas (anywhere in the file), else ``"."``.

    With semicolons or tabs between the columns a comma between digits is a decimal comma; with
    commas, only inside a quoted cell (``"1,5"``).
    """
    if separator != ",":
        return "," if re.search(r"\d,\d", body) else "."
    return "," if re.search(r'"\s*[-+]?\d*,\d+(?:[eE][-+]?\d+)?\s*"', body) else "."


def read_csv(path: Path, rate_hz: float | None) -> Capture:
    """Read a CSV marker table into a :class:`~waistmodel.ingest.capture.Capture`.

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

    raw = path.read_bytes()
    if raw[:2] in (b"\xff\xfe", b"\xfe\xff"):  # UTF-16 with its BOM (Excel's "Unicode text")
        try:
            raw = raw.decode("utf-16").encode("utf-8")
        except UnicodeDecodeError:
            raise InputError(f"{path}: not a CSV file: its UTF-16 text is damaged") from None
    text, _ = decode_text(path, raw, "CSV")
    lines = text.splitlines()
    skip, separator, stated_units = _header_row(path, lines)
    # the header row as a CSV reader reads it (quoted names may hold quotes or separators)
    columns = [cell.strip() for cell in next(csv.reader([lines[skip]], delimiter=separator))]
    repeated = sorted({c for c in columns if c and columns.count(c) > 1})
    if repeated:
        raise InputError(
            f"{path}: column(s) {', '.join(repr(c) for c in repeated)} appear more than once in "
            "the header row; keep one of each"
        )
    _check_rows(path, lines, skip, separator, len(columns))
    decimal = _decimal_mark("\n".join(lines[skip + 1 :]), separator)
    notes = ["decimal commas (read as decimal points)"] if decimal == "," else []

    markers: dict[str, dict[str, str]] = {}
    units_seen: set[str | None] = set()
    for column in columns:
        match = _CSV_COORDINATE.match(column)
        if match:
            axes = markers.setdefault(match.group("marker"), {})
            axes[match.group("axis").lower()] = column
            units_seen.add(match.group("unit").lower() if match.group("unit") else None)
    if not markers:
        raise InputError(
            f"{path}: no marker data: no columns named <marker>_x/_y/_z or <marker>.X/.Y/.Z "
            f"among {', '.join(columns)}"
        )
    incomplete = {name: sorted(axes) for name, axes in markers.items() if len(axes) != 3}
    if incomplete:
        name, axes = next(iter(incomplete.items()))
        raise InputError(
            f"{path}: marker {name!r} has columns for {', '.join(axes)} only; every marker "
            "needs x, y and z"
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
            f"{path}: '# units: {stated_units}' contradicts the column suffix "
            f"_{next(iter(suffix_units))}; make them agree"
        )
    units = next(iter(suffix_units)) if suffix_units else (stated_units or "mm")
    scale = unit_scale(path, units, "'# units:' line or column suffix")

    try:
        table = pd.read_csv(
            io.StringIO(text),
            sep=separator,
            skiprows=skip,
            header=0,
            decimal=decimal,
            engine="c",
            skip_blank_lines=True,
            skipinitialspace=True,
            index_col=False,  # never a row label: a trailing separator is an empty cell
        )
    except (ValueError, pd.errors.ParserError) as exc:
        raise InputError(
            f"{path}: not a readable CSV table ({exc}); check the separators"
        ) from None
    if len(table.columns) != len(columns):
        raise InputError(
            f"{path}: the header row names {len(columns)} columns but the rows hold "
            f"{len(table.columns)}; check the separators"
        )
    table.columns = columns  # by position: the names exactly as the header row gives them
    if len(table) == 0:
        raise InputError(f"{path}: no marker data: the CSV has a header but no data rows")
    # the file's line number of each row (blank lines are skipped)
    line_of = [n for n, line in enumerate(lines[skip + 1 :], start=skip + 2) if line.strip()]
    if len(line_of) != len(table):
        line_of = list(range(skip + 2, skip + 2 + len(table)))
    lower = {c.lower(): c for c in table.columns}
    time_name = next((lower[n] for n in _CSV_TIME if n in lower), None)
    frame_name = next((lower[n] for n in _CSV_FRAME if n in lower), None)
    ordered = [markers[name][axis] for name in markers for axis in "xyz"]
    needed = ordered + [c for c in (time_name, frame_name) if c is not None]
    for column in needed:
        if not pd.api.types.is_numeric_dtype(table[column]):
            cells = table[column].astype(str).str.strip()
            if decimal == ",":  # a decimal point beside decimal commas reads too
                cells = cells.str.replace(",", ".", regex=False)
            converted = pd.to_numeric(cells.where(table[column].notna()), errors="coerce")
            bad = (
                converted.isna()
                & table[column].notna()
                & (table[column].astype(str).str.strip() != "")
            )
            if bad.any():
                row = int(np.flatnonzero(bad.to_numpy())[0])
                raise InputError(
                    f"{path}: row {line_of[row]}, column {column!r}: "
                    f"{table[column].iloc[row]!r} is not a number; fix or re-export the file"
                )
            table[column] = converted
    n_frames = len(table)
    points = np.ascontiguousarray(table[ordered].to_numpy(dtype=np.float64)).reshape(
        n_frames, len(markers), 3
    )
    finish_points(points, scale, None)

    first_frame = 1
    frames = table[frame_name].to_numpy(dtype=np.float64) if frame_name else None
    if frames is not None and np.isfinite(frames).all():
        first_frame = round(float(frames[0]))
    if time_name is not None:
        time_s = table[time_name].to_numpy(dtype=np.float64)
        if not np.isfinite(time_s).all():
            row = int(np.flatnonzero(~np.isfinite(time_s))[0])
            raise InputError(f"{path}: row {line_of[row]}: the time cell is empty or not finite")
        steps = np.diff(time_s)
        if steps.size and not (steps > 0).all():
            row = int(np.flatnonzero(steps <= 0)[0]) + 1
            raise InputError(
                f"{path}: row {line_of[row]}: time does not increase; sort or fix the rows"
            )
        file_rate, resolution_hz, clock_notes = _clock(time_s)
        notes += clock_notes
        rate = reconcile_rate(
            path,
            file_rate,
            rate_hz,
            f"from its {time_name!r} column",
            resolution_hz=resolution_hz,
        )
    else:
        if rate_hz is None:
            raise InputError(
                f"{path}: no time column ({', '.join(_CSV_TIME)}) and no frame rate; add a time "
                "column in seconds or give the rate (--rate HZ or the sheet's rate_hz)"
            )
        rate = rate_hz
        if frames is not None and np.isfinite(frames).all() and (np.diff(frames) > 0).all():
            time_s = (frames - frames[0]) / rate
        else:
            time_s = np.arange(n_frames, dtype=np.float64) / rate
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
        points_mm=points,
        notes=tuple(notes),
    )
