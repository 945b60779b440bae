"""Benchmark of the plan stage's factor grid (the paper's §3.3 case, step 0.01, 10 100 points).

Two ways to the same surfaces, in one run:
- the package's vectorised grid (waistmodel.plan.optimize.factor_grid): every spline at once in the
  truncated-power basis, exact j_max per knot span, α_max and h range from span samples polished
  by Newton steps. The part that depends on (ka, kb) only is built on the first call and reused
  by the next ones (as for the plan stage's four corners): both times are printed;
- a straightforward loop: per grid point, scipy's make_interp_spline with the end conditions,
  sampled at 2001 points.
Prints both wall times, their ratio, and whether both find the same constrained optimum.

    .venv/bin/python benchmarks/bench_plan.py
"""

from __future__ import annotations

import time

import numpy as np
import pandas as pd
from scipy.interpolate import make_interp_spline

from waistmodel.plan.bspline import knot_vector, knots_valid, via_times
from waistmodel.plan.evaluate import hip_ankle_distance, tilt_angle
from waistmodel.plan.optimize import Constraints, factor_grid, grid_axes, grid_optimum
from waistmodel.waistpath import ReferencePath

AX_MM, AY_MM, LEG_MM, DURATION_S = 78.0, 102.5, 1100.0, 40.0
SAMPLES = 2001
REPEATS = 7
REST = [(1, np.zeros(3)), (2, np.zeros(3)), (3, np.zeros(3))]


def loop_grid(points: np.ndarray, ka: np.ndarray, kb: np.ndarray) -> pd.DataFrame:
    """The straightforward way: build and sample each grid point's spline with scipy."""
    t = np.linspace(0.0, DURATION_S, SAMPLES)
    rows = []
    for a, b in zip(ka, kb, strict=True):
        if not knots_valid(a, b):
            rows.append((a, b, False, np.nan, np.nan, np.nan, np.nan))
            continue
        spline = make_interp_spline(
            DURATION_S * via_times(b),
            points,
            k=5,
            t=DURATION_S * knot_vector(a, b),
            bc_type=(REST, REST),
        )
        position = spline(t)
        j_max = np.linalg.norm(spline(t, 3), axis=1).max()
        h = hip_ankle_distance(position, LEG_MM)
        rows.append((a, b, True, j_max, tilt_angle(position, LEG_MM).max(), h.min(), h.max()))
    columns = ["ka", "kb", "valid", "j_max", "alpha_max", "h_min", "h_max"]
    return pd.DataFrame(rows, columns=columns)


def main() -> None:
    points = ReferencePath(AX_MM, AY_MM, LEG_MM, DURATION_S).feature_points
    ka_axis, kb_axis = grid_axes(0.01)
    ka, kb = (g.ravel() for g in np.meshgrid(ka_axis, kb_axis, indexing="ij"))
    constraints = Constraints(850.0, 1250.0, np.pi / 8)

    fast_times = []
    for _ in range(REPEATS + 1):
        start = time.perf_counter()
        fast = factor_grid(points, LEG_MM, DURATION_S, ka, kb)
        fast_times.append(time.perf_counter() - start)
    first_s, fast_times = fast_times[0], fast_times[1:]
    fast_s = float(np.median(fast_times))

    start = time.perf_counter()
    slow = loop_grid(points, ka, kb)
    slow_s = time.perf_counter() - start

    best_fast = grid_optimum(fast, constraints)
    best_slow = grid_optimum(slow, constraints)
    valid = fast["valid"]
    agree = np.abs(fast["j_max"][valid] / slow["j_max"][valid] - 1.0).max()
    same_point = (best_fast["ka"], best_fast["kb"]) == (best_slow["ka"], best_slow["kb"])
    j_rel = abs(best_fast["j_max"] / best_slow["j_max"] - 1.0)

    print(f"grid: {valid.size} (ka, kb) points, {int((~valid).sum())} invalid knot orders skipped")
    print(
        f"vectorised grid (exact j_max, alpha_max, h range): first run {first_s:.3f} s "
        f"(builds the (ka, kb) part); then median of {REPEATS} runs reusing it "
        f"{fast_s:.3f} s (min {min(fast_times):.3f} s, max {max(fast_times):.3f} s)"
    )
    print(
        f"scipy loop ({SAMPLES} samples per spline): {slow_s:.3f} s "
        f"({1e3 * slow_s / valid.sum():.3f} ms per point)"
    )
    print(f"ratio loop / vectorised: {slow_s / fast_s:.1f}x (target >= 30x; grid target < 0.5 s)")
    print(
        f"optimum vectorised: ka = {best_fast['ka']:.2f}, kb = {best_fast['kb']:.2f}, "
        f"j_max = {best_fast['j_max']:.6f} mm/s^3"
    )
    print(
        f"optimum scipy loop: ka = {best_slow['ka']:.2f}, kb = {best_slow['kb']:.2f}, "
        f"j_max = {best_slow['j_max']:.6f} mm/s^3"
    )
    print(
        f"same optimum: {same_point}; j_max relative difference {j_rel:.2e} (target <= 1e-4); "
        f"largest over the grid {agree:.2e}"
    )


if __name__ == "__main__":
    main()
