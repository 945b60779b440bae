"""The scipy replicas (waistmodel.plan.splines) give scipy's results bit for bit, and the plan and
cable stages run without importing scipy.interpolate or scipy.optimize."""

import itertools
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy import interpolate, optimize

from waistmodel.plan.bspline import knot_vector, quintic_bspline, via_times
from waistmodel.plan.path import ReferencePath
from waistmodel.plan.planfile import plan_spline, spline_record
from waistmodel.plan.splines import BSpline, PPoly, minimize_bounded

POINTS = ReferencePath(78.0, 102.5, 1100.0, 40.0).feature_points


def _same(a, b) -> bool:
    """Equal bits: same shape, same values, NaN where NaN, and the same signs of zero."""
    a, b = np.asarray(a), np.asarray(b)
    return (
        a.shape == b.shape
        and a.dtype == b.dtype
        and np.array_equal(a, b, equal_nan=True)
        and np.array_equal(np.signbit(a), np.signbit(b))
    )


def _knot_vectors(rng):
    """Clamped, unclamped, with repeated interior knots and with plateaus, degrees 0…5."""
    for k in range(6):
        for kind in ("clamped", "open", "repeated", "integer"):
            count = int(rng.integers(1, 8))
            inner = np.sort(rng.uniform(0.0, 10.0, count))
            if kind == "repeated":
                inner = np.sort(np.r_[inner, inner[: max(1, count // 2)]])
            if kind == "integer":
                inner = np.round(inner)
            if kind == "open":
                t = np.sort(np.r_[rng.uniform(-2.0, 0.0, k + 1), inner, rng.uniform(10, 12, k + 1)])
            else:
                t = np.r_[[0.0] * (k + 1), inner, [10.0] * (k + 1)]
            yield k, t


def _points(t, rng):
    """Random points inside and outside, every knot, both ends, NaN and ±inf."""
    return np.r_[rng.uniform(t[0] - 1.0, t[-1] + 1.0, 60), t, t[0], t[-1], np.nan, np.inf, -np.inf]


def test_bspline_values_and_derivatives_equal_scipy_bit_for_bit():
    rng = np.random.default_rng(11)
    checked = 0
    for k, t in _knot_vectors(rng):
        n = t.size - k - 1
        for shape in ((n,), (n, 3), (n, 2, 2)):
            c = rng.normal(size=shape) * 10.0
            try:
                theirs = interpolate.BSpline(t, c, k)
            except ValueError:
                with pytest.raises(ValueError):
                    BSpline(t, c, k)
                continue
            ours = BSpline(t, c, k)
            x = _points(t, rng)
            for nu in range(k + 3):
                with np.errstate(invalid="ignore", over="ignore"):
                    assert _same(ours(x, nu), theirs(x, nu)), (k, t, nu)
                    assert _same(ours(x.reshape(-1, 1)[:6], nu), theirs(x.reshape(-1, 1)[:6], nu))
                    for one in x[-12:]:  # the one-point path, exact knots and specials included
                        assert _same(ours(one, nu), theirs(one, nu)), (k, t, nu, one)
                        assert _same(ours([one], nu), theirs([one], nu))
                    for extrapolate in (False, True):
                        assert _same(
                            ours(x, nu, extrapolate=extrapolate),
                            theirs(x, nu, extrapolate=extrapolate),
                        )
            checked += 1
    assert checked > 40


def test_bspline_without_extrapolation_equals_scipy():
    rng = np.random.default_rng(5)
    t = np.r_[[0.0] * 6, 1.0, 2.5, 3.0, 4.0, [6.0] * 6]
    c = rng.normal(size=(t.size - 6, 3))
    ours, theirs = BSpline(t, c, 5, extrapolate=False), interpolate.BSpline(t, c, 5, False)
    x = _points(t, rng)
    for nu in range(7):
        assert _same(ours(x, nu), theirs(x, nu))
        assert _same(ours.derivative(min(nu, 5))(x), theirs.derivative(min(nu, 5))(x))
        assert _same(ours(x, nu, extrapolate=True), theirs(x, nu, extrapolate=True))


def test_bspline_derivative_splines_equal_splder():
    rng = np.random.default_rng(3)
    for k, t in _knot_vectors(rng):
        c = rng.normal(size=(t.size - k - 1, 3))
        try:
            theirs = interpolate.BSpline(t, c, k)
        except ValueError:
            continue
        ours = BSpline(t, c, k)
        x = _points(t, rng)
        for nu in range(k + 1):
            try:
                expected = theirs.derivative(nu)
            except ValueError:  # repeated interior knots: not differentiable nu times
                with pytest.raises(ValueError, match="not differentiable"):
                    ours.derivative(nu)
                continue
            got = ours.derivative(nu)
            assert got.k == expected.k and _same(got.t, expected.t) and _same(got.c, expected.c)
            with np.errstate(invalid="ignore", over="ignore"):
                assert _same(got(x), expected(x))
                assert _same(got(x, 1), expected(x, 1))
        with pytest.raises(ValueError, match="must be <="):
            ours.derivative(k + 1)


def test_values_with_derivatives_from_one_recursion_equal_scipys_derivative_splines():
    rng = np.random.default_rng(8)
    checked = 0
    for k, t in _knot_vectors(rng):
        for shape in ((t.size - k - 1,), (t.size - k - 1, 3)):
            c = rng.normal(size=shape) * 10.0
            try:
                theirs = interpolate.BSpline(t, c, k)
            except ValueError:
                continue
            x = _points(t, rng)
            for extrapolate, orders in itertools.product((True, False), range(k + 1)):
                ours = BSpline(t, c, k, extrapolate=extrapolate)
                theirs = interpolate.BSpline(t, c, k, extrapolate=extrapolate)
                try:
                    expected = [theirs] + [theirs.derivative(j) for j in range(1, orders + 1)]
                except ValueError:  # repeated interior knots: not differentiable that often
                    with pytest.raises(ValueError, match="not differentiable"):
                        ours.with_derivatives(x, orders)
                    continue
                with np.errstate(invalid="ignore", over="ignore"):
                    for points in (x, np.sort(x[:-3]), x[:2], x[-1:]):
                        got = ours.with_derivatives(points, orders)
                        assert len(got) == orders + 1
                        for j, spline in enumerate(expected):
                            assert _same(got[j], spline(points)), (k, t, j, extrapolate)
                checked += 1
    assert checked > 100


def test_the_cable_stage_samples_the_plan_like_the_derivative_splines():
    from waistmodel.cables.schedule import sample_plan

    spline = quintic_bspline(POINTS, 0.32, 0.8, 40.0)
    plan = {"spline": spline_record(spline), "duration_s": 40.0}
    t_s, position, velocity, acceleration = sample_plan(plan, 1000.0)
    theirs = interpolate.BSpline(spline.t, spline.c, 5)
    tau = np.minimum(t_s, 40.0)
    assert _same(position, theirs(tau))
    assert _same(velocity, theirs.derivative(1)(tau))
    assert _same(acceleration, theirs.derivative(2)(tau))


def test_design_matrix_equals_scipys_dense_matrix():
    rng = np.random.default_rng(8)
    for k, t in _knot_vectors(rng):
        if t.size < 2 * k + 2:
            continue
        x = np.r_[rng.uniform(t[k], t[-k - 1], 30), t[k : t.size - k], t[k], t[-k - 1]]
        expected = interpolate.BSpline.design_matrix(x, t, k).toarray()
        assert _same(BSpline.design_matrix(x, t, k), expected), (k, t)
        with pytest.raises(ValueError, match="Out of bounds"):
            BSpline.design_matrix(np.r_[x, t[-1] + 1.0], t, k)
    with pytest.raises(ValueError, match="infs or nans"):
        BSpline.design_matrix([0.5, np.nan], np.r_[[0.0] * 4, [1.0] * 4], 3)


def test_bspline_refuses_what_scipy_refuses():
    t = np.r_[[0.0] * 6, 0.5, [1.0] * 6]
    for bad_t, bad_c, k in (
        (t[::-1], np.zeros(7), 5),  # decreasing knots
        (t, np.zeros(3), 5),  # too few coefficients
        (np.r_[[0.0] * 12], np.zeros(6), 5),  # no internal interval
        (np.r_[t[:-1], np.inf], np.zeros(7), 5),
        (t, np.zeros(7), -1),
    ):
        with pytest.raises(ValueError):
            interpolate.BSpline(bad_t, bad_c, k)
        with pytest.raises(ValueError):
            BSpline(bad_t, bad_c, k)


@pytest.mark.parametrize(("ka", "kb"), [(1.0, 1.0), (0.32, 0.8), (0.01, 0.5), (0.57, 1.49)])
def test_plan_splines_evaluate_like_scipy_at_knots_ends_and_inside(ka, kb):
    duration = 40.0
    spline = quintic_bspline(POINTS, ka, kb, duration)
    theirs = interpolate.BSpline(spline.t, spline.c, spline.k)
    t = np.r_[
        np.linspace(0.0, duration, 4001),
        spline.t,
        duration * via_times(kb),
        np.nextafter(spline.t, -np.inf),
        np.nextafter(spline.t, np.inf),
        -1.0,
        duration + 1.0,
    ]
    for nu in range(6):
        assert _same(spline(t, nu), theirs(t, nu)), nu
        for one in spline.t[5:14]:
            assert _same(spline(one, nu), theirs(one, nu))
    # the cable stage: path(tau), path.derivative(1)(tau), path.derivative(2)(tau)
    rebuilt = plan_spline({"duration_s": duration, "spline": spline_record(spline)})
    for order in (1, 2, 3):
        assert _same(rebuilt.derivative(order)(t), theirs.derivative(order)(t))
    assert _same(rebuilt(t), theirs(t))
    # the 13×13 collocation rows: the design matrix and the end derivatives of the basis
    knots = knot_vector(ka, kb)
    basis, reference = BSpline(knots, np.eye(13), 5), interpolate.BSpline(knots, np.eye(13), 5)
    for end in (0.0, 1.0):
        for nu in (1, 2, 3):
            assert _same(basis(end, nu=nu), reference(end, nu=nu))
    expected = interpolate.BSpline.design_matrix(via_times(kb), knots, 5).toarray()
    assert _same(BSpline.design_matrix(via_times(kb), knots, 5), expected)


def test_ppoly_values_and_derivatives_equal_scipy_bit_for_bit():
    rng = np.random.default_rng(21)
    for _ in range(60):
        order = int(rng.integers(1, 8))
        x = np.unique(np.round(np.sort(rng.uniform(0.0, 10.0, int(rng.integers(2, 8)))), 3))
        if x.size < 2:
            continue
        for trailing in ((3,), (), (2, 2)):
            c = rng.normal(size=(order, x.size - 1, *trailing)) * 10.0
            for extrapolate in (False, True, None):
                ours, theirs = PPoly(c, x, extrapolate), interpolate.PPoly(c, x, extrapolate)
                xp = np.r_[rng.uniform(-1.0, 11.0, 40), x, np.nan, np.inf, -np.inf]
                for nu in range(order + 2):
                    with np.errstate(invalid="ignore"):
                        assert _same(ours(xp, nu), theirs(xp, nu)), (order, nu, extrapolate)
                        assert _same(ours(x[1], nu), theirs(x[1], nu))
                        assert _same(
                            ours(xp, nu, not ours.extrapolate), theirs(xp, nu, not ours.extrapolate)
                        )
    with pytest.raises(ValueError, match="negative"):
        PPoly(np.ones((2, 1)), [0.0, 1.0])([0.5], -1)


def test_the_quintic_plan_equals_scipys_ppoly():
    from waistmodel.plan.p2p import quintic_plan

    for mode in ("rest", "reference"):
        plan = quintic_plan(ReferencePath(78.0, 102.5, 1100.0, 40.0, 1.0), mode)
        theirs = interpolate.PPoly(plan.c, plan.x, extrapolate=False)
        t = np.r_[np.linspace(0.0, 40.0, 5001), plan.x, plan.x - 1e-9, plan.x + 1e-9, 40.5]
        for nu in range(5):
            assert _same(plan(t, nu), theirs(t, nu))


FUNCTIONS = [
    lambda v: (v - 1.3) ** 2,
    math.sin,
    lambda v: -math.exp(-v * v) + 0.1 * v,
    lambda v: abs(v - 0.2),
    lambda v: 1.0,
    lambda v: v**4 - 3 * v**3 + v,
    lambda v: math.floor(3 * v) - v,
    lambda v: -math.cos(40 * v),
]


@pytest.mark.parametrize("fun", FUNCTIONS)
def test_bounded_minimiser_equals_minimize_scalar(fun):
    bounds = [(-2.0, 3.0), (0.0, 0.5), (0.1, 0.1000001), (-10.0, 10.0), (1.0, 1.0), (5.0, 40.0)]
    for lo, hi in bounds:
        for xatol in (1e-5, 1e-10, 1e-3, 1e-14, 4e-9):
            for maxiter in (500, 7):
                expected = optimize.minimize_scalar(
                    fun,
                    bounds=(np.float64(lo), np.float64(hi)),
                    method="bounded",
                    options={"xatol": xatol, "maxiter": maxiter},
                )
                x, value = minimize_bounded(
                    fun, (np.float64(lo), np.float64(hi)), xatol=xatol, maxiter=maxiter
                )
                assert (x, value) == (float(expected.x), float(expected.fun)), (lo, hi, xatol)


def test_bounded_minimiser_on_the_plans_refinement_equals_minimize_scalar():
    spline = quintic_bspline(POINTS, 0.32, 0.8, 40.0)

    def fun(x):
        return -float(np.linalg.norm(spline(np.array([x]), 1), axis=-1)[0])

    edges = np.unique(spline.t)
    for lo, hi in itertools.pairwise(edges):
        expected = optimize.minimize_scalar(
            fun, bounds=(lo, hi), method="bounded", options={"xatol": 4e-9}
        )
        assert minimize_bounded(fun, (lo, hi), xatol=4e-9) == (expected.x, expected.fun)
    with pytest.raises(ValueError, match="lower bound"):
        minimize_bounded(fun, (2.0, 1.0))
    with pytest.raises(ValueError, match="finite"):
        minimize_bounded(fun, (0.0, np.inf))


def test_plan_and_planfile_import_without_scipy_interpolate_or_optimize():
    code = (
        "import sys\n"
        "import waistmodel.plan.stage, waistmodel.plan.planfile\n"
        "from waistmodel.plan.planfile import plan_spline\n"
        "from waistmodel.plan.compute import compute_plan\n"
        "p = plan_spline({'duration_s': 1.0, 'spline': {'degree': 5, 'knots_s': [0.0] * 6 + "
        "[0.5] + [1.0] * 6, 'coefficients_mm': [[1.0, 2.0, 3.0]] * 7}})\n"
        "p([0.2]), p.derivative(1)([0.2]), p.derivative(2)([0.2])\n"
        "loaded = [m for m in ('scipy.interpolate', 'scipy.optimize') if m in sys.modules]\n"
        "assert not loaded, loaded\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
