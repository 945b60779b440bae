"""Clearance between the four cables (README, "Cable schedule"): the minimum 3-D distance between
every pair of cable segments (leaving point a_i or T_i to attachment B_i), in closed form and
vectorised over samples and the six pairs at once.
"""

from __future__ import annotations

import itertools

import numpy as np

from waistmodel.cables.kinematics import N_CABLES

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
    p1, p2 = start[:, _FIRST], start[:, _SECOND]  # (n,6,3)
    d1, d2 = end[:, _FIRST] - p1, end[:, _SECOND] - p2
    r = p1 - p2
    a = np.einsum("npk,npk->np", d1, d1)
    e = np.einsum("npk,npk->np", d2, d2)
    b = np.einsum("npk,npk->np", d1, d2)
    c = np.einsum("npk,npk->np", d1, r)
    f = np.einsum("npk,npk->np", d2, r)
    denom = a * e - b * b
    parallel = denom <= 1e-12 * a * e
    s = np.where(parallel, 0.0, np.clip((b * f - c * e) / np.where(parallel, 1.0, denom), 0, 1))
    t = (b * s + f) / e
    s = np.where(
        t < 0.0, np.clip(-c / a, 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / a, 0.0, 1.0), s)
    )
    t = np.clip(t, 0.0, 1.0)
    gap = r + s[..., None] * d1 - t[..., None] * d2
    return np.sqrt(np.einsum("npk,npk->np", gap, gap))
