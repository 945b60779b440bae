"""Cable schedule of the four-cable robot (waistmodel.cables; docs/robot.md)."""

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

from waistmodel.cables.clearance import PAIRS, segment_distances
from waistmodel.cables.kinematics import (
    cable_accelerations,
    cable_rates,
    drum_angles,
    encoder_counts,
    forward_kinematics,
    home_lengths,
    inverse_kinematics,
    structure_matrix,
)
from waistmodel.cables.limits import check_schedule
from waistmodel.cables.robot import Robot
from waistmodel.cables.robotfile import load_robot, robot_from_dict
from waistmodel.cables.schedule import compute_schedule, sample_plan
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


def plan_spline_of(duration_s: float, ax_mm: float = 80.0, ay_mm: float = 100.0) -> BSpline:
    """A smooth quintic B-spline of 13 coefficients: a loop from A1 back to A1."""
    k = np.arange(13)
    angle = 2.0 * np.pi * k / 12.0
    coefficients = np.column_stack(
        [ax_mm * np.sin(angle), ay_mm * (1.0 - np.cos(angle)) / 2.0, -5.0 * np.sin(angle / 2) ** 2]
    )
    interior = np.arange(1, 8) / 8.0
    knots = duration_s * np.concatenate([np.zeros(6), interior, np.ones(6)])
    return BSpline(knots, coefficients, 5)


def write_plan(folder: Path, duration_s: float = 10.0, **amplitudes: float) -> Path:
    spline = plan_spline_of(duration_s, **amplitudes)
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
    np.testing.assert_allclose(home_lengths(robot), 832.2, atol=0.1)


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
    with pytest.raises(InputError, match=r"broken\.yaml: line 2, column 1: not valid YAML"):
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


def closest_to_mid(structure: np.ndarray, wrench: np.ndarray, mid: float) -> np.ndarray:
    """f = f_m + A⁺ (w − A f_m) with numpy's SVD pseudo-inverse (independent of the code)."""
    f_m = np.full(4, mid)
    return np.array(
        [f_m + np.linalg.pinv(a) @ (w - a @ f_m) for a, w in zip(structure, wrench, strict=True)]
    )


def test_tensions_balance_the_wrench_closest_to_the_mid_tension(robot):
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
    # f − f_m lies in the row space of A: orthogonal to the null space (from numpy's SVD)
    null = np.array([np.linalg.svd(a)[2][-1] for a in structure])
    assert np.abs(np.einsum("ni,ni->n", dist.tensions_N - 310.0, null)).max() < 1e-9
    np.testing.assert_allclose(dist.tensions_N, closest_to_mid(structure, wrench, 310.0), atol=1e-9)
    assert np.abs(np.einsum("nij,nj->ni", structure, dist.null_space)).max() < 1e-9
    # every corner, by the same formula, and the worst case over them
    corners = np.stack(
        [closest_to_mid(structure, wrench + o, 310.0) for o in offsets], axis=2
    )  # (n, 4, 8)
    np.testing.assert_allclose(dist.corner_tensions_N, corners, atol=1e-9)
    np.testing.assert_allclose(dist.worst_min_N, corners.min(axis=2), atol=1e-9)
    assert dist.worst_min_N.min() >= 20.0 - 1e-9 and dist.worst_max_N.max() <= 600.0 + 1e-9
    # any wrench inside the box keeps every tension within bounds (tensions are affine in w)
    for _ in range(20):
        inside = wrench + offsets.min(axis=0) + rng.uniform(size=3) * np.ptp(offsets, axis=0)
        tensions = closest_to_mid(structure, inside, 310.0)
        assert tensions.min() >= 20.0 - 1e-9 and tensions.max() <= 600.0 + 1e-9


def test_tension_choice_is_continuous_along_the_path(robot):
    t = np.linspace(0.0, 6.0, 6001)
    pose, _, _ = pose_path(t)
    dist = distribute_tensions(structure_matrix(robot, pose), np.zeros((t.size, 3)), (20.0, 600.0))
    assert np.abs(np.diff(dist.tensions_N, axis=0)).max() < 1.0  # N per ms of motion


