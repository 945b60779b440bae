"""Model units of several trials: pooled cycles, hand exclusions, the twist-centre step warning."""

import numpy as np
import pandas as pd
import pytest

from helpers import RATE_HZ, pelvis_table, simulate, write_pelvis
from waistmodel.cli import main
from waistmodel.errors import InputError
from waistmodel.model.features import REASON_EXCLUDED, centre_spread, fit_model
from waistmodel.model.stage import run_model
from waistmodel.outputs import read_json


@pytest.fixture(scope="module")
def two_trials(tmp_path_factory):
    """Two trials of one subject (different seeds) written as two trial folders."""
    root = tmp_path_factory.mktemp("unit")
    trials = [simulate(seed=1), simulate(seed=2, n_cycles=10)]
    for label, (pelvis, _truth) in zip(("t1", "t2"), trials, strict=True):
        write_pelvis(root / "trials" / label, pelvis)
    return root, trials


def test_trials_are_pooled_numbered_per_trial_and_judged_together(two_trials):
    root, trials = two_trials
    dirs = [str(root / "trials" / t) for t in ("t1", "t2")]
    assert main(["model", *dirs, "--out", str(root), "--trials", "t1", "t2"]) == 0
    cycles = pd.read_csv(root / "cycles.csv", dtype={"trial": str}, keep_default_na=False)
    model = read_json(root / "model.json")
    assert list(cycles["trial"].unique()) == ["t1", "t2"]
    assert cycles.groupby("trial")["cycle"].max().tolist() == [13, 11]  # numbered per trial
    assert model["trials"] == ["t1", "t2"] and model["cycles_total"] == 24
    # the means run over every kept cycle of both trials, not the mean of the two trials' means
    kept = cycles[cycles["kept"] & (cycles["axis"] == "x")]
    assert model["amplitude_x_mm"] == pytest.approx(kept["amplitude"].mean())
    truth_x = np.mean([t["amplitude_x_mm"] for _p, t in trials])
    assert model["amplitude_x_mm"] == pytest.approx(truth_x, rel=0.02)
    assert set(model["provenance"]["inputs"]) == {"pelvis_t1", "pelvis_t2"}
    assert set(model["segmentation"]) == {"t1", "t2"}


def test_a_single_trial_keeps_the_one_trial_results(tmp_path):
    pelvis, _ = simulate()
    folder = write_pelvis(tmp_path, pelvis)
    run_model(folder, None, None)
    pooled = pd.read_csv(folder / "cycles.csv", keep_default_na=False)
    alone, params = fit_model(pelvis, RATE_HZ)
    assert pooled["kept"].tolist() == alone["kept"].tolist()
    np.testing.assert_array_equal(pooled["amplitude"], alone["amplitude"])
    model = read_json(folder / "model.json")
    assert model["trials"] == ["1"] and model["amplitude_x_mm"] == params["amplitude_x_mm"]


def test_hand_exclusions_stay_in_the_table_and_take_no_part(tmp_path):
    pelvis, _ = simulate()
    folder = write_pelvis(tmp_path, pelvis)
    run_model(folder, None, None)
    before = read_json(folder / "model.json")
    run_model(folder, None, None, exclude=["1:2;3"])
    cycles = pd.read_csv(folder / "cycles.csv", keep_default_na=False)
    model = read_json(folder / "model.json")
    excluded = cycles[cycles["cycle"].isin([2, 3])]
    assert (excluded["reason"] == REASON_EXCLUDED).all() and not excluded["kept"].any()
    assert not excluded["kept_on_axis"].any() and (excluded["set_aside"] == "").all()
    assert model["cycles_kept"] == before["cycles_kept"] - 2
    assert model["excluded_cycles"] == {"1": [2, 3]}
    kept = cycles[cycles["kept"] & (cycles["axis"] == "y")]
    assert model["amplitude_y_mm"] == pytest.approx(kept["amplitude"].mean())


@pytest.mark.parametrize(
    ("spec", "words"),
    [
        ("1:40", "names cycle(s) [40] that trial 1 does not have; its cycles are 1-13"),
        ("1:x", "give positive cycle numbers"),
        ("t9:3", "no trial 't9'"),
    ],
)
def test_bad_exclusions_are_refused_naming_what_exists(tmp_path, spec, words):
    folder = write_pelvis(tmp_path, simulate()[0])
    with pytest.raises(InputError, match=re_escape(words)):
        run_model(folder, None, None, exclude=[spec])
    assert not (folder / "model.json").exists()


