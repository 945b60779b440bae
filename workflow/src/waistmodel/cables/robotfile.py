"""The robot file (``config/robot.yaml``): read by :func:`load_robot`, checked by
:func:`robot_from_dict` against the robot file schema (``robot.schema.json`` in the schemas
folder) and across values the schema cannot state (ordered ranges, horizontal cables on guide
pulleys, a clearance limit with its cable diameter, home lengths within the cable length range,
cables tensionable at home), into a :class:`~waistmodel.cables.robot.Robot`.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import yaml

from waistmodel.cables.kinematics import home_lengths, structure_matrix
from waistmodel.cables.robot import Robot
from waistmodel.cables.tensions import NULL_EPS, distribute_tensions
from waistmodel.errors import InputError
from waistmodel.settings import (
    MAX_MAGNITUDE,
    SCHEMAS_DIR,
    number_fault,
    shown_number,
    unit_of,
    yaml_problem,
)

__all__ = ["load_robot", "robot_from_dict"]

_SCHEMA_PATH = SCHEMAS_DIR / "robot.schema.json"


def _schema_problems(data: Any) -> list[str]:
    schema = json.loads(_SCHEMA_PATH.read_text(encoding="utf-8"))
    validator = jsonschema.Draft202012Validator(schema)
    problems = []
    for error in validator.iter_errors(data):
        where = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in error.absolute_path)
        problems.append(f"{where.lstrip('.') or 'top level'}: {error.message}")
    return sorted(problems)


def _number_problems(value: Any, where: str = "", unit: str = "") -> list[str]:
    """Every number of the robot file that no limit may take: NaN, ±inf (a JSON schema's ranges
    let them through: a comparison with NaN is false), or beyond ±MAX_MAGNITUDE (1e308, a
    400-digit integer), each naming its key and the unit its name says (a marker's coordinate is
    in its file key's unit). A number here never reaches a limit, a solver or the SVD."""
    if isinstance(value, dict):
        return [
            problem
            for key, item in value.items()
            for problem in _number_problems(
                item, f"{where}.{key}" if where else str(key), unit or unit_of(str(key))
            )
        ]
    if isinstance(value, list):
        return [
            problem
            for k, item in enumerate(value)
            for problem in _number_problems(item, f"{where}[{k}]", unit)
        ]
    fault = number_fault(value)
    in_unit = f" in {unit}" if unit else ""
    if fault == "not finite":
        return [f"{where} is {value}; give a finite number{in_unit}"]
    if fault == "too large":
        return [
            f"{where} is {shown_number(value)}; give a number{in_unit} within ±{MAX_MAGNITUDE:g}"
        ]
    return []


_SENSE = {"ccw": 1.0, "cw": -1.0}  # pulley_wrap: the sense the cable runs round its pulley


def _optional(value: Any) -> float | None:
    return None if value is None else float(value)


def _markers(value: dict | None) -> dict[str, np.ndarray]:
    return {str(label): np.array(xyz, dtype=float) for label, xyz in (value or {}).items()}


def robot_from_dict(data: dict, source: str = "robot.yaml") -> Robot:
    """Build a :class:`Robot` from the contents of a robot file, checking every value.

    All problems are reported at once, in one :class:`InputError` line naming ``source``: schema
    violations (``workflow/schemas/robot.schema.json``), numbers that are not finite or beyond
    ±1e9 (each key named with its unit: ``max_cable_speed_mm_s is nan; give a finite number in
    mm/s``), unordered ranges, guide pulleys without
    their entry angles and wrap senses or with cables that are not horizontal, a clearance limit
    without a cable diameter, home lengths outside the cable length range, and a geometry whose
    cables cannot all be kept in tension at home.
    """
    problems = sorted(set(_number_problems(data) + _schema_problems(data)))
    if problems:
        raise InputError(f"{source}: {len(problems)} problem(s): {'; '.join(problems)}")
    wrench = data["external_wrench"]
    robot = Robot(
        source=str(source),
        geometry_status=data["geometry_status"],
        frame_points_mm=np.array(data["frame_points_mm"], dtype=float),
        platform_points_mm=np.array(data["platform_points_mm"], dtype=float),
        platform_mass_kg=float(data["platform_mass_kg"]),
        patient_mass_kg=float(data["patient_mass_kg"]),
        wrench_box=np.array(
            [wrench["fx_N"], wrench["fy_N"], [1000.0 * v for v in wrench["mz_Nm"]]], dtype=float
        ),
        tension_min_N=float(data["tension_N"][0]),
        tension_max_N=float(data["tension_N"][1]),
        drum_radius_mm=float(data["drum_radius_mm"]),
        groove_pitch_mm=float(data["groove_pitch_mm"]),
        gear_ratio=float(data["gear_ratio"]),
        encoder_counts_per_rev=int(data["encoder_counts_per_rev"]),
        cable_length_min_mm=float(data["cable_length_mm"][0]),
        cable_length_max_mm=float(data["cable_length_mm"][1]),
        max_cable_speed_mm_s=float(data["max_cable_speed_mm_s"]),
        max_cable_accel_mm_s2=float(data["max_cable_accel_mm_s2"]),
        control_rate_hz=float(data["control_rate_hz"]),
        pulley_radius_mm=float(data.get("pulley_radius_mm", 0.0)),
        pulley_entry_rad=np.radians(np.array(data.get("pulley_entry_deg", [0.0] * 4), float)),
        pulley_sense=np.array([_SENSE[w] for w in data.get("pulley_wrap", ["ccw"] * 4)]),
        cable_axial_stiffness_N=_optional(data.get("cable_axial_stiffness_N")),
        cable_diameter_mm=_optional(data.get("cable_diameter_mm")),
        min_cable_clearance_mm=_optional(data.get("min_cable_clearance_mm")),
        **{key: _markers(data.get(key)) for key in ("platform_markers_mm", "frame_markers_mm")},
    )
    problems = _cross_problems(robot, data)
    if problems:
        raise InputError(f"{source}: {len(problems)} problem(s): {'; '.join(problems)}")
    return robot


def _cross_problems(robot: Robot, data: dict) -> list[str]:
    """Checks across values (the schema cannot state them)."""
    problems = []
    for key in ("tension_N", "cable_length_mm"):
        lo, hi = data[key]
        if not lo < hi:
            problems.append(f"{key}: minimum {lo:g} must be below maximum {hi:g}")
    for key, (lo, hi) in data["external_wrench"].items():
        if not lo <= hi:
            problems.append(f"external_wrench.{key}: minimum {lo:g} exceeds maximum {hi:g}")
    if robot.min_cable_clearance_mm is not None and robot.cable_diameter_mm is None:
        problems.append(
            f"min_cable_clearance_mm: {robot.min_cable_clearance_mm:g} mm needs "
            "cable_diameter_mm (the clearance is the distance between cable axes minus one "
            "diameter); give the cable's diameter or set min_cable_clearance_mm to null"
        )
    for key in ("platform_markers_mm", "frame_markers_mm"):
        points = np.array(list(getattr(robot, key).values())).reshape(-1, 3)
        if len(points) and np.linalg.matrix_rank(points - points.mean(axis=0), tol=1.0) < 2:
            problems.append(f"{key}: the markers lie in a line; a rigid fit needs three not in one")
    attach_to_exit = robot.frame_points_mm - robot.platform_points_mm
    if not np.all(np.linalg.norm(attach_to_exit[:, :2], axis=1) > 0):
        problems.append("a cable has no horizontal extent at home (a_i above b_i); move a_i or b_i")
        return problems
    if robot.pulley_radius_mm > 0 and _pulley_problems(robot, data, problems):
        return problems
    home = home_lengths(robot)
    for i in np.flatnonzero(
        ~((home >= robot.cable_length_min_mm) & (home <= robot.cable_length_max_mm))
    ):
        problems.append(
            f"cable {i + 1} home length {home[i]:.1f} mm is outside cable_length_mm "
            f"[{robot.cable_length_min_mm:g}, {robot.cable_length_max_mm:g}]"
        )
    bounds_ok = robot.tension_min_N < robot.tension_max_N
    dist = distribute_tensions(
        structure_matrix(robot, np.zeros((1, 3))),
        -robot.wrench_box.mean(axis=1)[None, :],
        (robot.tension_min_N, robot.tension_max_N) if bounds_ok else (1.0, 2.0),
        wrench_offsets=robot.wrench_box.mean(axis=1) - robot.wrench_corners,
    )
    h = dist.null_space[0]
    if dist.singular[0] or not (np.all(h > NULL_EPS) or np.all(h < -NULL_EPS)):
        signs = ", ".join(f"cable {i + 1} {'+' if v > 0 else '-'}" for i, v in enumerate(h))
        problems.append(
            "the cables are not tensionable at the home pose: no set of positive tensions balances "
            f"the platform (null-space signs {signs}; are all cables on one side?); place the "
            "frame points a_i around the platform"
        )
    elif bounds_ok and not dist.feasible[0]:
        problems.append(
            f"at the home pose the tensions closest to the mid tension leave tension_N "
            f"[{robot.tension_min_N:g}, {robot.tension_max_N:g}] N at a corner of external_wrench "
            f"(worst margin {dist.margins_N(0).min():.1f} N); widen tension_N or reduce "
            "external_wrench"
        )
    return problems


def _pulley_problems(robot: Robot, data: dict, problems: list[str]) -> bool:
    """Guide pulleys' checks (appended to ``problems``); True when the geometry cannot be built."""
    radius = robot.pulley_radius_mm
    before = len(problems)
    for key in ("pulley_entry_deg", "pulley_wrap"):
        if key not in data:
            problems.append(
                f"{key}: required when pulley_radius_mm is {radius:g} mm (> 0: guide pulleys); "
                "give one value per cable or set pulley_radius_mm to 0"
            )
    height = robot.platform_points_mm[:, 2] - robot.frame_points_mm[:, 2]
    for i in np.flatnonzero(~(np.abs(height) <= 1e-9)):
        problems.append(
            f"pulley_radius_mm: guide pulleys (r = {radius:g} mm) need horizontal cables, but "
            f"cable {i + 1} runs from z = {robot.frame_points_mm[i, 2]:g} mm at "
            f"frame_points_mm[{i}] to z = {robot.platform_points_mm[i, 2]:g} mm at "
            f"platform_points_mm[{i}]; put a_{i + 1} and b_{i + 1} at one height or set "
            "pulley_radius_mm to 0"
        )
    reach = np.linalg.norm(robot.frame_points_mm[:, :2] - robot.platform_points_mm[:, :2], axis=1)
    for i in np.flatnonzero(~(reach > radius)):
        problems.append(
            f"pulley_radius_mm: {radius:g} mm reaches attachment point {i + 1} at home "
            f"({reach[i]:.1f} mm from a_{i + 1}); use smaller pulleys"
        )
    return len(problems) > before


def load_robot(path: str | os.PathLike) -> Robot:
    """Read and check a robot file (``config/robot.yaml``).

    >>> robot = load_robot("config/robot.yaml")  # from the repository root
    >>> home_lengths(robot).round(1)
    array([832.2, 832.2, 832.2, 832.2])
    """
    if Path(path).exists() and not Path(path).is_file():  # a FIFO or a device would block
        raise InputError(f"{path}: the robot file is not a regular file; give the YAML file")
    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(
            f"{path}: robot file not found; check the path (robot in config/config.yaml, or "
            "--robot for waistmodel cables)"
        ) from None
    except yaml.MarkedYAMLError:
        raise InputError(yaml_problem(str(path))) from None
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        detail = " ".join(str(exc).split())
        raise InputError(f"{path}: cannot read the robot file as YAML ({detail})") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: the robot file must be a YAML mapping (see config/robot.yaml)")
    return robot_from_dict(data, source=str(path))
