"""No value switches a safety limit off, and no verdict passes on a NaN (issue 28, item 1).

Every number of the robot file and of the config is finite and within ±1e9 (NaN, ±inf, 1e308,
a 400-digit integer and a boolean are refused with one line naming the key), parametrised over
the schemas' numeric keys; every check of the cable schedule fails closed on a NaN sample or a NaN
limit; the robust verdict needs every margin to be a number that holds.
"""

import copy
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from waistmodel.cables.corners import robust_verdict, smallest_margin
from waistmodel.cables.limits import LIMIT_KEYS, check_schedule, limits_hold
from waistmodel.cables.robotfile import load_robot, robot_from_dict
from waistmodel.cables.schedule import compute_schedule
from waistmodel.cli import main
from waistmodel.errors import InputError
from waistmodel.plan.optimize import Constraints
from waistmodel.settings import SCHEMA_PATH, SCHEMAS_DIR, config_problems, stage_settings

ROOT = Path(__file__).resolve().parents[1]
ROBOT_FILE = ROOT / "config" / "robot.yaml"
ROBOT_DATA = yaml.safe_load(ROBOT_FILE.read_text(encoding="utf-8"))
ROBOT_SCHEMA = json.loads((SCHEMAS_DIR / "robot.schema.json").read_text(encoding="utf-8"))
CONFIG_SCHEMA = json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))
CONFIG = yaml.safe_load((ROOT / "config" / "config.yaml").read_text(encoding="utf-8"))

BAD_NUMBERS = [float("nan"), float("inf"), float("-inf"), 1e308, -1e308, 10**400]


def _resolve(spec: dict) -> dict:
    while "$ref" in spec:
        ref = spec["$ref"].split("/")[-1]
        spec = {**ROBOT_SCHEMA["$defs"][ref], **{k: v for k, v in spec.items() if k != "$ref"}}
    return spec


def _numeric(spec: dict) -> bool:
    kinds = spec.get("type")
    kinds = [kinds] if isinstance(kinds, str) else list(kinds or [])
    return "number" in kinds or "integer" in kinds


def _number_paths(spec: dict, value, path: tuple) -> list[tuple]:
    """Every place of ``value`` where the robot schema ``spec`` asks for a number (an absent or
    null optional number counts: NaN there must be refused too)."""
    spec = _resolve(spec)
    if _numeric(spec):
        return [path]
    if isinstance(value, list) and isinstance(spec.get("items"), dict):
        items = _resolve(spec["items"])
        return [p for k, v in enumerate(value) for p in _number_paths(items, v, (*path, k))]
    if isinstance(value, dict):
        properties = spec.get("properties") or {}
        extra = spec.get("additionalProperties")
        paths = []
        for key, item in value.items():
            sub = properties.get(key) or (extra if isinstance(extra, dict) else {})
            paths += _number_paths(sub, item, (*path, key))
        return paths
    return []


def _robot_number_paths() -> list[tuple]:
    data = copy.deepcopy(ROBOT_DATA)
    for key in ROBOT_SCHEMA["properties"]:
        data.setdefault(key, None)  # every optional key of the schema, too
    return _number_paths(ROBOT_SCHEMA, data, ())


ROBOT_PATHS = _robot_number_paths()


def _path_text(path: tuple) -> str:
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def _set(data: dict, path: tuple, value) -> dict:
    node = data
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = value
    return data


def test_the_robot_paths_cover_every_numeric_key_of_the_schema():
    tops = {path[0] for path in ROBOT_PATHS}
    numeric_tops = {
        key
        for key, spec in ROBOT_SCHEMA["properties"].items()
        if _number_paths(spec, copy.deepcopy(ROBOT_DATA.get(key)), (key,))
    }
    assert tops == numeric_tops
    assert {"max_cable_speed_mm_s", "platform_markers_mm", "frame_points_mm"} <= tops
    assert ("platform_markers_mm", "PLT_C", 1) in ROBOT_PATHS
    assert ("external_wrench", "mz_Nm", 1) in ROBOT_PATHS


@pytest.mark.parametrize("path", ROBOT_PATHS, ids=_path_text)
def test_every_robot_number_is_finite_and_in_range(path):
    robot_from_dict(copy.deepcopy(ROBOT_DATA), "config/robot.yaml")  # the file itself passes
    key = _path_text(path)
    for bad in [*BAD_NUMBERS, True]:
        data = _set(copy.deepcopy(ROBOT_DATA), path, bad)
        with pytest.raises(InputError) as caught:
            robot_from_dict(data, "config/robot.yaml")
        message = str(caught.value)
        assert message.startswith("config/robot.yaml: ") and "\n" not in message
        assert key in message, message
        if isinstance(bad, float) and not math.isfinite(bad):
            assert f"{key} is {bad}; give a finite number" in message
        elif bad is not True:
            assert "within ±1e+09" in message or "maximum" in message


