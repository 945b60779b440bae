"""How precise a unit's waist model is: bootstrap intervals over its kept cycles.

The cycle is the resampling unit and X and Y are resampled together (one draw of cycles gives all
five statistics), so the intervals of a'x and a'y come from the same draws. 95 % intervals of
``scipy.stats.bootstrap`` (BCa, 9,999 resamples; the percentile method where BCa is degenerate, and
``bootstrap.method`` says which), from a seed derived from the subject and session so that a re-run
gives the same bytes.
Fewer than :data:`MIN_CYCLES` kept cycles give no interval and say why.
"""

from __future__ import annotations

import hashlib
import math
import warnings

import numpy as np
import pandas as pd
from scipy import stats

__all__ = [
    "MIN_CYCLES",
    "N_RESAMPLES",
    "QUANTITIES",
    "bootstrap_intervals",
    "cycles_needed",
    "kept_cycle_values",
    "mean_interval",
    "unit_seed",
]

MIN_CYCLES = 5
N_RESAMPLES = 9999
QUANTITIES = ("amplitude_x_mm", "amplitude_y_mm", "omega_hz", "centre_x_mm", "centre_y_mm")


def unit_seed(subject: str, session: str | None = None) -> int:
    """The bootstrap seed of a unit: the first 8 bytes of sha256("subject/session").

    >>> unit_seed("S01") == unit_seed("S01") != unit_seed("S01", "post")
    True
    """
    text = f"{subject}/{session or ''}".encode()
    return int.from_bytes(hashlib.sha256(text).digest()[:8], "big")


def kept_cycle_values(cycles: pd.DataFrame) -> pd.DataFrame:
    """One row per kept cycle (both axes kept): its a'x, a'y, ω (Hz, mean of the two axes) and
    centre; the means of these columns are the unit's model."""
    kept = cycles[cycles["kept"].astype(bool)]
    keys = ["trial", "cycle"]
    x = kept[kept["axis"] == "x"].set_index(keys)
    y = kept[kept["axis"] == "y"].set_index(keys).loc[x.index]
    return pd.DataFrame(
        {
            "amplitude_x_mm": x["amplitude"].to_numpy(float),
            "amplitude_y_mm": y["amplitude"].to_numpy(float),
            "omega_hz": 0.5 * (x["w_hz"].to_numpy(float) + y["w_hz"].to_numpy(float)),
            "centre_x_mm": x["a0"].to_numpy(float),
            "centre_y_mm": y["a0"].to_numpy(float),
        }
    )


def _means(*samples: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.stack([s.mean(axis=axis) for s in samples])


def _bootstrap(
    data: tuple[np.ndarray, ...], seed: int, n_resamples: int, level: float
) -> tuple[tuple[np.ndarray, np.ndarray], str]:
    """Intervals of the means of ``data`` (resampled together): BCa, else the percentile method
    where BCa is degenerate (NaN bounds). Returns ((low, high), method)."""
    for method in ("BCa", "percentile"):
        # a degenerate BCa (0 / 0) shows as NaN bounds, with scipy's warning: handled here
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", stats.DegenerateDataWarning)
            low, high = stats.bootstrap(
                data,
                _means,
                n_resamples=n_resamples,
                confidence_level=level,
                method=method,
                paired=True,
                vectorized=True,
                rng=np.random.default_rng(seed),
            ).confidence_interval
        if np.all(np.isfinite(low)) and np.all(np.isfinite(high)):
            break
    return (np.atleast_1d(low), np.atleast_1d(high)), method


def mean_interval(
    values: np.ndarray, seed: int, n_resamples: int = N_RESAMPLES, level: float = 0.95
) -> tuple[tuple[float, float], str]:
    """The 95 % bootstrap interval of one sample's mean and the method used."""
    (low, high), method = _bootstrap((np.asarray(values, float),), seed, n_resamples, level)
    return (float(low[0]), float(high[0])), method


def cycles_needed(values: pd.DataFrame, fraction: float = 0.02) -> dict[str, int | None]:
    """Kept cycles needed for a 95 % half-width of ``fraction`` of each amplitude, from the kept
    cycles' spread (:func:`kept_cycle_values`): n = ceil((1.96 sd / (fraction mean))²);
    ``{"x", "y"}``, None with fewer than two cycles."""
    needed: dict[str, int | None] = {"x": None, "y": None}
    if len(values) >= 2:
        for axis in ("x", "y"):
            column = values[f"amplitude_{axis}_mm"]
            sd, mean = float(column.std(ddof=1)), float(column.mean())
            needed[axis] = max(1, math.ceil((1.96 * sd / (fraction * mean)) ** 2))
    return needed


def bootstrap_intervals(
    values: pd.DataFrame, seed: int, n_resamples: int = N_RESAMPLES, level: float = 0.95
) -> dict:
    """95 % intervals of the means of ``values`` (:func:`kept_cycle_values`) and the cycles needed
    for a half-width of 2 % of each amplitude, n = ceil((1.96 sd / (0.02 mean))²).

    Returns ``ci95`` ({quantity: [lo, hi]}, or None), ``ci95_reason`` (None, or why not),
    ``bootstrap`` ({method, n_resamples, seed, confidence_level}) and ``cycles_needed_2pct``
    ({x, y}, None with fewer than two cycles).
    """
    n = len(values)
    needed = cycles_needed(values)
    record = {"method": None, "n_resamples": n_resamples, "seed": seed, "confidence_level": level}
    if n < MIN_CYCLES:
        return {
            "ci95": None,
            "ci95_reason": f"only {n} kept cycle(s); an interval needs at least {MIN_CYCLES}",
            "bootstrap": record,
            "cycles_needed_2pct": needed,
        }
    data = tuple(values[q].to_numpy(float) for q in QUANTITIES)
    (low, high), record["method"] = _bootstrap(data, seed, n_resamples, level)
    ci = {q: [float(lo), float(hi)] for q, lo, hi in zip(QUANTITIES, low, high, strict=True)}
    return {"ci95": ci, "ci95_reason": None, "bootstrap": record, "cycles_needed_2pct": needed}
