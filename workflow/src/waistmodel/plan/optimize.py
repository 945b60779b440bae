"""The constrained optimum of the B-spline node parameters (paper §4.1, Eq. 37); the plan stage.

minimise j_max(ka, kb) subject to 0 < ka <= 1, 0.5 <= kb <= 1.5, h_lo <= h(τ) <= h_hi for all τ,
α_max <= bound, and optionally peak speed / acceleration bounds. The factor surfaces are evaluated
over the whole (ka, kb) grid (step ``grid_step``; pairs whose knots are not strictly increasing are
skipped and counted); the reported optimum is the best feasible grid point, the resolution the paper
reports. A bounded local refinement (two nested grids, 10× and 100× finer, within one grid step)
is reported beside it as ``refined``.
"""

from __future__ import annotations

import itertools
import os
from dataclasses import dataclass
from numbers import Real
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from waistmodel.errors import InputError
from waistmodel.outputs import OutputSet, provenance, read_json
from waistmodel.plan.bspline import (
    KB_RANGE,
    knots_valid,
    quintic_bspline,
    span_coefficients,
    via_times,
)
from waistmodel.plan.evaluate import grid_factors, spline_factors
from waistmodel.plan.p2p import QUINTIC_MODES, cycloid_plan, quintic_plan
from waistmodel.plan.path import FEATURE_NAMES, ReferencePath
from waistmodel.settings import stage_settings

__all__ = [
    "Constraints",
    "factor_grid",
    "grid_axes",
    "grid_optimum",
    "method_summary",
    "paper_case",
    "plan_spline",
    "plan_text",
    "refine_optimum",
    "run_plan",
    "trajectory_table",
]

GRID_COLUMNS = ("ka", "kb", "valid", "j_max", "alpha_max", "h_min", "h_max")
MOTION_COLUMNS = ("speed_max_mm_s", "accel_max_mm_s2")
TRAJECTORY_RATE_HZ = 100.0
_REFINE_LEVELS = 2  # nested grids 10x and 100x finer than the grid step
_REFINE_POINTS = 10  # points either side of the centre per level
_PASS_TOLERANCE_MM = 1e-6  # a plan passes a feature point when within this distance
_P2P_SAMPLES = 2001  # samples per segment for the peak values of the comparison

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


@dataclass(frozen=True)
class Constraints:
    """Bounds of Eq. 37: h_lo <= h <= h_hi (mm), α_max <= bound (rad), optional motion limits."""

    h_lo_mm: float
    h_hi_mm: float
    alpha_max_rad: float
    max_speed_mm_s: float | None = None
    max_accel_mm_s2: float | None = None

    def __post_init__(self) -> None:
        for name in ("h_lo_mm", "h_hi_mm", "alpha_max_rad"):
            value = getattr(self, name)
            if not _is_number(value) or value <= 0:
                raise InputError(f"plan setting {name} must be a positive number, got {value!r}")
        if self.h_lo_mm >= self.h_hi_mm:
            raise InputError(
                f"plan settings h_lo_mm ({self.h_lo_mm:g}) must be below h_hi_mm "
                f"({self.h_hi_mm:g}); give --h-range LO HI with LO < HI"
            )
        if self.alpha_max_rad > np.pi / 2:
            raise InputError(f"alpha_max_rad must not exceed π/2, got {self.alpha_max_rad:g}")
        for name in ("max_speed_mm_s", "max_accel_mm_s2"):
            value = getattr(self, name)
            if value is not None and (not _is_number(value) or value <= 0):
                raise InputError(f"plan setting {name} must be null or positive, got {value!r}")

    @property
    def motion_limits(self) -> bool:
        return self.max_speed_mm_s is not None or self.max_accel_mm_s2 is not None

    def terms(self) -> list[tuple[str, str, float, str, str]]:
        """(label, column, bound, 'min' or 'max' side, setting) of each active constraint."""
        terms = [
            ("h_min >= h_lo", "h_min", self.h_lo_mm, "lower", "h_lo_mm (--h-range)"),
            ("h_max <= h_hi", "h_max", self.h_hi_mm, "upper", "h_hi_mm (--h-range)"),
            (
                "alpha_max <= bound",
                "alpha_max",
                self.alpha_max_rad,
                "upper",
                "alpha_max_rad (--alpha-max)",
            ),
        ]
        if self.max_speed_mm_s is not None:
            terms.append(
                (
                    "peak speed <= bound",
                    "speed_max_mm_s",
                    self.max_speed_mm_s,
                    "upper",
                    "max_speed_mm_s",
                )
            )
        if self.max_accel_mm_s2 is not None:
            terms.append(
                (
                    "peak acceleration <= bound",
                    "accel_max_mm_s2",
                    self.max_accel_mm_s2,
                    "upper",
                    "max_accel_mm_s2",
                )
            )
        return terms

    def satisfied(self, table: pd.DataFrame | dict) -> dict[str, np.ndarray]:
        """Per constraint label, where it holds (NaN factors never hold)."""
        held = {}
        for label, column, bound, side, _setting in self.terms():
            values = np.asarray(table[column], dtype=float)
            with np.errstate(invalid="ignore"):
                held[label] = values >= bound if side == "lower" else values <= bound
        return held

    def feasible(self, table: pd.DataFrame | dict) -> np.ndarray:
        held = self.satisfied(table)
        valid = np.asarray(table["valid"], dtype=bool)
        return valid & np.logical_and.reduce(list(held.values()))

    def as_dict(self) -> dict[str, float | None]:
        return {
            "h_lo_mm": self.h_lo_mm,
            "h_hi_mm": self.h_hi_mm,
            "alpha_max_rad": self.alpha_max_rad,
            "max_speed_mm_s": self.max_speed_mm_s,
            "max_accel_mm_s2": self.max_accel_mm_s2,
        }


