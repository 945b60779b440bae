"""Clearance between the four cables (docs: Robot): the minimum 3-D distance between
every pair of cable segments (leaving point a_i or T_i to attachment B_i), in closed form and
vectorised over samples and the six pairs at once.
"""

from __future__ import annotations

import itertools

import numpy as np

from waistmodel.cables.kinematics import N_CABLES, Vector, dot, norm_sq

__all__ = ["PAIRS", "segment_distances"]

PAIRS = tuple(itertools.combinations(range(N_CABLES), 2))
"""The six cable pairs (0-based), in the order of :func:`segment_distances`' columns."""

_FIRST = np.array([i for i, _ in PAIRS])
_SECOND = np.array([j for _, j in PAIRS])


def segment_distances(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Minimum distance (n, 6) between the segments of every cable pair (:data:`PAIRS`).

    Segment i runs from ``start[:, i]`` to ``end[:, i]`` (arrays (n, 4, 3), mm). The closest
    points ``P1 + s d1`` and ``P2 + t d2`` (s, t in [0, 1]) in closed form (Ericson, *Real-Time
    Collision Detection*, §5.1.9): the unconstrained s clamped to [0, 1], t from s and, where t
    leaves [0, 1], t clamped and s solved again; parallel segments take s = 0 first. Segments of
    zero length are not allowed (a cable always has length).

    Examples
    --------
    >>> start = np.array([[[0, 0, 0], [0, 1, 1], [5, 0, 0], [9, 9, 9]]], dtype=float)
    >>> end = np.array([[[2, 0, 0], [0, -1, 1], [6, 0, 0], [9, 9, 8]]], dtype=float)
    >>> segment_distances(start, end)[0, 0]  # cables 1 and 2 cross 1 mm apart
    np.float64(1.0)
    """
    start, end = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    distances = segment_distances_by_component(
        tuple(start[..., k].T for k in range(3)), tuple(end[..., k].T for k in range(3))
    )
    return distances.T.copy()


def segment_distances_by_component(start: Vector, end: Vector) -> np.ndarray:
    """:func:`segment_distances`, cable-major: the segments' ends by their components, each
    broadcasting to (4, n) (a (4, 1) column for points fixed at every sample, such as the
    leaving points without pulleys) -> distances (6, n)."""
    p1 = tuple(x[_FIRST] for x in start)  # (6, n) or (6, 1)
    p2 = tuple(x[_SECOND] for x in start)
    d1 = tuple(x[_FIRST] - p for x, p in zip(end, p1, strict=True))
    d2 = tuple(x[_SECOND] - p for x, p in zip(end, p2, strict=True))
    r = tuple(u - v for u, v in zip(p1, p2, strict=True))
    a, e, b = norm_sq(d1), norm_sq(d2), dot(d1, d2)
    c, f = dot(d1, r), dot(d2, r)
    denom = a * e - b * b
    parallel = denom <= 1e-12 * a * e
    s = np.where(parallel, 0.0, np.clip((b * f - c * e) / np.where(parallel, 1.0, denom), 0, 1))
    t = (b * s + f) / e
    s = np.where(
        t < 0.0, np.clip(-c / a, 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / a, 0.0, 1.0), s)
    )
    t = np.clip(t, 0.0, 1.0)
    gap = tuple(rk + s * u - t * v for rk, u, v in zip(r, d1, d2, strict=True))
    return np.sqrt(norm_sq(gap))
