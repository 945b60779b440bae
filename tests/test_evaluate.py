"""Evaluation factors: α, h, δ; the exact j_max against dense sampling; grid against single."""

import numpy as np
import pytest

from waistmodel.errors import InputError
from waistmodel.plan.bspline import quintic_bspline, span_coefficients
from waistmodel.plan.evaluate import (
    grid_factors,
    hip_ankle_distance,
    jerk_max,
    knee_angle,
    max_norm_quadratic,
    spline_factors,
    tilt_angle,
)
from waistmodel.waistpath import ReferencePath

LEG = 1100.0
POINTS = ReferencePath(78.0, 102.5, LEG, 40.0).feature_points
PAIRS = [(1.0, 1.0), (0.32, 0.8), (0.05, 0.55), (0.9, 1.3), (0.2, 1.45)]


def test_angle_and_distance_on_the_leg_sphere():
    theta = np.linspace(0.0, 0.5, 11)
    on_sphere = np.column_stack([LEG * np.sin(theta), 0 * theta, LEG * np.cos(theta) - LEG])
    np.testing.assert_allclose(tilt_angle(on_sphere, LEG), theta, atol=1e-12)
    np.testing.assert_allclose(hip_ankle_distance(on_sphere, LEG), LEG)
    assert hip_ankle_distance(np.array([0.0, 0.0, -100.0]), LEG) == pytest.approx(1000.0)


def test_knee_angle_by_the_law_of_cosines():
    thigh, shank = 450.0, 500.0
    delta = np.linspace(0.3, np.pi, 9)
    h = np.sqrt(thigh**2 + shank**2 - 2 * thigh * shank * np.cos(delta))
    np.testing.assert_allclose(knee_angle(h, thigh, shank), delta, atol=1e-7)
    assert knee_angle(2000.0, thigh, shank) == pytest.approx(np.pi)  # beyond reach: straight
    with pytest.raises(InputError, match="thigh_mm"):
        knee_angle(900.0, 0.0, 500.0)


def _sampled_norm_max(c0, c1, c2, width, n=200001):
    u = np.linspace(0, width, n)[:, None]
    return np.linalg.norm(c0 + c1 * u + c2 * u**2, axis=1).max()


@pytest.mark.parametrize("seed", range(40))
def test_max_norm_quadratic_is_at_least_any_sample_and_matches_dense_sampling(seed):
    rng = np.random.default_rng(seed)
    c0, c1, c2 = rng.normal(size=(3, 3)) * rng.choice([0.0, 1.0, 10.0], size=(3, 1))
    width = rng.uniform(0.0, 3.0)
    exact, u_at = max_norm_quadratic(c0, c1, c2, np.array(width))
    sampled = _sampled_norm_max(c0, c1, c2, width)
    assert exact >= sampled - 1e-12 * max(1.0, sampled)
    assert exact == pytest.approx(sampled, rel=1e-9, abs=1e-12)
    assert 0.0 <= u_at <= width
    assert np.linalg.norm(c0 + c1 * u_at + c2 * u_at**2) == pytest.approx(exact)


def test_max_norm_quadratic_finds_an_interior_maximum():
    # |(1 + u − u², 0)| on [0, 1] peaks at u = 1/2 with 1.25; the ends give 1
    value, u_at = max_norm_quadratic(
        np.array([1.0, 0.0]), np.array([1.0, 0.0]), np.array([-1.0, 0.0]), np.array(1.0)
    )
    assert float(value) == pytest.approx(1.25) and float(u_at) == pytest.approx(0.5)


@pytest.mark.parametrize(("ka", "kb"), PAIRS)
def test_exact_jerk_max_agrees_with_dense_sampling(ka, kb):
    spline = quintic_bspline(POINTS, ka, kb, 40.0)
    j_max, t_at = jerk_max(spline)
    t = np.linspace(0, 40, 400001)
    sampled = np.linalg.norm(spline(t, 3), axis=1).max()
    assert j_max >= sampled * (1 - 1e-12)
    assert j_max == pytest.approx(sampled, rel=1e-6)
    assert np.linalg.norm(spline([t_at], 3)) == pytest.approx(j_max, rel=1e-12)


@pytest.mark.parametrize(("ka", "kb"), PAIRS[:3])
def test_spline_factors_agree_with_dense_sampling(ka, kb):
    spline = quintic_bspline(POINTS, ka, kb, 40.0)
    f = spline_factors(spline, LEG)
    t = np.linspace(0, 40, 200001)
    p = spline(t)
    h = hip_ankle_distance(p, LEG)
    assert f["alpha_max"] == pytest.approx(tilt_angle(p, LEG).max(), rel=1e-9)
    assert f["h_min"] == pytest.approx(h.min(), rel=1e-11)
    assert f["h_max"] == pytest.approx(h.max(), rel=1e-11)
    assert f["speed_max_mm_s"] == pytest.approx(np.linalg.norm(spline(t, 1), axis=1).max(), 1e-9)
    assert f["accel_max_mm_s2"] == pytest.approx(np.linalg.norm(spline(t, 2), axis=1).max(), 1e-9)
    assert f["knee_angle_min"] == pytest.approx(knee_angle(h.min(), LEG / 2, LEG / 2), rel=1e-9)


def test_grid_factors_agree_with_the_single_spline_factors():
    ka = np.array([p[0] for p in PAIRS])
    kb = np.array([p[1] for p in PAIRS])
    breaks, coefficients = span_coefficients(POINTS, ka, kb)
    grid = grid_factors(breaks, coefficients, 40.0, LEG, motion_limits=True)
    for i, (a, b) in enumerate(PAIRS):
        single = spline_factors(quintic_bspline(POINTS, a, b, 40.0), LEG)
        for key, values in grid.items():
            assert values[i] == pytest.approx(single[key], rel=1e-7), (key, a, b)


def test_bad_arguments_are_refused():
    with pytest.raises(InputError, match="leg_length_mm"):
        tilt_angle(POINTS, -5.0)
    with pytest.raises(InputError, match="width"):
        max_norm_quadratic(np.ones(3), np.ones(3), np.ones(3), np.array(-1.0))
    with pytest.raises(InputError, match="quintic"):
        jerk_max("not a spline")
    with pytest.raises(InputError, match="thigh_fraction"):
        spline_factors(quintic_bspline(POINTS, 1.0, 1.0, 40.0), LEG, thigh_fraction=1.0)


def test_a_maximum_reached_twice_is_reported_at_its_earliest_time():
    """The uniform spline of a symmetric path has the same jerk at t and T − t: the time given is
    the earlier one, whatever the rounding of the two spans."""
    spline = quintic_bspline(ReferencePath(78.0, 102.5, 1100.0, 40.0).feature_points, 1, 1, 40)
    j_max, t_s = jerk_max(spline)
    mirrored = float(np.linalg.norm(spline(40.0 - t_s, 3)))
    assert t_s < 20.0 and mirrored == pytest.approx(j_max, rel=1e-9)
