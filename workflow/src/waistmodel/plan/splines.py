"""Light replicas of the scipy routines the plan uses: :class:`BSpline`, :class:`PPoly` and the
bounded scalar minimiser (:func:`minimize_bounded`).

Importing ``scipy.interpolate`` and ``scipy.optimize`` costs about half a second per process, more
than the plan's whole computation, and the cable stage only needs to evaluate one spline. These
are transcriptions of exactly the code paths used, from scipy 1.17.1, with the same floating-point
operations in the same order, so that every result is bit for bit scipy's (the tests compare them
with ``np.array_equal``):

- ``BSpline``: the compiled de Boor recursion ``_deBoor_D`` and ``_evaluate_spline`` with its
  interval search (scipy/interpolate/src/__fitpack.cc), vectorised over the points with numpy
  (numpy's elementwise arithmetic rounds exactly like the compiled loop, which uses no fused
  multiply-add); ``derivative`` is ``_fitpack_impl.splder``; ``design_matrix`` is the dense form
  of the CSR matrix (``data_matrix`` added into zeros, as ``toarray`` does);
- ``PPoly``: ``_ppoly.evaluate`` with ``evaluate_poly1`` and ``find_interval_ascending``;
- :func:`minimize_bounded`: ``scipy.optimize._optimize._minimize_scalar_bounded``.
"""

from __future__ import annotations

import bisect
import math
import operator

import numpy as np

__all__ = ["BSpline", "PPoly", "minimize_bounded"]


# ---------------------------------------------------------------------------------- B-splines
def _interval(t: np.ndarray, k: int, x: np.ndarray) -> np.ndarray:
    """fitpack's ``_find_interval`` for sorted or unsorted x (the result does not depend on the
    previous point): t[l] <= x < t[l + 1] with l in [k, n − 1], x = t[n] in the last interval,
    points outside the base interval in the first or last one."""
    n = t.size - k - 1
    return np.clip(np.searchsorted(t, x, side="right") - 1, k, n - 1)


def _de_boor(
    t: np.ndarray, x: np.ndarray, k: int, ell: np.ndarray, m: int, stages: dict | None = None
) -> list[np.ndarray]:
    """``_deBoor_D`` for many points: the k + 1 non-zero B-splines (m = 0) or their m-th
    derivatives at x, t[ell] <= x < t[ell + 1]; h[a] belongs to B_{ell − k + a}. ``stages``
    (m = 0): gets each step's h, ``stages[j]`` the j + 1 B-splines of degree j."""
    if m == k + 1:  # fitpack's recursion then starts at j = 0, which zeroes h[0]
        return [np.zeros(x.shape)] * (k + 1)
    if stages is not None:
        stages[0] = [np.ones(x.shape)]
    if k == 0:
        return [np.ones(x.shape)]
    window = np.take(t, np.arange(1 - k, k + 1)[:, None] + ell)  # window[k - 1 + i] = t[ell + i]
    # t[ell + n] == t[ell + n − j] (fitpack skips the term) needs t[ell] == t[ell + 1]
    degenerate = bool(np.any(window[k - 1] == window[k]))
    right = [None] + [window[k - 1 + n] - x for n in range(1, k + 1)]  # xb − x, xb = t[ell + n]
    left = {i: x - window[k - 1 + i] for i in range(1 - k, 1)}  # x − xa, xa = t[ell + i]
    h: list = [np.ones(x.shape)] + [None] * k
    with np.errstate(all="ignore"):
        for j in range(1, k + 1):
            derivative = j > k - m
            saved = 0.0  # as in fitpack, also 0.0 + (−0.0) = 0.0
            for n in range(1, j + 1):
                xb, xa = window[k - 1 + n], window[k - 1 + n - j]
                if derivative:
                    w = j * h[n - 1] / (xb - xa)
                    value, carry = saved - w, w
                else:
                    w = h[n - 1] / (xb - xa)
                    value, carry = saved + w * right[n], w * left[n - j]
                if degenerate:
                    same = xb == xa
                    value, carry = np.where(same, saved, value), np.where(same, 0.0, carry)
                h[n - 1], saved = value, carry
            h[j] = saved
            if stages is not None:
                stages[j] = h[: j + 1]
    return h


