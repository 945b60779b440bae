"""The model sections of the subject report: what was measured per trial, the cycles and the
judgments, the pelvis path with its fits (and an OpenCV ellipse fit as a cross-check), and the
feature points A1-A7; drawn from the model stage's files only."""

from __future__ import annotations

import cv2
import numpy as np

from waistmodel.figures import new_figure
from waistmodel.model.cycles import count_words
from waistmodel.report.page import Page
from waistmodel.report.tables import as_float

__all__ = ["CYCLE_KEY", "FEATURE_KEY", "MODEL_SECTIONS"]


def _trial_facts(meta: dict, pelvis: dict, model: dict) -> list[tuple[str, object]]:
    duration = float(pelvis["time_s"][-1] - pelvis["time_s"][0])
    source = meta.get("source", {})
    rebuilt = meta.get("rebuilt_gaps") or []
    frame = meta.get("frame_source")
    return [
        ("Source file", f"{source.get('path')} ({source.get('format')})"),
        ("sha256", source.get("sha256")),
        ("Frame rate", f"{meta['rate_hz']:g} Hz"),
        ("Frames / duration", f"{meta['n_frames']} frames, {duration:.2f} s"),
        ("Units in file", repr(meta.get("units_found"))),
        ("Waist markers", ", ".join(f"{k} = {v}" for k, v in meta["waist_markers"].items())),
        ("Pelvis layout, lab vertical", _pelvis_fact(meta)),
        ("Frames with a filled waist marker", f"{meta['filled_samples']}"),
        (
            "Long gaps rebuilt (rigid body)",
            "; ".join(
                f"{g['marker']} at {g['start_s']:.2f} s for {g['duration_s']:.2f} s"
                for g in rebuilt
            )
            or "none",
        ),
        (
            "Standing phase",
            f"{meta['standing_s']:.2f} s"
            + (f" (static trial {frame.get('path')})" if isinstance(frame, dict) else ""),
        ),
        (
            "Leg length H",
            f"{model['leg_length_mm']:.1f} mm (from {meta.get('leg_length_source') or '—'})",
        ),
    ]


def _pelvis_fact(meta: dict) -> str:
    """``corners; up +z (how it was found); trimmed …`` (older results: what they record)."""
    trim = meta.get("trimmed") or {}
    cut = [
        f"{trim[f'{end}_frames']} frames ({trim[f'{end}_s']:.2f} s) at the {end}"
        for end in ("start", "end")
        if trim.get(f"{end}_frames")
    ]
    return (
        f"{meta.get('pelvis_layout') or '—'}; up {meta.get('up_lab') or '—'}"
        + (f" ({meta['up_source']})" if meta.get("up_source") else "")
        + (f"; edges trimmed: {', '.join(cut)}" if cut else "")
    )


def _facts(page: Page, data: dict) -> None:
    model, trials = data["model"], data["trials"]
    page.heading("Subject and trial" if len(trials) == 1 else f"Subject and {len(trials)} trials")
    for trial in trials:
        if len(trials) > 1:
            page.heading(f"Trial {trial['label']}", level=3)
        page.facts(_trial_facts(trial["pelvis_meta"], trial["pelvis"], model))
    excluded = model.get("excluded_cycles") or {}
    if excluded:
        page.paragraph(
            "Excluded by hand in the cohort sheet (exclude_cycles, the coordinator's decision): "
            + "; ".join(f"trial {t}: cycles {', '.join(map(str, c))}" for t, c in excluded.items()),
            "note",
        )
    for warning in model.get("warnings") or []:
        page.paragraph(f"Warning: {warning}", "warning-note")
    spread = model.get("centre_spread") or {}
    if spread.get("mm") is not None:
        page.paragraph(
            "Twist centre of the kept cycles over the trial"
            + (f" (trial {spread['trial']}, the largest)" if len(trials) > 1 else "")
            + f": spread {spread['spread_mm']:.1f} mm (RMS about its mean), drift "
            f"{spread['drift_mm']:.1f} mm (first to last third), {spread['fraction']:.2f} of a'. "
            "The demo's slow sway stays below about 0.2; weight shifts that move the answer go "
            "beyond max_centre_spread_fraction and are warned above.",
            "note",
        )


