"""Re-running the paper's reproducible numbers beside ours (``waistmodel paper``).

Tables 1–2 (Volunteer 1's per-cycle ``fourier1`` parameters in X and Y, as printed) go through our
rationality judgments; ``tables.csv`` lists, row by row, our decision beside the printed label and
says where and why they differ; ``comparison.csv`` holds one row per reproduced quantity.
"""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from waistmodel.errors import InputError
from waistmodel.model.judge import cycle_means, judge_axis, read_cycle_table
from waistmodel.model.uncertainty import N_RESAMPLES, mean_interval, unit_seed
from waistmodel.outputs import OutputSet
from waistmodel.paper.page import paper_page
from waistmodel.plan.compute import compute_plan
from waistmodel.plan.stage import check_plan_settings
from waistmodel.settings import stage_settings

__all__ = ["COMPARISON_COLUMNS", "judge_paper_tables", "published_tables_dir", "run_paper"]

COMPARISON_COLUMNS = ("quantity", "paper", "ours", "deviation", "unit", "note")
TABLE_FILES = {"table1": ("table1_x.csv", "x"), "table2": ("table2_y.csv", "y")}
_SET_ASIDE_LABELS = {"(min)": "min", "(max)": "max"}

# paper §3.3 / §4.1 case (Volunteer 2) and its published results
PAPER_INPUTS = {"ax_mm": 78.0, "ay_mm": 102.5, "leg_length_mm": 1100.0}
PAPER_SETTINGS = {
    "duration_s": 40.0,
    "kt": 1.0,
    "h_lo_mm": 850.0,
    "h_hi_mm": 1250.0,
    "alpha_max_rad": float(np.pi / 8),
    "grid_step": 0.01,
}
PAPER_RESULTS = {
    "ka": 0.32,
    "kb": 0.80,
    "j_max": 3.1929,
    "alpha_max_uniform": 0.096,
    "alpha_max_optimum": 0.094,
    "h_max_uniform": 1455.0,
    "h_max_optimum": 879.0,
}


def published_tables_dir() -> Path:
    """The paper's published Tables 1-2, shipped in the package (``config/paper`` links here)."""
    return Path(str(files("waistmodel") / "data" / "paper"))


def _printed_decision(label: str) -> tuple[bool, str | None, str | None]:
    """(kept, reason, set_aside) as the printed label says."""
    label = (label or "").strip()
    if label in _SET_ASIDE_LABELS:
        return True, None, _SET_ASIDE_LABELS[label]
    if not label:
        return True, None, None
    return False, label, None


def _same_reason(ours: str | None, printed: str | None) -> bool:
    if ours is None or printed is None:
        return ours is printed
    simplify = {"sigma": "σ", " ": ""}
    a, b = ours.lower(), printed.lower()
    for old, new in simplify.items():
        a, b = a.replace(old, new), b.replace(old, new)
    return a == b


def _drift_band(table: pd.DataFrame) -> tuple[float, float]:
    """Mean and sample SD of a0 over the cycles the drift judgment used (kept, not set aside)."""
    rest = table["kept_before_drift"] & table["set_aside"].isna()
    return float(table.loc[rest, "a0"].mean()), float(table.loc[rest, "a0"].std(ddof=1))


def _difference_note(row: pd.Series, table: pd.DataFrame, settings: dict) -> str:
    """Why our decision differs from the printed label of this row ('' when they agree)."""
    kept, reason, set_aside = _printed_decision(row["paper_label"])
    mean, sd = _drift_band(table)
    sigma = settings["drift_sigma"]
    band = f"|a0 − {mean:.4f}| = {abs(row['a0'] - mean):.4f} vs {sigma:g} SD = {sigma * sd:.4f}"
    notes = []
    if row["kept"] != kept or not _same_reason(row["reason"], reason):
        if reason == "Excessive fitting residual" and row["kept"]:
            notes.append(
                f"printed as excessive residual, but R² {row['r2']:.4f} ≥ r2_min "
                f"{settings['r2_min']:g} and the table prints no RMSE to judge"
            )
        elif row["reason"] == "excessive fitting residual":
            notes.append(f"R² {row['r2']:.4f} < r2_min {settings['r2_min']:g}, printed as kept")
        elif reason and reason.startswith(">3"):
            notes.append(f"printed as >3σ, but {band}")
        elif row["reason"] and row["reason"].startswith(">"):
            notes.append(f"{band}; the prose names this cycle as the abnormal one")
        else:
            notes.append(f"printed {row['paper_label'] or 'kept'}, ours {row['reason'] or 'kept'}")
    if row["set_aside"] != set_aside:
        kept_a0 = table.loc[table["kept_before_drift"], "a0"]
        notes.append(
            f"our rule sets aside this table's smallest and largest a0 among the cycles still kept "
            f"({kept_a0.min():.4f}, {kept_a0.max():.4f}); printed {row['paper_label'] or 'no mark'}"
        )
    return "; ".join(notes)