def re_escape(text: str) -> str:
    import re

    return re.escape(text)


def test_trials_at_different_rates_are_refused(tmp_path):
    a = write_pelvis(tmp_path / "a", simulate()[0])
    b = tmp_path / "b"
    from waistmodel.outputs import OutputSet

    with OutputSet(b) as files:
        files.parquet("pelvis.parquet", simulate(seed=3)[0], metadata={"rate_hz": 120.0})
    with pytest.raises(InputError, match="different frame rates"):
        run_model([a, b], None, None, out_dir=tmp_path)


def steady_trial(n_cycles=12, period=350, seed=4) -> pd.DataFrame:
    """2 s standing, then steady revolutions (70 x 95 mm) with 0.3 mm noise, no planted cycles."""
    rng = np.random.default_rng(seed)
    theta = 2 * np.pi * np.arange(n_cycles * period + period // 2) / period
    twist = np.column_stack([70 * np.cos(theta), 95 * np.sin(theta)])
    lead = np.linspace(0, 1, 60)[:, None] * [70.0, 0.0]
    xy = np.vstack([np.zeros((200, 2)), lead, twist]) + 0.3 * rng.standard_normal(
        (260 + len(twist), 2)
    )
    return pelvis_table(xy, n_standing=200)


def test_a_weight_shift_inside_the_twist_band_is_named_and_slow_drift_is_not(tmp_path):
    pelvis = steady_trial()
    folder = write_pelvis(tmp_path, pelvis)
    run_model(folder, None, None)
    quiet = read_json(folder / "model.json")
    assert quiet["warnings"] == [] and quiet["centre_spread"]["fraction"] < 0.1
    # a 30 mm weight shift at the start of cycle 6, kept for the rest of the trial
    shifted = pelvis.copy()
    start = 260 + 5 * 350
    for column in ("X_mm", "x_mm"):
        shifted.loc[shifted.index >= start, column] += 30.0
    run_model(write_pelvis(tmp_path / "shift", shifted), None, None)
    model = read_json(tmp_path / "shift" / "model.json")
    spread = model["centre_spread"]
    assert spread["drift_mm"] == pytest.approx(30.0, abs=6.0) and spread["fraction"] > 0.3
    assert len(model["warnings"]) == 1 and "weight shifts" in model["warnings"][0]
    assert "max_centre_spread_fraction" in model["warnings"][0]


def test_weight_shifts_in_small_steps_are_warned_on_the_whole_trial(tmp_path):
    """Shifts spread over several cycles (no step between neighbours above a sixth of a') move
    the whole trial's centre as much as one big step: warned on the trial, not the step."""
    pelvis = steady_trial()
    shifted = pelvis.copy()
    for k in range(4, 9):  # 8 mm more at the start of each of cycles 5-9: 40 mm in all
        start = 260 + k * 350
        for column in ("X_mm", "x_mm"):
            shifted.loc[shifted.index >= start, column] += 8.0
    run_model(write_pelvis(tmp_path / "steps", shifted), None, None)
    model = read_json(tmp_path / "steps" / "model.json")
    kept = pd.read_csv(tmp_path / "steps" / "cycles.csv").query("kept and axis == 'x'")
    assert np.abs(np.diff(kept["a0"].to_numpy())).max() < 70 / 6  # no big single step
    assert model["centre_spread"]["fraction"] > 0.3
    assert len(model["warnings"]) == 1 and "moves" in model["warnings"][0]


def test_centre_spread_is_per_trial_over_its_kept_cycles():
    rows = []
    for trial, centres in (("a", [0.0, 1.0, 50.0, 2.0]), ("b", [100.0, 101.0, 100.0])):
        for cycle, x in enumerate(centres, start=1):
            kept = not (trial == "a" and cycle == 3)
            for axis, a0 in (("x", x), ("y", 0.0)):
                rows.append({"trial": trial, "cycle": cycle, "axis": axis, "a0": a0, "kept": kept})
    spread = centre_spread(pd.DataFrame(rows), amplitude_mm=10.0)
    # a: cycle 3 (50 mm) is rejected, so a's centres are 0, 1, 2: drift 2, spread sqrt(2/3);
    # b: 100, 101, 100: drift 0, spread sqrt(2/9); the two trials are never pooled
    assert spread["trial"] == "a" and spread["drift_mm"] == pytest.approx(2.0)
    assert spread["spread_mm"] == pytest.approx(np.sqrt(2 / 3))
    assert spread["mm"] == pytest.approx(2.0) and spread["fraction"] == pytest.approx(0.2)
