"""Kinematics of the four-cable robot: inverse and forward kinematics, the structure matrix, cable
rates and accelerations, drum angles and encoder counts (README, "Cable schedule").

Poses are arrays of shape (n, 3): ``x_mm``, ``y_mm``, ``yaw_rad`` in the subject axes. Per cable i
(1-4), with frame exit point a_i, platform attachment b_i, B_i = p + R b_i and R the yaw rotation:

- inverse kinematics, point model (``pulley_radius_mm`` 0): ``l_i = ||a_i − B_i||``, the cable
  leaving at a_i; guide pulleys (radius r > 0, centre a_i, vertical axis, horizontal cables): the
  cable leaves at the tangent point ``T_i = a_i + r (cos θ_i, sin θ_i)``, ``θ_i = ψ_i − s_i α_i``
  (ψ_i the direction from a_i to B_i, ``α_i = arccos(r / |B_i − a_i|)``, s_i = +1 ccw, −1 cw: the
  tangent whose direction of travel ``s_i (−sin θ, cos θ)`` points at B_i), and
  ``l_i = r β_i + |B_i − T_i|`` with ``β_i = (s_i (θ_i − φ_i)) mod 2π`` the wrap from the entry
  angle φ_i;
- structure matrix A (3 × 4): column i is (u_x, u_y, (R b_i × u)_z) with u the unit vector from the
  attachment to the leaving point (a_i or T_i); the cable forces f balance the platform when
  ``A f = w``;
- rates ``l̇ = −Aᵀ ẋ`` (also with pulleys: the wrap's change cancels the tangent point's motion);
  accelerations ``l̈ = (|ḋ|² − l̇²)/L + u·d̈`` with d = a − p − R b and L the free length
  ``|B_i − T_i|`` (= l without pulleys);
- drum angles ``θ = 2π Δl / sqrt((2π r)² + pitch²)`` (Δl from the home length, paying out > 0),
  motor angle ``gear_ratio · θ``, encoder counts on the motor shaft.

Everything is vectorised over samples. The private helpers (``_as_array``, ``_geometry``,
``_structure``, ``_accelerations``) are shared with :mod:`waistmodel.cables.tensions` and
:mod:`waistmodel.cables.schedule`, which build on them; nothing outside this package uses them.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, NamedTuple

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
    "paid_out_lengths",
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


class Geometry(NamedTuple):
    """The cables at n poses: every array has n rows, one column (or block) per cable."""

    rb: np.ndarray  # (n,4,3) rotated attachments R b
    d: np.ndarray  # (n,4,3) free cable vector, attachment B -> leaving point (a, or T on a pulley)
    lengths: np.ndarray  # (n,4) cable lengths l (wrap on the pulley included)
    unit: np.ndarray  # (n,4,3) d / |d|
    free: np.ndarray  # (n,4) free lengths |d| (the lengths themselves without pulleys)
    leave: np.ndarray  # (n,4,3) leaving points: a, or the tangent points T
    wrap: np.ndarray | None  # (n,4) wrap angles β (rad) on the pulleys, None without pulleys


def _geometry(robot: Robot, pose: np.ndarray) -> Geometry:
    """Rotated attachments R b, free cable vectors d, lengths, unit vectors (:class:`Geometry`)."""
    cos = np.cos(pose[:, 2])[:, None]
    sin = np.sin(pose[:, 2])[:, None]
    b = robot.platform_points_mm
    rb = np.empty((pose.shape[0], N_CABLES, 3))
    rb[..., 0] = cos * b[:, 0] - sin * b[:, 1]
    rb[..., 1] = sin * b[:, 0] + cos * b[:, 1]
    rb[..., 2] = b[:, 2]
    if robot.pulley_radius_mm > 0:
        return _pulley_geometry(robot, pose, rb)
    d = robot.frame_points_mm - rb
    d[..., 0] -= pose[:, 0:1]
    d[..., 1] -= pose[:, 1:2]
    lengths = np.sqrt(np.einsum("nik,nik->ni", d, d))
    leave = np.broadcast_to(robot.frame_points_mm, d.shape)
    return Geometry(rb, d, lengths, d / lengths[..., None], lengths, leave, None)


def _pulley_geometry(robot: Robot, pose: np.ndarray, rb: np.ndarray) -> Geometry:
    """Guide pulleys of radius r about a_i (vertical axes; the cables are horizontal)."""
    r = robot.pulley_radius_mm
    a = robot.frame_points_mm
    sense = robot.pulley_sense
    bx = pose[:, 0:1] + rb[..., 0]
    by = pose[:, 1:2] + rb[..., 1]
    qx, qy = bx - a[:, 0], by - a[:, 1]
    centre_mm = np.hypot(qx, qy)
    if np.any(centre_mm <= r):
        k, i = np.argwhere(centre_mm <= r)[0]
        raise InputError(
            f"{robot.source}: the attachment point of cable {i + 1} comes within "
            f"pulley_radius_mm {r:g} mm of its pulley centre a_{i + 1} "
            f"({centre_mm[k, i]:.1f} mm at pose {k}); no tangent exists: check the geometry"
        )
    theta = np.arctan2(qy, qx) - sense * np.arccos(r / centre_mm)
    leave = np.empty_like(rb)
    leave[..., 0] = a[:, 0] + r * np.cos(theta)
    leave[..., 1] = a[:, 1] + r * np.sin(theta)
    leave[..., 2] = a[:, 2]
    d = leave - rb
    d[..., 0] -= pose[:, 0:1]
    d[..., 1] -= pose[:, 1:2]
    free = np.sqrt(np.einsum("nik,nik->ni", d, d))
    wrap = np.mod(sense * (theta - robot.pulley_entry_rad), 2.0 * math.pi)
    return Geometry(rb, d, r * wrap + free, d / free[..., None], free, leave, wrap)


def _structure(rb: np.ndarray, unit: np.ndarray) -> np.ndarray:
    """A (n,3,4): rows u_x, u_y and the moment arm (R b × u)_z."""
    moment = rb[..., 0] * unit[..., 1] - rb[..., 1] * unit[..., 0]
    return np.stack([unit[..., 0], unit[..., 1], moment], axis=1)


def inverse_kinematics(robot: Robot, pose: np.ndarray) -> np.ndarray:
    """Cable lengths (mm) for platform poses: ``l_i = ||a_i − (p + R b_i)||``, or with guide
    pulleys ``l_i = r β_i + |B_i − T_i|`` (module docstring).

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
    lengths = _geometry(robot, _as_array(pose, "pose", 3)).lengths
    return lengths[0] if single else lengths


