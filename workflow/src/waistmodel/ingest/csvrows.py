"""The rows of a CSV export, read in chunks: the table as found (:class:`CsvTable`), each row's
cell count checked per line (:func:`check_rows`) and the numbers of chosen columns
(:func:`read_numbers`); shared by the plain CSV reader and the Vicon Nexus reader."""

from __future__ import annotations

import csv
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from waistmodel.errors import InputError
from waistmodel.ingest.textio import MISSING_WORDS, LineTable, TextSource, quoted

__all__ = ["CsvTable", "check_rows", "read_numbers"]

_CHUNK_BYTES = 4 << 20  # rows are parsed this much text at a time


@dataclass
class CsvTable:
    """Where a table's rows lie in the file and how to read them.

    ``lines`` covers the data rows only (from ``offset``); ``columns`` is the header row;
    ``first_line`` the file's line number of the first line of ``lines``.
    """

    path: Path
    source: TextSource
    encoding: str
    separator: str
    columns: list[str]
    offset: int
    first_line: int
    lines: LineTable
    decimal: str = "."
    notes: list[str] = field(default_factory=list)

    @property
    def row_lines(self) -> np.ndarray:
        """The file's line number of each data row (blank lines are no rows)."""
        return self.first_line + np.flatnonzero(self.lines.content)


def check_rows(table: CsvTable, stop: int | None = None) -> None:
    """Refuse a data row with fewer cells than the header names, with more that hold values
    (empty cells after the last column, as a trailing separator leaves, are fine) or with an
    unclosed quote. Vectorised over the lines; only lines holding quotes or extra cells are
    looked at one by one. ``stop``: check the first ``stop`` lines only."""
    lines, n_columns = table.lines, len(table.columns)
    stop = lines.n_lines if stop is None else stop
    counts = lines.separators[:stop] + 1
    trailing = (counts == n_columns + 1) & (lines.last[:stop] == ord(table.separator))
    odd = (counts != n_columns) & ~trailing
    suspect = lines.content[:stop] & (odd | (lines.quotes[:stop] > 0))
    for index in np.flatnonzero(suspect):
        _check_row(table, int(index), n_columns)


def _check_row(table: CsvTable, index: int, n_columns: int) -> None:
    lines, path, separator = table.lines, table.path, table.separator
    number = table.first_line + index
    raw = table.source.read(int(lines.starts[index]), int(lines.ends[index]))
    line = raw.decode(table.encoding, "replace")
    if line.count('"') % 2:
        raise InputError(
            f'{path}: row {number} holds an unclosed quote ("); remove it or close the quoted cell'
        )
    cells = next(csv.reader([line], delimiter=separator)) if '"' in line else None
    count = len(cells) if cells is not None else line.count(separator) + 1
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


def _numeric(table: CsvTable, chunk: pd.DataFrame, column: int, first_row: int) -> np.ndarray:
    """One column of a chunk as float64; a cell that is not a number is refused naming its row
    and column (a decimal point beside decimal commas reads too)."""
    values = chunk[column]
    if pd.api.types.is_numeric_dtype(values):
        return values.to_numpy(dtype=np.float64)
    cells = values.astype(str).str.strip()
    present = values.notna() & (cells != "")
    if table.decimal == ",":
        cells = cells.str.replace(",", ".", regex=False)
    converted = pd.to_numeric(cells.where(present), errors="coerce")
    bad = converted.isna() & present
    if bad.any():
        row = int(np.flatnonzero(bad.to_numpy())[0])
        rows = table.row_lines
        number = rows[first_row + row] if first_row + row < rows.size else "?"
        name = table.columns[column] if column < len(table.columns) else f"{column + 1}"
        raise InputError(
            f"{table.path}: row {number}, column {quoted(name, 30)}: "
            f"{quoted(str(values.iloc[row]))} is not a number; fix or re-export the file"
        )
    return converted.to_numpy(dtype=np.float64)


def read_numbers(
    table: CsvTable,
    wanted: list[int],
    extra: Sequence[int] = (),
    n_rows: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The ``wanted`` columns of the data rows as one float64 array (rows, len(wanted)) and the
    ``extra`` ones as another, read in chunks (``n_rows``: that many rows only). Empty cells are
    NaN (numbers rounded exactly, as Python's ``float`` reads them). Two arrays, so that the
    coordinates need no copy to be made contiguous."""
    capacity = int(np.count_nonzero(table.lines.content)) if n_rows is None else n_rows
    outs = [np.empty((capacity, len(group)), dtype=np.float64) for group in (wanted, extra)]
    bytes_per_row = max(1, (table.source.size - table.offset) // max(capacity, 1))
    handle = table.source.open()
    handle.seek(table.offset)
    done = 0
    try:
        chunks = pd.read_csv(
            handle,
            sep=table.separator,
            header=None,
            names=range(len(table.columns)),
            usecols=sorted(set(wanted) | set(extra)),
            decimal=table.decimal,
            engine="c",
            skip_blank_lines=True,
            skipinitialspace=True,
            na_values=list(MISSING_WORDS),  # NaN in any letter case, MSVC's 1.#IND, ...
            index_col=False,  # never a row label: a trailing separator is an empty cell
            encoding=table.encoding,
            nrows=n_rows,
            chunksize=max(256, _CHUNK_BYTES // bytes_per_row),
        )
        for chunk in chunks:
            rows = len(chunk)
            for out, group in zip(outs, (wanted, extra), strict=True):
                if done + rows > out.shape[0]:  # lines pandas reads that the scan called blank
                    grown = np.empty((done + rows, out.shape[1]))
                    grown[:done] = out[:done]
                    out = grown
                for k, column in enumerate(group):
                    out[done : done + rows, k] = _numeric(table, chunk, column, done)
                outs[0 if group is wanted else 1] = out
            done += rows
    except (ValueError, pd.errors.ParserError, UnicodeDecodeError) as exc:
        if isinstance(exc, InputError):
            raise
        said = quoted(" ".join(str(exc).split()), 120)
        raise InputError(
            f"{table.path}: not a readable CSV table ({said}); check the separators"
        ) from None
    finally:
        handle.close()
    if done == 0:
        raise InputError(f"{table.path}: no marker data: the CSV has a header but no data rows")
    return outs[0][:done], outs[1][:done]
