"""The subject report's Execution section: each recorded robot run of the unit
(``runs/<run>/execution.json`` and ``execution.png``, written by ``waistmodel track``) with its
verdict, a table per cable, the platform's figures and the Fig. 12-style figure."""

from __future__ import annotations

import os
from pathlib import Path

from waistmodel.outputs import read_json
from waistmodel.provenance import read_record, sha256_file
from waistmodel.report.page import Page
from waistmodel.track.runs import EXECUTION_FILES, RUNS_DIR

__all__ = ["execution_files", "execution_section"]


def execution_files(unit_dir: str | os.PathLike, runs: list[str] | None = None) -> dict[str, Path]:
    """``{"execution_<run>": path}`` of the unit's runs (the report's inputs), in run order;
    ``runs``: only these run labels (the runs sheet's), else every run found."""
    found = sorted(Path(unit_dir).glob(f"{RUNS_DIR}/*/{EXECUTION_FILES['execution']}"))
    return {
        f"execution_{path.parent.name}": path
        for path in found
        if runs is None or path.parent.name in runs
    }


def execution_section(page: Page, unit_dir: str | os.PathLike) -> None:
    """One sub-section per recorded run; nothing when the unit has none."""

    runs = execution_files(unit_dir)
    if not runs:
        return
    page.heading("Execution: recorded robot runs (paper Fig. 12)")
    schedule_sha = sha256_file(Path(unit_dir) / "cables.csv")
    for path in runs.values():
        summary = read_json(path)
        run = path.parent.name
        page.heading(f"Run {run}", level=3)
        recorded = ((summary.get("provenance") or {}).get("inputs") or {}).get("schedule") or {}
        lines = [f"Fails: {reason}" for reason in summary.get("verdict_reasons") or []]
        if recorded.get("sha256") != schedule_sha:
            lines.insert(0, "STALE: checked against another cable schedule; run track again")
        ok = summary.get("verdict") == "pass" and recorded.get("sha256") == schedule_sha
        tolerances = summary.get("tolerances") or {}
        page.verdict(
            ok,
            f"{'PASS' if summary.get('verdict') == 'pass' else 'FAIL'}: every cable within "
            f"{tolerances.get('max_cable_error_mm')} mm"
            + (
                f", the platform within {tolerances.get('max_platform_error_mm')} mm"
                if summary.get("platform")
                else ""
            )
            + " (assumed tolerances)",
            lines,
        )
        log = summary.get("log") or {}
        facts = [
            ("log", f"{log.get('path')} ({log.get('form')}, {log.get('samples')} samples)"),
            ("schedule's t = 0 in the log", f"{summary['log_offset_s']:.4f} s after its start"),
            (
                "samples judged",
                f"{log.get('samples_judged')} inside the schedule's span "
                f"({log.get('samples_outside_schedule')} outside it, not judged; "
                f"{log.get('samples_missing')} rows without a sample)",
            ),
            (
                "forward-kinematics residual (slack, slip)",
                f"≤ {summary['fk_residual_max_mm']:.2f} mm "
                f"(RMS {summary['fk_residual_rms_mm']:.2f})",
            ),
        ]
        platform = summary.get("platform")
        if platform:
            facts += [
                ("platform trial", f"{platform['path']} ({platform['frames']} frames)"),
                ("schedule's t = 0 in the trial", f"{platform['trial_offset_s']:.4f} s"),
                (
                    "platform position error",
                    f"max {platform['max_error_mm']:.2f} mm, RMS {platform['rms_error_mm']:.2f} mm;"
                    f" |yaw| ≤ {platform['max_yaw_rad']:.4f} rad",
                ),
                ("lab registration residual", f"{platform['registration_rms_mm']:.2f} mm RMS"),
            ]
        page.facts(facts)
        table = {
            "cable": [c["cable"] for c in summary["cables"]],
            "max |error| (mm)": [c["max_abs_error_mm"] for c in summary["cables"]],
            "RMS error (mm)": [c["rms_error_mm"] for c in summary["cables"]],
        }
        if platform:
            implied = platform["implied_lengths"]
            table["pose-implied max |error| (mm)"] = [c["max_abs_error_mm"] for c in implied]
            table["pose-implied RMS (mm)"] = [c["rms_error_mm"] for c in implied]
        page.table(table, digits=3)
        page.image(  # the track stage's own picture: drawn once, where the run was checked
            (path.parent / EXECUTION_FILES["execution_figure"]).read_bytes(),
            f"Run {run}: theoretical (scheduled) and experimental cable lengths, and their errors.",
            f"execution-{run}",
        )


def execution_verdict(unit_dir: str | os.PathLike, runs: list[str] | None = None) -> str:
    """The unit's runs (``runs``: these labels only) in one word for the cohort summary:
    ``pass`` (every run passes), ``fail`` (any fails, or was checked against another schedule)
    or empty (no recorded runs)."""
    runs = execution_files(unit_dir, runs)
    if not runs:
        return ""
    schedule_sha = sha256_file(Path(unit_dir) / "cables.csv")
    for path in runs.values():
        summary = read_json(path)
        recorded = ((summary.get("provenance") or {}).get("inputs") or {}).get("schedule") or {}
        if summary.get("verdict") != "pass" or recorded.get("sha256") != schedule_sha:
            return "fail"
    return "pass"


def track_failure(
    results_dir: str | os.PathLike, unit: str, runs: list[str] | None = None
) -> tuple[str, str] | None:
    """``(stage, reason)`` of the unit's first run (``runs``: these labels only) whose latest
    ``track`` attempt was refused (its record ``logs/{unit}/track-<run>.record.json``), or None."""

    for path in sorted(Path(results_dir, "logs", unit).glob("track-*.record.json")):
        label = path.name.removesuffix(".record.json").removeprefix("track-")
        if runs is not None and label not in runs:
            continue
        record = read_record(path) or {}
        if record.get("ok") is False:
            stage = path.name.removesuffix(".record.json")
            return stage, f"{stage}: {record.get('reason')}"
    return None