def test_a_nan_speed_limit_names_the_key_and_its_unit():
    data = _set(copy.deepcopy(ROBOT_DATA), ("max_cable_speed_mm_s",), float("nan"))
    with pytest.raises(InputError, match="max_cable_speed_mm_s is nan; give a finite number in "):
        robot_from_dict(data, "config/robot.yaml")
    data = _set(copy.deepcopy(ROBOT_DATA), ("encoder_counts_per_rev",), 10**400)
    with pytest.raises(InputError, match="encoder_counts_per_rev is a 401-digit integer"):
        robot_from_dict(data, "config/robot.yaml")


def test_a_nan_robot_file_stops_the_cables_command_in_one_line(tmp_path, capfd):
    text = ROBOT_FILE.read_text(encoding="utf-8")
    text = text.replace("max_cable_speed_mm_s: 300.0", "max_cable_speed_mm_s: .nan")
    assert ".nan" in text
    robot = tmp_path / "robot.yaml"
    robot.write_text(text, encoding="utf-8")
    code = main(["cables", str(tmp_path), "--robot", str(robot), "--out", str(tmp_path / "c.csv")])
    err = capfd.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "Traceback" not in err
    assert (
        f"{robot}: " in err and "max_cable_speed_mm_s is nan; give a finite number in mm/s" in err
    )
    assert not (tmp_path / "c.csv").exists()


def test_a_nan_platform_marker_never_reaches_the_svd(tmp_path):
    text = ROBOT_FILE.read_text(encoding="utf-8")
    text = text.replace("PLT_C: [100.0, 0.0, 180.0]", "PLT_C: [100.0, .nan, 180.0]")
    robot = tmp_path / "robot.yaml"
    robot.write_text(text, encoding="utf-8")
    with pytest.raises(InputError, match=r"platform_markers_mm\.PLT_C\[1\] is nan"):
        load_robot(robot)


CONFIG_KEYS = [
    (section, key)
    for section, spec in CONFIG_SCHEMA["properties"].items()
    if spec.get("type") == "object"
    for key, item in spec["properties"].items()
    if _numeric(item)
]


def test_the_config_keys_are_the_schemas_numbers():
    assert ("cables", "control_rate_hz") in CONFIG_KEYS and ("model", "r2_min") in CONFIG_KEYS
    assert len(CONFIG_KEYS) >= 30


@pytest.mark.parametrize(("section", "key"), CONFIG_KEYS, ids=[f"{s}.{k}" for s, k in CONFIG_KEYS])
def test_every_config_number_is_finite_and_in_range(section, key):
    assert config_problems(copy.deepcopy(CONFIG)) == []
    for bad in [*BAD_NUMBERS, True]:
        config = copy.deepcopy(CONFIG)
        config[section][key] = bad
        found = config_problems(config)
        assert found and all(line.startswith(f"{section}.{key}: ") for line in found), found
        with pytest.raises(InputError, match=f"{key}: ") as caught:
            stage_settings(section, {key: bad})
        assert "\n" not in str(caught.value)
        if isinstance(bad, float) and not math.isfinite(bad):
            assert any("is not a finite number" in line for line in found)


# -------------------------------------------------------------------- the schedule fails closed
@pytest.fixture(scope="module")
def robot():
    return load_robot(ROBOT_FILE)


@pytest.fixture(scope="module")
def schedule(robot):
    """A small ellipse at 100 Hz (2 s): every limit holds."""
    t_s = np.arange(201) / 100.0
    phase = np.pi * t_s
    position = np.column_stack([30 * np.cos(phase), 40 * np.sin(phase), 0 * t_s])
    velocity = np.column_stack([-30 * np.pi * np.sin(phase), 40 * np.pi * np.cos(phase), 0 * t_s])
    accel = np.column_stack(
        [-30 * np.pi**2 * np.cos(phase), -40 * np.pi**2 * np.sin(phase), 0 * t_s]
    )
    return compute_schedule(robot, t_s, position, velocity, accel)


def test_a_clean_schedule_passes_with_every_margin_met(robot, schedule):
    limits = check_schedule(robot, schedule, source="plan")
    assert set(LIMIT_KEYS) <= set(limits) and limits_hold(limits)
    assert check_schedule(robot, schedule, strict=False)["violation"] is None
    assert limits["cable_speed_mm_s"]["margin"] > 0 and limits["tension_N"]["margin"] > 0


def _with_nan(array: np.ndarray, where=(57, 2)) -> np.ndarray:
    out = np.array(array, dtype=float, copy=True)
    out[where] = np.nan
    return out


@pytest.mark.parametrize(
    ("field", "words"),
    [
        ("lengths_mm", "length nan mm"),
        ("rates_mm_s", "speed nan"),
        ("accels_mm_s2", "acceleration nan"),
        ("clearance_mm", "clearance nan"),
    ],
)
def test_a_nan_sample_fails_every_check(robot, schedule, field, words):
    broken = dataclasses.replace(schedule, **{field: _with_nan(getattr(schedule, field))})
    with pytest.raises(InputError, match=words) as caught:
        check_schedule(robot, broken, source="plan")
    assert "t = 0.570 s" in str(caught.value)
    record = check_schedule(robot, broken, source="plan", strict=False)
    assert record["violation"] is not None and not limits_hold(record)