# ------------------------------------------------------------------------- drums, encoders


def test_one_drum_turn_and_its_encoder_counts(robot):
    per_turn = math.hypot(2 * math.pi * robot.drum_radius_mm, robot.groove_pitch_mm)
    lengths = home_lengths(robot) + np.array([[per_turn, -per_turn, 0.0, 0.5 * per_turn]])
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
    spline = plan_spline_of(2.0005)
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
        + [f"lc{i}_mm" for i in range(1, 5)]
        + [f"dl{i}_mm_s" for i in range(1, 5)]
        + [f"f{i}_N" for i in range(1, 5)]
        + [f"theta{i}_rad" for i in range(1, 5)]
        + [f"enc{i}" for i in range(1, 5)]
        + [f"ddl{i}_mm_s2" for i in range(1, 5)]
        + ["platform_x_mm", "platform_y_mm"]
    )
    assert list(table.columns) == expected
    assert len(table) == 1001 and np.allclose(np.diff(table["t_s"]), 0.01)
    spline = plan_spline_of(10.0)
    np.testing.assert_allclose(
        table[["platform_x_mm", "platform_y_mm"]], -spline(table["t_s"])[:, :2], atol=1e-5
    )
    lengths = table[[f"l{i}_mm" for i in range(1, 5)]].to_numpy()
    robot = load_robot(robot_path)
    np.testing.assert_allclose(lengths[0], home_lengths(robot), atol=1e-5)
    assert (table[[f"enc{i}" for i in range(1, 5)]].iloc[0] == 0).all()
    assert table[[f"enc{i}" for i in range(1, 5)]].dtypes.map(pd.api.types.is_integer_dtype).all()

    summary = json.loads((tmp_path / "S1" / "cables.json").read_text())
    assert summary["verdict"] == "pass" and summary["subject"] == "T01"
    assert set(summary["provenance"]["inputs"]) == {"plan", "robot"}
    assert summary["limits"]["tension_N"]["margin"] > 0
    gap = summary["limits"]["cable_clearance_mm"]
    assert set(gap) == {"observed_min", "limit", "margin", "pair", "t_s"}
    assert gap["limit"] == 20.0 and gap["margin"] == pytest.approx(gap["observed_min"] - 20.0)
    assert gap["pair"] in ([1, 4], [2, 3])  # the pairs that cross, one layer apart
    assert "clearance" in result["text"]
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
    first = int(np.argmin(schedule.tension.feasible))
    with pytest.raises(InputError) as info:
        check_schedule(robot, schedule, source="p.json")
    message = str(info.value)
    assert "\n" not in message and message.startswith("p.json: ")
    found = re.search(
        r"cable ([1-4]) tension (\d+\.\d\d) N is outside 20–600 N \(margin (-[\d.e-]+) N\) at "
        r"t = (\d+\.\d{3}) s under the external wrench corner \(fx ([+-]150) N, fy ([+-]150) N, "
        r"mz ([+-]10) N·m\)",
        message,
    )
    assert found, message
    assert float(found[4]) == pytest.approx(schedule.table["t_s"][first], abs=5e-4)
    # the named corner, recomputed: f_m + A⁺ (w_c − A f_m) outside the bounds by the margin
    cable = int(found[1]) - 1
    corner = np.array([float(found[5]), float(found[6]), 1000.0 * float(found[7])])
    pose = schedule.table[["platform_x_mm", "platform_y_mm"]].to_numpy()[first]
    a = structure_matrix(robot, np.array([pose[0], pose[1], 0.0]))[0]
    accel = -sample_plan(plan, 100.0)[3][first, :2]
    wrench = np.array([*(robot.moving_mass_kg * accel * 1e-3), 0.0]) - corner
    tension = closest_to_mid(a[None], wrench[None], 310.0)[0, cable]
    assert float(found[2]) == pytest.approx(tension, abs=0.006)
    assert float(found[3]) == pytest.approx(min(tension - 20.0, 600.0 - tension), rel=0.006)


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


