"""Feature points and the model stage: pelvis.parquet -> cycles.csv + model.json."""

import json

import numpy as np
import pandas as pd
import pytest

from helpers import RATE_HZ, simulate, write_pelvis
from waistmodel import cli
from waistmodel.errors import InputError
from waistmodel.model.features import (
    CYCLE_COLUMNS,
    feature_points,
    fit_model,
    fit_trial,
    judge_pooled,
)
from waistmodel.model.stage import run_model
from waistmodel.outputs import read_json
from waistmodel.settings import stage_settings


def test_feature_points_lie_on_the_leg_sphere():
    points = feature_points(78.0, 102.5, 1100.0)
    h1, h2 = np.sqrt(1100.0**2 - 78.0**2) - 1100.0, np.sqrt(1100.0**2 - 102.5**2) - 1100.0
    assert points["A2"].tolist() == pytest.approx([78.0, 0.0, h1])
    assert points["A3"].tolist() == pytest.approx([0.0, 102.5, h2])
    assert points["A4"].tolist() == pytest.approx([-78.0, 0.0, h1])
    assert points["A5"].tolist() == pytest.approx([0.0, -102.5, h2])
    assert (points["A6"] == points["A2"]).all() and (points["A7"] == points["A1"]).all()
    for p in points.values():  # Eq. 5: Z = sqrt(H² − X² − Y²) − H
        assert p[2] == pytest.approx(np.sqrt(1100.0**2 - p[0] ** 2 - p[1] ** 2) - 1100.0)
    with pytest.raises(InputError, match="leg length"):
        feature_points(78.0, 1200.0, 1100.0)


@pytest.fixture(scope="module")
def trial():
    return simulate()


def test_the_model_recovers_the_subject_and_rejects_the_planted_cycles(tmp_path, trial):
    pelvis, truth = trial
    result = run_model(write_pelvis(tmp_path, pelvis), None, None)
    model = read_json(tmp_path / "model.json")
    cycles = pd.read_csv(tmp_path / "cycles.csv", keep_default_na=False)
    assert tuple(cycles.columns) == CYCLE_COLUMNS
    assert len(cycles) == 2 * (truth["n_cycles"] + 1)  # both axes; the truncated end included
    for key in ("amplitude_x_mm", "amplitude_y_mm"):
        assert model[key] == pytest.approx(truth[key], rel=0.01)
    for key in ("centre_x_mm", "centre_y_mm"):
        assert model[key] == pytest.approx(truth[key], abs=1.0)
    assert model["omega_hz"] == pytest.approx(truth["omega_hz"], rel=0.01)
    reasons = cycles.groupby("cycle")["reason"].apply(set)
    assert reasons[5] == {">3σ", "rejected on x: >3σ"}  # the centre jump, in X
    assert reasons[8] == {"incomplete cycle"}  # the hurried cycle, both axes
    assert reasons[13] == {"incomplete cycle"}  # the truncated end
    assert cycles["kept"].dtype == bool
    rejected = set(cycles.loc[~cycles["kept"], "cycle"])
    assert rejected >= {5, 8, 13} and len(rejected - {5, 8, 13}) <= 1
    assert model["cycles_total"] == 13 and model["cycles_kept"] == 13 - len(rejected)
    assert result["cycles_kept"] == model["cycles_kept"]
    expected = feature_points(model["amplitude_x_mm"], model["amplitude_y_mm"], 950.0)
    for name, point in expected.items():
        assert model["feature_points"][name] == pytest.approx(point.tolist())
    assert model["h1_mm"] == pytest.approx(expected["A2"][2])
    assert model["leg_length_source"] == "markers"
    assert model["provenance"]["inputs"]["pelvis"]["sha256"]
    assert set(model) >= {"subject", "omega_rad_per_sample", "h2_mm", "cycles_kept"}


def test_kept_means_both_axes_kept_and_each_row_keeps_its_axis_decision(trial):
    cycles, params = fit_model(trial[0], RATE_HZ)
    x = cycles[cycles["axis"] == "x"].set_index("cycle")
    y = cycles[cycles["axis"] == "y"].set_index("cycle")
    assert (x["kept"] == (x["kept_on_axis"] & y["kept_on_axis"])).all()
    assert (x["kept"] == y["kept"]).all()
    assert params["amplitude_x_mm"] == pytest.approx(x.loc[x["kept"], "amplitude"].mean())
    assert params["cycles_kept"] == int(x["kept"].sum())
    assert x.loc[x["kept"], "N"].between(300, 400).all()
    assert (x["start_frame"] == y["start_frame"]).all()


