"""Cable schedule of the four-cable waist rehabilitation robot (docs: Robot): the
schedule (:class:`Schedule`, :func:`compute_schedule`), its check against every limit of the robot
(:func:`check_schedule`) and the plan's sampling at the control rate (:func:`sample_plan`).

The robot moves a standing platform with four horizontal cables so that the pelvis, held in place,
follows the planned path relative to the feet. The platform pose is the negated horizontal pelvis
path: position (−x, −y), yaw held at 0; the plan's small Z is reported, not actuated. Kinematics,
drum angles and encoder counts come from :mod:`waistmodel.cables.kinematics`, the tensions from
:mod:`waistmodel.cables.tensions`, the clearance between cables from
:mod:`waistmodel.cables.clearance`.

Everything is vectorised over samples, in blocks of them (:mod:`waistmodel.cables.kinematics`).
"""

from __future__ import annotations

import functools
import math
import numbers
from dataclasses import dataclass

import numpy as np
import pandas as pd

from waistmodel.cables.clearance import PAIRS, segment_distances_by_component
from waistmodel.cables.kinematics import (
    N_CABLES,
    as_array,
    cable_accelerations_of,
    drum_angles,
    encoder_counts,
    paid_out_lengths,
    pose_geometry,
    rates_from_rows,
    sample_blocks,
    structure_of,
)
from waistmodel.cables.robot import Robot
from waistmodel.cables.tensions import (
    TensionDistribution,
    concatenate_blocks,
    distribute_rows,
    home_paid_out,
)
from waistmodel.errors import InputError
from waistmodel.plan.planfile import plan_spline
from waistmodel.settings import check_setting

__all__ = [
    "LIMIT_KEYS",
    "Schedule",
    "check_schedule",
    "compute_schedule",
    "limits_hold",
    "sample_plan",
]


@dataclass(frozen=True, eq=False)
class Schedule:
    """A cable schedule: its samples' times and the cables' lengths, rates and accelerations
    (n, 4), the platform position (n, 2), the tension distribution, the clearance of every cable
    pair (n, 6: distance between the segments minus the cable diameter, pairs in
    :data:`~waistmodel.cables.clearance.PAIRS` order), the wrap angles on the guide pulleys
    (n, 4; None without pulleys) and, built from them when first asked for, the CSV
    :attr:`table` (the corners of the amplitude box are only checked: they never build one)."""

    robot: Robot
    t_s: np.ndarray
    lengths_mm: np.ndarray
    rates_mm_s: np.ndarray
    accels_mm_s2: np.ndarray
    platform_mm: np.ndarray
    tension: TensionDistribution
    clearance_mm: np.ndarray
    wrap_rad: np.ndarray | None = None

    @functools.cached_property
    def columns(self) -> dict[str, np.ndarray]:
        """The CSV's columns in order (:func:`compute_schedule`); the drums pay out
        ``l / (1 + f / EA)``."""
        robot, lengths, tensions = self.robot, self.lengths_mm, self.tension.tensions_N
        paid_out = paid_out_lengths(robot, lengths, tensions)
        theta = drum_angles(robot, paid_out, home_paid_out(robot))
        columns: dict[str, np.ndarray] = {"t_s": self.t_s}
        for prefix, suffix, values in (
            ("l", "_mm", lengths),
            ("lc", "_mm", paid_out),
            ("dl", "_mm_s", self.rates_mm_s),
            ("f", "_N", tensions),
            ("theta", "_rad", theta),
            ("enc", "", encoder_counts(robot, theta)),
            ("ddl", "_mm_s2", self.accels_mm_s2),
        ):
            for i in range(N_CABLES):
                columns[f"{prefix}{i + 1}{suffix}"] = values[:, i]
        columns["platform_x_mm"] = self.platform_mm[:, 0]
        columns["platform_y_mm"] = self.platform_mm[:, 1]
        return columns

    @property
    def table(self):
        """:attr:`columns` as a pandas DataFrame (the stage writes the columns)."""
        return pd.DataFrame(self.columns)


