"""Physical terms and edges the mutation run left unstated: the stretch of elastic cables in the
robot loop's forward kinematics, the mirror symmetry the optimiser relies on, the height bounds
that must leave a range, and the cycles the ±2 % target needs."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from helpers import ROBOT
from waistmodel.cables.robotfile import load_robot
from waistmodel.cables.schedule import compute_schedule
from waistmodel.errors import InputError
from waistmodel.model.uncertainty import cycles_needed
from waistmodel.plan.optimize import Constraints, _time_symmetric
from waistmodel.track.compare import fk_residual
from waistmodel.track.readers import Schedule
from waistmodel.waistpath import ReferencePath


def test_paid_out_lengths_of_elastic_cables_are_stretched_back_by_their_tension():
    """With EA set, the drums pay out l / (1 + f/EA); the robot loop's forward kinematics must
    stretch a logged paid-out length back, l = lc (1 + f/EA), to find the pose with no residual
    (dividing instead would leave 2 l f / EA: about 0.8 mm at 200 N on 850 mm and EA 2e5 N)."""
    robot = dataclasses.replace(load_robot(ROBOT), cable_axial_stiffness_N=2.0e5)
    t = np.linspace(0.0, 4.0, 41)
    w = 2 * np.pi / 4.0
    position = np.column_stack([40 * np.sin(w * t), 30 * (1 - np.cos(w * t)), 0 * t])
    velocity = np.column_stack([40 * w * np.cos(w * t), 30 * w * np.sin(w * t), 0 * t])
    accel = np.column_stack([-40 * w**2 * np.sin(w * t), 30 * w**2 * np.cos(w * t), 0 * t])
    computed = compute_schedule(robot, t, position, velocity, accel)
    columns = computed.columns
    lengths = np.column_stack([columns[f"l{i}_mm"] for i in range(1, 5)])
    paid_out = np.column_stack([columns[f"lc{i}_mm"] for i in range(1, 5)])
    tensions = np.column_stack([columns[f"f{i}_N"] for i in range(1, 5)])
    assert np.abs(lengths - paid_out).max() > 0.5  # the stretch is large enough to see
    schedule = Schedule(
        path=ROBOT,
        t_s=t,
        lengths_mm=lengths,
        paid_out_mm=paid_out,
        rates_mm_s=np.zeros_like(lengths),
        tensions_N=tensions,
        drum_rad=np.zeros_like(lengths),
        platform_mm=-position[:, :2],
    )
    residual = fk_residual(robot, schedule, paid_out)
    assert np.abs(residual).max() < 1e-6


def test_the_feature_points_are_time_symmetric_and_a_path_without_the_mirror_is_not():
    points = ReferencePath(78.0, 102.5, 1100.0, 40.0).feature_points
    assert _time_symmetric(points)
    unmirrored = points.copy()
    unmirrored[4, 1] = -unmirrored[4, 1]  # A5 on the same side as A3: no mirror in Y
    assert not _time_symmetric(unmirrored)


def test_height_bounds_must_leave_a_range():
    with pytest.raises(InputError, match="must be below h_hi_mm"):
        Constraints(h_lo_mm=1000.0, h_hi_mm=1000.0, alpha_max_rad=0.3)
    Constraints(h_lo_mm=999.0, h_hi_mm=1000.0, alpha_max_rad=0.3)


def test_cycles_needed_for_two_percent_follow_the_spread_of_both_amplitudes():
    """n = ceil((1.96 sd / (0.02 mean))²) per axis; one cycle when they do not vary at all."""
    values = pd.DataFrame({"amplitude_x_mm": [100.0, 104.0, 96.0], "amplitude_y_mm": [80.0] * 3})
    needed = cycles_needed(values)
    sd = float(np.std([100.0, 104.0, 96.0], ddof=1))
    assert needed == {"x": int(np.ceil((1.96 * sd / 2.0) ** 2)), "y": 1}
    assert cycles_needed(values.iloc[:1]) == {"x": None, "y": None}
