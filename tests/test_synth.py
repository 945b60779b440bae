"""The demo cohort generator: deterministic, varied, and honest about its truth."""

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from waistmodel.cohort import SHEET_COLUMNS
from waistmodel.demo import synth
from waistmodel.demo.writers import write_trial

ROOT = Path(__file__).resolve().parents[1]
_DIGESTS = (  # S02.trc, S03.csv of the demo cohort (seed 2023)
    "178fb8012ac145032c87d0ded97e0921109e8a86aebff94474a1b67eaffd9a2f",
    "ebd4575658946de5ce1214fb4ea6ca48d9c150e6f4ee44a29983442f8d7edb63",
)


def test_specs_are_deterministic_and_varied():
    specs = synth.demo_specs(20, seed=2023)
    assert specs == synth.demo_specs(20, seed=2023)
    assert specs != synth.demo_specs(20, seed=7)
    assert {s.file_format for s in specs} == {"csv", "trc", "c3d"}
    assert {s.convention for s in specs} >= {"gait", "qualisys", "cross", "mapped"}
    assert any(s.prefix for s in specs) and any(s.vertical == "y" for s in specs)
    assert all(60 <= s.rate_hz <= 120 and s.n_cycles >= 12 and s.standing_s >= 2 for s in specs)
    assert all(s.jump_cycle for s in specs) and any(s.hurried_cycle for s in specs)


def test_trial_geometry_matches_its_truth():
    spec = synth.demo_specs(3)[1]
    trial = synth.simulate(spec)
    truth = trial["truth"]
    points, centre = trial["points_mm"], trial["centre_mm"]
    # four waist markers: their noiseless centroid is the true centre; noise ~0.3 mm per axis
    waist = points[:, :4]
    ok = ~np.isnan(waist).any(axis=(1, 2))
    residual = waist[ok].mean(axis=1) - centre[ok]
    assert 0.05 < residual.std() < 0.3
    # standing first: the centre hardly moves during the standing phase
    standing = trial["time_s"] < spec.standing_s
    assert np.ptp(centre[standing], axis=0).max() < 2.0
    # one long gap in one waist marker, and short gaps elsewhere
    long_gap = truth["long_gap"]
    assert long_gap["marker"] in truth["waist_markers"].values()
    assert long_gap["frames"] >= 0.6 * spec.rate_hz - 1
    assert all(g["frames"] < 0.1 * spec.rate_hz for g in truth["gaps"][:-1])
    # the leg length is the hip-ankle distance while standing
    hip, ankle = points[standing, 4], points[standing, 8]
    measured = np.nanmean(np.linalg.norm(hip - ankle, axis=1))
    assert abs(measured - truth["leg_length_mm"]) < 0.5
    planted = {p["kind"] for p in truth["planted_abnormal"]}
    assert "centre jump" in planted


