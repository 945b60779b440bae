"""The marker signals before the pelvis centre is taken: the trial's length checked
(:func:`check_length`), its edges trimmed to the frames where every waist marker is seen
(:func:`trim_edges`; never extrapolated), runs of missing samples, the cubic-spline fill of short
gaps (``scipy.interpolate.CubicSpline``, not-a-knot ends), the rigid-body rebuild of one waist
marker from the other three (:func:`rebuild_rigid`, :func:`rebuild_long_gaps`; refused with three
markers), and the zero-lag Butterworth low-pass (``scipy.signal.butter`` as second-order sections,
run by ``scipy.signal.sosfiltfilt``). Pure computation, used by :mod:`waistmodel.ingest.pelvis`.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.signal import butter, sosfiltfilt

from waistmodel.errors import InputError
from waistmodel.ingest.capture import Capture

__all__ = [
    "MIN_TRIAL_S",
    "check_length",
    "fill_short_gaps",
    "lowpass",
    "marker_named",
    "nan_runs",
    "rebuild_long_gaps",
    "rebuild_rigid",
    "trim_edges",
]

#: the shortest trial (s of frames with every waist marker) the pelvis stage works on
MIN_TRIAL_S = 2.0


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


def lowpass(
    values: np.ndarray,
    rate_hz: float,
    cutoff_hz: float | None,
    order_total: int,
    *,
    copy: bool = True,
) -> np.ndarray:
    """Zero-lag Butterworth low-pass along axis 0: order ``order_total/2`` run forward and back.

    ``cutoff_hz=None`` returns a copy unfiltered. NaN rows at either end are left out of the filter
    and stay NaN. ``copy=False``: ``values`` (float64) is filtered in place and returned. Each
    column is filtered on its own (the filter's temporary arrays are one column long), exactly
    as the whole array along axis 0 would be.
    """
    values = np.array(values, dtype=float) if copy else values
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
    if segment.ndim != 2:
        values[first : last + 1] = sosfiltfilt(sos, segment, axis=0, padlen=padlen)
        return values
    for column in range(segment.shape[1]):
        segment[:, column] = sosfiltfilt(sos, segment[:, column], padlen=padlen)
    return values


def marker_named(waist_roles: dict[str, str], m: int) -> str:
    role = list(waist_roles)[m]
    return f"waist marker {waist_roles[role]!r} ({role})"


def rebuild_long_gaps(
    waist: np.ndarray,
    filled: np.ndarray,
    rate: float,
    waist_roles: dict[str, str],
    settings: dict,
    name: object,
    offset: int = 0,
) -> list[dict]:
    """Rebuild, in place, each waist marker's interior gap from the other three (rigid body).

    ``filled`` is updated; returns one record per rebuilt gap (times in the file's time, the
    trimmed-off ``offset`` frames counted). Refuses gaps longer than ``max_rebuild_s`` and gaps
    during which another waist marker is missing too; with three waist markers (a sacral marker)
    nothing can be rebuilt, and every gap the fill left is refused.
    """
    k = waist.shape[1]
    n = waist.shape[0]
    missing = np.isnan(waist).any(axis=2)
    complete = np.flatnonzero(~missing.any(axis=1))
    max_rebuild_s = settings["max_rebuild_s"]
    rebuilt = []
    for m in range(k):
        for start, stop in nan_runs(missing[:, m]):
            if start == 0 or stop == n:
                continue  # trial ends are never extrapolated (they are trimmed before)
            duration = (stop - start) / rate
            where = f"{marker_named(waist_roles, m)} from t = {(offset + start) / rate:.2f} s"
            if k == 3:
                raise InputError(
                    f"{name}: {where} is missing for {duration:.2f} s, longer than the gap fill "
                    f"max_gap_s = {settings['max_gap_s']:g} s; with three pelvis markers (a "
                    "sacral marker) a missing one cannot be rebuilt from the other two; trim "
                    "the trial, raise max_gap_s, or record the four pelvis corners"
                )
            if duration > max_rebuild_s:
                raise InputError(
                    f"{name}: {where} is missing for {duration:.2f} s, longer than "
                    f"the fill limit max_rebuild_s = {max_rebuild_s:g} s; trim the trial or "
                    "raise the limit"
                )
            if np.delete(missing[start:stop], m, axis=1).any():
                raise InputError(
                    f"{name}: {where} is missing for {duration:.2f} s while another "
                    "waist marker is missing too; a rigid-body rebuild needs the other three"
                )
            # the marker's place on the pelvis is taken from the frames near the gap
            near = complete[np.abs(complete - (start + stop) / 2) <= max(2 * rate, stop - start)]
            near = near if near.size >= 3 else complete
            if near.size < 3:
                raise InputError(f"{name}: too few frames with all four waist markers to rebuild")
            rebuild_rigid(waist, m, np.arange(start, stop), near)
            filled[start:stop] = True
            rebuilt.append(
                {
                    "marker": waist_roles[list(waist_roles)[m]],
                    "start_s": (offset + start) / rate,
                    "duration_s": duration,
                }
            )
    return rebuilt


def check_length(capture: Capture, settings: dict) -> None:
    """Refuse a trial too short for the pelvis stage, saying how long it is and what it needs."""
    n, rate = capture.n_frames, capture.rate_hz
    if n >= MIN_TRIAL_S * rate:
        return
    raise InputError(
        f"{capture.path}: the trial is too short: {n} frame{'s' * (n != 1)} ({n / rate:.2f} s "
        f"at {rate:g} Hz); the pelvis stage needs at least {MIN_TRIAL_S:g} s with every waist "
        f"marker (the standing window alone is min_standing_s = {settings['min_standing_s']:g} "
        "s, and its start is judged over 0.5 s); record a longer trial"
    )


def trim_edges(waist: np.ndarray, waist_roles: dict[str, str], rate: float, name: object) -> dict:
    """The frames kept: from the first to the last frame where every waist marker is seen (gaps
    at the trial's ends are never extrapolated; they are trimmed). Returns the trim record
    ``{"first", "stop", "start_frames", "start_s", "end_frames", "end_s"}``; refuses a marker
    never seen, and a trim that leaves less than :data:`MIN_TRIAL_S`."""
    n, k = waist.shape[:2]
    seen = ~np.isnan(waist).any(axis=2)
    for m in range(k):
        if not seen[:, m].any():
            raise InputError(
                f"{name}: {marker_named(waist_roles, m)} is missing in every frame; check the "
                "labelling or map the waist markers with --markers"
            )
    lead = [int(np.argmax(seen[:, m])) for m in range(k)]
    trail = [int(np.argmax(seen[::-1, m])) for m in range(k)]
    first, stop = max(lead), n - max(trail)
    if not stop - first >= MIN_TRIAL_S * rate:
        worst = max(range(k), key=lambda m: lead[m] + trail[m])
        ends = [f"from the start to t = {lead[worst] / rate:.2f} s"] * bool(lead[worst])
        ends += [f"over the last {trail[worst] / rate:.2f} s"] * bool(trail[worst])
        raise InputError(
            f"{name}: fewer than {MIN_TRIAL_S:g} s with every waist marker seen "
            f"({max(stop - first, 0) / rate:.2f} s from the first to the last frame with all of "
            f"them); {marker_named(waist_roles, worst)} is missing in "
            f"{100 * (lead[worst] + trail[worst]) / n:.0f} % of the frames "
            f"({' and '.join(ends)}); check the labelling or map the waist markers with --markers"
        )
    return {
        "first": first,
        "stop": stop,
        "start_frames": first,
        "start_s": first / rate,
        "end_frames": n - stop,
        "end_s": (n - stop) / rate,
    }
