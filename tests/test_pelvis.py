"""The pelvis stage against the demo truth and on signals whose answer is known."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from waistmodel.demo import synth
from waistmodel.demo.writers import write_trial
from waistmodel.errors import InputError
from waistmodel.ingest import pelvis, signals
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


def run(spec, settings=None, points=None, leg_length_mm=None, frame=None):
    trial = synth.simulate(spec)
    capture = capture_of(trial, spec.rate_hz, points)
    legs = dict(zip(LEG_ROLES, trial["labels"][4:], strict=True))
    result = pelvis.compute_pelvis(
        capture,
        trial["truth"]["waist_markers"],
        legs,
        leg_length_mm,
        stage_settings("ingest", settings),
        frame,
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
    filled, mask = signals.fill_short_gaps(holey, max_gap_frames=10)
    assert np.abs(filled[50:55] - values[50:55]).max() < 1e-5
    assert mask[50:55].all() and not mask[:3].any() and mask.sum() == 5
    assert np.isnan(filled[:3]).all()


def test_lowpass_is_zero_lag_and_passes_slow_motion():
    rate = 100.0
    t = np.arange(0, 20, 1 / rate)
    slow = 80 * np.sin(2 * np.pi * 0.3 * t)
    fast = 2 * np.sin(2 * np.pi * 20 * t)
    out = signals.lowpass((slow + fast)[:, None], rate, 6.0, 4)[:, 0]
    inner = slice(200, -200)
    assert np.abs(out[inner] - slow[inner]).max() < 0.05
    assert np.array_equal(signals.lowpass(slow[:, None], rate, None, 4)[:, 0], slow)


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


# --------------------------------------------------------------------------- units, walking


def test_marker_span_and_horizontal_extent():
    spec = synth.demo_specs(20)[0]  # gait labels: LASI to RPSI is the longest of the six
    trial = synth.simulate(spec)
    span = pelvis.marker_span(trial["points_mm"][:, :4])
    assert 270.0 < span < 280.0
    assert pelvis.marker_span(trial["points_mm"][:, :4] / 1000.0) == pytest.approx(span / 1000)
    circle = np.exp(1j * np.linspace(0, 2 * np.pi, 721))
    path = 100.0 * np.column_stack([circle.real, circle.imag])
    assert pelvis.horizontal_extent(path) == pytest.approx(200.0, rel=3e-4)


def test_a_pelvis_that_stands_still_is_accepted_as_standing():
    spec = dataclasses.replace(synth.demo_specs(20)[0], static=True, standing_s=6.0)
    _, result = run(spec)
    assert result.table["standing"].to_numpy()[5:-5].all()
    assert result.meta["standing_s"] == pytest.approx(6.0, abs=0.05)


def test_millimetres_read_as_metres_are_refused():
    spec = synth.demo_specs(20)[0]
    trial = synth.simulate(spec)
    capture = dataclasses.replace(  # a file that says m, holding mm
        capture_of(trial, spec.rate_hz, trial["points_mm"] * 1000.0), units="m"
    )
    waist, settings = trial["truth"]["waist_markers"], stage_settings("ingest")
    with pytest.raises(InputError, match=r"span \d+ mm .*'m'.*millimetres read as metres"):
        pelvis.compute_pelvis(capture, waist, {}, None, settings)


def test_walking_is_refused_for_what_it_is():
    spec = synth.demo_specs(20)[0]
    trial = synth.simulate(spec)
    walk = np.zeros(3)
    walk[0] = 1.0  # the lab's x axis is horizontal: walk along it at 0.3 m/s
    points = trial["points_mm"] + 300.0 * trial["time_s"][:, None, None] * walk
    with pytest.raises(InputError, match=r"travels \d+ mm .*walking or stepping, not twisting"):
        run(spec, points=points)


# --------------------------------------------------------------------------- the static trial


def static_pair(index=1, **changes):
    """A demo subject's static trial and a trial of the same session that starts in motion."""
    spec = synth.demo_specs(20)[index]
    still = dataclasses.replace(
        spec, static=True, standing_s=6.0, seed=11, sway_mm=10.0, sway_hz=0.03, jump_cycle=None
    )
    moving = dataclasses.replace(spec, standing_s=0.0, lead_in_s=0.0, seed=12, **changes)
    return still, moving