def test_nan_tensions_fail(robot, schedule):
    tension = dataclasses.replace(
        schedule.tension, tensions_N=_with_nan(schedule.tension.tensions_N)
    )
    broken = dataclasses.replace(schedule, tension=tension)
    with pytest.raises(InputError, match="tension"):
        check_schedule(robot, broken, source="plan")


@pytest.mark.parametrize(
    "field",
    [
        "max_cable_speed_mm_s",
        "max_cable_accel_mm_s2",
        "cable_length_min_mm",
        "cable_length_max_mm",
        "min_cable_clearance_mm",
    ],
)
def test_a_nan_limit_fails(robot, schedule, field):
    broken_robot = dataclasses.replace(robot, **{field: float("nan")})
    with pytest.raises(InputError):
        check_schedule(broken_robot, schedule, source="plan")
    record = check_schedule(broken_robot, schedule, source="plan", strict=False)
    assert record.pop("violation") is not None and not limits_hold(record)


def test_a_limits_record_with_nan_or_missing_margins_does_not_hold(robot, schedule):
    limits = check_schedule(robot, schedule)
    assert limits_hold(limits)
    for key in LIMIT_KEYS:
        broken = copy.deepcopy(limits)
        broken[key]["margin"] = float("nan")
        if key == "cable_clearance_mm":
            broken[key]["limit"] = 20.0
        assert not limits_hold(broken), key
        missing = copy.deepcopy(limits)
        del missing[key]
        assert not limits_hold(missing), key
    not_enforced = copy.deepcopy(limits)
    not_enforced["cable_clearance_mm"].update(limit=None, margin=None)
    assert limits_hold(not_enforced)
    not_enforced["cable_clearance_mm"]["observed_min"] = float("nan")
    assert not limits_hold(not_enforced)


def test_the_robust_verdict_fails_on_a_nan_margin(robot, schedule):
    limits = check_schedule(robot, schedule)
    good = {"ax_mm": 60.0, "ay_mm": 80.0, "verdict": "pass", "reason": None, "limits": limits}
    assert robust_verdict(limits, [good, dict(good, ax_mm=61.0)])["verdict"] == "pass"
    nan_limits = copy.deepcopy(limits)
    nan_limits["cable_speed_mm_s"].update(limit=float("nan"), margin=float("nan"))
    bad = dict(good, ax_mm=62.0, limits=nan_limits)
    verdict = robust_verdict(limits, [good, bad])
    assert verdict["verdict"] == "fail" and verdict["corners_failed"] == 1
    assert verdict["worst_corner"]["ax_mm"] == 62.0 and verdict["worst_limit"] == "cable_speed_mm_s"
    assert robust_verdict(nan_limits, [good])["verdict"] == "fail"  # the mean's record, too
    assert smallest_margin(nan_limits)[0] == "cable_speed_mm_s"
    assert smallest_margin({})[0] is None


def test_plan_constraints_never_hold_on_nan():
    constraints = Constraints(
        h_lo_mm=850.0, h_hi_mm=1250.0, alpha_max_rad=0.39, max_speed_mm_s=200.0
    )
    table = {
        "valid": np.ones(3, bool),
        "h_min": np.array([900.0, np.nan, 900.0]),
        "h_max": np.array([1200.0, 1200.0, 1200.0]),
        "alpha_max": np.array([0.2, 0.2, 0.2]),
        "speed_max_mm_s": np.array([100.0, 100.0, np.nan]),
    }
    assert constraints.feasible(table).tolist() == [True, False, False]
    with pytest.raises(InputError, match="max_speed_mm_s"):
        Constraints(h_lo_mm=850.0, h_hi_mm=1250.0, alpha_max_rad=0.39, max_speed_mm_s=math.nan)


def test_one_argument_beyond_the_bound_says_so():
    from waistmodel.settings import check_param

    assert check_param("leg_length_mm", 9.0e8, "mm", exclusiveMinimum=0) == 9.0e8
    for bad, shown in ((1e308, r"1e\+308"), (10**400, "a 401-digit integer")):
        with pytest.raises(InputError, match=f"got {shown} \\(beyond ±1e\\+09\\)$"):
            check_param("leg_length_mm", bad, "mm", exclusiveMinimum=0)


def test_model_quality_and_plausibility_fail_closed_on_nan():
    from waistmodel.model.quality import implausible_motion, model_quality

    settings = stage_settings("model")
    params = {"amplitude_x_mm": 70.0, "amplitude_y_mm": 90.0, "omega_hz": 0.25}
    assert implausible_motion(params, settings) is None
    for key in params:
        assert implausible_motion({**params, key: math.nan}, settings) is not None, key
    unit = {**params, "cycles_kept": 12, "cycles_complete": 13}
    ci = {"amplitude_x_mm": [68.0, 72.0], "amplitude_y_mm": [88.0, 92.0]}
    assert not model_quality(unit, {"ci95": ci}, settings)["uncertain"]
    nan_ci = {**ci, "amplitude_y_mm": [88.0, math.nan]}
    quality = model_quality(unit, {"ci95": nan_ci}, settings)
    assert quality["uncertain"] and "a'y" in quality["reasons"][0]