def grid_axes(step: float) -> tuple[np.ndarray, np.ndarray]:
    """The grid's ka values (step, 2·step, … <= 1) and kb values (0.5, 0.5 + step, … <= 1.5).

    >>> ka, kb = grid_axes(0.01)
    >>> ka.size, kb.size, float(ka[31]), float(kb[30])
    (100, 101, 0.32, 0.8)
    """
    if not _is_number(step) or not 0 < step <= 0.5:
        raise InputError(f"grid_step must lie in (0, 0.5], got {step!r}")
    count = int(np.floor(1.0 / step + 1e-9))
    ka = np.round(step * np.arange(1, count + 1), 12)
    kb = np.round(KB_RANGE[0] + step * np.arange(count + 1), 12)
    return ka, kb


def factor_grid(
    points_mm: np.ndarray,
    leg_length_mm: float,
    duration_s: float,
    ka: np.ndarray,
    kb: np.ndarray,
    motion_limits: bool = False,
) -> pd.DataFrame:
    """Factors of the B-spline at every (ka, kb) pair (flat arrays of equal length).

    Pairs whose knots are not strictly increasing get ``valid = False`` and NaN factors. Columns:
    ka, kb, valid, j_max (mm/s³), alpha_max (rad), h_min, h_max (mm), and with ``motion_limits``
    speed_max_mm_s and accel_max_mm_s2.
    """
    ka = np.asarray(ka, dtype=float).ravel()
    kb = np.asarray(kb, dtype=float).ravel()
    if ka.shape != kb.shape:
        raise InputError("ka and kb must have the same number of grid points")
    valid = knots_valid(ka, kb)
    table = {"ka": ka, "kb": kb, "valid": valid}
    names = GRID_COLUMNS[3:] + (MOTION_COLUMNS if motion_limits else ())
    for name in names:
        table[name] = np.full(ka.size, np.nan)
    if valid.any():
        breaks, coefficients = span_coefficients(points_mm, ka[valid], kb[valid])
        if _time_symmetric(points_mm):  # |j|, α, h, |v|, |a| mirror about τ = 1/2
            breaks, coefficients = breaks[:, :5], coefficients[:, :4]
        values = grid_factors(breaks, coefficients, duration_s, leg_length_mm, motion_limits)
        for name in names:
            table[name][valid] = values[name]
    return pd.DataFrame(table)


