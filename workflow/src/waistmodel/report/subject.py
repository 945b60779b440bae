"""The per-subject report (``waistmodel report``): one self-contained HTML file (figures
embedded as PNG) built from the subject's result files only; it never recomputes a plan. The same
inputs give the same bytes, but for the time it was written (marked volatile). Untrusted text is
escaped by :mod:`waistmodel.report.page`.
"""

from __future__ import annotations

import datetime
import os
from pathlib import Path

import numpy as np

from waistmodel.errors import InputError
from waistmodel.outputs import (
    STAGE_OUTPUTS,
    OutputSet,
    file_name,
    in_folder,
    read_json,
    trial_folder,
)
from waistmodel.records import lineage_problem
from waistmodel.report.execution import execution_files, execution_section
from waistmodel.report.page import Page, new_figure
from waistmodel.report.planning import PLANNING_SECTIONS, corner_table
from waistmodel.report.tables import as_float, read_columns, read_csv_floats, read_cycles

__all__ = ["REPORT_INPUTS", "run_report", "subject_report"]

REPORT_INPUTS = [k for stage in ("model", "plan", "cables") for k in STAGE_OUTPUTS[stage]]
"""The unit's results a report reads (keys of :data:`waistmodel.outputs.RESULTS`), besides each
trial's ``pelvis`` table."""


def _files(unit_dir: Path) -> dict[str, Path]:
    """The paths of the results a report reads: the unit's, then ``trials`` (label -> the
    trial's pelvis table), from the trial labels model.json lists."""
    files = {key: in_folder(key, unit_dir) for key in REPORT_INPUTS}
    labels = read_json(files["model"]).get("trials") or ["1"]
    files["trials"] = {
        label: in_folder("pelvis", Path(trial_folder(str(unit_dir), label, len(labels))))
        for label in labels
    }
    return files


CABLE_COLUMNS = ["t_s", *(f"l{i}_mm" for i in range(1, 5)), *(f"f{i}_N" for i in range(1, 5))]
"""The columns of cables.csv the figures draw."""


def _load(unit_dir: Path) -> dict:
    """The unit's results: tables as {column: numpy array} (:mod:`waistmodel.report.tables`),
    ``cycles`` as a list of row dicts, the JSON files as dicts."""
    files = _files(unit_dir)
    trials = []
    for label, path in files["trials"].items():
        pelvis, meta = read_columns(path)
        trials.append({"label": label, "pelvis_path": path, "pelvis": pelvis, "pelvis_meta": meta})
    data = {
        "trials": trials,
        "pelvis": trials[0]["pelvis"],
        "pelvis_meta": trials[0]["pelvis_meta"],
        "cycles": read_cycles(files["cycles"]),
        "model": read_json(files["model"]),
        "plan": read_json(files["plan"]),
        "trajectory": read_columns(files["trajectory"])[0],
        "grid": read_columns(files["grid"])[0],
        "methods": read_columns(files["methods"])[0],
        "cables": read_csv_floats(files["cables"], CABLE_COLUMNS),
        "cables_summary": read_json(files["cables_summary"]),
    }
    return data


# ---------------------------------------------------------------- sections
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
    step = model.get("centre_step") or {}
    if step.get("mm") is not None:
        page.paragraph(
            f"Largest step of the twist centre between consecutive kept cycles: {step['mm']:.1f} "
            f"mm ({step['fraction']:.2f} of a'), cycles {step['cycles'][0]}–{step['cycles'][1]}"
            + (f" of trial {step['trial']}" if len(trials) > 1 else "")
            + ". Slow sway stays well below 0.2; a weight shift inside the twist band shows as a "
            "step of a third of a' or more.",
            "note",
        )


