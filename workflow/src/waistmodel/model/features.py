"""Feature points of the waist path (paper §2 end, Eq. 5) and the averaged waist model.

The pelvis moves on a sphere of radius H (leg length) about the ankles:
Z = sqrt(H² − X² − Y²) − H.

:func:`fit_model` segments the subject's pelvis path into cycles, fits every cycle in X and in Y,
judges the fits per axis and averages the cycles kept on both axes into the subject's waist model:
centre, amplitudes a'x, a'y and ω; :func:`feature_points` gives A1…A7 from them and H.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from waistmodel.errors import InputError
from waistmodel.model.cycles import segment_cycles
from waistmodel.model.fourier import fit_cycles
from waistmodel.model.judge import cycle_means, judge_axis
from waistmodel.settings import check_param, stage_settings

__all__ = ["CYCLE_COLUMNS", "feature_points", "fit_model"]

CYCLE_COLUMNS = (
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


def feature_points(ax_mm: float, ay_mm: float, leg_length_mm: float) -> dict[str, np.ndarray]:
    """Feature points A1…A7 (mm, subject frame, relative to the standing pelvis centre).

    A1(0,0,0), A2(a'x,0,h1), A3(0,a'y,h2), A4(−a'x,0,h1), A5(0,−a'y,h2), A6 = A2, A7 = A1 with
    h1 = sqrt(H² − a'x²) − H and h2 = sqrt(H² − a'y²) − H.

    >>> p = feature_points(78.0, 102.5, 1100.0)
    >>> [round(float(v), 3) for v in p["A2"]]
    [78.0, 0.0, -2.769]
    """
    for name, value in (("ax_mm", ax_mm), ("ay_mm", ay_mm), ("leg_length_mm", leg_length_mm)):
        check_param(name, value, "mm", exclusiveMinimum=0)
    if max(ax_mm, ay_mm) >= leg_length_mm:
        raise InputError(
            f"amplitude {max(ax_mm, ay_mm):g} mm is not smaller than the leg length "
            f"{leg_length_mm:g} mm; check the leg length (mm) and the marker units"
        )
    h1 = np.sqrt(leg_length_mm**2 - ax_mm**2) - leg_length_mm
    h2 = np.sqrt(leg_length_mm**2 - ay_mm**2) - leg_length_mm
    a1 = np.zeros(3)
    a2 = np.array([ax_mm, 0.0, h1])
    return {
        "A1": a1,
        "A2": a2,
        "A3": np.array([0.0, ay_mm, h2]),
        "A4": np.array([-ax_mm, 0.0, h1]),
        "A5": np.array([0.0, -ay_mm, h2]),
        "A6": a2.copy(),
        "A7": a1.copy(),
    }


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


def fit_model(
    pelvis: pd.DataFrame, rate_hz: float, settings: dict | None = None, source: str = "pelvis"
) -> tuple[pd.DataFrame, dict]:
    """Segment, fit and judge a pelvis path; return the per-cycle table and the averages.

    Parameters
    ----------
    pelvis
        Columns ``frame``, ``X_mm``, ``Y_mm`` (subject frame) and ``standing``.
    rate_hz
        Frame rate, for ω in Hz.
    settings
        The ``model`` settings (defaults filled in).
    source
        Name of the data for messages.

    Returns
    -------
    (pandas.DataFrame, dict)
        The ``cycles.csv`` table (``CYCLE_COLUMNS``; one row per cycle and axis) and a dict of
        the subject's parameters: ``centre_x_mm``, ``centre_y_mm``, ``amplitude_x_mm``,
        ``amplitude_y_mm``, ``omega_rad_per_sample`` (mean of the X and Y means),
        ``omega_x_rad_per_sample``, ``omega_y_rad_per_sample``, ``omega_hz``, ``cycles_kept``,
        ``cycles_total`` and ``segmentation``. A cycle counts as kept (``kept``) only when both
        axes keep it; ``kept_on_axis`` is the axis' own decision and ``reason`` its own reason, or
        ``"rejected on y: …"`` when only the other axis rejected it.
    """
    settings = stage_settings("model", settings)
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
    spans = list(zip(seg.cycles["start"], seg.cycles["stop"], strict=True))
    judged = {}
    for axis, values in (("x", x), ("y", y)):
        fits = fit_cycles([values[a:b] for a, b in spans], rate_hz=rate_hz)
        fits.insert(0, "axis", axis)
        fits.insert(0, "end_frame", seg.cycles["end_frame"].to_numpy())
        fits.insert(0, "start_frame", seg.cycles["start_frame"].to_numpy())
        fits.insert(0, "cycle", seg.cycles["cycle"].to_numpy())
        judged[axis] = judge_axis(fits, settings)
    used = judged["x"]["kept"].to_numpy() & judged["y"]["kept"].to_numpy()
    for axis, other in (("x", "y"), ("y", "x")):
        table = judged[axis]
        table["kept_on_axis"] = table["kept"]
        by_other = table["kept"].to_numpy() & ~used
        table.loc[by_other, "reason"] = [
            f"rejected on {other}: {why}" for why in judged[other]["reason"][by_other]
        ]
        table["kept"] = used
    cycles = pd.concat([judged["x"], judged["y"]], ignore_index=True)
    cycles = cycles.sort_values(["cycle", "axis"], kind="stable").reset_index(drop=True)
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
        "cycles_total": len(spans),
        "cycles_complete": seg.n_complete,
        "segmentation": {
            "twist_centre_x_mm": seg.centre_x_mm,
            "twist_centre_y_mm": seg.centre_y_mm,
            "direction": "counter-clockwise" if seg.direction > 0 else "clockwise",
            "start_frame": int(seg.cycles["start_frame"].iloc[0]),
            "start_phase_rad": seg.start_phase_rad,
            "lead_in_frames": seg.lead_in_samples,
            "revolutions": seg.revolutions,
        },
    }
    return cycles, params
