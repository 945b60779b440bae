"""The model stage (``waistmodel model``: each trial's DIR/pelvis.parquet -> cycles.csv + model.json
of the unit) and the
``waistmodel judge`` command (the judgments on a per-cycle table); the only module of the model
package that knows paths, provenance and CLI text."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from waistmodel.errors import InputError
from waistmodel.model.features import centre_spread, feature_points, fit_trial, judge_pooled
from waistmodel.model.identity import one_person_problem
from waistmodel.model.judge import cycle_means, judge_axis, read_cycle_table
from waistmodel.model.quality import implausible_motion, model_quality
from waistmodel.model.uncertainty import bootstrap_intervals, kept_cycle_values, unit_seed
from waistmodel.outputs import OutputSet, file_name, read_parquet
from waistmodel.provenance import provenance
from waistmodel.settings import check_param, stage_settings

__all__ = ["parse_exclusions", "run_judge", "run_model"]


def parse_exclusions(specs: list[str] | None, labels: list[str]) -> dict[str, set[int]]:
    """``["t1:3;7", ...]`` (``--exclude``; a bare ``3;7``: the only trial) -> {label: {3, 7}}."""
    excluded: dict[str, set[int]] = {}
    for spec in specs or []:
        label, sep, numbers = spec.rpartition(":")
        if not sep:
            if len(labels) != 1:
                raise InputError(f"--exclude {spec!r}: name the trial (TRIAL:3;7), one of {labels}")
            label = labels[0]
        if label not in labels:
            raise InputError(f"--exclude {spec!r}: no trial {label!r}; the trials are {labels}")
        try:
            cycles = {int(n) for n in numbers.replace(",", ";").split(";") if n.strip()}
        except ValueError:
            cycles = {0}
        if not cycles or min(cycles) < 1:
            raise InputError(
                f"--exclude {spec!r}: give positive cycle numbers separated by ';' (e.g. 3;7)"
            )
        excluded.setdefault(label, set()).update(cycles)
    return excluded


def run_model(
    directories: str | os.PathLike | list,
    leg_length_mm: float | None = None,
    settings: dict | None = None,
    out_dir: str | os.PathLike | None = None,
    trials: list[str] | None = None,
    exclude: list[str] | None = None,
    session: str | None = None,
) -> dict:
    """The ``waistmodel model`` command: each ``DIR/pelvis.parquet`` (one per trial of a model
    unit) → ``cycles.csv`` + ``model.json`` in ``out_dir`` (default: the only DIR).

    The cycles of every trial are pooled (numbered per trial, ``trial`` column), judged together
    and averaged. ``trials``: the trials' labels (default 1, 2, …); ``exclude``: cycles a
    coordinator excluded, ``TRIAL:3;7``; ``session``: the unit's session (with the subject, the
    bootstrap's seed). ``leg_length_mm`` overrides the leg length H recorded by ingest. Nothing is
    written when any step fails.
    """
    folders = [
        Path(d)
        for d in ([directories] if isinstance(directories, str | os.PathLike) else directories)
    ]
    if not folders:
        raise InputError("give at least one trial folder holding pelvis.parquet")
    if out_dir is None and len(folders) > 1:
        raise InputError("several trial folders pool into one unit: give --out DIR for it")
    out = Path(out_dir) if out_dir is not None else folders[0]
    labels = list(trials) if trials else [str(k) for k in range(1, len(folders) + 1)]
    if len(labels) != len(folders) or len(set(labels)) != len(labels):
        raise InputError(f"--trials needs one distinct label per folder, got {labels}")
    settings = stage_settings("model", settings)
    excluded = parse_exclusions(exclude, labels)
    metas, inputs = [], {}
    tables = []
    for label, folder in zip(labels, folders, strict=True):
        pelvis_path = folder / file_name("pelvis")
        table, meta = read_parquet(pelvis_path)
        tables.append((label, table, meta, pelvis_path))
        metas.append(meta)
        inputs["pelvis" if len(folders) == 1 else f"pelvis_{label}"] = pelvis_path
    source = str(inputs.get("pelvis") or out)
    problem = one_person_problem(list(zip(labels, metas, strict=True)), settings)
    if problem:
        raise InputError(f"{source}: {problem}")
    fitted = [
        fit_trial(table, meta.get("rate_hz"), settings, str(path), label)
        for label, table, meta, path in tables
    ]
    for trial in fitted:
        known = set(trial.fits["x"]["cycle"])
        unknown = sorted(excluded.get(trial.label, set()) - known)
        if unknown:
            raise InputError(
                f"{source}: exclude_cycles names cycle(s) {unknown} that trial {trial.label} does "
                f"not have; its cycles are 1-{max(known)}"
            )
    meta = metas[0]
    given = {m.get("leg_length_mm") for m in metas if m.get("leg_length_mm") is not None}
    if leg_length_mm is not None:
        check_param("--leg-length", leg_length_mm, "mm", exclusiveMinimum=0)
        leg, leg_source = float(leg_length_mm), "option"
    elif given:
        leg = float(np.mean([m["leg_length_mm"] for m in metas if m.get("leg_length_mm")]))
        leg_source = meta.get("leg_length_source")
    else:
        raise InputError(
            f"{source}: the leg length H is unknown; give leg_length_mm in the cohort sheet (or "
            "--leg-length MM), or add hip and ankle markers to the capture"
        )
    cycles, params = judge_pooled(fitted, settings, source, excluded)
    implausible = implausible_motion(params, settings)
    if implausible:
        raise InputError(f"{source}: {implausible}")
    try:
        points = feature_points(params["amplitude_x_mm"], params["amplitude_y_mm"], leg)
    except InputError as exc:
        raise InputError(f"{source}: {exc}") from None
    subject = meta.get("subject") or out.name
    rejected = [
        {"trial": r.trial, "cycle": int(r.cycle), "axis": r.axis, "reason": r.reason}
        for r in cycles.itertuples(index=False)
        if not r.kept_on_axis
    ]
    spread = centre_spread(cycles, min(params["amplitude_x_mm"], params["amplitude_y_mm"]))
    precision = bootstrap_intervals(kept_cycle_values(cycles), unit_seed(subject, session))
    quality = model_quality(params, precision, settings)
    warnings = []
    limit = settings["max_centre_spread_fraction"]
    if spread["fraction"] is not None and spread["fraction"] > limit:
        trial_words = f" of trial {spread['trial']}" if len(labels) > 1 else ""
        warnings.append(
            f"the twist centre of the kept cycles{trial_words} moves {spread['mm']:.1f} mm over "
            f"the trial ({spread['fraction']:.2f} of a'; spread {spread['spread_mm']:.1f} mm, "
            f"drift {spread['drift_mm']:.1f} mm), more than max_centre_spread_fraction = "
            f"{limit:g}: weight shifts inside the twist band, which no fit can tell from the "
            "twist; the amplitudes may be off by several per cent"
        )
    model = {
        "subject": subject,
        "rate_hz": float(meta["rate_hz"]),
        **{k: v for k, v in params.items() if k != "segmentation"},
        "period_s": 1.0 / params["omega_hz"],
        "leg_length_mm": leg,
        "leg_length_source": leg_source,
        **{key: meta.get(key) for key in ("pelvis_layout", "up_lab", "up_source")},  # ingest's
        "h1_mm": float(points["A2"][2]),
        "h2_mm": float(points["A3"][2]),
        "feature_points": {name: point.tolist() for name, point in points.items()},
        **precision,
        "trials": labels,
        "excluded_cycles": {label: sorted(c) for label, c in excluded.items()},
        "centre_spread": spread,
        "quality": quality,
        "warnings": warnings,
        "rejected": rejected,
        "segmentation": params["segmentation"],
        "provenance": provenance(inputs=inputs, settings=settings),
    }
    with OutputSet(out) as files:
        files.csv(file_name("cycles"), cycles)
        files.json(file_name("model"), model)
    kept, total = params["cycles_kept"], params["cycles_total"]
    why = pd.Series([r["reason"] for r in rejected]).value_counts()
    text = (
        f"{subject}: {kept} of {total} cycles kept"
        + (f" from {len(labels)} trials" if len(labels) > 1 else "")
        + (f" ({', '.join(f'{n} {w}' for w, n in why.items())})" if len(why) else "")
        + f"; a'x = {params['amplitude_x_mm']:.2f} mm, a'y = {params['amplitude_y_mm']:.2f} mm, "
        f"centre ({params['centre_x_mm']:.2f}, {params['centre_y_mm']:.2f}) mm, "
        f"ω = {params['omega_hz']:.4f} Hz; H = {leg:.1f} mm ({leg_source}), "
        f"h1 = {model['h1_mm']:.2f} mm, h2 = {model['h2_mm']:.2f} mm"
        + (f"\nMODEL UNCERTAIN: {'; '.join(quality['reasons'])}" if quality["uncertain"] else "")
        + "".join(f"\nwarning: {w}" for w in warnings)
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
        "warnings": warnings,
        "files_in": inputs,
        "files_out": {key: out / file_name(key) for key in ("cycles", "model")},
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
