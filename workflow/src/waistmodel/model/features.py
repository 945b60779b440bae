"""Feature points of the waist path (paper §2 end, Eq. 5) and the averaged waist model.

The pelvis moves on a sphere of radius H (leg length) about the ankles:
Z = sqrt(H² − X² − Y²) − H.

:func:`fit_model` segments the subject's pelvis path into cycles, fits every cycle in X and in Y,
judges the fits per axis and averages the cycles kept on both axes into the subject's waist model:
centre, amplitudes a'x, a'y and ω; :func:`feature_points` gives A1…A7 from them and H.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from waistmodel.errors import InputError
from waistmodel.model.cycles import Segmentation, segment_cycles
from waistmodel.model.fourier import fit_cycles
from waistmodel.model.judge import cycle_means, judge_axis
from waistmodel.settings import defaults
from waistmodel.waistpath import feature_points

__all__ = [
    "CYCLE_COLUMNS",
    "REASON_EXCLUDED",
    "TrialFits",
    "centre_spread",
    "cycle_spans",
    "feature_points",
    "fit_model",
    "fit_trial",
    "judge_pooled",
    "segment_trial",
    "trial_fits",
]

CYCLE_COLUMNS = (
    "trial",
    "cycle",
    "axis",
    "start_frame",
    "end_frame",
    "N",
    "a0",
    "a1",
    "b1",
    "w",
    "w_hz",
    "amplitude",
    "r2",
    "rmse",
    "kept",
    "reason",
    "set_aside",
    "kept_on_axis",
)
_PELVIS_COLUMNS = ("frame", "X_mm", "Y_mm", "standing")
REASON_EXCLUDED = "excluded in the cohort sheet"


def _twisting_rows(table: pd.DataFrame, source: str) -> pd.DataFrame:
    """The rows with a finite pelvis position: NaN is allowed only at the trial's two ends."""
    finite = np.isfinite(table["X_mm"].to_numpy(float)) & np.isfinite(table["Y_mm"].to_numpy(float))
    if not finite.any():
        raise InputError(f"{source}: the pelvis path holds no finite sample; re-run ingest")
    rows = np.flatnonzero(finite)
    inner = table.iloc[rows[0] : rows[-1] + 1]
    holes = ~finite[rows[0] : rows[-1] + 1]
    if holes.any():
        frames = inner["frame"].to_numpy()[holes]
        raise InputError(
            f"{source}: the pelvis path is missing at {holes.sum()} frame(s) inside the trial "
            f"(first: frame {frames[0]}); re-run ingest, which fills or refuses such gaps"
        )
    return inner


@dataclass
class TrialFits:
    """One trial's cycles fitted on both axes (before any judgment).

    ``fits`` maps ``"x"`` and ``"y"`` to a table with ``trial, cycle, start_frame, end_frame`` and
    the fit columns; ``segmentation`` describes how the cycles were found; ``rate_hz`` is the
    trial's frame rate.
    """

    label: str
    fits: dict[str, pd.DataFrame]
    segmentation: dict
    cycles_complete: int
    rate_hz: float


def segment_trial(
    pelvis: pd.DataFrame,
    rate_hz: float,
    settings: dict | None = None,
    source: str = "pelvis",
) -> tuple[Segmentation, np.ndarray, np.ndarray]:
    """The checks and the segmentation of :func:`fit_trial`: one trial's cycles and the twisting
    rows' X and Y (mm) that they index; nothing is fitted yet."""
    settings = defaults("model", settings)  # checked once, by the stage
    missing = [c for c in _PELVIS_COLUMNS if c not in pelvis.columns]
    if missing:
        raise InputError(f"{source}: missing column(s) {', '.join(missing)}; re-run ingest")
    if not (rate_hz is not None and np.isfinite(rate_hz) and rate_hz > 0):
        raise InputError(f"{source}: frame rate {rate_hz!r} is not a positive number of Hz")
    rows = _twisting_rows(pelvis, source)
    x = rows["X_mm"].to_numpy(float)
    y = rows["Y_mm"].to_numpy(float)
    seg = segment_cycles(
        x,
        y,
        rows["standing"].to_numpy(bool),
        rows["frame"].to_numpy(),
        min_cycles=settings["min_cycles"],
        min_radius_fraction=settings["min_radius_fraction"],
        max_reversal_deg=settings["max_reversal_deg"],
        source=source,
    )
    return seg, x, y


def cycle_spans(seg: Segmentation) -> list[tuple[int, int]]:
    """The (start, stop) row positions of every cycle of a segmentation (stop exclusive)."""
    return list(zip(seg.cycles["start"], seg.cycles["stop"], strict=True))


