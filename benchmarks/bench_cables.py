"""Throughput of the cable schedule: vectorised (waistmodel.cables) against a per-sample loop.

A 56 s plan at 1 kHz (56 001 samples) on the default robot with 20 mm guide pulleys and
stretching cables (EA 2e5 N). The loop applies the same formulas (pulley tangents and wraps,
lengths, rates, accelerations, the tensions closest to the mid tension with every corner of the
external wrench box checked, paid-out lengths, drum angles, encoder counts, the clearance of the
six cable pairs) one sample at a time; it runs on a slice of the samples and its throughput is
scaled from there. Prints both throughputs, the ratio (target >= 20x) and the largest difference
between the two results, then the whole stage (with validation and CSV writing) end to end.

Run: .venv/bin/python benchmarks/bench_cables.py
"""

from __future__ import annotations

import itertools
import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml
from scipy.interpolate import BSpline

from waistmodel.cables.robotfile import robot_from_dict
from waistmodel.cables.schedule import compute_schedule, sample_plan
from waistmodel.cables.stage import run_cables
from waistmodel.cables.tensions import home_paid_out
from waistmodel.settings import stage_settings

ROOT = Path(__file__).resolve().parents[1]
DURATION_S = 56.0
RATE_HZ = 1000.0
LOOP_SAMPLES = 3000
PULLEYS = {"pulley_radius_mm": 20.0, "cable_axial_stiffness_N": 2e5}


def plan_spline(duration_s: float) -> BSpline:
    """A smooth quintic B-spline of 13 coefficients: a waist loop from A1 back to A1."""
    angle = 2.0 * np.pi * np.arange(13) / 12.0
    coefficients = np.column_stack(
        [78.0 * np.sin(angle), 51.25 * (1.0 - np.cos(angle)), -5.0 * np.sin(angle / 2) ** 2]
    )
    knots = duration_s * np.concatenate([np.zeros(6), np.arange(1, 8) / 8.0, np.ones(6)])
    return BSpline(knots, coefficients, 5)


