"""Rehabilitation evaluation factors of a trajectory (paper §4.1, Eqs. 32–36).

- compliance: j(t) = |jerk vector| (mm/s³), j_max its maximum;
- waist comfort: α = angle between the hip–ankle line and the vertical, ankle fixed at (0, 0, −H):
  α = atan2(sqrt(X² + Y²), H + Z);
- joint comfort: h = hip–ankle distance sqrt(X² + Y² + (H + Z)²) and the knee angle δ between
  thigh H1 and shank H2 (Eq. 33, law of cosines: h² = H1² + H2² − 2·H1·H2·cos δ; δ = π straight).

j_max is exact: the jerk of a quintic spline is quadratic on each knot span, so |j|² is a quartic
whose maximum lies at a span end or at the one interior local maximum a quartic with non-negative
leading coefficient can have (found by a bracketed Newton iteration on its cubic derivative).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.interpolate import BSpline
from scipy.optimize import minimize_scalar

from waistmodel.errors import InputError
from waistmodel.settings import check_param, check_setting

__all__ = [
    "GridFactors",
    "grid_factors",
    "hip_ankle_distance",
    "jerk_max",
    "knee_angle",
    "max_norm_quadratic",
    "spline_factors",
    "tilt_angle",
]

_SAMPLES_PER_SPAN = 64  # single spline: samples per knot span before the bounded refinement
_GRID_SAMPLES_PER_SPAN = 16  # factor grid: samples per span before the Newton polish
_NEWTON_STEPS = 60  # at most this many safeguarded Newton steps for the interior max of |jerk|²
_NEWTON_STEPS_SAMPLED = 3  # Newton steps polishing a sampled extreme of α, h, speed, accel


def tilt_angle(points_mm: np.ndarray, leg_length_mm: float) -> np.ndarray:
    """Waist-comfort angle α (rad) of pelvis positions (…, 3), ankle at (0, 0, −H).

    >>> float(tilt_angle(np.array([0.0, 1100.0, -1100.0]), 1100.0)) == np.pi / 2
    True
    """
    check_param("leg_length_mm", leg_length_mm, "mm", exclusiveMinimum=0)
    points = np.asarray(points_mm, dtype=float)
    return np.arctan2(np.hypot(points[..., 0], points[..., 1]), leg_length_mm + points[..., 2])


def hip_ankle_distance(points_mm: np.ndarray, leg_length_mm: float) -> np.ndarray:
    """Joint-comfort distance h (mm) from the ankle (0, 0, −H) to pelvis positions (…, 3).

    >>> float(hip_ankle_distance(np.zeros(3), 1100.0))
    1100.0
    """
    check_param("leg_length_mm", leg_length_mm, "mm", exclusiveMinimum=0)
    points = np.asarray(points_mm, dtype=float)
    return np.sqrt(
        points[..., 0] ** 2 + points[..., 1] ** 2 + (leg_length_mm + points[..., 2]) ** 2
    )


def knee_angle(h_mm: np.ndarray | float, thigh_mm: float, shank_mm: float) -> np.ndarray:
    """Knee angle δ (rad) between thigh and shank for a hip–ankle distance h (Eq. 33).

    h² = H1² + H2² − 2·H1·H2·cos δ; δ = π for a straight leg. Distances beyond reach (h ≥ H1 + H2)
    give π, below |H1 − H2| give 0.

    >>> round(float(knee_angle(1100.0 * np.sqrt(0.5), 550.0, 550.0)), 6)  # right angle
    1.570796
    """
    for name, value in (("thigh_mm", thigh_mm), ("shank_mm", shank_mm)):
        check_param(name, value, "mm", exclusiveMinimum=0)
    h = np.asarray(h_mm, dtype=float)
    cosine = (thigh_mm**2 + shank_mm**2 - h**2) / (2.0 * thigh_mm * shank_mm)
    return np.arccos(np.clip(cosine, -1.0, 1.0))


def max_norm_quadratic(
    c0: np.ndarray, c1: np.ndarray, c2: np.ndarray, width: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Exact maximum of |c0 + c1·u + c2·u²| over u in [0, width], for many vector quadratics.

    Parameters
    ----------
    c0, c1, c2 : arrays (…, axes)
        Vector coefficients.
    width : array (…)
        Interval lengths, non-negative.

    Returns
    -------
    (maximum, u_at) : arrays (…)

    >>> m, u = max_norm_quadratic(np.array([1.0]), np.array([0.0]), np.array([-1.0]), np.array(3.0))
    >>> float(m), float(u)  # |1 − u²| on [0, 3]: 8 at u = 3
    (8.0, 3.0)
    """
    width = np.asarray(width, dtype=float)
    if np.any(~np.isfinite(width)) or np.any(width < 0):
        raise InputError("width must be finite and non-negative")
    c0, c1, c2 = (np.asarray(v, dtype=float) for v in (c0, c1, c2))
    shape = np.broadcast_shapes(c0.shape[:-1], c1.shape[:-1], c2.shape[:-1], width.shape)
    width = np.broadcast_to(width, shape).ravel()
    # flat, coordinates first, so that sums over them add contiguous slabs
    a, b, c = (
        np.broadcast_to(v, (*shape, v.shape[-1])).reshape(-1, v.shape[-1]).T.copy()
        for v in (c0, c1, c2)
    )
    b *= width
    c *= width**2
    # q(s) = |a + b s + c s²|² on s in [0, 1]; q'(s)/2 = e3 s³ + e2 s² + e1 s + e0
    e3 = 2.0 * np.sum(c * c, axis=0)
    e2 = 3.0 * np.sum(b * c, axis=0)
    e1 = np.sum(b * b, axis=0) + 2.0 * np.sum(a * c, axis=0)
    e0 = np.sum(a * b, axis=0)

    def norm2(s: np.ndarray) -> np.ndarray:
        return np.sum((a + (b + c * s) * s) ** 2, axis=0)

    s_best = np.zeros(width.shape)
    best = norm2(s_best)
    q_end = norm2(np.ones(width.shape))
    s_best = np.where(q_end > best, 1.0, s_best)
    best = np.maximum(best, q_end)

    # a quartic with leading coefficient >= 0 has at most one interior local maximum: the root of
    # q' between q''s two roots r1 < r2, where q' falls from a local max to a local min
    disc = e2**2 - 3.0 * e3 * e1
    candidate = (e3 > 0) & (disc > 0)
    idx = np.nonzero(candidate)
    f3, f2, f1, f0 = e3[idx], e2[idx], e1[idx], e0[idx]
    root = np.sqrt(disc[idx])
    big = -(f2 + np.where(f2 >= 0, root, -root))  # stable roots of 3 f3 s² + 2 f2 s + f1
    with np.errstate(divide="ignore", invalid="ignore"):
        r_a, r_b = big / (3.0 * f3), f1 / big
    lo = np.clip(np.minimum(r_a, r_b), 0.0, 1.0)
    hi = np.clip(np.maximum(r_a, r_b), 0.0, 1.0)

    def cubic(x: np.ndarray) -> np.ndarray:
        return ((f3 * x + f2) * x + f1) * x + f0

    keep = (hi > lo) & (cubic(lo) > 0) & (cubic(hi) < 0)  # q' falls through zero: a local max
    idx = tuple(i[keep] for i in idx)
    f3, f2, f1, f0, lo, hi = f3[keep], f2[keep], f1[keep], f0[keep], lo[keep], hi[keep]
    s = 0.5 * (lo + hi)
    active = np.arange(s.size)  # safeguarded Newton (q' decreases on the bracket) until it settles
    for _ in range(_NEWTON_STEPS):
        x, g3, g2, g1 = s[active], f3[active], f2[active], f1[active]
        value = ((g3 * x + g2) * x + g1) * x + f0[active]
        low = np.where(value > 0, x, lo[active])
        high = np.where(value > 0, hi[active], x)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = x - value / ((3.0 * g3 * x + 2.0 * g2) * x + g1)
        step = np.where((step >= low) & (step <= high), step, 0.5 * (low + high))
        lo[active], hi[active], s[active] = low, high, step
        active = active[np.abs(step - x) > 1e-10]  # q is flat at its max: exact to rounding
        if not active.size:
            break
    every = (slice(None), *idx)
    q_in = np.sum((a[every] + (b[every] + c[every] * s) * s) ** 2, axis=0)
    better = q_in > best[idx]
    best[idx] = np.where(better, q_in, best[idx])
    s_best[idx] = np.where(better, s, s_best[idx])
    return np.sqrt(best).reshape(shape), (s_best * width).reshape(shape)