def _cycle_tables(page: Page, data: dict) -> None:
    cycles, model = data["cycles"], data["model"]
    page.heading("Cycles and rationality judgments (paper Tables 1–2)")
    page.paragraph(
        count_words(model["cycles_kept"], model["cycles_total"], model.get("cycles_rejected") or {})
        + ". A cycle is one revolution of the waist; it is kept only when both its X and its Y "
        "fit pass every judgment. Each rejected cycle is counted once, under the first of the "
        "reasons its two axes gave, in the order: excluded in the cohort sheet, incomplete "
        "cycle, excessive fitting residual, >3σ. The tables per axis give each axis' own "
        "decision. Parameters of f(i) = a0 + a1·cos(ω·i) + b1·sin(ω·i), i = sample index."
    )
    several = len({row["trial"] for row in cycles}) > 1
    _rejected_table(page, model, several)
    for axis in ("X", "Y"):
        part = [row for row in cycles if row["axis"].upper() == axis]
        page.heading(f"{axis} direction (each axis' own decision)", level=3)
        page.table(
            _axis_columns(part, several),
            digits={"ω (Hz)": 4, "period (s)": 2, "R²": 4},
            row_class=["" if row["kept"] else "bad" for row in part],
            left=["trial", "decision"],
        )
    page.paragraph(
        "Detail: the fit's own ω is in rad/sample (the paper's Tables 1–2 unit), cycles.csv "
        f"column w; ω (Hz) = ω · frame rate / 2π, the mean over the kept cycles "
        f"{model.get('omega_rad_per_sample', float('nan')):.5f} rad/sample at "
        f"{model.get('rate_hz', float('nan')):g} Hz.",
        "note",
    )
    page.key(CYCLE_KEY)


CYCLE_KEY = (
    ("N", "samples in the cycle"),
    ("a0", "the cycle's centre along the axis, mm"),
    ("a1, b1", "the fit's cosine and sine terms, mm"),
    ("a'", "the cycle's amplitude, √(a1² + b1²): half its range along the axis, mm"),
    ("ω, period", "twisting frequency (revolutions per second, Hz) and seconds per revolution"),
    ("R², RMSE", "how well the fit follows the cycle: R² near 1 and a small RMSE (mm) are good"),
    ("incomplete cycle", "N far from the median N (±25 % by default): a cut or hurried cycle"),
    ("excessive fitting residual", "R² below r2_min or RMSE above a fraction of a'"),
    (">3σ", "the cycle's centre a0 lies more than 3 standard deviations from the others': the "
     "subject shifted while twisting"),
    ("(min), (max)", "the cycles with the smallest and largest a0, set aside while the spread of "
     "the others is computed, then judged like every other cycle; 'kept (min)' passed"),
    ("rejected on x: …", "this axis kept the cycle, the other axis rejected it"),
)  # fmt: skip
"""The key under the cycle tables."""


def _rejected_table(page: Page, model: dict, several: bool) -> None:
    """The rejected cycles, one row each: the reason counted, and each axis' own reason."""
    rejected = model.get("rejected") or []
    if not rejected or "by_axis" not in rejected[0]:
        return
    table = {"trial": [r["trial"] for r in rejected]} if several else {}
    table |= {
        "cycle": [r["cycle"] for r in rejected],
        "counted as": [r["reason"] for r in rejected],
        "X decision": [r["by_axis"].get("x") or "kept on X" for r in rejected],
        "Y decision": [r["by_axis"].get("y") or "kept on Y" for r in rejected],
    }
    page.heading("Rejected cycles", level=3)
    page.table(table, left=["trial", "counted as", "X decision", "Y decision"])


_AXIS_COLUMNS = {
    "trial": "trial",
    "cycle": "cycle",
    "N": "N",
    "a0": "a0 (mm)",
    "a1": "a1 (mm)",
    "b1": "b1 (mm)",
    "amplitude": "a' (mm)",
    "w_hz": "ω (Hz)",
    "r2": "R²",
    "rmse": "RMSE (mm)",
}