def structure_matrix(robot: Robot, pose: np.ndarray) -> np.ndarray:
    """Structure matrix A (n, 3, 4) of the planar wrench (Fx N, Fy N, Mz N·mm) per unit tension.

    Column i is the horizontal part of the unit vector from attachment i to the point where cable
    i leaves the frame (a_i, or its pulley's tangent point T_i) and its moment arm
    ``(R b_i × u_i)_z`` (mm); the cable forces f balance the platform when ``A f = w``.
    """
    geometry = _geometry(robot, _as_array(pose, "pose", 3))
    return _structure(geometry.rb, geometry.unit)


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
    """Cable accelerations ``l̈ = (|ḋ|² − l̇²)/L + u·d̈`` (mm/s², (n, 4)), d = a − p − R b, L the
    free length (the length itself without pulleys)."""
    pose = _as_array(pose, "pose", 3)
    pose_rate = _as_array(pose_rate, "pose_rate", 3)
    pose_accel = _as_array(pose_accel, "pose_accel", 3)
    if pose_rate.shape != pose.shape or pose_accel.shape != pose.shape:
        raise ValueError(f"pose_rate and pose_accel must have the shape of pose {pose.shape}")
    g = _geometry(robot, pose)
    rates = -np.einsum("nji,nj->ni", _structure(g.rb, g.unit), pose_rate)
    return _accelerations(g.rb, g.d, g.free, g.unit, rates, pose_rate, pose_accel)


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
        g = _geometry(robot, pose)
        current = g.lengths
        jac = -_structure(g.rb, g.unit).transpose(0, 2, 1)  # ∂l/∂pose (n,4,3), pulleys too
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
    return pose, _geometry(robot, pose).lengths - lengths


# ------------------------------------------------------------------------------ drums, encoders
def drum_angles(
    robot: Robot, lengths_mm: np.ndarray, home_mm: np.ndarray | None = None
) -> np.ndarray:
    """Drum angles (rad) from the home lengths: ``θ = 2π Δl / sqrt((2π r)² + pitch²)``.

    Positive when the drum pays cable out. The exit point a_i is a fixed pulley, so the drum's
    axial travel along its groove does not change the free length. ``home_mm`` (default: the
    robot's home lengths) is the length at drum angle 0: the schedule passes the paid-out
    (unstretched) lengths and their home value (:attr:`Robot.home_paid_out_mm`).
    """
    lengths = _as_array(lengths_mm, "lengths_mm", N_CABLES)
    home = robot.home_lengths_mm if home_mm is None else home_mm
    per_turn_mm = math.hypot(2.0 * math.pi * robot.drum_radius_mm, robot.groove_pitch_mm)
    return 2.0 * math.pi * (lengths - home) / per_turn_mm


def paid_out_lengths(robot: Robot, lengths_mm: np.ndarray, tensions_N: np.ndarray) -> np.ndarray:
    """Unstretched lengths ``l0 = l / (1 + f / EA)`` (mm) the drums pay out for the geometric
    (stretched) lengths l under tensions f; l itself for rigid cables (EA None)."""
    lengths = _as_array(lengths_mm, "lengths_mm", N_CABLES)
    if robot.cable_axial_stiffness_N is None:
        return lengths
    tensions = np.broadcast_to(np.asarray(tensions_N, dtype=float), lengths.shape)
    return lengths / (1.0 + tensions / robot.cable_axial_stiffness_N)


def encoder_counts(robot: Robot, drum_rad: np.ndarray) -> np.ndarray:
    """Motor encoder counts (int64) for drum angles: ``round(gear · θ / 2π · counts_per_rev)``."""
    drum = np.asarray(drum_rad, dtype=float)
    if not np.all(np.isfinite(drum)):
        raise ValueError("drum_rad must be finite")
    turns = robot.gear_ratio * drum / (2.0 * math.pi)
    return np.rint(turns * robot.encoder_counts_per_rev).astype(np.int64)
