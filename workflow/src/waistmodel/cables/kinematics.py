"""Kinematics of the four-cable robot: inverse and forward kinematics, the structure matrix, cable
rates and accelerations, drum angles and encoder counts (docs: Robot).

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

Everything is vectorised over samples. The private helpers (``as_array``, ``pose_geometry``,
``structure_of``, ``rates_from_rows``, ``cable_accelerations_of`` and the sums) are shared with
:mod:`waistmodel.cables.tensions`, :mod:`waistmodel.cables.clearance` and
:mod:`waistmodel.cables.schedule`, which build on them; nothing outside this package uses them.
They work cable-major, on arrays (4, n) with the samples along the last, contiguous axis: numpy's
loops over a long axis are many times faster than over trailing axes of 3 or 4. Sums over the
components and the cables are ``np.einsum`` contractions; their correctness is tested against the
physics (independent inverse kinematics, the null space, forward kinematics), not numpy's
rounding order.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from waistmodel.cables.robot import Robot
from waistmodel.errors import InputError

__all__ = [
    "N_CABLES",
    "cable_accelerations",
    "cable_rates",
    "drum_angles",
    "encoder_counts",
    "forward_kinematics",
    "home_lengths",
    "inverse_kinematics",
    "paid_out_lengths",
    "structure_matrix",
]

N_CABLES = 4

BLOCK = 4096
"""Samples per block in the long computations (schedule, forward kinematics): a block's arrays
stay in the CPU's cache and its temporaries are reused, where those of a whole 40 000-sample
schedule are not (a fresh process pays most for that). Every result is per sample: the same
for any block size, to rounding."""


def sample_blocks(n: int) -> list[slice]:
    """Consecutive blocks of at most :data:`BLOCK` samples covering ``range(n)``."""
    return [slice(lo, min(lo + BLOCK, n)) for lo in range(0, n, BLOCK)]


def as_array(value: Any, name: str, width: int) -> np.ndarray:
    """Check an (n, width) array of finite floats (a single row may be given as (width,))."""
    array = np.asarray(value, dtype=float)
    if array.ndim == 1:
        array = array[None, :]
    if array.ndim != 2 or array.shape[1] != width or array.shape[0] == 0:
        raise ValueError(f"{name} must have shape (n, {width}), got {np.shape(value)}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite; remove NaN or inf samples")
    return array


Vector = tuple[Any, Any, Any]
"""A vector per cable and sample as its x, y and z components, each an array that broadcasts to
(4, n) (cable-major): a (4, 1) column where the component is the same at every sample, an (n,)
row where it is the same for every cable, or a scalar."""


def stacked(u: Vector) -> np.ndarray:
    """A vector's components as one array (3, ...), broadcast to their common shape."""
    return np.stack(np.broadcast_arrays(*(np.asarray(c, dtype=float) for c in u)))


def dot(u: Vector, v: Vector) -> np.ndarray:
    """``u · v`` per cable and sample (the components broadcast as :data:`Vector` says)."""
    return np.einsum("k...,k...->...", stacked(u), stacked(v))


def norm_sq(u: Vector) -> np.ndarray:
    """``u · u``."""
    return dot(u, u)


def _pose(pose: np.ndarray) -> Vector:
    """A checked pose array (n, 3) as its components x, y, yaw, each (n,)."""
    return pose[:, 0], pose[:, 1], pose[:, 2]


def _column(values: np.ndarray) -> np.ndarray:
    """Per-cable constants (4,) or (4, 3) as (4, 1) or (4, 3, 1) columns, cable-major."""
    return np.asarray(values, dtype=float)[..., None]


class Geometry(NamedTuple):
    """The cables at n poses, cable-major: arrays (4, n) and vectors as their components."""

    rb: Vector  # rotated attachments R b
    d: Vector  # free cable vector, attachment B -> leaving point (a, or T on a pulley)
    lengths: np.ndarray  # (4,n) cable lengths l (wrap on the pulley included)
    unit: Vector  # d / |d|
    free: np.ndarray  # (4,n) free lengths |d| (the lengths themselves without pulleys)
    leave: Vector  # leaving points: a, or the tangent points T
    wrap: np.ndarray | None  # (4,n) wrap angles β (rad) on the pulleys, None without pulleys


def pose_geometry(robot: Robot, pose: Vector) -> Geometry:
    """Rotated attachments R b, free cable vectors d, lengths, unit vectors (:class:`Geometry`) for
    poses given by their components x, y, yaw (each (n,))."""
    x, y, yaw = pose
    cos, sin = np.cos(yaw), np.sin(yaw)
    b = _column(robot.platform_points_mm)
    rb = (cos * b[:, 0] - sin * b[:, 1], sin * b[:, 0] + cos * b[:, 1], b[:, 2])
    if robot.pulley_radius_mm > 0:
        return _pulley_geometry(robot, x, y, rb)
    a = _column(robot.frame_points_mm)
    leave = (a[:, 0], a[:, 1], a[:, 2])
    d = (leave[0] - rb[0] - x, leave[1] - rb[1] - y, leave[2] - rb[2])
    lengths = np.sqrt(norm_sq(d))
    return Geometry(rb, d, lengths, _unit(d, lengths), lengths, leave, None)