def _time_symmetric(points_mm: np.ndarray) -> bool:
    """True when A1…A7 read backwards are A1…A7 mirrored in Y (A7 = A1, A6 = A2, A5 = A3 with
    −Y, as the feature points are). The knots and via times are symmetric about τ = 1/2, so the
    spline then satisfies X(1 − τ) = X(τ), Y(1 − τ) = −Y(τ), Z(1 − τ) = Z(τ), and every factor
    takes its extremes on the first half already."""
    points = np.asarray(points_mm, dtype=float)
    scale = max(float(np.abs(points).max()), 1.0)
    mirrored = points[::-1] * np.array([1.0, -1.0, 1.0])
    return bool(np.allclose(mirrored, points, rtol=0.0, atol=1e-12 * scale))


def grid_optimum(table: pd.DataFrame, constraints: Constraints) -> pd.Series:
    """The feasible row of smallest j_max; InputError naming the binding constraint if none."""
    feasible = constraints.feasible(table)
    if not feasible.any():
        raise InputError(_infeasible_message(table, constraints))
    j_max = np.where(feasible, table["j_max"].to_numpy(dtype=float), np.inf)
    return table.iloc[int(np.argmin(j_max))]


def refine_optimum(
    points_mm: np.ndarray,
    leg_length_mm: float,
    duration_s: float,
    start: tuple[float, float],
    step: float,
    constraints: Constraints,
) -> tuple[float, float]:
    """Bounded local refinement of a grid optimum: nested grids 10× and 100× finer than ``step``
    within one step of the current best, feasible points only. Returns (ka, kb)."""
    best_ka, best_kb = start
    span = step
    for _level in range(_REFINE_LEVELS):
        fine = span / _REFINE_POINTS
        offsets = fine * np.arange(-_REFINE_POINTS, _REFINE_POINTS + 1)
        ka, kb = np.meshgrid(best_ka + offsets, best_kb + offsets, indexing="ij")
        table = factor_grid(points_mm, leg_length_mm, duration_s, ka, kb, constraints.motion_limits)
        feasible = constraints.feasible(table)
        if feasible.any():
            j_max = np.where(feasible, table["j_max"].to_numpy(dtype=float), np.inf)
            row = table.iloc[int(np.argmin(j_max))]
            best_ka, best_kb = float(row["ka"]), float(row["kb"])
        span = fine
    return best_ka, best_kb


def method_summary(
    plan: Any, via_times_s: np.ndarray, points_mm: np.ndarray, duration_s: float
) -> dict[str, Any]:
    """Peak values of one plan evaluable as ``plan(t_s, nu)``: per-axis peak |v|, |a|, |jerk|
    (sampled on every segment between via times, both one-sided ends included), the jerk norm at
    both ends, and whether the plan passes every feature point."""
    times = np.asarray(via_times_s, dtype=float)
    fraction = np.linspace(0.0, 1.0, _P2P_SAMPLES)
    inset = 1e-9 * duration_s  # the left-hand value at a via point
    t = np.concatenate(
        [a + (b - a) * fraction[:-1] for a, b in itertools.pairwise(times)]
        + [times[1:] - inset, times[-1:]]
    )
    t = np.clip(t, 0.0, duration_s)
    peaks = {nu: np.abs(np.asarray(plan(t, nu))).max(axis=0) for nu in (1, 2, 3)}
    jerk_norm = np.linalg.norm(np.asarray(plan(t, 3)), axis=1)
    error = np.linalg.norm(np.asarray(plan(times)) - points_mm, axis=1)
    ends = np.linalg.norm(np.asarray(plan(np.array([0.0, duration_s]), 3)), axis=1)
    return {
        "peak_speed_mm_s": peaks[1].tolist(),
        "peak_accel_mm_s2": peaks[2].tolist(),
        "peak_jerk_mm_s3": peaks[3].tolist(),
        "j_max": float(jerk_norm.max()),
        "jerk_start_mm_s3": float(ends[0]),
        "jerk_end_mm_s3": float(ends[1]),
        "feature_point_error_mm": float(error.max()),
        "passes_feature_points": bool(error.max() <= _PASS_TOLERANCE_MM),
    }