def jerk_max(spline: BSpline) -> tuple[float, float]:
    """Exact maximum of the jerk norm of a quintic B-spline (physical time), and its time (the
    earliest, where the maximum is reached twice).

    >>> from waistmodel.plan.bspline import quintic_bspline
    >>> from waistmodel.waistpath import ReferencePath
    >>> spline = quintic_bspline(ReferencePath(78.0, 102.5, 1100.0, 40.0).feature_points, 1, 1, 40)
    >>> round(jerk_max(spline)[0], 3)
    5.349
    """
    if not isinstance(spline, BSpline) or spline.k != 5:
        raise InputError("jerk_max needs a quintic BSpline (degree 5)")
    edges = np.unique(spline.t[spline.k : -spline.k])
    left, width = edges[:-1], np.diff(edges)
    mid = left + width / 2
    j3, j4, j5 = (np.atleast_2d(spline(mid, nu)).reshape(mid.size, -1) for nu in (3, 4, 5))
    half = (width / 2)[:, None]
    c0 = j3 - j4 * half + 0.5 * j5 * half**2  # re-expanded about each span's left end
    c1 = j4 - j5 * half
    maximum, u_at = max_norm_quadratic(c0, c1, 0.5 * j5, width)
    # a symmetric path reaches its maximum twice (t and T − t, equal to rounding): the earliest
    # span whose maximum is the largest to 1e-12 gives the time, so rounding cannot pick either
    best = int(np.argmax(maximum >= maximum.max() * (1 - 1e-12)))
    return float(maximum[best]), float(left[best] + u_at[best])


