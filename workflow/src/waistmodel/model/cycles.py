"""Segmenting a waist-twisting trial into cycles by the phase angle of the pelvis centre.

The phase is the angle of the pelvis centre (subject frame, horizontal plane) about the *twist
centre*, the mean position over the samples after the standing phase. It counts only where the
pelvis is well away from that centre (``min_radius_fraction`` of the median radius), since near the
centre the angle is noise. The first cycle starts at the end of the lead-in (a radial move out of
the standing position): the first such sample from which the phase advances at least half its mean
rate over the next 2 % of a revolution. A cycle ends each time the phase has advanced 2π from there.
The direction (counter-clockwise or clockwise) is the sign of the total advance. Noise near
a boundary is handled with hysteresis: the boundaries are read off the running maximum of the
phase, so a phase that dithers back over a boundary does not start a cycle twice. Incomplete cycles
(the truncated end, a hurried short cycle) stay in the table; the rationality judgments judge them.

Counting them: every page and file counts *cycles*, not cycle-axis rows (:func:`cycle_decisions`,
:func:`rejection_counts`, :func:`count_words`). A cycle is kept only when both axes keep it; a
rejected cycle is counted once, under its primary reason (:data:`REJECTION_ORDER`): the first of
the reasons its axes gave in the order excluded by hand, incomplete, residual, centre drift.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from waistmodel.errors import InputError
from waistmodel.model.judge import REASON_INCOMPLETE, REASON_RESIDUAL

__all__ = [
    "REJECTION_ORDER",
    "Segmentation",
    "count_words",
    "cycle_decisions",
    "primary_reason",
    "rejection_counts",
    "rejection_words",
    "segment_cycles",
    "twist_centre",
]

_LEAD_IN_WINDOW = 0.02  # look-ahead of the lead-in test, in revolutions at the mean rate
_LEAD_IN_RATE = 0.5  # fraction of the mean phase rate that counts as circling
_MIN_FORWARD_FRACTION = 0.8  # of the samples away from the centre, turning the trial's way


@dataclass(frozen=True)
class Segmentation:
    """Cycles of a trial and how they were found.

    ``cycles`` has one row per cycle: ``cycle`` (1-based), ``start`` and ``stop`` (row positions,
    ``stop`` exclusive), ``start_frame`` and ``end_frame`` (inclusive frame numbers), ``N`` and
    ``complete`` (False for the truncated end). ``direction`` is +1 for counter-clockwise seen from
    above (+X → +Y), −1 for clockwise.
    """

    cycles: pd.DataFrame
    centre_x_mm: float
    centre_y_mm: float
    direction: int
    start_phase_rad: float
    lead_in_samples: int
    revolutions: float

    @property
    def n_complete(self) -> int:
        """Number of complete cycles (closed by a 2π advance of the phase)."""
        return int(self.cycles["complete"].sum())


def twist_centre(
    x_mm: np.ndarray, y_mm: np.ndarray, standing: np.ndarray | None = None
) -> tuple[float, float]:
    """The twist centre: mean horizontal position over the samples after the standing phase.

    >>> twist_centre(np.array([0.0, 0.0, 2.0, 4.0]), np.zeros(4), np.array([1, 1, 0, 0], bool))
    (3.0, 0.0)
    """
    first = _first_after_standing(standing, len(x_mm))
    return float(np.mean(x_mm[first:])), float(np.mean(y_mm[first:]))


def _first_after_standing(standing: np.ndarray | None, n: int) -> int:
    if standing is None:
        return 0
    standing = np.asarray(standing, dtype=bool)
    if standing.shape != (n,):
        raise InputError(f"standing must be a boolean array of {n} samples, got {standing.shape}")
    flagged = np.flatnonzero(standing)
    return int(flagged[-1]) + 1 if flagged.size else 0


def segment_cycles(
    x_mm: np.ndarray,
    y_mm: np.ndarray,
    standing: np.ndarray | None = None,
    frames: np.ndarray | None = None,
    *,
    min_cycles: int = 1,
    min_radius_fraction: float = 0.5,
    max_reversal_deg: float = 90.0,
    source: str = "pelvis",
) -> Segmentation:
    """Split the twisting part of a trial into cycles of one revolution each.

    Parameters
    ----------
    x_mm, y_mm
        Pelvis centre in the subject frame (X anterior, Y left), one sample per frame, finite.
    standing
        True on the standing phase before twisting (skipped).
    frames
        Frame numbers of the samples (default 0, 1, …), for ``start_frame``/``end_frame``.
    min_cycles
        Fewer complete cycles than this raise :class:`InputError`.
    min_radius_fraction
        The phase counts only where the pelvis is at least this fraction of the median radius from
        the twist centre.
    max_reversal_deg
        A phase that falls back by more than this below its running maximum is not twisting.
    source
        Name of the data (a path) for messages.

    Examples
    --------
    >>> i = np.arange(1000)
    >>> seg = segment_cycles(40 * np.cos(0.05 * i), 60 * np.sin(0.05 * i))
    >>> seg.cycles["N"].tolist(), seg.direction
    ([126, 126, 125, 126, 126, 125, 126, 120], 1)
    """
    x = np.asarray(x_mm, dtype=float)
    y = np.asarray(y_mm, dtype=float)
    if x.ndim != 1 or x.shape != y.shape:
        raise InputError(f"{source}: x_mm and y_mm must be 1-D arrays of one length")
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        raise InputError(f"{source}: the pelvis path holds NaN samples; fill or trim them first")
    n = x.size
    frames = np.arange(n) if frames is None else np.asarray(frames)
    first = _first_after_standing(standing, n)
    if n - first < 3:
        raise InputError(f"{source}: no twisting: the trial has no samples after standing")

    cx, cy = twist_centre(x, y, standing)
    dx, dy = x - cx, y - cy
    radius = np.hypot(dx, dy)
    valid = radius >= min_radius_fraction * np.median(radius[first:])
    valid[:first] = False
    ahead = np.flatnonzero(valid)
    if ahead.size < 2:
        raise InputError(f"{source}: no twisting: the pelvis hardly moves after standing")

    # provisional phase from the first sample away from the centre: direction and mean rate
    first_valid = int(ahead[0])
    unwrapped = np.unwrap(np.arctan2(dy, dx)[first_valid:])
    advance = unwrapped[int(ahead[-1]) - first_valid] - unwrapped[0]
    direction = 1 if advance >= 0 else -1
    if abs(advance) < 2 * np.pi:
        raise InputError(
            f"{source}: no twisting: the pelvis phase advanced only {abs(advance) / 2 / np.pi:.2f} "
            "revolutions about its centre; is this a waist-twisting trial?"
        )
    # the lead-in ends at the first sample from which the phase advances at least half the mean
    # rate over the next 2 % of a revolution (the lead-in itself is a radial move)
    rate = abs(advance) / (ahead[-1] - first_valid)
    window = max(1, round(_LEAD_IN_WINDOW * 2 * np.pi / rate))
    provisional = direction * unwrapped
    moving = provisional[window:] - provisional[:-window] >= _LEAD_IN_RATE * window * rate
    circling = np.flatnonzero(moving & valid[first_valid:-window])
    if circling.size == 0:
        raise InputError(
            f"{source}: no twisting: the pelvis never moves steadily around its centre; is this a "
            "waist-twisting trial (stand, then circle the waist)?"
        )
    start = first_valid + int(circling[0])
    phase = provisional[start - first_valid :] - provisional[start - first_valid]
    envelope = np.maximum.accumulate(np.where(valid[start:], phase, -np.inf))
    _check_one_way(
        unwrapped,
        valid,
        first_valid=first_valid,
        start=start,
        phase=phase,
        envelope=envelope,
        direction=direction,
        rate=rate,
        frames=frames,
        max_reversal_deg=max_reversal_deg,
        source=source,
    )
    revolutions = float(envelope[-1] / (2 * np.pi))
    complete = int(np.floor(revolutions))
    if complete < min_cycles:
        raise InputError(
            f"{source}: found {complete} complete twisting cycle(s), need at least min_cycles = "
            f"{min_cycles}; record more revolutions or lower model.min_cycles"
        )
    table = _cycle_table(start, envelope, complete, n, frames)
    return Segmentation(
        cycles=table,
        centre_x_mm=cx,
        centre_y_mm=cy,
        direction=direction,
        start_phase_rad=float(np.arctan2(dy[start], dx[start])),
        lead_in_samples=start - first,
        revolutions=revolutions,
    )


def _check_one_way(
    unwrapped: np.ndarray,
    valid: np.ndarray,
    *,
    first_valid: int,
    start: int,
    phase: np.ndarray,
    envelope: np.ndarray,
    direction: int,
    rate: float,
    frames: np.ndarray,
    max_reversal_deg: float,
    source: str,
) -> None:
    """Refuse a phase that is not one steady circling: one that falls back more than
    ``max_reversal_deg`` below its running maximum, or turns the other way too often (the figure
    eight of gait). ``unwrapped``: the provisional phase from ``first_valid``, the first sample
    away from the centre; ``phase`` and ``envelope``: the phase from ``start`` (the first cycle's)
    and its running maximum over the valid samples; ``rate``: the mean phase rate, rad/sample."""
    fallback = np.where(valid[start:], envelope - phase, 0.0)
    worst = int(np.argmax(fallback))
    if np.degrees(fallback[worst]) > max_reversal_deg:
        raise InputError(
            f"{source}: no twisting: the pelvis phase goes back and forth (back by "
            f"{np.degrees(fallback[worst]):.0f}° at frame {frames[start + worst]}); a "
            "waist-twisting trial circles steadily in one direction"
        )
    # circling turns one way all the time; the figure eight of gait turns each way half the time
    # (its phase still "advances", by leaps through the centre); judged over 5 % of a revolution
    # so that marker noise does not count as turning back
    lag = max(1, round(0.05 * 2 * np.pi / rate))
    both = valid[first_valid:-lag] & valid[first_valid + lag :]
    turning = direction * (unwrapped[lag:] - unwrapped[:-lag])[both]
    forward = float(np.mean(turning > 0)) if turning.size else 0.0
    if forward < _MIN_FORWARD_FRACTION:
        raise InputError(
            f"{source}: no twisting: the pelvis turns about its centre the other way "
            f"{100 * (1 - forward):.0f} % of the time (a figure eight, as in walking); a "
            "waist-twisting trial circles steadily in one direction"
        )


def _cycle_table(
    start: int, envelope: np.ndarray, complete: int, n: int, frames: np.ndarray
) -> pd.DataFrame:
    """The cycles' rows: a cycle ends each time the running maximum of the phase has advanced
    another 2π from ``start``; the samples after the last complete one are the truncated end."""
    bounds = start + np.searchsorted(envelope, 2 * np.pi * np.arange(1, complete + 1), "left")
    starts = np.concatenate([[start], bounds])
    stops = np.concatenate([bounds, [n]])
    keep = stops > starts
    starts, stops = starts[keep], stops[keep]
    table = pd.DataFrame(
        {
            "cycle": np.arange(1, starts.size + 1),
            "start": starts,
            "stop": stops,
            "start_frame": frames[starts],
            "end_frame": frames[stops - 1],
            "N": stops - starts,
            "complete": np.arange(starts.size) < complete,
        }
    )
    return table


# ------------------------------------------------------------------ counting cycles
REASON_BY_HAND = "excluded in the cohort sheet"  # waistmodel.model.features.REASON_EXCLUDED
REJECTION_ORDER = (REASON_BY_HAND, REASON_INCOMPLETE, REASON_RESIDUAL, "centre drift (>kσ)")
"""The precedence of the reasons when a cycle's two axes give different ones: the coordinator's
exclusion first (no judgment saw the cycle), then the judgments in the method's order (each one
judges only the cycles the ones before it kept, so the first that rejected a cycle on either axis
is why it went); centre drift (``>3σ``, whatever ``drift_sigma`` is) last."""


def _rank(reason: str) -> int:
    """The place of ``reason`` in :data:`REJECTION_ORDER` (the drift reason reads ``>3σ``)."""
    return REJECTION_ORDER.index(reason) if reason in REJECTION_ORDER[:3] else 3


def primary_reason(reasons: list[str]) -> str:
    """The reason a cycle is counted under, of the reasons its axes gave on their own.

    >>> primary_reason([">3σ", "incomplete cycle"])
    'incomplete cycle'
    """
    return min(reasons, key=_rank)


def cycle_decisions(cycles: pd.DataFrame) -> pd.DataFrame:
    """One row per cycle of a ``cycles.csv`` table (one row per cycle and axis): ``trial``,
    ``cycle``, ``kept`` (both axes keep it), ``reason`` (the primary reason, None when kept) and
    ``by_axis`` ({axis: the reason that axis gave on its own}, empty when kept), in the table's
    order."""
    rows = []
    for (trial, cycle), part in cycles.groupby(["trial", "cycle"], sort=False):
        own = {
            str(r.axis): str(r.reason)
            for r in part.itertuples(index=False)
            if not bool(r.kept_on_axis) and isinstance(r.reason, str) and r.reason
        }
        kept = bool(part["kept"].astype(bool).all())
        if not kept and not own:  # not possible from judge_pooled; never count a cycle twice
            own = {str(part["axis"].iloc[0]): str(part["reason"].iloc[0])}
        rows.append(
            {
                "trial": str(trial),
                "cycle": int(cycle),
                "kept": kept,
                "reason": None if kept else primary_reason(list(own.values())),
                "by_axis": {} if kept else own,
            }
        )
    columns = ["trial", "cycle", "kept", "reason", "by_axis"]
    return pd.DataFrame({c: pd.Series([r[c] for r in rows], dtype=object) for c in columns}).astype(
        {"cycle": int, "kept": bool}
    )


def rejection_counts(decisions: pd.DataFrame) -> dict[str, int]:
    """{primary reason: number of cycles} of the rejected cycles, in :data:`REJECTION_ORDER`;
    the numbers add up to the cycles found minus the cycles kept."""
    reasons = decisions.loc[~decisions["kept"].astype(bool), "reason"]
    counts = reasons.value_counts()
    return {str(why): int(counts[why]) for why in sorted(counts.index, key=_rank)}


def count_words(kept: int, total: int, rejected: dict[str, int]) -> str:
    """The count of cycles in the words every page uses.

    >>> count_words(12, 14, {"incomplete cycle": 1, ">3σ": 1})
    '12 of 14 cycles kept; 2 rejected: 1 incomplete cycle, 1 >3σ'
    >>> count_words(3, 3, {})
    '3 of 3 cycles kept'
    """
    text = f"{kept} of {total} cycles kept"
    if rejected:
        text += f"; {sum(rejected.values())} rejected: {rejection_words(rejected)}"
    return text


def rejection_words(rejected: dict[str, int]) -> str:
    """The rejected cycles by primary reason (:func:`rejection_counts`) in words.

    >>> rejection_words({"incomplete cycle": 2, ">3σ": 1})
    '2 incomplete cycles, 1 >3σ'
    """
    return ", ".join(f"{n} {_plural(why, n)}" for why, n in rejected.items())


def _plural(reason: str, n: int) -> str:
    return reason.replace("cycle", "cycles") if n > 1 and reason == REASON_INCOMPLETE else reason