def _cycle_tables(page: Page, data: dict) -> None:
    cycles = data["cycles"]
    page.heading("Cycles and rationality judgments (paper Tables 1–2)")
    page.paragraph(
        f"{data['model']['cycles_kept']} of {data['model']['cycles_total']} cycles kept. "
        "Parameters of f(i) = a0 + a1·cos(ω·i) + b1·sin(ω·i), i = sample index; a' in mm, ω in "
        "rad/sample."
    )
    shown_as = {
        "trial": "trial",
        "cycle": "cycle",
        "N": "N",
        "a0": "a0 (mm)",
        "a1": "a1 (mm)",
        "b1": "b1 (mm)",
        "w": "ω (rad/sample)",
        "amplitude": "a' (mm)",
        "r2": "R²",
        "rmse": "RMSE (mm)",
    }
    for axis in ("X", "Y"):
        part = [row for row in cycles if row["axis"].upper() == axis]
        several = len({row["trial"] for row in part}) > 1
        shown = {
            label: [row[name] for row in part]
            for name, label in shown_as.items()
            if several or name != "trial"
        }
        shown["decision"] = [
            ("kept" if k else r if r.startswith("rejected") else f"rejected: {r}")
            + (f" ({s})" if s else "")
            for k, r, s in ((row["kept"], row["reason"], row["set_aside"]) for row in part)
        ]
        page.heading(f"{axis} direction", level=3)
        page.table(
            shown,
            digits={"ω (rad/sample)": 4, "R²": 4},
            row_class=["" if row["kept"] else "bad" for row in part],
            left=["trial", "decision"],
        )


def _path_figure(page: Page, data: dict) -> None:
    import cv2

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
            ("ω", value("omega_hz", 4, "Hz")),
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


def _safety(page: Page, data: dict) -> None:
    summary = data["cables_summary"]
    ok = summary.get("verdict") == "pass"
    assumed = summary.get("geometry_status") == "assumed"
    page.heading("Safety verdict")
    robust = summary.get("robust_verdict") or {}
    lines = [f"Warning: {w}" for w in summary.get("warnings", [])]
    if robust.get("verdict") == "fail":
        corner = robust["worst_corner"]
        lines.insert(
            0,
            f"ROBUST VERDICT FAIL: {robust['corners_failed']} corner(s) of the amplitude box "
            f"break a limit; worst a'x {corner['ax_mm']:.2f}, a'y {corner['ay_mm']:.2f} mm: "
            f"{robust['reason']}",
        )
    page.verdict(
        ok,
        ("PASS on the ASSUMED robot geometry" if assumed else "PASS")
        + ": every limit holds at every sample"
        + (
            "; robust verdict over the amplitude box: PASS"
            if robust.get("verdict") == "pass"
            else ""
        )
        if ok
        else "FAIL",
        lines,
    )
    limits = summary.get("limits") or {}
    rows = {"limit": [], "allowed": [], "observed": [], "margin": [], "unit": []}

    def row(limit: str, allowed: str, observed: str, margin: float | None, unit: str) -> None:
        values = (limit, allowed, observed, as_float(margin), unit)  # in the columns' order
        for column, value in zip(rows, values, strict=True):
            rows[column].append(value)

    if "cable_length_mm" in limits:
        item = limits["cable_length_mm"]
        row(
            "cable length",
            f"{item['min']:g} – {item['max']:g}",
            f"{item['observed_min']:.1f} – {item['observed_max']:.1f}",
            item["margin"],
            "mm",
        )
    for key, label, unit in (
        ("cable_speed_mm_s", "cable speed", "mm/s"),
        ("cable_accel_mm_s2", "cable acceleration", "mm/s²"),
    ):
        if key in limits:
            item = limits[key]
            row(label, f"≤ {item['limit']:g}", f"{item['observed_max']:.2f}", item["margin"], unit)
    if "tension_N" in limits:
        item = limits["tension_N"]
        row(
            "tension (worst case over the external wrench box)",
            f"{item['min']:g} – {item['max']:g}",
            f"{item['worst_case_min']:.1f} – {item['worst_case_max']:.1f}",
            item["margin"],
            "N",
        )
    if "cable_clearance_mm" in limits:
        item = limits["cable_clearance_mm"]
        first, second = item["pair"]
        row(
            f"clearance between cables (closest: cables {first} and {second} at "
            f"t = {item['t_s']:.3f} s)",
            "not enforced" if item["limit"] is None else f"≥ {item['limit']:g}",
            f"{item['observed_min']:.1f}",
            np.nan if item["margin"] is None else item["margin"],
            "mm",
        )
    optimum, constraints = data["plan"]["optimum"], data["plan"].get("constraints", {})
    if "alpha_max_rad" in constraints:
        row(
            "waist tilt α_max",
            f"≤ {constraints['alpha_max_rad']:.4f}",
            f"{optimum['alpha_max']:.4f}",
            constraints["alpha_max_rad"] - optimum["alpha_max"],
            "rad",
        )
    if "h_lo_mm" in constraints:
        row(
            "hip–ankle distance h",
            f"{constraints['h_lo_mm']:.1f} – {constraints['h_hi_mm']:.1f}",
            f"{optimum['h_min']:.1f} – {optimum['h_max']:.1f}",
            min(
                optimum["h_min"] - constraints["h_lo_mm"], constraints["h_hi_mm"] - optimum["h_max"]
            ),
            "mm",
        )
    if rows["limit"]:
        page.table(rows, digits=3, left=["limit", "allowed", "observed", "unit"])
    corner_table(page, data)


