"""The quintic B-spline (§5): knots, the 13 conditions, an independent solve, the batched path."""

import numpy as np
import pytest
from scipy.interpolate import BSpline

from waistmodel.errors import InputError
from waistmodel.plan.bspline import (
    knot_vector,
    knots_valid,
    quintic_bspline,
    span_coefficients,
    via_times,
)
from waistmodel.waistpath import ReferencePath

POINTS = ReferencePath(78.0, 102.5, 1100.0, 40.0).feature_points
PAIRS = [(1.0, 1.0), (0.32, 0.8), (0.01, 0.5), (0.01, 1.49), (1.0, 1.49), (0.57, 0.63)]


def test_knot_vector_is_clamped_with_19_knots():
    knots = knot_vector(0.32, 0.8)
    assert knots.size == 19
    assert np.all(knots[:6] == 0) and np.all(knots[-6:] == 1)
    assert np.all(np.diff(knots[5:14]) > 0)
    np.testing.assert_allclose(knots[6:13], [0.04, 0.2, 0.375, 0.5, 0.625, 0.8, 0.96])


def test_invalid_knot_orders_are_detected_and_counted():
    ka, kb = np.meshgrid(np.arange(1, 101) / 100, 0.5 + np.arange(101) / 100, indexing="ij")
    valid = knots_valid(ka, kb)
    # kb = 1.5 puts A2 on the knot 0.375; ka = 1 with kb = 0.5 puts 0.125·ka on 0.25·kb
    assert (~valid).sum() == 100 + 1
    assert not valid[:, -1].any() and not valid[-1, 0]
    assert not knots_valid(0.0, 1.0) and not knots_valid(0.5, 1.6) and not knots_valid(1.2, 1.0)
    with pytest.raises(InputError, match="strictly increasing"):
        knot_vector(1.0, 0.5)
    with pytest.raises(InputError, match="kb"):
        knot_vector(0.5, 1.7)
    with pytest.raises(InputError, match="ka"):
        knot_vector(0.0, 1.0)


@pytest.mark.parametrize(("ka", "kb"), PAIRS)
def test_spline_passes_every_point_and_rests_at_both_ends(ka, kb):
    duration = 40.0
    spline = quintic_bspline(POINTS, ka, kb, duration)
    np.testing.assert_allclose(spline(duration * via_times(kb)), POINTS, atol=1e-9)
    for nu in (1, 2, 3):
        scale = np.abs(spline(np.linspace(0, duration, 801), nu)).max()
        np.testing.assert_allclose(spline([0.0, duration], nu), 0.0, atol=1e-9 * scale)


def collocation_solve(ka: float, kb: float) -> np.ndarray:
    """The control points by the paper's own construction (Eqs. 27–30): the 13×13 system of the
    basis at the 7 via times and its 1st–3rd derivatives at both ends, solved directly."""
    knots = knot_vector(ka, kb)
    basis = BSpline(knots, np.eye(13), 5)
    rows = [BSpline.design_matrix(via_times(kb), knots, 5).toarray()]
    rows += [np.stack([basis(end, nu=order) for order in (1, 2, 3)]) for end in (0.0, 1.0)]
    rhs = np.zeros((13, 3))
    rhs[:7] = POINTS
    return np.linalg.solve(np.vstack(rows), rhs)


@pytest.mark.parametrize(("ka", "kb"), PAIRS)
def test_spline_is_the_solution_of_the_papers_13_conditions(ka, kb):
    ours = quintic_bspline(POINTS, ka, kb, 1.0)
    control = collocation_solve(ka, kb)
    np.testing.assert_allclose(ours.c, control, rtol=0, atol=1e-9 * np.abs(control).max())


def test_physical_time_scales_the_derivatives():
    normal = quintic_bspline(POINTS, 0.4, 0.9, 1.0)
    physical = quintic_bspline(POINTS, 0.4, 0.9, 25.0)
    tau = np.linspace(0, 1, 101)
    for nu in range(4):
        np.testing.assert_allclose(physical(25.0 * tau, nu), normal(tau, nu) / 25.0**nu, atol=1e-9)


def test_constant_points_give_a_constant_spline():
    points = np.tile([3.0, -2.0, 5.0], (7, 1))
    spline = quintic_bspline(points, 0.6, 1.2, 10.0)
    np.testing.assert_allclose(spline.c, points[:1].repeat(13, axis=0), atol=1e-12)


def test_batched_span_polynomials_equal_the_scipy_spline():
    rng = np.random.default_rng(7)
    ka = np.r_[[p[0] for p in PAIRS], rng.uniform(0.01, 1.0, 30)]
    kb = np.r_[[p[1] for p in PAIRS], rng.uniform(0.5, 1.49, 30)]
    breaks, coefficients = span_coefficients(POINTS, ka, kb)
    assert breaks.shape == (ka.size, 9) and coefficients.shape == (ka.size, 8, 6, 3)
    for i in range(ka.size):
        spline = quintic_bspline(POINTS, ka[i], kb[i], 1.0)
        np.testing.assert_allclose(breaks[i, 1:-1], knot_vector(ka[i], kb[i])[6:13])
        for nu in range(4):
            scale = np.abs(spline(np.linspace(0, 1, 401), nu)).max()
            for span in range(8):
                u = np.linspace(0, breaks[i, span + 1] - breaks[i, span], 5)
                poly = np.polynomial.polynomial.polyder(coefficients[i, span], nu)
                ours = np.polynomial.polynomial.polyval(u, poly).T
                np.testing.assert_allclose(
                    ours, spline(breaks[i, span] + u, nu), rtol=0, atol=1e-7 * scale
                )


def test_batched_path_refuses_invalid_pairs():
    with pytest.raises(InputError, match="valid"):
        span_coefficients(POINTS, [0.5, 1.0], [1.0, 0.5])


def test_spline_evaluates_like_scipys_bspline_rebuilt_from_its_record():
    spline = quintic_bspline(POINTS, 0.32, 0.8, 40.0)
    rebuilt = BSpline(np.array(spline.t.tolist()), np.array(spline.c.tolist()), 5)
    t = np.linspace(0, 40, 57)
    np.testing.assert_array_equal(rebuilt(t), spline(t))
    with pytest.raises(InputError, match="points_mm"):
        quintic_bspline(POINTS[:6], 0.32, 0.8, 40.0)
    with pytest.raises(InputError, match="duration_s"):
        quintic_bspline(POINTS, 0.32, 0.8, -1.0)
