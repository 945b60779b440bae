"""Cable schedule of the four-cable waist rehabilitation robot (docs: Robot): the
schedule (:class:`Schedule`, :func:`compute_schedule`) and the plan's sampling at the control rate
(:func:`sample_plan`); :mod:`waistmodel.cables.limits` checks it against every limit of the robot.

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
from dataclasses import dataclass

import numpy as np
import pandas as pd

from waistmodel.cables.clearance import segment_distances_by_component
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
from waistmodel.plan.planfile import plan_spline
from waistmodel.settings import check_setting

__all__ = ["Schedule", "compute_schedule", "sample_plan"]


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