def spline_factors(
    spline: BSpline,
    leg_length_mm: float,
    thigh_fraction: float = 0.5,
) -> dict[str, float]:
    """All factors of one trajectory spline (physical time): j_max (exact), α_max, h range, knee
    angle range, peak speed and acceleration (dense samples per knot span, then a bounded 1-D
    refinement of each extremum).

    Returns a dict with ``j_max``, ``t_j_max_s``, ``alpha_max``, ``h_min``, ``h_max``,
    ``knee_angle_min``, ``knee_angle_max``, ``speed_max_mm_s``, ``accel_max_mm_s2`` (mm, rad, s).
    """
    check_param("leg_length_mm", leg_length_mm, "mm", exclusiveMinimum=0)
    check_setting("plan", "thigh_fraction", thigh_fraction)
    j_max, t_at = jerk_max(spline)
    edges = np.unique(spline.t[spline.k : -spline.k])
    fractions = np.arange(_SAMPLES_PER_SPAN) / _SAMPLES_PER_SPAN
    t = np.append((edges[:-1, None] + np.diff(edges)[:, None] * fractions).ravel(), edges[-1])

    def alpha(x: np.ndarray) -> np.ndarray:
        return tilt_angle(spline(x), leg_length_mm)

    def distance(x: np.ndarray) -> np.ndarray:
        return hip_ankle_distance(spline(x), leg_length_mm)

    def speed(x: np.ndarray) -> np.ndarray:
        return np.linalg.norm(spline(x, 1), axis=-1)

    def accel(x: np.ndarray) -> np.ndarray:
        return np.linalg.norm(spline(x, 2), axis=-1)

    position = spline(t)  # sampled once for α and both ends of the h range
    sampled_h = hip_ankle_distance(position, leg_length_mm)
    h_min = -_refined_max(lambda x: -distance(x), t, -sampled_h)
    h_max = _refined_max(distance, t, sampled_h)
    thigh = thigh_fraction * leg_length_mm
    shank = leg_length_mm - thigh
    return {
        "j_max": j_max,
        "t_j_max_s": t_at,
        "alpha_max": _refined_max(alpha, t, tilt_angle(position, leg_length_mm)),
        "h_min": h_min,
        "h_max": h_max,
        "knee_angle_min": float(knee_angle(h_min, thigh, shank)),
        "knee_angle_max": float(knee_angle(h_max, thigh, shank)),
        "speed_max_mm_s": _refined_max(speed, t),
        "accel_max_mm_s2": _refined_max(accel, t),
    }


def grid_factors(
    breaks: np.ndarray,
    coefficients: np.ndarray,
    duration_s: float,
    leg_length_mm: float,
    motion_limits: bool = False,
) -> dict[str, np.ndarray]:
    """Factors of many splines at once from their knot-span polynomials (normalised time τ).

    ``breaks`` (n, spans + 1) and ``coefficients`` (n, spans, 6, 3) as returned by
    :func:`waistmodel.plan.bspline.span_coefficients`. j_max is exact. α_max, h_min, h_max (and,
    with ``motion_limits``, the peak speed and acceleration) take the extreme of samples on every
    span, then Newton steps on the exact span polynomial about that sample.

    Returns arrays (n,) keyed ``j_max``, ``alpha_max``, ``h_min``, ``h_max`` and, with
    ``motion_limits``, ``speed_max_mm_s`` and ``accel_max_mm_s2``.
    """
    grid = GridFactors(breaks, coefficients, duration_s, leg_length_mm, motion_limits)
    return {"j_max": grid.j_max, **grid.constraint_factors()}