def _factor_record(
    points_mm: np.ndarray,
    leg_length_mm: float,
    duration_s: float,
    ka: float,
    kb: float,
    constraints: Constraints,
    thigh_fraction: float,
) -> dict[str, Any]:
    spline = quintic_bspline(points_mm, ka, kb, duration_s)
    factors = spline_factors(spline, leg_length_mm, thigh_fraction)
    record = {"ka": ka, "kb": kb, **factors}
    record["feasible"] = bool(
        constraints.feasible({"valid": [True], **{k: [v] for k, v in factors.items()}})[0]
    )
    return record


def _plan(
    ax_mm: float, ay_mm: float, leg_length_mm: float, settings: dict[str, Any]
) -> dict[str, Any]:
    """Everything the plan stage computes, without writing."""
    settings = _check_settings(settings)
    reference = ReferencePath(ax_mm, ay_mm, leg_length_mm, settings["duration_s"], settings["kt"])
    duration = reference.duration_s
    points = reference.feature_points
    h_range = [
        settings[f"h_{end}_fraction"] * leg_length_mm
        if settings[f"h_{end}_mm"] is None
        else settings[f"h_{end}_mm"]
        for end in ("lo", "hi")
    ]
    constraints = Constraints(
        *h_range,
        settings["alpha_max_rad"],
        settings["max_speed_mm_s"],
        settings["max_accel_mm_s2"],
    )
    step = settings["grid_step"]
    ka_axis, kb_axis = grid_axes(step)
    ka, kb = np.meshgrid(ka_axis, kb_axis, indexing="ij")
    table = factor_grid(points, leg_length_mm, duration, ka, kb, constraints.motion_limits)
    table["feasible"] = constraints.feasible(table)
    best = grid_optimum(table, constraints)
    refined_ka, refined_kb = refine_optimum(
        points, leg_length_mm, duration, (float(best["ka"]), float(best["kb"])), step, constraints
    )
    thigh = settings["thigh_fraction"]
    optimum = _factor_record(
        points, leg_length_mm, duration, float(best["ka"]), float(best["kb"]), constraints, thigh
    )
    uniform = _factor_record(points, leg_length_mm, duration, 1.0, 1.0, constraints, thigh)
    refined = _factor_record(
        points, leg_length_mm, duration, refined_ka, refined_kb, constraints, thigh
    )
    refined["j_max_gain_percent"] = 100.0 * (1.0 - refined["j_max"] / optimum["j_max"])

    spline = quintic_bspline(points, optimum["ka"], optimum["kb"], duration)
    plans = {
        f"quintic_{settings['quintic_mode']}": (
            quintic_plan(reference, settings["quintic_mode"]),
            reference.via_times_s,
        ),
        "cycloid": (cycloid_plan(reference), reference.via_times_s),
        "bspline_uniform": (quintic_bspline(points, 1.0, 1.0, duration), duration * via_times(1.0)),
        "bspline_optimum": (spline, duration * via_times(optimum["kb"])),
    }
    methods = {
        name: method_summary(plan, times, points, duration) for name, (plan, times) in plans.items()
    }
    methods["bspline_uniform"]["j_max"] = uniform["j_max"]  # exact, not sampled
    methods["bspline_optimum"]["j_max"] = optimum["j_max"]
    valid = table["valid"].to_numpy()
    return {
        "inputs": {"ax_mm": ax_mm, "ay_mm": ay_mm, "leg_length_mm": leg_length_mm},
        "duration_s": duration,
        "kt": reference.kt,
        "t1_s": reference.t1_s,
        "t2_s": reference.t2_s,
        "constraints": constraints.as_dict(),
        "optimum": optimum,
        "uniform": uniform,
        "refined": refined,
        "grid": {
            "step": step,
            "ka_values": int(ka_axis.size),
            "kb_values": int(kb_axis.size),
            "points": int(valid.size),
            "valid": int(valid.sum()),
            "invalid_skipped": int((~valid).sum()),
            "feasible": int(table["feasible"].sum()),
        },
        "methods": methods,
        "feature_points": dict(zip(FEATURE_NAMES, points.tolist(), strict=True)),
        "via_times_s": {
            "p2p": reference.via_times_s.tolist(),
            "bspline": (duration * via_times(optimum["kb"])).tolist(),
        },
        "spline": {
            "degree": int(spline.k),
            "knots_s": spline.t.tolist(),
            "coefficients_mm": np.asarray(spline.c).tolist(),
        },
        "_table": table,
        "_spline": spline,
    }