def _de_boor_point(t: list, x: float, k: int, ell: int, m: int) -> list[float]:
    """:func:`_de_boor` for one point in Python floats (the same IEEE operations, less overhead
    for the one-point calls of the bounded refinement)."""
    h = [1.0] + [0.0] * k
    for j in range(1, k + 1):
        saved = 0.0
        for n in range(1, j + 1):
            xb, xa = t[ell + n], t[ell + n - j]
            if xb == xa:
                h[n - 1], saved = saved, 0.0
            elif j > k - m:
                w = j * h[n - 1] / (xb - xa)
                h[n - 1], saved = saved - w, w
            else:
                w = h[n - 1] / (xb - xa)
                h[n - 1], saved = saved + w * (xb - x), w * (x - xa)
        h[j] = saved
    if m == k + 1:
        return [0.0] * (k + 1)
    return h


def _evaluate_spline(
    t: np.ndarray, c: np.ndarray, k: int, x: np.ndarray, nu: int, extrapolate: bool
) -> np.ndarray:
    """``_evaluate_spline``: derivative ``nu`` at x (s,) of the spline with coefficients c (n, m);
    returns (s, m). NaN where x is NaN or (without extrapolation) outside [t[k], t[n]]."""
    s, m = x.size, c.shape[1]
    if nu < 0:
        raise ValueError(f"Cannot do derivative order {nu}.")
    if nu > k + 1:
        return np.zeros((s, m))
    n = t.size - k - 1
    xval = float(x[0]) if s == 1 else math.nan
    if xval == xval and (extrapolate or t[k] <= xval <= t[n]):  # one point: in Python floats
        knots = t.tolist()
        ell = min(max(bisect.bisect_right(knots, xval) - 1, k), n - 1)
        h = _de_boor_point(knots, xval, k, ell, nu)
        rows = c[ell - k : ell + 1].tolist()
        out = []
        for jp in range(m):
            total = 0.0
            for a in range(k + 1):
                total += rows[a][jp] * h[a]
            out.append(total)
        return np.array([out])
    outside = _outside(t, k, x, extrapolate)
    ell = _interval(t, k, x)
    h = _de_boor(t, np.where(outside, t[k], x), k, ell, nu)
    return _combine(c, k, ell, h, outside)


def _outside(t: np.ndarray, k: int, x: np.ndarray, extrapolate: bool) -> np.ndarray:
    """Where ``_evaluate_spline`` gives NaN: x NaN or, without extrapolation, outside the base
    interval [t[k], t[n]]."""
    outside = np.isnan(x)
    if not extrapolate:
        outside |= (x < t[k]) | (x > t[t.size - k - 1])
    return outside


def _combine(
    c: np.ndarray, k: int, ell: np.ndarray, h: list[np.ndarray], outside: np.ndarray
) -> np.ndarray:
    """The spline's values (s, m) from the basis values h at points in the intervals ell."""
    s, m = ell.size, c.shape[1]
    columns = []
    with np.errstate(all="ignore"):  # the compiled loop is silent about inf and NaN
        for jp in range(m):  # out(ip, jp) = 0.0, then += c(ell + a − k, jp)·h[a], a = 0…k
            coefficient = np.ascontiguousarray(c[:, jp])
            total = np.zeros(s)
            for a in range(k + 1):
                total = total + np.take(coefficient, ell + (a - k)) * h[a]
            columns.append(total)
    out = np.stack(columns, axis=1) if m else np.zeros((s, 0))
    if outside.any():
        out[outside] = np.nan
    return out


