"""Where results live and how they are written: the results layout (defined once), all-or-nothing
output sets, JSON, Parquet with metadata.

Every stage computes everything first and then writes through :class:`OutputSet`, so a failure
never leaves a partial result behind.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.csv
import pyarrow.parquet as pq

from waistmodel.errors import InputError

__all__ = [
    "RESULTS",
    "STAGES",
    "OutputSet",
    "file_name",
    "in_folder",
    "read_arrow",
    "read_json",
    "read_parquet",
    "result_path",
    "to_jsonable",
    "trial_folder",
]

_META_KEY = b"waistmodel"

# ---------------------------------------------------------------- the results layout, defined once
STAGES = ("ingest", "model", "plan", "cables", "report")
"""The per-subject chain, in order: each stage reads what the ones before it wrote."""

RESULTS: dict[str, str] = {
    # per model unit ("S01", or "S01/pre" with a session); a trial's ingest outputs are in its
    # own folder, the unit's for a unit of one trial, else "{unit}/trials/{trial}"
    "unit_dir": "{unit}",
    "markers": "{unit}/markers.parquet",
    "pelvis": "{unit}/pelvis.parquet",
    "cycles": "{unit}/cycles.csv",
    "model": "{unit}/model.json",
    "plan_dir": "{unit}/plan",
    "plan": "{unit}/plan/plan.json",
    "trajectory": "{unit}/plan/trajectory.parquet",
    "grid": "{unit}/plan/grid.parquet",
    "methods": "{unit}/plan/methods.parquet",
    "cables": "{unit}/cables.csv",
    "cables_summary": "{unit}/cables.json",
    "report": "{unit}/report.html",
    # per unit (or trial folder, for ingest) and stage: the log, the latest attempt's record, timing
    "log": "logs/{unit}/{stage}.log",
    "record": "logs/{unit}/{stage}.record.json",
    "benchmark": "benchmarks/{unit}/{stage}.tsv",
    # across subjects
    "summary": "cohort/summary.csv",
    "summary_page": "cohort/summary.html",
    "paper": "paper/report.html",
    "provenance": "provenance.json",
}
"""Where every result lives, relative to the results folder (``results/``)."""

STAGE_OUTPUTS: dict[str, tuple[str, ...]] = {
    "ingest": ("markers", "pelvis"),
    "model": ("cycles", "model"),
    "plan": ("plan", "trajectory", "grid", "methods"),
    "cables": ("cables", "cables_summary"),
    "report": ("report",),
}
"""The results each stage writes (keys of :data:`RESULTS`)."""


def trial_folder(unit: str, label: str, n_trials: int) -> str:
    """Where a trial's ingest outputs live (relative to the results folder, or to any folder
    ``unit`` is given in): the unit's own folder for a unit of one trial, else
    ``{unit}/trials/{label}``.

    >>> trial_folder("S01", "1", 1), trial_folder("S01/pre", "t2", 2)
    ('S01', 'S01/pre/trials/t2')
    """
    return unit if n_trials == 1 else f"{unit}/trials/{label}"


def in_folder(key: str, unit_dir: str | os.PathLike) -> Path:
    """Result ``key`` of the unit (or trial) whose folder is ``unit_dir``.

    >>> in_folder("plan", "results/S01/pre").as_posix()
    'results/S01/pre/plan/plan.json'
    """
    unit_dir = Path(unit_dir)
    return Path(result_path(key, unit_dir.parent, unit=unit_dir.name))


def file_name(key: str) -> str:
    """Where result ``key`` lives inside its stage's folder (the subject's, or ``plan/``).

    >>> file_name("cycles"), file_name("trajectory")
    ('cycles.csv', 'trajectory.parquet')
    """
    return Path(RESULTS[key]).name


def result_path(key: str, results: str | os.PathLike = "results", **fields: str) -> str:
    """The path of result ``key`` (a key of :data:`RESULTS`) under ``results``.

    Fields left out stay as ``{name}`` wildcards, which is how the Snakemake rules use it:

    >>> result_path("pelvis", unit="S01")
    'results/S01/pelvis.parquet'
    >>> result_path("pelvis", unit="S01/pre/trials/t2")
    'results/S01/pre/trials/t2/pelvis.parquet'
    >>> result_path("log", stage="model")
    'results/logs/{unit}/model.log'
    """
    pattern = RESULTS[key]
    for name in ("unit", "stage"):
        pattern = pattern.replace("{" + name + "}", fields.get(name, "{" + name + "}"))
    return f"{Path(results).as_posix()}/{pattern}"


def to_jsonable(value: Any) -> Any:
    """Convert numpy scalars/arrays, paths and non-finite floats into plain JSON values."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        value = float(value)
        return value if np.isfinite(value) else None
    if isinstance(value, os.PathLike):
        return str(value)
    return value


def read_json(path: str | os.PathLike) -> dict:
    """Read a JSON file written by this package, with a clear error if it is missing or broken."""
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: file not found; run the previous stage first") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None


def read_arrow(path: str | os.PathLike) -> tuple[pa.Table, dict]:
    """Read a Parquet table as Arrow and the JSON metadata :class:`OutputSet` stored with it.
    (``ParquetFile.read``: the same table as ``pq.read_table`` without loading pyarrow.dataset.)"""
    try:
        table = pq.ParquetFile(path).read()
    except FileNotFoundError:
        raise InputError(f"{path}: file not found; run the previous stage first") from None
    except (pa.ArrowInvalid, OSError) as exc:
        raise InputError(f"{path}: not a readable Parquet file ({exc})") from None
    raw = (table.schema.metadata or {}).get(_META_KEY)
    return table, json.loads(raw) if raw else {}


