"""The cable schedule at the corners of the amplitude box, and the robust verdict.

The plan stage gives the optimum at the four corners of the 95 % intervals of a'x and a'y; here
each corner's schedule is computed and checked against every limit like the mean's, without
stopping at a violation. ``robust_verdict`` passes only when the mean and all four corners pass,
and names the worst corner and its smallest margin. The schedule written stays the mean's.
"""

from __future__ import annotations

from typing import Any

from waistmodel.cables.robot import Robot
from waistmodel.cables.schedule import check_schedule, compute_schedule, sample_plan
from waistmodel.errors import InputError

__all__ = ["corner_schedules", "robust_verdict", "smallest_margin"]


def _scale(key: str, item: dict[str, Any]) -> float:
    """The size of a limit, to compare margins of different units: the allowed range or bound."""
    if key in ("cable_length_mm", "tension_N"):
        return float(item["max"] - item["min"])
    return float(abs(item["limit"]))


def smallest_margin(limits: dict[str, Any]) -> tuple[str, float]:
    """The limit closest to being broken, as a fraction of its size (range or bound), and its
    margin in its own unit."""
    margins = {
        key: item["margin"]
        for key, item in limits.items()
        if isinstance(item, dict) and item.get("margin") is not None and key != "tension_policy"
    }
    key = min(margins, key=lambda k: margins[k] / max(_scale(k, limits[k]), 1e-12))
    return key, float(margins[key])


def corner_schedules(
    robot: Robot, plan: dict[str, Any], rate_hz: float, source: str
) -> list[dict[str, Any]]:
    """Each corner of ``plan["corners"]``: ``{ax_mm, ay_mm, verdict, reason, limits}``."""
    out = []
    for corner in plan.get("corners") or []:
        entry: dict[str, Any] = {"ax_mm": corner["ax_mm"], "ay_mm": corner["ay_mm"]}
        if not corner.get("feasible"):
            out.append({**entry, "verdict": "fail", "reason": corner.get("reason"), "limits": None})
            continue
        where = f"{source} corner a'x {corner['ax_mm']:.2f} mm, a'y {corner['ay_mm']:.2f} mm"
        try:
            sampled = sample_plan(
                {"spline": corner["spline"], "duration_s": plan["duration_s"]}, rate_hz, where
            )
            schedule = compute_schedule(robot, *sampled)
            limits = check_schedule(robot, schedule, source=where, strict=False)
        except InputError as exc:
            out.append({**entry, "verdict": "fail", "reason": str(exc), "limits": None})
            continue
        violation = limits.pop("violation")
        verdict = "pass" if violation is None else "fail"
        out.append({**entry, "verdict": verdict, "reason": violation, "limits": limits})
    return out


def robust_verdict(limits: dict[str, Any], corners: list[dict[str, Any]]) -> dict[str, Any]:
    """``pass`` only when the mean (whose ``limits`` passed) and every corner pass; the worst
    corner (a failing one first, else the smallest margin) with its smallest margin."""
    if not corners:
        return {"verdict": None, "reason": "no corners: the model has no intervals"}
    worst, worst_key = None, (2, 0.0)
    for corner in corners:
        if corner["limits"] is None:
            key, margin, rank = None, None, (0, 0.0)
        else:
            key, margin = smallest_margin(corner["limits"])
            rank = (1 if corner["verdict"] == "fail" else 2, margin)
        if rank < worst_key or worst is None:
            worst, worst_key = {**corner, "limit": key, "margin": margin}, rank
    failed = [c for c in corners if c["verdict"] != "pass"]
    mean_key, mean_margin = smallest_margin(limits)
    return {
        "verdict": "fail" if failed else "pass",
        "reason": worst["reason"] if failed else None,
        "worst_corner": {"ax_mm": worst["ax_mm"], "ay_mm": worst["ay_mm"]},
        "worst_limit": worst["limit"],
        "worst_margin": worst["margin"],
        "mean_limit": mean_key,
        "mean_margin": mean_margin,
        "corners_failed": len(failed),
    }
