"""The model stage (``waistmodel model``: DIR/pelvis.parquet -> cycles.csv + model.json) and the
``waistmodel judge`` command (the judgments on a per-cycle table); the only module of the model
package that knows paths, provenance and CLI text."""

from __future__ import annotations

import os
from pathlib import Path

import pandas as pd

from waistmodel.errors import InputError
from waistmodel.model.features import feature_points, fit_model
from waistmodel.model.judge import cycle_means, judge_axis, read_cycle_table
from waistmodel.outputs import OutputSet, file_name, provenance, read_parquet
from waistmodel.settings import check_param, stage_settings

__all__ = ["run_judge", "run_model"]


def run_model(
    directory: str | os.PathLike, leg_length_mm: float | None = None, settings: dict | None = None
) -> dict:
    """The ``waistmodel model`` command: ``DIR/pelvis.parquet`` → ``cycles.csv`` + ``model.json``.

    ``leg_length_mm`` overrides the leg length H recorded by ingest. Nothing is written when any
    step fails.
    """
    directory = Path(directory)
    pelvis_path = directory / file_name("pelvis")
    source = str(pelvis_path)
    settings = stage_settings("model", settings)
    table, meta = read_parquet(pelvis_path)
    if leg_length_mm is not None:
        check_param("--leg-length", leg_length_mm, "mm", exclusiveMinimum=0)
        leg, leg_source = float(leg_length_mm), "option"
    elif meta.get("leg_length_mm") is not None:
        leg, leg_source = float(meta["leg_length_mm"]), meta.get("leg_length_source")
    else:
        raise InputError(
            f"{source}: the leg length H is unknown; give leg_length_mm in the cohort sheet (or "
            "--leg-length MM), or add hip and ankle markers to the capture"
        )
    cycles, params = fit_model(table, meta.get("rate_hz"), settings, source)
    try:
        points = feature_points(params["amplitude_x_mm"], params["amplitude_y_mm"], leg)
    except InputError as exc:
        raise InputError(f"{source}: {exc}") from None
    subject = meta.get("subject") or directory.name
    rejected = [
        {"cycle": int(r.cycle), "axis": r.axis, "reason": r.reason}
        for r in cycles.itertuples(index=False)
        if not r.kept_on_axis
    ]
    model = {
        "subject": subject,
        "rate_hz": float(meta["rate_hz"]),
        **{k: v for k, v in params.items() if k != "segmentation"},
        "period_s": 1.0 / params["omega_hz"],
        "leg_length_mm": leg,
        "leg_length_source": leg_source,
        "h1_mm": float(points["A2"][2]),
        "h2_mm": float(points["A3"][2]),
        "feature_points": {name: point.tolist() for name, point in points.items()},
        "rejected": rejected,
        "segmentation": params["segmentation"],
        "provenance": provenance(inputs={"pelvis": pelvis_path}, settings=settings),
    }
    with OutputSet(directory) as files:
        files.csv(file_name("cycles"), cycles)
        files.json(file_name("model"), model)
    kept, total = params["cycles_kept"], params["cycles_total"]
    why = pd.Series([r["reason"] for r in rejected]).value_counts()
    text = (
        f"{subject}: {kept} of {total} cycles kept"
        + (f" ({', '.join(f'{n} {w}' for w, n in why.items())})" if len(why) else "")
        + f"; a'x = {params['amplitude_x_mm']:.2f} mm, a'y = {params['amplitude_y_mm']:.2f} mm, "
        f"centre ({params['centre_x_mm']:.2f}, {params['centre_y_mm']:.2f}) mm, "
        f"ω = {params['omega_hz']:.4f} Hz; H = {leg:.1f} mm ({leg_source}), "
        f"h1 = {model['h1_mm']:.2f} mm, h2 = {model['h2_mm']:.2f} mm"
    )
    return {
        "subject": subject,
        "amplitude_x_mm": params["amplitude_x_mm"],
        "amplitude_y_mm": params["amplitude_y_mm"],
        "centre_x_mm": params["centre_x_mm"],
        "centre_y_mm": params["centre_y_mm"],
        "omega_hz": params["omega_hz"],
        "leg_length_mm": leg,
        "cycles_kept": kept,
        "cycles_total": total,
        "files_in": {"pelvis": pelvis_path},
        "files_out": {key: directory / file_name(key) for key in ("cycles", "model")},
        "text": text,
    }


def _format_table(judged: pd.DataFrame) -> str:
    show_label = "paper_label" in judged.columns
    header = f"{'cycle':>5}  {'a0':>9}  {'amplitude':>9}  {'R2':>7}  {'decision':<8}  " + (
        f"{'reason':<27}  {'set aside':<9}" + ("  printed label" if show_label else "")
    )
    lines = [header]
    for row in judged.itertuples(index=False):
        text = (
            f"{row.cycle:>5}  {row.a0:>9.4f}  {row.amplitude:>9.4f}  {row.r2:>7.4f}  "
            f"{'kept' if row.kept else 'rejected':<8}  {row.reason or '':<27}  "
            f"{row.set_aside or '':<9}"
        )
        if show_label:
            text += f"  {row.paper_label}"
        lines.append(text.rstrip())
    return "\n".join(lines)


def run_judge(table_path: str | os.PathLike, settings: dict) -> dict:
    """The ``waistmodel judge`` command: judge a per-cycle table and average the kept cycles."""
    table = read_cycle_table(table_path)
    judged = judge_axis(table, settings)
    if not judged["kept"].any():
        counts = judged["reason"].value_counts()
        raise InputError(
            f"{table_path}: every cycle was rejected by the rationality judgments ("
            + ", ".join(f"{n} {why}" for why, n in counts.items())
            + "); check the fits or the model settings"
        )
    mean = cycle_means(judged)
    cycles = [
        {"cycle": int(r.cycle), "kept": bool(r.kept), "reason": r.reason, "set_aside": r.set_aside}
        for r in judged.itertuples(index=False)
    ]
    kept = int(judged["kept"].sum())
    text = (
        _format_table(judged)
        + f"\nkept {kept} of {len(judged)} cycles; mean over kept: a0 = {mean['a0']:.4f}, "
        f"a1 = {mean['a1']:.4f}, b1 = {mean['b1']:.4f}, w = {mean['w']:.5f} rad/sample, "
        f"amplitude a' = {mean['amplitude']:.4f}"
    )
    return {
        "table": str(table_path),
        "cycles": cycles,
        "mean": mean,
        "cycles_kept": kept,
        "cycles_total": len(judged),
        "text": text,
    }
