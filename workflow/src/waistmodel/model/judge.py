"""The rationality judgments of the per-cycle fits (paper §2, Tables 1–2) and their averages.

Per axis, in this order; a rejected cycle keeps the reason of the first judgment that rejected it:

1. point count: ``N`` outside ``median(N)·(1 ± point_count_tolerance)`` → "incomplete cycle";
2. residual: ``R² < r2_min`` or ``RMSE > rmse_max_fraction·a'`` → "excessive fitting residual";
3. centre drift: among the cycles still kept, the smallest and the largest ``a0`` are set aside
   ("min"/"max"); the mean and sample SD of ``a0`` over the rest give the band; every kept cycle,
   the set-aside two included, with ``|a0 − mean| > drift_sigma·SD`` is rejected → ">3σ".

A table without an ``N`` column (the paper's tables) skips judgment 1; one without ``rmse`` judges
R² only. Judgment 3 needs at least four kept cycles (two set aside, two for an SD) and is skipped
with fewer.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from waistmodel.errors import InputError

__all__ = [
    "REASON_INCOMPLETE",
    "REASON_RESIDUAL",
    "check_model_settings",
    "cycle_means",
    "drift_reason",
    "judge_axis",
    "read_cycle_table",
]

REASON_INCOMPLETE = "incomplete cycle"
REASON_RESIDUAL = "excessive fitting residual"
_REQUIRED = ("cycle", "a0", "a1", "b1", "w", "r2")
_NUMERIC_OPTIONAL = ("amplitude", "N", "rmse", "w_hz")


def drift_reason(drift_sigma: float) -> str:
    """The reason given for centre drift, e.g. ``">3σ"``.

    >>> drift_reason(3.0)
    '>3σ'
    """
    return f">{drift_sigma:g}σ"


def check_model_settings(settings: dict) -> dict:
    """Check that the ``model`` settings the judgments use are there (their values were checked
    once, by the stage: :func:`waistmodel.settings.stage_settings`); return them unchanged."""
    needed = ("point_count_tolerance", "r2_min", "rmse_max_fraction", "drift_sigma")
    missing = [k for k in needed if k not in settings]
    if missing:
        raise InputError(
            f"model settings lack {', '.join(missing)}; give the whole model section of the config"
        )
    return settings


def judge_axis(table: pd.DataFrame, settings: dict) -> pd.DataFrame:
    """Apply the three judgments to one axis' per-cycle fits.

    Parameters
    ----------
    table
        One row per cycle with at least ``a0``, ``amplitude`` and ``r2``; ``N`` and ``rmse`` when
        known.
    settings
        The ``model`` settings (``point_count_tolerance``, ``r2_min``, ``rmse_max_fraction``,
        ``drift_sigma``).

    Returns
    -------
    pandas.DataFrame
        A copy with ``kept`` (bool), ``reason`` (None when kept) and ``set_aside`` ("min", "max"
        or None).

    Examples
    --------
    >>> t = pd.DataFrame({"a0": [5.0, 5.2, 4.9, 5.1, 5.0, 9.0], "amplitude": 30.0,
    ...                   "r2": [0.999, 0.999, 0.98, 0.999, 0.999, 0.999]})
    >>> judged = judge_axis(t, {"point_count_tolerance": 0.25, "r2_min": 0.985,
    ...                         "rmse_max_fraction": 0.05, "drift_sigma": 3.0})
    >>> judged["reason"].tolist()
    [None, None, 'excessive fitting residual', None, None, '>3σ']
    """
    check_model_settings(settings)
    for column in ("a0", "amplitude", "r2"):
        if column not in table.columns:
            raise InputError(f"the cycle table has no {column!r} column")
    out = table.reset_index(drop=True).copy()
    kept = np.ones(len(out), dtype=bool)
    reason: list[str | None] = [None] * len(out)
    set_aside: list[str | None] = [None] * len(out)

    def reject(where: np.ndarray, why: str) -> None:
        for k in np.flatnonzero(where & kept):
            reason[k] = why
        kept[where] = False

    if "N" in out.columns:
        n = out["N"].to_numpy(dtype=float)
        tol = settings["point_count_tolerance"]
        median = np.median(n)
        reject(~((n >= median * (1 - tol)) & (n <= median * (1 + tol))), REASON_INCOMPLETE)
    good = out["r2"].to_numpy(dtype=float) >= settings["r2_min"]
    if "rmse" in out.columns:
        limit = settings["rmse_max_fraction"] * out["amplitude"].to_numpy(dtype=float)
        good &= out["rmse"].to_numpy(dtype=float) <= limit
    reject(~good, REASON_RESIDUAL)

    a0 = out["a0"].to_numpy(dtype=float)
    candidates = np.flatnonzero(kept)
    if candidates.size >= 4:
        low = candidates[np.argmin(a0[candidates])]
        high = candidates[np.argmax(a0[candidates])]
        set_aside[low], set_aside[high] = "min", "max"
        rest = a0[candidates[(candidates != low) & (candidates != high)]]
        mean, sd = rest.mean(), rest.std(ddof=1)
        # a floor of a few ulps keeps exactly equal centres (SD = 0) from counting as drift
        floor = 1e-12 * (np.abs(a0[candidates]).max() + 1.0)
        reject(
            np.abs(a0 - mean) > settings["drift_sigma"] * sd + floor,
            drift_reason(settings["drift_sigma"]),
        )
    out["kept"] = kept
    out["reason"] = pd.Series(reason, dtype=object)
    out["set_aside"] = pd.Series(set_aside, dtype=object)
    return out


def cycle_means(table: pd.DataFrame, kept: np.ndarray | pd.Series | None = None) -> dict:
    """Means of ``a0, a1, b1, w, amplitude`` (and ``w_hz`` when present) over the kept cycles."""
    mask = table["kept"] if kept is None else kept
    chosen = table[np.asarray(mask, dtype=bool)]
    columns = ["a0", "a1", "b1", "w", "amplitude"] + (["w_hz"] if "w_hz" in table else [])
    return {c: float(chosen[c].mean()) if len(chosen) else float("nan") for c in columns}


def read_cycle_table(path: str | os.PathLike) -> pd.DataFrame:
    """Read a per-cycle parameter table in the format of ``config/paper/table1_x.csv``.

    Columns ``cycle, a0, a1, b1, w, r2`` are required; ``amplitude`` (computed from ``a1, b1`` when
    absent), ``N``, ``rmse`` and ``paper_label`` are optional.
    """
    path = Path(path)
    try:
        table = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True)
    except FileNotFoundError:
        raise InputError(f"{path}: file not found; give a CSV table of per-cycle fits") from None
    except pd.errors.EmptyDataError:
        raise InputError(f"{path}: the file is empty; expected a CSV with a header row") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not a readable CSV table ({exc})") from None
    table.columns = [str(c).strip() for c in table.columns]
    missing = [c for c in _REQUIRED if c not in table.columns]
    if missing:
        raise InputError(
            f"{path}: missing column(s) {', '.join(missing)}; the table needs "
            f"{', '.join(_REQUIRED)} (plus optional amplitude, N, rmse, paper_label)"
        )
    if table.empty:
        raise InputError(f"{path}: the table has a header but no cycles")
    for column in (*_REQUIRED, *(c for c in _NUMERIC_OPTIONAL if c in table.columns)):
        text = table[column].str.strip()
        numbers = pd.to_numeric(text, errors="coerce")
        bad = numbers.isna() | ~np.isfinite(numbers.to_numpy(dtype=float))
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0])
            raise InputError(
                f"{path}: line {row + 2}, column {column}: {table[column].iloc[row]!r} is not a "
                "number; fill every cell of the numeric columns"
            )
        table[column] = numbers.astype(float)
    if table["cycle"].duplicated().any():
        cycle = table["cycle"][table["cycle"].duplicated()].iloc[0]
        raise InputError(f"{path}: cycle {cycle:g} appears twice; number each cycle once")
    table["cycle"] = table["cycle"].astype(int)
    if "amplitude" not in table.columns:
        table["amplitude"] = np.hypot(table["a1"], table["b1"])
    if "paper_label" in table.columns:
        table["paper_label"] = table["paper_label"].str.strip()
    return table
