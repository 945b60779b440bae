"""The output contracts other tools read (the design's "Contracts"): the columns of
markers.parquet and pelvis.parquet, exactly as promised, from an ingest of a demo trial."""

from __future__ import annotations

import dataclasses

import numpy as np
import pyarrow.parquet as pq

from waistmodel.cli import main
from waistmodel.demo import synth
from waistmodel.demo.writers import write_trial


def test_ingest_writes_the_promised_columns(tmp_path, capsys):
    spec = dataclasses.replace(synth.demo_specs(1)[0], n_cycles=6, jump_cycle=None)
    trial = synth.simulate(spec)
    raw = write_trial(tmp_path / "T.c3d", trial["time_s"], trial["labels"], trial["points_mm"])
    assert main(["ingest", str(raw), "--out", str(tmp_path / "out")]) == 0
    markers = pq.read_table(tmp_path / "out" / "markers.parquet")
    assert markers.column_names == ["frame", "time_s", "marker", "x_mm", "y_mm", "z_mm"]
    # long: one row per frame and marker, the lab coordinates as read (NaN where missing)
    n_frames, n_markers = trial["points_mm"].shape[:2]
    assert markers.num_rows == n_frames * n_markers
    x, y, z = (markers.column(c).to_numpy() for c in ("x_mm", "y_mm", "z_mm"))
    read = np.column_stack([x, y, z]).reshape(n_frames, n_markers, 3)
    np.testing.assert_allclose(read, trial["points_mm"], atol=1e-3, equal_nan=True)
    pelvis = pq.read_table(tmp_path / "out" / "pelvis.parquet").column_names
    assert pelvis[:6] == ["frame", "time_s", "x_mm", "y_mm", "z_mm", "filled"]
    assert {"X_mm", "Y_mm", "Z_mm"} <= set(pelvis)