# ------------------------------------------------------------------ the paper's case, smooth


@pytest.fixture(scope="module")
def paper_plan(tmp_path_factory) -> dict:
    """The paper's §3.3 case: a'x 78 mm, a'y 102.5 mm, H 1100 mm, T 40 s."""
    folder = tmp_path_factory.mktemp("paper-plan")
    argv = ["plan", "--ax", "78", "--ay", "102.5", "--leg-length", "1100", "--duration", "40"]
    assert main([*argv, "--out", str(folder)]) == 0
    return json.loads((folder / "plan.json").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def paper_schedule(robot, paper_plan):
    samples = sample_plan(paper_plan, 1000.0)
    return samples, compute_schedule(robot, *samples)


def test_tension_rates_are_continuous_on_the_paper_case(paper_schedule):
    (t_s, *_), schedule = paper_schedule
    tensions = schedule.table[[f"f{i}_N" for i in range(1, 5)]].to_numpy()
    rate = np.diff(tensions, axis=0) / np.diff(t_s)[:, None]  # N/s between samples
    jump = np.abs(np.diff(rate, axis=0)).max(axis=0)  # largest one-sample change of df/dt
    peak = np.abs(rate).max(axis=0)
    assert peak.min() > 1.0  # the tensions do change
    assert (jump <= 2e-3 * peak).all(), jump / peak


def test_paper_case_worst_corner_tensions_within_bounds(robot, paper_schedule):
    (t_s, position, _, acceleration), schedule = paper_schedule
    limits = check_schedule(robot, schedule)["tension_N"]
    assert 20.0 < limits["worst_case_min"] and limits["worst_case_max"] < 600.0
    assert limits["worst_case_min"] == pytest.approx(202.9, abs=1.0)
    assert limits["worst_case_max"] == pytest.approx(392.4, abs=1.0)
    # recomputed independently on every 50th sample: point-model structure matrix, SVD pinv
    k = np.arange(0, t_s.size, 50)
    platform = np.column_stack([-position[k, :2], np.zeros(k.size)])
    attach = platform[:, None, :] + robot.platform_points_mm
    u = robot.frame_points_mm - attach
    u /= np.linalg.norm(u, axis=2, keepdims=True)
    arm = robot.platform_points_mm[:, 0] * u[..., 1] - robot.platform_points_mm[:, 1] * u[..., 0]
    structure = np.stack([u[..., 0], u[..., 1], arm], axis=1)
    inertia = np.column_stack(
        [-robot.moving_mass_kg * acceleration[k, :2] * 1e-3, np.zeros(k.size)]
    )
    corners = np.stack(
        [closest_to_mid(structure, inertia - corner, 310.0) for corner in robot.wrench_corners],
        axis=2,
    )
    np.testing.assert_allclose(schedule.tension.corner_tensions_N[k], corners, atol=1e-8)
    assert corners.min() >= 20.0 and corners.max() <= 600.0


# --------------------------------------------------------- point model, rigid cables: unchanged


def point_model(robot: Robot, pose, rate, accel) -> tuple[np.ndarray, ...]:
    """Today's formulas written out: l = |a − B|, l̇ = u_B·Ḃ, l̈ = (|Ḃ|² − l̇²)/l + u_B·B̈."""
    cos, sin = np.cos(pose[:, 2])[:, None], np.sin(pose[:, 2])[:, None]
    b = robot.platform_points_mm
    rb = np.stack([cos * b[:, 0] - sin * b[:, 1], sin * b[:, 0] + cos * b[:, 1]], axis=2)
    w, dw = rate[:, 2:3], accel[:, 2:3]
    attach = pose[:, None, :2] + rb
    velocity = rate[:, None, :2] + w[..., None] * np.stack([-rb[..., 1], rb[..., 0]], axis=2)
    accel_b = (
        accel[:, None, :2]
        + dw[..., None] * np.stack([-rb[..., 1], rb[..., 0]], axis=2)
        - (w**2)[..., None] * rb
    )
    d = robot.frame_points_mm[None, :, :2] - attach
    dz = robot.frame_points_mm[:, 2] - robot.platform_points_mm[:, 2]
    length = np.sqrt((d**2).sum(axis=2) + dz**2)
    toward_b = -d / length[..., None]  # horizontal part of the unit vector a -> B
    speed = (toward_b * velocity).sum(axis=2)
    acc = ((velocity**2).sum(axis=2) - speed**2) / length + (toward_b * accel_b).sum(axis=2)
    return length, speed, acc


def test_zero_radius_and_rigid_cables_reproduce_the_point_model(robot_data, robot, tmp_path):
    t = np.linspace(0.0, 6.0, 301)
    pose, rate, accel = pose_path(t)
    length, speed, acc = point_model(robot, pose, rate, accel)
    np.testing.assert_allclose(inverse_kinematics(robot, pose), length, rtol=1e-13)
    np.testing.assert_allclose(cable_rates(robot, pose, rate), speed, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(
        cable_accelerations(robot, pose, rate, accel), acc, rtol=1e-10, atol=1e-10
    )
    # a robot file without the new keys is today's file: the same schedule, bit for bit
    new_keys = (
        "pulley_radius_mm",
        "pulley_entry_deg",
        "pulley_wrap",
        "cable_axial_stiffness_N",
        "cable_diameter_mm",
        "min_cable_clearance_mm",
    )
    old = {k: v for k, v in robot_data.items() if k not in new_keys}
    old_robot = robot_from_dict(old, source="old.yaml")
    assert old_robot.pulley_radius_mm == 0 and old_robot.cable_axial_stiffness_N is None
    plan = json.loads((write_plan(tmp_path) / "plan.json").read_text())
    samples = sample_plan(plan, 100.0)
    new, before = compute_schedule(robot, *samples).table, compute_schedule(old_robot, *samples)
    before = before.table
    for prefix in ("l", "lc", "dl", "theta", "enc", "ddl"):
        columns = [c for c in new.columns if re.fullmatch(rf"{prefix}\d_.*|{prefix}\d", c)]
        np.testing.assert_array_equal(new[columns], before[columns])
    lengths = new[[f"l{i}_mm" for i in range(1, 5)]].to_numpy()
    np.testing.assert_array_equal(new[[f"lc{i}_mm" for i in range(1, 5)]].to_numpy(), lengths)
    per_turn = math.hypot(2 * math.pi * robot.drum_radius_mm, robot.groove_pitch_mm)
    pose = np.column_stack([-samples[1][:, :2], np.zeros(len(new))])
    home = point_model(robot, np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)))[0]
    np.testing.assert_allclose(lengths, point_model(robot, pose, pose * 0, pose * 0)[0], rtol=1e-13)
    theta = new[[f"theta{i}_rad" for i in range(1, 5)]].to_numpy()
    np.testing.assert_allclose(theta, 2 * math.pi * (lengths - home) / per_turn, atol=1e-11)