class BSpline:
    """A univariate spline in the B-spline basis, as ``scipy.interpolate.BSpline(t, c, k)``
    (axis 0; real coefficients). ``spline(x, nu)`` is the nu-th derivative at x, of shape
    ``x.shape + c.shape[1:]``; outside the base interval the end polynomials extrapolate."""

    def __init__(self, t, c, k: int, extrapolate: bool = True) -> None:
        self.k = operator.index(k)
        self._t = np.ascontiguousarray(t, dtype=np.float64)
        c = np.asarray(c)
        self.extrapolate = bool(extrapolate)
        n = self._t.shape[0] - self.k - 1
        if self.k < 0:
            raise ValueError("Spline order cannot be negative.")
        if self._t.ndim != 1:
            raise ValueError("Knot vector must be one-dimensional.")
        if n < self.k + 1:
            raise ValueError(f"Need at least {2 * k + 2} knots for degree {k}")
        if (np.diff(self._t) < 0).any():
            raise ValueError("Knots must be in a non-decreasing order.")
        if len(np.unique(self._t[k : n + 1])) < 2:
            raise ValueError("Need at least two internal knots.")
        if not np.isfinite(self._t).all():
            raise ValueError("Knots should not have nans or infs.")
        if c.ndim < 1:
            raise ValueError("Coefficients must be at least 1-dimensional.")
        if c.shape[0] < n:
            raise ValueError("Knots, coefficients and degree are inconsistent.")
        if np.iscomplexobj(c):
            raise ValueError("complex coefficients are not supported")
        self._c = np.ascontiguousarray(c, dtype=np.float64)

    @classmethod
    def _fast(cls, t: np.ndarray, c: np.ndarray, k: int, extrapolate: bool) -> BSpline:
        """``construct_fast``: no checks."""
        self = object.__new__(cls)
        self._t, self._c, self.k, self.extrapolate = t, c, k, extrapolate
        return self

    @property
    def t(self) -> np.ndarray:
        return self._t

    @property
    def c(self) -> np.ndarray:
        return self._c

    @property
    def tck(self) -> tuple[np.ndarray, np.ndarray, int]:
        return self._t, self._c, self.k

    def __call__(self, x, nu: int = 0, extrapolate: bool | None = None) -> np.ndarray:
        if extrapolate is None:
            extrapolate = self.extrapolate
        x = np.asarray(x)
        shape = x.shape
        x = np.ascontiguousarray(x.ravel(), dtype=np.float64)
        c = self._c.reshape(self._c.shape[0], -1)
        out = _evaluate_spline(self._t, c, self.k, x, int(nu), bool(extrapolate))
        return out.reshape(shape + self._c.shape[1:])

    def with_derivatives(self, x, orders: int) -> list[np.ndarray]:
        """``[self(x), self.derivative(1)(x), …, self.derivative(orders)(x)]``, bit for bit,
        for a 1-D x, from one de Boor recursion: the spline of the j-th derivative has the knots
        t[j:−j] and degree k − j, so at x its knot interval is ell − j over the same knots and
        its recursion is the first k − j steps of this spline's."""
        x = np.ascontiguousarray(x, dtype=np.float64)
        splines = [self] + [self.derivative(j) for j in range(1, orders + 1)]
        if x.ndim != 1 or x.size < 2:  # one point: _evaluate_spline's scalar path
            return [spline(x) for spline in splines]
        t, k = self._t, self.k
        outside = _outside(t, k, x, self.extrapolate)
        ell = _interval(t, k, x)
        stages: dict[int, list[np.ndarray]] = {}
        _de_boor(t, np.where(outside, t[k], x), k, ell, 0, stages)
        return [
            _combine(
                s._c.reshape(s._c.shape[0], -1), k - j, ell - j, stages[k - j], outside
            ).reshape(x.shape + s._c.shape[1:])
            for j, s in enumerate(splines)
        ]

    def derivative(self, nu: int = 1) -> BSpline:
        """The spline of the nu-th derivative (scipy's ``splder``: degree k − nu)."""
        t, k = self._t, self.k
        c = self._c.copy()
        extra = t.shape[0] - c.shape[0]
        if extra > 0:
            c = np.concatenate([c, np.zeros((extra, *c.shape[1:]))])
        if nu < 0:
            raise ValueError("antiderivatives are not supported")
        if nu > k:
            raise ValueError(
                f"Order of derivative (n = {nu!r}) must be <= order of spline (k = {k!r})"
            )
        trailing = (slice(None),) + (None,) * (c.ndim - 1)
        with np.errstate(invalid="raise", divide="raise"):
            try:
                for _ in range(nu):
                    dt = (t[k + 1 : -1] - t[1 : -k - 1])[trailing]
                    c = (c[1 : -1 - k, ...] - c[: -2 - k, ...]) * k / dt
                    c = np.concatenate([c, np.zeros((k, *c.shape[1:]))])
                    t = t[1:-1]
                    k -= 1
            except FloatingPointError as exc:
                raise ValueError(
                    f"The spline has internal repeated knots and is not differentiable {nu} times"
                ) from exc
        return BSpline._fast(t, c, k, self.extrapolate)

    @staticmethod
    def design_matrix(x, t, k: int) -> np.ndarray:
        """The B-spline basis at x as a dense (len(x), len(t) − k − 1) array: scipy's
        ``BSpline.design_matrix(x, t, k).toarray()`` (no extrapolation)."""
        x = np.ascontiguousarray(x, dtype=np.float64)
        t = np.ascontiguousarray(t, dtype=np.float64)
        if not (np.isfinite(x).all() and np.isfinite(t).all()):
            raise ValueError("Array must not contain infs or nans.")
        if k < 0:
            raise ValueError("Spline order cannot be negative.")
        if t.ndim != 1 or np.any(t[1:] < t[:-1]):
            raise ValueError(f"Expect t to be a 1-D sorted array_like, but got t={t}.")
        if len(t) < 2 * k + 2:
            raise ValueError(f"Length t is not enough for k={k}.")
        if (min(x) < t[k]) or (max(x) > t[t.shape[0] - k - 1]):
            raise ValueError(f"Out of bounds w/ x = {x}.")
        ell = _interval(t, k, x)
        h = _de_boor(t, x, k, ell, 0)
        dense = np.zeros((x.shape[0], t.shape[0] - k - 1))
        rows = np.arange(x.shape[0])
        for a in range(k + 1):
            dense[rows, ell - k + a] += h[a] * 1.0  # the rows times unit weights
        return dense


