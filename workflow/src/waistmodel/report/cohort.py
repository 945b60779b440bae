"""The cohort summary (``waistmodel summary``): one row per subject of the run's sheet, complete
only when the subject's whole chain is current (:mod:`waistmodel.provenance`), with the model, the
optimum and the verdict; failed and stale subjects with the stage and the one-line reason."""

from __future__ import annotations

import os
from pathlib import Path

import pandas as pd

from waistmodel.cohort import load_cohort
from waistmodel.errors import InputError
from waistmodel.model.cycles import rejection_words
from waistmodel.outputs import OutputSet, read_json, result_path
from waistmodel.provenance import expected_runs, prune_unit, remove_results, subject_state
from waistmodel.report.execution import execution_verdict, track_failure
from waistmodel.report.page import Page, count_cells, pair_cells
from waistmodel.report.progress import progress_page
from waistmodel.report.stale import mark_stale, unmark_stale
from waistmodel.track.runs import load_runs

__all__ = [
    "SUMMARY_DIGITS",
    "SUMMARY_KEY",
    "cohort_summary",
    "recap_lines",
    "rounded",
    "run_summary",
]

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
    "cycles_rejected",
    "ka",
    "kb",
    "j_max_mm_s3",
    "alpha_max_rad",
    "verdict",
    "robust_verdict",
    "execution_verdict",
    "geometry_status",
    "centre_spread_fraction",
    "model_quality",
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
    one-line reason; and the units' states (:class:`waistmodel.provenance.SubjectState`).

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
                cycles_rejected=rejection_words(model.get("cycles_rejected") or {}),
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
                centre_spread_fraction=(model.get("centre_spread") or {}).get("fraction"),
                model_quality=(
                    "uncertain: " + "; ".join(quality["reasons"])
                    if (quality := model.get("quality") or {}).get("uncertain")
                    else "ok"
                ),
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

    try:
        return load_runs(config["runs"], cohort, config.get("raw_root", "raw"))
    except InputError:
        return None


SUMMARY_DIGITS = {
    "amplitude_x_mm": 1,
    "amplitude_x_lo_mm": 1,
    "amplitude_x_hi_mm": 1,
    "amplitude_y_mm": 1,
    "amplitude_y_lo_mm": 1,
    "amplitude_y_hi_mm": 1,
    "omega_hz": 3,
    "leg_length_mm": 1,
    "ka": 2,
    "kb": 2,
    "j_max_mm_s3": 3,
    "alpha_max_rad": 3,
    "centre_spread_fraction": 2,
}
"""Decimals of summary.csv's numbers: what they mean (mm to 0.1, Hz to 0.001, the grid's step
of ka and kb); model.json, plan.json and cables.json keep the full precision."""


def rounded(table: pd.DataFrame) -> pd.DataFrame:
    """``table`` with its number columns rounded to :data:`SUMMARY_DIGITS` (for summary.csv)."""
    out = table.copy()
    for column, digits in SUMMARY_DIGITS.items():
        if column in out:
            out[column] = pd.to_numeric(out[column], errors="coerce").round(digits)
    return out


SUMMARY_KEY = (
    ("row", "one model unit: a subject's trials of one session (visit), pooled"),
    ("trials", "how many trials the unit pools, with their labels when the sheet names them"),
    ("status", "complete (every stage current), failed at a stage (its log is linked) or stale "
     "(a result no longer follows from its inputs: re-run)"),
    ("verdict", "pass when the robot's cable schedule keeps every limit; robust pass when it "
     "also does at the four corners of the amplitude box (the 95 % intervals of a'x and a'y)"),
    ("a'x, a'y", "the waist's twisting amplitudes, forward–back and left–right, mm, with their "
     "95 % interval in brackets"),
    ("H", "leg length, hip to ankle, mm"),
    ("cycles kept", "revolutions kept of those found; the rejected ones by reason, each counted "
     "once: incomplete cycle (cut or hurried), excessive fitting residual (the fit does not "
     "follow it), >3σ (its centre far from the others': the subject shifted)"),
    ("ka, kb", "the node parameters of the planned training path (B-spline)"),
    ("j_max", "largest jerk of the planned path, mm/s³: lower is smoother"),
    ("robot runs", "recorded robot runs checked against the schedule: pass, fail or refused"),
    ("MODEL UNCERTAIN", "too few cycles kept or too wide an interval: record again before "
     "training"),
)  # fmt: skip
"""The key under the summary table."""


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
    page.table(
        _shown(table, cohort),
        digits={"H (mm)": 1, "j_max (mm/s³)": 3},
        left=[  # text columns wrap, so that the table fits a 1280 px window
            "subject",
            "session",
            "trials",
            "status",
            "verdict",
            "a'x (mm), 95 %",
            "a'y (mm), 95 %",
            "cycles kept",
            "ka, kb",
            "reason / warning",
            "notes",
        ],
        row_class=_row_classes(table),
        links=_links(states, cohort),
    )
    page.key(SUMMARY_KEY)
    page.paragraph(
        "A unit (a subject's trials of one session) is complete only when every stage's latest "
        "attempt succeeded on what the stage before it wrote, back to the current raw files, "
        "sheet and config; the status of a failed or stale unit links to the log of that stage, "
        "a session to the subject's progress page.",
        "note",
    )
    return page.html()