def frame_of(spec):
    trial = synth.simulate(spec)
    legs = dict(zip(LEG_ROLES, trial["labels"][4:], strict=True))
    capture = capture_of(trial, spec.rate_hz)
    waist = trial["truth"]["waist_markers"]
    return pelvis.static_frame(capture, waist, legs, stage_settings("ingest"))


def test_static_frame_gives_the_subject_frame_and_leg_length():
    still, moving = static_pair()
    frame = frame_of(still)
    assert frame.standing_s == pytest.approx(6.0, abs=0.05)
    assert frame.leg_length_mm == pytest.approx(still.leg_length_mm, abs=0.5)
    # X points where the subject faces (heading, in the lab's horizontal plane; this one is Y-up)
    assert moving.vertical == "y" and frame.up_lab.tolist() == [0.0, 1.0, 0.0]
    facing = np.array([np.cos(still.heading_rad), 0.0, -np.sin(still.heading_rad)])
    assert np.degrees(np.arccos(frame.rotation[0] @ facing)) < 2.0
    trial, result = run(moving, frame=frame)
    table = result.table
    assert not table["standing"].any()
    assert result.meta["standing_s"] == frame.standing_s
    assert result.meta["leg_length_source"] == "static markers"
    assert result.meta["leg_length_mm"] == frame.leg_length_mm
    # the trial, seen in the static trial's frame, starts on the ellipse, right of the origin
    start = table[["X_mm", "Y_mm"]].dropna().to_numpy()[:5].mean(axis=0)
    truth = trial["truth"]
    expected = truth["cycle_amplitude_x_mm"][0] + truth["cycle_centre_mm"][0][0]
    assert start[0] == pytest.approx(expected, abs=12.0) and abs(start[1]) < 12.0


def test_static_trial_that_moves_is_refused_saying_how_far():
    _, moving = static_pair()
    with pytest.raises(InputError, match=r"not a static trial: .* moves up to \d+ mm away"):
        frame_of(moving)


def test_ingest_with_a_static_trial_records_it(tmp_path):
    from waistmodel.cli import main
    from waistmodel.outputs import read_parquet
    from waistmodel.provenance import sha256_file

    still, moving = static_pair()
    paths = {}
    for name, spec in (("static", still), ("t2", moving)):
        trial = synth.simulate(spec)
        paths[name] = write_trial(
            tmp_path / f"S02_{name}.trc", trial["time_s"], trial["labels"], trial["points_mm"]
        )
    out, record = tmp_path / "S02", tmp_path / "ingest.record.json"
    argv = ["ingest", paths["t2"], "--out", out, "--static", paths["static"], "--record", record]
    assert main([str(a) for a in argv]) == 0
    table, meta = read_parquet(out / "pelvis.parquet")
    assert not table["standing"].any()
    digest = sha256_file(paths["static"])
    assert meta["frame_source"]["path"] == str(paths["static"])
    assert meta["frame_source"]["sha256"] == digest
    assert meta["frame_source"]["standing_s"] == meta["standing_s"] == pytest.approx(6.0, abs=0.05)
    assert meta["provenance"]["inputs"]["static"]["sha256"] == digest
    recorded = json.loads(record.read_text())
    assert recorded["inputs"]["static"] == {"path": str(paths["static"]), "sha256": digest}
    assert recorded["arguments"]["static"] == str(paths["static"])
    # without --static nothing of it is recorded
    assert main(["ingest", str(paths["static"]), "--out", str(tmp_path / "alone")]) == 0
    _, alone = read_parquet(tmp_path / "alone" / "pelvis.parquet")
    assert "frame_source" not in alone and set(alone["provenance"]["inputs"]) == {"raw"}