def _unit(d: Vector, length: np.ndarray) -> Vector:
    return (d[0] / length, d[1] / length, d[2] / length)


def _pulley_geometry(robot: Robot, x: np.ndarray, y: np.ndarray, rb: Vector) -> Geometry:
    """Guide pulleys of radius r about a_i (vertical axes; the cables are horizontal)."""
    r = robot.pulley_radius_mm
    a = _column(robot.frame_points_mm)
    sense = _column(robot.pulley_sense)
    qx, qy = x + rb[0] - a[:, 0], y + rb[1] - a[:, 1]
    centre_mm = np.hypot(qx, qy)
    if np.any(centre_mm <= r):
        k, i = np.argwhere(centre_mm.T <= r)[0]
        raise InputError(
            f"{robot.source}: the attachment point of cable {i + 1} comes within "
            f"pulley_radius_mm {r:g} mm of its pulley centre a_{i + 1} "
            f"({centre_mm[i, k]:.1f} mm at pose {k}); no tangent exists: check the geometry"
        )
    theta = np.arctan2(qy, qx) - sense * np.arccos(r / centre_mm)
    leave = (a[:, 0] + r * np.cos(theta), a[:, 1] + r * np.sin(theta), a[:, 2])
    d = (leave[0] - rb[0] - x, leave[1] - rb[1] - y, leave[2] - rb[2])
    free = np.sqrt(norm_sq(d))
    wrap = np.mod(sense * (theta - _column(robot.pulley_entry_rad)), 2.0 * math.pi)
    return Geometry(rb, d, r * wrap + free, _unit(d, free), free, leave, wrap)


def structure_of(rb: Vector, unit: Vector) -> np.ndarray:
    """A component-major, rows (3, 4, n): u_x, u_y and the moment arm (R b × u)_z."""
    return np.stack([unit[0], unit[1], rb[0] * unit[1] - rb[1] * unit[0]])


def rates_from_rows(rows: np.ndarray, pose_rate: Vector) -> np.ndarray:
    """``l̇ = −Aᵀ ẋ`` (4, n) from the structure matrices' rows (3, 4, n) and the pose rate."""
    return -np.einsum("ik...,i...->k...", rows, stacked(pose_rate))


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
    lengths = pose_geometry(robot, _pose(as_array(pose, "pose", 3))).lengths.T.copy()
    return lengths[0] if single else lengths


def home_lengths(robot: Robot) -> np.ndarray:
    """Cable lengths (4,) at the home pose (origin, yaw 0)."""
    return inverse_kinematics(robot, np.zeros(3))


def structure_matrix(robot: Robot, pose: np.ndarray) -> np.ndarray:
    """Structure matrix A (n, 3, 4) of the planar wrench (Fx N, Fy N, Mz N·mm) per unit tension.

    Column i is the horizontal part of the unit vector from attachment i to the point where cable
    i leaves the frame (a_i, or its pulley's tangent point T_i) and its moment arm
    ``(R b_i × u_i)_z`` (mm); the cable forces f balance the platform when ``A f = w``.
    """
    geometry = pose_geometry(robot, _pose(as_array(pose, "pose", 3)))
    return np.ascontiguousarray(structure_of(geometry.rb, geometry.unit).transpose(2, 0, 1))


def cable_rates(robot: Robot, pose: np.ndarray, pose_rate: np.ndarray) -> np.ndarray:
    """Cable rates ``l̇ = −Aᵀ ẋ`` (mm/s, (n, 4)) for poses and pose rates (mm/s, mm/s, rad/s)."""
    pose = as_array(pose, "pose", 3)
    pose_rate = as_array(pose_rate, "pose_rate", 3)
    if pose_rate.shape != pose.shape:
        raise ValueError(f"pose_rate must have the shape of pose {pose.shape}")
    g = pose_geometry(robot, _pose(pose))
    return rates_from_rows(structure_of(g.rb, g.unit), _pose(pose_rate)).T.copy()


def cable_accelerations_of(
    rb: Vector,
    lengths: np.ndarray,
    unit: Vector,
    rates: np.ndarray,
    pose_rate: Vector,
    pose_accel: Vector,
) -> np.ndarray:
    """``l̈`` (4, n) (:func:`cable_accelerations`), pose rates and accelerations as components."""
    yaw_rate, yaw_accel = pose_rate[2], pose_accel[2]
    d_dot = (  # ḋ = −ṗ − φ̇ E R b (E: quarter turn about Z)
        -pose_rate[0] + yaw_rate * rb[1],
        -pose_rate[1] - yaw_rate * rb[0],
        0.0,
    )
    d_ddot = (  # d̈ = −p̈ − φ̈ E R b + φ̇² R b
        -pose_accel[0] + yaw_accel * rb[1] + yaw_rate**2 * rb[0],
        -pose_accel[1] - yaw_accel * rb[0] + yaw_rate**2 * rb[1],
        0.0,
    )
    return (norm_sq(d_dot) - rates**2) / lengths + dot(unit, d_ddot)


