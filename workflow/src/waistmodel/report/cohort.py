"""The cohort summary (``waistmodel summary``): one row per subject of the run's sheet, complete
only when the subject's whole chain is current (:mod:`waistmodel.records`), with the model, the
optimum and the verdict; failed and stale subjects with the stage and the one-line reason."""

from __future__ import annotations

import os
from pathlib import Path

import pandas as pd

from waistmodel.outputs import OutputSet, read_json, result_path
from waistmodel.records import expected_runs, remove_results, subject_state
from waistmodel.report.page import Page

__all__ = ["cohort_summary", "run_summary"]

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
            model, plan, cables = (
                read_json(result_path(key, results_dir, subject=subject))
                for key in ("model", "plan", "cables_summary")
            )
            optimum = plan["optimum"]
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