def subject_report(subject_dir: str | os.PathLike, note: str | None = None) -> str:
    """The per-subject report as one self-contained HTML string (``note``: the sheet's notes)."""
    subject_dir = Path(subject_dir)
    data = _load(subject_dir)
    problem = lineage_problem(subject_dir, data)
    if problem:
        raise InputError(f"{subject_dir}: results do not belong together ({problem}); re-run")
    subject = data["model"].get("subject") or subject_dir.name
    page = Page(
        f"Waist model report — {subject}",
        "waistmodel: Li, Zi, Sun, Zhao, CJME 36:96 (2023) method. Units: mm, s, rad, N.",
    )
    if note:
        page.paragraph(f"Cohort sheet note: {note}", "note")
    for section in (
        _safety,
        _facts,
        _cycle_tables,
        _path_figure,
        _feature_table,
        *PLANNING_SECTIONS,
    ):
        section(page, data)
    execution_section(page, subject_dir)  # the unit's recorded robot runs, if any
    _provenance(page, data)
    return page.html()


def _provenance(page: Page, data: dict) -> None:
    """What the page was computed from: the raw file, versions, and every setting each stage used
    (as the stage recorded it with its results)."""
    used = {
        "ingest": data["pelvis_meta"].get("provenance", {}),
        "model": data["model"].get("provenance", {}),
        "plan": data["plan"].get("provenance", {}),
        "cables": data["cables_summary"].get("provenance", {}),
    }
    source = data["pelvis_meta"].get("source", {})
    page.heading("Provenance")
    page.facts(
        [
            ("report written", page.volatile(_now())),
            ("raw file", f"{source.get('path')} (sha256 {source.get('sha256')})"),
            ("package version", used["model"].get("package_version")),
            ("robot file", (used["cables"].get("inputs") or {}).get("robot", {}).get("path")),
        ]
        + [
            (
                f"{stage} settings (digest {record.get('config_digest')})",
                ", ".join(
                    f"{k} = {_setting(v)}" for k, v in (record.get("settings") or {}).items()
                ),
            )
            for stage, record in used.items()
        ]
    )


def _setting(value: object) -> str:
    """A setting as config.yaml would spell it (null, 6 significant digits)."""
    if value is None:
        return "null"
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def _now() -> str:
    return datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")


def run_report(
    subject_dir: str | os.PathLike, out: str | os.PathLike | None = None, note: str | None = None
) -> dict:
    """``waistmodel report DIR``: write DIR/report.html (or ``out``)."""
    subject_dir = Path(subject_dir)
    out = Path(out) if out else subject_dir / file_name("report")
    text = subject_report(subject_dir, note)
    with OutputSet(out.parent) as files:
        files.path(out.name).write_text(text, encoding="utf-8")
    files = _files(subject_dir)
    return {
        "report": str(out),
        "subject": subject_dir.name,
        "files_in": {
            **{k: v for k, v in files.items() if k != "trials"},
            **{f"pelvis_{label}": path for label, path in files["trials"].items()},
            **execution_files(subject_dir),
        },
        "files_out": {"report": out},
        "text": f"wrote {out}",
    }
