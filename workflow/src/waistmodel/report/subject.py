"""Reports people read: the per-subject report and the cohort summary.

Each report is one self-contained HTML file (figures embedded as PNG) built from a subject's result
files only; the same inputs give the same bytes. Untrusted text is escaped by :mod:`htmlpage`.
"""

from __future__ import annotations

import datetime
import os
from pathlib import Path

import numpy as np
import pandas as pd

from waistmodel.errors import InputError
from waistmodel.outputs import STAGE_OUTPUTS, OutputSet, read_json, read_parquet, result_path
from waistmodel.plan.optimize import plan_spline
from waistmodel.records import expected_runs, lineage_problem, remove_results, subject_state
from waistmodel.report.page import Page, new_figure

__all__ = ["cohort_summary", "run_report", "run_summary", "subject_report"]

_AXES = ("x", "y", "z")
_METHOD_STYLE = {
    "quintic": dict(color="#1f77b4", lw=1.2),
    "cycloid": dict(color="#2ca02c", lw=1.2),
    "B-spline optimum": dict(color="#d62728", lw=1.8),
}


_READ = [key for stage in ("ingest", "model", "plan", "cables") for key in STAGE_OUTPUTS[stage]]


def _files(subject_dir: Path) -> dict[str, Path]:
    """The results a report reads (keys of :data:`waistmodel.outputs.RESULTS`)."""
    results, subject = subject_dir.parent, subject_dir.name
    return {key: Path(result_path(key, results, subject=subject)) for key in _READ}


def _load(subject_dir: Path) -> dict:
    files = _files(subject_dir)
    pelvis, pelvis_meta = read_parquet(files["pelvis"])
    data = {
        "pelvis": pelvis,
        "pelvis_meta": pelvis_meta,
        "cycles": pd.read_csv(files["cycles"]),
        "model": read_json(files["model"]),
        "plan": read_json(files["plan"]),
        "trajectory": read_parquet(files["trajectory"])[0],
        "grid": read_parquet(files["grid"])[0],
        "cables": pd.read_csv(files["cables"]),
        "cables_summary": read_json(files["cables_summary"]),
    }
    return data


# ---------------------------------------------------------------- sections
def _facts(page: Page, data: dict) -> None:
    meta, model = data["pelvis_meta"], data["model"]
    pelvis = data["pelvis"]
    duration = float(pelvis["time_s"].iloc[-1] - pelvis["time_s"].iloc[0])
    source = meta.get("source", {})
    rebuilt = meta.get("rebuilt_gaps") or []
    page.heading("Subject and trial")
    page.facts(
        [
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
            ("Standing phase", f"{meta['standing_s']:.2f} s"),
            (
                "Leg length H",
                f"{model['leg_length_mm']:.1f} mm (from {meta.get('leg_length_source') or '—'})",
            ),
        ]
    )


def _cycle_tables(page: Page, data: dict) -> None:
    cycles = data["cycles"]
    page.heading("Cycles and rationality judgments (paper Tables 1–2)")
    page.paragraph(
        f"{data['model']['cycles_kept']} of {data['model']['cycles_total']} cycles kept. "
        "Parameters of f(i) = a0 + a1·cos(ω·i) + b1·sin(ω·i), i = sample index; a' in mm, ω in "
        "rad/sample."
    )
    for axis in ("X", "Y"):
        part = cycles[cycles["axis"].str.upper() == axis]
        shown = part[["cycle", "N", "a0", "a1", "b1", "w", "amplitude", "r2", "rmse"]].copy()
        shown.columns = [
            "cycle",
            "N",
            "a0 (mm)",
            "a1 (mm)",
            "b1 (mm)",
            "ω (rad/sample)",
            "a' (mm)",
            "R²",
            "RMSE (mm)",
        ]
        set_aside = part["set_aside"].fillna("").astype(str)
        reasons = part["reason"].fillna("").astype(str)
        shown["decision"] = [
            ("kept" if k else r if r.startswith("rejected") else f"rejected: {r}")
            + (f" ({s})" if s else "")
            for k, r, s in zip(part["kept"], reasons, set_aside, strict=True)
        ]
        page.heading(f"{axis} direction", level=3)
        page.table(
            shown,
            digits={"ω (rad/sample)": 4, "R²": 4},
            row_class=["" if k else "bad" for k in part["kept"]],
            left=["decision"],
        )