def test_leg_length_comes_from_the_option_else_the_metadata_else_an_error(tmp_path, trial):
    folder = write_pelvis(tmp_path / "a", trial[0], leg_length_mm=None)
    with pytest.raises(InputError, match="leg_length_mm in the cohort sheet"):
        run_model(folder, None, None)
    assert not (folder / "model.json").exists() and not (folder / "cycles.csv").exists()
    run_model(folder, 1000.0, None)
    model = read_json(folder / "model.json")
    assert model["leg_length_mm"] == 1000.0 and model["leg_length_source"] == "option"


def test_an_amplitude_not_below_the_leg_length_is_refused(tmp_path, trial):
    folder = write_pelvis(tmp_path, trial[0])
    with pytest.raises(InputError, match=r"pelvis\.parquet: .*leg length"):
        run_model(folder, 80.0, None)
    assert not (folder / "model.json").exists()


def test_every_cycle_rejected_is_an_error_and_writes_nothing(tmp_path, trial):
    folder = write_pelvis(tmp_path, trial[0])
    with pytest.raises(InputError, match="every cycle was rejected"):
        run_model(folder, None, {"r2_min": 1.0})
    assert not (folder / "cycles.csv").exists()


def test_nan_at_the_ends_is_trimmed_but_inside_the_trial_is_refused(trial):
    pelvis = trial[0].copy()
    pelvis.loc[:9, ["X_mm", "Y_mm"]] = np.nan
    pelvis.loc[len(pelvis) - 5 :, ["X_mm", "Y_mm"]] = np.nan
    fit_model(pelvis, RATE_HZ)
    pelvis.loc[900, "X_mm"] = np.nan
    with pytest.raises(InputError, match="frame 901"):
        fit_model(pelvis, RATE_HZ, source="p.parquet")


def test_the_model_command_runs_and_refuses_a_walking_trial(tmp_path, trial, capsys):
    folder = write_pelvis(tmp_path / "ok", trial[0])
    assert cli.main(["model", str(folder), "--leg-length", "900", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["leg_length_mm"] == 900.0
    t = np.arange(1500) / RATE_HZ
    walking = pd.DataFrame(
        {
            "frame": np.arange(t.size),
            "X_mm": np.where(t > 2, 1000.0 * (t - 2), 0.0),
            "Y_mm": np.where(t > 2, 25.0 * np.sin(2 * np.pi * 0.9 * t), 0.0),
            "standing": t <= 2,
        }
    )
    folder = write_pelvis(tmp_path / "walk", walking)
    assert cli.main(["model", str(folder)]) == 2
    err = capsys.readouterr().err
    assert "no twisting" in err and "pelvis.parquet" in err and len(err.splitlines()) == 1
    assert not (folder / "model.json").exists()


def test_missing_columns_and_files_are_clear_errors(tmp_path, trial):
    with pytest.raises(InputError, match="run the previous stage"):
        run_model(tmp_path / "none", None, None)
    with pytest.raises(InputError, match="standing"):
        fit_model(trial[0].drop(columns="standing"), RATE_HZ)
    with pytest.raises(InputError, match="frame rate"):
        fit_model(trial[0], None)


def test_pooled_trials_keep_the_sheets_order_and_cycle_order_within_each():
    """cycles.csv lists the trials one after the other in the order the unit gives them (here
    t2 before t1, not sorted), each trial's cycles in order, x before y."""
    settings = stage_settings("model")
    first, _ = simulate(seed=3)
    second, _ = simulate(seed=4)
    trials = [
        fit_trial(first, RATE_HZ, settings, label="t2"),
        fit_trial(second, RATE_HZ, settings, label="t1"),
    ]
    cycles, params = judge_pooled(trials, settings)
    counts = cycles["trial"].value_counts()
    assert cycles["trial"].tolist() == ["t2"] * counts["t2"] + ["t1"] * counts["t1"]
    for _, rows in cycles.groupby("trial", sort=False):
        assert rows["cycle"].is_monotonic_increasing
        assert rows["axis"].tolist() == ["x", "y"] * (len(rows) // 2)
    assert params["cycles_total"] == len(cycles) // 2
