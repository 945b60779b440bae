"""Kinematics of the four-cable robot: inverse and forward kinematics, the structure matrix, cable
rates and accelerations, drum angles and encoder counts (README, "Cable schedule").

Poses are arrays of shape (n, 3): ``x_mm``, ``y_mm``, ``yaw_rad`` in the subject axes. Per cable i
(1-4), with frame exit point a_i, platform attachment b_i and R the yaw rotation:

- inverse kinematics: ``l_i = ||a_i − (p + R b_i)||``;
- structure matrix A (3 × 4): column i is (u_x, u_y, (R b_i × u)_z) with u the unit vector from the
  attachment to the exit point; the cable forces f balance the platform when ``A f = w``;
- rates ``l̇ = −Aᵀ ẋ``; accelerations ``l̈ = (|ḋ|² − l̇²)/l + u·d̈`` with d = a − p − R b;
- drum angles ``θ = 2π Δl / sqrt((2π r)² + pitch²)`` (Δl from the home length, paying out > 0),
  motor angle ``gear_ratio · θ``, encoder counts on the motor shaft.

Everything is vectorised over samples. The private helpers (``_as_array``, ``_geometry``,
``_structure``, ``_accelerations``) are shared with :mod:`waistmodel.cables.tensions` and
:mod:`waistmodel.cables.schedule`, which build on them; nothing outside this package uses them.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from waistmodel.errors import InputError

if TYPE_CHECKING:  # the robot module builds on this one; Robot is only an annotation here
    from waistmodel.cables.robot import Robot

__all__ = [
    "N_CABLES",
    "cable_accelerations",
    "cable_rates",
    "drum_angles",
    "encoder_counts",
    "forward_kinematics",
    "inverse_kinematics",
    "structure_matrix",
]

N_CABLES = 4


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