def cable_accelerations(
    robot: Robot, pose: np.ndarray, pose_rate: np.ndarray, pose_accel: np.ndarray
) -> np.ndarray:
    """Cable accelerations ``l̈ = (|ḋ|² − l̇²)/L + u·d̈`` (mm/s², (n, 4)), d = a − p − R b, L the
    free length (the length itself without pulleys)."""
    pose = as_array(pose, "pose", 3)
    pose_rate = as_array(pose_rate, "pose_rate", 3)
    pose_accel = as_array(pose_accel, "pose_accel", 3)
    if pose_rate.shape != pose.shape or pose_accel.shape != pose.shape:
        raise ValueError(f"pose_rate and pose_accel must have the shape of pose {pose.shape}")
    g = pose_geometry(robot, _pose(pose))
    rate, accel = _pose(pose_rate), _pose(pose_accel)
    rates = rates_from_rows(structure_of(g.rb, g.unit), rate)
    return cable_accelerations_of(g.rb, g.free, g.unit, rates, rate, accel).T.copy()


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
    lengths = as_array(lengths_mm, "lengths_mm", N_CABLES)
    if not tol_mm > 0 or max_iter < 1:
        raise ValueError("tol_mm must be positive and max_iter at least 1")
    if initial_pose is None:
        pose = np.zeros((lengths.shape[0], 3))
    else:
        pose = np.broadcast_to(as_array(initial_pose, "initial_pose", 3), (len(lengths), 3))
        pose = pose.copy()
    radius_mm = float(np.max(np.linalg.norm(robot.platform_points_mm[:, :2], axis=1)))
    target = np.ascontiguousarray(lengths.T)
    blocks = sample_blocks(len(lengths))
    for _ in range(max_iter):
        step = np.concatenate([_gauss_newton_step(robot, pose[b], target[:, b]) for b in blocks])
        pose += step
        move = np.maximum(np.abs(step[:, 0]), np.abs(step[:, 1]))
        size = np.maximum(move, np.abs(step[:, 2]) * radius_mm)
        if size.max() < tol_mm:
            break
    else:
        raise InputError(
            f"{robot.source}: forward kinematics did not converge in {max_iter} iterations for "
            f"{int(np.sum(size >= tol_mm))} sample(s); the lengths fit no pose of this geometry"
        )
    return pose, (pose_geometry(robot, _pose(pose)).lengths - target).T.copy()


def _gauss_newton_step(robot: Robot, pose: np.ndarray, target: np.ndarray) -> np.ndarray:
    """One Gauss–Newton step (n, 3) of :func:`forward_kinematics` towards lengths ``target``
    (4, n), cable-major."""
    g = pose_geometry(robot, _pose(pose))
    minus = -structure_of(g.rb, g.unit)  # the Jacobian ∂l/∂pose = −Aᵀ, pulleys too
    normal = np.einsum("ikn,jkn->nij", minus, minus)  # JᵀJ
    gradient = np.einsum("ikn,kn->ni", minus, g.lengths - target)  # Jᵀ (l − l*)
    try:
        return -np.linalg.solve(normal, gradient[..., None])[..., 0]
    except np.linalg.LinAlgError:
        raise InputError(
            f"{robot.source}: forward kinematics met a singular configuration; "
            "check the geometry and the measured lengths"
        ) from None


# ------------------------------------------------------------------------------ drums, encoders
def drum_angles(
    robot: Robot, lengths_mm: np.ndarray, home_mm: np.ndarray | None = None
) -> np.ndarray:
    """Drum angles (rad) from the home lengths: ``θ = 2π Δl / sqrt((2π r)² + pitch²)``.

    Positive when the drum pays cable out. The exit point a_i is a fixed pulley, so the drum's
    axial travel along its groove does not change the free length. ``home_mm`` (default: the
    robot's home lengths) is the length at drum angle 0: the schedule passes the paid-out
    (unstretched) lengths and their home value (:func:`waistmodel.cables.tensions.home_paid_out`).
    """
    lengths = as_array(lengths_mm, "lengths_mm", N_CABLES)
    home = home_lengths(robot) if home_mm is None else home_mm
    per_turn_mm = math.hypot(2.0 * math.pi * robot.drum_radius_mm, robot.groove_pitch_mm)
    return 2.0 * math.pi * (lengths - home) / per_turn_mm


def paid_out_lengths(robot: Robot, lengths_mm: np.ndarray, tensions_N: np.ndarray) -> np.ndarray:
    """Unstretched lengths ``l0 = l / (1 + f / EA)`` (mm) the drums pay out for the geometric
    (stretched) lengths l under tensions f; l itself for rigid cables (EA None)."""
    lengths = as_array(lengths_mm, "lengths_mm", N_CABLES)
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
