"""The cable schedule at the corners of the amplitude box, and the robust verdict.

The plan stage gives the optimum at the four corners of the 95 % intervals of a'x and a'y; here
each corner's schedule is computed and checked against every limit like the mean's, without
stopping at a violation. ``robust_verdict`` passes only when the mean and all four corners pass,
and names the worst corner and its smallest margin. The schedule written stays the mean's.
"""

from __future__ import annotations

import math
from typing import Any

from waistmodel.cables.limits import check_schedule, limits_hold
from waistmodel.cables.robot import Robot
from waistmodel.cables.schedule import compute_schedule, sample_plan
from waistmodel.errors import InputError

__all__ = ["corner_schedules", "robust_verdict", "smallest_margin"]


def _scale(key: str, item: dict[str, Any]) -> float:
    """The size of a limit, to compare margins of different units: the allowed range or bound."""
    if key in ("cable_length_mm", "tension_N"):
        return float(item["max"] - item["min"])
    return float(abs(item["limit"]))


def smallest_margin(limits: dict[str, Any]) -> tuple[str | None, float]:
    """The limit closest to being broken, as a fraction of its size (range or bound), and its
    margin in its own unit. A margin that is not a number (NaN) ranks as the worst; a record
    with no margin at all gives ``(None, nan)``."""
    margins = {
        key: item["margin"]
        for key, item in limits.items()
        if isinstance(item, dict) and item.get("margin") is not None and key != "tension_policy"
    }
    if not margins:
        return None, math.nan

    def rank(key: str) -> float:
        relative = margins[key] / max(_scale(key, limits[key]), 1e-12)
        return relative if relative == relative else -math.inf  # NaN: the worst

    key = min(margins, key=rank)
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
        verdict = "pass" if violation is None and limits_hold(limits) else "fail"
        out.append({**entry, "verdict": verdict, "reason": violation, "limits": limits})
    return out


def robust_verdict(limits: dict[str, Any], corners: list[dict[str, Any]]) -> dict[str, Any]:
    """``pass`` only when the mean's ``limits`` and every corner pass, failing closed: a corner
    passes only with verdict ``pass`` and a limits record whose every margin is a number ``>= 0``
    (:func:`~waistmodel.cables.limits.limits_hold`), and so must the mean's record. The worst
    corner (a failing one first, else the smallest margin) with its smallest margin."""
    if not corners:
        return {"verdict": None, "reason": "no corners: the model has no intervals"}
    worst, worst_key = None, (2, 0.0)
    failed = []
    for corner in corners:
        passed = (
            corner.get("verdict") == "pass"
            and isinstance(corner.get("limits"), dict)
            and limits_hold(corner["limits"])
        )
        if not passed:
            failed.append(corner)
        if corner.get("limits") is None:
            key, margin, rank = None, None, (0, 0.0)
        else:
            key, margin = smallest_margin(corner["limits"])
            rank = (2 if passed else 1, margin if margin == margin else -math.inf)
        if worst is None or rank < worst_key:
            worst, worst_key = {**corner, "limit": key, "margin": margin}, rank
    mean_key, mean_margin = smallest_margin(limits)
    mean_held = limits_hold(limits)
    reason = None
    if failed:
        reason = worst["reason"] or (
            f"corner a'x {worst['ax_mm']:.2f} mm, a'y {worst['ay_mm']:.2f} mm: a limit that "
            "cannot be verified (a margin that is not a number)"
        )
    elif not mean_held:
        reason = "the mean's limits cannot be verified (a margin that is not a number)"
    return {
        "verdict": "fail" if failed or not mean_held else "pass",
        "reason": reason,
        "worst_corner": {"ax_mm": worst["ax_mm"], "ay_mm": worst["ay_mm"]},
        "worst_limit": worst["limit"],
        "worst_margin": worst["margin"],
        "mean_limit": mean_key,
        "mean_margin": mean_margin,
        "corners_failed": len(failed),
    }
