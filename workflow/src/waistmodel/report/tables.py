"""The subject report's result files as the page builders take them: a Parquet table or a CSV
file as a dict of numpy columns, cycles.csv as a list of rows of Python values (read with pandas,
each reading error one line naming the file)."""

from __future__ import annotations

import os

import numpy as np
import pandas as pd

from waistmodel.errors import InputError
from waistmodel.outputs import read_parquet

__all__ = ["as_float", "read_columns", "read_csv_floats", "read_cycles"]

# cycles.csv's text columns ("" where empty); the others are numbers and flags
_CYCLE_TEXT = ("trial", "axis", "reason", "set_aside")


def read_columns(path: str | os.PathLike) -> tuple[dict[str, np.ndarray], dict]:
    """A Parquet table written by :class:`waistmodel.outputs.OutputSet` as {column: values} and
    the JSON metadata stored with it."""
    frame, meta = read_parquet(path)
    return {str(name): frame[name].to_numpy() for name in frame.columns}, meta


def _read_csv(path: str | os.PathLike, **options) -> pd.DataFrame:
    try:
        return pd.read_csv(path, **options)
    except FileNotFoundError:
        raise InputError(f"{path}: file not found; run the previous stage first") from None
    except (ValueError, pd.errors.ParserError) as exc:
        raise InputError(f"{path}: not a readable CSV file ({exc})") from None


def read_csv_floats(path: str | os.PathLike, names: list[str]) -> dict[str, np.ndarray]:
    """Float columns ``names`` of a large CSV file (pyarrow's parser, through pandas)."""
    frame = _read_csv(path, usecols=names, dtype=dict.fromkeys(names, float), engine="pyarrow")
    return {name: frame[name].to_numpy() for name in names}


def read_cycles(path: str | os.PathLike) -> list[dict[str, object]]:
    """cycles.csv as one dict per row: the trial, axis and reasons as text ("" where empty),
    frames and counts as int, kept as bool, the rest as float (NaN where empty)."""
    text = dict.fromkeys(_CYCLE_TEXT, str)
    frame = _read_csv(path, dtype=text, keep_default_na=False, na_values=[""])
    present = [name for name in _CYCLE_TEXT if name in frame.columns]
    frame[present] = frame[present].fillna("")
    return frame.to_dict("records")


def as_float(value: object) -> float | None:
    """A JSON number as the float a table column of numbers holds (None stays None: shown ``—``)."""
    return None if value is None else float(value)