def _links(states: list, cohort: dict) -> dict[str, list]:
    """The table's links: each unit's report, the log of a failed or stale stage, a session's
    progress page."""
    links, log_links, progress_links = [], [], []
    with_progress = _subjects_with_sessions(cohort)
    for unit, state in zip(cohort.values(), states, strict=True):
        links.append(f"../{unit.id}/report.html" if state.current else None)
        log = result_path("log", ".", unit=state.where or unit.id, stage=state.stage or "")
        log_links.append(f".{log}" if state.stage else None)  # ./logs/... -> ../logs/...
        progress_links.append(
            f"../{unit.subject}/progress.html" if unit.subject in with_progress else None
        )
    return {"subject": links, "status": log_links, "session": progress_links}


def _shown(table: pd.DataFrame, cohort: dict) -> pd.DataFrame:
    """The summary's rows as the page shows them."""
    shown = pd.DataFrame({"subject": table["subject"]})
    if "session" in table:
        shown["session"] = table["session"]
    return shown.assign(
        **{
            "trials": _trial_cells(cohort),
            "status": [
                s if pd.isna(st) else f"{s} at {st}"
                for s, st in zip(table["status"], table["stage"], strict=True)
            ],
            "verdict": _verdict_cells(table),
            "a'x (mm), 95 %": _amplitude(table, "x"),
            "a'y (mm), 95 %": _amplitude(table, "y"),
            "H (mm)": table["leg_length_mm"],
            "cycles kept": count_cells(
                table["cycles_kept"], table["cycles_total"], table["cycles_rejected"]
            ),
            "ka, kb": pair_cells(table["ka"], table["kb"]),
            "j_max (mm/s³)": table["j_max_mm_s3"],
            "robot runs": table["execution_verdict"].fillna("—").replace("", "—"),
            "reason / warning": _reason_cells(table),
            "notes": table["notes"].fillna(""),
        }
    )


def _trial_cells(cohort: dict) -> list[str]:
    """How many trials a unit pools, and their labels when the sheet names them."""
    cells = []
    for unit in cohort.values():
        labels = [t.label for t in unit.trials]
        named = len(labels) > 1 or labels != ["1"]
        cells.append(f"{len(labels)} ({', '.join(labels)})" if named else str(len(labels)))
    return cells


def _verdict_cells(table: pd.DataFrame) -> list[str]:
    return [
        "—"
        if pd.isna(v)
        else f"{v}{'' if pd.isna(r) else f', robust {r}'}"
        + (" (assumed geometry)" if g == "assumed" else "")
        + ("; MODEL UNCERTAIN" if isinstance(q, str) and q.startswith("uncertain") else "")
        for v, r, g, q in zip(
            table["verdict"],
            table["robust_verdict"],
            table["geometry_status"],
            table["model_quality"],
            strict=True,
        )
    ]


def _reason_cells(table: pd.DataFrame) -> list[str]:
    """A failed or stale unit's reason; else the model's uncertainty and warning, in short."""
    return [
        r
        if isinstance(r, str) and r
        else "; ".join(
            ([q.removeprefix("uncertain: ")] if isinstance(q, str) and q != "ok" else [])
            + (
                [f"twist centre moved {f:.2f} of a' over the trial (see report)"]
                if isinstance(w, str) and w
                else []
            )
        )
        for r, w, f, q in zip(
            table["reason"],
            table["warnings"],
            table["centre_spread_fraction"],
            table["model_quality"],
            strict=True,
        )
    ]


