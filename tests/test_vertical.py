"""The lab vertical decided from the data (waistmodel.ingest.vertical; docs: Method, Vertical).

The known truth is a rotation: a demo trial (Z-up) is written again with its lab axes turned
(x, y, z -> x, z, -y is Y-up, and so on). The model of the turned file must be the model of the
original (amplitudes within 1e-6 relative), with and without leg markers; a file whose vertical
lies between two lab axes, or whose markers contradict each other, asks for ``--up``.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from helpers import DATA, expect_error
from waistmodel.cli import main, options_text
from waistmodel.cohort import load_cohort, sheet_arguments
from waistmodel.demo import synth
from waistmodel.demo.writers import write_trial
from waistmodel.errors import InputError
from waistmodel.ingest.inspect import inspect_file
from waistmodel.ingest.readers import find_leg_markers, find_waist_markers, read_capture
from waistmodel.ingest.stage import run_ingest
from waistmodel.ingest.vertical import decide_up, parse_up
from waistmodel.model.stage import run_model

# lab axes turned: new coordinates = TURNS[name] @ old (proper rotations), and where "up" goes
TURNS = {
    "+y": np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]),  # x, z, -y
    "-y": np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]),  # x, -z, y
    "+x": np.array([[0.0, 0, 1], [1, 0, 0], [0, 1, 0]]),  # z, x, y
    "-z": np.array([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]]),  # x, -y, -z
}


@pytest.fixture(scope="module")
def trial():
    """The first demo volunteer (gait markers, Z-up, leg markers), simulated once."""
    spec = synth.demo_specs()[0]
    assert spec.vertical == "z"
    return spec, synth.simulate(spec)


def write(path, trial, turn=None, legs=True):
    _, sim = trial
    points = sim["points_mm"] if turn is None else sim["points_mm"] @ turn.T
    keep = slice(None) if legs else slice(0, 4)  # the four waist markers come first
    return write_trial(path, sim["time_s"], sim["labels"][keep], points[:, keep])


def model_of(path, out, **options):
    run_ingest(path, out, leg_length_mm=900.0, **options)
    run_model(out)
    return json.loads((out / "model.json").read_text()), meta_of(out)


def meta_of(out):
    return json.loads(pq.read_schema(out / "pelvis.parquet").metadata[b"waistmodel"])


@pytest.fixture(scope="module")
def original(trial, tmp_path_factory):
    out = tmp_path_factory.mktemp("original")
    return model_of(write(out / "z.trc", trial), out / "res")


@pytest.mark.parametrize("up", sorted(TURNS))
@pytest.mark.parametrize("legs", [True, False], ids=["legs", "no-legs"])
def test_turned_trial_gives_the_model_of_the_original(trial, original, tmp_path, up, legs):
    path = write(tmp_path / f"turned{up}.trc", trial, TURNS[up], legs)
    model, meta = model_of(path, tmp_path / "res")
    assert meta["up_lab"] == up
    assert "pelvis markers' plane" in meta["up_source"]
    assert ("leg markers below" in meta["up_source"]) is legs
    assert model["up_lab"] == up and model["up_source"] == meta["up_source"]
    want = original[0]
    for key in ("amplitude_x_mm", "amplitude_y_mm", "omega_hz"):
        assert model[key] == pytest.approx(want[key], rel=1e-6), key
    assert model["cycles_kept"] == want["cycles_kept"]


def test_the_demo_trial_is_found_z_up(original):
    model, meta = original
    assert meta["up_lab"] == model["up_lab"] == "+z"
    assert meta["up_source"] == "pelvis markers' plane; least pelvis motion; leg markers below"
    assert meta["subject_frame"]["up_lab"] == [0.0, 0.0, 1.0]


def test_demo_y_up_trial_is_found_y_up(tmp_path):
    spec = next(s for s in synth.demo_specs() if s.vertical == "y")
    sim = synth.simulate(spec)
    path = write_trial(tmp_path / "y.trc", sim["time_s"], sim["labels"], sim["points_mm"])
    capture = read_capture(path)
    found = decide_up(capture, find_waist_markers(capture), find_leg_markers(capture.labels))
    assert found.lab == "+y" and found.up.tolist() == [0.0, 1.0, 0.0]


def test_vertical_between_two_lab_axes_asks_for_up(trial, tmp_path):
    c = s = np.sqrt(0.5)  # 45° about x: up lies between -y and +z
    turn = np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])
    path = write(tmp_path / "tilted.trc", trial, turn, legs=False)
    with expect_error(path, "cannot tell which lab axis is up", "plane is tilted", "--up"):
        run_ingest(path, tmp_path / "out")
    assert not (tmp_path / "out").exists()
    report = inspect_file(path)
    assert report["up_lab"] is None and "--up" in report["up_note"]
    assert "not decided" in report["text"]


def test_markers_that_contradict_each_other_ask_for_up(trial, tmp_path):
    """A mirrored lab (x -> -x, a left-handed frame): the waist markers' plane says -z, the
    ankles +z."""
    mirror = np.diag([-1.0, 1.0, 1.0])
    path = write(tmp_path / "mirrored.trc", trial, mirror)
    with expect_error(path, "cannot tell which lab axis is up", "-z", "leg markers", "--up"):
        run_ingest(path, tmp_path / "out")


def test_one_witness_alone_is_no_answer(tmp_path):
    """A static trial without leg markers, the lab origin at the pelvis: only the markers' plane
    speaks, which is not enough."""
    spec = dataclasses.replace(synth.demo_specs()[0], static=True, standing_s=4.0)
    sim = synth.simulate(spec)
    points = sim["points_mm"][:, :4] - np.nanmean(sim["points_mm"][:, :4], axis=(0, 1))
    path = write_trial(tmp_path / "static.trc", sim["time_s"], sim["labels"][:4], points)
    with expect_error(path, "nothing confirms it", "--up"):
        run_ingest(path, tmp_path / "out")
    run_ingest(path, tmp_path / "out", up="+z")  # given: accepted, recorded
    assert meta_of(tmp_path / "out")["up_source"] == "--up"


def test_up_given_on_the_command_line(trial, tmp_path, capfd):
    path = write(tmp_path / "y.trc", trial, TURNS["+y"], legs=False)
    assert main(["ingest", str(path), "--out", str(tmp_path / "out"), "--up=+y"]) == 0
    meta = meta_of(tmp_path / "out")
    assert (meta["up_lab"], meta["up_source"]) == ("+y", "--up")
    capfd.readouterr()
    assert main(["ingest", str(path), "--out", str(tmp_path / "bad"), "--up", "w"]) == 2
    err = capfd.readouterr().err.strip()
    assert "\n" not in err and "--up 'w' is not a lab axis" in err and "+x, -x" in err
    assert main(["inspect", "--json", str(path)]) == 0
    shown = json.loads(capfd.readouterr().out)
    assert shown["up_lab"] == "+y" and shown["pelvis_layout"] == "corners"
    assert "pelvis markers' plane" in shown["up_source"]


def test_parse_up_accepts_the_six_lab_axes_only():
    assert [parse_up(t) for t in ("z", "+Z", " -y", "X")] == ["+z", "+z", "-y", "+x"]
    for bad in ("", "up", "+w", "xy", "++z"):
        with pytest.raises(InputError):
            parse_up(bad)


def test_c3d_screen_hint_is_reported_with_the_data(tmp_path):
    """The Vicon Nexus file says Y_SCREEN +Z; its trunk markers and pelvis agree."""
    report = inspect_file(DATA / "vicon_nexus_treadmill_80frames.c3d")
    assert report["up_lab"] == "+z"
    assert "C3D POINT:Y_SCREEN" in report["up_source"]
    assert "trunk/head markers above" in report["up_source"]


def test_sheet_up_column_reaches_ingest(tmp_path):
    raw = tmp_path / "raw"
    raw.mkdir()
    (raw / "a.trc").write_text("x")
    sheet = tmp_path / "subjects.tsv"
    sheet.write_text("subject\traw\tup\nS01\ta.trc\t-y\nS02\ta.trc\t\n")
    units = load_cohort(sheet, raw)
    assert options_text(sheet_arguments(units["S01"])["ingest"]["S01"]) == "--up=-y"
    assert sheet_arguments(units["S02"])["ingest"]["S02"]["up"] is None
    sheet.write_text("subject\traw\tup\nS01\ta.trc\tsideways\n")
    with expect_error(sheet, "line 2", "up", "+x, -x, +y, -y, +z or -z"):
        load_cohort(sheet, raw)


def test_a_c3d_screen_hint_that_disagrees_with_the_data_is_overruled_and_said(trial, tmp_path):
    import ezc3d

    path = write(tmp_path / "hint.c3d", trial)
    c3d = ezc3d.c3d(str(path))
    c3d.add_parameter("POINT", "Y_SCREEN", ["+Y"])
    c3d.write(str(path))
    capture = read_capture(path)
    assert capture.up_hint == "+Y"
    found = decide_up(capture, find_waist_markers(capture), find_leg_markers(capture.labels))
    assert found.lab == "+z"
    assert found.source.endswith("(the file's POINT:Y_SCREEN says +y: the data win)")


def test_a_c3d_screen_hint_that_agrees_is_a_second_witness(tmp_path):
    import ezc3d

    spec = dataclasses.replace(synth.demo_specs()[0], static=True, standing_s=4.0)
    sim = synth.simulate(spec)
    points = sim["points_mm"][:, :4] - np.nanmean(sim["points_mm"][:, :4], axis=(0, 1))
    path = write_trial(tmp_path / "static.c3d", sim["time_s"], sim["labels"][:4], points)
    with expect_error(path, "nothing confirms it"):  # the plane alone
        run_ingest(path, tmp_path / "out")
    c3d = ezc3d.c3d(str(path))
    c3d.add_parameter("POINT", "Y_SCREEN", ["+Z"])
    c3d.write(str(path))
    run_ingest(path, tmp_path / "out")
    meta = meta_of(tmp_path / "out")
    assert meta["up_lab"] == "+z"
    assert meta["up_source"] == "pelvis markers' plane; C3D POINT:Y_SCREEN"


def test_a_real_opensim_cortex_trc_is_found_y_up():
    """OpenSim's Cortex TRC (tests/data, Y-up): its pelvis, legs and trunk all say +y."""
    report = inspect_file(DATA / "motion_analysis_cortex_overground_6frames.trc")
    assert report["up_lab"] == "+y"
    assert report["up_source"] == (
        "pelvis markers' plane; leg markers below; trunk/head markers above"
    )
