"""Cable schedule of the four-cable robot (waistmodel.cables, README "Cable schedule")."""

from __future__ import annotations

import copy
import json
import math
import re
from pathlib import Path

import jsonschema
import numpy as np
import pandas as pd
import pytest
import yaml
from scipy.interpolate import BSpline

from waistmodel.cables.kinematics import (
    cable_accelerations,
    cable_rates,
    drum_angles,
    encoder_counts,
    forward_kinematics,
    inverse_kinematics,
    structure_matrix,
)
from waistmodel.cables.robot import Robot, load_robot, robot_from_dict
from waistmodel.cables.schedule import check_schedule, compute_schedule, sample_plan
from waistmodel.cables.stage import run_cables
from waistmodel.cables.tensions import distribute_tensions
from waistmodel.cli import main
from waistmodel.errors import InputError
from waistmodel.plan.planfile import spline_record
from waistmodel.settings import stage_settings

ROOT = Path(__file__).resolve().parents[1]
ROBOT_YAML = ROOT / "config" / "robot.yaml"
SCHEMA = ROOT / "workflow" / "schemas" / "robot.schema.json"


@pytest.fixture(scope="module")
def robot_data() -> dict:
    return yaml.safe_load(ROBOT_YAML.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def robot(robot_data) -> Robot:
    return robot_from_dict(robot_data, source="robot.yaml")


def robot_with(robot_data: dict, **changes) -> Robot:
    data = copy.deepcopy(robot_data)
    data.update(changes)
    return robot_from_dict(data, source="test-robot.yaml")


def test_spline(duration_s: float, ax_mm: float = 80.0, ay_mm: float = 100.0) -> BSpline:
    """A smooth quintic B-spline of 13 coefficients: a loop from A1 back to A1."""
    k = np.arange(13)
    angle = 2.0 * np.pi * k / 12.0
    coefficients = np.column_stack(
        [ax_mm * np.sin(angle), ay_mm * (1.0 - np.cos(angle)) / 2.0, -5.0 * np.sin(angle / 2) ** 2]
    )
    interior = np.arange(1, 8) / 8.0
    knots = duration_s * np.concatenate([np.zeros(6), interior, np.ones(6)])
    return BSpline(knots, coefficients, 5)


test_spline.__test__ = False  # a helper, not a test


def write_plan(folder: Path, duration_s: float = 10.0, **amplitudes: float) -> Path:
    spline = test_spline(duration_s, **amplitudes)
    folder.mkdir(parents=True, exist_ok=True)
    plan = {"subject": "T01", "duration_s": duration_s, "spline": spline_record(spline)}
    (folder / "plan.json").write_text(json.dumps(plan), encoding="utf-8")
    return folder


def write_robot(path: Path, robot_data: dict, **changes) -> Path:
    data = copy.deepcopy(robot_data)
    data.update(changes)
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def settings(rate_hz: float = 100.0) -> dict:
    return stage_settings("cables", {"control_rate_hz": rate_hz})


# ------------------------------------------------------------------------------ robot file


def test_home_lengths_of_default_geometry(robot):
    assert robot.geometry_status == "assumed"
    np.testing.assert_allclose(robot.home_lengths_mm, 832.2, atol=0.1)


def test_schema_is_valid_and_accepts_default_robot(robot_data):
    schema = json.loads(SCHEMA.read_text(encoding="utf-8"))
    assert "$schema" in schema
    jsonschema.Draft202012Validator.check_schema(schema)
    jsonschema.validate(robot_data, schema)


def test_loader_lists_every_schema_problem_at_once(robot_data):
    data = copy.deepcopy(robot_data)
    del data["drum_radius_mm"]
    data["gear_ratio"] = -1.0
    data["frame_points_mm"] = data["frame_points_mm"][:3]
    with pytest.raises(InputError, match=r"3 problem\(s\)") as info:
        robot_from_dict(data, source="bad.yaml")
    message = str(info.value)
    assert message.startswith("bad.yaml:") and "\n" not in message
    for name in ("drum_radius_mm", "gear_ratio", "frame_points_mm"):
        assert name in message


def test_loader_lists_cross_field_problems_together(robot_data):
    data = copy.deepcopy(robot_data)
    data["tension_N"] = [600.0, 20.0]
    data["cable_length_mm"] = [900.0, 1100.0]  # home 832.2 mm lies outside
    with pytest.raises(InputError, match=r"5 problem\(s\)") as info:
        robot_from_dict(data, source="bad.yaml")
    assert "tension_N" in str(info.value) and "cable 4 home length" in str(info.value)


def test_load_robot_reports_missing_and_broken_files(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_robot(tmp_path / "none.yaml")
    broken = tmp_path / "broken.yaml"
    broken.write_text("frame_points_mm: [1, 2\n", encoding="utf-8")
    with pytest.raises(InputError, match=r"broken\.yaml: cannot read"):
        load_robot(broken)


def one_sided_data(robot_data: dict) -> dict:
    """Every cable leaves the frame on the subject's right: they only pull the platform there."""
    data = copy.deepcopy(robot_data)
    data["frame_points_mm"] = [[x, -750.0, z] for x, _, z in data["frame_points_mm"]]
    data["frame_points_mm"][1][0] = -200.0
    data["frame_points_mm"][2][0] = 200.0
    return data


def test_cables_all_on_one_side_are_not_tensionable(robot_data):
    data = one_sided_data(robot_data)
    with pytest.raises(InputError, match="not tensionable"):
        robot_from_dict(data, source="one-sided.yaml")


def test_one_sided_structure_has_no_feasible_tensions(robot_data, robot):
    data = one_sided_data(robot_data)
    one_sided = Robot(
        **{**robot.__dict__, "frame_points_mm": np.array(data["frame_points_mm"], dtype=float)}
    )
    structure = structure_matrix(one_sided, np.zeros((5, 3)))
    dist = distribute_tensions(structure, np.zeros((5, 3)), (20.0, 600.0))
    assert not dist.feasible.any()


# ------------------------------------------------------------------------------ kinematics


def workspace_poses(n: int, seed: int = 7) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack(
        [rng.uniform(-150, 150, n), rng.uniform(-150, 150, n), rng.uniform(-0.15, 0.15, n)]
    )


def test_forward_kinematics_inverts_inverse_kinematics(robot):
    poses = workspace_poses(2000)
    lengths = inverse_kinematics(robot, poses)
    found, residual = forward_kinematics(robot, lengths)
    assert np.abs(found[:, :2] - poses[:, :2]).max() < 1e-6
    assert np.abs(found[:, 2] - poses[:, 2]).max() < 1e-9
    assert np.abs(residual).max() < 1e-6


def test_forward_kinematics_residual_flags_inconsistent_lengths(robot):
    lengths = inverse_kinematics(robot, workspace_poses(50))
    lengths[:, 2] += 2.0  # cable 3 reads 2 mm long: no pose fits all four lengths
    _, residual = forward_kinematics(robot, lengths)
    assert np.abs(residual).max(axis=1).min() > 0.1


def test_single_pose_gives_single_row(robot):
    assert inverse_kinematics(robot, np.array([10.0, -5.0, 0.0])).shape == (4,)


def pose_path(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pose, rate and acceleration of a smooth path with yaw, known in closed form."""
    w = np.array([1.0, 0.7, 1.3])
    amp = np.array([100.0, 80.0, 0.05])
    phase = np.array([0.0, 0.3, 1.1])
    arg = np.outer(t, w) + phase
    return amp * np.sin(arg), amp * w * np.cos(arg), -amp * w**2 * np.sin(arg)


def test_rates_and_accelerations_match_finite_differences(robot):
    t = np.linspace(0.0, 6.0, 301)
    pose, rate, accel = pose_path(t)
    rates = cable_rates(robot, pose, rate)
    accels = cable_accelerations(robot, pose, rate, accel)
    step = 1e-3
    after = inverse_kinematics(robot, pose_path(t + step)[0])
    before = inverse_kinematics(robot, pose_path(t - step)[0])
    here = inverse_kinematics(robot, pose)
    np.testing.assert_allclose(rates, (after - before) / (2 * step), atol=1e-4)
    np.testing.assert_allclose(accels, (after - 2 * here + before) / step**2, atol=1e-3)
    assert np.abs(rates).max() > 10 and np.abs(accels).max() > 10  # not trivially zero


def test_rates_are_minus_transposed_structure_times_pose_rate(robot):
    t = np.linspace(0.0, 3.0, 7)
    pose, rate, _ = pose_path(t)
    structure = structure_matrix(robot, pose)
    expected = np.array([-a.T @ r for a, r in zip(structure, rate, strict=True)])
    np.testing.assert_allclose(cable_rates(robot, pose, rate), expected, rtol=1e-12)


# -------------------------------------------------------------------------------- tensions


def test_tensions_balance_the_wrench_and_stay_within_bounds(robot):
    t = np.linspace(0.0, 4.0, 401)
    pose, _, _ = pose_path(t)
    structure = structure_matrix(robot, pose)
    rng = np.random.default_rng(3)
    wrench = np.column_stack(
        [rng.uniform(-40, 40, t.size), rng.uniform(-40, 40, t.size), rng.uniform(-5e3, 5e3, t.size)]
    )
    offsets = robot.wrench_corners - robot.wrench_box.mean(axis=1)
    dist = distribute_tensions(structure, wrench, (20.0, 600.0), offsets)
    assert dist.feasible.all()
    residual = np.einsum("nij,nj->ni", structure, dist.tensions_N) - wrench
    assert np.abs(residual).max() < 1e-6
    assert np.abs(np.einsum("nij,nj->ni", structure, dist.null_space)).max() < 1e-9
    assert dist.worst_min_N.min() >= 20.0 - 1e-9 and dist.worst_max_N.max() <= 600.0 + 1e-9
    # any wrench inside the box, with the same lambda, keeps every tension within bounds
    for _ in range(20):
        inside = wrench + offsets.min(axis=0) + rng.uniform(size=3) * np.ptp(offsets, axis=0)
        particular = np.einsum("nij,nj->ni", np.linalg.pinv(structure), inside)
        tensions = particular + dist.lambda_N[:, None] * dist.null_space
        assert tensions.min() >= 20.0 - 1e-9 and tensions.max() <= 600.0 + 1e-9


def test_tension_choice_is_continuous_along_the_path(robot):
    t = np.linspace(0.0, 6.0, 6001)
    pose, _, _ = pose_path(t)
    dist = distribute_tensions(structure_matrix(robot, pose), np.zeros((t.size, 3)), (20.0, 600.0))
    assert np.abs(np.diff(dist.tensions_N, axis=0)).max() < 1.0  # N per ms of motion


# ------------------------------------------------------------------------- drums, encoders


def test_one_drum_turn_and_its_encoder_counts(robot):
    per_turn = math.hypot(2 * math.pi * robot.drum_radius_mm, robot.groove_pitch_mm)
    lengths = robot.home_lengths_mm + np.array([[per_turn, -per_turn, 0.0, 0.5 * per_turn]])
    theta = drum_angles(robot, lengths)
    np.testing.assert_allclose(theta, [[2 * math.pi, -2 * math.pi, 0.0, math.pi]], atol=1e-12)
    counts = encoder_counts(robot, theta)
    full = robot.gear_ratio * robot.encoder_counts_per_rev
    assert counts.tolist() == [[full, -full, 0, full // 2]]


# ------------------------------------------------------------------------------- the stage


def test_sample_plan_rebuilds_the_spline_and_holds_the_end(tmp_path):
    plan = json.loads((write_plan(tmp_path, duration_s=2.0005) / "plan.json").read_text())
    t_s, position, velocity, _ = sample_plan(plan, 1000.0)
    assert t_s[0] == 0.0 and t_s.size == 2002 and np.allclose(np.diff(t_s), 1e-3)
    spline = test_spline(2.0005)
    np.testing.assert_allclose(position[:-1], spline(t_s[:-1]), atol=1e-12)
    np.testing.assert_allclose(position[-1], spline(2.0005), atol=1e-12)
    np.testing.assert_allclose(velocity[1:-1], spline.derivative()(t_s[1:-1]), atol=1e-12)


def test_malformed_spline_is_refused_naming_the_file(tmp_path):
    folder = write_plan(tmp_path / "plan")
    plan = json.loads((folder / "plan.json").read_text())
    plan["spline"]["knots_s"] = plan["spline"]["knots_s"][:-1]
    with pytest.raises(InputError, match=r"p\.json: spline entry: knots_s has 18 knots"):
        sample_plan(plan, 100.0, source="p.json")


def test_run_cables_writes_the_schedule_and_its_summary(tmp_path, robot_data):
    plan_dir = write_plan(tmp_path / "S1" / "plan", duration_s=10.0)
    robot_path = write_robot(tmp_path / "robot.yaml", robot_data)
    out = tmp_path / "S1" / "cables.csv"
    result = run_cables(plan_dir, robot_path, out, settings(100.0))
    table = pd.read_csv(out)
    expected = (
        ["t_s"]
        + [f"l{i}_mm" for i in range(1, 5)]
        + [f"dl{i}_mm_s" for i in range(1, 5)]
        + [f"f{i}_N" for i in range(1, 5)]
        + [f"theta{i}_rad" for i in range(1, 5)]
        + [f"enc{i}" for i in range(1, 5)]
    )
    assert list(table.columns[: len(expected)]) == expected
    assert len(table) == 1001 and np.allclose(np.diff(table["t_s"]), 0.01)
    spline = test_spline(10.0)
    np.testing.assert_allclose(
        table[["platform_x_mm", "platform_y_mm"]], -spline(table["t_s"])[:, :2], atol=1e-5
    )
    lengths = table[[f"l{i}_mm" for i in range(1, 5)]].to_numpy()
    robot = load_robot(robot_path)
    np.testing.assert_allclose(lengths[0], robot.home_lengths_mm, atol=1e-5)
    assert (table[[f"enc{i}" for i in range(1, 5)]].iloc[0] == 0).all()
    assert table[[f"enc{i}" for i in range(1, 5)]].dtypes.map(pd.api.types.is_integer_dtype).all()

    summary = json.loads((tmp_path / "S1" / "cables.json").read_text())
    assert summary["verdict"] == "pass" and summary["subject"] == "T01"
    assert set(summary["provenance"]["inputs"]) == {"plan", "robot"}
    assert summary["limits"]["tension_N"]["margin"] > 0
    assert summary["platform_z_mm"]["actuated"] is False
    assert summary["forward_kinematics_max_error_mm"] < 1e-6
    assert summary["warnings"] and "ASSUMED" in result["text"]


@pytest.mark.parametrize(
    ("change", "pattern"),
    [
        (
            {"max_cable_speed_mm_s": 5.0},
            r"cable [1-4] speed \d+\.\d mm/s exceeds 5 mm/s at t = \d+\.\d{3} s",
        ),
        (
            {"max_cable_accel_mm_s2": 1.0},
            r"cable [1-4] acceleration \d+\.\d mm/s² exceeds 1 mm/s² at t = \d+\.\d{3} s",
        ),
        (
            {"cable_length_mm": [820.0, 1100.0]},
            r"cable [1-4] length \d+\.\d mm is outside 820–1100 mm at t = \d+\.\d{3} s",
        ),
    ],
)
def test_limit_violation_names_cable_time_and_limit(tmp_path, robot_data, change, pattern):
    plan_dir = write_plan(tmp_path / "plan", duration_s=10.0)
    robot_path = write_robot(tmp_path / "robot.yaml", robot_data, **change)
    out = tmp_path / "results" / "S1" / "cables.csv"
    with pytest.raises(InputError, match=pattern) as info:
        run_cables(plan_dir, robot_path, out, settings(100.0))
    assert str(info.value).startswith(str(plan_dir / "plan.json"))
    assert not (tmp_path / "results").exists()  # nothing written, not even the folder


def test_reported_speed_violation_is_the_first_one(robot_data, tmp_path):
    robot = robot_with(robot_data, max_cable_speed_mm_s=8.0)
    plan = json.loads((write_plan(tmp_path) / "plan.json").read_text())
    schedule = compute_schedule(robot, *sample_plan(plan, 100.0))
    speeds = np.abs(schedule.table[[f"dl{i}_mm_s" for i in range(1, 5)]].to_numpy())
    first = int(np.argmax((speeds > 8.0).any(axis=1)))
    cable = int(np.argmax(speeds[first])) + 1
    with pytest.raises(InputError) as info:
        check_schedule(robot, schedule, source="p.json")
    message = str(info.value)
    assert f"cable {cable} speed {speeds[first, cable - 1]:.1f} mm/s" in message
    assert f"t = {schedule.table['t_s'][first]:.3f} s" in message


def test_infeasible_tensions_fail_and_name_a_cable(robot_data, tmp_path):
    # a 150 N external force box fits 20-600 N near home, not with the platform 300 mm aside
    wrench = {"fx_N": [-150.0, 150.0], "fy_N": [-150.0, 150.0], "mz_Nm": [-10.0, 10.0]}
    robot = robot_with(robot_data, external_wrench=wrench, cable_length_mm=[400.0, 1400.0])
    plan = json.loads((write_plan(tmp_path, ax_mm=100.0, ay_mm=400.0) / "plan.json").read_text())
    schedule = compute_schedule(robot, *sample_plan(plan, 100.0))
    assert schedule.tension.feasible[0] and not schedule.tension.feasible.all()
    with pytest.raises(
        InputError, match=r"cable [1-4] tension cannot stay within 20–600 N at t = "
    ):
        check_schedule(robot, schedule, source="p.json")


def test_failure_leaves_existing_outputs_untouched(tmp_path, robot_data):
    plan_dir = write_plan(tmp_path / "plan")
    out = tmp_path / "cables.csv"
    out.write_text("old\n", encoding="utf-8")
    robot_path = write_robot(tmp_path / "robot.yaml", robot_data, max_cable_speed_mm_s=1.0)
    with pytest.raises(InputError):
        run_cables(plan_dir, robot_path, out, settings(100.0))
    assert out.read_text(encoding="utf-8") == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cables.csv", "plan", "robot.yaml"]


def test_control_rate_must_divide_the_robot_rate(tmp_path):
    with pytest.raises(InputError, match="does not divide the robot's control_rate_hz 1000 Hz"):
        run_cables(write_plan(tmp_path), ROBOT_YAML, tmp_path / "c.csv", settings(300.0))


def test_cli_exit_status_and_one_line_error(tmp_path, robot_data, capsys):
    plan_dir = write_plan(tmp_path / "plan", duration_s=5.0)
    args = ["cables", str(plan_dir), "--robot", str(ROBOT_YAML), "--out", str(tmp_path / "c.csv")]
    assert main([*args, "--settings", '{"control_rate_hz": 100}']) == 0
    assert "verdict: pass" in capsys.readouterr().out
    bad_robot = write_robot(tmp_path / "slow.yaml", robot_data, max_cable_speed_mm_s=1.0)
    args[3] = str(bad_robot)
    assert main([*args, "--settings", '{"control_rate_hz": 100}']) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and re.search(r"cable \d speed .* exceeds 1 mm/s at t = ", err)