def _axis_columns(part: list[dict], several: bool) -> dict[str, list]:
    """One axis' rows of cycles.csv as the table's columns (ω in Hz and the period in s)."""
    shown: dict[str, list] = {}
    for name, label in _AXIS_COLUMNS.items():
        if several or name != "trial":
            shown[label] = [row[name] for row in part]
        if name == "w_hz":
            shown["period (s)"] = [1.0 / row[name] if row[name] > 0 else None for row in part]
    shown["decision"] = [
        ("kept" if k else r if r.startswith("rejected") else f"rejected: {r}")
        + (f" ({s})" if s else "")
        for k, r, s in ((row["kept"], row["reason"], row["set_aside"]) for row in part)
    ]
    return shown


def _path_figure(page: Page, data: dict) -> None:
    cycles, model, trials = data["cycles"], data["model"], data["trials"]
    fig = new_figure(9.4, 6.2, margins_in=(0.75, 0.6, 0.15, 0.15))
    ax = fig.add_subplot()
    kept_points = []
    palette = ("#1f77b4", "#9467bd", "#17becf", "#8c564b", "#e377c2")
    for k, trial in enumerate(trials):
        pelvis = trial["pelvis"]
        x, y = pelvis["X_mm"], pelvis["Y_mm"]
        name = "whole trial" if len(trials) == 1 else "whole trials"
        moving = ~pelvis["standing"] & ~np.isnan(x) & ~np.isnan(y)
        ax.plot(x[moving], y[moving], color="#b8c0cc", lw=0.8, label=name if k == 0 else None)
        kept_x_rows = [
            row
            for row in cycles
            if row["axis"].upper() == "X" and row["trial"] == trial["label"] and row["kept"]
        ]
        frames = pelvis["frame"]
        colour = palette[k % len(palette)]
        for row in kept_x_rows:
            inside = (frames >= row["start_frame"]) & (frames <= row["end_frame"])
            kept_points.append(np.column_stack((x[inside], y[inside])))
            ax.plot(*kept_points[-1].T, color=colour, lw=0.9, alpha=0.7)
        label = "kept cycles" if len(trials) == 1 else f"kept cycles, trial {trial['label']}"
        ax.plot([], [], color=colour, label=label)
    theta = np.linspace(0, 2 * np.pi, 361)
    cx, cy = model["centre_x_mm"], model["centre_y_mm"]
    ax.plot(
        cx + model["amplitude_x_mm"] * np.cos(theta),
        cy + model["amplitude_y_mm"] * np.sin(theta),
        color="#d62728",
        lw=2,
        label="fourier1 model (mean of kept cycles)",
    )
    ci = model.get("ci95") or {}
    corners = [(x, y) for x in ci.get("amplitude_x_mm", []) for y in ci.get("amplitude_y_mm", [])]
    for k, (corner_x, corner_y) in enumerate(corners):
        ax.plot(
            cx + corner_x * np.cos(theta),
            cy + corner_y * np.sin(theta),
            color="#d62728",
            lw=0.8,
            ls=":",
            label="corners of the 95 % amplitude box" if k == 0 else None,
        )
    check = None
    if kept_points:
        points = np.concatenate(kept_points).astype(np.float32)
        (ex, ey), (w, h), angle = cv2.fitEllipse(points)
        rad = np.deg2rad(angle)
        px = ex + w / 2 * np.cos(theta) * np.cos(rad) - h / 2 * np.sin(theta) * np.sin(rad)
        py = ey + w / 2 * np.cos(theta) * np.sin(rad) + h / 2 * np.sin(theta) * np.cos(rad)
        ax.plot(px, py, color="#ff7f0e", lw=1.4, ls="--", label="OpenCV fitEllipse (cross-check)")
        check = (ex, ey, w / 2, h / 2, angle)
    points = model["feature_points"]
    for name in ("A1", "A2", "A3", "A4", "A5"):
        x, y = points[name][0], points[name][1]
        ax.plot(x, y, "ko", ms=4)
        ax.annotate(name, (x, y), textcoords="offset points", xytext=(5, 5))
    ax.set_xlabel("X anterior (mm)")
    ax.set_ylabel("Y left (mm)")
    ax.set_aspect("equal")
    ax.set_anchor("W")  # the equal-aspect axes to the left, the legend beside it, off the data
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False)
    page.heading("Horizontal pelvis path (paper Fig. 2)")
    page.figure(
        fig,
        "Pelvis centre in the subject frame seen from above (each trial in its own subject "
        "frame); feature points A1–A5 relative to the standing centre.",
        "path",
    )
    if check is not None:
        ex, ey, rx, ry, angle = check
        page.table(
            {
                "ellipse": ["fourier1 model", "OpenCV fitEllipse"],
                "centre X (mm)": [float(cx), ex],
                "centre Y (mm)": [float(cy), ey],
                "semi-axis 1 (mm)": [float(model["amplitude_x_mm"]), rx],
                "semi-axis 2 (mm)": [float(model["amplitude_y_mm"]), ry],
                "rotation (deg)": [0.0, angle],
            },
            digits=2,
            left=["ellipse"],
        )