def compute_schedule(
    robot: Robot,
    t_s: np.ndarray,
    position_mm: np.ndarray,
    velocity_mm_s: np.ndarray,
    acceleration_mm_s2: np.ndarray,
) -> Schedule:
    """Cable schedule for a pelvis path (subject frame, relative to A1): not yet validated.

    The platform follows the negated horizontal path (−x, −y) at yaw 0; the plan's Z is not used.
    The cables supply the platform's inertia ``m p̈`` (moving mass = platform + patient) minus the
    external wrench box's centre; the tensions are those closest to the mid tension, checked at
    the box's corners. The drums pay out the unstretched lengths ``l / (1 + f / EA)``.

    Parameters
    ----------
    robot : Robot
    t_s : array (n,)
    position_mm, velocity_mm_s, acceleration_mm_s2 : arrays (n, 3)
        The pelvis path x, y, z and its derivatives.

    Returns
    -------
    Schedule
        ``table`` columns: t_s, l1_mm…l4_mm (geometric, stretched), lc1_mm…lc4_mm (paid out,
        unstretched; = l for rigid cables), dl1_mm_s…, f1_N…, theta1_rad… (drum, from lc), enc1…
        (motor encoder counts), then ddl1_mm_s2… and the platform position platform_x_mm,
        platform_y_mm.
    """
    t_s = np.asarray(t_s, dtype=float)
    if t_s.ndim != 1 or t_s.size == 0 or not np.all(np.isfinite(t_s)):
        raise ValueError("t_s must be a non-empty 1-D array of finite times")
    arrays = {}
    for name, value in (
        ("position_mm", position_mm),
        ("velocity_mm_s", velocity_mm_s),
        ("acceleration_mm_s2", acceleration_mm_s2),
    ):
        arrays[name] = as_array(value, name, 3)
        if arrays[name].shape[0] != t_s.size:
            raise ValueError(f"{name} must have {t_s.size} rows like t_s")
    centre = robot.wrench_box.mean(axis=1)
    offsets = centre - robot.wrench_corners
    by_offset = np.empty((len(offsets), t_s.size, N_CABLES))  # each block's tensions go here
    blocks = [
        _schedule_block(
            robot, centre, offsets, *(v[part] for v in arrays.values()), by_offset[:, part]
        )
        for part in sample_blocks(t_s.size)
    ]
    cable = {key: np.concatenate([b[0][key] for b in blocks], axis=-1) for key in blocks[0][0]}
    position = arrays["position_mm"]
    return Schedule(
        robot=robot,
        t_s=t_s,
        lengths_mm=cable["lengths"].T,  # (n, 4) views of the cable-major arrays
        rates_mm_s=cable["rates"].T,
        accels_mm_s2=cable["accels"].T,
        platform_mm=np.column_stack([0.0 - position[:, 0], 0.0 - position[:, 1]]),
        tension=concatenate_blocks([b[1] for b in blocks], by_offset),
        clearance_mm=cable["clearance"].T - (robot.cable_diameter_mm or 0.0),
        wrap_rad=cable["wrap"].T if "wrap" in cable else None,
    )


def _schedule_block(
    robot: Robot,
    centre: np.ndarray,
    offsets: np.ndarray,
    position_mm: np.ndarray,
    velocity_mm_s: np.ndarray,
    acceleration_mm_s2: np.ndarray,
    by_offset: np.ndarray,
) -> tuple[dict[str, np.ndarray], TensionDistribution]:
    """The per-sample part of :func:`compute_schedule` for a block of samples: the cable-major
    arrays (4, b) (lengths, rates, accels, the clearance (6, b) and the wraps on the pulleys) and
    the tension distribution (its tensions at the wrench offsets put in ``by_offset``)."""
    # per-sample components; the yaw, its rate and its acceleration are 0.0 at every sample,
    # given once (cos 0 and sin 0 are exact: R b is the same everywhere)
    pose, pose_rate, pose_accel = (
        (0.0 - v[:, 0], 0.0 - v[:, 1], 0.0)
        for v in (position_mm, velocity_mm_s, acceleration_mm_s2)
    )
    geometry = pose_geometry(robot, pose)
    rb, unit = geometry.rb, geometry.unit
    rows = structure_of(rb, unit)
    rates = rates_from_rows(rows, pose_rate)
    cable = {
        "lengths": geometry.lengths,
        "rates": rates,
        "accels": cable_accelerations_of(rb, geometry.free, unit, rates, pose_rate, pose_accel),
    }
    attachment = (rb[0] + pose[0], rb[1] + pose[1], rb[2])  # B_i = p + R b_i
    cable["clearance"] = segment_distances_by_component(geometry.leave, attachment)
    if geometry.wrap is not None:
        cable["wrap"] = geometry.wrap
    mass = robot.moving_mass_kg
    wrench = (  # the inertia m p̈ (kg·mm/s² -> N) minus the external wrench box's centre
        mass * pose_accel[0] * 1e-3 - centre[0],
        mass * pose_accel[1] * 1e-3 - centre[1],
        0.0 - centre[2],
    )
    structure = np.ascontiguousarray(rows.transpose(2, 0, 1))
    bounds = (robot.tension_min_N, robot.tension_max_N)
    return cable, distribute_rows(structure, wrench, bounds, offsets, by_offset)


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


# ------------------------------------------------------------------------------------------ plan
def sample_plan(
    plan: dict, rate_hz: float, source: str = "plan.json"
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rebuild a plan's optimum from its ``spline`` entry and sample it at ``rate_hz``.

    Samples at k / rate_hz for k = 0…ceil(T · rate_hz); a final sample past T holds the end pose.

    Returns
    -------
    t_s : (n,)
    position_mm, velocity_mm_s, acceleration_mm_s2 : (n, 3)
    """

    check_setting("cables", "control_rate_hz", rate_hz)
    path = plan_spline(plan, source)
    duration = float(plan["duration_s"])
    n_steps = math.ceil(duration * rate_hz - 1e-9)
    t_s = np.arange(n_steps + 1) / rate_hz
    tau = np.minimum(t_s, duration)
    position, velocity, acceleration = (path(tau, nu) for nu in range(3))
    return t_s, position, velocity, acceleration
