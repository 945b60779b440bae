"""Throughput of the cable schedule: vectorised (waistmodel.cables) against a per-sample loop.

A 56 s plan at 1 kHz (56 001 samples) on the default robot. The loop applies the same formulas
(inverse kinematics, rates, accelerations, tension distribution over the wrench box, drum angles,
encoder counts) one sample at a time; it runs on a slice of the samples and its throughput is
scaled from there. Prints both throughputs, the ratio (target >= 20x) and the largest difference
between the two results, then the whole stage (with validation and CSV writing) end to end.

Run: .venv/bin/python benchmarks/bench_cables.py
"""

from __future__ import annotations

import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.interpolate import BSpline

from waistmodel.cables.robot import load_robot
from waistmodel.cables.schedule import compute_schedule, sample_plan
from waistmodel.cables.stage import run_cables
from waistmodel.settings import stage_settings

ROOT = Path(__file__).resolve().parents[1]
DURATION_S = 56.0
RATE_HZ = 1000.0
LOOP_SAMPLES = 3000


def plan_spline(duration_s: float) -> BSpline:
    """A smooth quintic B-spline of 13 coefficients: a waist loop from A1 back to A1."""
    angle = 2.0 * np.pi * np.arange(13) / 12.0
    coefficients = np.column_stack(
        [78.0 * np.sin(angle), 51.25 * (1.0 - np.cos(angle)), -5.0 * np.sin(angle / 2) ** 2]
    )
    knots = duration_s * np.concatenate([np.zeros(6), np.arange(1, 8) / 8.0, np.ones(6)])
    return BSpline(knots, coefficients, 5)


def schedule_loop(robot, t_s, position, velocity, acceleration) -> np.ndarray:
    """The same formulas, one sample at a time: rows of l, dl, f, theta, enc, ddl."""
    a, b = robot.frame_points_mm, robot.platform_points_mm
    centre = robot.wrench_box.mean(axis=1)
    corners = robot.wrench_corners
    home = robot.home_lengths_mm
    per_turn = math.hypot(2 * math.pi * robot.drum_radius_mm, robot.groove_pitch_mm)
    f_min, f_max = robot.tension_min_N, robot.tension_max_N
    rows = []
    for k in range(len(t_s)):
        p = np.array([-position[k, 0], -position[k, 1], 0.0])
        v = np.array([-velocity[k, 0], -velocity[k, 1], 0.0])
        acc = np.array([-acceleration[k, 0], -acceleration[k, 1], 0.0])
        yaw = 0.0
        rot = np.array(
            [[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]]
        )
        rb = b @ rot.T
        d = a - (p + rb)
        length = np.linalg.norm(d, axis=1)
        u = d / length[:, None]
        structure = np.vstack([u[:, 0], u[:, 1], rb[:, 0] * u[:, 1] - rb[:, 1] * u[:, 0]])
        rate = -structure.T @ v
        d_dot = np.tile(-v, (4, 1))
        d_ddot = np.tile(-acc, (4, 1))
        accel = ((d_dot**2).sum(axis=1) - rate**2) / length + (u * d_ddot).sum(axis=1)
        wrench = np.array(
            [robot.moving_mass_kg * acc[0] * 1e-3, robot.moving_mass_kg * acc[1] * 1e-3, 0.0]
        )
        wrench -= centre
        pinv = np.linalg.pinv(structure)
        h = np.linalg.svd(structure)[2][-1]
        h = -h if h.sum() < 0 else h
        lam_lo, lam_hi = -np.inf, np.inf
        for corner in corners:
            fp = pinv @ (wrench + centre - corner)
            for j in range(4):
                lo, hi = (f_min - fp[j]) / h[j], (f_max - fp[j]) / h[j]
                if h[j] < 0:
                    lo, hi = hi, lo
                lam_lo, lam_hi = max(lam_lo, lo), min(lam_hi, hi)
        tension = pinv @ wrench + 0.5 * (lam_lo + lam_hi) * h
        theta = 2 * math.pi * (length - home) / per_turn
        counts = np.rint(robot.gear_ratio * theta / (2 * math.pi) * robot.encoder_counts_per_rev)
        rows.append(np.concatenate([length, rate, tension, theta, counts, accel]))
    return np.array(rows)


def best_of(repeats: int, func) -> tuple[float, object]:
    best, result = math.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        result = func()
        best = min(best, time.perf_counter() - start)
    return best, result


def main() -> None:
    robot = load_robot(ROOT / "config" / "robot.yaml")
    spline = plan_spline(DURATION_S)
    plan = {
        "subject": "bench",
        "duration_s": DURATION_S,
        "spline": {"degree": 5, "knots_s": spline.t.tolist(), "coefficients_mm": spline.c.tolist()},
    }
    samples = sample_plan(plan, RATE_HZ)
    n = samples[0].size

    vector_s, schedule = best_of(3, lambda: compute_schedule(robot, *samples))
    part = [s[:LOOP_SAMPLES] for s in samples]
    loop_s, loop_rows = best_of(1, lambda: schedule_loop(robot, *part))
    prefixes = (
        ("l", "_mm"),
        ("dl", "_mm_s"),
        ("f", "_N"),
        ("theta", "_rad"),
        ("enc", ""),
        ("ddl", "_mm_s2"),
    )
    columns = [f"{prefix}{i}{suffix}" for prefix, suffix in prefixes for i in range(1, 5)]
    vector_rows = schedule.table[columns].to_numpy()[:LOOP_SAMPLES]
    difference = np.abs(vector_rows - loop_rows).max()

    vector_rate = n / vector_s
    loop_rate = LOOP_SAMPLES / loop_s
    print(f"plan: {DURATION_S:g} s at {RATE_HZ:g} Hz = {n} samples")
    print(f"vectorised schedule: {vector_s * 1e3:.1f} ms, {vector_rate:,.0f} samples/s")
    print(
        f"per-sample loop:     {loop_s * 1e3:.1f} ms for {LOOP_SAMPLES} samples, "
        f"{loop_rate:,.0f} samples/s (full plan ~{n / loop_rate:.1f} s)"
    )
    print(f"speed-up: {vector_rate / loop_rate:.0f}x (target >= 20x)")
    print(f"largest difference loop vs vectorised: {difference:.2e}")

    with tempfile.TemporaryDirectory() as folder:
        plan_dir = Path(folder) / "plan"
        plan_dir.mkdir()
        (plan_dir / "plan.json").write_text(json.dumps(plan), encoding="utf-8")
        settings = stage_settings("cables", {"control_rate_hz": RATE_HZ})
        stage_s, _ = best_of(
            1,
            lambda: run_cables(
                plan_dir, ROOT / "config" / "robot.yaml", Path(folder) / "cables.csv", settings
            ),
        )
        size_mb = (Path(folder) / "cables.csv").stat().st_size / 1e6
    print(
        f"whole stage (sample, schedule, validate, FK check, write {size_mb:.1f} MB CSV): "
        f"{stage_s:.2f} s"
    )


if __name__ == "__main__":
    main()