def trajectory_table(spline: Any, duration_s: float) -> pd.DataFrame:
    """The optimum sampled at 100 Hz, both ends included: t_s, x/y/z_mm, v…, a…, j…"""
    count = round(duration_s * TRAJECTORY_RATE_HZ)
    if abs(count / TRAJECTORY_RATE_HZ - duration_s) < 1e-9 * max(duration_s, 1.0):
        t = np.linspace(0.0, duration_s, count + 1)
    else:
        t = np.append(np.arange(0.0, duration_s, 1.0 / TRAJECTORY_RATE_HZ), duration_s)
    columns = {"t_s": t}
    for nu, (prefix, unit) in enumerate(
        (("", "mm"), ("v", "mm_s"), ("a", "mm_s2"), ("j", "mm_s3"))
    ):
        values = np.asarray(spline(t, nu))
        for axis, name in enumerate("xyz"):
            columns[f"{prefix}{name}_{unit}"] = values[:, axis]
    return pd.DataFrame(columns)


def plan_text(result: dict[str, Any]) -> str:
    """A readable side-by-side of the methods and the optimum (the plan command's output)."""
    inputs = result["inputs"]
    lines = [
        f"plan: a'x = {inputs['ax_mm']:g} mm, a'y = {inputs['ay_mm']:g} mm, "
        f"H = {inputs['leg_length_mm']:g} mm, T = {result['duration_s']:g} s, "
        f"k_t = {result['kt']:g} (t1 = {result['t1_s']:g} s, t2 = {result['t2_s']:g} s)",
        "",
    ]
    methods = result["methods"]
    names = list(methods)
    width = 26
    header = f"{'':<30}" + "".join(f"{n.replace('_', ' '):>{width}}" for n in names)
    lines.append(header)

    def triple(values: list[float]) -> str:
        return " / ".join(f"{v:.3g}" for v in values)

    rows = [
        ("peak |v| x/y/z (mm/s)", lambda m: triple(m["peak_speed_mm_s"])),
        ("peak |a| x/y/z (mm/s²)", lambda m: triple(m["peak_accel_mm_s2"])),
        ("peak |jerk| x/y/z (mm/s³)", lambda m: triple(m["peak_jerk_mm_s3"])),
        ("j_max = max |jerk| (mm/s³)", lambda m: f"{m['j_max']:.4f}"),
        (
            "|jerk| start / end (mm/s³)",
            lambda m: f"{m['jerk_start_mm_s3']:.3g} / {m['jerk_end_mm_s3']:.3g}",
        ),
        (
            "passes A1…A7",
            lambda m: (
                "yes"
                if m["passes_feature_points"]
                else f"no ({m['feature_point_error_mm']:.2g} mm)"
            ),
        ),
    ]
    for label, cell in rows:
        lines.append(f"{label:<30}" + "".join(f"{cell(methods[n]):>{width}}" for n in names))
    lines.append("")
    for key, title in (
        ("uniform", "uniform (ka = kb = 1)"),
        ("optimum", f"optimum (grid step {result['grid']['step']:g})"),
        ("refined", "refined (local, 100x finer)"),
    ):
        r = result[key]
        lines.append(
            f"{title:<30} ka = {r['ka']:.4g}, kb = {r['kb']:.4g}: j_max = {r['j_max']:.5g} mm/s³, "
            f"α_max = {r['alpha_max']:.4f} rad, h = {r['h_min']:.2f}…{r['h_max']:.2f} mm"
            + ("" if r["feasible"] else "  (violates the constraints)")
        )
    grid = result["grid"]
    c = result["constraints"]
    lines.append(
        f"grid: {grid['points']} (ka, kb) points, {grid['invalid_skipped']} with non-increasing "
        f"knots skipped, {grid['valid']} evaluated, {grid['feasible']} feasible under "
        f"{c['h_lo_mm']:g} <= h <= {c['h_hi_mm']:g} mm, α <= {c['alpha_max_rad']:.4g} rad"
    )
    return "\n".join(lines)


