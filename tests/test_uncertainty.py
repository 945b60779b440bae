"""Uncertainty from the cycles to the cable verdict: intervals, corners, the robust verdict."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from helpers import pelvis_table
from waistmodel.cables.stage import run_cables
from waistmodel.model.features import fit_model
from waistmodel.model.uncertainty import (
    QUANTITIES,
    bootstrap_intervals,
    kept_cycle_values,
    unit_seed,
)
from waistmodel.plan.compute import compute_plan, corner_plan
from waistmodel.plan.stage import check_plan_settings, run_plan
from waistmodel.settings import stage_settings

ROOT = Path(__file__).resolve().parents[1]
RATE_HZ = 100.0


def population_trial(seed: int, n_cycles: int = 12, mean_x=80.0, mean_y=100.0, sd=6.0):
    """A pelvis track whose cycles' amplitudes are drawn from a known population."""
    rng = np.random.default_rng(seed)
    amp_x = rng.normal(mean_x, sd, n_cycles)
    amp_y = rng.normal(mean_y, sd, n_cycles)
    period = 300
    parts = [np.zeros((150, 2)), np.linspace(0, 1, 40)[:, None] * [amp_x[0], 0.0]]
    for k in range(n_cycles + 1):
        theta = 2 * np.pi * np.arange(period if k < n_cycles else period // 3) / period
        a, b = (amp_x[k], amp_y[k]) if k < n_cycles else (amp_x[-1], amp_y[-1])
        parts.append(np.column_stack([a * np.cos(theta), b * np.sin(theta)]))
    xy = np.vstack(parts) + 0.2 * rng.standard_normal((sum(map(len, parts)), 2))
    return pelvis_table(xy, n_standing=150)


def test_intervals_cover_the_population_amplitude_as_a_95_percent_interval_should():
    covered = {"amplitude_x_mm": 0, "amplitude_y_mm": 0}
    trials = 80
    for seed in range(trials):
        cycles, _params = fit_model(population_trial(seed), RATE_HZ)
        result = bootstrap_intervals(kept_cycle_values(cycles), seed, n_resamples=1999)
        for key, truth in (("amplitude_x_mm", 80.0), ("amplitude_y_mm", 100.0)):
            lo, hi = result["ci95"][key]
            covered[key] += lo <= truth <= hi
    for key, hits in covered.items():
        # 80 draws of a 95 % interval: the count lies in 69-80 with probability > 0.999
        # (BCa on 12 cycles covers a little less than nominal, which the lower bound allows)
        assert 69 <= hits <= 80, (key, hits)


def test_x_and_y_are_resampled_together():
    rng = np.random.default_rng(3)
    x = rng.normal(80, 5, 14)
    values = pd.DataFrame(
        {
            "amplitude_x_mm": x,
            "amplitude_y_mm": x + 20.0,  # Y moves with X cycle by cycle
            "omega_hz": 0.25 + 0.0 * x,
            "centre_x_mm": 2 * x,
            "centre_y_mm": -x,
        }
    )
    ci = bootstrap_intervals(values, seed=11, n_resamples=999)["ci95"]
    # the same draws: Y's bounds are X's plus 20, the centre's twice X's, exactly (up to rounding)
    assert ci["amplitude_y_mm"] == pytest.approx([v + 20.0 for v in ci["amplitude_x_mm"]])
    assert ci["centre_x_mm"] == pytest.approx([2 * v for v in ci["amplitude_x_mm"]])
    assert ci["centre_y_mm"] == pytest.approx([-v for v in reversed(ci["amplitude_x_mm"])])


def test_intervals_are_deterministic_and_the_seed_follows_subject_and_session():
    cycles, _ = fit_model(population_trial(5), RATE_HZ)
    values = kept_cycle_values(cycles)
    one = bootstrap_intervals(values, unit_seed("S01", "pre"))
    two = bootstrap_intervals(values, unit_seed("S01", "pre"))
    assert json.dumps(one) == json.dumps(two)
    assert one["bootstrap"] == {
        "method": "BCa",
        "n_resamples": 9999,
        "seed": unit_seed("S01", "pre"),
        "confidence_level": 0.95,
    }
    assert unit_seed("S01", "pre") != unit_seed("S01", "post") != unit_seed("S02", "pre")
    assert set(one["ci95"]) == set(QUANTITIES)
    for key in QUANTITIES:
        lo, hi = one["ci95"][key]
        assert lo < values[key].mean() < hi


def test_too_few_cycles_give_no_interval_and_say_why():
    values = kept_cycle_values(fit_model(population_trial(1), RATE_HZ)[0]).iloc[:4]
    result = bootstrap_intervals(values, 1)
    assert result["ci95"] is None and "at least 5" in result["ci95_reason"]
    assert result["cycles_needed_2pct"]["x"] >= 1


def test_cycles_needed_for_two_percent_follow_the_formula():
    values = kept_cycle_values(fit_model(population_trial(2), RATE_HZ)[0])
    needed = bootstrap_intervals(values, 2, n_resamples=999)["cycles_needed_2pct"]
    x = values["amplitude_x_mm"]
    assert needed["x"] == int(np.ceil((1.96 * x.std(ddof=1) / (0.02 * x.mean())) ** 2))


def test_the_corner_plans_equal_plans_run_directly_at_those_amplitudes():
    settings = check_plan_settings(stage_settings("plan", {"grid_step": 0.05}))
    for ax, ay in ((72.0, 95.0), (84.0, 110.0)):
        corner = corner_plan(ax, ay, 1000.0, settings)
        direct = compute_plan(ax, ay, 1000.0, settings)
        assert corner["feasible"] and corner["optimum"] == direct["optimum"]
        assert corner["spline"] == direct["spline"]


@pytest.fixture(scope="module")
def plan_with_corners(tmp_path_factory):
    """A model whose intervals are wide, planned (corners included) on a coarse grid."""
    root = tmp_path_factory.mktemp("robust")
    model = {
        "subject": "R01",
        "amplitude_x_mm": 80.0,
        "amplitude_y_mm": 100.0,
        "leg_length_mm": 1000.0,
        "ci95": {"amplitude_x_mm": [70.0, 95.0], "amplitude_y_mm": [90.0, 115.0]},
    }
    (root / "model.json").write_text(json.dumps(model))
    settings = stage_settings("plan", {"grid_step": 0.05})
    run_plan(None, None, None, root / "model.json", root / "plan", settings)
    return root


def test_a_limit_only_a_corner_breaks_passes_the_mean_and_fails_the_robust_verdict(
    plan_with_corners, tmp_path
):
    root = plan_with_corners
    plan = json.loads((root / "plan" / "plan.json").read_text())
    assert len(plan["corners"]) == 4 and all(c["feasible"] for c in plan["corners"])
    settings = stage_settings("cables", {"control_rate_hz": 100.0})
    robot = ROOT / "config" / "robot.yaml"
    first = run_cables(root / "plan", robot, tmp_path / "a" / "cables.csv", settings)
    assert first["robust_verdict"]["verdict"] == "pass"
    mean_max = first["limits"]["cable_length_mm"]["observed_max"]
    corner_max = max(c["limits"]["cable_length_mm"]["observed_max"] for c in first["corners"])
    assert corner_max > mean_max + 1.0
    data = yaml.safe_load(robot.read_text())
    data["cable_length_mm"] = [data["cable_length_mm"][0], (mean_max + corner_max) / 2]
    tight = tmp_path / "robot.yaml"
    tight.write_text(yaml.safe_dump(data))
    second = run_cables(root / "plan", tight, tmp_path / "b" / "cables.csv", settings)
    robust = second["robust_verdict"]
    assert second["verdict"] == "pass" and robust["verdict"] == "fail"
    assert robust["corners_failed"] >= 1 and "length" in robust["reason"]
    worst = next(c for c in second["corners"] if c["verdict"] == "fail")
    assert robust["worst_corner"] == {"ax_mm": worst["ax_mm"], "ay_mm": worst["ay_mm"]}
    assert (tmp_path / "b" / "cables.csv").is_file()  # the mean's schedule is still written
