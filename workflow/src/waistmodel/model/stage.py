"""The model stage (``waistmodel model``: each trial's DIR/pelvis.parquet -> cycles.csv + model.json
of the unit) and the
``waistmodel judge`` command (the judgments on a per-cycle table); the only module of the model
package that knows paths, provenance and CLI text."""

from __future__ import annotations

import os
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd

from waistmodel.errors import InputError
from waistmodel.model.cycles import count_words, cycle_decisions, rejection_counts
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
    written when any step fails. Messages name each trial's raw file (as ingest recorded it).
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
    tables = _read_trials(labels, folders)
    metas = [t.meta for t in tables]
    source = tables[0].name if len(tables) == 1 else ", ".join(t.raw for t in tables)
    problem = one_person_problem(list(zip(labels, metas, strict=True)), settings)
    if problem:  # names each trial's raw file itself
        raise InputError(f"{out}: {problem}")
    fitted = [fit_trial(t.table, t.meta.get("rate_hz"), settings, t.name, t.label) for t in tables]
    _check_exclusions(fitted, excluded, source)
    leg, leg_source = _leg_length(metas, leg_length_mm, source)
    cycles, params = judge_pooled(fitted, settings, source, excluded)
    implausible = implausible_motion(params, settings)
    if implausible:
        raise InputError(f"{source}: {implausible}")
    try:
        points = feature_points(params["amplitude_x_mm"], params["amplitude_y_mm"], leg)
    except InputError as exc:
        raise InputError(f"{source}: {exc}") from None
    subject = metas[0].get("subject") or out.name
    spread = centre_spread(cycles, min(params["amplitude_x_mm"], params["amplitude_y_mm"]))
    precision = bootstrap_intervals(kept_cycle_values(cycles), unit_seed(subject, session))
    model = {
        "subject": subject,
        "session": session,
        "rate_hz": float(metas[0]["rate_hz"]),
        **{k: v for k, v in params.items() if k != "segmentation"},
        **_cycle_counts(cycles, params),
        "period_s": 1.0 / params["omega_hz"],
        "leg_length_mm": leg,
        "leg_length_source": leg_source,
        **{key: metas[0].get(key) for key in ("pelvis_layout", "up_lab", "up_source")},  # ingest's
        "h1_mm": float(points["A2"][2]),
        "h2_mm": float(points["A3"][2]),
        "feature_points": {name: point.tolist() for name, point in points.items()},
        **precision,
        "trials": labels,
        "excluded_cycles": {label: sorted(c) for label, c in excluded.items()},
        "centre_spread": spread,
        "quality": model_quality(params, precision, settings),
        "warnings": _warnings(spread, settings, labels),
        "segmentation": params["segmentation"],
        "provenance": provenance(inputs=_inputs(tables), settings=settings),
    }
    with OutputSet(out) as files:
        files.csv(file_name("cycles"), cycles)
        files.json(file_name("model"), model)
    return {
        "subject": subject,
        **{key: model[key] for key in _RESULT_KEYS},
        "warnings": model["warnings"],
        "files_in": _inputs(tables),
        "files_out": {key: out / file_name(key) for key in ("cycles", "model")},
        "text": _summary_text(model, len(labels)),
    }


_RESULT_KEYS = (
    "amplitude_x_mm",
    "amplitude_y_mm",
    "centre_x_mm",
    "centre_y_mm",
    "omega_hz",
    "leg_length_mm",
    "cycles_kept",
    "cycles_total",
    "cycles_rejected",
)


class _Trial(NamedTuple):
    """A trial as the stage read it; ``name`` is what messages call it: its raw file as ingest
    recorded it, with the pelvis table it was read from."""

    label: str
    table: pd.DataFrame
    meta: dict
    name: str
    pelvis_path: Path

    @property
    def raw(self) -> str:
        """The raw file alone (the pelvis table when ingest recorded none)."""
        return (self.meta.get("source") or {}).get("path") or str(self.pelvis_path)


def _read_trials(labels: list[str], folders: list[Path]) -> list[_Trial]:
    """Each trial's pelvis table and metadata (``DIR/pelvis.parquet``)."""
    trials = []
    for label, folder in zip(labels, folders, strict=True):
        pelvis_path = folder / file_name("pelvis")
        table, meta = read_parquet(pelvis_path)
        raw = (meta.get("source") or {}).get("path")
        name = f"{raw} (ingested into {pelvis_path})" if raw else str(pelvis_path)
        trials.append(_Trial(label, table, meta, name, pelvis_path))
    return trials


