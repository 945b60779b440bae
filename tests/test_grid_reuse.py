"""Work shared between grids: the (ka, kb) part of the splines is built once per process, the
half-span shortcut and row subsets give exactly the full evaluation's numbers, and a corner's
optimum found from the candidates of smallest j_max is the grid optimum of the whole table."""

import numpy as np
import pytest

from waistmodel.errors import InputError
from waistmodel.plan.bspline import SplineGrid, knots_valid, span_coefficients, spline_grid
from waistmodel.plan.compute import corner_plan
from waistmodel.plan.evaluate import GridFactors, grid_factors
from waistmodel.plan.optimize import (
    Constraints,
    best_grid_pair,
    factor_grid,
    grid_axes,
    grid_optimum,
)
from waistmodel.settings import stage_settings
from waistmodel.waistpath import ReferencePath

LEG = 1100.0
POINTS = ReferencePath(78.0, 102.5, LEG, 40.0).feature_points
SKEWED = POINTS + np.array(
    [[0, 0, 0], [0, 0, 0], [5.0, 0, 0], [0, 3.0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]]
)
KA, KB = (g.ravel() for g in np.meshgrid(*grid_axes(0.02), indexing="ij"))


def _same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and np.array_equal(a, b, equal_nan=True)


def test_the_grid_part_is_built_once_and_read_only():
    grid = spline_grid(KA, KB)
    assert spline_grid(KA.copy(), KB.copy()) is grid
    assert spline_grid(KA[:-1], KB[:-1]) is not grid
    fresh = SplineGrid(np.ascontiguousarray(KA), np.ascontiguousarray(KB))
    assert _same(grid.valid, knots_valid(KA, KB))
    assert _same(grid.matrix, fresh.matrix) and _same(grid.breaks, fresh.breaks)
    with pytest.raises(ValueError, match="read-only"):
        grid.matrix[0, 0, 0] = 1.0
    valid = grid.valid
    for points in (POINTS, SKEWED):
        cached = span_coefficients(points, KA[valid], KB[valid])
        built = fresh.span_coefficients(points)
        assert all(_same(a, b) for a, b in zip(cached, built, strict=True))


def test_the_first_spans_are_those_of_the_whole_spline_bit_for_bit():
    grid = spline_grid(KA, KB)
    breaks, coefficients = grid.span_coefficients(SKEWED, 8)
    for spans in (1, 4, 7):
        head_breaks, head = grid.span_coefficients(SKEWED, spans)
        assert _same(head_breaks, breaks[:, : spans + 1]) and _same(head, coefficients[:, :spans])
    with pytest.raises(InputError, match="spans"):
        grid.span_coefficients(SKEWED, 9)
    with pytest.raises(InputError, match="points_mm"):
        grid.span_coefficients(SKEWED[:6])


@pytest.mark.parametrize("points", [POINTS, SKEWED], ids=["symmetric", "skewed"])
def test_factors_of_some_rows_equal_the_full_evaluation_bit_for_bit(points):
    grid = spline_grid(KA, KB)
    factors = GridFactors(*grid.span_coefficients(points), 40.0, LEG, motion_limits=True)
    full = factors.constraint_factors()
    assert _same(factors.j_max, grid_factors(*grid.span_coefficients(points), 40.0, LEG)["j_max"])
    rng = np.random.default_rng(4)
    for count in (1, 2, 3, 64, 97):  # the samples' matrix product of a few rows, or of many
        rows = rng.choice(factors.j_max.size, count, replace=False)
        for key, values in factors.constraint_factors(rows).items():
            assert _same(values, full[key][rows]), (key, count)


def _constraints_cases(points):
    """Plain bounds, motion limits, and an h bound that every pair of smallest j_max misses."""
    table = factor_grid(points, LEG, 40.0, KA, KB)
    valid = table["valid"]
    j_max, h_min = table["j_max"][valid], table["h_min"][valid]
    candidates = np.argsort(j_max, kind="stable")[:64]
    missed = h_min[candidates].max()
    cases = [
        Constraints(850.0, 1250.0, np.pi / 8),
        Constraints(850.0, 1250.0, 0.094),
        Constraints(850.0, 1250.0, np.pi / 8, max_speed_mm_s=32.0, max_accel_mm_s2=9.0),
        Constraints(0.5 * (missed + h_min.max()), 1250.0, np.pi / 8),  # beyond the candidates
        Constraints(h_min.max() + 1.0, 1250.0, np.pi / 8),  # infeasible
        Constraints(850.0, 1250.0, 0.01),  # infeasible
    ]
    return cases


@pytest.mark.parametrize("points", [POINTS, SKEWED], ids=["symmetric", "skewed"])
def test_best_grid_pair_is_the_grid_optimum_of_the_whole_table(points):
    for constraints in _constraints_cases(points):
        table = factor_grid(points, LEG, 40.0, KA, KB, constraints.motion_limits)
        try:
            best = grid_optimum(table, constraints)
        except InputError as exc:
            with pytest.raises(InputError) as ours:
                best_grid_pair(points, LEG, 40.0, KA, KB, constraints)
            assert str(ours.value) == str(exc)
            continue
        found = best_grid_pair(points, LEG, 40.0, KA, KB, constraints)
        assert found == (float(best["ka"]), float(best["kb"])), constraints


def test_a_corner_plan_takes_the_grid_optimum():
    settings = stage_settings(
        "plan",
        {"h_lo_mm": 850.0, "h_hi_mm": 1250.0, "alpha_max_rad": np.pi / 8, "grid_step": 0.02},
    )
    for ax, ay in ((70.0, 95.0), (85.0, 110.0)):
        corner = corner_plan(ax, ay, LEG, settings)
        reference = ReferencePath(ax, ay, LEG, settings["duration_s"], settings["kt"])
        table = factor_grid(reference.feature_points, LEG, reference.duration_s, KA, KB)
        best = grid_optimum(table, Constraints(850.0, 1250.0, np.pi / 8))
        assert (corner["optimum"]["ka"], corner["optimum"]["kb"]) == (best["ka"], best["kb"])
        assert corner["feasible"] and corner["spline"]["degree"] == 5
    infeasible = corner_plan(70.0, 95.0, LEG, {**settings, "alpha_max_rad": 0.01})
    assert not infeasible["feasible"] and "alpha_max" in infeasible["reason"]