def read_parquet(path: str | os.PathLike) -> tuple[pd.DataFrame, dict]:
    """:func:`read_arrow` with the table as a DataFrame."""
    table, meta = read_arrow(path)
    return table.to_pandas(), meta


def _parquet_options(schema: pa.Schema) -> dict:
    """The Parquet writer's options for a table of this schema: fast and compact for these
    numeric tables: byte-stream-split floats and LZ4; labels and flags dictionary-encoded (for
    floats that costs time and saves nothing); no statistics."""
    floats = [f.name for f in schema if pa.types.is_floating(f.type)]
    others = [f.name for f in schema if f.name not in floats]
    return {
        "compression": "lz4",
        "use_dictionary": others,
        "use_byte_stream_split": floats,
        "write_statistics": False,
    }


class OutputSet:
    """Stage files in a temporary folder and move them into place only if all were written.

    >>> import tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp())
    >>> with OutputSet(out) as files:
    ...     files.json("a.json", {"x": 1})
    >>> (out / "a.json").exists()
    True
    """

    def __init__(self, directory: str | os.PathLike) -> None:
        self.directory = Path(directory)
        self._staging: Path | None = None
        self._names: list[str] = []

    def __enter__(self) -> OutputSet:
        self.directory.mkdir(parents=True, exist_ok=True)
        self._staging = Path(tempfile.mkdtemp(prefix=".staging-", dir=self.directory))
        return self

    def path(self, name: str) -> Path:
        """Path inside the staging folder where the file ``name`` is to be written."""
        assert self._staging is not None, "use OutputSet as a context manager"
        target = self._staging / name
        target.parent.mkdir(parents=True, exist_ok=True)
        self._names.append(name)
        return target

    def json(self, name: str, obj: Any) -> None:
        text = json.dumps(to_jsonable(obj), indent=2, sort_keys=False, allow_nan=False)
        self.path(name).write_text(text + "\n", encoding="utf-8")

    def csv(
        self, name: str, frame: pd.DataFrame | Mapping[str, np.ndarray], decimals: int | None = None
    ) -> None:
        """Write ``frame`` as CSV; ``decimals``: a large numeric table (a DataFrame or a mapping
        of column names to arrays), floats rounded to that many decimals and written by Arrow's
        fast CSV writer (shortest exact text per value)."""
        if decimals is None:
            frame.to_csv(self.path(name), index=False, lineterminator="\n")
            return
        if not isinstance(frame, Mapping):
            frame = {column: frame[column].to_numpy() for column in frame.columns}
        columns = []
        for values in frame.values():
            if not (isinstance(values, np.ndarray) and values.dtype.kind in "biuf"):
                raise TypeError("the fast CSV path takes numeric tables of numpy dtypes only")
            if values.dtype.kind == "f":  # + 0.0: no "-0"
                values = np.round(values.astype(float, copy=False), decimals) + 0.0
            columns.append(pa.array(values))
        table = pa.Table.from_arrays(columns, names=[str(c) for c in frame])
        target = self.path(name)
        with pa.OSFile(str(target), "wb") as handle:  # Arrow's own file: no Python writes
            handle.write((",".join(map(str, frame)) + "\n").encode())
            options = pyarrow.csv.WriteOptions(include_header=False, quoting_style="none")
            pyarrow.csv.write_csv(table, handle, options)

    def parquet(
        self,
        name: str,
        frame: pd.DataFrame | pa.Table | pa.RecordBatchReader | Mapping[str, np.ndarray],
        metadata: dict | None = None,
    ) -> None:
        """Write ``frame`` (an Arrow table, a DataFrame, or a mapping of column names to numpy
        arrays) as Parquet, NaN stored as null as from a DataFrame; ``metadata``: JSON stored in
        the schema under ``waistmodel``. A stream of record batches is written batch by batch
        (each batch its own row groups), never held whole."""
        if isinstance(frame, pa.RecordBatchReader):
            self._parquet_batches(name, frame, metadata)
            return
        if isinstance(frame, pa.Table):
            table = frame
        elif isinstance(frame, Mapping):
            columns = [pa.array(np.asarray(values), from_pandas=True) for values in frame.values()]
            table = pa.Table.from_arrays(columns, names=[str(c) for c in frame])
        else:
            table = pa.Table.from_pandas(frame, preserve_index=False)
        if metadata is not None:
            merged = dict(table.schema.metadata or {})
            merged[_META_KEY] = json.dumps(to_jsonable(metadata), sort_keys=True).encode()
            table = table.replace_schema_metadata(merged)
        pq.write_table(table, self.path(name), **_parquet_options(table.schema))

    def _parquet_batches(
        self, name: str, batches: pa.RecordBatchReader, metadata: dict | None
    ) -> None:
        schema = batches.schema
        if metadata is not None:
            merged = dict(schema.metadata or {})
            merged[_META_KEY] = json.dumps(to_jsonable(metadata), sort_keys=True).encode()
            schema = schema.with_metadata(merged)
        with pq.ParquetWriter(self.path(name), schema, **_parquet_options(schema)) as writer:
            for batch in batches:
                writer.write_batch(batch)
                del batch
                pa.default_memory_pool().release_unused()  # the batch's memory, back at once

    def __exit__(self, exc_type, exc, tb) -> None:
        assert self._staging is not None
        try:
            if exc_type is None:
                for name in self._names:
                    target = self.directory / name
                    target.parent.mkdir(parents=True, exist_ok=True)
                    os.replace(self._staging / name, target)
        finally:
            shutil.rmtree(self._staging, ignore_errors=True)
