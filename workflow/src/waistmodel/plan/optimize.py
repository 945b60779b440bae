"""The constrained optimum of the B-spline node parameters (paper §4.1, Eq. 37).

minimise j_max(ka, kb) subject to 0 < ka <= 1, 0.5 <= kb <= 1.5, h_lo <= h(τ) <= h_hi for all τ,
α_max <= bound, and optionally peak speed / acceleration bounds. The factor surfaces are evaluated
over the whole (ka, kb) grid (step ``grid_step``; pairs whose knots are not strictly increasing are
skipped and counted); the reported optimum is the best feasible grid point, the resolution the paper
reports. A bounded local refinement (two nested grids, 10× and 100× finer, within one grid step)
is reported beside it as ``refined``. The corners of the amplitude box need only their optimum:
:func:`best_grid_pair` finds the same grid point from the pairs of smallest j_max.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from waistmodel.errors import InputError
from waistmodel.plan.bspline import KB_RANGE, check_points, spline_grid
from waistmodel.plan.evaluate import GridFactors
from waistmodel.settings import check_param, check_setting

__all__ = [
    "GRID_COLUMNS",
    "Constraints",
    "GridTable",
    "best_grid_pair",
    "factor_grid",
    "grid_axes",
    "grid_optimum",
    "refine_optimum",
]

GRID_COLUMNS = ("ka", "kb", "valid", "j_max", "alpha_max", "h_min", "h_max")
MOTION_COLUMNS = ("speed_max_mm_s", "accel_max_mm_s2")
_REFINE_LEVELS = 2  # nested grids 10x and 100x finer than the grid step
_REFINE_POINTS = 10  # points either side of the centre per level
_CANDIDATES = 64  # best_grid_pair: pairs of smallest j_max checked before the whole grid

GridTable = Mapping[str, np.ndarray]
"""A table of grid points: column name -> a flat array, one value per (ka, kb) pair (a dict of
numpy columns; a pandas DataFrame of the same columns reads the same)."""


@dataclass(frozen=True)
class Constraints:
    """Bounds of Eq. 37: h_lo <= h <= h_hi (mm), α_max <= bound (rad), optional motion limits."""

    h_lo_mm: float
    h_hi_mm: float
    alpha_max_rad: float
    max_speed_mm_s: float | None = None
    max_accel_mm_s2: float | None = None

    def __post_init__(self) -> None:
        for name in ("h_lo_mm", "h_hi_mm"):  # given, or fractions of H
            check_param(name, getattr(self, name), "mm", exclusiveMinimum=0)
        for name in ("alpha_max_rad", "max_speed_mm_s", "max_accel_mm_s2"):
            check_setting("plan", name, getattr(self, name))
        if not self.h_lo_mm < self.h_hi_mm:
            raise InputError(
                f"plan settings h_lo_mm ({self.h_lo_mm:g}) must be below h_hi_mm "
                f"({self.h_hi_mm:g}); give --h-range LO HI with LO < HI"
            )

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

    def satisfied(self, table: GridTable) -> dict[str, np.ndarray]:
        """Per constraint label, where it holds (NaN factors never hold)."""
        held = {}
        for label, column, bound, side, _setting in self.terms():
            values = np.asarray(table[column], dtype=float)
            with np.errstate(invalid="ignore"):
                held[label] = values >= bound if side == "lower" else values <= bound
        return held

    def feasible(self, table: GridTable) -> np.ndarray:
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
    check_setting("plan", "grid_step", step)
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
) -> dict[str, np.ndarray]:
    """Factors of the B-spline at every (ka, kb) pair (flat arrays of equal length), as a dict
    of flat numpy columns (a :data:`GridTable`).

    Pairs whose knots are not strictly increasing get ``valid = False`` and NaN factors. Columns:
    ka, kb, valid, j_max (mm/s³), alpha_max (rad), h_min, h_max (mm), and with ``motion_limits``
    speed_max_mm_s and accel_max_mm_s2.
    """
    ka, kb, valid, factors = _grid_factors(
        points_mm, leg_length_mm, duration_s, ka, kb, motion_limits
    )
    return _factor_table(ka, kb, valid, factors, motion_limits)


def _grid_factors(
    points_mm: np.ndarray,
    leg_length_mm: float,
    duration_s: float,
    ka: np.ndarray,
    kb: np.ndarray,
    motion_limits: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, GridFactors | None]:
    """The flat grid, its valid pairs and their :class:`GridFactors` (None if none is valid)."""
    ka = np.asarray(ka, dtype=float).ravel()
    kb = np.asarray(kb, dtype=float).ravel()
    if ka.shape != kb.shape:
        raise InputError("ka and kb must have the same number of grid points")
    grid = spline_grid(ka, kb)  # what depends on (ka, kb) only: built once per grid
    if not grid.valid.any():
        return ka, kb, grid.valid.copy(), None
    points = check_points(points_mm)
    # |j|, α, h, |v|, |a| mirror about τ = 1/2 for time-symmetric points: the first 4 spans
    spans = 4 if _time_symmetric(points) else 8
    breaks, coefficients = grid.span_coefficients(points, spans)
    factors = GridFactors(breaks, coefficients, duration_s, leg_length_mm, motion_limits)
    return ka, kb, grid.valid.copy(), factors


def _factor_table(
    ka: np.ndarray,
    kb: np.ndarray,
    valid: np.ndarray,
    factors: GridFactors | None,
    motion_limits: bool,
) -> dict[str, np.ndarray]:
    table = {"ka": ka, "kb": kb, "valid": valid}
    names = GRID_COLUMNS[3:] + (MOTION_COLUMNS if motion_limits else ())
    for name in names:
        table[name] = np.full(ka.size, np.nan)
    if factors is not None:
        values = {"j_max": factors.j_max, **factors.constraint_factors()}
        for name in names:
            table[name][valid] = values[name]
    return table


def best_grid_pair(
    points_mm: np.ndarray,
    leg_length_mm: float,
    duration_s: float,
    ka: np.ndarray,
    kb: np.ndarray,
    constraints: Constraints,
) -> tuple[float, float]:
    """(ka, kb) of ``grid_optimum(factor_grid(...), constraints)`` without the whole table: j_max
    at every pair, the constrained factors only for the pairs of smallest j_max (in order, ties
    by position) until a feasible one; InputError naming the binding constraint if none is."""
    ka, kb, valid, factors = _grid_factors(
        points_mm, leg_length_mm, duration_s, ka, kb, constraints.motion_limits
    )
    if factors is not None and np.isfinite(factors.j_max).all():
        order = np.argsort(factors.j_max, kind="stable")[:_CANDIDATES]
        values = {"j_max": factors.j_max[order], **factors.constraint_factors(order)}
        feasible = constraints.feasible({"valid": np.ones(order.size, bool), **values})
        if feasible.any():
            best = np.flatnonzero(valid)[order[int(np.argmax(feasible))]]
            return float(ka[best]), float(kb[best])
    table = _factor_table(ka, kb, valid, factors, constraints.motion_limits)
    best = grid_optimum(table, constraints)  # none feasible among the candidates
    return float(best["ka"]), float(best["kb"])


def _time_symmetric(points_mm: np.ndarray) -> bool:
    """True when A1…A7 read backwards are A1…A7 mirrored in Y (A7 = A1, A6 = A2, A5 = A3 with
    −Y, as the feature points are). The knots and via times are symmetric about τ = 1/2, so the
    spline then satisfies X(1 − τ) = X(τ), Y(1 − τ) = −Y(τ), Z(1 − τ) = Z(τ), and every factor
    takes its extremes on the first half already."""
    points = np.asarray(points_mm, dtype=float)
    scale = max(float(np.abs(points).max()), 1.0)
    mirrored = points[::-1] * np.array([1.0, -1.0, 1.0])
    return bool(np.allclose(mirrored, points, rtol=0.0, atol=1e-12 * scale))


def grid_optimum(table: GridTable, constraints: Constraints) -> dict[str, Any]:
    """The feasible row of smallest j_max ({column: its value there}); InputError naming the
    binding constraint if none."""
    feasible = constraints.feasible(table)
    if not feasible.any():
        raise InputError(_infeasible_message(table, constraints))
    j_max = np.where(feasible, np.asarray(table["j_max"], dtype=float), np.inf)
    return _row(table, int(np.argmin(j_max)))


def _row(table: GridTable, index: int) -> dict[str, Any]:
    """Row ``index`` of a table as {column: numpy scalar}."""
    return {name: np.asarray(table[name])[index] for name in table}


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
            best = int(np.argmin(np.where(feasible, table["j_max"], np.inf)))
            best_ka, best_kb = float(table["ka"][best]), float(table["kb"][best])
        span = fine
    return best_ka, best_kb


def _infeasible_message(table: GridTable, constraints: Constraints) -> str:
    valid = np.asarray(table["valid"], dtype=bool)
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
    values = np.asarray(table[column], dtype=float)[where]
    best = values.max() if side == "lower" else values.min()
    return (
        f"no (ka, kb) satisfies the constraints; the binding one is {label} "
        f"(bound {bound:.6g}): the best any valid (ka, kb) reaches {qualifier} is {best:.6g}; "
        f"relax {setting}"
    ).replace("  ", " ")