# --------------------------------------------------------------------- piecewise polynomials
class PPoly:
    """A piecewise polynomial in the local power basis, as ``scipy.interpolate.PPoly(c, x,
    extrapolate)`` for increasing breakpoints: c (k + 1, intervals, ...) with the highest power
    first. ``poly(x, nu)`` is the nu-th derivative; intervals are [x_i, x_i+1), the last closed;
    outside [x_0, x_-1] NaN unless ``extrapolate``."""

    def __init__(self, c, x, extrapolate: bool | None = None) -> None:
        self._c = np.ascontiguousarray(c, dtype=np.float64)
        self._x = np.ascontiguousarray(x, dtype=np.float64)
        self.extrapolate = True if extrapolate is None else bool(extrapolate)
        if self._c.ndim < 2:
            raise ValueError("Coefficients array must be at least 2-dimensional.")
        if self._x.ndim != 1:
            raise ValueError("x must be 1-dimensional")
        if self._x.size < 2:
            raise ValueError("at least 2 breakpoints are needed")
        if self._c.shape[0] == 0:
            raise ValueError("polynomial must be at least of order 0")
        if self._c.shape[1] != self._x.size - 1:
            raise ValueError("number of coefficients != len(x)-1")
        if not np.all(np.diff(self._x) >= 0):
            raise ValueError("`x` must be increasing (decreasing breakpoints are not supported)")

    @property
    def x(self) -> np.ndarray:
        return self._x

    @property
    def c(self) -> np.ndarray:
        return self._c

    def __call__(self, x, nu: int = 0, extrapolate: bool | None = None) -> np.ndarray:
        if extrapolate is None:
            extrapolate = self.extrapolate
        if nu < 0:
            raise ValueError("Order of derivative cannot be negative")
        x = np.asarray(x)
        shape = x.shape
        xp = np.ascontiguousarray(x.ravel(), dtype=np.float64)
        breaks = self._x
        c = self._c.reshape(self._c.shape[0], self._c.shape[1], -1)
        order = c.shape[0]
        nan = np.isnan(xp)
        if not extrapolate:
            nan |= (xp < breaks[0]) | (xp > breaks[-1])
        interval = np.clip(np.searchsorted(breaks, xp, side="right") - 1, 0, breaks.size - 2)
        s = (xp - breaks[interval])[:, None]
        res = np.zeros((xp.size, c.shape[2]))
        z = 1.0
        with np.errstate(all="ignore"):  # the compiled loop is silent about inf and NaN
            for kp in range(order):  # evaluate_poly1
                if kp < nu:
                    continue
                prefactor = 1.0
                for i in range(kp, kp - nu, -1):
                    prefactor *= i
                res = res + c[order - kp - 1, interval] * z * prefactor
                if kp < order - 1:
                    z = z * s
        if nan.any():
            res[nan] = np.nan
        return res.reshape(shape + self._c.shape[2:])