def trial_fits(
    seg: Segmentation, fitted: dict[str, pd.DataFrame], rate_hz: float, label: str = "1"
) -> TrialFits:
    """The :class:`TrialFits` of one trial from its segmentation and the per-cycle fits of each
    axis (``fitted["x"]``, ``fitted["y"]``: :func:`~waistmodel.model.fourier.fit_cycles` tables,
    one row per cycle in order)."""
    fits = {}
    for axis in ("x", "y"):
        table = fitted[axis].reset_index(drop=True).copy()
        table.insert(0, "axis", axis)
        table.insert(0, "end_frame", seg.cycles["end_frame"].to_numpy())
        table.insert(0, "start_frame", seg.cycles["start_frame"].to_numpy())
        table.insert(0, "cycle", seg.cycles["cycle"].to_numpy())
        table.insert(0, "trial", label)
        fits[axis] = table
    segmentation = {
        "twist_centre_x_mm": seg.centre_x_mm,
        "twist_centre_y_mm": seg.centre_y_mm,
        "direction": "counter-clockwise" if seg.direction > 0 else "clockwise",
        "start_frame": int(seg.cycles["start_frame"].iloc[0]),
        "start_phase_rad": seg.start_phase_rad,
        "lead_in_frames": seg.lead_in_samples,
        "revolutions": seg.revolutions,
    }
    return TrialFits(label, fits, segmentation, seg.n_complete, float(rate_hz))


def fit_trial(
    pelvis: pd.DataFrame,
    rate_hz: float,
    settings: dict | None = None,
    source: str = "pelvis",
    label: str = "1",
) -> TrialFits:
    """Segment one trial's pelvis path into cycles and fit every cycle in X and in Y
    (:func:`segment_trial`, :func:`~waistmodel.model.fourier.fit_cycles`, :func:`trial_fits`).

    ``pelvis``: columns ``frame``, ``X_mm``, ``Y_mm`` (subject frame) and ``standing``.
    """
    seg, x, y = segment_trial(pelvis, rate_hz, settings, source)
    spans = cycle_spans(seg)
    fitted = {
        axis: fit_cycles([values[a:b] for a, b in spans], rate_hz=rate_hz)
        for axis, values in (("x", x), ("y", y))
    }
    return trial_fits(seg, fitted, rate_hz, label)


def judge_pooled(
    trials: list[TrialFits],
    settings: dict | None = None,
    source: str = "pelvis",
    excluded: dict[str, set[int]] | None = None,
) -> tuple[pd.DataFrame, dict]:
    """Judge the cycles of one or more trials together and average every cycle kept.

    ``excluded`` maps a trial label to cycle numbers a coordinator excluded: they take no part in
    the judgments and stay in the table with the reason ``excluded in the cohort sheet``. A
    cycle counts as kept (``kept``) only when both axes keep it; ``kept_on_axis`` is the axis'
    own decision and ``reason`` its own reason, or ``"rejected on y: …"`` when only the other
    axis rejected it. Returns the ``cycles.csv`` table and the averaged parameters.
    """
    settings = defaults("model", settings)  # checked once, by the stage
    rates = {t.rate_hz for t in trials}
    if len(rates) > 1:
        raise InputError(
            f"{source}: the trials of one unit have different frame rates "
            f"({', '.join(f'{t.label}: {t.rate_hz:g} Hz' for t in trials)}); the judgments "
            "compare cycle lengths in samples, so record them at one rate"
        )
    rate_hz = trials[0].rate_hz
    pooled = {a: pd.concat([t.fits[a] for t in trials], ignore_index=True) for a in ("x", "y")}
    out_of_sheet = np.zeros(len(pooled["x"]), dtype=bool)
    for label, numbers in (excluded or {}).items():
        out_of_sheet |= (pooled["x"]["trial"] == label).to_numpy() & pooled["x"]["cycle"].isin(
            sorted(numbers)
        ).to_numpy()
    judged = {}
    for axis in ("x", "y"):
        table = pooled[axis]
        part = judge_axis(table[~out_of_sheet], settings)
        full = table.copy()
        full["kept"] = False
        full["reason"] = pd.Series([REASON_EXCLUDED] * len(full), dtype=object)
        full["set_aside"] = pd.Series([None] * len(full), dtype=object)
        where = np.flatnonzero(~out_of_sheet)
        for column in ("kept", "reason", "set_aside"):
            full.loc[where, column] = part[column].to_numpy()
        full["kept"] = full["kept"].astype(bool)
        judged[axis] = full
    used = judged["x"]["kept"].to_numpy() & judged["y"]["kept"].to_numpy()
    for axis, other in (("x", "y"), ("y", "x")):
        table = judged[axis]
        table["kept_on_axis"] = table["kept"]
        by_other = table["kept"].to_numpy() & ~used
        table.loc[by_other, "reason"] = [
            f"rejected on {other}: {why}" for why in judged[other]["reason"][by_other]
        ]
        table["kept"] = used
    order = {t.label: k for k, t in enumerate(trials)}
    cycles = pd.concat([judged["x"], judged["y"]], ignore_index=True)
    cycles["_order"] = cycles["trial"].map(order)
    cycles = cycles.sort_values(["_order", "cycle", "axis"], kind="stable").reset_index(drop=True)
    cycles = cycles[list(CYCLE_COLUMNS)]
    cycles["N"] = cycles["N"].astype(int)
    if not used.any():
        reasons = cycles.loc[~cycles["kept_on_axis"].astype(bool), "reason"]
        summary = ", ".join(f"{n} {why}" for why, n in reasons.value_counts().items())
        raise InputError(
            f"{source}: every cycle was rejected by the rationality judgments ({summary}); check "
            "the capture or relax the model settings"
        )
    mean_x = cycle_means(judged["x"], used)
    mean_y = cycle_means(judged["y"], used)
    omega = 0.5 * (mean_x["w"] + mean_y["w"])
    params = {
        "centre_x_mm": mean_x["a0"],
        "centre_y_mm": mean_y["a0"],
        "amplitude_x_mm": mean_x["amplitude"],
        "amplitude_y_mm": mean_y["amplitude"],
        "omega_rad_per_sample": omega,
        "omega_x_rad_per_sample": mean_x["w"],
        "omega_y_rad_per_sample": mean_y["w"],
        "omega_hz": omega * rate_hz / (2 * np.pi),
        "cycles_kept": int(used.sum()),
        "cycles_total": len(used),
        "cycles_complete": sum(t.cycles_complete for t in trials),
        "segmentation": (
            trials[0].segmentation
            if len(trials) == 1
            else {t.label: t.segmentation for t in trials}
        ),
    }
    return cycles, params


