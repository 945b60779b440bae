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
from waistmodel.model.cycles import count_words
from waistmodel.outputs import (
    STAGE_OUTPUTS,
    OutputSet,
    file_name,
    in_folder,
    read_json,
    trial_folder,
)
from waistmodel.provenance import lineage_problem
from waistmodel.report.execution import execution_files, execution_section
from waistmodel.report.modelsections import MODEL_SECTIONS
from waistmodel.report.page import Page, unit_name
from waistmodel.report.planning import PLANNING_SECTIONS, corner_table
from waistmodel.report.tables import as_float, read_columns, read_csv_floats, read_cycles
from waistmodel.track.runs import EXECUTION_FILES

__all__ = ["REPORT_INPUTS", "SAFETY_KEY", "run_report", "subject_report", "unit_title"]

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
def _safety(page: Page, data: dict) -> None:
    """The verdict box, the limits table with margins, the corners of the amplitude box and
    the key to them."""
    page.heading("Safety verdict")
    _verdict_box(page, data)
    rows = _cable_limit_rows(data["cables_summary"].get("limits") or {})
    for name, column in _plan_limit_rows(data["plan"]).items():
        rows[name].extend(column)
    if rows["limit"]:
        page.table(rows, digits=3, left=["limit", "allowed", "observed", "unit"])
    corner_table(page, data)
    page.key(SAFETY_KEY)


SAFETY_KEY = (
    ("margin", "how far the observed value stays inside its limit, in the limit's unit "
     "(negative: the limit is broken)"),
    ("α_max", "largest tilt of the hip–ankle line from the vertical (waist comfort), rad"),
    ("h", "hip–ankle distance (joint comfort), mm"),
    ("a'x, a'y", "the waist's twisting amplitudes: half the range forward–back (x) and "
     "left–right (y), mm"),
    ("amplitude box", "a'x and a'y each at the ends of its 95 % interval: four corners"),
    ("ka, kb", "the two node parameters of the training path (B-spline) the planner chose"),
    ("j_max", "largest jerk (rate of change of acceleration) along the path, mm/s³: lower "
     "is smoother"),
    ("robust verdict", "PASS only when the mean model and all four corners keep every limit"),
)  # fmt: skip
"""The key under the safety section's tables."""


def _verdict_box(page: Page, data: dict) -> None:
    """The verdict box: the cable verdict (PASS only when the stage said pass), the robust verdict,
    and above them the model's uncertainty and warnings (weight shifts), as loud as the verdict."""
    summary = data["cables_summary"]
    ok = summary.get("verdict") == "pass"
    assumed = summary.get("geometry_status") == "assumed"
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
    quality = data["model"].get("quality") or {}
    uncertain = bool(quality.get("uncertain"))
    warned = bool(data["model"].get("warnings"))  # weight shifts: as loud as the uncertainty
    for warning in reversed(data["model"].get("warnings") or []):
        lines.insert(0, f"MODEL WARNING: {warning}")
    if uncertain:
        lines.insert(0, "MODEL UNCERTAIN: " + "; ".join(quality.get("reasons") or []))
    text = (
        ("PASS on the ASSUMED robot geometry" if assumed else "PASS")
        + ": every limit holds at every sample"
        + (
            "; robust verdict over the amplitude box: PASS"
            if robust.get("verdict") == "pass"
            else ""
        )
        if ok
        else "FAIL"
    )
    if (uncertain or warned) and ok:
        text = f"{'MODEL UNCERTAIN' if uncertain else 'MODEL WARNING'} — cable schedule {text}"
    page.verdict(
        ok,
        f"{text}. Model: {_quality_words(data['model'])}.",
        lines,
        state="uncertain" if (uncertain or warned) and ok else None,
    )


_LIMIT_COLUMNS = ("limit", "allowed", "observed", "margin", "unit")


def _limit_rows(*rows: tuple) -> dict[str, list]:
    """Rows ``(limit, allowed, observed, margin, unit)`` as the limits table's columns."""
    columns: dict[str, list] = {name: [] for name in _LIMIT_COLUMNS}
    for values in rows:
        for name, value in zip(_LIMIT_COLUMNS, values, strict=True):
            columns[name].append(as_float(value) if name == "margin" else value)
    return columns


