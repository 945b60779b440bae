"""The clock of a text export's time or frame column: the frame rate the times give, how far it
may be off, each row's frame (a step longer than a frame skips frames: absent frames are gaps),
and the refusal of a column that does not increase."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from waistmodel.errors import InputError
from waistmodel.ingest.capture import frame_steps_from_times, printed_resolution

__all__ = ["check_increasing", "time_column_clock"]


def time_column_clock(time_s: np.ndarray) -> tuple[float | None, float, np.ndarray, list[str]]:
    """The frame rate of increasing times, how far it may be off, each row's frame index and
    notes on the clock.

    Rate = frame steps over the time span (frames - 1 over the span when no frame is
    dropped; a step longer than 1.5 frames, plus the rounding jitter of the single steps,
    counts the frames it skips). The times' printed
    resolution bounds the error of the span, so the rate is known to within rate x resolution /
    span; it is given with the fewest decimals (0 to 3) that lie that close (1 ppm at least).
    """
    if time_s.size < 2:
        return None, 0.0, np.zeros(time_s.size), []
    steps = np.diff(time_s)
    span = float(time_s[-1] - time_s[0])
    resolution = printed_resolution(time_s)
    median = float(np.median(steps))
    # the rounding of the printed times makes single steps uneven by up to the resolution; when
    # they are even (times printed exactly), a step of two frames is told from one exactly
    short = steps <= 1.5 * median
    jitter = min(resolution, float(np.ptp(steps[short]))) if short.any() else resolution
    long = steps > 1.5 * median + jitter
    period = float(steps[~long].mean())
    frames = frame_steps_from_times(time_s, period, jitter)
    n_steps = float(frames[-1])
    rate = n_steps / span
    tolerance = max(rate * resolution / span, 1e-6 * rate)
    value = next(
        (round(rate, d) for d in range(4) if abs(round(rate, d) - rate) <= tolerance), rate
    )
    notes = []
    if resolution >= 1e-4 and np.ptp(steps[~long]) > 0.01 * period:
        notes.append(
            f"time column printed to {resolution:g} s (uneven steps): rate {value:g} Hz from "
            f"{n_steps:.0f} frame steps over {span:g} s"
        )
    return value, tolerance + abs(value - rate), frames, notes


def check_increasing(path: Path, values: np.ndarray, rows: np.ndarray, what: str) -> None:
    """Refuse a non-finite or non-increasing time or frame column, naming the first row."""
    if not np.isfinite(values).all():
        row = int(np.flatnonzero(~np.isfinite(values))[0])
        raise InputError(f"{path}: row {rows[row]}: the {what} cell is empty or not finite")
    steps = np.diff(values)
    if steps.size and not (steps > 0).all():
        row = int(np.flatnonzero(~(steps > 0))[0]) + 1
        raise InputError(
            f"{path}: row {rows[row]}: {what} does not increase ({values[row - 1]:g} then "
            f"{values[row]:g}); sort or fix the rows"
        )
