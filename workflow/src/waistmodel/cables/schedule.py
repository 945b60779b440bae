"""Cable schedule of the four-cable waist rehabilitation robot (README, "Cable schedule").

The robot moves a standing platform with four horizontal cables so that the pelvis, held in place,
follows the planned path relative to the feet. The platform pose is the negated horizontal pelvis
path: position (−x, −y), yaw held at 0; the plan's small Z is reported, not actuated.

Poses are arrays of shape (n, 3): ``x_mm``, ``y_mm``, ``yaw_rad`` in the subject axes. Per cable i
(1-4), with frame exit point a_i, platform attachment b_i and R the yaw rotation:

- inverse kinematics: ``l_i = ||a_i − (p + R b_i)||``;
- structure matrix A (3 × 4): column i is (u_x, u_y, (R b_i × u)_z) with u the unit vector from the
  attachment to the exit point; the cable forces f balance the platform when ``A f = w``;
- rates ``l̇ = −Aᵀ ẋ``; accelerations ``l̈ = (|ḋ|² − l̇²)/l + u·d̈`` with d = a − p − R b;
- tensions ``f = f_p + λ h``: f_p the minimum-norm solution, h the null space of A, λ in the
  interval that keeps every tension within its bounds at every corner of the external wrench box;
- drum angles ``θ = 2π Δl / sqrt((2π r)² + pitch²)`` (Δl from the home length, paying out > 0),
  motor angle ``gear_ratio · θ``, encoder counts on the motor shaft.

Everything is vectorised over samples.
"""

from __future__ import annotations

import itertools
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from waistmodel.errors import InputError
from waistmodel.settings import SCHEMAS_DIR

__all__ = [
    "N_CABLES",
    "Robot",
    "Schedule",
    "TensionDistribution",
    "cable_accelerations",
    "cable_rates",
    "check_schedule",
    "compute_schedule",
    "distribute_tensions",
    "drum_angles",
    "encoder_counts",
    "forward_kinematics",
    "inverse_kinematics",
    "load_robot",
    "robot_from_dict",
    "run_cables",
    "sample_plan",
    "structure_matrix",
]

N_CABLES = 4
_SCHEMA_PATH = SCHEMAS_DIR / "robot.schema.json"
_NULL_EPS = 1e-12  # |h_i| below this (h of unit norm): cable i takes no part in the pretension
_TENSION_POLICY = (
    "lambda at the middle of the interval keeping all four tensions within bounds at every corner "
    "of the external wrench box (robust interval); nominal tensions for the box centre"
)


# ----------------------------------------------------------------------------------------- robot
@dataclass(frozen=True, eq=False)
class Robot:
    """Geometry, drive train and limits of the four-cable robot (read from ``robot.yaml``).

    Attributes are in mm, s, rad, N and kg; ``wrench_box`` is (3, 2): rows Fx (N), Fy (N) and
    Mz (N·mm, converted from the file's N·m), columns min and max.
    """

    source: str
    geometry_status: str
    frame_points_mm: np.ndarray
    platform_points_mm: np.ndarray
    platform_mass_kg: float
    patient_mass_kg: float
    wrench_box: np.ndarray
    tension_min_N: float
    tension_max_N: float
    drum_radius_mm: float
    groove_pitch_mm: float
    gear_ratio: float
    encoder_counts_per_rev: int
    cable_length_min_mm: float
    cable_length_max_mm: float
    max_cable_speed_mm_s: float
    max_cable_accel_mm_s2: float
    control_rate_hz: float

    @property
    def moving_mass_kg(self) -> float:
        """Mass the cables accelerate: platform plus the whole patient (conservative)."""
        return self.platform_mass_kg + self.patient_mass_kg

    @property
    def home_lengths_mm(self) -> np.ndarray:
        """Cable lengths (4,) at the home pose (origin, yaw 0)."""
        return inverse_kinematics(self, np.zeros(3))

    @property
    def wrench_corners(self) -> np.ndarray:
        """The 8 corners (8, 3) of the external wrench box (N, N, N·mm)."""
        return np.array(list(itertools.product(*self.wrench_box)), dtype=float)


def _schema_problems(data: Any) -> list[str]:
    import json

    import jsonschema

    schema = json.loads(_SCHEMA_PATH.read_text(encoding="utf-8"))
    validator = jsonschema.Draft202012Validator(schema)
    problems = []
    for error in validator.iter_errors(data):
        where = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in error.absolute_path)
        problems.append(f"{where.lstrip('.') or 'top level'}: {error.message}")
    return sorted(problems)


