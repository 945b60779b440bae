"""The trial's edges (issue 28.8) and trials too short (method: "Gaps and filtering").

A waist marker missing in the first or last frames is never extrapolated and never reaches
pelvis.parquet as NaN: the frames before the first and after the last frame with every waist
marker are trimmed, and the trim recorded; a trim that leaves too little is refused, and a trial
shorter than the pelvis stage needs says it is too short. The writer refuses a NaN coordinate
(fail closed).
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

import waistmodel.ingest.stage as stage
from helpers import expect_error
from waistmodel.cli import main
from waistmodel.demo import synth
from waistmodel.demo.writers import write_trial
from waistmodel.errors import InputError
from waistmodel.ingest.stage import check_pelvis_table, run_ingest
from waistmodel.model.stage import run_model

COORDINATES = ["x_mm", "y_mm", "z_mm", "X_mm", "Y_mm", "Z_mm"]


@pytest.fixture(scope="module")
def trial():
    spec = synth.demo_specs()[0]  # 60 Hz, gait markers, leg markers
    return spec, synth.simulate(spec)


def read(out):
    meta = json.loads(pq.read_schema(out / "pelvis.parquet").metadata[b"waistmodel"])
    return pd.read_parquet(out / "pelvis.parquet"), meta


@pytest.mark.parametrize(("head", "tail"), [(1, 0), (0, 1), (7, 12)])
def test_a_waist_marker_empty_at_an_edge_is_trimmed_not_nan(trial, tmp_path, capfd, head, tail):
    spec, sim = trial
    points = sim["points_mm"].copy()
    n = points.shape[0]
    points[:head, 1] = np.nan  # RASI
    points[n - tail :, 3] = np.nan  # RPSI
    path = write_trial(tmp_path / "edge.csv", sim["time_s"], sim["labels"], points)
    assert main(["ingest", str(path), "--out", str(tmp_path / "out")]) == 0
    out = capfd.readouterr().out
    table, meta = read(tmp_path / "out")
    assert np.isfinite(table[COORDINATES].to_numpy()).all()
    assert len(table) == meta["n_frames"] == n - head - tail
    assert table["frame"].iloc[0] == 1 + head and table["frame"].iloc[-1] == n - tail
    assert table["time_s"].iloc[0] == pytest.approx(head / spec.rate_hz)
    assert meta["trimmed"] == {
        "start_frames": head,
        "start_s": pytest.approx(head / spec.rate_hz),
        "end_frames": tail,
        "end_s": pytest.approx(tail / spec.rate_hz),
        "frames_in_file": n,
    }
    assert f"trimmed {head} frames ({head / spec.rate_hz:.2f} s) at the start" in out
    assert f"and {tail} ({tail / spec.rate_hz:.2f} s) at the end" in out
    run_model(tmp_path / "out")  # the model stage takes the trimmed trial
    assert json.loads((tmp_path / "out" / "model.json").read_text())["cycles_kept"] > 0


def test_an_untrimmed_trial_records_no_trim(trial, tmp_path, capfd):
    _, sim = trial
    path = write_trial(tmp_path / "whole.trc", sim["time_s"], sim["labels"], sim["points_mm"])
    assert main(["ingest", str(path), "--out", str(tmp_path / "out")]) == 0
    assert "trimmed" not in capfd.readouterr().out.split(" -> ")[0]
    table, meta = read(tmp_path / "out")
    assert meta["trimmed"]["start_frames"] == meta["trimmed"]["end_frames"] == 0
    assert len(table) == sim["time_s"].size


def test_a_trim_that_leaves_too_little_is_refused(trial, tmp_path):
    spec, sim = trial
    points = sim["points_mm"].copy()
    n = points.shape[0]
    keep = int(1.5 * spec.rate_hz)
    points[: n - keep, 2] = np.nan  # LPSI seen over the last 1.5 s only
    path = write_trial(tmp_path / "late.c3d", sim["time_s"], sim["labels"], points)
    missing = f"{100 * (n - keep) / n:.0f} %"
    with expect_error(
        path, "fewer than 2 s", "1.50 s", "'LPSI' (back_left)", missing, "from the start"
    ):
        run_ingest(path, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_a_five_frame_static_says_it_is_too_short(trial, tmp_path, capfd):
    _, sim = trial
    short = write_trial(
        tmp_path / "static.c3d", sim["time_s"][:5], sim["labels"], sim["points_mm"][:5]
    )
    with expect_error(short, "too short", "5 frames", "0.08 s at 60 Hz", "min_standing_s"):
        run_ingest(short, tmp_path / "out")
    whole = write_trial(tmp_path / "t.c3d", sim["time_s"], sim["labels"], sim["points_mm"])
    code = main(["ingest", str(whole), "--out", str(tmp_path / "o"), "--static", str(short)])
    err = capfd.readouterr().err.strip()
    assert code == 2 and "\n" not in err
    assert f"static trial {short}: the trial is too short" in err and "0 %" not in err
    assert "labelling" not in err


def test_the_writer_refuses_a_nan_coordinate(trial, tmp_path, monkeypatch):
    """Fail closed: were the pelvis stage ever to leave a NaN, nothing is written."""
    _, sim = trial
    path = write_trial(tmp_path / "t.trc", sim["time_s"], sim["labels"], sim["points_mm"])
    real = stage.compute_pelvis

    def leaky(*args, **kwargs):
        result = real(*args, **kwargs)
        result.columns["Y_mm"][3] = np.nan
        return result

    monkeypatch.setattr(stage, "compute_pelvis", leaky)
    with expect_error(path, "missing at row 3", "column Y_mm", "nothing was written"):
        run_ingest(path, tmp_path / "out")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("column", COORDINATES)
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_check_pelvis_table_names_the_column_and_row(column, bad):
    table = pd.DataFrame({c: np.zeros(4) for c in COORDINATES} | {"frame": np.arange(11, 15)})
    check_pelvis_table(table, "t.c3d")  # finite: passes
    table.loc[2, column] = bad
    with pytest.raises(InputError, match=rf"t\.c3d: .* row 2 \(column {column}, frame 13\)"):
        check_pelvis_table(table, "t.c3d")


def test_a_waist_marker_never_seen_is_named(trial, tmp_path):
    _, sim = trial
    points = sim["points_mm"].copy()
    points[:, 0] = np.nan  # LASI empty throughout
    path = write_trial(tmp_path / "never.trc", sim["time_s"], sim["labels"], points)
    with expect_error(
        path, "waist marker 'LASI' (front_left) is missing in every frame", "labelling"
    ):
        run_ingest(path, tmp_path / "out")