_PLAN_FILES = (("plan", "json"), ("trajectory", "parquet"), ("grid", "parquet"))


def run_plan(
    ax_mm: float | None,
    ay_mm: float | None,
    leg_length_mm: float | None,
    model_path: str | os.PathLike | None,
    out_dir: str | os.PathLike | None,
    settings: dict[str, Any],
) -> dict[str, Any]:
    """The plan stage: the constrained B-spline optimum, the uniform spline and the p2p methods.

    a'x, a'y and H come from ``model_path`` (model.json) unless given explicitly. With ``out_dir``
    writes plan.json, trajectory.parquet and grid.parquet there (all or nothing).
    """
    model: dict[str, Any] = {}
    if model_path is not None:
        model = read_json(model_path)
    values = {}
    sources = {}
    for name, given, key in (
        ("ax_mm", ax_mm, "amplitude_x_mm"),
        ("ay_mm", ay_mm, "amplitude_y_mm"),
        ("leg_length_mm", leg_length_mm, "leg_length_mm"),
    ):
        if given is not None:
            values[name], sources[name] = given, "argument"
        elif model.get(key) is not None:
            values[name], sources[name] = model[key], f"{model_path}:{key}"
    missing = [n for n in ("ax_mm", "ay_mm", "leg_length_mm") if n not in values]
    if missing:
        where = f"{model_path} has no " if model_path is not None else "no --model and no "
        flags = {"ax_mm": "--ax", "ay_mm": "--ay", "leg_length_mm": "--leg-length"}
        raise InputError(
            f"{where}{', '.join(missing)}; give --model results/<subject>/model.json "
            f"or {', '.join(flags[n] for n in missing)}"
        )
    for name, value in values.items():
        if not _is_number(value) or not np.isfinite(value) or value <= 0:
            raise InputError(
                f"{name} ({sources[name]}) must be a positive number of mm, got {value!r}"
            )
    result = _plan(
        float(values["ax_mm"]), float(values["ay_mm"]), float(values["leg_length_mm"]), settings
    )
    table = result.pop("_table")
    spline = result.pop("_spline")
    result["inputs"]["sources"] = sources
    result = {"subject": model.get("subject"), **result}
    inputs = {"model": model_path} if model_path is not None else {}
    result["provenance"] = provenance(inputs=inputs, settings=_check_settings(settings))
    if out_dir is not None:
        out = Path(out_dir)
        meta = {"subject": result["subject"], "provenance": result["provenance"]}
        with OutputSet(out) as files:
            files.json("plan.json", result)
            files.parquet(
                "trajectory.parquet",
                trajectory_table(spline, result["duration_s"]),
                metadata={
                    **meta,
                    "ka": result["optimum"]["ka"],
                    "kb": result["optimum"]["kb"],
                    "rate_hz": TRAJECTORY_RATE_HZ,
                },
            )
            files.parquet(
                "grid.parquet",
                table,
                metadata={**meta, "grid": result["grid"], "constraints": result["constraints"]},
            )
    files_out = {}
    if out_dir is not None:
        files_out = {name: Path(out_dir) / f"{name}.{ext}" for name, ext in _PLAN_FILES}
    return {**result, "files_in": inputs, "files_out": files_out, "text": plan_text(result)}


def paper_case() -> list[dict[str, Any]]:
    """The §3.3 / §4.1 re-run: rows {quantity, paper, ours, deviation, unit, note}."""
    settings = stage_settings("plan", PAPER_SETTINGS)
    result = _plan(**PAPER_INPUTS, settings=settings)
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
            "mm/s^3",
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


