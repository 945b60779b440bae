"""The constrained optimum (Eq. 37), the paper's numbers, the plan stage's files and errors."""

import json

import numpy as np
import pandas as pd
import pytest
from scipy.interpolate import BSpline

from waistmodel.cli import main
from waistmodel.errors import InputError
from waistmodel.outputs import read_parquet
from waistmodel.paper.rerun import paper_case
from waistmodel.plan.bspline import quintic_bspline, span_coefficients
from waistmodel.plan.evaluate import grid_factors, spline_factors
from waistmodel.plan.optimize import (
    GRID_COLUMNS,
    Constraints,
    factor_grid,
    grid_axes,
    grid_optimum,
)
from waistmodel.plan.planfile import trajectory_table
from waistmodel.plan.stage import run_plan
from waistmodel.settings import stage_settings
from waistmodel.waistpath import ReferencePath

PAPER = {"ax_mm": 78.0, "ay_mm": 102.5, "leg_length_mm": 1100.0}
PAPER_SETTINGS = stage_settings(
    "plan",
    {
        "duration_s": 40.0,
        "kt": 1.0,
        "h_lo_mm": 850.0,
        "h_hi_mm": 1250.0,
        "alpha_max_rad": np.pi / 8,
        "grid_step": 0.01,
    },
)
COARSE = {**PAPER_SETTINGS, "grid_step": 0.05}