def robot_from_dict(data: dict, source: str = "robot.yaml") -> Robot:
    """Build a :class:`Robot` from the contents of a robot file, checking every value.

    All problems are reported at once, in one :class:`InputError` line naming ``source``: schema
    violations (``workflow/schemas/robot.schema.json``), unordered ranges, home lengths outside the
    cable length range, and a geometry whose cables cannot all be kept in tension at home.
    """
    problems = _schema_problems(data)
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
        if lo > hi:
            problems.append(f"external_wrench.{key}: minimum {lo:g} exceeds maximum {hi:g}")
    attach_to_exit = robot.frame_points_mm - robot.platform_points_mm
    if np.any(np.linalg.norm(attach_to_exit[:, :2], axis=1) == 0):
        problems.append("a cable has no horizontal extent at home (a_i above b_i); move a_i or b_i")
        return problems
    home = robot.home_lengths_mm
    for i in np.flatnonzero(
        (home < robot.cable_length_min_mm) | (home > robot.cable_length_max_mm)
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
    if dist.singular[0] or not (np.all(h > _NULL_EPS) or np.all(h < -_NULL_EPS)):
        signs = ", ".join(f"cable {i + 1} {'+' if v > 0 else '-'}" for i, v in enumerate(h))
        problems.append(
            "the cables are not tensionable at the home pose: no set of positive tensions balances "
            f"the platform (null-space signs {signs}; are all cables on one side?); place the "
            "frame points a_i around the platform"
        )
    elif bounds_ok and not dist.feasible[0]:
        problems.append(
            f"at the home pose no tensions within tension_N [{robot.tension_min_N:g}, "
            f"{robot.tension_max_N:g}] N balance every corner of external_wrench; widen "
            "tension_N or reduce external_wrench"
        )
    return problems


def load_robot(path: str | os.PathLike) -> Robot:
    """Read and check a robot file (``config/robot.yaml``).

    >>> robot = load_robot("config/robot.yaml")  # from the repository root
    >>> robot.home_lengths_mm.round(1)
    array([832.2, 832.2, 832.2, 832.2])
    """
    import yaml

    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: robot file not found; pass the robot geometry file") from None
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        detail = " ".join(str(exc).split())
        raise InputError(f"{path}: cannot read the robot file as YAML ({detail})") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: the robot file must be a YAML mapping (see config/robot.yaml)")
    return robot_from_dict(data, source=str(path))


# ------------------------------------------------------------------------------------ kinematics
def _as_array(value: Any, name: str, width: int) -> np.ndarray:
    """Check an (n, width) array of finite floats (a single row may be given as (width,))."""
    array = np.asarray(value, dtype=float)
    if array.ndim == 1:
        array = array[None, :]
    if array.ndim != 2 or array.shape[1] != width or array.shape[0] == 0:
        raise ValueError(f"{name} must have shape (n, {width}), got {np.shape(value)}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite; remove NaN or inf samples")
    return array


def _geometry(robot: Robot, pose: np.ndarray) -> tuple[np.ndarray, ...]:
    """Rotated attachments R b (n,4,3), cable vectors d = a − p − R b, lengths and unit vectors."""
    cos = np.cos(pose[:, 2])[:, None]
    sin = np.sin(pose[:, 2])[:, None]
    b = robot.platform_points_mm
    rb = np.empty((pose.shape[0], N_CABLES, 3))
    rb[..., 0] = cos * b[:, 0] - sin * b[:, 1]
    rb[..., 1] = sin * b[:, 0] + cos * b[:, 1]
    rb[..., 2] = b[:, 2]
    d = robot.frame_points_mm - rb
    d[..., 0] -= pose[:, 0:1]
    d[..., 1] -= pose[:, 1:2]
    lengths = np.sqrt(np.einsum("nik,nik->ni", d, d))
    return rb, d, lengths, d / lengths[..., None]


def _structure(rb: np.ndarray, unit: np.ndarray) -> np.ndarray:
    """A (n,3,4): rows u_x, u_y and the moment arm (R b × u)_z."""
    moment = rb[..., 0] * unit[..., 1] - rb[..., 1] * unit[..., 0]
    return np.stack([unit[..., 0], unit[..., 1], moment], axis=1)


def inverse_kinematics(robot: Robot, pose: np.ndarray) -> np.ndarray:
    """Cable lengths ``l_i = ||a_i − (p + R b_i)||`` (mm) for platform poses.

    Parameters
    ----------
    robot : Robot
    pose : array (n, 3) or (3,)
        Platform pose: x_mm, y_mm, yaw_rad (the platform height stays at home).

    Returns
    -------
    array (n, 4), or (4,) for a single pose.
    """
    single = np.ndim(pose) == 1
    _, _, lengths, _ = _geometry(robot, _as_array(pose, "pose", 3))
    return lengths[0] if single else lengths


def structure_matrix(robot: Robot, pose: np.ndarray) -> np.ndarray:
    """Structure matrix A (n, 3, 4) of the planar wrench (Fx N, Fy N, Mz N·mm) per unit tension.

    Column i is the horizontal part of the unit vector from attachment i to exit point i and its
    moment arm ``(R b_i × u_i)_z`` (mm); the cable forces f balance the platform when ``A f = w``.
    """
    rb, _, _, unit = _geometry(robot, _as_array(pose, "pose", 3))
    return _structure(rb, unit)


def cable_rates(robot: Robot, pose: np.ndarray, pose_rate: np.ndarray) -> np.ndarray:
    """Cable rates ``l̇ = −Aᵀ ẋ`` (mm/s, (n, 4)) for poses and pose rates (mm/s, mm/s, rad/s)."""
    pose = _as_array(pose, "pose", 3)
    pose_rate = _as_array(pose_rate, "pose_rate", 3)
    if pose_rate.shape != pose.shape:
        raise ValueError(f"pose_rate must have the shape of pose {pose.shape}")
    return -np.einsum("nji,nj->ni", structure_matrix(robot, pose), pose_rate)


def _accelerations(
    rb: np.ndarray,
    d: np.ndarray,
    lengths: np.ndarray,
    unit: np.ndarray,
    rates: np.ndarray,
    pose_rate: np.ndarray,
    pose_accel: np.ndarray,
) -> np.ndarray:
    yaw_rate = pose_rate[:, 2:3]
    yaw_accel = pose_accel[:, 2:3]
    d_dot = np.zeros_like(d)  # ḋ = −ṗ − φ̇ E R b (E: quarter turn about Z)
    d_dot[..., 0] = -pose_rate[:, 0:1] + yaw_rate * rb[..., 1]
    d_dot[..., 1] = -pose_rate[:, 1:2] - yaw_rate * rb[..., 0]
    d_ddot = np.zeros_like(d)  # d̈ = −p̈ − φ̈ E R b + φ̇² R b
    d_ddot[..., 0] = -pose_accel[:, 0:1] + yaw_accel * rb[..., 1] + yaw_rate**2 * rb[..., 0]
    d_ddot[..., 1] = -pose_accel[:, 1:2] - yaw_accel * rb[..., 0] + yaw_rate**2 * rb[..., 1]
    speed_sq = np.einsum("nik,nik->ni", d_dot, d_dot)
    return (speed_sq - rates**2) / lengths + np.einsum("nik,nik->ni", unit, d_ddot)


def cable_accelerations(
    robot: Robot, pose: np.ndarray, pose_rate: np.ndarray, pose_accel: np.ndarray
) -> np.ndarray:
    """Cable accelerations ``l̈ = (|ḋ|² − l̇²)/l + u·d̈`` (mm/s², (n, 4)), d = a − p − R b."""
    pose = _as_array(pose, "pose", 3)
    pose_rate = _as_array(pose_rate, "pose_rate", 3)
    pose_accel = _as_array(pose_accel, "pose_accel", 3)
    if pose_rate.shape != pose.shape or pose_accel.shape != pose.shape:
        raise ValueError(f"pose_rate and pose_accel must have the shape of pose {pose.shape}")
    rb, d, lengths, unit = _geometry(robot, pose)
    rates = -np.einsum("nji,nj->ni", _structure(rb, unit), pose_rate)
    return _accelerations(rb, d, lengths, unit, rates, pose_rate, pose_accel)


def forward_kinematics(
    robot: Robot,
    lengths_mm: np.ndarray,
    initial_pose: np.ndarray | None = None,
    *,
    tol_mm: float = 1e-10,
    max_iter: int = 50,
) -> tuple[np.ndarray, np.ndarray]:
    """Platform poses from four cable lengths: Gauss–Newton least squares, vectorised.

    Three unknowns (x_mm, y_mm, yaw_rad) from four lengths; the residual shows how far the four
    measured lengths are from any pose (a monitoring signal: slack, slip or a wrong geometry).

    Parameters
    ----------
    robot : Robot
    lengths_mm : array (n, 4)
    initial_pose : array (n, 3) or (3,), optional
        Starting guess (default: home). Any pose inside the workspace converges.
    tol_mm : float
        Stop when no step moves a pose by more than this (yaw steps counted at the largest
        attachment radius).
    max_iter : int

    Returns
    -------
    pose : array (n, 3)
    residual_mm : array (n, 4)
        ``inverse_kinematics(pose) − lengths_mm``.
    """
    lengths = _as_array(lengths_mm, "lengths_mm", N_CABLES)
    if not tol_mm > 0 or max_iter < 1:
        raise ValueError("tol_mm must be positive and max_iter at least 1")
    if initial_pose is None:
        pose = np.zeros((lengths.shape[0], 3))
    else:
        pose = np.broadcast_to(_as_array(initial_pose, "initial_pose", 3), (len(lengths), 3))
        pose = pose.copy()
    radius_mm = float(np.max(np.linalg.norm(robot.platform_points_mm[:, :2], axis=1)))
    for _ in range(max_iter):
        rb, _, current, unit = _geometry(robot, pose)
        jac = -_structure(rb, unit).transpose(0, 2, 1)  # ∂l/∂pose (n,4,3)
        normal = np.einsum("nki,nkj->nij", jac, jac)
        gradient = np.einsum("nki,nk->ni", jac, current - lengths)
        try:
            step = -np.linalg.solve(normal, gradient[..., None])[..., 0]
        except np.linalg.LinAlgError:
            raise InputError(
                f"{robot.source}: forward kinematics met a singular configuration; "
                "check the geometry and the measured lengths"
            ) from None
        pose += step
        size = np.maximum(np.abs(step[:, :2]).max(axis=1), np.abs(step[:, 2]) * radius_mm)
        if size.max() < tol_mm:
            break
    else:
        raise InputError(
            f"{robot.source}: forward kinematics did not converge in {max_iter} iterations for "
            f"{int(np.sum(size >= tol_mm))} sample(s); the lengths fit no pose of this geometry"
        )
    _, _, final, _ = _geometry(robot, pose)
    return pose, final - lengths


# -------------------------------------------------------------------------------------- tensions
@dataclass(frozen=True, eq=False)
class TensionDistribution:
    """Tensions ``f = f_p + λ h`` along a trajectory (all arrays have n rows).

    Attributes
    ----------
    tensions_N : (n, 4)
        Nominal tensions (for the nominal wrench) with the chosen λ.
    null_space : (n, 4)
        h: unit null-space vector of A, signed so that its components sum to ≥ 0.
    lambda_N : (n,)
        Chosen λ: the middle of ``lambda_range_N`` (0 where infeasible).
    lambda_range_N : (n, 2)
        Interval of λ keeping every tension within bounds for every wrench offset.
    worst_min_N, worst_max_N : (n, 4)
        Lowest and highest tension of each cable over the wrench offsets, with the chosen λ.
    feasible : (n,) bool
    singular : (n,) bool
        A has rank < 3 (the cables cannot hold the platform in every direction).
    binding : (n, 2) int
        0-based cables setting the lower and the upper end of the λ interval.
    """

    tensions_N: np.ndarray
    null_space: np.ndarray
    lambda_N: np.ndarray
    lambda_range_N: np.ndarray
    worst_min_N: np.ndarray
    worst_max_N: np.ndarray
    feasible: np.ndarray
    singular: np.ndarray
    binding: np.ndarray


def distribute_tensions(
    structure: np.ndarray,
    wrench: np.ndarray,
    tension_range_N: tuple[float, float],
    wrench_offsets: np.ndarray | None = None,
) -> TensionDistribution:
    """Planar tension distribution of a 4-cable, 3-DOF platform (one redundant cable).

    Solves ``A f = w`` as ``f = A⁺ w + λ h`` (h spans the null space of A). For every wrench
    ``w + offset_k`` the tension bounds give an interval of λ; their intersection is the robust
    interval, and λ is taken at its middle: the largest distance from both ends, and continuous
    along a trajectory because both ends are.

    Parameters
    ----------
    structure : array (n, 3, 4)
        Structure matrices (:func:`structure_matrix`).
    wrench : array (n, 3)
        Nominal wrench the cables must supply (Fx N, Fy N, Mz N·mm).
    tension_range_N : (min, max)
    wrench_offsets : array (k, 3), optional
        Offsets added to the nominal wrench for the worst case (default: none). Tensions are affine
        in the wrench, so the corners of a box are enough.

    Examples
    --------
    >>> a = np.array([[[-1.0, -1.0, 1.0, 1.0], [-1.0, 1.0, 1.0, -1.0], [-1.0, 1.0, -1.0, 1.0]]])
    >>> dist = distribute_tensions(a, np.zeros((1, 3)), (20.0, 600.0))
    >>> dist.tensions_N.round(6)
    array([[310., 310., 310., 310.]])
    """
    structure = np.asarray(structure, dtype=float)
    if structure.ndim != 3 or structure.shape[1:] != (3, N_CABLES):
        raise ValueError(f"structure must have shape (n, 3, 4), got {structure.shape}")
    n = structure.shape[0]
    wrench = _as_array(wrench, "wrench", 3)
    if wrench.shape[0] != n:
        raise ValueError(f"wrench must have {n} rows like structure, got {wrench.shape[0]}")
    f_min, f_max = (float(v) for v in tension_range_N)
    if not 0 <= f_min < f_max:
        raise ValueError(
            f"tension_range_N must be (min, max) with 0 <= min < max, got {f_min, f_max}"
        )
    offsets = (
        np.zeros((1, 3)) if wrench_offsets is None else _as_array(wrench_offsets, "offsets", 3)
    )

    cols = [structure[:, :, j] for j in range(N_CABLES)]

    def det3(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        return np.einsum("ni,ni->n", x, np.cross(y, z))

    # null space: the generalised cross product of A's rows (signed 3 × 3 minors); by
    # Cauchy–Binet |h|² = det(A Aᵀ), so a tiny |h| also marks a rank-deficient A
    h = np.stack(
        [
            det3(cols[1], cols[2], cols[3]),
            -det3(cols[0], cols[2], cols[3]),
            det3(cols[0], cols[1], cols[3]),
            -det3(cols[0], cols[1], cols[2]),
        ],
        axis=1,
    )
    gram = np.einsum("nik,njk->nij", structure, structure)
    norm_sq = np.einsum("ni,ni->n", h, h)
    singular = norm_sq <= 1e-12 * np.prod(np.diagonal(gram, axis1=1, axis2=2), axis=1)
    gram[singular] = np.eye(3)
    h[singular] = 0.0
    h /= np.sqrt(np.where(singular, 1.0, norm_sq))[:, None]
    h *= np.where(h.sum(axis=1, keepdims=True) < 0, -1.0, 1.0)
    # A⁺ = Aᵀ (A Aᵀ)⁻¹ (n,4,3), the inverse of the symmetric 3 × 3 Gram matrix by its adjugate
    rows = [gram[:, i, :] for i in range(3)]
    adjugate = np.stack(
        [np.cross(rows[1], rows[2]), np.cross(rows[2], rows[0]), np.cross(rows[0], rows[1])], axis=1
    )
    inverse = adjugate / det3(*rows)[:, None, None]
    pinv = structure.transpose(0, 2, 1) @ inverse

    nominal = np.einsum("nij,nj->ni", pinv, wrench)  # (n,4)
    spread = pinv @ offsets.T  # (n,4,k): tension change for each wrench offset
    p_min = nominal + spread.min(axis=2)
    p_max = nominal + spread.max(axis=2)
    positive, negative = h > _NULL_EPS, h < -_NULL_EPS
    safe_h = np.where(positive | negative, h, 1.0)
    inside = (p_min >= f_min) & (p_max <= f_max)
    # f_min <= p + λ h <= f_max for every offset; a cable with h ≈ 0 takes no part
    lo_cable = np.where(
        positive,
        (f_min - p_min) / safe_h,
        np.where(negative, (f_max - p_max) / safe_h, np.where(inside, -np.inf, np.inf)),
    )
    hi_cable = np.where(
        positive,
        (f_max - p_max) / safe_h,
        np.where(negative, (f_min - p_min) / safe_h, np.where(inside, np.inf, -np.inf)),
    )
    lam_lo, lam_hi = lo_cable.max(axis=1), hi_cable.min(axis=1)
    feasible = (lam_lo <= lam_hi) & ~singular & np.isfinite(lam_lo) & np.isfinite(lam_hi)
    lam = np.where(feasible, 0.5 * (lam_lo + lam_hi), 0.0)
    shift = lam[:, None] * h
    return TensionDistribution(
        tensions_N=nominal + shift,
        null_space=h,
        lambda_N=lam,
        lambda_range_N=np.stack([lam_lo, lam_hi], axis=1),
        worst_min_N=p_min + shift,
        worst_max_N=p_max + shift,
        feasible=feasible,
        singular=singular,
        binding=np.stack([lo_cable.argmax(axis=1), hi_cable.argmin(axis=1)], axis=1),
    )


# ------------------------------------------------------------------------------ drums, encoders
def drum_angles(robot: Robot, lengths_mm: np.ndarray) -> np.ndarray:
    """Drum angles (rad) from the home lengths: ``θ = 2π Δl / sqrt((2π r)² + pitch²)``.

    Positive when the drum pays cable out. The exit point a_i is a fixed pulley, so the drum's
    axial travel along its groove does not change the free length.
    """
    lengths = _as_array(lengths_mm, "lengths_mm", N_CABLES)
    per_turn_mm = math.hypot(2.0 * math.pi * robot.drum_radius_mm, robot.groove_pitch_mm)
    return 2.0 * math.pi * (lengths - robot.home_lengths_mm) / per_turn_mm


def encoder_counts(robot: Robot, drum_rad: np.ndarray) -> np.ndarray:
    """Motor encoder counts (int64) for drum angles: ``round(gear · θ / 2π · counts_per_rev)``."""
    drum = np.asarray(drum_rad, dtype=float)
    if not np.all(np.isfinite(drum)):
        raise ValueError("drum_rad must be finite")
    turns = robot.gear_ratio * drum / (2.0 * math.pi)
    return np.rint(turns * robot.encoder_counts_per_rev).astype(np.int64)


# -------------------------------------------------------------------------------------- schedule
@dataclass(frozen=True, eq=False)
class Schedule:
    """A cable schedule: the CSV table and the tension distribution behind it."""

    table: pd.DataFrame
    tension: TensionDistribution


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
    external wrench box's centre; the tension λ is chosen robust over the box's corners.

    Parameters
    ----------
    robot : Robot
    t_s : array (n,)
    position_mm, velocity_mm_s, acceleration_mm_s2 : arrays (n, 3)
        The pelvis path x, y, z and its derivatives.

    Returns
    -------
    Schedule
        ``table`` columns: t_s, l1_mm…l4_mm, dl1_mm_s…, f1_N…, theta1_rad… (drum), enc1…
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
        arrays[name] = _as_array(value, name, 3)
        if arrays[name].shape[0] != t_s.size:
            raise ValueError(f"{name} must have {t_s.size} rows like t_s")
    pose, pose_rate, pose_accel = (
        np.column_stack([0.0 - arr[:, 0], 0.0 - arr[:, 1], np.zeros(t_s.size)])
        for arr in arrays.values()
    )
    rb, d, lengths, unit = _geometry(robot, pose)
    structure = _structure(rb, unit)
    rates = -np.einsum("nji,nj->ni", structure, pose_rate)
    accels = _accelerations(rb, d, lengths, unit, rates, pose_rate, pose_accel)

    centre = robot.wrench_box.mean(axis=1)
    inertia = np.zeros((t_s.size, 3))
    inertia[:, :2] = robot.moving_mass_kg * pose_accel[:, :2] * 1e-3  # kg·mm/s² -> N
    tension = distribute_tensions(
        structure,
        inertia - centre,
        (robot.tension_min_N, robot.tension_max_N),
        wrench_offsets=centre - robot.wrench_corners,
    )
    theta = drum_angles(robot, lengths)
    counts = encoder_counts(robot, theta)

    columns: dict[str, np.ndarray] = {"t_s": t_s}
    for prefix, suffix, values in (
        ("l", "_mm", lengths),
        ("dl", "_mm_s", rates),
        ("f", "_N", tension.tensions_N),
        ("theta", "_rad", theta),
        ("enc", "", counts),
        ("ddl", "_mm_s2", accels),
    ):
        for i in range(N_CABLES):
            columns[f"{prefix}{i + 1}{suffix}"] = values[:, i]
    columns["platform_x_mm"] = pose[:, 0]
    columns["platform_y_mm"] = pose[:, 1]
    return Schedule(table=pd.DataFrame(columns), tension=tension)


def _first_violation(t_s: np.ndarray, excess: np.ndarray) -> tuple[int, int, int] | None:
    """(sample, 0-based cable, count) of the earliest sample where ``excess`` (n,4) > 0."""
    bad = np.any(excess > 0, axis=1)
    if not bad.any():
        return None
    k = int(np.argmax(bad))
    return k, int(np.argmax(excess[k])), int(bad.sum())


def check_schedule(robot: Robot, schedule: Schedule, source: str = "plan") -> dict:
    """Check a schedule against every limit of the robot; return the limits and margins.

    Lengths within ``cable_length_mm``, |speeds| and |accelerations| within their maxima, tensions
    feasible at every sample (for every corner of the external wrench box). The earliest violation
    raises one :class:`InputError` line naming ``source``, the cable, the time and the limit, e.g.
    ``cable 3 speed 412.0 mm/s exceeds 300 mm/s at t = 12.345 s``.
    """
    table = schedule.table
    t_s = table["t_s"].to_numpy()
    lengths = table[[f"l{i + 1}_mm" for i in range(N_CABLES)]].to_numpy()
    speeds = np.abs(table[[f"dl{i + 1}_mm_s" for i in range(N_CABLES)]].to_numpy())
    accels = np.abs(table[[f"ddl{i + 1}_mm_s2" for i in range(N_CABLES)]].to_numpy())
    tension = schedule.tension
    lo, hi = robot.cable_length_min_mm, robot.cable_length_max_mm
    found: list[tuple[int, int, str, int, str]] = []  # (sample, check, what, count, fix)

    def report(order: int, hit: tuple[int, int, int], what: str, fix: str) -> None:
        found.append((hit[0], order, what, hit[2], fix))

    hit = _first_violation(t_s, np.maximum(lo - lengths, lengths - hi))
    if hit:
        k, i, _ = hit
        report(
            0,
            hit,
            f"cable {i + 1} length {lengths[k, i]:.1f} mm is outside {lo:g}–{hi:g} mm at "
            f"t = {t_s[k]:.3f} s",
            f"reduce the plan's amplitudes or fix cable_length_mm in {robot.source}",
        )
    for order, values, limit, label, unit, key in (
        (1, speeds, robot.max_cable_speed_mm_s, "speed", "mm/s", "max_cable_speed_mm_s"),
        (2, accels, robot.max_cable_accel_mm_s2, "acceleration", "mm/s²", "max_cable_accel_mm_s2"),
    ):
        hit = _first_violation(t_s, values - limit)
        if hit:
            k, i, _ = hit
            report(
                order,
                hit,
                f"cable {i + 1} {label} {values[k, i]:.1f} {unit} exceeds {limit:g} {unit} "
                f"at t = {t_s[k]:.3f} s",
                f"slow the plan (longer duration_s) or raise {key} in {robot.source}",
            )
    bad = ~tension.feasible
    if bad.any():
        k = int(np.argmax(bad))
        low_cable, high_cable = (int(c) + 1 for c in tension.binding[k])
        reason = (
            "the cables cannot hold the platform in every direction (singular structure matrix)"
            if tension.singular[k]
            else f"the tensions that keep cable {low_cable} within bounds push cable "
            f"{high_cable} out of them under the worst-case external wrench"
        )
        report(
            3,
            (k, low_cable - 1, int(bad.sum())),
            f"cable {low_cable} tension cannot stay within {robot.tension_min_N:g}–"
            f"{robot.tension_max_N:g} N at t = {t_s[k]:.3f} s: {reason}",
            f"move the frame points in {robot.source}, widen tension_N or reduce external_wrench",
        )
    if found:
        found.sort(key=lambda item: item[:2])
        _, _, what, count, fix = found[0]
        others = f"; {len(found) - 1} other limit(s) violated too" if len(found) > 1 else ""
        raise InputError(f"{source}: {what} ({count} sample(s) affected{others}); {fix}")

    feasible_width = tension.lambda_range_N[:, 1] - tension.lambda_range_N[:, 0]
    return {
        "cable_length_mm": {
            "min": lo,
            "max": hi,
            "observed_min": float(lengths.min()),
            "observed_max": float(lengths.max()),
            "margin": float(min(lengths.min() - lo, hi - lengths.max())),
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
            "margin": float(
                min(
                    tension.worst_min_N.min() - robot.tension_min_N,
                    robot.tension_max_N - tension.worst_max_N.max(),
                )
            ),
            "lambda_interval_min_width": float(feasible_width.min()),
        },
    }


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
    from waistmodel.plan.optimize import plan_spline

    if not (isinstance(rate_hz, int | float) and math.isfinite(rate_hz) and rate_hz > 0):
        raise InputError(f"control_rate_hz must be a positive number of Hz, got {rate_hz!r}")
    path = plan_spline(plan, source)
    duration = float(plan["duration_s"])
    n_steps = math.ceil(duration * rate_hz - 1e-9)
    t_s = np.arange(n_steps + 1) / rate_hz
    tau = np.minimum(t_s, duration)
    return t_s, path(tau), path.derivative(1)(tau), path.derivative(2)(tau)


def run_cables(
    plan_dir: str | os.PathLike,
    robot_path: str | os.PathLike,
    out_path: str | os.PathLike,
    settings: dict,
) -> dict:
    """The cables stage: PLAN_DIR/plan.json + robot file -> cable schedule CSV and JSON summary.

    Everything is computed and checked against the robot's limits first; only a schedule that
    passes is written (``out_path`` and ``<stem>.json`` beside it, all or nothing).
    """
    from waistmodel.outputs import OutputSet, provenance, read_json

    out_path = Path(out_path)
    if out_path.suffix.lower() != ".csv":
        raise InputError(f"--out {out_path}: the cable schedule is a .csv file; give FILE.csv")
    rate_hz = settings.get("control_rate_hz")
    if not (isinstance(rate_hz, int | float) and math.isfinite(rate_hz) and rate_hz > 0):
        raise InputError(f"cables.control_rate_hz must be a positive number of Hz, got {rate_hz!r}")
    robot = load_robot(robot_path)
    ratio = robot.control_rate_hz / rate_hz
    if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-9 * ratio:
        raise InputError(
            f"cables.control_rate_hz {rate_hz:g} Hz does not divide the robot's control_rate_hz "
            f"{robot.control_rate_hz:g} Hz ({robot.source}) a whole number of times; "
            f"use e.g. {robot.control_rate_hz:g} Hz"
        )
    plan_path = Path(plan_dir) / "plan.json"
    plan = read_json(plan_path)
    t_s, position, velocity, acceleration = sample_plan(plan, float(rate_hz), str(plan_path))
    schedule = compute_schedule(robot, t_s, position, velocity, acceleration)
    limits = check_schedule(robot, schedule, source=str(plan_path))

    commanded = schedule.table[["platform_x_mm", "platform_y_mm"]].to_numpy()
    lengths = schedule.table[[f"l{i + 1}_mm" for i in range(N_CABLES)]].to_numpy()
    fk_pose, _ = forward_kinematics(robot, lengths)
    fk_error = np.hypot(*(fk_pose[:, :2] - commanded).T)
    warnings = []
    if robot.geometry_status == "assumed":
        warnings.append(
            f"computed on the ASSUMED default geometry of {robot.source}; replace it with the "
            "real robot's measured geometry before driving the robot"
        )
    summary_name = out_path.with_suffix(".json").name
    summary = {
        "subject": plan.get("subject"),
        "verdict": "pass",
        "warnings": warnings,
        "geometry_status": robot.geometry_status,
        "rate_hz": float(rate_hz),
        "n_samples": int(t_s.size),
        "duration_s": float(plan["duration_s"]),
        "home_lengths_mm": robot.home_lengths_mm,
        "limits": limits,
        "platform_z_mm": {
            "actuated": False,
            "plan_z_min": float(position[:, 2].min()),
            "plan_z_max": float(position[:, 2].max()),
        },
        "tension_policy": _TENSION_POLICY,
        "forward_kinematics_max_error_mm": float(fk_error.max()),
        "outputs": {"schedule": out_path.name, "summary": summary_name},
        "provenance": provenance(
            inputs={"plan": plan_path, "robot": robot_path}, settings=dict(settings)
        ),
    }
    with OutputSet(out_path.parent) as files:
        files.csv(out_path.name, schedule.table, decimals=6)
        files.json(summary_name, summary)

    tens = limits["tension_N"]
    text = (
        f"cables: {t_s.size} samples at {rate_hz:g} Hz over {plan['duration_s']:g} s -> "
        f"{out_path}\n"
        f"  lengths {limits['cable_length_mm']['observed_min']:.1f}–"
        f"{limits['cable_length_mm']['observed_max']:.1f} mm (limit {robot.cable_length_min_mm:g}–"
        f"{robot.cable_length_max_mm:g}); speed ≤ {limits['cable_speed_mm_s']['observed_max']:.2f} "
        f"mm/s (limit {robot.max_cable_speed_mm_s:g}); acceleration ≤ "
        f"{limits['cable_accel_mm_s2']['observed_max']:.2f} mm/s² (limit "
        f"{robot.max_cable_accel_mm_s2:g})\n"
        f"  tensions {tens['nominal_min']:.1f}–{tens['nominal_max']:.1f} N, worst case "
        f"{tens['worst_case_min']:.1f}–{tens['worst_case_max']:.1f} N (limit "
        f"{robot.tension_min_N:g}–{robot.tension_max_N:g}); verdict: pass"
    )
    if warnings:
        text += "\n  warning: " + "\n  warning: ".join(warnings)
    return {
        **summary,
        "files_in": {"plan": plan_path, "robot": robot_path},
        "files_out": {"cables": out_path, "cables_summary": out_path.with_suffix(".json")},
        "text": text,
    }
