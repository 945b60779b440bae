"""The long table of every marker that ``markers.parquet`` holds: :func:`markers_batches` (a
stream of record batches, written batch by batch) and :func:`markers_table` (the whole table).

Columns: frame, time_s, marker (dictionary-encoded), x_mm, y_mm, z_mm (lab frame, NaN missing),
one row per marker per frame.
"""

from __future__ import annotations

import itertools

import numpy as np
import pyarrow as pa

__all__ = ["MARKER_BATCH_ROWS", "markers_batches", "markers_table"]


#: rows of a markers-table batch: Parquet's default row group (pyarrow writes a table in row
#: groups of 1024 x 1024 rows), so that the file written batch by batch is the file the whole
#: table gives, byte for byte
MARKER_BATCH_ROWS = 1024 * 1024


def _marker_names(labels) -> list[str]:
    names, seen = [], {}
    for label in labels:  # a repeated label (not a waist marker) gets a suffix
        seen[label] = seen.get(label, 0) + 1
        names.append(label if seen[label] == 1 else f"{label} ({seen[label]})")
    return names


def markers_batches(capture) -> pa.RecordBatchReader:
    """The long table of every marker (see :func:`markers_table`) as a stream of record batches
    of :data:`MARKER_BATCH_ROWS` rows, each built when it is read: written to Parquet batch by
    batch, only one batch is in memory beside the capture (the whole table takes about twice the
    capture's points)."""
    n, m, _ = capture.points_mm.shape
    flat = capture.points_mm.reshape(n * m, 3)
    dictionary = pa.array(_marker_names(capture.labels), pa.string())

    def batch(start: int, stop: int) -> pa.RecordBatch:
        frame_index = np.arange(start, stop, dtype=np.int64)
        codes = pa.array((frame_index % m).astype(np.int32))
        frame_index //= m
        time_s = capture.time_s[frame_index]
        frame_index += capture.first_frame  # now the frame numbers
        return pa.RecordBatch.from_pydict(
            {
                "frame": frame_index,
                "time_s": time_s,
                "marker": pa.DictionaryArray.from_arrays(codes, dictionary),
                "x_mm": flat[start:stop, 0],
                "y_mm": flat[start:stop, 1],
                "z_mm": flat[start:stop, 2],
            }
        )

    total = n * m
    first = batch(0, min(total, MARKER_BATCH_ROWS))
    rest = (
        batch(k, min(total, k + MARKER_BATCH_ROWS))
        for k in range(MARKER_BATCH_ROWS, total, MARKER_BATCH_ROWS)
    )
    return pa.RecordBatchReader.from_batches(first.schema, itertools.chain([first], rest))


def markers_table(capture) -> pa.Table:
    """Long table of every marker: frame, time_s, marker, x_mm, y_mm, z_mm (lab, NaN missing).

    Built directly as an Arrow table (the marker column dictionary-encoded): it is the largest
    output of the stage and goes straight to Parquet (:func:`markers_batches` gives it batch by
    batch).
    """
    return markers_batches(capture).read_all()
