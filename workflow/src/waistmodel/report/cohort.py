"""The cohort summary (``waistmodel summary``): one row per subject of the run's sheet, complete
only when the subject's whole chain is current (:mod:`waistmodel.records`), with the model, the
optimum and the verdict; failed and stale subjects with the stage and the one-line reason."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from waistmodel.outputs import OutputSet, read_json, result_path
from waistmodel.records import expected_runs, remove_results, subject_state
from waistmodel.report.execution import execution_verdict, track_failure
from waistmodel.report.page import Page, new_figure

__all__ = ["cohort_summary", "run_summary"]

_SUMMARY_COLUMNS = [
    "subject",
    "session",
    "trials",
    "status",
    "stage",
    "reason",
    "amplitude_x_mm",
    "amplitude_x_lo_mm",
    "amplitude_x_hi_mm",
    "amplitude_y_mm",
    "amplitude_y_lo_mm",
    "amplitude_y_hi_mm",
    "omega_hz",
    "leg_length_mm",
    "cycles_kept",
    "cycles_total",
    "ka",
    "kb",
    "j_max_mm_s3",
    "alpha_max_rad",
    "verdict",
    "robust_verdict",
    "execution_verdict",
    "geometry_status",
    "centre_step_fraction",
    "warnings",
    "notes",
]


def cohort_summary(
    results_dir: str | os.PathLike,
    cohort: dict,
    config: dict | None = None,
) -> tuple[pd.DataFrame, list]:
    """One row per model unit of ``cohort`` (:func:`waistmodel.cohort.load_cohort`):
    ``complete`` with the model, optimum and verdict, or ``failed`` / ``stale`` with the stage and
    one-line reason; and the units' states (:class:`waistmodel.records.SubjectState`).

    A unit is complete only when its whole chain is current (:func:`subject_state`: every step's
    latest attempt succeeded, on the files the step before it wrote, back to the raw files, with
    the sheet's arguments and, given ``config``, the run's settings). The ``session`` column is
    there when the sheet has sessions.
    """
    rows, states = [], []
    sheet_runs = _sheet_runs(cohort, config)
    for unit in cohort.values():
        expected = expected_runs(unit, config) if config is not None else None
        state = subject_state(results_dir, unit.id, expected, ingest_dirs=unit.ingest_dirs)
        states.append(state)
        row: dict = {
            "subject": unit.subject,
            "session": unit.session or "",
            "trials": len(unit.trials),
            "status": state.status,
            "stage": state.stage,
            "reason": state.reason,
            "notes": unit.notes,
        }
        runs = [r.run for r in sheet_runs.get(unit.id, [])] if sheet_runs is not None else None
        refused = track_failure(results_dir, unit.id, runs)
        if refused and state.stage in ("report", None):  # a report lacking a run is not kept
            state.status, state.stage = "failed", "report"
            row.update(status="failed", stage=refused[0], reason=refused[1])
        if state.current:
            model, plan, cables = (
                read_json(result_path(key, results_dir, unit=unit.id))
                for key in ("model", "plan", "cables_summary")
            )
            optimum = plan["optimum"]
            row.update(
                amplitude_x_mm=model["amplitude_x_mm"],
                amplitude_y_mm=model["amplitude_y_mm"],
                omega_hz=model["omega_hz"],
                leg_length_mm=model["leg_length_mm"],
                cycles_kept=model["cycles_kept"],
                cycles_total=model["cycles_total"],
                ka=optimum["ka"],
                kb=optimum["kb"],
                j_max_mm_s3=optimum["j_max"],
                alpha_max_rad=optimum["alpha_max"],
                verdict=cables.get("verdict"),
                robust_verdict=(cables.get("robust_verdict") or {}).get("verdict"),
                execution_verdict="refused"
                if refused
                else execution_verdict(result_path("unit_dir", results_dir, unit=unit.id), runs),
                **{
                    f"amplitude_{axis}_{end}_mm": bounds[k]
                    for axis in ("x", "y")
                    if (bounds := ((model.get("ci95") or {}).get(f"amplitude_{axis}_mm")))
                    for k, end in enumerate(("lo", "hi"))
                },
                geometry_status=cables.get("geometry_status"),
                centre_step_fraction=(model.get("centre_step") or {}).get("fraction"),
                warnings=" ".join(model.get("warnings") or []),
            )
        rows.append(row)
    columns = [
        c for c in _SUMMARY_COLUMNS if c != "session" or any(u.session for u in cohort.values())
    ]
    table = pd.DataFrame(rows).reindex(columns=columns)
    return table.astype({"cycles_kept": "Int64", "cycles_total": "Int64"}), states


def _sheet_runs(cohort: dict, config: dict | None) -> dict | None:
    """The run's runs sheet (config key ``runs``) by unit; None when unknown (no config)."""
    if config is None:
        return None
    if not config.get("runs"):
        return {}
    from waistmodel.errors import InputError
    from waistmodel.track.runs import load_runs

    try:
        return load_runs(config["runs"], cohort, config.get("raw_root", "raw"))
    except InputError:
        return None