# ------------------------------------------------------------------- bounded scalar minimiser
def _sign(value: float) -> float:
    """np.sign for a float (NaN stays NaN)."""
    if value != value:
        return value
    return float(value > 0) - float(value < 0)


def _maximum(a: float, b: float) -> float:
    """np.maximum for floats (NaN wins)."""
    if a != a or b != b:
        return math.nan
    return a if a >= b else b


def minimize_bounded(func, bounds: tuple[float, float], xatol: float = 1e-5, maxiter: int = 500):
    """Bounded minimum of a scalar function (Brent's method with golden sections):
    ``minimize_scalar(func, bounds=bounds, method="bounded", options={"xatol": xatol,
    "maxiter": maxiter})``. Returns (x, fun) of the best point."""
    x1, x2 = (float(v) for v in bounds)
    if not (math.isfinite(x1) and math.isfinite(x2)):
        raise ValueError("Optimization bounds must be finite scalars.")
    if x1 > x2:
        raise ValueError("The lower bound exceeds the upper bound.")
    sqrt_eps = math.sqrt(2.2e-16)
    golden_mean = 0.5 * (3.0 - math.sqrt(5.0))
    a, b = x1, x2
    fulc = a + golden_mean * (b - a)
    nfc, xf = fulc, fulc
    rat = e = 0.0
    x = xf
    fx = func(x)
    num = 1
    ffulc = fnfc = fx
    xm = 0.5 * (a + b)
    tol1 = sqrt_eps * abs(xf) + xatol / 3.0
    tol2 = 2.0 * tol1
    while abs(xf - xm) > (tol2 - 0.5 * (b - a)):
        golden = True
        if abs(e) > tol1:  # parabolic fit
            golden = False
            r = (xf - nfc) * (fx - ffulc)
            q = (xf - fulc) * (fx - fnfc)
            p = (xf - fulc) * q - (xf - nfc) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            r = e
            e = rat
            if (abs(p) < abs(0.5 * q * r)) and (p > q * (a - xf)) and (p < q * (b - xf)):
                rat = (p + 0.0) / q
                x = xf + rat
                if ((x - a) < tol2) or ((b - x) < tol2):
                    rat = tol1 * (_sign(xm - xf) + ((xm - xf) == 0))
            else:
                golden = True
        if golden:
            e = a - xf if xf >= xm else b - xf
            rat = golden_mean * e
        x = xf + (_sign(rat) + (rat == 0)) * _maximum(abs(rat), tol1)
        fu = func(x)
        num += 1
        if fu <= fx:
            if x >= xf:
                a = xf
            else:
                b = xf
            fulc, ffulc = nfc, fnfc
            nfc, fnfc = xf, fx
            xf, fx = x, fu
        else:
            if x < xf:
                a = x
            else:
                b = x
            if (fu <= fnfc) or (nfc == xf):
                fulc, ffulc = nfc, fnfc
                nfc, fnfc = x, fu
            elif (fu <= ffulc) or (fulc == xf) or (fulc == nfc):
                fulc, ffulc = x, fu
        xm = 0.5 * (a + b)
        tol1 = sqrt_eps * abs(xf) + xatol / 3.0
        tol2 = 2.0 * tol1
        if num >= maxiter:
            break
    return xf, fx
