"""Behaviour the mutation run showed no test stated: the external wrench's centre enters each
component of the wrench the cables supply, markers in a line are refused, a corner-less robust
verdict says why, and a failure names how many other limits broke too."""

from __future__ import annotations

import copy
import os
from pathlib import Path

import numpy as np
import pytest
import yaml

from helpers import ROBOT
from waistmodel.cables.corners import robust_verdict
from waistmodel.cables.kinematics import structure_matrix
from waistmodel.cables.robotfile import load_robot, robot_from_dict
from waistmodel.cables.schedule import compute_schedule
from waistmodel.errors import InputError

DATA = yaml.safe_load(Path(ROBOT).read_text(encoding="utf-8"))


def _robot(**changes):
    data = copy.deepcopy(DATA)
    data.update(changes)
    return robot_from_dict(data, source="test-robot.yaml")


def test_the_tensions_balance_inertia_minus_each_component_of_the_wrench_centre():
    """A box of external wrench whose centre differs in Fx, Fy and Mz: the nominal tensions
    supply m p̈ − centre, component by component (a swapped component would balance the wrong
    force)."""
    wrench = {"fx_N": [-10.0, 30.0], "fy_N": [-45.0, 5.0], "mz_Nm": [-2.0, 6.0]}
    robot = _robot(external_wrench=wrench)
    t = np.linspace(0.0, 4.0, 81)
    w = 2 * np.pi / 4.0
    position = np.column_stack([40 * np.sin(w * t), 30 * (1 - np.cos(w * t)), np.zeros_like(t)])
    velocity = np.column_stack([40 * w * np.cos(w * t), 30 * w * np.sin(w * t), 0 * t])
    accel = np.column_stack([-40 * w**2 * np.sin(w * t), 30 * w**2 * np.cos(w * t), 0 * t])
    schedule = compute_schedule(robot, t, position, velocity, accel)
    pose = np.column_stack([-position[:, 0], -position[:, 1], np.zeros_like(t)])
    supplied = np.einsum("nij,nj->ni", structure_matrix(robot, pose), schedule.tension.tensions_N)
    mass = robot.moving_mass_kg
    centre = np.array([10.0, -20.0, 2000.0])  # N, N, N·mm
    wanted = np.column_stack([mass * -accel[:, 0] * 1e-3, mass * -accel[:, 1] * 1e-3, 0 * t])
    np.testing.assert_allclose(supplied, wanted - centre, atol=1e-6)


@pytest.mark.parametrize("key", ["platform_markers_mm", "frame_markers_mm"])
def test_markers_in_a_line_are_refused_wherever_the_line_lies(key):
    """Three markers on a line far from the origin fix no pose."""
    line = {f"M{i}": [300.0 + 100.0 * i, 250.0, 40.0] for i in range(3)}
    with pytest.raises(InputError, match=f"{key}: the markers lie in a line"):
        _robot(**{key: line})
    bent = line | {"M2": [500.0, 400.0, 40.0]}
    _robot(**{key: bent})  # three markers not in one line: accepted


def test_a_robust_verdict_without_corners_says_why():
    verdict = robust_verdict({"cable_length_mm": {"margin": 1.0}}, [])
    assert verdict["verdict"] is None
    assert "no corners" in verdict["reason"]


def test_a_robot_file_that_is_a_fifo_is_refused_unread(tmp_path):
    fifo = tmp_path / "robot.yaml"
    os.mkfifo(fifo)
    with pytest.raises(InputError, match="not a regular file"):
        load_robot(fifo)  # opening it for reading would block until a writer came
