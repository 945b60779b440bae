"""The pelvis stage against the demo truth and on signals whose answer is known."""

from pathlib import Path

import numpy as np
import pytest

from waistmodel import synth
from waistmodel.errors import InputError
from waistmodel.ingest import pelvis
from waistmodel.ingest.capture import Capture
from waistmodel.settings import stage_settings

LEG_ROLES = ("left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle")


def capture_of(trial, rate_hz, points=None):
    return Capture(
        path=Path("trial.c3d"),
        format="c3d",
        rate_hz=rate_hz,
        units="mm",
        labels=tuple(trial["labels"]),
        prefix=None,
        first_frame=1,
        time_s=trial["time_s"],
        points_mm=trial["points_mm"] if points is None else points,
    )


def run(spec, settings=None, points=None, leg_length_mm=None):
    trial = synth.simulate(spec)
    capture = capture_of(trial, spec.rate_hz, points)
    legs = dict(zip(LEG_ROLES, trial["labels"][4:], strict=True))
    result = pelvis.compute_pelvis(
        capture,
        trial["truth"]["waist_markers"],
        legs,
        leg_length_mm,
        stage_settings("ingest", settings),
    )
    return trial, result


@pytest.mark.parametrize("index", range(0, 20, 3))
def test_centre_matches_demo_truth_and_long_gap_is_rebuilt(index):
    spec = synth.demo_specs(20)[index]
    trial, result = run(spec)
    centre = result.table[["x_mm", "y_mm", "z_mm"]].to_numpy()
    error = np.linalg.norm(centre - trial["centre_mm"], axis=1)
    assert np.sqrt(np.nanmean(error**2)) < 0.5
    assert np.isnan(error).mean() < 0.01  # only the unfilled trial ends may be missing
    gap = trial["truth"]["long_gap"]
    frames = slice(gap["start_frame"], gap["start_frame"] + gap["frames"])
    marker = list(trial["truth"]["waist_markers"].values()).index(gap["marker"])
    truth_marker = trial["true_points_mm"][frames, marker]
    rebuilt = result.waist_mm[frames, marker]
    assert np.sqrt(np.mean(np.sum((rebuilt - truth_marker) ** 2, axis=1))) < 3.0
    assert result.table["filled"].to_numpy()[frames].all()
    assert result.meta["leg_length_source"] == "markers"
    assert result.meta["leg_length_mm"] == pytest.approx(spec.leg_length_mm, abs=0.5)


def test_subject_frame_axes_follow_the_twist():
    spec = synth.demo_specs(20)[1]  # a Y-up TRC subject
    assert spec.vertical == "y"
    _, result = run(spec)
    table = result.table
    assert abs(table.loc[table.standing, ["X_mm", "Y_mm"]].to_numpy().mean()) < 1.0
    moving = table.loc[~table.standing].dropna()
    angle = np.unwrap(
        np.arctan2(moving.Y_mm - moving.Y_mm.mean(), moving.X_mm - moving.X_mm.mean())
    )
    assert angle[-1] - angle[0] > 2 * np.pi * 10  # counter-clockwise seen from above: X -> Y
    # Z follows the sphere about the ankles: the pelvis is lowest when furthest out
    radius = np.hypot(moving.X_mm, moving.Y_mm)
    assert np.corrcoef(radius, moving.Z_mm)[0, 1] < -0.9


def test_short_gap_is_filled_by_spline_and_end_gaps_stay_missing():
    t = np.linspace(0, 2 * np.pi, 200)
    values = np.column_stack([np.sin(t), np.cos(t), t])
    holey = values.copy()
    holey[50:55] = np.nan
    holey[:3] = np.nan
    filled, mask = pelvis.fill_short_gaps(holey, max_gap_frames=10)
    assert np.abs(filled[50:55] - values[50:55]).max() < 1e-5
    assert mask[50:55].all() and not mask[:3].any() and mask.sum() == 5
    assert np.isnan(filled[:3]).all()


def test_lowpass_is_zero_lag_and_passes_slow_motion():
    rate = 100.0
    t = np.arange(0, 20, 1 / rate)
    slow = 80 * np.sin(2 * np.pi * 0.3 * t)
    fast = 2 * np.sin(2 * np.pi * 20 * t)
    out = pelvis.lowpass((slow + fast)[:, None], rate, 6.0, 4)[:, 0]
    inner = slice(200, -200)
    assert np.abs(out[inner] - slow[inner]).max() < 0.05
    assert np.array_equal(pelvis.lowpass(slow[:, None], rate, None, 4)[:, 0], slow)


def test_too_long_gap_names_marker_time_and_duration():
    spec = synth.demo_specs(20)[0]
    trial = synth.simulate(spec)
    points = trial["points_mm"].copy()
    n = points.shape[0]
    points[n // 10 : n // 10 + int(4 * spec.rate_hz), 0] = np.nan
    with pytest.raises(
        InputError,
        match=r"'LASI' \(front_left\) from t = .* missing for \d\.\d\d s, longer than the fill",
    ):
        run(spec, points=points)


def test_two_waist_markers_missing_together_is_refused():
    spec = synth.demo_specs(20)[0]
    points = synth.simulate(spec)["points_mm"].copy()
    n = points.shape[0]
    points[n // 2 : n // 2 + int(spec.rate_hz), 0:2] = np.nan
    with pytest.raises(InputError, match="another waist marker is missing too"):
        run(spec, points=points)


def test_metres_read_as_millimetres_are_refused():
    spec = synth.demo_specs(20)[0]
    points = synth.simulate(spec)["points_mm"] / 1000.0
    with pytest.raises(InputError, match="metres read as millimetres"):
        run(spec, points=points, settings={"standing_radius_mm": 0.015})


def test_sheet_leg_length_wins_over_markers():
    spec = synth.demo_specs(20)[0]
    _, result = run(spec, leg_length_mm=1000.0)
    assert result.meta["leg_length_mm"] == 1000.0
    assert result.meta["leg_length_source"] == "sheet"