# ------------------------------------------------------------------------------ cable stretch


def test_paid_out_lengths_follow_from_length_and_tension(robot_data, tmp_path):
    stiffness = 5e4  # a soft cable: about 5 mm of stretch at 300 N over 830 mm
    robot = robot_with(robot_data, cable_axial_stiffness_N=stiffness)
    plan = json.loads((write_plan(tmp_path) / "plan.json").read_text())
    table = compute_schedule(robot, *sample_plan(plan, 100.0)).table
    lengths = table[[f"l{i}_mm" for i in range(1, 5)]].to_numpy()
    tensions = table[[f"f{i}_N" for i in range(1, 5)]].to_numpy()
    paid_out = table[[f"lc{i}_mm" for i in range(1, 5)]].to_numpy()
    np.testing.assert_allclose(paid_out, lengths / (1 + tensions / stiffness), rtol=1e-14)
    assert (lengths - paid_out).min() > 3.0
    # drum zero: the unstretched home length at rest, 310 N on every cable of the default robot
    home = home_lengths(robot) / (1 + 310.0 / stiffness)
    per_turn = math.hypot(2 * math.pi * robot.drum_radius_mm, robot.groove_pitch_mm)
    theta = table[[f"theta{i}_rad" for i in range(1, 5)]].to_numpy()
    np.testing.assert_allclose(theta, 2 * math.pi * (paid_out - home) / per_turn, atol=1e-10)
    rigid = compute_schedule(robot_with(robot_data), *sample_plan(plan, 100.0)).table
    np.testing.assert_array_equal(table["l1_mm"], rigid["l1_mm"])  # geometry does not stretch


