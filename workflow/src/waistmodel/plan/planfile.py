"""The plan files, written and read in one place: ``plan.json`` (the optimum and its factors, the
methods' peaks, both splines as knots and control points), ``trajectory.parquet`` (the optimum at
100 Hz), ``grid.parquet`` (the factor surfaces) and ``methods.parquet`` (the point-to-point
comparison curves). The plan stage writes them; the cable stage, the report and the tests read
them through :func:`plan_spline`, :func:`read_methods` and :func:`read_plan_files`."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from waistmodel.errors import InputError
from waistmodel.outputs import STAGE_OUTPUTS, file_name

__all__ = [
    "PLAN_FILES",
    "TRAJECTORY_RATE_HZ",
    "methods_table",
    "plan_spline",
    "read_methods",
    "spline_record",
    "trajectory_table",
    "write_plan_files",
]

TRAJECTORY_RATE_HZ = 100.0
PLAN_FILES = {key: file_name(key) for key in STAGE_OUTPUTS["plan"]}
"""The files of a plan folder (``results/{subject}/plan/``), by name."""

_QUANTITIES = (("", "mm"), ("v", "mm_s"), ("a", "mm_s2"), ("j", "mm_s3"))


def spline_record(spline: Any) -> dict[str, Any]:
    """A B-spline (physical time, mm) as plan.json stores it: degree, knots_s, coefficients_mm."""
    return {
        "degree": int(spline.k),
        "knots_s": spline.t.tolist(),
        "coefficients_mm": np.asarray(spline.c).tolist(),
    }


def _columns(prefix: str, t: np.ndarray, plan: Any) -> dict[str, np.ndarray]:
    """``{prefix}x_mm, …, {prefix}jz_mm_s3`` of a plan evaluable as ``plan(t, nu)``."""
    columns = {}
    for nu, (quantity, unit) in enumerate(_QUANTITIES):
        values = np.asarray(plan(t, nu))
        for axis, name in enumerate("xyz"):
            columns[f"{prefix}{quantity}{name}_{unit}"] = values[:, axis]
    return columns


def trajectory_table(spline: Any, duration_s: float) -> dict[str, np.ndarray]:
    """The optimum sampled at 100 Hz, both ends included: columns t_s, x/y/z_mm, v…, a…, j…
    (a dict of numpy arrays)."""
    count = round(duration_s * TRAJECTORY_RATE_HZ)
    if abs(count / TRAJECTORY_RATE_HZ - duration_s) < 1e-9 * max(duration_s, 1.0):
        t = np.linspace(0.0, duration_s, count + 1)
    else:
        t = np.append(np.arange(0.0, duration_s, 1.0 / TRAJECTORY_RATE_HZ), duration_s)
    return {"t_s": t, **_columns("", t, spline)}


def methods_table(t: np.ndarray, plans: dict[str, Any]) -> dict[str, np.ndarray]:
    """The curves the report draws: columns ``t_s``, then per method ``{method}_x_mm …
    {method}_jz_mm_s3`` (quintic, cycloid, optimum, uniform), as a dict of numpy arrays."""
    columns: dict[str, np.ndarray] = {"t_s": np.asarray(t, dtype=float)}
    for name, plan in plans.items():
        columns.update(_columns(f"{name}_", columns["t_s"], plan))
    return columns


def read_methods(
    columns: Mapping[str, np.ndarray] | pd.DataFrame,
) -> tuple[np.ndarray, dict[str, list[np.ndarray]]]:
    """``methods.parquet``'s columns (a mapping of arrays, or the DataFrame) back as
    (t, {method: [position, velocity, acceleration, jerk]}), each an (n, 3) array."""
    names = dict.fromkeys(c.split("_", 1)[0] for c in columns if c != "t_s")
    curves = {}
    for name in names:
        curves[name] = [
            np.column_stack([columns[f"{name}_{q}{axis}_{unit}"] for axis in "xyz"])
            for q, unit in _QUANTITIES
        ]
    return np.asarray(columns["t_s"]), curves


def write_plan_files(files: Any, result: dict[str, Any], meta: dict[str, Any]) -> dict[str, str]:
    """Write a computed plan (:func:`waistmodel.plan.compute.compute_plan`) through an open
    :class:`~waistmodel.outputs.OutputSet`; ``meta``: subject and provenance for the tables.
    Returns {name: file name}."""
    public = {k: v for k, v in result.items() if not k.startswith("_")}
    files.json(PLAN_FILES["plan"], public)
    files.parquet(
        PLAN_FILES["trajectory"],
        trajectory_table(result["_spline"], result["duration_s"]),
        metadata={
            **meta,
            "ka": result["optimum"]["ka"],
            "kb": result["optimum"]["kb"],
            "rate_hz": TRAJECTORY_RATE_HZ,
        },
    )
    files.parquet(
        PLAN_FILES["grid"],
        result["_table"],
        metadata={**meta, "grid": result["grid"], "constraints": result["constraints"]},
    )
    files.parquet(PLAN_FILES["methods"], result["_methods"], metadata=meta)
    return dict(PLAN_FILES)


def plan_spline(plan: dict, source: str = "plan.json", which: str = "spline"):
    """A B-spline (physical time, mm) rebuilt exactly from plan.json: the optimum (``which``
    ``"spline"``) or the uniform spline (``"uniform_spline"``).

    Checks the entry first: an InputError names what is malformed.
    """
    from scipy.interpolate import BSpline  # here: the report reads plan files, never a spline

    spline = plan.get(which)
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
