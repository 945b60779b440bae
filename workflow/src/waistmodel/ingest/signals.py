"""The marker signals before the pelvis centre is taken: runs of missing samples, the cubic-spline
fill of short gaps (``scipy.interpolate.CubicSpline``, not-a-knot ends; never extrapolated at the
trial's ends), the rigid-body rebuild of one waist marker from the other three, and the zero-lag
Butterworth low-pass (``scipy.signal.butter`` as second-order sections, run by
``scipy.signal.sosfiltfilt``). Pure computation, used by :mod:`waistmodel.ingest.pelvis`.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.signal import butter, sosfiltfilt

from waistmodel.errors import InputError

__all__ = ["fill_short_gaps", "lowpass", "nan_runs", "rebuild_rigid"]


def nan_runs(missing: np.ndarray) -> np.ndarray:
    """Start (inclusive) and stop (exclusive) indices of the runs of True in a 1-D mask.

    >>> nan_runs(np.array([False, True, True, False, True])).tolist()
    [[1, 3], [4, 5]]
    """
    padded = np.concatenate([[False], np.asarray(missing, bool), [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return edges.reshape(-1, 2)


def fill_short_gaps(values: np.ndarray, max_gap_frames: int) -> tuple[np.ndarray, np.ndarray]:
    """Fill interior NaN runs of at most ``max_gap_frames`` frames by cubic spline.

    ``values`` is (n_frames, k) with NaN where missing (a marker's three coordinates go missing
    together). Runs touching either end of the trial are never extrapolated. Returns the filled
    copy and the (n_frames,) mask of filled frames.
    """
    values = np.array(values, dtype=float)
    missing = np.isnan(values).any(axis=1)
    filled = np.zeros(values.shape[0], dtype=bool)
    runs = nan_runs(missing)
    if runs.size == 0:
        return values, filled
    interior = (runs[:, 0] > 0) & (runs[:, 1] < values.shape[0])
    short = runs[interior & (runs[:, 1] - runs[:, 0] <= max_gap_frames)]
    if short.size == 0:
        return values, filled
    known = np.flatnonzero(~missing)
    frames = np.concatenate([np.arange(start, stop) for start, stop in short])
    values[frames] = CubicSpline(known, values[known], axis=0)(frames)
    filled[frames] = True
    return values, filled


def _local_frames(p1: np.ndarray, p2: np.ndarray, p3: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Origin (n, 3) and orthonormal axes (n, 3, 3: rows e1, e2, e3) of triangles p1 p2 p3."""
    origin = (p1 + p2 + p3) / 3.0
    e1 = p2 - p1
    e1 /= np.linalg.norm(e1, axis=-1, keepdims=True)
    e3 = np.cross(p2 - p1, p3 - p1)
    e3 /= np.linalg.norm(e3, axis=-1, keepdims=True)
    e2 = np.cross(e3, e1)
    return origin, np.stack([e1, e2, e3], axis=1)


def rebuild_rigid(
    waist: np.ndarray, target: int, frames: np.ndarray, reference: np.ndarray
) -> None:
    """Rebuild waist marker ``target`` at ``frames`` from the other three, in place.

    ``waist`` is (n_frames, 4, 3). The marker's position in the triangle frame of the other three is
    averaged over the ``reference`` frames (all four present) and carried into the gap.
    """
    others = [m for m in range(4) if m != target]
    origin, axes = _local_frames(*(waist[reference, m] for m in others))
    local = np.einsum("nij,nj->ni", axes, waist[reference, target] - origin).mean(axis=0)
    origin, axes = _local_frames(*(waist[frames, m] for m in others))
    waist[frames, target] = origin + np.einsum("nji,j->ni", axes, local)


def lowpass(values: np.ndarray, rate_hz: float, cutoff_hz: float | None, order_total: int):
    """Zero-lag Butterworth low-pass along axis 0: order ``order_total/2`` run forward and back.

    ``cutoff_hz=None`` returns a copy unfiltered. NaN rows at either end are left out of the filter
    and stay NaN.
    """
    values = np.array(values, dtype=float)
    if cutoff_hz is None:
        return values
    if not 0 < cutoff_hz < rate_hz / 2:
        raise InputError(
            f"lowpass_hz {cutoff_hz:g} must lie between 0 and half the frame rate "
            f"{rate_hz / 2:g} Hz"
        )
    valid = ~np.isnan(values.reshape(values.shape[0], -1)).any(axis=1)
    if not valid.any():
        return values
    first, last = np.flatnonzero(valid)[[0, -1]]
    sos = butter(order_total // 2, cutoff_hz, btype="low", fs=rate_hz, output="sos")
    segment = values[first : last + 1]
    if np.isnan(segment).any():  # interior gaps were refused earlier; guard against misuse
        raise InputError("cannot low-pass a signal with interior gaps; fill them first")
    padlen = min(3 * (2 * len(sos) + 1), segment.shape[0] - 1)
    values[first : last + 1] = sosfiltfilt(sos, segment, axis=0, padlen=padlen)
    return values