# ------------------------------------------------------------------------------ guide pulleys


def pulley_data(robot_data: dict, radius_mm: float = 25.0) -> dict:
    return {**copy.deepcopy(robot_data), "pulley_radius_mm": radius_mm}


def tangent_by_search(centre, attach, radius, sense, entry_rad) -> tuple[float, np.ndarray]:
    """Cable length and leaving point by a numeric search: the roots θ of the tangency condition
    (T − C)·(B − T) = 0 on a fine grid of θ, refined by bisection, keeping the one whose
    direction of travel points at B."""
    grid = np.linspace(0.0, 2 * np.pi, 20001)

    def tangency(theta):
        point = centre + radius * np.stack([np.cos(theta), np.sin(theta)], axis=-1)
        return ((point - centre) * (attach - point)).sum(axis=-1)

    values = tangency(grid)
    roots = []
    for k in np.flatnonzero(np.sign(values[:-1]) != np.sign(values[1:])):
        lo, hi = grid[k], grid[k + 1]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if np.sign(tangency(lo)) == np.sign(tangency(mid)) else (lo, mid)
        roots.append(0.5 * (lo + hi))
    chosen = []
    for theta in roots:
        point = centre + radius * np.array([np.cos(theta), np.sin(theta)])
        travel = sense * np.array([-np.sin(theta), np.cos(theta)])
        if travel @ (attach - point) > 0:
            chosen.append((theta, point))
    assert len(chosen) == 1
    theta, point = chosen[0]
    wrap = (sense * (theta - entry_rad)) % (2 * np.pi)
    return radius * wrap + np.linalg.norm(attach - point), point


def test_pulley_lengths_match_a_numeric_tangent_search(robot_data):
    robot = robot_from_dict(pulley_data(robot_data), source="pulleys.yaml")
    poses = workspace_poses(12, seed=11)
    lengths = inverse_kinematics(robot, poses)
    structure = structure_matrix(robot, poses)
    sense = {"ccw": 1.0, "cw": -1.0}
    for n, pose in enumerate(poses):
        rot = np.array([[np.cos(pose[2]), -np.sin(pose[2])], [np.sin(pose[2]), np.cos(pose[2])]])
        for i in range(4):
            attach = pose[:2] + rot @ robot_data["platform_points_mm"][i][:2]
            centre = np.array(robot_data["frame_points_mm"][i][:2])
            length, point = tangent_by_search(
                centre,
                attach,
                25.0,
                sense[robot_data["pulley_wrap"][i]],
                math.radians(robot_data["pulley_entry_deg"][i]),
            )
            assert lengths[n, i] == pytest.approx(length, abs=1e-7)
            direction = (point - attach) / np.linalg.norm(point - attach)
            np.testing.assert_allclose(structure[n, :2, i], direction, atol=1e-9)
            arm = rot @ robot_data["platform_points_mm"][i][:2]
            assert structure[n, 2, i] == pytest.approx(
                arm[0] * direction[1] - arm[1] * direction[0], abs=1e-6
            )