@pytest.fixture(scope="module")
def paper_plan(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan")
    result = run_plan(**PAPER, model_path=None, out_dir=out, settings=PAPER_SETTINGS)
    return result, out


def test_paper_optimum_and_factors(paper_plan):
    result, _out = paper_plan
    optimum, uniform = result["optimum"], result["uniform"]
    assert (optimum["ka"], optimum["kb"]) == (0.32, 0.8)
    assert optimum["j_max"] == pytest.approx(3.1929, rel=1e-3)
    assert uniform["alpha_max"] == pytest.approx(0.096, abs=1e-3)
    assert optimum["alpha_max"] == pytest.approx(0.094, abs=1e-3)
    assert uniform["j_max"] > optimum["j_max"]
    for record in (optimum, uniform):
        assert {"ka", "kb", "j_max", "alpha_max", "h_min", "h_max"} <= set(record)


def test_paper_case_rows_carry_our_numbers(paper_plan):
    rows = {row["quantity"]: row for row in paper_case()}
    assert rows["optimum ka (Eq. 37)"]["ours"] == paper_plan[0]["optimum"]["ka"]
    for row in rows.values():
        assert set(row) == {"quantity", "paper", "ours", "deviation", "unit", "note"}
        assert row["deviation"] == pytest.approx(row["ours"] - row["paper"])
    assert abs(rows["optimum j_max"]["deviation"]) < 1e-3 * 3.1929


def test_grid_optimum_is_the_best_feasible_grid_point(paper_plan):
    _result, out = paper_plan
    grid, _meta = read_parquet(out / "grid.parquet")
    assert len(grid) == 100 * 101
    assert (~grid["valid"]).sum() == 101  # kb = 1.5 and (ka, kb) = (1, 0.5)
    assert grid.loc[~grid["valid"], ["j_max", "alpha_max"]].isna().all().all()
    feasible = grid[grid["feasible"]]
    best = feasible.loc[feasible["j_max"].idxmin()]
    assert (best["ka"], best["kb"]) == (0.32, 0.8)
    # the grid's fast factors are those of the scipy spline at that point
    single = spline_factors(quintic_bspline(_points(), 0.32, 0.8, 40.0), 1100.0)
    for key in ("j_max", "alpha_max", "h_min", "h_max"):
        assert best[key] == pytest.approx(single[key], rel=1e-7)


def test_refinement_stays_within_one_step_and_does_not_lose(paper_plan):
    result, _out = paper_plan
    refined, optimum = result["refined"], result["optimum"]
    assert refined["j_max"] <= optimum["j_max"]
    assert abs(refined["ka"] - optimum["ka"]) <= 0.01 + 1e-12
    assert abs(refined["kb"] - optimum["kb"]) <= 0.01 + 1e-12
    assert refined["feasible"]


def test_plan_files_follow_the_contract(paper_plan):
    result, out = paper_plan
    plan = json.loads((out / "plan.json").read_text())
    assert plan["duration_s"] == 40.0 and "provenance" in plan
    spline = plan["spline"]
    assert spline["degree"] == 5 and len(spline["knots_s"]) == 19
    assert np.array(spline["coefficients_mm"]).shape == (13, 3)
    rebuilt = BSpline(np.array(spline["knots_s"]), np.array(spline["coefficients_mm"]), 5)
    trajectory, meta = read_parquet(out / "trajectory.parquet")
    assert list(trajectory.columns[:4]) == ["t_s", "x_mm", "y_mm", "z_mm"]
    assert len(trajectory) == 4001 and trajectory["t_s"].iloc[-1] == 40.0
    np.testing.assert_allclose(np.diff(trajectory["t_s"]), 0.01, atol=1e-9)
    t = trajectory["t_s"].to_numpy()
    for nu, names in enumerate(
        [
            ("x_mm", "y_mm", "z_mm"),
            ("vx_mm_s", "vy_mm_s", "vz_mm_s"),
            ("ax_mm_s2", "ay_mm_s2", "az_mm_s2"),
            ("jx_mm_s3", "jy_mm_s3", "jz_mm_s3"),
        ]
    ):
        np.testing.assert_allclose(trajectory[list(names)].to_numpy(), rebuilt(t, nu), atol=1e-9)
    assert meta["ka"] == 0.32
    # the B-spline passes A1…A7, the p2p methods too; only the B-splines start and end jerk-free
    for name, method in plan["methods"].items():
        assert method["passes_feature_points"], name
    assert plan["methods"]["bspline_optimum"]["jerk_start_mm_s3"] < 1e-9
    assert plan["methods"]["cycloid"]["jerk_start_mm_s3"] > 1.0
    assert "quintic rest" in result["text"] and "cycloid" in result["text"]


def _points():
    return ReferencePath(78.0, 102.5, 1100.0, 40.0).feature_points


def test_grid_axes_and_factor_grid_counts():
    ka, kb = grid_axes(0.25)
    assert ka.tolist() == [0.25, 0.5, 0.75, 1.0] and kb.tolist() == [0.5, 0.75, 1.0, 1.25, 1.5]
    grid = factor_grid(_points(), 1100.0, 40.0, *np.meshgrid(ka, kb, indexing="ij"))
    assert tuple(grid) == GRID_COLUMNS and all(v.shape == (20,) for v in grid.values())
    assert (~grid["valid"]).sum() == 5  # kb = 1.5 (4) and (1, 0.5)
    with pytest.raises(InputError, match="grid_step"):
        grid_axes(0.0)


def test_half_span_shortcut_equals_the_full_evaluation_and_is_skipped_when_asymmetric():
    ka, kb = np.array([0.32, 0.07, 0.9, 0.5]), np.array([0.8, 1.3, 0.55, 1.45])
    points = _points()
    full = grid_factors(*span_coefficients(points, ka, kb), 40.0, 1100.0, motion_limits=True)
    grid = factor_grid(points, 1100.0, 40.0, ka, kb, motion_limits=True)
    for key, values in full.items():
        np.testing.assert_allclose(grid[key], values, rtol=1e-9)
    skewed = points + np.array(
        [[0, 0, 0], [0, 0, 0], [5.0, 0, 0], [0, 3.0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]]
    )
    grid = factor_grid(skewed, 1100.0, 40.0, ka, kb)
    for i in range(ka.size):
        single = spline_factors(quintic_bspline(skewed, ka[i], kb[i], 40.0), 1100.0)
        for key in ("j_max", "alpha_max", "h_min", "h_max"):
            assert grid[key][i] == pytest.approx(single[key], rel=1e-7)


def test_unsatisfiable_constraints_name_the_binding_one():
    settings = {**COARSE, "alpha_max_rad": 0.05}
    with pytest.raises(InputError, match=r"alpha_max <= bound.*best any valid .* is 0\.09") as err:
        run_plan(**PAPER, model_path=None, out_dir=None, settings=settings)
    assert "--alpha-max" in str(err.value)
    # h_max >= H at A1 for every (ka, kb): a bound below H cannot be met
    with pytest.raises(InputError, match=r"h_max <= h_hi.*reaches .* 1100"):
        run_plan(
            **PAPER,
            model_path=None,
            out_dir=None,
            settings={**COARSE, "h_lo_mm": 800.0, "h_hi_mm": 1099.0},
        )


def test_motion_limits_constrain_the_optimum():
    free = run_plan(**PAPER, model_path=None, out_dir=None, settings=COARSE)
    limit = free["optimum"]["speed_max_mm_s"] * 0.995
    bounded = run_plan(
        **PAPER, model_path=None, out_dir=None, settings={**COARSE, "max_speed_mm_s": limit}
    )
    assert bounded["optimum"]["speed_max_mm_s"] <= limit
    assert bounded["optimum"]["j_max"] >= free["optimum"]["j_max"]
    with pytest.raises(InputError, match="peak speed"):
        run_plan(**PAPER, model_path=None, out_dir=None, settings={**COARSE, "max_speed_mm_s": 1.0})


def test_infeasible_grid_optimum_is_refused_by_grid_optimum():
    columns = {
        "ka": np.array([0.5, 0.6]),
        "kb": np.array([1.0, 1.1]),
        "valid": np.array([True, True]),
        "j_max": np.array([3.0, 2.0]),
        "alpha_max": np.array([0.2, 0.3]),
        "h_min": np.array([1090.0, 1090.0]),
        "h_max": np.array([1100.0, 1100.0]),
    }
    for grid in (columns, pd.DataFrame(columns)):  # a dict of columns or a DataFrame
        with pytest.raises(InputError, match="alpha_max"):
            grid_optimum(grid, Constraints(850.0, 1250.0, 0.1))
        best = grid_optimum(grid, Constraints(850.0, 1250.0, 0.25))
        assert best == {k: v[0] for k, v in columns.items()} and list(best) == list(columns)


def test_model_file_gives_the_inputs_and_arguments_override(tmp_path):
    model = tmp_path / "model.json"
    model.write_text(
        json.dumps(
            {
                "subject": "S01",
                "amplitude_x_mm": 60.0,
                "amplitude_y_mm": 80.0,
                "leg_length_mm": 950.0,
            }
        )
    )
    out = tmp_path / "plan"
    result = run_plan(None, None, None, model, out, COARSE)
    assert result["subject"] == "S01" and result["inputs"]["ax_mm"] == 60.0
    plan = json.loads((out / "plan.json").read_text())
    assert plan["provenance"]["inputs"]["model"]["sha256"]
    override = run_plan(70.0, None, None, model, None, COARSE)
    assert override["inputs"]["ax_mm"] == 70.0 and override["inputs"]["ay_mm"] == 80.0


@pytest.mark.parametrize(
    ("args", "settings", "match"),
    [
        ((None, 102.5, 1100.0), {}, "ax_mm.*--ax"),
        ((78.0, -1.0, 1100.0), {}, "ay_mm"),
        ((78.0, 102.5, 0.0), {}, "leg_length_mm"),
        ((78.0, 102.5, 1100.0), {"duration_s": 0.0}, "duration_s"),
        ((78.0, 102.5, 1100.0), {"h_lo_mm": 1300.0}, "h_lo_mm"),
        ((78.0, 102.5, 1100.0), {"kt": 5.0}, "kt"),
        ((78.0, 102.5, 1100.0), {"quintic_mode": "smooth"}, "quintic_mode"),
    ],
)
def test_bad_inputs_are_refused(args, settings, match, tmp_path):
    with pytest.raises(InputError, match=match):
        run_plan(*args, model_path=None, out_dir=tmp_path / "out", settings={**COARSE, **settings})
    assert not (tmp_path / "out" / "plan.json").exists()


def test_missing_model_file_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="not found"):
        run_plan(None, None, None, tmp_path / "none.json", None, COARSE)