def judge_paper_tables(tables_dir: str | os.PathLike, settings: dict | None = None) -> dict:
    """Judge the printed Tables 1–2; return ``{"table1": judged, "table2": judged}`` frames.

    Each frame has the printed columns plus ``kept``, ``reason``, ``set_aside``, and ``agrees`` and
    ``note`` comparing our decision with ``paper_label``.
    """
    settings = stage_settings("model", settings)
    out = {}
    for name, (filename, _axis) in TABLE_FILES.items():
        table = read_cycle_table(Path(tables_dir) / filename)
        if "paper_label" not in table.columns:
            table["paper_label"] = ""
        judged = judge_axis(table, settings)
        residual_ok = judged["reason"].isna() | judged["reason"].str.startswith(">")
        judged["kept_before_drift"] = residual_ok.to_numpy(bool)
        notes = [_difference_note(row, judged, settings) for _, row in judged.iterrows()]
        judged["note"] = notes
        judged["agrees"] = [not note for note in notes]
        out[name] = judged.drop(columns="kept_before_drift")
    return out


def _table_rows(judged: dict[str, pd.DataFrame]) -> list[dict]:
    """comparison.csv rows of Tables 1–2: averages, rejected cycles, set-aside cycles."""
    rows = []
    for name, (_filename, axis) in TABLE_FILES.items():
        table = judged[name]
        label = f"Volunteer 1 {name.replace('table', 'Table ')} ({axis.upper()})"
        mean = cycle_means(table)
        printed = [_printed_decision(v) for v in table["paper_label"]]
        printed_rejected = [
            int(c) for c, p in zip(table["cycle"], printed, strict=True) if not p[0]
        ]
        ours_rejected = [int(c) for c in table.loc[~table["kept"], "cycle"]]
        printed_aside = {p[2]: int(c) for c, p in zip(table["cycle"], printed, strict=True) if p[2]}
        ours_aside = {
            v: int(c) for c, v in zip(table["cycle"], table["set_aside"], strict=True) if v
        }
        no_mean = "the paper prints no average beside the table; ours over our kept cycles"
        rows += [
            _row(
                f"{label}: a'{axis} mean over kept cycles", np.nan, mean["amplitude"], "mm", no_mean
            ),
            *_interval_rows(label, axis, table, name),
            _row(f"{label}: a0 mean over kept cycles", np.nan, mean["a0"], "mm", no_mean),
            _row(f"{label}: w mean over kept cycles", np.nan, mean["w"], "rad/sample", no_mean),
            _row(
                f"{label}: cycles kept",
                len(table) - len(printed_rejected),
                int(table["kept"].sum()),
                "cycles",
                f"printed rejections {printed_rejected or 'none'}; ours {ours_rejected or 'none'}",
            ),
            _row(
                f"{label}: cycles set aside (min, max)",
                _pair(printed_aside),
                _pair(ours_aside),
                "cycle",
                "Table 2's marks repeat Table 1's rows"
                if name == "table2"
                else "the prose names cycle 10 (largest a0) as the abnormal one",
            ),
        ]
    return rows


def _interval_rows(label: str, axis: str, table: pd.DataFrame, name: str) -> list[dict]:
    """The 95 % interval of the table's mean amplitude over our kept cycles (bootstrap over the
    printed per-cycle amplitudes, BCa, as the model stage does)."""

    kept = table.loc[table["kept"], "amplitude"].to_numpy(float)
    (lo, hi), method = mean_interval(kept, unit_seed("paper", name))
    note = (
        f"the paper prints no interval; ours: bootstrap over the {kept.size} kept cycles "
        f"({method}, {N_RESAMPLES} resamples)"
    )
    return [
        _row(f"{label}: a'{axis} 95 % interval, low", np.nan, lo, "mm", note),
        _row(f"{label}: a'{axis} 95 % interval, high", np.nan, hi, "mm", note),
    ]


def _pair(aside: dict) -> str:
    return f"{aside.get('min', '-')}, {aside.get('max', '-')}"


def _row(quantity: str, paper, ours, unit: str, note: str) -> dict:
    numeric = isinstance(paper, int | float) and isinstance(ours, int | float)
    deviation = ours - paper if numeric and np.isfinite(paper) else np.nan
    return {
        "quantity": quantity,
        "paper": paper,
        "ours": ours,
        "deviation": deviation,
        "unit": unit,
        "note": note,
    }