def segment_distance(p1, q1, p2, q2) -> float:
    """Closest distance of two segments (Ericson §5.1.9), one pair at a time."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f = d1 @ d1, d2 @ d2, d2 @ r
    c, b = d1 @ r, d1 @ d2
    denom = a * e - b * b
    s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > 1e-12 * a * e else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t, s = 0.0, min(max(-c / a, 0.0), 1.0)
    elif t > 1.0:
        t, s = 1.0, min(max((b - c) / a, 0.0), 1.0)
    return float(np.linalg.norm(p1 + s * d1 - p2 - t * d2))


def schedule_loop(robot, t_s, position, velocity, acceleration) -> np.ndarray:
    """The same formulas, one sample at a time: rows of l, lc, dl, f, theta, enc, ddl, clearance."""
    a, b = robot.frame_points_mm, robot.platform_points_mm
    radius, sense, entry = robot.pulley_radius_mm, robot.pulley_sense, robot.pulley_entry_rad
    stiffness = robot.cable_axial_stiffness_N
    centre = robot.wrench_box.mean(axis=1)
    corners = robot.wrench_corners
    home = home_paid_out(robot)
    per_turn = math.hypot(2 * math.pi * robot.drum_radius_mm, robot.groove_pitch_mm)
    f_min, f_max = robot.tension_min_N, robot.tension_max_N
    f_mid = np.full(4, 0.5 * (f_min + f_max))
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
        attach = p + rb
        leave = np.empty((4, 3))
        wrap = np.empty(4)
        for i in range(4):
            q = attach[i, :2] - a[i, :2]
            reach = math.hypot(q[0], q[1])
            theta = math.atan2(q[1], q[0]) - sense[i] * math.acos(radius / reach)
            leave[i] = [
                a[i, 0] + radius * math.cos(theta),
                a[i, 1] + radius * math.sin(theta),
                a[i, 2],
            ]
            wrap[i] = (sense[i] * (theta - entry[i])) % (2 * math.pi)
        d = leave - attach
        free = np.linalg.norm(d, axis=1)
        length = radius * wrap + free
        u = d / free[:, None]
        structure = np.vstack([u[:, 0], u[:, 1], rb[:, 0] * u[:, 1] - rb[:, 1] * u[:, 0]])
        rate = -structure.T @ v
        d_dot = np.tile(-v, (4, 1))
        d_ddot = np.tile(-acc, (4, 1))
        accel = ((d_dot**2).sum(axis=1) - rate**2) / free + (u * d_ddot).sum(axis=1)
        wrench = np.array(
            [robot.moving_mass_kg * acc[0] * 1e-3, robot.moving_mass_kg * acc[1] * 1e-3, 0.0]
        )
        pinv = np.linalg.pinv(structure)
        tension = f_mid + pinv @ (wrench - centre - structure @ f_mid)
        for corner in corners:
            f_c = f_mid + pinv @ (wrench - corner - structure @ f_mid)
            if f_c.min() < f_min or f_c.max() > f_max:
                raise RuntimeError(f"corner {corner} infeasible at t = {t_s[k]:.3f} s")
        paid_out = length / (1 + tension / stiffness)
        theta = 2 * math.pi * (paid_out - home) / per_turn
        counts = np.rint(robot.gear_ratio * theta / (2 * math.pi) * robot.encoder_counts_per_rev)
        gap = min(
            segment_distance(leave[i], attach[i], leave[j], attach[j])
            for i, j in itertools.combinations(range(4), 2)
        ) - (robot.cable_diameter_mm or 0.0)
        rows.append(np.concatenate([length, paid_out, rate, tension, theta, counts, accel, [gap]]))
    return np.array(rows)


def best_of(repeats: int, func) -> tuple[float, object]:
    best, result = math.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        result = func()
        best = min(best, time.perf_counter() - start)
    return best, result


def main() -> None:
    data = yaml.safe_load((ROOT / "config" / "robot.yaml").read_text(encoding="utf-8"))
    data.update(PULLEYS)
    robot = robot_from_dict(data, source="robot.yaml + pulleys")
    spline = plan_spline(DURATION_S)
    plan = {
        "subject": "bench",
        "duration_s": DURATION_S,
        "spline": {"degree": 5, "knots_s": spline.t.tolist(), "coefficients_mm": spline.c.tolist()},
    }
    samples = sample_plan(plan, RATE_HZ)
    n = samples[0].size

    def schedule_with_table():  # the table (drum angles, encoder counts) is built when asked
        schedule = compute_schedule(robot, *samples)
        schedule.table  # noqa: B018
        return schedule

    vector_s, schedule = best_of(3, schedule_with_table)
    part = [s[:LOOP_SAMPLES] for s in samples]
    loop_s, loop_rows = best_of(1, lambda: schedule_loop(robot, *part))
    prefixes = (
        ("l", "_mm"),
        ("lc", "_mm"),
        ("dl", "_mm_s"),
        ("f", "_N"),
        ("theta", "_rad"),
        ("enc", ""),
        ("ddl", "_mm_s2"),
    )
    columns = [f"{prefix}{i}{suffix}" for prefix, suffix in prefixes for i in range(1, 5)]
    vector_rows = np.column_stack(
        [schedule.table[columns].to_numpy(), schedule.clearance_mm.min(axis=1)]
    )[:LOOP_SAMPLES]
    difference = np.abs(vector_rows - loop_rows).max()

    vector_rate = n / vector_s
    loop_rate = LOOP_SAMPLES / loop_s
    print(
        f"plan: {DURATION_S:g} s at {RATE_HZ:g} Hz = {n} samples; pulleys r = "
        f"{robot.pulley_radius_mm:g} mm, EA = {robot.cable_axial_stiffness_N:g} N, 8 wrench corners"
    )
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
        robot_path = Path(folder) / "robot.yaml"
        robot_path.write_text(yaml.safe_dump(data), encoding="utf-8")
        settings = stage_settings("cables", {"control_rate_hz": RATE_HZ})
        stage_s, _ = best_of(
            1,
            lambda: run_cables(plan_dir, robot_path, Path(folder) / "cables.csv", settings),
        )
        size_mb = (Path(folder) / "cables.csv").stat().st_size / 1e6
    print(
        f"whole stage (sample, schedule, validate, FK check, write {size_mb:.1f} MB CSV): "
        f"{stage_s:.2f} s"
    )


if __name__ == "__main__":
    main()