def test_pulley_rates_accelerations_and_forward_kinematics(robot_data):
    robot = robot_from_dict(pulley_data(robot_data, 30.0), source="pulleys.yaml")
    t = np.linspace(0.0, 6.0, 301)
    pose, rate, accel = pose_path(t)
    step = 1e-3
    after = inverse_kinematics(robot, pose_path(t + step)[0])
    before = inverse_kinematics(robot, pose_path(t - step)[0])
    here = inverse_kinematics(robot, pose)
    np.testing.assert_allclose(
        cable_rates(robot, pose, rate), (after - before) / (2 * step), atol=1e-4
    )
    np.testing.assert_allclose(
        cable_accelerations(robot, pose, rate, accel),
        (after - 2 * here + before) / step**2,
        atol=1e-3,
    )
    poses = workspace_poses(500)
    found, residual = forward_kinematics(robot, inverse_kinematics(robot, poses))
    assert np.abs(found[:, :2] - poses[:, :2]).max() < 1e-6 and np.abs(residual).max() < 1e-6


def test_pulley_schedule_through_the_stage(tmp_path, robot_data):
    data = pulley_data(robot_data, 20.0)
    data["cable_axial_stiffness_N"] = 2e5
    robot_path = write_robot(tmp_path / "robot.yaml", data)
    out = tmp_path / "S1" / "cables.csv"
    run_cables(write_plan(tmp_path / "plan"), robot_path, out, settings(100.0))
    table = pd.read_csv(out)
    summary = json.loads(out.with_suffix(".json").read_text())
    assert summary["cable_model"]["pulley_radius_mm"] == 20.0
    assert summary["forward_kinematics_max_error_mm"] < 1e-6
    # home, cable 1: ccw from its entry angle 180° to the tangent ψ − α (124.1°), then the tangent
    reach = math.hypot(700.0, 450.0)
    theta = math.atan2(450.0, 700.0) - math.acos(20.0 / reach)
    home = 20.0 * ((theta - math.pi) % (2 * math.pi)) + math.sqrt(reach**2 - 20.0**2)
    assert math.degrees((theta - math.pi) % (2 * math.pi)) == pytest.approx(124.1, abs=0.05)
    assert table["l1_mm"][0] == pytest.approx(home, abs=1e-5)
    # the drums' zero is the unstretched home length at rest (this plan starts moving)
    lc_home = np.array(summary["cable_model"]["home_paid_out_mm"])
    np.testing.assert_allclose(lc_home, home / (1 + 310.0 / 2e5), rtol=1e-12)


def test_wrap_passing_the_entry_point_is_refused(robot_data, tmp_path):
    data = pulley_data(robot_data, 20.0)
    home_theta = math.atan2(450, 700) - math.acos(20.0 / 832.16584885)  # cable 1's tangent
    data["pulley_entry_deg"] = [math.degrees(home_theta) - 0.2, 180.0, 0.0, 0.0]
    robot = robot_from_dict(data, source="wrap.yaml")
    plan = json.loads((write_plan(tmp_path) / "plan.json").read_text())
    schedule = compute_schedule(robot, *sample_plan(plan, 100.0))
    with pytest.raises(
        InputError, match=r"cable 1 wrap on its guide pulley passes its entry point"
    ):
        check_schedule(robot, schedule, source="p.json")


# --------------------------------------------------------------------------------- clearance


def brute_force_distance(p1, q1, p2, q2, n: int = 201) -> float:
    """Minimum distance between two segments by sampling both, then sampling again around the
    best pair of parameters."""
    lo1 = lo2 = 0.0
    width = 1.0
    best = np.inf
    for _ in range(4):
        s = np.clip(lo1 + width * np.linspace(0, 1, n), 0, 1)
        t = np.clip(lo2 + width * np.linspace(0, 1, n), 0, 1)
        a = p1 + s[:, None] * (q1 - p1)
        b = p2 + t[:, None] * (q2 - p2)
        dist = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
        i, j = np.unravel_index(np.argmin(dist), dist.shape)
        best = min(best, dist[i, j])
        width *= 4.0 / n
        lo1, lo2 = s[i] - width / 2, t[j] - width / 2
    return float(best)


