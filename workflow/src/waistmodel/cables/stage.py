"""The cables stage (``waistmodel cables``): PLAN_DIR/plan.json and the robot file -> the cable
schedule CSV and its JSON summary, written all or nothing once every limit is met.

The only module of :mod:`waistmodel.cables` that knows paths, provenance and the command line's
text; the computations are in :mod:`~waistmodel.cables.robot`, :mod:`~waistmodel.cables.kinematics`,
:mod:`~waistmodel.cables.tensions` and :mod:`~waistmodel.cables.schedule`.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from waistmodel.cables.corners import corner_schedules, robust_verdict
from waistmodel.cables.kinematics import N_CABLES, forward_kinematics, home_lengths
from waistmodel.cables.limits import check_schedule, limits_hold
from waistmodel.cables.robot import Robot
from waistmodel.cables.robotfile import load_robot
from waistmodel.cables.schedule import compute_schedule, sample_plan
from waistmodel.cables.tensions import home_paid_out
from waistmodel.errors import InputError
from waistmodel.outputs import OutputSet, file_name, read_json
from waistmodel.provenance import provenance
from waistmodel.settings import check_setting

__all__ = ["run_cables"]

_TENSION_POLICY = (
    "closed form closest to the mid tension (Pott): f = f_m + pinv(A) (w - A f_m), "
    "f_m = (f_min + f_max) / 2; every corner of the external wrench box checked within bounds; "
    "nominal tensions for the box centre"
)


def run_cables(
    plan_dir: str | os.PathLike,
    robot_path: str | os.PathLike,
    out_path: str | os.PathLike,
    settings: dict,
) -> dict:
    """The cables stage: PLAN_DIR/plan.json + robot file -> cable schedule CSV and JSON summary.

    Everything is computed and checked against the robot's limits first; only a schedule that
    passes is written (``out_path`` and ``<stem>.json`` beside it, all or nothing).
    """

    out_path = Path(out_path)
    if out_path.suffix.lower() != ".csv":
        raise InputError(f"--out {out_path}: the cable schedule is a .csv file; give FILE.csv")
    rate_hz = check_setting("cables", "control_rate_hz", settings.get("control_rate_hz"))
    robot = load_robot(robot_path)
    ratio = robot.control_rate_hz / rate_hz
    whole = math.isfinite(ratio) and round(ratio) >= 1 and abs(ratio - round(ratio)) <= 1e-9 * ratio
    if not whole:
        raise InputError(
            f"cables.control_rate_hz {rate_hz:g} Hz does not divide the robot's control_rate_hz "
            f"{robot.control_rate_hz:g} Hz ({robot.source}) a whole number of times; "
            f"use e.g. {robot.control_rate_hz:g} Hz"
        )
    plan_path = Path(plan_dir) / file_name("plan")
    plan = read_json(plan_path)
    t_s, position, velocity, acceleration = sample_plan(plan, float(rate_hz), str(plan_path))
    schedule = compute_schedule(robot, t_s, position, velocity, acceleration)
    limits = check_schedule(robot, schedule, source=str(plan_path))  # raises unless every limit
    if not limits_hold(limits):  # holds; a record that does not show it is never a pass
        raise InputError(f"{plan_path}: the cable limits cannot be verified; nothing written")
    corners = corner_schedules(robot, plan, float(rate_hz), str(plan_path))
    robust = robust_verdict(limits, corners)

    fk_pose, _ = forward_kinematics(robot, schedule.lengths_mm)
    fk_error = np.hypot(*(fk_pose[:, :2] - schedule.platform_mm).T)
    warnings = []
    if robot.geometry_status == "assumed":
        warnings.append(
            f"computed on the ASSUMED default geometry of {robot.source}; replace it with the "
            "real robot's measured geometry before driving the robot"
        )
    summary_name = out_path.with_suffix(".json").name  # beside the schedule: cables.json
    summary = {
        "subject": plan.get("subject"),
        "verdict": "pass",
        "robust_verdict": robust,
        "warnings": warnings,
        "geometry_status": robot.geometry_status,
        "rate_hz": float(rate_hz),
        "n_samples": int(t_s.size),
        "duration_s": float(plan["duration_s"]),
        "home_lengths_mm": home_lengths(robot),
        "cable_model": _cable_model(robot, schedule.columns),
        "limits": limits,
        "corners": corners,
        "platform_z_mm": {
            "actuated": False,
            "plan_z_min": float(position[:, 2].min()),
            "plan_z_max": float(position[:, 2].max()),
        },
        "tension_policy": _TENSION_POLICY,
        "forward_kinematics_max_error_mm": float(fk_error.max()),
        "outputs": {"schedule": out_path.name, "summary": summary_name},
        "provenance": provenance(
            inputs={"plan": plan_path, "robot": robot_path}, settings=dict(settings)
        ),
    }
    with OutputSet(out_path.parent) as files:
        files.csv(out_path.name, schedule.columns, decimals=6)
        files.json(summary_name, summary)

    text = _summary_text(robot, summary, out_path)
    return {
        **summary,
        "files_in": {"plan": plan_path, "robot": robot_path},
        "files_out": {"cables": out_path, "cables_summary": out_path.parent / summary_name},
        "text": text,
    }


def _summary_text(robot: Robot, summary: dict, out_path: Path) -> str:
    """What ``waistmodel cables`` prints: the limits reached against the robot's, the verdicts."""
    limits, robust = summary["limits"], summary["robust_verdict"]
    tens, gap = limits["tension_N"], limits["cable_clearance_mm"]
    gap_limit = "not enforced" if gap["limit"] is None else f"limit {gap['limit']:g}"
    text = (
        f"cables: {summary['n_samples']} samples at {summary['rate_hz']:g} Hz over "
        f"{summary['duration_s']:g} s -> {out_path}\n"
        f"  lengths {limits['cable_length_mm']['observed_min']:.1f}–"
        f"{limits['cable_length_mm']['observed_max']:.1f} mm (limit {robot.cable_length_min_mm:g}–"
        f"{robot.cable_length_max_mm:g}); speed ≤ {limits['cable_speed_mm_s']['observed_max']:.2f} "
        f"mm/s (limit {robot.max_cable_speed_mm_s:g}); acceleration ≤ "
        f"{limits['cable_accel_mm_s2']['observed_max']:.2f} mm/s² (limit "
        f"{robot.max_cable_accel_mm_s2:g})\n"
        f"  tensions {tens['nominal_min']:.1f}–{tens['nominal_max']:.1f} N, worst case "
        f"{tens['worst_case_min']:.1f}–{tens['worst_case_max']:.1f} N (limit "
        f"{robot.tension_min_N:g}–{robot.tension_max_N:g})\n"
        f"  clearance ≥ {gap['observed_min']:.1f} mm (cables {gap['pair'][0]} and "
        f"{gap['pair'][1]} at t = {gap['t_s']:.3f} s; {gap_limit}); verdict: {summary['verdict']}"
        + (
            f"; robust verdict over the amplitude box: {robust['verdict']} (worst corner a'x "
            f"{robust['worst_corner']['ax_mm']:.2f}, a'y {robust['worst_corner']['ay_mm']:.2f} mm)"
            if robust["verdict"]
            else ""
        )
    )
    if summary["warnings"]:
        text += "\n  warning: " + "\n  warning: ".join(summary["warnings"])
    return text


def _cable_model(robot, columns: dict[str, np.ndarray]) -> dict:
    """The cable model the schedule used: guide pulleys, stretch, diameter."""
    lengths = np.column_stack([columns[f"l{i + 1}_mm"] for i in range(N_CABLES)])
    paid_out = np.column_stack([columns[f"lc{i + 1}_mm"] for i in range(N_CABLES)])
    return {
        "pulley_radius_mm": robot.pulley_radius_mm,
        "pulley_entry_deg": np.degrees(robot.pulley_entry_rad) if robot.pulley_radius_mm else None,
        "pulley_wrap": (
            ["ccw" if s > 0 else "cw" for s in robot.pulley_sense]
            if robot.pulley_radius_mm
            else None
        ),
        "cable_axial_stiffness_N": robot.cable_axial_stiffness_N,
        "cable_diameter_mm": robot.cable_diameter_mm,
        "home_paid_out_mm": home_paid_out(robot),
        "stretch_max_mm": float((lengths - paid_out).max()),
    }
