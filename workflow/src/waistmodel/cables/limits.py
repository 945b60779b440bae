"""A cable schedule against every limit of the robot (docs: Robot): cable lengths, speeds and
accelerations, tensions (nominal and at every corner of the external wrench box), the clearance
between cables and the wrap on the guide pulleys; the limits record with each margin
(:func:`check_schedule`) and whether a record holds (:func:`limits_hold`).

Every check fails closed: a comparison with NaN is false, and each is written so that false
means refused (a NaN sample or a NaN limit is a violation, never a pass).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from waistmodel.cables.clearance import PAIRS
from waistmodel.cables.robot import Robot
from waistmodel.cables.schedule import Schedule
from waistmodel.errors import InputError

__all__ = ["LIMIT_KEYS", "check_schedule", "limits_hold"]


_Found = tuple[int, int, str, int, str]
"""A violated limit: (first sample, the check's order, what, samples affected, what to do)."""

LIMIT_KEYS = (
    "cable_length_mm",
    "cable_speed_mm_s",
    "cable_accel_mm_s2",
    "tension_N",
    "cable_clearance_mm",
)
"""The limits record of :func:`check_schedule`: every one must be there, each with its margin."""


def _first_violation(t_s: np.ndarray, excess: np.ndarray) -> tuple[int, int, int] | None:
    """(sample, 0-based cable, count) of the earliest sample where ``excess`` (n, k) is not
    ``<= 0``: fail closed, a NaN excess (a NaN sample or a NaN limit) is a violation."""
    with np.errstate(invalid="ignore"):
        held = np.asarray(excess) <= 0
    bad = ~np.all(held, axis=1)
    if not bad.any():
        return None
    k = int(np.argmax(bad))
    return k, int(np.argmax(excess[k])), int(bad.sum())  # the worst; a NaN one first


def _length_violations(robot: Robot, schedule: Schedule) -> list[_Found]:
    """Lengths outside ``cable_length_mm``."""
    t_s, lengths = schedule.t_s, schedule.lengths_mm
    lo, hi = robot.cable_length_min_mm, robot.cable_length_max_mm
    hit = _first_violation(t_s, np.maximum(lo - lengths, lengths - hi))
    if not hit:
        return []
    k, i, count = hit
    return [
        (
            k,
            0,
            f"cable {i + 1} length {lengths[k, i]:.1f} mm is outside {lo:g}–{hi:g} mm at "
            f"t = {t_s[k]:.3f} s",
            count,
            f"reduce the plan's amplitudes or fix cable_length_mm in {robot.source}",
        )
    ]


def _drive_violations(robot: Robot, schedule: Schedule) -> list[_Found]:
    """|Speeds| and |accelerations| above their maxima."""
    found = []
    t_s = schedule.t_s
    for order, values, limit, label, unit, key in (
        (
            1,
            schedule.rates_mm_s,
            robot.max_cable_speed_mm_s,
            "speed",
            "mm/s",
            "max_cable_speed_mm_s",
        ),
        (
            2,
            schedule.accels_mm_s2,
            robot.max_cable_accel_mm_s2,
            "acceleration",
            "mm/s²",
            "max_cable_accel_mm_s2",
        ),
    ):
        values = np.abs(values)
        hit = _first_violation(t_s, values - limit)
        if hit:
            k, i, count = hit
            found.append(
                (
                    k,
                    order,
                    f"cable {i + 1} {label} {values[k, i]:.1f} {unit} exceeds {limit:g} {unit} "
                    f"at t = {t_s[k]:.3f} s",
                    count,
                    f"slow the plan (longer duration_s) or raise {key} in {robot.source}",
                )
            )
    return found


def _tension_violations(robot: Robot, schedule: Schedule) -> list[_Found]:
    """Samples whose tensions leave the bounds at a corner of the external wrench box (or whose
    tensions are not finite: ``feasible`` holds only where every comparison held)."""
    t_s, tension = schedule.t_s, schedule.tension
    finite = np.all(np.isfinite(tension.tensions_N), axis=1)
    bad = ~(np.asarray(tension.feasible, dtype=bool) & finite)
    if not bad.any():
        return []
    k = int(np.argmax(bad))
    bounds = f"{robot.tension_min_N:g}–{robot.tension_max_N:g} N"
    margin = tension.margins_N(k)
    if tension.singular[k] or not np.all(np.isfinite(margin)):
        cable = 0
        what = (
            f"the tensions cannot stay within {bounds} at t = {t_s[k]:.3f} s: the cables cannot "
            "hold the platform in every direction (singular structure matrix or no finite "
            "tension)"
        )
    else:
        cable, corner = np.unravel_index(np.argmin(margin), margin.shape)
        value = tension.corner_tensions_N[k, cable, corner]
        what = (
            f"cable {cable + 1} tension {value:.2f} N is outside {bounds} (margin "
            f"{margin[cable, corner]:.3g} N) at t = {t_s[k]:.3f} s under the external wrench "
            f"corner {_corner_text(robot.wrench_corners[corner])}"
        )
    fix = f"move the frame points in {robot.source}, widen tension_N or reduce external_wrench"
    return [(k, 3, what, int(bad.sum()), fix)]


def _clearance_violations(robot: Robot, schedule: Schedule) -> list[_Found]:
    """Cable pairs closer than ``min_cable_clearance_mm`` (when it is set)."""
    t_s, clearance, limit = schedule.t_s, schedule.clearance_mm, robot.min_cable_clearance_mm
    if limit is None:
        return []
    hit = _first_violation(t_s, limit - clearance)
    if not hit:
        return []
    k, _, count = hit
    p = int(np.argmin(clearance[k]))  # the closest pair; a NaN one first
    return [
        (
            k,
            4,
            f"cables {PAIRS[p][0] + 1} and {PAIRS[p][1] + 1} clearance {clearance[k, p]:.1f} "
            f"mm is below min_cable_clearance_mm {limit:g} mm at t = {t_s[k]:.3f} s",
            count,
            f"move the frame or platform points apart (other heights) in {robot.source} or "
            "reduce the plan's amplitudes",
        )
    ]


def _wrap_violations(robot: Robot, schedule: Schedule) -> list[_Found]:
    """A cable's wrap on its guide pulley passing its entry point (a jump of more than π)."""
    t_s = schedule.t_s
    if schedule.wrap_rad is None:
        return []
    jump = np.zeros_like(schedule.wrap_rad)
    jump[1:] = np.abs(np.diff(schedule.wrap_rad, axis=0)) - math.pi
    jump[~np.isfinite(schedule.wrap_rad)] = np.nan  # a NaN wrap is never a held limit
    hit = _first_violation(t_s, jump)
    if not hit:
        return []
    k, i, count = hit
    return [
        (
            k,
            5,
            f"cable {i + 1} wrap on its guide pulley passes its entry point "
            f"(pulley_entry_deg[{i}]) at t = {t_s[k]:.3f} s: the cable would leave the pulley",
            count,
            f"change pulley_entry_deg or pulley_wrap in {robot.source}",
        )
    ]


def _smallest(*values: float) -> float:
    """The smallest of ``values``, NaN when any is NaN (Python's ``min`` would drop a NaN that
    is not first, and a margin would pass)."""
    return float(np.min(np.asarray(values, dtype=float)))


def _limits_record(robot: Robot, schedule: Schedule) -> dict:
    """Every limit of the robot with what the schedule reaches and the margin (negative or NaN:
    broken)."""
    t_s, lengths, tension = schedule.t_s, schedule.lengths_mm, schedule.tension
    speeds, accels = np.abs(schedule.rates_mm_s), np.abs(schedule.accels_mm_s2)
    clearance, limit = schedule.clearance_mm, robot.min_cable_clearance_mm
    lo, hi = robot.cable_length_min_mm, robot.cable_length_max_mm
    with np.errstate(invalid="ignore"):
        k, p = np.unravel_index(np.argmin(clearance), clearance.shape)
    observed = float(clearance[k, p])
    return {
        "cable_length_mm": {
            "min": lo,
            "max": hi,
            "observed_min": float(lengths.min()),
            "observed_max": float(lengths.max()),
            "margin": _smallest(lengths.min() - lo, hi - lengths.max()),
        },
        "cable_speed_mm_s": {
            "limit": robot.max_cable_speed_mm_s,
            "observed_max": float(speeds.max()),
            "margin": float(robot.max_cable_speed_mm_s - speeds.max()),
        },
        "cable_accel_mm_s2": {
            "limit": robot.max_cable_accel_mm_s2,
            "observed_max": float(accels.max()),
            "margin": float(robot.max_cable_accel_mm_s2 - accels.max()),
        },
        "tension_N": {
            "min": robot.tension_min_N,
            "max": robot.tension_max_N,
            "nominal_min": float(tension.tensions_N.min()),
            "nominal_max": float(tension.tensions_N.max()),
            "worst_case_min": float(tension.worst_min_N.min()),
            "worst_case_max": float(tension.worst_max_N.max()),
            "margin": _smallest(
                tension.worst_min_N.min() - robot.tension_min_N,
                robot.tension_max_N - tension.worst_max_N.max(),
            ),
        },
        "cable_clearance_mm": {
            "observed_min": observed,
            "limit": limit,
            "margin": None if limit is None else observed - limit,
            "pair": [PAIRS[p][0] + 1, PAIRS[p][1] + 1],
            "t_s": float(t_s[k]),
        },
    }


def limits_hold(limits: dict) -> bool:
    """Whether a limits record (:func:`check_schedule`) shows every limit met, failing closed:
    every limit of :data:`LIMIT_KEYS` present with a margin that is a number ``>= 0`` (a NaN, a
    missing or a ``None`` margin is refused), except a clearance without a limit (reported, not
    enforced; its observed minimum must still be a number).

    >>> limits_hold({"cable_speed_mm_s": {"limit": float("nan"), "margin": float("nan")}})
    False
    """
    for key in LIMIT_KEYS:
        item = limits.get(key)
        if not isinstance(item, dict):
            return False
        if key == "cable_clearance_mm" and "limit" in item and item["limit"] is None:
            observed = item.get("observed_min")
            held = isinstance(observed, numbers.Real) and math.isfinite(observed)
        else:
            margin = item.get("margin")
            held = isinstance(margin, numbers.Real) and not isinstance(margin, bool)
            held = held and margin >= 0  # NaN: False, refused
        if not held:
            return False
    return True


def check_schedule(
    robot: Robot, schedule: Schedule, source: str = "plan", strict: bool = True
) -> dict:
    """Check a schedule against every limit of the robot; return the limits and margins.

    Lengths within ``cable_length_mm``, |speeds| and |accelerations| within their maxima, tensions
    within bounds at every sample for every corner of the external wrench box, the clearance
    between cables at least ``min_cable_clearance_mm`` (when set) and no cable's wrap on its guide
    pulley passing its entry point. Every check fails closed: a NaN sample or a NaN limit is a
    violation, and the limits record must show every margin met (:func:`limits_hold`). The
    earliest violation raises one :class:`InputError` line naming ``source``, the cable, the time
    and the limit, e.g. ``cable 3 speed 412.0 mm/s exceeds 300 mm/s at t = 12.345 s``; with
    ``strict=False`` it is returned as ``violation`` (None when every limit holds) beside the
    limits instead (the corners of the amplitude box).
    """
    found = [
        item
        for check in (
            _length_violations,
            _drive_violations,
            _tension_violations,
            _clearance_violations,
            _wrap_violations,
        )
        for item in check(robot, schedule)
    ]
    limits = _limits_record(robot, schedule)
    violation = None
    if found:
        found.sort(key=lambda item: item[:2])
        _, _, what, count, fix = found[0]
        others = f"; {len(found) - 1} other limit(s) violated too" if len(found) > 1 else ""
        violation = f"{source}: {what} ({count} sample(s) affected{others}); {fix}"
    elif not limits_hold(limits):
        broken = [
            key for key in LIMIT_KEYS if not limits_hold({**_held_record(), key: limits.get(key)})
        ]
        violation = (
            f"{source}: the schedule's {', '.join(broken)} cannot be verified against "
            f"{robot.source} (a margin that is not a number); check the robot file and the plan"
        )
    if violation is not None and strict:
        raise InputError(violation)
    return limits if strict else {**limits, "violation": violation}


def _held_record() -> dict:
    """A limits record in which every limit holds: to find which limit of a record does not."""
    return {key: {"margin": 0.0} for key in LIMIT_KEYS}


def _corner_text(corner: np.ndarray) -> str:
    """A corner of the external wrench box as robot.yaml spells it (Mz in N·m)."""
    fx, fy, mz = corner
    return f"(fx {fx:+g} N, fy {fy:+g} N, mz {mz / 1000.0:+g} N·m)"
