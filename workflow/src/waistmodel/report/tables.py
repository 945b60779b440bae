"""The subject report's result files read without pandas (a report process would otherwise pay
~0.2 s for its import): a Parquet table or a CSV file becomes a dict of numpy columns, cycles.csv a
list of rows of Python values.

pyarrow's ``to_numpy``, ``to_pandas`` and ``pa.array`` all load pandas, so a Parquet column is
taken from its Arrow buffers; the values are the ones ``Table.to_pandas`` gives (NaN where a float
is null).
"""

from __future__ import annotations

import csv
import math
import os

import numpy as np
import pyarrow as pa

from waistmodel.errors import InputError
from waistmodel.outputs import read_arrow

__all__ = ["as_float", "read_columns", "read_csv_floats", "read_cycles"]

_NUMPY_TYPES = {pa.float64(): np.float64, pa.int64(): np.int64, pa.int32(): np.int32}

# cycles.csv's columns the report uses, by type (the model stage writes them); the others are floats
_CYCLE_INTS = ("cycle", "start_frame", "end_frame", "N")
_CYCLE_TEXT = ("trial", "axis", "reason", "set_aside")
_CYCLE_BOOLS = ("kept", "kept_on_axis")
_BOOLS = {"True": True, "False": False}


def _bits(buffer: pa.Buffer, offset: int, length: int) -> np.ndarray:
    """An Arrow bitmap (validity or boolean values) as a numpy bool array."""
    bits = np.unpackbits(np.frombuffer(buffer, dtype=np.uint8), bitorder="little")
    return bits[offset : offset + length].astype(bool)


def _numpy(column: pa.ChunkedArray | pa.Array, name: str, path: str | os.PathLike) -> np.ndarray:
    """One column's values: float64 (NaN where null), int64 or bool."""
    array = column.combine_chunks() if isinstance(column, pa.ChunkedArray) else column
    n, offset = len(array), array.offset
    validity, data = array.buffers()[:2]
    has_nulls = array.null_count > 0
    if array.type == pa.bool_():
        if has_nulls:
            raise InputError(f"{path}: column {name} has missing values; re-run its stage")
        return _bits(data, offset, n) if n else np.zeros(0, dtype=bool)
    dtype = _NUMPY_TYPES.get(array.type)
    if dtype is None:
        raise InputError(f"{path}: column {name} is {array.type}, not a number; re-run its stage")
    if not n:
        return np.zeros(0, dtype=dtype)
    values = np.frombuffer(data, dtype=dtype, count=n, offset=offset * np.dtype(dtype).itemsize)
    if has_nulls:  # as to_pandas: an int column with nulls becomes floats
        values = values.astype(np.float64)
        values[~_bits(validity, offset, n)] = np.nan
    return values


def read_columns(path: str | os.PathLike) -> tuple[dict[str, np.ndarray], dict]:
    """A Parquet table written by :class:`waistmodel.outputs.OutputSet` as {column: values} and
    the JSON metadata stored with it (what :func:`waistmodel.outputs.read_parquet` gives)."""
    table, meta = read_arrow(path)
    return {name: _numpy(table.column(name), name, path) for name in table.column_names}, meta


def read_csv_floats(path: str | os.PathLike, names: list[str]) -> dict[str, np.ndarray]:
    """Float columns of a large CSV file (pyarrow's parser: the values pandas reads, checked on
    the demo cohort's cables.csv files)."""
    import pyarrow.csv

    options = pyarrow.csv.ConvertOptions(
        include_columns=names, column_types=dict.fromkeys(names, pa.float64())
    )
    try:
        table = pyarrow.csv.read_csv(path, convert_options=options)
    except FileNotFoundError:
        raise InputError(f"{path}: file not found; run the previous stage first") from None
    except (pa.ArrowInvalid, OSError) as exc:
        raise InputError(f"{path}: not a readable CSV file ({exc})") from None
    return {name: _numpy(table.column(name), name, path) for name in names}


def _cycle_value(name: str, text: str) -> object:
    if name in _CYCLE_TEXT:
        return text
    if name in _CYCLE_INTS:
        return int(text)
    if name in _CYCLE_BOOLS:
        return _BOOLS[text]
    return float(text) if text else math.nan


def read_cycles(path: str | os.PathLike) -> list[dict[str, object]]:
    """cycles.csv as one dict per row, each value of its column's type: the trial, axis and
    reasons as text ("" where empty), frames and counts as int, kept as bool, the rest as float
    (NaN where empty; Python's float parses each the way pandas' reader does)."""
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            rows = list(csv.DictReader(handle))
    except FileNotFoundError:
        raise InputError(f"{path}: file not found; run the previous stage first") from None
    try:
        return [{name: _cycle_value(name, text) for name, text in row.items()} for row in rows]
    except (KeyError, ValueError) as exc:
        raise InputError(f"{path}: malformed value ({exc}); re-run the model stage") from None


def as_float(value: object) -> float | None:
    """A JSON number as the float a table column of numbers holds (None stays None: shown ``—``)."""
    return None if value is None else float(value)
