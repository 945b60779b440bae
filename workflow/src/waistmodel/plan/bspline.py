"""The multipoint quintic B-spline through A1…A7 (paper §3.2, Eqs. 16–31).

Via points at normalised times τ = (0, 0.25·kb, 0.375, 0.5, 0.625, 1 − 0.25·kb, 1); clamped knot
vector (Eq. 31 with six repeated end knots) {0×6, 0.125·ka, 0.25·kb, 0.375, 0.5, 0.625,
1 − 0.25·kb, 1 − 0.125·ka, 1×6}: 19 knots, 13 control points. The 13 conditions: the 7 positions,
and velocity = acceleration = jerk = 0 at both ends. Physical time t = τ·T, so the spline in
physical time is the same B-spline with its knots multiplied by T.

:func:`quintic_bspline` builds one spline with ``scipy.interpolate.make_interp_spline`` on the
knots of Eq. 31 with the six end derivatives as boundary conditions (the reference construction,
written to plan.json). :func:`span_coefficients` builds the same splines for a whole
(ka, kb) grid at once, in the truncated-power basis of the same spline space (one batched 9×9
solve per grid point after the start conditions), and returns each knot span's polynomial.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import BSpline, make_interp_spline

from waistmodel.errors import InputError
from waistmodel.settings import check_param

__all__ = [
    "DEGREE",
    "KA_RANGE",
    "KB_RANGE",
    "N_CONTROL",
    "SplineGrid",
    "check_points",
    "interior_knots",
    "knot_vector",
    "knots_valid",
    "quintic_bspline",
    "span_coefficients",
    "spline_grid",
    "via_times",
]

DEGREE = 5
N_CONTROL = 13
KA_RANGE = (0.0, 1.0)  # 0 < ka <= 1
KB_RANGE = (0.5, 1.5)  # 0.5 <= kb <= 1.5
_END_ORDERS = (1, 2, 3)  # v = a = jerk = 0 at both ends
_KNOT_GAP = 1e-12  # knots closer than this count as equal (not strictly increasing)


def via_times(kb: np.ndarray | float) -> np.ndarray:
    """Normalised times τ of A1…A7: (0, 0.25·kb, 0.375, 0.5, 0.625, 1 − 0.25·kb, 1), shape
    (7,) for one kb, (n, 7) for an array of n.

    >>> via_times(1.0).tolist()
    [0.0, 0.25, 0.375, 0.5, 0.625, 0.75, 1.0]
    >>> via_times([0.5, 1.5])[:, 1].tolist()
    [0.125, 0.375]
    """
    kb = np.asarray(kb, dtype=float)
    const = np.ones_like(kb)
    return np.stack(
        [0 * const, 0.25 * kb, 0.375 * const, 0.5 * const, 0.625 * const, 1 - 0.25 * kb, const],
        axis=-1,
    )


def interior_knots(ka: np.ndarray | float, kb: np.ndarray | float) -> np.ndarray:
    """The 7 interior knots (…, 7) for arrays of ka, kb (no checks)."""
    ka, kb = np.broadcast_arrays(np.asarray(ka, float), np.asarray(kb, float))
    const = np.ones_like(ka)
    return np.stack(
        [
            0.125 * ka,
            0.25 * kb,
            0.375 * const,
            0.5 * const,
            0.625 * const,
            1 - 0.25 * kb,
            1 - 0.125 * ka,
        ],
        axis=-1,
    )


def knots_valid(ka: np.ndarray | float, kb: np.ndarray | float) -> np.ndarray:
    """True where (ka, kb) lies in its domain and 0 < knots < 1 are strictly increasing.

    >>> knots_valid([0.32, 1.0, 0.5], [0.8, 0.5, 1.5]).tolist()
    [True, False, False]
    """
    ka, kb = np.broadcast_arrays(np.asarray(ka, float), np.asarray(kb, float))
    inside = (ka > KA_RANGE[0]) & (ka <= KA_RANGE[1]) & (kb >= KB_RANGE[0]) & (kb <= KB_RANGE[1])
    knots = interior_knots(ka, kb)
    edges = np.concatenate([np.zeros((*ka.shape, 1)), knots, np.ones((*ka.shape, 1))], axis=-1)
    return inside & np.all(np.diff(edges, axis=-1) > _KNOT_GAP, axis=-1)


def knot_vector(ka: float, kb: float) -> np.ndarray:
    """The 19 normalised knots of Eq. 31 (six repeated end knots), checked.

    Parameters
    ----------
    ka : float
        Node parameter of the virtual via points 0.125·ka and 1 − 0.125·ka, 0 < ka <= 1.
    kb : float
        Node parameter of A2 and A6 (τ = 0.25·kb, 1 − 0.25·kb), 0.5 <= kb <= 1.5.

    >>> knot_vector(1.0, 1.0)[5:14].tolist()
    [0.0, 0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875, 1.0]
    """
    for name, value in (("ka", ka), ("kb", kb)):
        if not np.isfinite(value):
            raise InputError(f"{name} must be a finite number, got {value}")
    if not KA_RANGE[0] < ka <= KA_RANGE[1]:
        raise InputError(f"ka must satisfy 0 < ka <= 1, got {ka}")
    if not KB_RANGE[0] <= kb <= KB_RANGE[1]:
        raise InputError(f"kb must satisfy 0.5 <= kb <= 1.5, got {kb}")
    if not knots_valid(ka, kb):
        raise InputError(
            f"knots are not strictly increasing for ka={ka:g}, kb={kb:g} (needs 0.125·ka < 0.25·kb "
            "and 0.25·kb < 0.375): choose kb < 1.5 and not ka = 1 with kb = 0.5"
        )
    return np.concatenate([np.zeros(DEGREE + 1), interior_knots(ka, kb), np.ones(DEGREE + 1)])


def quintic_bspline(points_mm: np.ndarray, ka: float, kb: float, duration_s: float) -> BSpline:
    """The quintic B-spline through ``points_mm`` (7, axes) in physical time (knots × T).

    Evaluate with ``spline(t_s, nu)``: nu-th derivative in mm/s^nu.

    >>> from waistmodel.waistpath import ReferencePath
    >>> points = ReferencePath(78.0, 102.5, 1100.0, 40.0).feature_points
    >>> spline = quintic_bspline(points, 0.32, 0.8, 40.0)
    >>> bool(np.allclose(spline(40.0 * via_times(0.8)), points))
    True
    >>> float(abs(spline([0.0, 40.0], 3)).max()) < 1e-12
    True
    """
    points = check_points(points_mm)
    check_param("duration_s", duration_s, "s", exclusiveMinimum=0)
    at_rest = [(order, np.zeros(points.shape[1])) for order in _END_ORDERS]
    spline = make_interp_spline(
        via_times(kb), points, k=DEGREE, t=knot_vector(ka, kb), bc_type=(at_rest, at_rest)
    )
    return BSpline(spline.t * duration_s, spline.c, DEGREE)


def span_coefficients(
    points_mm: np.ndarray, ka: np.ndarray, kb: np.ndarray, spans: int = 8
) -> tuple[np.ndarray, np.ndarray]:
    """Knot-span polynomials of the splines of many (ka, kb) pairs, in normalised time.

    The spline space (C⁴ piecewise quintics on the knots) is spanned by 1, τ, …, τ⁵ and the
    truncated powers (τ − κ_i)₊⁵ of the 7 interior knots. The start conditions fix the terms of
    degree 0–3, leaving 9 unknowns per axis for the 6 remaining positions and the 3 end conditions.
    What does not depend on the points (the knots, the 9×9 matrices) is built once per grid and
    reused (:func:`spline_grid`).

    Parameters
    ----------
    points_mm : (7, axes) array
        A1…A7.
    ka, kb : arrays of the same shape (n,)
        Valid node parameters (see :func:`knots_valid`).
    spans : int
        The first ``spans`` knot spans (1…8) are returned, e.g. 4 for the first half.

    Returns
    -------
    breaks : (n, spans + 1) array
        Span edges 0, κ1…κ7, 1 (the first spans + 1 of them).
    coefficients : (n, spans, 6, axes) array
        ``coefficients[i, s, k]`` multiplies u**k on span s, u = τ − breaks[i, s].
    """
    points = check_points(points_mm)
    ka, kb = (np.atleast_1d(np.asarray(v, float)) for v in (ka, kb))
    if ka.shape != kb.shape or ka.ndim != 1:
        raise InputError("ka and kb must be 1-D arrays of the same length")
    grid = spline_grid(ka, kb)
    if not np.all(grid.valid):
        raise InputError("span_coefficients needs valid (ka, kb) pairs; filter with knots_valid")
    return grid.span_coefficients(points, spans)


class SplineGrid:
    """The splines of many (ka, kb) pairs, as far as they do not depend on the points: which
    pairs are valid and, for the valid ones, the span edges and the 9×9 matrices of
    :func:`span_coefficients` (the plan stage solves the same grid for the mean amplitudes and
    the four corners of their intervals). Read-only; build it with :func:`spline_grid`."""

    def __init__(self, ka: np.ndarray, kb: np.ndarray) -> None:
        self.valid = knots_valid(ka, kb)
        ka, kb = ka[self.valid], kb[self.valid]
        n = ka.size
        kappa = interior_knots(ka, kb)  # (n, 7)
        tau = via_times(kb)[:, 1:]  # (n, 6): A2…A7
        matrix = np.empty((n, 9, 9))
        tau_powers = _powers(tau, 5)
        matrix[:, :6, 0] = tau_powers[4]
        matrix[:, :6, 1] = tau_powers[5]
        matrix[:, :6, 2:] = _powers(np.clip(tau[:, :, None] - kappa[:, None, :], 0.0, None), 5)[5]
        tail_powers = _powers(1.0 - kappa, 4)
        for row, order in zip((6, 7, 8), _END_ORDERS, strict=True):
            matrix[:, row, 0] = _falling(4, order)
            matrix[:, row, 1] = _falling(5, order)
            matrix[:, row, 2:] = _falling(5, order) * tail_powers[5 - order]
        self.matrix = matrix
        self.breaks = np.concatenate([np.zeros((n, 1)), kappa, np.ones((n, 1))], axis=1)
        self.widths = [(self.breaks[:, i + 1] - self.breaks[:, i])[:, None] for i in range(8)]
        for array in (self.valid, self.matrix, self.breaks, *self.widths):
            array.flags.writeable = False

    def span_coefficients(
        self, points_mm: np.ndarray, spans: int = 8
    ) -> tuple[np.ndarray, np.ndarray]:
        """:func:`span_coefficients` of the valid pairs."""
        points = check_points(points_mm)
        if not 1 <= spans <= 8:
            raise InputError(f"spans must be 1…8, got {spans}")
        n, axes = self.matrix.shape[0], points.shape[1]
        rhs = np.zeros((n, 9, axes))
        rhs[:, :6] = points[1:] - points[0]
        unknowns = np.linalg.solve(self.matrix, rhs)  # (n, 9, axes): c4, c5, d1…d7

        # span 0 holds A1 + c4·τ⁴ + c5·τ⁵; at each interior knot, Taylor-shift the polynomial to
        # the knot and add that knot's truncated power, which starts as d_i·u⁵
        coefficients = np.empty((n, spans, 6, axes))
        local = [np.zeros((n, axes)) for _ in range(6)]
        local[0] = np.broadcast_to(points[0], (n, axes)).copy()
        local[4], local[5] = unknowns[:, 0].copy(), unknowns[:, 1].copy()
        for k in range(6):
            coefficients[:, 0, k] = local[k]
        for i in range(spans - 1):
            width = self.widths[i]
            for low in range(5):  # repeated synthetic division by (u + width)
                for k in range(4, low - 1, -1):
                    local[k] += width * local[k + 1]
            local[5] += unknowns[:, 2 + i]
            for k in range(6):
                coefficients[:, i + 1, k] = local[k]
        return self.breaks[:, : spans + 1].copy(), coefficients


_GRIDS: dict[bytes, SplineGrid] = {}
_GRIDS_KEPT = 4  # grids kept per process (the stage uses one big grid and small refinements)


def spline_grid(ka: np.ndarray, kb: np.ndarray) -> SplineGrid:
    """The :class:`SplineGrid` of the (ka, kb) pairs (flat float arrays of equal length), built
    once per process and reused while it is among the last few grids asked for."""
    ka = np.ascontiguousarray(ka, dtype=float)
    kb = np.ascontiguousarray(kb, dtype=float)
    key = ka.size.to_bytes(8, "little") + ka.tobytes() + kb.tobytes()
    grid = _GRIDS.pop(key, None)
    if grid is None:
        grid = SplineGrid(ka, kb)
        while len(_GRIDS) >= _GRIDS_KEPT:
            _GRIDS.pop(next(iter(_GRIDS)))
    _GRIDS[key] = grid  # most recently used last
    return grid


def _powers(x: np.ndarray, highest: int) -> list[np.ndarray]:
    """[x⁰, x¹, …, x^highest] by repeated multiplication (faster than ** for arrays)."""
    powers = [np.ones_like(x), x]
    for _ in range(highest - 1):
        powers.append(powers[-1] * x)
    return powers


def _falling(power: int, order: int) -> float:
    """d^order/dτ^order of τ^power at τ = 1."""
    value = 1
    for i in range(order):
        value *= power - i
    return float(value)


def check_points(points_mm: np.ndarray) -> np.ndarray:
    """A1…A7 as a float (7, axes) array; InputError unless finite and of that shape."""
    points = np.asarray(points_mm, dtype=float)
    if points.ndim != 2 or points.shape[0] != 7 or not np.all(np.isfinite(points)):
        raise InputError(
            f"points_mm must be a finite (7, axes) array of A1…A7, got shape {points.shape}"
        )
    return points