def test_cli_prints_json_and_fails_cleanly(capsys):
    common = ["plan", "--ax", "78", "--ay", "102.5", "--leg-length", "1100", "--duration", "40"]
    assert main([*common, "--settings", '{"grid_step": 0.1}', "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert {"optimum", "uniform"} <= set(printed) and "text" not in printed
    assert main([*common, "--alpha-max", "0.01", "--settings", '{"grid_step": 0.1}']) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "alpha_max" in err


def test_reference_mode_appears_in_the_comparison():
    result = run_plan(
        **PAPER, model_path=None, out_dir=None, settings={**COARSE, "quintic_mode": "reference"}
    )
    assert result["methods"]["quintic_reference"]["passes_feature_points"]


def test_trajectory_includes_both_ends_when_the_duration_is_off_the_100_hz_grid():
    spline = quintic_bspline(_points(), 0.32, 0.8, 10.005)
    table = trajectory_table(spline, 10.005)
    t = table["t_s"]
    assert t[0] == 0.0 and t[-1] == 10.005 and t.size == 1002
    np.testing.assert_allclose(np.diff(t)[:-1], 0.01, atol=1e-12)
    jerk = np.column_stack([table[f"j{axis}_mm_s3"] for axis in "xyz"])
    np.testing.assert_allclose(jerk[[0, -1]], 0.0, atol=1e-9)
