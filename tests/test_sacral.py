"""The three-marker (sacral) pelvis: LASI, RASI and one sacral marker (method: "Pelvis centre").

The known truth: a sacral marker at the PSIS midpoint makes (midASIS + SACR) / 2 the centroid of
the four corners, and SACR -> midASIS the corners' back-to-front direction, so a trial written
with SACR in place of LPSI/RPSI must give the four-corner trial's model.
"""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from helpers import expect_error
from waistmodel.cli import main
from waistmodel.demo import synth
from waistmodel.demo.writers import write_trial
from waistmodel.ingest.inspect import inspect_file
from waistmodel.ingest.stage import run_ingest
from waistmodel.labels import find_waist_roles, waist_layout
from waistmodel.model.stage import run_model


@pytest.fixture(scope="module")
def corners():
    """The first demo volunteer's markers (LASI, RASI, LPSI, RPSI, legs), noisy, gaps short only
    (its planted long gap, which three markers cannot rebuild, is left out)."""
    spec = synth.demo_specs()[0]
    sim = synth.simulate(spec)
    assert sim["labels"][:4] == ["LASI", "RASI", "LPSI", "RPSI"]
    rng = np.random.default_rng(7)
    points = sim["true_points_mm"] + 0.3 * rng.standard_normal(sim["true_points_mm"].shape)
    points[500:504, 0] = np.nan  # a short gap in LASI, filled
    return sim["time_s"], list(sim["labels"]), points


def sacral(corners, name="SACR", prefix=None):
    time_s, labels, points = corners
    sacrum = points[:, 2:4].mean(axis=1, keepdims=True)  # the PSIS midpoint
    kept = np.concatenate([points[:, :2], sacrum, points[:, 4:]], axis=1)
    return time_s, [*labels[:2], name, *labels[4:]], kept, prefix


def model_of(path, out):
    run_ingest(path, out)
    run_model(out)
    meta = json.loads(pq.read_schema(out / "pelvis.parquet").metadata[b"waistmodel"])
    return json.loads((out / "model.json").read_text()), meta


@pytest.fixture(scope="module")
def four(corners, tmp_path_factory):
    out = tmp_path_factory.mktemp("four")
    time_s, labels, points = corners
    return model_of(write_trial(out / "four.c3d", time_s, labels, points), out / "res")


def test_sacral_trial_gives_the_four_corner_model(corners, four, tmp_path):
    time_s, labels, points, _ = sacral(corners)
    model, meta = model_of(write_trial(tmp_path / "t.c3d", time_s, labels, points), tmp_path / "r")
    assert meta["pelvis_layout"] == model["pelvis_layout"] == "sacral"
    assert meta["waist_markers"] == {"front_left": "LASI", "front_right": "RASI", "sacrum": "SACR"}
    assert four[1]["pelvis_layout"] == four[0]["pelvis_layout"] == "corners"
    for key in ("amplitude_x_mm", "amplitude_y_mm", "centre_x_mm", "centre_y_mm", "omega_hz"):
        # a C3D stores float32: the sacral marker written is the PSIS midpoint to ~1e-4 mm
        assert model[key] == pytest.approx(four[0][key], rel=1e-6, abs=1e-6), key
    assert np.allclose(meta["subject_frame"]["rotation"], four[1]["subject_frame"]["rotation"])
    assert meta["body"]["layout"] == "sacral"
    assert meta["body"]["pelvis_width_mm"] == pytest.approx(four[1]["body"]["pelvis_width_mm"])
    assert meta["filled_samples"] == 4 and meta["rebuilt_gaps"] == []


@pytest.mark.parametrize(
    "name",
    ["SACR", "VSAC", "V.Sacral", "Sacr", "S2", "pSacrum", "sacrum", "V_SACRAL", "MPSI", "MID_PSIS"],
)
def test_sacral_marker_names(name):
    roles = find_waist_roles(["LASI", "RASI", name, "LKNE", "*12"])
    assert roles == {"front_left": "LASI", "front_right": "RASI", "sacrum": name}
    assert waist_layout(roles) == "sacral"