def _summary_page(
    table: pd.DataFrame, states: list, cohort: dict, sheet: str | os.PathLike, results_dir: Path
) -> str:
    counts = table["status"].value_counts()
    complete, failed, stale = (int(counts.get(k, 0)) for k in ("complete", "failed", "stale"))
    assumed = (table["geometry_status"] == "assumed").any()
    page = Page("Cohort summary", f"{len(table)} model units from {sheet}", wide=True)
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
    links, log_links, progress_links = [], [], []
    with_progress = _subjects_with_sessions(cohort)
    for unit, state in zip(cohort.values(), states, strict=True):
        links.append(f"../{unit.id}/report.html" if state.current else None)
        log = result_path("log", ".", unit=state.where or unit.id, stage=state.stage or "")
        log_links.append(f".{log}" if state.stage else None)  # ./logs/... -> ../logs/...
        progress_links.append(
            f"../{unit.subject}/progress.html" if unit.subject in with_progress else None
        )
    verdicts = [
        "—" if pd.isna(v) else f"{v} (assumed geometry)" if g == "assumed" else str(v)
        for v, g in zip(table["verdict"], table["geometry_status"], strict=True)
    ]
    shown = pd.DataFrame({"subject": table["subject"]})
    if "session" in table:
        shown["session"] = table["session"]
    shown = shown.assign(
        **{
            "trials": table["trials"],
            "status": [
                s if pd.isna(st) else f"{s} at {st}"
                for s, st in zip(table["status"], table["stage"], strict=True)
            ],
            "a'x (mm)": table["amplitude_x_mm"],
            "a'x 95 % (mm)": _interval(table, "x"),
            "a'y (mm)": table["amplitude_y_mm"],
            "a'y 95 % (mm)": _interval(table, "y"),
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
            "robust": table["robust_verdict"].fillna("—"),
            "robot runs": table["execution_verdict"].fillna("—").replace("", "—"),
            "reason / warning": [
                r
                if isinstance(r, str) and r
                else f"twist centre stepped {f:.2f} of a' between kept cycles (see report)"
                if isinstance(w, str) and w
                else ""
                for r, w, f in zip(
                    table["reason"], table["warnings"], table["centre_step_fraction"], strict=True
                )
            ],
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
        left=[
            "subject",
            "session",
            "status",
            "cycles kept",
            "verdict",
            "robust",
            "reason / warning",
            "notes",
        ],
        row_class=[
            {"failed": "bad", "stale": "warn"}.get(
                s, "warn" if (isinstance(w, str) and w) or r == "fail" else ""
            )
            for s, w, r in zip(
                table["status"], table["warnings"], table["robust_verdict"], strict=True
            )
        ],
        links={"subject": links, "status": log_links, "session": progress_links},
    )
    page.paragraph(
        "A unit (a subject's trials of one session) is complete only when every stage's latest "
        "attempt succeeded on what the stage before it wrote, back to the current raw files, "
        "sheet and config; the status of a failed or stale unit links to the log of that stage, "
        "a session to the subject's progress page.",
        "note",
    )
    return page.html()


def _interval(table: pd.DataFrame, axis: str) -> list[str]:
    return [
        "—" if pd.isna(lo) else f"{lo:.1f}–{hi:.1f}"
        for lo, hi in zip(
            table[f"amplitude_{axis}_lo_mm"], table[f"amplitude_{axis}_hi_mm"], strict=True
        )
    ]


def _subjects_with_sessions(cohort: dict) -> dict[str, list]:
    """{subject: its units in sheet order} for subjects seen in two or more sessions."""
    by_subject: dict[str, list] = {}
    for unit in cohort.values():
        if unit.session:
            by_subject.setdefault(unit.subject, []).append(unit)
    return {s: units for s, units in by_subject.items() if len(units) > 1}


def progress_page(subject: str, rows: pd.DataFrame) -> str:
    """A subject's sessions side by side: a'x, a'y, ω, the optimum and the verdict per session,
    in sheet order, as a table and a figure (``rows``: the subject's summary rows)."""
    page = Page(f"Progress — {subject}", f"{len(rows)} sessions, in the order of the sheet")
    shown = pd.DataFrame(
        {
            "session": rows["session"],
            "status": rows["status"],
            "a'x (mm)": rows["amplitude_x_mm"],
            "a'y (mm)": rows["amplitude_y_mm"],
            "ω (Hz)": rows["omega_hz"],
            "ka": rows["ka"],
            "kb": rows["kb"],
            "j_max (mm/s³)": rows["j_max_mm_s3"],
            "verdict": rows["verdict"].fillna("—"),
        }
    )
    page.table(
        shown,
        digits={"a'x (mm)": 2, "a'y (mm)": 2, "ω (Hz)": 4, "ka": 2, "kb": 2, "j_max (mm/s³)": 4},
        left=["session", "status", "verdict"],
        links={"session": [f"{s}/report.html" if st == "complete" else None
                           for s, st in zip(rows["session"], rows["status"], strict=True)]},
    )  # fmt: skip
    fig = new_figure(9.0, 3.4, margins_in=(0.8, 0.55, 0.2, 0.3), wspace=0.3)
    left, right = fig.subplots(1, 2)
    x = np.arange(len(rows))
    for column, label in (("amplitude_x_mm", "a'x"), ("amplitude_y_mm", "a'y")):
        left.plot(x, rows[column].astype(float), "o-", label=label)
    right.plot(x, rows["omega_hz"].astype(float), "o-", color="#2ca02c")
    for axis, ylabel in ((left, "amplitude (mm)"), (right, "ω (Hz)")):
        axis.set_xticks(x, list(rows["session"]))
        axis.set_ylabel(ylabel)
        axis.grid(alpha=0.3)
    left.legend(fontsize=8)
    page.figure(fig, "Amplitudes and twisting frequency per session.", "progress")
    return page.html()


def run_summary(
    results_dir: str | os.PathLike,
    sheet: str | os.PathLike,
    config: dict | None = None,
    out_dir: str | os.PathLike | None = None,
) -> dict:
    """``waistmodel summary``: write ``summary.csv`` and ``summary.html`` for the cohort sheet,
    and ``{subject}/progress.html`` for every subject with two or more sessions.

    ``config``: the run's effective config (settings sections, ``robot``). A unit whose step
    failed loses what that stage and the later ones wrote earlier: those files came from inputs
    that are no longer there, and no stale report or schedule may be left to hand on.
    """
    from waistmodel.cohort import load_cohort

    results_dir = Path(results_dir)
    raw_root = (config or {}).get("raw_root", "raw")
    cohort = load_cohort(sheet, raw_root, check_files=False)  # checked when the run started
    table, states = cohort_summary(results_dir, cohort, config)
    for unit, state in zip(cohort.values(), states, strict=True):
        if state.status == "failed":
            remove_results(results_dir, unit.id, state.stage, state.where)
    out_dir = Path(out_dir) if out_dir else results_dir / "cohort"
    html = _summary_page(table, states, cohort, sheet, results_dir)
    with OutputSet(out_dir) as files:
        files.csv("summary.csv", table)
        files.path("summary.html").write_text(html, encoding="utf-8")
    for subject in _subjects_with_sessions(cohort):
        rows = table[table["subject"] == subject].reset_index(drop=True)
        with OutputSet(results_dir / subject) as files:
            files.path("progress.html").write_text(progress_page(subject, rows), encoding="utf-8")
    counts = table["status"].value_counts()
    failed, stale = int(counts.get("failed", 0)), int(counts.get("stale", 0))
    return {
        "summary": str(out_dir / "summary.csv"),
        "subjects": len(table),
        "failed": failed,
        "stale": stale,
        "text": f"{len(table)} units, {failed} failed, {stale} stale -> {out_dir}/summary.csv",
    }