def _row_classes(table: pd.DataFrame) -> list[str]:
    """Failed rows red; stale rows, warnings, robust failures and uncertain models amber."""
    return [
        {"failed": "bad", "stale": "warn"}.get(
            s,
            "warn"
            if (isinstance(w, str) and w) or r == "fail" or str(q).startswith("uncertain")
            else "",
        )
        for s, w, r, q in zip(
            table["status"],
            table["warnings"],
            table["robust_verdict"],
            table["model_quality"],
            strict=True,
        )
    ]


def _amplitude(table: pd.DataFrame, axis: str) -> list[str]:
    """An amplitude with its 95 % interval below it: ``78.31`` / ``74.1–82.5``."""
    return [
        "—"
        if pd.isna(value)
        else f"{value:.2f}"
        if pd.isna(lo)
        else f"{value:.2f} ({lo:.1f}–{hi:.1f})"
        for value, lo, hi in zip(
            table[f"amplitude_{axis}_mm"],
            table[f"amplitude_{axis}_lo_mm"],
            table[f"amplitude_{axis}_hi_mm"],
            strict=True,
        )
    ]


def _subjects_with_sessions(cohort: dict) -> dict[str, list]:
    """{subject: its units in sheet order} for subjects seen in two or more sessions."""
    by_subject: dict[str, list] = {}
    for unit in cohort.values():
        if unit.session:
            by_subject.setdefault(unit.subject, []).append(unit)
    return {s: units for s, units in by_subject.items() if len(units) > 1}


def recap_lines(
    table: pd.DataFrame, states: list, cohort: dict, results_dir: Path, out_dir: Path
) -> list[str]:
    """The run's recap, for the last lines a coordinator reads: one line per failed or stale
    unit (the unit, its status and stage, the one-line reason, the log of that stage), then the
    counts and the path of ``summary.html``."""
    lines = []
    for row, state, unit in zip(table.to_dict("records"), states, cohort.values(), strict=True):
        if row["status"] == "complete":
            continue
        stage = row["stage"] or state.stage or "?"
        reason = str(row["reason"] or "").removeprefix(f"{stage}: ")
        where = ""
        if state.stage:
            log = result_path("log", results_dir, unit=state.where or unit.id, stage=state.stage)
            where = f" (log: {log})"
        lines.append(f"{unit.id}: {row['status']} at {stage}: {reason}{where}")
    counts = table["status"].value_counts()
    complete, total = int(counts.get("complete", 0)), len(table)
    page = out_dir / "summary.html"
    if complete == total:
        lines.append(f"{total} unit{'s' * (total != 1)} complete; summary: {page}")
    else:
        lines.append(
            f"{complete} of {total} units complete, {int(counts.get('failed', 0))} failed, "
            f"{int(counts.get('stale', 0))} stale; summary: {page}"
        )
    return lines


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

    results_dir = Path(results_dir)
    raw_root = (config or {}).get("raw_root", "raw")
    cohort = load_cohort(sheet, raw_root, check_files=False)  # checked when the run started
    for unit in cohort.values():  # the pages as their stages wrote them, before judging them
        prune_unit(results_dir, unit)
        unmark_stale(results_dir, unit.id)
    table, states = cohort_summary(results_dir, cohort, config)
    for unit, state in zip(cohort.values(), states, strict=True):
        if state.status == "failed":
            remove_results(results_dir, unit.id, state.stage, state.where)
        elif state.status == "stale":
            mark_stale(results_dir, unit.id, state.reason)
    out_dir = Path(out_dir) if out_dir else results_dir / "cohort"
    html = _summary_page(table, states, cohort, sheet, results_dir)
    with OutputSet(out_dir) as files:
        files.csv("summary.csv", rounded(table))
        files.path("summary.html").write_text(html, encoding="utf-8")
    for subject in _subjects_with_sessions(cohort):
        rows = table[table["subject"] == subject].reset_index(drop=True)
        with OutputSet(results_dir / subject) as files:
            page = progress_page(subject, rows, results_dir)
            files.path("progress.html").write_text(page, encoding="utf-8")
    counts = table["status"].value_counts()
    failed, stale = int(counts.get("failed", 0)), int(counts.get("stale", 0))
    return {
        "summary": str(out_dir / "summary.csv"),
        "subjects": len(table),
        "failed": failed,
        "stale": stale,
        "recap": recap_lines(table, states, cohort, results_dir, out_dir),
        "text": f"{len(table)} units, {failed} failed, {stale} stale -> {out_dir}/summary.csv",
    }