def test_prefixed_sacral_labels_are_found_and_the_prefix_stripped(corners, tmp_path):
    time_s, labels, points, _ = sacral(corners)
    path = write_trial(tmp_path / "p.c3d", time_s, labels, points, prefix="Sub01")
    report = inspect_file(path)
    assert report["prefix"] == "Sub01" and report["pelvis_layout"] == "sacral"
    assert report["waist_markers"]["sacrum"] == "SACR"
    assert "waist markers (sacral)" in report["text"]


def test_four_corners_win_over_a_sacral_marker():
    roles = find_waist_roles(["LASI", "RASI", "LPSI", "RPSI", "SACR"])
    assert waist_layout(roles) == "corners" and "SACR" not in roles.values()


def test_explicit_sacral_mapping(corners, tmp_path, capfd):
    time_s, labels, points, _ = sacral(corners, name="M3")
    path = write_trial(tmp_path / "m.trc", time_s, labels, points)
    mapping = "front_left=LASI,front_right=RASI,sacrum=M3"
    assert main(["ingest", str(path), "--out", str(tmp_path / "out"), "--markers", mapping]) == 0
    out = capfd.readouterr().out
    assert "sacrum=M3" in out and "pelvis sacral" in out
    assert main(["inspect", "--json", str(path), "--markers", mapping]) == 0
    assert json.loads(capfd.readouterr().out)["pelvis_layout"] == "sacral"


def test_one_sacral_marker_named_for_two_corners_says_use_sacrum():
    with expect_error(None, "'SACR' is given two waist roles", "sacrum=LABEL"):
        find_waist_roles(
            ["LASI", "RASI", "SACR"],
            {
                "front_left": "LASI",
                "front_right": "RASI",
                "back_left": "SACR",
                "back_right": "SACR",
            },
        )


def test_mixed_sacrum_and_psis_mapping_is_refused():
    with expect_error(None, "both a sacrum and back_left/back_right"):
        find_waist_roles(["LASI", "RASI", "SACR", "LPSI"], {"sacrum": "SACR", "back_left": "LPSI"})


def test_front_markers_only_say_both_ways_to_complete_them():
    with expect_error(None, "missing back_left", "or one sacral marker: sacrum (SACR"):
        find_waist_roles(["LASI", "RASI", "LKNE"])


def test_sacral_gap_too_long_for_the_fill_is_refused(corners, tmp_path):
    """Three markers cannot rebuild one from the other two: a gap longer than max_gap_s is
    refused with the marker, when and how long."""
    time_s, labels, points, _ = sacral(corners)
    rate_hz = 1.0 / (time_s[1] - time_s[0])
    start = 600
    points[start : start + int(0.5 * rate_hz), 2] = np.nan
    path = write_trial(tmp_path / "gap.c3d", time_s, labels, points)
    with expect_error(
        path,
        "waist marker 'SACR' (sacrum)",
        f"t = {start / rate_hz:.2f} s",
        "missing for 0.50 s",
        "max_gap_s = 0.1 s",
        "cannot be rebuilt",
    ):
        run_ingest(path, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_report_trial_facts_name_the_layout_and_the_vertical():
    from waistmodel.report.modelsections import _trial_facts

    meta = {
        "source": {"path": "a.trc", "format": "trc"},
        "rate_hz": 100.0,
        "n_frames": 300,
        "units_found": "mm",
        "waist_markers": {"front_left": "LASI", "front_right": "RASI", "sacrum": "SACR"},
        "filled_samples": 0,
        "standing_s": 1.0,
        "pelvis_layout": "sacral",
        "up_lab": "+y",
        "up_source": "pelvis markers' plane; least pelvis motion",
        "trimmed": {"start_frames": 3, "start_s": 0.03, "end_frames": 0, "end_s": 0.0},
    }
    facts = dict(_trial_facts(meta, {"time_s": [0.0, 2.99]}, {"leg_length_mm": 900.0}))
    shown = facts["Pelvis layout, lab vertical"]
    assert shown.startswith("sacral; up +y (pelvis markers' plane")
    assert "edges trimmed: 3 frames (0.03 s) at the start" in shown
