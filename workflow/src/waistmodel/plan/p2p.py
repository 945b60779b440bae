"""Point-to-point planning through the feature points (paper §3.1, Eqs. 6–15).

Per segment and per axis: a quintic polynomial (Eqs. 6–10) with position, velocity and
acceleration given at both ends, or a cycloid (Eqs. 11–15), which is rest-to-rest by construction.
The quintic has two boundary modes: ``rest`` (v = a = 0 at every via point) and ``reference``
(interior v and a taken from the reference path; at its corners t1 and t2, the mean of the two
one-sided values; v = a = 0 at both ends).

Each plan is evaluable as ``plan(t_s, nu)`` (nu = 0…3: position, velocity, acceleration, jerk), like
scipy's ``PPoly`` and ``BSpline``; at a via point the segment that starts there is used, at T the
last one.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PPoly

from waistmodel.errors import InputError
from waistmodel.settings import check_param
from waistmodel.waistpath import ReferencePath

__all__ = [
    "QUINTIC_MODES",
    "CycloidTrajectory",
    "cycloid_p2p",
    "cycloid_plan",
    "quintic_coefficients",
    "quintic_p2p",
    "quintic_plan",
    "reference_states",
]

QUINTIC_MODES = ("rest", "reference")


def quintic_coefficients(
    q0: np.ndarray,
    q1: np.ndarray,
    duration_s: float,
    v0: np.ndarray | float = 0.0,
    v1: np.ndarray | float = 0.0,
    a0: np.ndarray | float = 0.0,
    a1: np.ndarray | float = 0.0,
) -> np.ndarray:
    """Coefficients c0…c5 (ascending powers of the local time u in [0, duration_s]) of the quintic
    with position, velocity and acceleration (q0, v0, a0) at u = 0 and (q1, v1, a1) at the end.

    Arguments broadcast (e.g. one value per axis); the result has shape (6, ...).

    >>> c = quintic_coefficients(0.0, 1.0, 1.0)
    >>> c.round(6).tolist()  # 10 u³ − 15 u⁴ + 6 u⁵
    [0.0, 0.0, 0.0, 10.0, -15.0, 6.0]
    """
    check_param("duration_s of a quintic segment", duration_s, "s", exclusiveMinimum=0)
    q0, q1, v0, v1, a0, a1 = np.broadcast_arrays(
        *(np.asarray(v, float) for v in (q0, q1, v0, v1, a0, a1))
    )
    d = float(duration_s)
    h = q1 - q0
    c3 = (20 * h - (8 * v1 + 12 * v0) * d - (3 * a0 - a1) * d**2) / (2 * d**3)
    c4 = (-30 * h + (14 * v1 + 16 * v0) * d + (3 * a0 - 2 * a1) * d**2) / (2 * d**4)
    c5 = (12 * h - 6 * (v1 + v0) * d + (a1 - a0) * d**2) / (2 * d**5)
    return np.stack([q0, v0, a0 / 2.0, c3, c4, c5])


def _check_via(times_s: np.ndarray, points_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    times = np.asarray(times_s, dtype=float)
    points = np.asarray(points_mm, dtype=float)
    if times.ndim != 1 or times.size < 2 or not np.all(np.isfinite(times)):
        raise InputError("times_s must be a 1-D array of at least two finite via-point times")
    if np.any(np.diff(times) <= 0):
        raise InputError(f"times_s must be strictly increasing, got {times.tolist()}")
    if points.ndim != 2 or points.shape[0] != times.size or not np.all(np.isfinite(points)):
        raise InputError(
            f"points_mm must be a finite ({times.size}, n_axes) array, one row per via time; "
            f"got shape {points.shape}"
        )
    return times, points


def quintic_p2p(
    times_s: np.ndarray,
    points_mm: np.ndarray,
    velocities_mm_s: np.ndarray | None = None,
    accelerations_mm_s2: np.ndarray | None = None,
) -> PPoly:
    """Piecewise quintic through ``points_mm`` (n, axes) at ``times_s`` (n,), as a
    ``scipy.interpolate.PPoly``.

    ``velocities_mm_s`` and ``accelerations_mm_s2`` (n, axes) give v and a at every via point;
    ``None`` means zero (rest at every via point).

    >>> plan = quintic_p2p([0.0, 1.0, 3.0], [[0.0], [1.0], [0.0]])
    >>> plan([0.0, 1.0, 3.0]).ravel().tolist(), plan([1.0], 1).ravel().tolist()
    ([0.0, 1.0, 0.0], [0.0])
    """
    times, points = _check_via(times_s, points_mm)
    zeros = np.zeros_like(points)
    vel = zeros if velocities_mm_s is None else np.asarray(velocities_mm_s, dtype=float)
    acc = zeros if accelerations_mm_s2 is None else np.asarray(accelerations_mm_s2, dtype=float)
    for name, value in (("velocities_mm_s", vel), ("accelerations_mm_s2", acc)):
        if value.shape != points.shape or not np.all(np.isfinite(value)):
            raise InputError(f"{name} must be a finite array of shape {points.shape}")
    segments = [
        quintic_coefficients(
            points[i],
            points[i + 1],
            times[i + 1] - times[i],
            vel[i],
            vel[i + 1],
            acc[i],
            acc[i + 1],
        )
        for i in range(times.size - 1)
    ]
    ascending = np.stack(segments, axis=1)  # (6, segments, axes)
    return PPoly(ascending[::-1], times, extrapolate=False)


class CycloidTrajectory:
    """Per-segment cycloid through via points: q0 + Δq·(s − sin(2πs)/(2π)), s = (t − t0)/Δt.

    Velocity and acceleration are zero at every via point; the jerk is ±4π²·Δq/Δt³ there.
    """

    def __init__(self, times_s: np.ndarray, points_mm: np.ndarray) -> None:
        self.x, self.points = _check_via(times_s, points_mm)

    def __call__(self, t_s: np.ndarray | float, nu: int = 0) -> np.ndarray:
        """Derivative ``nu`` (0…3) at ``t_s``, shape (len(t_s), axes)."""
        if nu not in (0, 1, 2, 3):
            raise InputError(f"nu must be 0, 1, 2 or 3, got {nu}")
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        if np.any(t < self.x[0]) or np.any(t > self.x[-1]):
            raise InputError(f"t_s must lie within [{self.x[0]:g}, {self.x[-1]:g}] s")
        seg = np.clip(np.searchsorted(self.x, t, side="right") - 1, 0, self.x.size - 2)
        span = (self.x[seg + 1] - self.x[seg])[:, None]
        rise = self.points[seg + 1] - self.points[seg]
        phase = 2 * np.pi * ((t - self.x[seg])[:, None] / span)
        if nu == 0:
            return self.points[seg] + rise * (phase - np.sin(phase)) / (2 * np.pi)
        shape = (1.0 - np.cos(phase), 2 * np.pi * np.sin(phase), 4 * np.pi**2 * np.cos(phase))
        return rise * shape[nu - 1] / span**nu


def cycloid_p2p(times_s: np.ndarray, points_mm: np.ndarray) -> CycloidTrajectory:
    """Per-segment cycloid through ``points_mm`` (n, axes) at ``times_s`` (n,).

    >>> plan = cycloid_p2p([0.0, 2.0], [[0.0], [1.0]])
    >>> plan([0.0, 1.0, 2.0]).ravel().round(6).tolist()
    [0.0, 0.5, 1.0]
    """
    return CycloidTrajectory(times_s, points_mm)


def reference_states(reference: ReferencePath) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration at A1…A7 for the quintic ``reference`` mode, each (7, 3).

    Interior via points take the reference path's values; at its corners (A2 at t1, A6 at t2) the
    mean of the two one-sided values; the ends are at rest.
    """
    times = reference.via_times_s
    states = []
    for nu in (1, 2):
        left = reference.evaluate(times, nu=nu, side="left")
        right = reference.evaluate(times, nu=nu, side="right")
        state = 0.5 * (left + right)
        state[[0, -1]] = 0.0
        states.append(state)
    return states[0], states[1]


def quintic_plan(reference: ReferencePath, mode: str = "rest") -> PPoly:
    """The quintic point-to-point plan through A1…A7 at the reference path's via times.

    >>> ref = ReferencePath(78.0, 102.5, 1100.0, 40.0, 1.0)
    >>> plan = quintic_plan(ref, "reference")
    >>> bool(np.allclose(plan(ref.via_times_s), ref.feature_points))
    True
    """
    if mode not in QUINTIC_MODES:
        raise InputError(f"quintic mode must be one of {', '.join(QUINTIC_MODES)}, got {mode!r}")
    if mode == "rest":
        return quintic_p2p(reference.via_times_s, reference.feature_points)
    velocities, accelerations = reference_states(reference)
    return quintic_p2p(reference.via_times_s, reference.feature_points, velocities, accelerations)


def cycloid_plan(reference: ReferencePath) -> CycloidTrajectory:
    """The cycloid point-to-point plan through A1…A7 at the reference path's via times."""
    return cycloid_p2p(reference.via_times_s, reference.feature_points)