def _feature_table(page: Page, data: dict) -> None:
    model = data["model"]
    ci = model.get("ci95") or {}

    def value(key: str, digits: int, unit: str) -> str:
        text = f"{model[key]:.{digits}f} {unit}"
        if key in ci:
            lo, hi = ci[key]
            text += f" (95 % interval {lo:.{digits}f} to {hi:.{digits}f})"
        return text

    page.heading("Waist model and feature points")
    page.facts(
        [
            ("a'x", value("amplitude_x_mm", 2, "mm")),
            ("a'y", value("amplitude_y_mm", 2, "mm")),
            ("centre a_x", value("centre_x_mm", 2, "mm")),
            ("centre a_y", value("centre_y_mm", 2, "mm")),
            ("twisting frequency ω", value("omega_hz", 4, "Hz")),
            ("period", f"{model['period_s']:.2f} s per revolution" if "period_s" in model else "—"),
            ("H", f"{model['leg_length_mm']:.1f} mm"),
        ]
    )
    boot, needed = model.get("bootstrap") or {}, model.get("cycles_needed_2pct") or {}
    if ci:
        page.paragraph(
            f"Intervals: bootstrap over the {model['cycles_kept']} kept cycles (X and Y drawn "
            f"together), {boot.get('method')}, {boot.get('n_resamples')} resamples, seed "
            f"{boot.get('seed')}.",
            "note",
        )
    elif model.get("ci95_reason"):
        page.paragraph(f"No intervals: {model['ci95_reason']}.", "note")
    if needed.get("x") and needed.get("y"):
        page.paragraph(
            f"Precision for the next capture: record at least {max(needed['x'], needed['y'])} "
            f"kept cycles for a 95 % interval of ±2 % on both amplitudes (a'x needs "
            f"{needed['x']}, a'y {needed['y']}; this unit has {model['cycles_kept']})."
        )
    points = model["feature_points"]
    page.table(
        {
            "point": list(points),
            **{
                f"{axis} (mm)": [as_float(p[k]) for p in points.values()]
                for k, axis in enumerate("XYZ")
            },
        },
        digits=3,
        left=["point"],
    )
    page.key(FEATURE_KEY)


FEATURE_KEY = (
    ("a'x, a'y", "the waist's twisting amplitudes, forward–back (X) and left–right (Y): the means "
     "over the kept cycles, mm"),
    ("centre a_x, a_y", "where the twist is centred, relative to the standing pelvis, mm"),
    ("ω", "twisting frequency, revolutions per second (Hz); the period is its inverse"),
    ("H", "leg length, hip to ankle, mm: the pelvis moves on a sphere of this radius"),
    ("A1–A7", "feature points the training path passes: A1 standing, A2–A5 front, left, back, "
     "right, A6 = A2, A7 = A1; Z is how far the pelvis drops there"),
    ("95 % interval", "how far the mean could move if the kept cycles were drawn again "
     "(bootstrap over the cycles): a narrow interval is a precise model"),
)  # fmt: skip
"""The key under the waist model's table."""


MODEL_SECTIONS = (_facts, _cycle_tables, _path_figure, _feature_table)
"""The model sections in page order; each takes the page and the report's data."""