def _check_settings(settings: dict[str, Any]) -> dict[str, Any]:
    if not isinstance(settings, dict):
        raise InputError("plan settings must be a dict of the plan section")
    merged = stage_settings("plan", settings)
    for name in ("duration_s", "kt", "grid_step", "thigh_fraction"):
        if not _is_number(merged[name]):
            raise InputError(f"plan setting {name} must be a number, got {merged[name]!r}")
    if not np.isfinite(merged["duration_s"]) or merged["duration_s"] <= 0:
        raise InputError(
            f"plan setting duration_s (--duration) must be a positive number of seconds, "
            f"got {merged['duration_s']}"
        )
    if not 0 < merged["thigh_fraction"] < 1:
        raise InputError(f"thigh_fraction must lie in (0, 1), got {merged['thigh_fraction']}")
    if merged["quintic_mode"] not in QUINTIC_MODES:
        raise InputError(
            f"plan setting quintic_mode must be one of {', '.join(QUINTIC_MODES)}, "
            f"got {merged['quintic_mode']!r}"
        )
    grid_axes(merged["grid_step"])
    return merged


def _is_number(value: Any) -> bool:
    return isinstance(value, Real) and not isinstance(value, bool)


def _infeasible_message(table: pd.DataFrame, constraints: Constraints) -> str:
    valid = table["valid"].to_numpy(dtype=bool)
    held = constraints.satisfied(table)
    terms = constraints.terms()
    chosen = None
    for label, column, bound, side, setting in terms:  # binding: fails wherever the rest hold
        others = valid.copy()
        for other, mask in held.items():
            if other != label:
                others &= mask
        if others.any():
            chosen = (label, column, bound, side, setting, others, "while meeting the others")
            break
    if chosen is None:  # several fail on their own: name the one met at the fewest points
        counts = [int((held[t[0]] & valid).sum()) for t in terms]
        label, column, bound, side, setting = terms[int(np.argmin(counts))]
        chosen = (label, column, bound, side, setting, valid, "")
    label, column, bound, side, setting, where, qualifier = chosen
    values = table[column].to_numpy(dtype=float)[where]
    best = values.max() if side == "lower" else values.min()
    return (
        f"no (ka, kb) satisfies the constraints; the binding one is {label} "
        f"(bound {bound:.6g}): the best any valid (ka, kb) reaches {qualifier} is {best:.6g}; "
        f"relax {setting}"
    ).replace("  ", " ")


def plan_spline(plan: dict, source: str = "plan.json"):
    """The optimum's B-spline (physical time, mm) rebuilt exactly from a plan's ``spline`` entry.

    Checks the entry first: an InputError names what is malformed.
    """
    from scipy.interpolate import BSpline

    spline = plan.get("spline")
    duration = plan.get("duration_s")
    if not isinstance(spline, dict) or not isinstance(duration, int | float):
        raise InputError(
            f"{source}: needs 'duration_s' and a 'spline' entry; re-run the plan stage"
        )
    try:
        degree = int(spline["degree"])
        knots = np.asarray(spline["knots_s"], dtype=float)
        coefficients = np.asarray(spline["coefficients_mm"], dtype=float)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(
            f"{source}: spline entry is malformed ({type(exc).__name__}: {exc}); it needs degree, "
            "knots_s and coefficients_mm ([[x, y, z], ...]); re-run the plan stage"
        ) from None
    problems = []
    if degree != 5:
        problems.append(f"degree is {degree}, expected 5")
    if coefficients.ndim != 2 or coefficients.shape[1] != 3 or len(coefficients) <= degree:
        problems.append(f"coefficients_mm has shape {coefficients.shape}, expected (n > 5, 3)")
    elif knots.ndim != 1 or len(knots) != len(coefficients) + degree + 1:
        problems.append(
            f"knots_s has {knots.size} knots, expected {len(coefficients) + degree + 1} "
            f"for {len(coefficients)} coefficients"
        )
    elif not (np.all(np.isfinite(knots)) and np.all(np.isfinite(coefficients))):
        problems.append("knots_s or coefficients_mm hold NaN or inf")
    elif np.any(np.diff(knots) < 0):
        problems.append("knots_s decrease")
    elif not (
        duration > 0
        and abs(knots[0]) <= 1e-9 * duration
        and abs(knots[-1] - duration) <= 1e-9 * duration
    ):
        problems.append(f"knots_s span [{knots[0]:g}, {knots[-1]:g}] s, not [0, {duration:g}] s")
    if problems:
        raise InputError(f"{source}: spline entry: {'; '.join(problems)}; re-run the plan stage")

    return BSpline(knots, coefficients, degree)