def test_segment_distances_match_brute_force_sampling():
    rng = np.random.default_rng(5)
    start = rng.uniform(-100, 100, (12, 4, 3))
    end = rng.uniform(-100, 100, (12, 4, 3))
    end[0, 1] = start[0, 1] + 0.5 * (end[0, 0] - start[0, 0])  # parallel to segment 0
    start[1, 2] = end[1, 0] + [0.0, 0.0, 3.0]  # an end 3 mm above another's end
    start[2, 3] = 0.5 * (start[2, 0] + end[2, 0]) + [0.0, 0.0, 1e-3]  # all but touching
    distances = segment_distances(start, end)
    for n in range(start.shape[0]):
        for column, (i, j) in enumerate(PAIRS):
            expected = brute_force_distance(start[n, i], end[n, i], start[n, j], end[n, j])
            assert distances[n, column] <= expected + 1e-9
            assert distances[n, column] == pytest.approx(expected, abs=1e-6)


def test_clearance_of_the_default_robot_and_its_limit(robot_data, robot, tmp_path):
    plan = json.loads((write_plan(tmp_path) / "plan.json").read_text())
    samples = sample_plan(plan, 100.0)
    schedule = compute_schedule(robot, *samples)
    gap = check_schedule(robot, schedule)["cable_clearance_mm"]
    # brute force on a few samples: segments a_i -> B_i, less the 2 mm diameter
    k = np.arange(0, len(samples[0]), 100)
    attach = robot.platform_points_mm + np.column_stack([-samples[1][k, :2], 0 * k])[:, None, :]
    brute = np.array(
        [
            [
                brute_force_distance(
                    robot.frame_points_mm[i], attach[m, i], robot.frame_points_mm[j], attach[m, j]
                )
                - 2.0
                for i, j in PAIRS
            ]
            for m in range(k.size)
        ]
    )
    np.testing.assert_allclose(schedule.clearance_mm[k], brute, atol=1e-6)
    assert gap["observed_min"] == pytest.approx(58.0, abs=1e-6)  # two layers, 60 mm apart
    assert gap["observed_min"] == pytest.approx(schedule.clearance_mm.min(), abs=1e-12)
    assert gap["margin"] == pytest.approx(38.0, abs=1e-6) and gap["limit"] == 20.0
    pair = PAIRS[int(np.argmin(schedule.clearance_mm.min(axis=0)))]
    assert gap["pair"] == [pair[0] + 1, pair[1] + 1]
    # not enforced without a limit; refused below it
    free = robot_with(robot_data, min_cable_clearance_mm=None)
    unlimited = check_schedule(free, compute_schedule(free, *samples))["cable_clearance_mm"]
    assert unlimited["limit"] is None and unlimited["margin"] is None
    strict = robot_with(robot_data, min_cable_clearance_mm=70.0)
    with pytest.raises(
        InputError,
        match=r"cables [1-4] and [1-4] clearance 58\.0 mm is below min_cable_clearance_mm 70 mm "
        r"at t = 0\.000 s",
    ):
        check_schedule(strict, compute_schedule(strict, *samples), source="p.json")


# ----------------------------------------------------------------- bad input in the robot file


def _raised_frame(data: dict) -> None:
    data["frame_points_mm"][1][2] = 90.0  # cable 2 no longer horizontal