def _inputs(trials: list[_Trial]) -> dict[str, Path]:
    """The files the stage read, as its provenance names them."""
    one = len(trials) == 1
    return {"pelvis" if one else f"pelvis_{t.label}": t.pelvis_path for t in trials}


def _check_exclusions(fitted: list, excluded: dict[str, set[int]], source: str) -> None:
    """Refuse exclusions of cycles a trial does not have."""
    for trial in fitted:
        known = set(trial.fits["x"]["cycle"])
        unknown = sorted(excluded.get(trial.label, set()) - known)
        if unknown:
            raise InputError(
                f"{source}: exclude_cycles names cycle(s) {unknown} that trial {trial.label} does "
                f"not have; its cycles are 1-{max(known)}"
            )


def _leg_length(metas: list[dict], leg_length_mm: float | None, source: str) -> tuple:
    """The leg length H (mm) and where it came from: the option, else the mean of what ingest
    recorded for the trials."""
    given = [m["leg_length_mm"] for m in metas if m.get("leg_length_mm") is not None]
    if leg_length_mm is not None:
        check_param("--leg-length", leg_length_mm, "mm", exclusiveMinimum=0)
        return float(leg_length_mm), "option"
    if given:
        return float(np.mean([v for v in given if v])), metas[0].get("leg_length_source")
    raise InputError(
        f"{source}: the leg length H is unknown; give leg_length_mm in the cohort sheet (or "
        "--leg-length MM), or add hip and ankle markers to the capture"
    )


def _cycle_counts(cycles: pd.DataFrame, params: dict) -> dict:
    """``cycles_rejected`` ({primary reason: cycles}, adding up to total − kept) and
    ``rejected`` (one entry per rejected cycle, its reason and each axis' own reason)."""
    decisions = cycle_decisions(cycles)
    counts = rejection_counts(decisions)
    if sum(counts.values()) != params["cycles_total"] - params["cycles_kept"]:
        raise AssertionError("rejected cycles do not add up to total - kept")  # a bug, not input
    rejected = decisions[~decisions["kept"]]
    return {
        "cycles_rejected": counts,
        "rejected": [
            {"trial": r.trial, "cycle": r.cycle, "reason": r.reason, "by_axis": r.by_axis}
            for r in rejected.itertuples(index=False)
        ],
    }


def _warnings(spread: dict, settings: dict, labels: list[str]) -> list[str]:
    """The model's warnings: a twist centre that moves more than ``max_centre_spread_fraction``
    of a' over a trial."""
    limit = settings["max_centre_spread_fraction"]
    if spread["fraction"] is None or spread["fraction"] <= limit:  # NaN warns: fail closed
        return []
    trial_words = f" of trial {spread['trial']}" if len(labels) > 1 else ""
    return [
        f"the twist centre of the kept cycles{trial_words} moves {spread['mm']:.1f} mm over "
        f"the trial ({spread['fraction']:.2f} of a'; spread {spread['spread_mm']:.1f} mm, "
        f"drift {spread['drift_mm']:.1f} mm), more than max_centre_spread_fraction = "
        f"{limit:g}: weight shifts inside the twist band (or sway that moves the stance as "
        "far), which no fit can tell from the twist; the amplitudes may be off by several "
        "per cent"
    ]


def _summary_text(model: dict, n_trials: int) -> str:
    """The stage's log line (and the uncertainty and warnings, one line each)."""
    quality = model["quality"]
    counted = count_words(model["cycles_kept"], model["cycles_total"], model["cycles_rejected"])
    if n_trials > 1:
        counted = counted.replace(" cycles kept", f" cycles from {n_trials} trials kept", 1)
    return (
        f"{model['subject']}: {counted}; a'x = {model['amplitude_x_mm']:.2f} mm, a'y = "
        f"{model['amplitude_y_mm']:.2f} mm, centre ({model['centre_x_mm']:.2f}, "
        f"{model['centre_y_mm']:.2f}) mm, ω = {model['omega_hz']:.4f} Hz; H = "
        f"{model['leg_length_mm']:.1f} mm ({model['leg_length_source']}), "
        f"h1 = {model['h1_mm']:.2f} mm, h2 = {model['h2_mm']:.2f} mm"
        + (f"\nMODEL UNCERTAIN: {'; '.join(quality['reasons'])}" if quality["uncertain"] else "")
        + "".join(f"\nwarning: {w}" for w in model["warnings"])
    )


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