def centre_spread(cycles: pd.DataFrame, amplitude_mm: float) -> dict:
    """How far the twist centre (a0 in X and Y) of the kept cycles moves over each whole trial:
    ``{"spread_mm", "drift_mm", "mm", "fraction", "trial"}`` of the worst trial, or ``mm`` None
    when no trial has three kept cycles.

    ``spread_mm`` is the RMS distance of the kept cycles' centres from their mean, ``drift_mm``
    the distance from the mean centre of the first third of them to that of the last third;
    ``mm`` the larger, ``fraction`` it over ``amplitude_mm`` (the smaller a'). Slow sway moves the
    centre a little and each cycle's own a0 takes it up; weight shifts move it by a large part of
    a' and no fit can tell them from the twist. One step between two neighbours says little
    (a shift spread over several cycles has small steps); what the whole trial's centres do is
    what moves the averaged answer.
    """
    worst = {"spread_mm": None, "drift_mm": None, "mm": None, "fraction": None, "trial": None}
    kept = cycles[cycles["kept"].astype(bool)]
    for trial, rows in kept.groupby("trial", sort=False):
        x = rows[rows["axis"] == "x"].sort_values("cycle")["a0"].to_numpy(float)
        y = rows[rows["axis"] == "y"].sort_values("cycle")["a0"].to_numpy(float)
        if x.size < 3:
            continue
        centres = np.column_stack([x, y])
        spread = float(np.sqrt(np.mean(np.sum((centres - centres.mean(axis=0)) ** 2, axis=1))))
        third = max(1, x.size // 3)
        drift = float(np.linalg.norm(centres[-third:].mean(axis=0) - centres[:third].mean(axis=0)))
        value = max(spread, drift)
        if worst["mm"] is None or value > worst["mm"]:
            worst = {
                "spread_mm": spread,
                "drift_mm": drift,
                "mm": value,
                "fraction": value / amplitude_mm,
                "trial": str(trial),
            }
    return worst


def fit_model(
    pelvis: pd.DataFrame, rate_hz: float, settings: dict | None = None, source: str = "pelvis"
) -> tuple[pd.DataFrame, dict]:
    """Segment, fit and judge one trial's pelvis path; return the per-cycle table and the
    averages (:func:`fit_trial`, then :func:`judge_pooled` on that trial alone).

    Returns the ``cycles.csv`` table (``CYCLE_COLUMNS``; one row per cycle and axis) and a dict
    of the parameters: ``centre_x_mm``, ``centre_y_mm``, ``amplitude_x_mm``,
    ``amplitude_y_mm``, ``omega_rad_per_sample`` (mean of the X and Y means),
    ``omega_x_rad_per_sample``, ``omega_y_rad_per_sample``, ``omega_hz``, ``cycles_kept``,
    ``cycles_total``, ``cycles_complete`` and ``segmentation``.
    """
    return judge_pooled([fit_trial(pelvis, rate_hz, settings, source)], settings, source)