@pytest.mark.parametrize(
    ("change", "words"),
    [
        (
            lambda d: (d.update(pulley_radius_mm=20.0), _raised_frame(d)),
            ("pulley_radius_mm", "cable 2", "horizontal"),
        ),
        (
            lambda d: d.update(pulley_entry_deg=[180.0, 180.0, 0.0]),
            ("pulley_entry_deg", "too short"),
        ),
        (
            lambda d: d.update(pulley_wrap=["ccw", "cw", "clockwise", "cw"]),
            ("pulley_wrap[2]", "clockwise"),
        ),
        (lambda d: d.update(cable_axial_stiffness_N=-1e5), ("cable_axial_stiffness_N",)),
        (lambda d: d.update(cable_diameter_mm=-2.0), ("cable_diameter_mm",)),
        (
            lambda d: d.update(cable_diameter_mm=None),
            ("min_cable_clearance_mm", "cable_diameter_mm"),
        ),
        (
            lambda d: (d.update(pulley_radius_mm=20.0), d.pop("pulley_wrap")),
            ("pulley_wrap", "required when pulley_radius_mm"),
        ),
    ],
    ids=[
        "pulleys-with-sloping-cable",
        "entry-angles-wrong-length",
        "unknown-wrap-word",
        "negative-stiffness",
        "negative-diameter",
        "clearance-limit-without-diameter",
        "pulleys-without-wrap",
    ],
)
def test_bad_cable_model_is_refused_in_one_line(tmp_path, robot_data, capsys, change, words):
    data = copy.deepcopy(robot_data)
    change(data)
    robot_path = tmp_path / "robot.yaml"
    robot_path.write_text(yaml.safe_dump(data), encoding="utf-8")
    out = tmp_path / "results" / "S1" / "cables.csv"
    plan_dir = write_plan(tmp_path / "plan", duration_s=5.0)
    argv = ["cables", str(plan_dir), "--robot", str(robot_path), "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and str(robot_path) in err
    for word in words:
        assert word in err, err
    assert not (tmp_path / "results").exists()


def test_rank_deficient_structure_is_singular_and_never_feasible():
    """A structure matrix of rank 2 (every moment arm zero: the cables all pass through the
    attachment centre) cannot hold the platform's yaw: flagged singular, no null space, infeasible
    whatever the bounds, and the tensions still finite."""
    ux = np.array([1.0, -1.0, 1.0, -1.0]) / math.sqrt(2)
    uy = np.array([1.0, 1.0, -1.0, -1.0]) / math.sqrt(2)
    full = np.array([ux, uy, [1.0, -1.0, -1.0, 1.0]])
    structure = np.stack([full, np.array([ux, uy, np.zeros(4)])])
    dist = distribute_tensions(structure, np.zeros((2, 3)), (0.0, 1e9))
    assert dist.singular.tolist() == [False, True]
    assert dist.feasible.tolist() == [True, False]
    assert np.all(dist.null_space[1] == 0.0) and np.isfinite(dist.tensions_N).all()
    # the regular sample's null space is A's (unit norm, components summing to >= 0)
    h = dist.null_space[0]
    assert abs(np.linalg.norm(h) - 1.0) < 1e-12 and h.sum() >= 0
    assert np.abs(full @ h).max() < 1e-12


@pytest.mark.parametrize("block", [1, 7])
def test_blocks_of_samples_give_the_same_schedule(monkeypatch, robot, block):
    """Schedules and forward kinematics are computed in blocks of samples; a sample's result
    does not depend on the block it falls in (to rounding)."""
    t = np.linspace(0.0, 4.0, 60)
    pose, rate, accel = pose_path(t)
    path = [np.column_stack([-x[:, 0], -x[:, 1], np.zeros(len(x))]) for x in (pose, rate, accel)]
    before = compute_schedule(robot, t, *path)
    monkeypatch.setattr("waistmodel.cables.kinematics.BLOCK", block)
    after = compute_schedule(robot, t, *path)
    np.testing.assert_allclose(after.table.to_numpy(), before.table.to_numpy(), rtol=1e-12)
    np.testing.assert_allclose(
        after.tension.corner_tensions_N, before.tension.corner_tensions_N, rtol=1e-12
    )
