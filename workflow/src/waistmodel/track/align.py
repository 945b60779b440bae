"""Aligning a recorded signal to the schedule (:func:`align`), judging every recorded sample
against the schedule at its time (:func:`judged_samples`), reading the recording at the schedule's
times (:func:`sample_at`) and the longest gap between its samples (:func:`longest_gap`).

A recording has its own clock (seconds from its first sample). The offset τ is the time on that
clock at which the schedule's t = 0 falls: the recorded sample at time t_k is compared with the
schedule at ``t_k - τ``, interpolated linearly between the schedule's samples. τ minimises the
mean squared difference over the recorded samples inside the schedule's span: first at every
step of a coarse grid over the whole recording (every shift that leaves at least half of the
schedule inside it; the three sums of the squared difference are correlations, computed with
``scipy.signal.correlate``), then refined between the neighbouring grid steps with
``scipy.optimize.minimize_scalar`` over every recorded sample: below one sample of either. A lag
of the drives is absorbed into τ.

The coarse grid has one cell per ``step_s`` of the recording: its caller checks the recording's
gaps first (a recording without gaps longer than a few samples has no more cells than samples).

Pure functions of arrays; nothing here knows files.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.signal import correlate

__all__ = ["Alignment", "align", "judged_samples", "longest_gap", "sample_at"]

COARSE_STEP_S = 0.01
"""The coarse grid's step (s): a fraction of the shortest motion the schedules have."""

MIN_OVERLAP = 0.5
"""The coarse search keeps shifts that leave at least this fraction of the schedule covered."""


@dataclass(frozen=True)
class Alignment:
    """The best offset ``offset_s`` and, at it, the RMS difference over the recorded samples
    inside the schedule's span (``rms``, the signal's unit) and the fraction of the schedule's
    span the recording covers."""

    offset_s: float
    rms: float
    covered: float


def sample_at(t_s: np.ndarray, values: np.ndarray, times_s: np.ndarray) -> np.ndarray:
    """``values`` (n, k) recorded at ``t_s`` (n,), read at ``times_s`` by linear interpolation;
    NaN outside the recording."""
    out = np.column_stack([np.interp(times_s, t_s, column) for column in values.T])
    out[(times_s < t_s[0]) | (times_s > t_s[-1])] = np.nan
    return out


def judged_samples(
    t_ref: np.ndarray, ref: np.ndarray, t_rec: np.ndarray, rec: np.ndarray, offset_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """The recorded samples inside the schedule's span at ``offset_s`` (a boolean mask (m,))
    and their differences from the schedule at their times (``rec - ref(t - τ)``, (j, k))."""
    at = t_rec - offset_s
    inside = (at >= t_ref[0]) & (at <= t_ref[-1])
    scheduled = np.column_stack([np.interp(at[inside], t_ref, column) for column in ref.T])
    return inside, rec[inside] - scheduled


def _cost(t_ref, ref, t_rec, rec, offset_s: float) -> tuple[float, float]:
    """Mean squared difference over the recorded samples inside the span, and the fraction of
    the span the recording covers."""
    inside, difference = judged_samples(t_ref, ref, t_rec, rec, offset_s)
    if not inside.any():
        return np.inf, 0.0
    span = float(t_ref[-1] - t_ref[0])
    first, last = max(t_rec[0] - offset_s, t_ref[0]), min(t_rec[-1] - offset_s, t_ref[-1])
    covered = (last - first) / span if span > 0 else 1.0
    return float(np.mean(difference**2)), float(min(max(covered, 0.0), 1.0))


def _coarse(t_ref, ref, t_rec, rec, step_s: float) -> float:
    """The best shift on a grid of ``step_s`` over the whole recording (module docstring)."""
    n_ref = int(np.floor(t_ref[-1] / step_s)) + 1
    grid_ref = sample_at(t_ref, ref, np.arange(n_ref) * step_s)
    n_rec = int(np.floor(t_rec[-1] / step_s)) + 1
    pad = n_ref
    weight = np.zeros(n_rec + 2 * pad)
    weight[pad : pad + n_rec] = 1.0
    cost_sum = np.zeros(weight.size - n_ref + 1)
    ones = np.ones(n_ref)
    count = correlate(weight, ones, mode="valid", method="fft")
    for channel in range(ref.shape[1]):
        signal = np.zeros_like(weight)
        signal[pad : pad + n_rec] = np.interp(np.arange(n_rec) * step_s, t_rec, rec[:, channel])
        schedule = grid_ref[:, channel]
        cost_sum += (
            correlate(signal**2, ones, mode="valid", method="fft")
            - 2.0 * correlate(signal, schedule, mode="valid", method="fft")
            + correlate(weight, schedule**2, mode="valid", method="fft")
        )
    usable = count >= MIN_OVERLAP * n_ref - 0.5
    if not usable.any():  # a recording shorter than half the schedule: align what there is
        usable = count >= count.max() - 0.5
    mean_cost = np.where(usable, cost_sum / np.maximum(count, 1.0), np.inf)
    return (int(np.argmin(mean_cost)) - pad) * step_s


def align(
    t_ref: np.ndarray,
    ref: np.ndarray,
    t_rec: np.ndarray,
    rec: np.ndarray,
    step_s: float = COARSE_STEP_S,
) -> Alignment:
    """The offset τ (s) at which ``rec`` (m, k) recorded at ``t_rec`` best matches ``ref`` (n, k)
    scheduled at ``t_ref`` (both clocks from their first sample; module docstring).

    >>> t = np.arange(0, 10, 0.001)
    >>> ref = np.sin(t)[:, None] * 50
    >>> rec_t = np.arange(0, 12, 0.001)
    >>> rec = np.sin(rec_t - 1.2345)[:, None] * 50
    >>> round(align(t, ref, rec_t, rec).offset_s, 4)
    1.2345
    """

    centre = ref.mean(axis=0)  # smaller sums: the correlations lose nothing to rounding
    ref, rec = ref - centre, rec - centre
    best = _coarse(t_ref, ref, t_rec, rec, step_s)
    refined = minimize_scalar(
        lambda tau: _cost(t_ref, ref, t_rec, rec, tau)[0],
        bounds=(best - step_s, best + step_s),
        method="bounded",
        options={"xatol": 1e-6},
    )
    offset = float(refined.x)
    cost, covered = _cost(t_ref, ref, t_rec, rec, offset)
    return Alignment(offset, float(np.sqrt(cost)), covered)


def longest_gap(t_s: np.ndarray) -> tuple[float, float]:
    """The longest interval between consecutive samples ``t_s`` (s) and the time its last good
    sample was taken (s, the recording's clock); ``(inf, 0)`` for fewer than two samples."""
    if t_s.size < 2:
        return float("inf"), 0.0
    steps = np.diff(t_s)
    k = int(np.argmax(steps))
    return float(steps[k]), float(t_s[k])