def paper_case() -> list[dict[str, Any]]:
    """The §3.3 / §4.1 re-run: rows {quantity, paper, ours, deviation, unit, note}."""

    settings = check_plan_settings(stage_settings("plan", PAPER_SETTINGS))
    result = compute_plan(**PAPER_INPUTS, settings=settings)
    optimum, uniform, refined = result["optimum"], result["uniform"], result["refined"]
    paper = PAPER_RESULTS
    h_note = (
        "the printed h_max cannot be derived from Eqs. 32–33 (h stays within a few mm of H for "
        "this path); ours is max hip–ankle distance"
    )
    grid_note = "best feasible point of the step-0.01 grid; local refinement: {} = {:.4f}"
    change = 100 * (optimum["j_max"] / paper["j_max"] - 1)
    rows = [
        (
            "optimum ka (Eq. 37)",
            paper["ka"],
            optimum["ka"],
            "",
            grid_note.format("ka", refined["ka"]),
        ),
        (
            "optimum kb (Eq. 37)",
            paper["kb"],
            optimum["kb"],
            "",
            grid_note.format("kb", refined["kb"]),
        ),
        (
            "optimum j_max",
            paper["j_max"],
            optimum["j_max"],
            "mm/s³",
            f"exact max of |jerk|, {change:+.3f} %; refined {refined['j_max']:.5f}",
        ),
        (
            "alpha_max before optimisation (ka = kb = 1)",
            paper["alpha_max_uniform"],
            uniform["alpha_max"],
            "rad",
            "paper prints 3 decimals",
        ),
        (
            "alpha_max after optimisation",
            paper["alpha_max_optimum"],
            optimum["alpha_max"],
            "rad",
            "paper prints 3 decimals",
        ),
        (
            "h_max before optimisation (ka = kb = 1)",
            paper["h_max_uniform"],
            uniform["h_max"],
            "mm",
            h_note,
        ),
        ("h_max after optimisation", paper["h_max_optimum"], optimum["h_max"], "mm", h_note),
    ]
    return [
        {
            "quantity": q,
            "paper": p,
            "ours": float(o),
            "deviation": float(o) - p,
            "unit": u,
            "note": n,
        }
        for q, p, o, u, n in rows
    ]


def run_paper(out_dir: str | os.PathLike, tables_dir: str | os.PathLike | None = None) -> dict:
    """The ``waistmodel paper`` command: write ``comparison.csv`` and ``tables.csv`` to out_dir."""
    tables_dir = published_tables_dir() if tables_dir is None else Path(tables_dir)
    for filename, _axis in TABLE_FILES.values():
        if not (tables_dir / filename).is_file():
            raise InputError(f"{tables_dir}: no {filename}; give the folder of the paper's tables")
    judged = judge_paper_tables(tables_dir)
    rows = _table_rows(judged)
    rows += paper_case()  # the trajectory optimum of §3.3 / §4.1
    comparison = pd.DataFrame(rows, columns=list(COMPARISON_COLUMNS))
    tables = pd.concat(
        [
            judged[name].assign(table=name, axis=axis)
            for name, (_filename, axis) in TABLE_FILES.items()
        ],
        ignore_index=True,
    )
    tables = tables.rename(columns={"kept": "ours_kept", "reason": "ours_reason"})
    tables = tables.rename(columns={"set_aside": "ours_set_aside"})
    first = ["table", "axis", "cycle", "a0", "amplitude", "r2", "paper_label"]
    first += ["ours_kept", "ours_reason", "ours_set_aside", "agrees", "note"]
    tables = tables[first + [c for c in tables.columns if c not in first]]
    with OutputSet(out_dir) as files:
        files.csv("comparison.csv", comparison)
        files.csv("tables.csv", tables)
        files.path("report.html").write_text(paper_page(comparison, tables), encoding="utf-8")
    lines = []
    for name, table in judged.items():
        lines.append(f"{name} ({TABLE_FILES[name][0]}): our decision beside the printed label")
        for row in table.itertuples(index=False):
            ours = "kept" if row.kept else f"rejected: {row.reason}"
            if row.set_aside:
                ours += f" ({row.set_aside})"
            mark = "  " if row.agrees else "≠ "
            lines.append(
                f"{mark}cycle {row.cycle:>2}: {ours:<38} printed: {row.paper_label or '-'}"
                + ("" if row.agrees else f"  [{row.note}]")
            )
    means = {n: cycle_means(t)["amplitude"] for n, t in judged.items()}
    lines.append(
        f"averaged over our kept cycles: a'x = {means['table1']:.4f} mm (Table 1), "
        f"a'y = {means['table2']:.4f} mm (Table 2)"
    )
    return {
        "amplitude_x_mm": means["table1"],
        "amplitude_y_mm": means["table2"],
        "comparison": str(Path(out_dir) / "comparison.csv"),
        "tables": str(Path(out_dir) / "tables.csv"),
        "report": str(Path(out_dir) / "report.html"),
        "text": "\n".join(lines),
    }
