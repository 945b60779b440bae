"""Everything the plan stage computes for one subject, without writing: the reference path and
its feature points, the point-to-point comparisons (quintic, cycloid), the uniform and the optimal
quintic B-spline with their factors, each method's peaks, and the comparison curves the report
draws (so that no page recomputes a plan)."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from waistmodel.errors import InputError
from waistmodel.plan.bspline import quintic_bspline, via_times
from waistmodel.plan.evaluate import spline_factors
from waistmodel.plan.optimize import (
    Constraints,
    best_grid_pair,
    factor_grid,
    grid_axes,
    grid_optimum,
    refine_optimum,
)
from waistmodel.plan.p2p import cycloid_plan, quintic_plan
from waistmodel.plan.planfile import methods_table, spline_record
from waistmodel.waistpath import FEATURE_NAMES, ReferencePath

__all__ = ["COMPARISON_SAMPLES", "compute_plan", "corner_plan", "method_summary"]

_PASS_TOLERANCE_MM = 1e-6  # a plan passes a feature point when within this distance
_P2P_SAMPLES = 2001  # samples per segment for the peak values of the comparison
COMPARISON_SAMPLES = 2001  # samples over T of the curves the report draws (paper Figs. 4-7, 9)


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
    values = {nu: np.asarray(plan(t, nu)) for nu in (1, 2, 3)}
    peaks = {nu: np.abs(value).max(axis=0) for nu, value in values.items()}
    jerk_norm = np.linalg.norm(values[3], axis=1)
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
) -> tuple[dict[str, Any], Any]:
    """A spline's factors and feasibility as plan.json records them, and the spline."""
    spline = quintic_bspline(points_mm, ka, kb, duration_s)
    factors = spline_factors(spline, leg_length_mm, thigh_fraction)
    record = {"ka": ka, "kb": kb, **factors}
    record["feasible"] = bool(
        constraints.feasible({"valid": [True], **{k: [v] for k, v in factors.items()}})[0]
    )
    return record, spline


def _constraints(settings: dict[str, Any], leg_length_mm: float) -> Constraints:
    """Eq. 37's bounds for a subject: h in mm, or as fractions of H."""
    h_range = [
        settings[f"h_{end}_fraction"] * leg_length_mm
        if settings[f"h_{end}_mm"] is None
        else settings[f"h_{end}_mm"]
        for end in ("lo", "hi")
    ]
    return Constraints(
        *h_range,
        settings["alpha_max_rad"],
        settings["max_speed_mm_s"],
        settings["max_accel_mm_s2"],
    )


def _grid(points, leg_length_mm, duration, constraints: Constraints, step: float):
    """The factor surfaces over the (ka, kb) grid, with each point's feasibility."""
    ka_axis, kb_axis = grid_axes(step)
    ka, kb = np.meshgrid(ka_axis, kb_axis, indexing="ij")
    table = factor_grid(points, leg_length_mm, duration, ka, kb, constraints.motion_limits)
    table["feasible"] = constraints.feasible(table)
    return table


def corner_plan(
    ax_mm: float, ay_mm: float, leg_length_mm: float, settings: dict[str, Any]
) -> dict[str, Any]:
    """The constrained optimum at one corner of the amplitude box (the grid optimum, as for the
    mean): ``{ax_mm, ay_mm, optimum, feasible, reason, spline}``; an infeasible corner has no
    optimum and says why."""
    reference = ReferencePath(ax_mm, ay_mm, leg_length_mm, settings["duration_s"], settings["kt"])
    points, duration = reference.feature_points, reference.duration_s
    constraints = _constraints(settings, leg_length_mm)
    ka, kb = (g.ravel() for g in np.meshgrid(*grid_axes(settings["grid_step"]), indexing="ij"))
    corner = {"ax_mm": ax_mm, "ay_mm": ay_mm, "optimum": None, "feasible": False}
    try:
        ka, kb = best_grid_pair(points, leg_length_mm, duration, ka, kb, constraints)
    except InputError as exc:
        return {**corner, "reason": str(exc), "spline": None}
    optimum, spline = _factor_record(
        points, leg_length_mm, duration, ka, kb, constraints, settings["thigh_fraction"]
    )
    return {
        **corner,
        "optimum": optimum,
        "feasible": True,
        "reason": None,
        "spline": spline_record(spline),
    }


def compute_plan(
    ax_mm: float, ay_mm: float, leg_length_mm: float, settings: dict[str, Any]
) -> dict[str, Any]:
    """Everything the plan stage computes, without writing (``settings``: the checked plan
    section). Private entries: ``_table`` (the factor grid), ``_spline`` (the optimum),
    ``_methods`` (the comparison curves); the tables are dicts of numpy columns."""
    reference = ReferencePath(ax_mm, ay_mm, leg_length_mm, settings["duration_s"], settings["kt"])
    duration = reference.duration_s
    points = reference.feature_points
    constraints = _constraints(settings, leg_length_mm)
    step = settings["grid_step"]
    ka_axis, kb_axis = grid_axes(step)
    table = _grid(points, leg_length_mm, duration, constraints, step)
    best = grid_optimum(table, constraints)
    refined_ka, refined_kb = refine_optimum(
        points, leg_length_mm, duration, (float(best["ka"]), float(best["kb"])), step, constraints
    )
    thigh = settings["thigh_fraction"]
    optimum, spline = _factor_record(
        points, leg_length_mm, duration, float(best["ka"]), float(best["kb"]), constraints, thigh
    )
    uniform, uniform_spline = _factor_record(
        points, leg_length_mm, duration, 1.0, 1.0, constraints, thigh
    )
    refined, _ = _factor_record(
        points, leg_length_mm, duration, refined_ka, refined_kb, constraints, thigh
    )
    refined["j_max_gain_percent"] = 100.0 * (1.0 - refined["j_max"] / optimum["j_max"])

    quintic, cycloid = quintic_plan(reference, settings["quintic_mode"]), cycloid_plan(reference)
    plans = {
        f"quintic_{settings['quintic_mode']}": (quintic, reference.via_times_s),
        "cycloid": (cycloid, reference.via_times_s),
        "bspline_uniform": (uniform_spline, duration * via_times(1.0)),
        "bspline_optimum": (spline, duration * via_times(optimum["kb"])),
    }
    t = np.linspace(0.0, duration, COMPARISON_SAMPLES)
    curves = methods_table(
        t, {"quintic": quintic, "cycloid": cycloid, "optimum": spline, "uniform": uniform_spline}
    )
    methods = {
        name: method_summary(plan, times, points, duration) for name, (plan, times) in plans.items()
    }
    methods["bspline_uniform"]["j_max"] = uniform["j_max"]  # exact, not sampled
    methods["bspline_optimum"]["j_max"] = optimum["j_max"]
    valid = table["valid"]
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
        "spline": spline_record(spline),
        "uniform_spline": spline_record(uniform_spline),
        "_table": table,
        "_spline": spline,
        "_methods": curves,
    }