def test_cohort_sheet_in_config_is_the_generated_one(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    synth.write_demo_cohort("raw/demo", n_subjects=20, seed=2023)
    written = pd.read_csv("raw/demo/subjects.tsv", sep="\t", dtype=str, keep_default_na=False)
    committed = pd.read_csv(
        ROOT / "config/subjects.tsv", sep="\t", dtype=str, keep_default_na=False, comment="#"
    )
    generated = pd.read_csv(
        "raw/demo/subjects_round2.tsv", sep="\t", dtype=str, keep_default_na=False
    )
    pd.testing.assert_frame_equal(generated, committed)  # the demo sheet is the round-2 one
    assert Path("raw/demo/S01.truth.json").exists()
    assert Path("raw/demo/S20.truth.parquet").exists()
    assert all("SYNTHETIC" in note for note in written["notes"])
    # round 2: the extra trials, and a second sheet holding today's rows and theirs
    for name in ("S02_t2.trc", "S02_static.trc", "S03_post.csv", "S21.c3d", "S21_static.c3d"):
        assert Path("raw/demo", name).is_file(), name
        assert Path("raw/demo", name).with_suffix(".truth.json").is_file(), name
    round2 = pd.read_csv("raw/demo/subjects_round2.tsv", sep="\t", dtype=str, keep_default_na=False)
    assert list(round2.columns) == list(SHEET_COLUMNS)
    assert (
        list(round2.columns)
        == (
            "subject session trial raw static exclude_cycles markers rate_hz leg_length_mm notes"
        ).split()
    )
    today = round2[~round2["raw"].isin(["raw/demo/S02_t2.trc", "raw/demo/S03_post.csv"])]
    today = today[today["subject"] != "S21"].reset_index(drop=True)
    pd.testing.assert_frame_equal(today[written.columns], written)  # all 20 rows, unchanged
    rows = {(r.subject, r.session, r.trial): r for r in round2.itertuples()}
    assert rows["S02", "", "t1"].static == rows["S02", "", "t2"].static == "raw/demo/S02_static.trc"
    assert rows["S02", "", "t2"].raw == "raw/demo/S02_t2.trc"
    assert rows["S03", "pre", ""].raw == "raw/demo/S03.csv"
    assert rows["S03", "post", ""].raw == "raw/demo/S03_post.csv"
    assert rows["S04", "", ""].exclude_cycles == "3"
    assert rows["S21", "", ""].raw == "raw/demo/S21.c3d"
    assert rows["S21", "", ""].static == "raw/demo/S21_static.c3d"
    assert len(round2) == 23
    others = round2[~round2["subject"].isin(["S02", "S03", "S04", "S21"])]
    assert (others[["session", "trial", "static", "exclude_cycles"]] == "").all().all()
    static = json.loads(Path("raw/demo/S02_static.truth.json").read_text())
    assert static["static"] and "amplitude_x_mm" not in static and static["sway"]["ap_mm"] > 0
    moving = json.loads(Path("raw/demo/S21.truth.json").read_text())
    assert moving["starts_in_motion"] and moving["static_trial"] == "S21_static.c3d"


def test_sway_is_slow_mostly_anterior_posterior_and_recorded():
    spec = synth.demo_specs(1)[0]  # Z up
    plain = synth.simulate(spec)
    swaying = synth.simulate(
        dataclasses.replace(spec, sway_mm=20.0, sway_hz=0.05, sway_phase_rad=1)
    )
    sway = swaying["truth"]["sway"]
    assert sway == {"ap_mm": 20.0, "ml_mm": 6.0, "hz": 0.05, "phase_rad": 1.0}
    assert {k: v for k, v in swaying["truth"].items() if k != "sway"} == plain["truth"]
    # the centre moves by the sway, in the subject's frame (X the way the subject faces)
    c, s = np.cos(spec.heading_rad), np.sin(spec.heading_rad)
    moved = (swaying["centre_mm"] - plain["centre_mm"])[:, :2] @ np.array([[c, -s], [s, c]])
    phase = 2 * np.pi * 0.05 * plain["time_s"] + 1.0
    assert np.allclose(moved[:, 0], 20.0 * np.sin(phase), atol=1e-9)
    assert np.allclose(moved[:, 1], 6.0 * np.cos(phase), atol=1e-9)


def test_a_trial_can_start_in_motion_on_the_ellipse():
    spec = dataclasses.replace(synth.demo_specs(1)[0], standing_s=0.0, lead_in_s=0.0)
    trial = synth.simulate(spec)
    truth = trial["truth"]
    assert truth["starts_in_motion"] and truth["standing_s"] == 0.0
    assert truth["cycle_starts_s"][0] == 0.0
    c, s = np.cos(spec.heading_rad), np.sin(spec.heading_rad)
    first = (trial["centre_mm"][0, :2] - [420.0, -310.0]) @ np.array([[c, -s], [s, c]])
    on_ellipse = truth["cycle_centre_mm"][0][0] + truth["cycle_amplitude_x_mm"][0]
    # (within the path's ~40 ms smoothing, which the nearest-edge padding pulls ahead a little)
    assert first == pytest.approx([on_ellipse, truth["cycle_centre_mm"][0][1]], abs=3.0)
    speed = np.linalg.norm(np.diff(trial["centre_mm"][:10], axis=0), axis=1) * spec.rate_hz
    assert speed.min() > 50.0  # mm/s: moving from the first frame


def test_a_static_trial_stands_with_sway_and_jitter():
    spec = dataclasses.replace(
        synth.demo_specs(1)[0], static=True, standing_s=6.0, sway_mm=10.0, sway_hz=0.03
    )
    trial = synth.simulate(spec)
    assert trial["time_s"][-1] == pytest.approx(6.0, abs=1 / spec.rate_hz)
    truth = trial["truth"]
    assert truth["static"] and truth["standing_s"] == 6.0 and "cycle_starts_s" not in truth
    horizontal = trial["centre_mm"][:, :2]
    assert 2.0 < np.ptp(horizontal, axis=0).max() < 25.0  # sway, never a twist
    waist = trial["points_mm"][:, :4]
    ok = ~np.isnan(waist).any(axis=(1, 2))
    assert 0.05 < (waist[ok].mean(axis=1) - trial["centre_mm"][ok]).std() < 0.3  # 0.3 mm jitter


def test_the_twenty_demo_trials_are_unchanged_by_the_new_options(tmp_path):
    """Sway, a start in motion and static trials are options: today's trials stay byte-identical
    (the sha256 of S02.trc and S03.csv as the generator wrote them before these options)."""
    specs = synth.demo_specs(20)
    for spec, digest in zip(specs[1:3], _DIGESTS, strict=True):
        trial = synth.simulate(spec)
        path = write_trial(
            tmp_path / f"{spec.subject}.{spec.file_format}",
            trial["time_s"],
            trial["labels"],
            trial["points_mm"],
            prefix=spec.prefix,
        )
        assert hashlib.sha256(path.read_bytes()).hexdigest() == digest, spec.subject