def _cable_limit_rows(limits: dict) -> dict[str, list]:
    """The cable limits of cables.json: allowed, observed and margin."""
    rows = []
    if "cable_length_mm" in limits:
        item = limits["cable_length_mm"]
        rows.append((
            "cable length", f"{item['min']:g} – {item['max']:g}",
            f"{item['observed_min']:.1f} – {item['observed_max']:.1f}", item["margin"], "mm",
        ))  # fmt: skip
    for key, label, unit in (
        ("cable_speed_mm_s", "cable speed", "mm/s"),
        ("cable_accel_mm_s2", "cable acceleration", "mm/s²"),
    ):
        if key in limits:
            item = limits[key]
            rows.append(
                (label, f"≤ {item['limit']:g}", f"{item['observed_max']:.2f}", item["margin"], unit)
            )
    if "tension_N" in limits:
        item = limits["tension_N"]
        rows.append((
            "tension (worst case over the external wrench box)",
            f"{item['min']:g} – {item['max']:g}",
            f"{item['worst_case_min']:.1f} – {item['worst_case_max']:.1f}", item["margin"], "N",
        ))  # fmt: skip
    if "cable_clearance_mm" in limits:
        item = limits["cable_clearance_mm"]
        first, second = item["pair"]
        rows.append((
            f"clearance between cables (closest: cables {first} and {second} at "
            f"t = {item['t_s']:.3f} s)",
            "not enforced" if item["limit"] is None else f"≥ {item['limit']:g}",
            f"{item['observed_min']:.1f}",
            np.nan if item["margin"] is None else item["margin"],
            "mm",
        ))  # fmt: skip
    return _limit_rows(*rows)


def _plan_limit_rows(plan: dict) -> dict[str, list]:
    """The plan's comfort constraints (α_max, h) against the optimum."""
    optimum, constraints = plan["optimum"], plan.get("constraints", {})
    rows = []
    if "alpha_max_rad" in constraints:
        rows.append((
            "waist tilt α_max", f"≤ {constraints['alpha_max_rad']:.4f}",
            f"{optimum['alpha_max']:.4f}", constraints["alpha_max_rad"] - optimum["alpha_max"],
            "rad",
        ))  # fmt: skip
    if "h_lo_mm" in constraints:
        low, high = constraints["h_lo_mm"], constraints["h_hi_mm"]
        rows.append((
            "hip–ankle distance h", f"{low:.1f} – {high:.1f}",
            f"{optimum['h_min']:.1f} – {optimum['h_max']:.1f}",
            min(optimum["h_min"] - low, high - optimum["h_max"]), "mm",
        ))  # fmt: skip
    return _limit_rows(*rows)


def _quality_words(model: dict) -> str:
    """The model's quality in a few words: the cycles kept of those found (the rejected ones by
    reason) and the amplitudes' interval widths."""
    quality = model.get("quality") or {}
    words = count_words(
        model.get("cycles_kept"), model.get("cycles_total"), model.get("cycles_rejected") or {}
    )
    widths = quality.get("interval_fraction") or {}
    if widths.get("x") is not None and widths.get("y") is not None:
        words += f"; 95 % intervals a'x ±{100 * widths['x']:.1f} %, a'y ±{100 * widths['y']:.1f} %"
    else:
        words += "; no 95 % interval"
    return words


def unit_title(model: dict, fallback: str) -> str:
    """The unit's name as the report's title says it: subject, session, trials."""
    return unit_name(model.get("subject") or fallback, model.get("session"), model.get("trials"))


def _lead(model: dict, fallback: str) -> str:
    """The report's first sentence: what the model is, in a coordinator's words."""
    subject = model.get("subject") or fallback
    when = f" in session {model['session']}" if model.get("session") else ""
    return (
        f"This report describes how {subject}'s waist moved while twisting{when} (measured from "
        "motion capture), the smooth training path planned from that movement for the "
        "cable-driven waist rehabilitation robot, and the robot's cable schedule; the verdict "
        "below says whether that schedule keeps every limit of the robot, and the sections after "
        "it show how each number was found."
    )


def subject_report(subject_dir: str | os.PathLike, note: str | None = None) -> str:
    """The per-subject report as one self-contained HTML string (``note``: the sheet's notes)."""
    subject_dir = Path(subject_dir)
    data = _load(subject_dir)
    problem = lineage_problem(subject_dir, data)
    if problem:
        raise InputError(f"{subject_dir}: results do not belong together ({problem}); re-run")
    model = data["model"]
    page = Page(
        f"Waist model report — {unit_title(model, subject_dir.name)}",
        "waistmodel: Li, Zi, Sun, Zhao, CJME 36:96 (2023) method. Units: mm, s, rad, N.",
        contents=True,
    )
    page.paragraph(_lead(model, subject_dir.name), "lead")
    if note:
        page.paragraph(f"Cohort sheet note: {note}", "note")
    page.contents_here()
    for section in (_safety, *MODEL_SECTIONS, *PLANNING_SECTIONS):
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
            **{
                name: path
                for key, summary in execution_files(subject_dir).items()
                for name, path in (
                    (key, summary),
                    (f"{key}_figure", summary.parent / EXECUTION_FILES["execution_figure"]),
                )
            },
        },
        "files_out": {"report": out},
        "text": f"wrote {out}",
    }