class GridFactors:
    """:func:`grid_factors` in two steps: j_max of every spline on construction, the span
    samples and the factors the constraints bound (α_max, h range, motion peaks) on demand for
    all splines or a subset of rows. Every step treats each spline on its own (the samples'
    matrix product too: each of its elements is one dot product), so a subset's values are
    exactly those of the full evaluation (the plan of a corner of the amplitude box only needs
    them for the splines of smallest j_max, up to the first feasible one)."""

    def __init__(
        self,
        breaks: np.ndarray,
        coefficients: np.ndarray,
        duration_s: float,
        leg_length_mm: float,
        motion_limits: bool = False,
    ) -> None:
        check_param("leg_length_mm", leg_length_mm, "mm", exclusiveMinimum=0)
        check_param("duration_s", duration_s, "s", exclusiveMinimum=0)
        coefficients = np.asarray(coefficients, dtype=float)
        width = np.diff(np.asarray(breaks, dtype=float), axis=1)  # (n, spans)
        c3, c4, c5 = coefficients[:, :, 3], coefficients[:, :, 4], coefficients[:, :, 5]
        jerk, _ = max_norm_quadratic(6.0 * c3, 24.0 * c4, 60.0 * c5, width)
        self.duration_s = duration_s
        self.j_max = jerk.max(axis=1) / duration_s**3
        self.lift = np.array([0.0, 0.0, leg_length_mm])  # relative to the ankle (0, 0, −H)
        self.motion_limits = motion_limits
        self._width, self._coefficients = width, coefficients

    def constraint_factors(self, rows: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """α_max, h_min, h_max (and the motion peaks) of all splines, or of ``rows`` (indices)."""
        width, coefficients, lift = self._width, self._coefficients, self.lift
        if rows is not None:  # every step is per spline: a subset's rows are the full ones
            width, coefficients = width[rows], coefficients[rows]
        # each span as a polynomial in s = u / width in [0, 1]; samples at s = i/m and s = 1
        scale = np.ones((*width.shape, 6))
        for k in range(1, 6):
            scale[..., k] = scale[..., k - 1] * width
        position = coefficients * scale[..., None]
        samples = _span_samples(position, lift)
        result = {}
        rho2 = samples[0] * samples[0] + samples[1] * samples[1]
        w2 = samples[2] * samples[2]
        tan2 = _polished_extreme(rho2 / w2, position, _tan2_alpha, lift, 1.0)
        result["alpha_max"] = np.arctan(np.sqrt(tan2))
        below = np.any(samples[2] <= 0.0, axis=1)  # pelvis below the ankle: α > π/2, tan² fails
        if below.any():
            result["alpha_max"][below] = np.arctan2(np.sqrt(rho2[below]), samples[2][below]).max(1)
        h2 = rho2 + w2
        result["h_min"] = np.sqrt(_polished_extreme(h2, position, _norm2, lift, -1.0))
        result["h_max"] = np.sqrt(_polished_extreme(h2, position, _norm2, lift, 1.0))
        if self.motion_limits:
            velocity = _s_derivative(position) / width[:, :, None, None]  # d/dτ, still in s
            accel = _s_derivative(velocity) / width[:, :, None, None]
            for key, coef, power in (
                ("speed_max_mm_s", velocity, 1),
                ("accel_max_mm_s2", accel, 2),
            ):
                score = _norm2(_span_samples(coef, np.zeros(3)))[0]
                peak2 = _polished_extreme(score, coef, _norm2, np.zeros(3), 1.0)
                result[key] = np.sqrt(peak2) / self.duration_s**power
        return result


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot product over the FIRST axis (coordinates first: contiguous slabs)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _s_derivative(coef: np.ndarray) -> np.ndarray:
    """Derivative of per-span polynomials (n, spans, k, 3) (ascending powers) in their variable."""
    return coef[:, :, 1:] * np.arange(1, coef.shape[2])[:, None]


def _tan2_alpha(p: np.ndarray, v: np.ndarray | None = None, a: np.ndarray | None = None) -> list:
    """tan²α = (X² + Y²)/Z² of lifted positions p (coordinates first) and, given v and a, its
    two derivatives."""
    num, w = p[0] ** 2 + p[1] ** 2, p[2]
    if v is None or a is None:
        return [num / w**2]
    num1 = 2 * (p[0] * v[0] + p[1] * v[1])
    num2 = 2 * (v[0] ** 2 + v[1] ** 2 + p[0] * a[0] + p[1] * a[1])
    w1, w2 = v[2], a[2]
    return [
        num / w**2,
        num1 / w**2 - 2 * num * w1 / w**3,
        num2 / w**2 - 4 * num1 * w1 / w**3 - 2 * num * w2 / w**3 + 6 * num * w1**2 / w**4,
    ]


def _norm2(p: np.ndarray, v: np.ndarray | None = None, a: np.ndarray | None = None) -> list:
    """|p|² (coordinates first) and, given v and a, its two derivatives."""
    if v is None or a is None:
        return [_dot(p, p)]
    return [_dot(p, p), 2 * _dot(p, v), 2 * (_dot(v, v) + _dot(p, a))]


def _span_samples(coef: np.ndarray, lift: np.ndarray) -> np.ndarray:
    """Per-span polynomials (n, spans, k, 3) in s at s = i/m (i < m) and s = 1, plus ``lift``:
    shape (3, n, spans · (m + 1)), coordinates first."""
    n, spans, k, _ = coef.shape
    m = _GRID_SAMPLES_PER_SPAN
    s = np.append(np.arange(m) / m, 1.0)
    flat = coef.transpose(3, 0, 1, 2).reshape(-1, k)  # (3 · n · spans, k)
    values = (flat @ (s[:, None] ** np.arange(k)).T).reshape(3, n, spans * (m + 1))
    values += lift[:, None, None]
    return values


def _polished_extreme(
    score: np.ndarray, coef: np.ndarray, objective: Callable, lift: np.ndarray, sign: float
) -> np.ndarray:
    """Max (sign = 1) or min (sign = −1) per row of objective(p + lift) over every span.

    ``score`` (n, spans · (m + 1)): the objective at the samples of :func:`_span_samples`;
    ``coef`` (n, spans, k, 3): the span polynomials in s. The best sample is polished by Newton
    steps on the exact polynomial within one sample step; the result is always an attained value.
    """
    m = _GRID_SAMPLES_PER_SPAN
    n, spans, k, _ = coef.shape
    score = (sign * score).reshape(n, spans, m + 1)
    score[:, :-1, m] = -np.inf  # s = 1 of a span is s = 0 of the next: count it once
    flat_best = np.argmax(score.reshape(n, -1), axis=1)
    span, sample = np.divmod(flat_best, m + 1)
    rows = np.arange(n)
    best = score[rows, span, sample]
    chosen = np.ascontiguousarray(coef[rows, span].transpose(1, 2, 0))  # (k, 3, n)
    chain = [chosen, chosen[1:] * np.arange(1, k)[:, None, None]]
    chain.append(chain[1][1:] * np.arange(1, k - 1)[:, None, None])

    def at(order: int, x: np.ndarray) -> np.ndarray:
        """Derivative ``order`` of the chosen polynomials at x (n,): shape (3, n)."""
        c = chain[order]
        value = c[-1]
        for j in range(c.shape[0] - 2, -1, -1):
            value = value * x + c[j]
        return value

    s0 = sample / m
    x = s0.copy()
    for _ in range(_NEWTON_STEPS_SAMPLED):
        f = objective(at(0, x) + lift[:, None], at(1, x), at(2, x))
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(sign * f[2] < 0, -f[1] / f[2], 0.0)
        x = np.clip(x + np.nan_to_num(step), s0 - 1.0 / m, s0 + 1.0 / m)
    polished = sign * objective(at(0, x) + lift[:, None])[0]
    polished = np.where(np.isfinite(polished), polished, -np.inf)
    return sign * np.maximum(best, polished)


def _refined_max(
    fun: Callable[[np.ndarray], np.ndarray], t: np.ndarray, values: np.ndarray | None = None
) -> float:
    """Maximum of a smooth scalar function sampled at ``t`` (``values``: fun(t) if known),
    refined between the neighbours."""
    if values is None:
        values = fun(t)
    i = int(np.argmax(values))
    lo, hi = t[max(i - 1, 0)], t[min(i + 1, t.size - 1)]
    best = float(values[i])
    if hi > lo:
        found = minimize_scalar(
            lambda x: -float(fun(np.array([x]))[0]),
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 1e-10 * (t[-1] - t[0])},
        )
        best = max(best, -float(found.fun))
    return best
