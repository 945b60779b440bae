"""Point-to-point planning: quintic segments (rest, reference) and cycloids through A1…A7."""

import numpy as np
import pytest

from waistmodel.errors import InputError
from waistmodel.plan.p2p import (
    cycloid_p2p,
    cycloid_plan,
    quintic_coefficients,
    quintic_p2p,
    quintic_plan,
    reference_states,
)
from waistmodel.waistpath import ReferencePath

REF = ReferencePath(78.0, 102.5, 1100.0, 40.0, 1.0)
EPS = 1e-9


def _poly(coefficients, u, nu):
    c = np.polynomial.polynomial.polyder(coefficients, nu) if nu else coefficients
    return np.polynomial.polynomial.polyval(u, c)


@pytest.mark.parametrize("seed", range(5))
def test_quintic_coefficients_meet_all_six_boundary_conditions(seed):
    rng = np.random.default_rng(seed)
    q0, q1, v0, v1, a0, a1 = rng.normal(size=6) * [50, 50, 5, 5, 1, 1]
    duration = rng.uniform(0.5, 10.0)
    c = quintic_coefficients(q0, q1, duration, v0, v1, a0, a1)
    assert [_poly(c, 0.0, nu) for nu in range(3)] == pytest.approx([q0, v0, a0])
    assert [_poly(c, duration, nu) for nu in range(3)] == pytest.approx([q1, v1, a1])


def _sides(plan, times, nu):
    """Values just left and right of each interior via time."""
    inner = times[1:-1]
    return np.asarray(plan(inner - EPS, nu)), np.asarray(plan(inner + EPS, nu))


def test_rest_quintic_passes_every_point_at_rest():
    plan = quintic_plan(REF, "rest")
    times = REF.via_times_s
    np.testing.assert_allclose(plan(times), REF.feature_points, atol=1e-9)
    for nu in (1, 2):
        np.testing.assert_allclose(plan(times, nu), 0.0, atol=1e-9)
        left, right = _sides(plan, times, nu)
        np.testing.assert_allclose(left, 0.0, atol=1e-6)
        np.testing.assert_allclose(right, 0.0, atol=1e-6)
    # rest-to-rest quintic: jerk 60·Δq/Δt³ at the start of the first segment
    start_jerk = plan([0.0], 3)[0]
    np.testing.assert_allclose(start_jerk, 60 * REF.feature_points[1] / times[1] ** 3)


def test_reference_quintic_takes_the_path_derivatives():
    plan = quintic_plan(REF, "reference")
    times = REF.via_times_s
    np.testing.assert_allclose(plan(times), REF.feature_points, atol=1e-9)
    velocities, accelerations = reference_states(REF)
    # smooth interior points (A3, A4, A5): the path's own v and a; both ends: rest
    for k in (2, 3, 4):
        for nu in (1, 2):
            np.testing.assert_allclose(plan(times[k], nu), REF.evaluate(times[k], nu)[0], atol=1e-9)
    np.testing.assert_allclose(plan(times[[0, -1]], 1), 0.0, atol=1e-12)
    # the corners: the mean of the one-sided values, continuous across the via point
    corner = 0.5 * (REF.evaluate(times[1], 1, "left") + REF.evaluate(times[1], 1, "right"))[0]
    np.testing.assert_allclose(velocities[1], corner)
    for nu, state in ((1, velocities), (2, accelerations)):
        left, right = _sides(plan, times, nu)
        np.testing.assert_allclose(left, state[1:-1], atol=1e-5)
        np.testing.assert_allclose(right, state[1:-1], atol=1e-5)


def test_cycloid_is_rest_to_rest_with_the_known_jerk():
    plan = cycloid_plan(REF)
    times, points = REF.via_times_s, REF.feature_points
    np.testing.assert_allclose(plan(times), points, atol=1e-9)
    for nu in (1, 2):
        np.testing.assert_allclose(plan(times, nu), 0.0, atol=1e-9)
    rise, span = points[1:] - points[:-1], np.diff(times)[:, None]
    np.testing.assert_allclose(plan(times[:-1], 3), 4 * np.pi**2 * rise / span**3, atol=1e-12)
    mid = plan(0.5 * (times[:-1] + times[1:]))
    np.testing.assert_allclose(mid, 0.5 * (points[:-1] + points[1:]), atol=1e-9)


def test_cycloid_derivatives_match_finite_differences():
    plan = cycloid_p2p([0.0, 2.0, 5.0], [[0.0], [3.0], [-1.0]])
    t, h = np.linspace(0.1, 4.9, 41), 1e-5
    for nu in (1, 2, 3):
        numeric = (plan(t + h, nu - 1) - plan(t - h, nu - 1)) / (2 * h)
        np.testing.assert_allclose(plan(t, nu), numeric, rtol=1e-5, atol=1e-5)


def test_bad_via_points_and_modes_are_refused():
    with pytest.raises(InputError, match="strictly increasing"):
        quintic_p2p([0.0, 2.0, 1.0], np.zeros((3, 3)))
    with pytest.raises(InputError, match="points_mm"):
        quintic_p2p([0.0, 1.0, 2.0], np.zeros((2, 3)))
    with pytest.raises(InputError, match="velocities_mm_s"):
        quintic_p2p([0.0, 1.0], np.zeros((2, 3)), velocities_mm_s=np.zeros((3, 3)))
    with pytest.raises(InputError, match="mode"):
        quintic_plan(REF, "smooth")
    with pytest.raises(InputError, match="t_s"):
        cycloid_plan(REF)([50.0])
    with pytest.raises(InputError, match="duration_s"):
        quintic_coefficients(0.0, 1.0, 0.0)