def _path_figure(page: Page, data: dict) -> None:
    import cv2

    pelvis, cycles, model = data["pelvis"], data["cycles"], data["model"]
    moving = pelvis[~pelvis["standing"]].dropna(subset=["X_mm", "Y_mm"])
    fig = new_figure(8.5, 6.2)
    ax = fig.add_subplot()
    ax.plot(moving["X_mm"], moving["Y_mm"], color="#b8c0cc", lw=0.8, label="whole trial")
    kept_rows = cycles[(cycles["axis"].str.upper() == "X") & cycles["kept"]]
    frames = pelvis["frame"].to_numpy()
    kept_points = []
    for row in kept_rows.itertuples():
        inside = (frames >= row.start_frame) & (frames <= row.end_frame)
        kept_points.append(pelvis.loc[inside, ["X_mm", "Y_mm"]].to_numpy())
        ax.plot(*kept_points[-1].T, color="#1f77b4", lw=0.9, alpha=0.7)
    ax.plot([], [], color="#1f77b4", label="kept cycles")
    theta = np.linspace(0, 2 * np.pi, 361)
    cx, cy = model["centre_x_mm"], model["centre_y_mm"]
    ax.plot(
        cx + model["amplitude_x_mm"] * np.cos(theta),
        cy + model["amplitude_y_mm"] * np.sin(theta),
        color="#d62728",
        lw=2,
        label="fourier1 model (mean of kept cycles)",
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
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    page.heading("Horizontal pelvis path (paper Fig. 2)")
    page.figure(
        fig,
        "Pelvis centre in the subject frame seen from above; feature points A1–A5 "
        "relative to the standing centre.",
        "path",
    )
    if check is not None:
        ex, ey, rx, ry, angle = check
        page.table(
            pd.DataFrame(
                {
                    "ellipse": ["fourier1 model", "OpenCV fitEllipse"],
                    "centre X (mm)": [cx, ex],
                    "centre Y (mm)": [cy, ey],
                    "semi-axis 1 (mm)": [model["amplitude_x_mm"], rx],
                    "semi-axis 2 (mm)": [model["amplitude_y_mm"], ry],
                    "rotation (deg)": [0.0, angle],
                }
            ),
            digits=2,
            left=["ellipse"],
        )


def _feature_table(page: Page, data: dict) -> None:
    model = data["model"]
    page.heading("Waist model and feature points")
    page.facts(
        [
            ("a'x", f"{model['amplitude_x_mm']:.2f} mm"),
            ("a'y", f"{model['amplitude_y_mm']:.2f} mm"),
            ("centre (a_x, a_y)", f"({model['centre_x_mm']:.2f}, {model['centre_y_mm']:.2f}) mm"),
            ("ω", f"{model['omega_hz']:.4f} Hz"),
            ("H", f"{model['leg_length_mm']:.1f} mm"),
        ]
    )
    rows = [[name, *values] for name, values in model["feature_points"].items()]
    page.table(
        pd.DataFrame(rows, columns=["point", "X (mm)", "Y (mm)", "Z (mm)"]),
        digits=3,
        left=["point"],
    )


def _quintic_mode(plan: dict) -> str:
    """The quintic boundary mode the plan stage used (its methods key ``quintic_<mode>``)."""
    return next(k for k in plan["methods"] if k.startswith("quintic_")).removeprefix("quintic_")


def _method_curves(data: dict) -> tuple[np.ndarray, dict]:
    from waistmodel.plan.p2p import cycloid_plan, quintic_plan
    from waistmodel.plan.path import ReferencePath

    model, plan = data["model"], data["plan"]
    duration = float(plan["duration_s"])
    reference = ReferencePath(
        model["amplitude_x_mm"],
        model["amplitude_y_mm"],
        model["leg_length_mm"],
        duration,
        float(plan.get("kt", 1.0)),
    )
    spline = plan_spline(plan)
    t = np.linspace(0.0, duration, 1601)
    quintic, cycloid = quintic_plan(reference, _quintic_mode(plan)), cycloid_plan(reference)
    curves = {
        "quintic": [quintic(t, nu) for nu in range(4)],
        "cycloid": [cycloid(t, nu) for nu in range(4)],
        "B-spline optimum": [spline(t, nu) for nu in range(4)],
    }
    return t, curves


def _method_figures(page: Page, data: dict) -> None:
    t, curves = _method_curves(data)
    page.heading("Three planning methods (paper Figs. 4–7)")
    names = ["displacement (mm)", "velocity (mm/s)", "acceleration (mm/s²)", "jerk (mm/s³)"]
    fig = new_figure(11.0, 9.0)
    axes = fig.subplots(4, 3, sharex=True)
    for nu, quantity in enumerate(names):
        for k, axis in enumerate(_AXES):
            for method, values in curves.items():
                axes[nu, k].plot(t, values[nu][:, k], label=method, **_METHOD_STYLE[method])
            axes[nu, k].grid(alpha=0.3)
            axes[0, k].set_title(f"{axis.upper()} axis", fontsize=10)
            axes[-1, k].set_xlabel("t (s)")
        axes[nu, 0].set_ylabel(quantity, fontsize=9)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside upper center", ncol=3, fontsize=9, frameon=False)
    page.figure(
        fig,
        "Displacement, velocity, acceleration and jerk of the three methods "
        "(rows) per axis (columns): paper Figs. 4-7.",
        "methods",
    )
    # the side-by-side the plan stage computed (peaks per segment, exact B-spline j_max)
    peaks = []
    for key, summary in data["plan"]["methods"].items():
        row = {"method": key.replace("_", " ")}
        for field, label in (
            ("peak_speed_mm_s", "v"),
            ("peak_accel_mm_s2", "a"),
            ("peak_jerk_mm_s3", "jerk"),
        ):
            for k, axis in enumerate(_AXES):
                row[f"max |{label}{axis}|"] = summary[field][k]
        row["jerk at start"] = summary["jerk_start_mm_s3"]
        row["jerk at end"] = summary["jerk_end_mm_s3"]
        row["passes A1–A7"] = summary["passes_feature_points"]
        peaks.append(row)
    table = pd.DataFrame(peaks).set_index("method").T  # one column per method: fits the page
    table.index.name = "peak"
    page.table(table.reset_index(), digits=3, left=["peak"])
    page.paragraph("v in mm/s, a in mm/s², jerk in mm/s³ (from plan.json).", "note")


def _factor_figures(page: Page, data: dict) -> None:
    from matplotlib.colors import LogNorm, Normalize

    grid, plan = data["grid"], data["plan"]
    optimum = plan["optimum"]
    page.heading("Rehabilitation evaluation factors over (ka, kb) (paper Fig. 8)")
    fig = new_figure(11.0, 3.8)
    axes = fig.subplots(1, 3)
    valid = grid[grid["valid"]]
    kas, kbs = np.unique(grid["ka"]), np.unique(grid["kb"])
    for axis, column, label in zip(
        axes,
        ("j_max", "alpha_max", "h_max"),
        ("j_max (mm/s³)", "α_max (rad)", "h_max (mm)"),
        strict=True,
    ):
        surface = valid.pivot_table(index="kb", columns="ka", values=column).reindex(
            index=kbs, columns=kas
        )
        values = surface.to_numpy()
        low, high = np.nanpercentile(values, [1, 95])  # the edge kb -> 1.5 explodes
        norm = LogNorm(low, high) if column == "j_max" else Normalize(low, high)
        image = axis.pcolormesh(kas, kbs, values, shading="auto", cmap="viridis", norm=norm)
        fig.colorbar(image, ax=axis, shrink=0.85)
        infeasible = valid[~valid["feasible"]]
        if len(infeasible):
            axis.plot(infeasible["ka"], infeasible["kb"], ",", color="white", alpha=0.4)
        axis.plot(optimum["ka"], optimum["kb"], "r*", ms=12, mec="white")
        axis.set_title(label, fontsize=10)
        axis.set_xlabel("ka")
        axis.set_ylabel("kb")
    page.figure(
        fig,
        "Factor surfaces over the node parameters (colour range clipped to the 1st-95th "
        "percentile; j_max on a log scale); the star is the constrained optimum, white dots "
        "are grid points outside the constraints.",
        "factors",
    )
    rows = []
    for name in ("uniform", "optimum"):
        f = plan[name]
        rows.append([name, f["ka"], f["kb"], f["j_max"], f["alpha_max"], f["h_min"], f["h_max"]])
    page.table(
        pd.DataFrame(
            rows,
            columns=[
                "spline",
                "ka",
                "kb",
                "j_max (mm/s³)",
                "α_max (rad)",
                "h_min (mm)",
                "h_max (mm)",
            ],
        ),
        digits={
            "ka": 3,
            "kb": 3,
            "j_max (mm/s³)": 4,
            "α_max (rad)": 4,
            "h_min (mm)": 1,
            "h_max (mm)": 1,
        },
        left=["spline"],
    )


def _jerk_figure(page: Page, data: dict) -> None:
    from waistmodel.plan.bspline import quintic_bspline

    plan, model = data["plan"], data["model"]
    duration = float(plan["duration_s"])
    spline = plan_spline(plan)
    points = np.array([model["feature_points"][f"A{i}"] for i in range(1, 8)])
    uniform = quintic_bspline(points, 1.0, 1.0, duration)
    t = np.linspace(0, duration, 2001)
    fig = new_figure(9.0, 3.6)
    ax = fig.add_subplot()
    ax.plot(t, np.linalg.norm(uniform(t, 3), axis=1), color="#7f7f7f", label="before (ka = kb = 1)")
    ax.plot(
        t,
        np.linalg.norm(spline(t, 3), axis=1),
        color="#d62728",
        label=f"after (ka = {plan['optimum']['ka']:.2f}, kb = {plan['optimum']['kb']:.2f})",
    )
    ax.set_xlabel("t (s)")
    ax.set_ylabel("|j| (mm/s³)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    page.heading("Jerk before and after optimisation (paper Fig. 9)")
    page.figure(fig, "Norm of the 3-D jerk of the uniform and the optimised B-spline.", "jerk")


def _trajectory_figure(page: Page, data: dict) -> None:
    trajectory, model = data["trajectory"], data["model"]
    fig = new_figure(7.5, 6.0)
    ax = fig.add_subplot(projection="3d")
    ax.plot(trajectory["x_mm"], trajectory["y_mm"], trajectory["z_mm"], color="#d62728")
    points = np.array([model["feature_points"][f"A{i}"] for i in range(1, 8)])
    ax.scatter(points[:, 0], points[:, 1], points[:, 2], color="k", s=14)
    for i, p in enumerate(points[:5], start=1):
        ax.text(p[0], p[1], p[2], f"A{i}", fontsize=8)
    ax.set_xlabel("X (mm)")
    ax.set_ylabel("Y (mm)")
    ax.set_zlabel("Z (mm)")
    page.heading("Optimised training trajectory (paper Fig. 11)")
    page.figure(fig, "Pelvis path of the optimised B-spline relative to A1, subject frame.", "3d")


def _cable_figures(page: Page, data: dict) -> None:
    cables = data["cables"]
    step = max(1, len(cables) // 4000)
    part = cables.iloc[::step]
    fig = new_figure(9.5, 5.4)
    axes = fig.subplots(2, 1, sharex=True)
    for i in range(1, 5):
        axes[0].plot(part["t_s"], part[f"l{i}_mm"], label=f"cable {i}")
        axes[1].plot(part["t_s"], part[f"f{i}_N"], label=f"cable {i}")
    axes[0].set_ylabel("length (mm)")
    axes[1].set_ylabel("tension (N)")
    axes[1].set_xlabel("t (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, ncol=4)
    page.heading("Cable schedule (paper Fig. 12)")
    page.figure(fig, "Cable lengths and tensions over the training trajectory.", "cables")


def _safety(page: Page, data: dict) -> None:
    summary = data["cables_summary"]
    ok = summary.get("verdict") == "pass"
    assumed = summary.get("geometry_status") == "assumed"
    page.heading("Safety verdict")
    page.verdict(
        ok,
        ("PASS on the ASSUMED robot geometry" if assumed else "PASS")
        + ": every limit holds at every sample"
        if ok
        else "FAIL",
        [f"Warning: {w}" for w in summary.get("warnings", [])],
    )
    limits = summary.get("limits") or {}
    rows = []

    def row(limit: str, allowed: str, observed: str, margin: float, unit: str) -> None:
        rows.append(
            {
                "limit": limit,
                "allowed": allowed,
                "observed": observed,
                "margin": margin,
                "unit": unit,
            }
        )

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
    if rows:
        page.table(pd.DataFrame(rows), digits=3, left=["limit", "allowed", "observed", "unit"])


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
        _method_figures,
        _factor_figures,
        _jerk_figure,
        _trajectory_figure,
        _cable_figures,
    ):
        section(page, data)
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
    out = Path(out) if out else subject_dir / "report.html"
    text = subject_report(subject_dir, note)
    with OutputSet(out.parent) as files:
        files.path(out.name).write_text(text, encoding="utf-8")
    return {
        "report": str(out),
        "subject": subject_dir.name,
        "files_in": _files(subject_dir),
        "files_out": {"report": out},
        "text": f"wrote {out}",
    }


# ---------------------------------------------------------------- cohort
_SUMMARY_COLUMNS = [
    "subject",
    "status",
    "stage",
    "reason",
    "amplitude_x_mm",
    "amplitude_y_mm",
    "leg_length_mm",
    "cycles_kept",
    "cycles_total",
    "ka",
    "kb",
    "j_max_mm_s3",
    "alpha_max_rad",
    "verdict",
    "geometry_status",
    "notes",
]


def cohort_summary(
    results_dir: str | os.PathLike,
    cohort: dict[str, dict],
    config: dict | None = None,
) -> pd.DataFrame:
    """One row per subject of ``cohort`` (checked sheet rows): ``complete`` with the model,
    optimum and verdict, or ``failed`` / ``stale`` with the stage and one-line reason.

    A subject is complete only when its whole chain is current (:func:`subject_state`: every
    stage's latest attempt succeeded, on the files the stage before it wrote, back to the raw
    file, with the sheet row's arguments and, given ``config``, the run's settings).
    """
    rows = []
    for subject, sheet_row in cohort.items():
        expected = expected_runs(sheet_row, config) if config is not None else None
        state = subject_state(results_dir, subject, expected)
        row: dict = {
            "subject": subject,
            "status": state.status,
            "stage": state.stage,
            "reason": state.reason,
            "notes": sheet_row.get("notes") or "",
        }
        if state.current:
            path = {k: result_path(k, results_dir, subject=subject) for k in _READ}
            model = read_json(path["model"])
            optimum = read_json(path["plan"])["optimum"]
            cables = read_json(path["cables_summary"])
            row.update(
                amplitude_x_mm=model["amplitude_x_mm"],
                amplitude_y_mm=model["amplitude_y_mm"],
                leg_length_mm=model["leg_length_mm"],
                cycles_kept=model["cycles_kept"],
                cycles_total=model["cycles_total"],
                ka=optimum["ka"],
                kb=optimum["kb"],
                j_max_mm_s3=optimum["j_max"],
                alpha_max_rad=optimum["alpha_max"],
                verdict=cables.get("verdict"),
                geometry_status=cables.get("geometry_status"),
            )
        rows.append(row)
    table = pd.DataFrame(rows).reindex(columns=_SUMMARY_COLUMNS)
    return table.astype({"cycles_kept": "Int64", "cycles_total": "Int64"})


def _summary_page(table: pd.DataFrame, sheet: str | os.PathLike, results_dir: Path) -> str:
    counts = table["status"].value_counts()
    complete, failed, stale = (int(counts.get(k, 0)) for k in ("complete", "failed", "stale"))
    assumed = (table["geometry_status"] == "assumed").any()
    page = Page("Cohort summary", f"{len(table)} subjects from {sheet}")
    page.verdict(
        complete == len(table),
        f"{complete} complete, {failed} failed, {stale} stale",
        [
            "Robot geometry ASSUMED: every verdict below was computed on the default geometry, not "
            "a measured robot; do not drive a robot with these schedules"
        ]
        if assumed
        else [],
    )
    if (results_dir / "paper" / "report.html").is_file():
        page.link("the paper's numbers beside ours", "../paper/report.html", "Method check: ")
    links, log_links = [], []
    for row in table.itertuples(index=False):
        links.append(f"../{row.subject}/report.html" if row.status == "complete" else None)
        failed_at = row.stage if isinstance(row.stage, str) else None
        log = result_path("log", ".", subject=row.subject, stage=failed_at or "")
        log_links.append(f".{log}" if failed_at else None)  # ./logs/... -> ../logs/...
    verdicts = [
        "—" if pd.isna(v) else f"{v} (ASSUMED geometry)" if g == "assumed" else str(v)
        for v, g in zip(table["verdict"], table["geometry_status"], strict=True)
    ]
    shown = pd.DataFrame(
        {
            "subject": table["subject"],
            "status": [
                s if pd.isna(st) else f"{s} at {st}"
                for s, st in zip(table["status"], table["stage"], strict=True)
            ],
            "a'x (mm)": table["amplitude_x_mm"],
            "a'y (mm)": table["amplitude_y_mm"],
            "H (mm)": table["leg_length_mm"],
            "cycles kept": [
                "—" if pd.isna(k) else f"{k} / {t}"
                for k, t in zip(table["cycles_kept"], table["cycles_total"], strict=True)
            ],
            "ka": table["ka"],
            "kb": table["kb"],
            "j_max (mm/s³)": table["j_max_mm_s3"],
            "α_max (rad)": table["alpha_max_rad"],
            "verdict": verdicts,
            "reason": table["reason"].fillna(""),
            "notes": table["notes"].fillna(""),
        }
    )
    page.table(
        shown,
        digits={
            "a'x (mm)": 2,
            "a'y (mm)": 2,
            "H (mm)": 1,
            "ka": 2,
            "kb": 2,
            "j_max (mm/s³)": 4,
            "α_max (rad)": 4,
        },
        left=["subject", "status", "cycles kept", "verdict", "reason", "notes"],
        row_class=[{"failed": "bad", "stale": "warn"}.get(s, "") for s in table["status"]],
        links={"subject": links, "status": log_links},
    )
    page.paragraph(
        "A subject is complete only when every stage's latest attempt succeeded on what the "
        "stage before it wrote, back to the current raw file, sheet row and config; the status "
        "of a failed or stale subject links to the log of that stage.",
        "note",
    )
    return page.html()


def run_summary(
    results_dir: str | os.PathLike,
    sheet: str | os.PathLike,
    config: dict | None = None,
    out_dir: str | os.PathLike | None = None,
) -> dict:
    """``waistmodel summary``: write ``summary.csv`` and ``summary.html`` for the cohort sheet.

    ``config``: the run's effective config (settings sections, ``robot``). A subject whose
    stage failed loses what that stage and the later ones wrote earlier: those files came from
    inputs that are no longer there, and no stale report or schedule may be left to hand on.
    """
    from waistmodel.cohort import load_cohort

    results_dir = Path(results_dir)
    raw_root = (config or {}).get("raw_root", "raw")
    cohort = load_cohort(sheet, raw_root, check_files=False)  # checked when the run started
    table = cohort_summary(results_dir, cohort, config)
    for row in table.itertuples(index=False):
        if row.status == "failed":
            remove_results(results_dir, row.subject, row.stage)
    out_dir = Path(out_dir) if out_dir else results_dir / "cohort"
    html = _summary_page(table, sheet, results_dir)
    with OutputSet(out_dir) as files:
        files.csv("summary.csv", table)
        files.path("summary.html").write_text(html, encoding="utf-8")
    counts = table["status"].value_counts()
    failed, stale = int(counts.get("failed", 0)), int(counts.get("stale", 0))
    return {
        "summary": str(out_dir / "summary.csv"),
        "subjects": len(table),
        "failed": failed,
        "stale": stale,
        "text": f"{len(table)} subjects, {failed} failed, {stale} stale -> {out_dir}/summary.csv",
    }
