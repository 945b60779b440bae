"""The cables' arithmetic is the einsum and np.cross formulation's, bit for bit.

The kinematics, tensions and clearance once summed their small axes (3 components, 4 cables)
with ``np.einsum`` and ``np.cross``; they now use explicit component arithmetic in the order
numpy's einsum rounds in (faster, same results). The einsum formulation is kept here as the
reference, and every rewritten function must reproduce it exactly (bits, signed zeros included)
over varied inputs: poses with and without yaw, guide pulleys, stretching cables, rest (zero
rates), degenerate structure matrices and segment pairs.
"""

from __future__ import annotations

import copy
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from waistmodel.cables import kinematics, tensions
from waistmodel.cables.clearance import segment_distances
from waistmodel.cables.robotfile import robot_from_dict
from waistmodel.cables.schedule import compute_schedule
from waistmodel.cables.tensions import distribute_tensions

ROOT = Path(__file__).resolve().parents[1]
DATA = yaml.safe_load((ROOT / "config" / "robot.yaml").read_text(encoding="utf-8"))
N = 4


def same_bits(a, b) -> bool:
    """Equal as IEEE doubles: values, shapes and the signs of zeros (np.array_equal says
    −0 == +0)."""
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    if a.dtype.kind != "f":
        return np.array_equal(a, b)
    return np.array_equal(a, b, equal_nan=True) and np.array_equal(np.signbit(a), np.signbit(b))


# ------------------------------------------------------------ the reference: the einsum code


def ref_geometry(robot, pose):
    """(rb, d, lengths, unit, free, leave, wrap) as (n, 4, 3) arrays, the einsum formulation."""
    cos = np.cos(pose[:, 2])[:, None]
    sin = np.sin(pose[:, 2])[:, None]
    b = robot.platform_points_mm
    rb = np.empty((pose.shape[0], N, 3))
    rb[..., 0] = cos * b[:, 0] - sin * b[:, 1]
    rb[..., 1] = sin * b[:, 0] + cos * b[:, 1]
    rb[..., 2] = b[:, 2]
    if robot.pulley_radius_mm > 0:
        r, a, sense = robot.pulley_radius_mm, robot.frame_points_mm, robot.pulley_sense
        qx = pose[:, 0:1] + rb[..., 0] - a[:, 0]
        qy = pose[:, 1:2] + rb[..., 1] - a[:, 1]
        theta = np.arctan2(qy, qx) - sense * np.arccos(r / np.hypot(qx, qy))
        leave = np.empty_like(rb)
        leave[..., 0] = a[:, 0] + r * np.cos(theta)
        leave[..., 1] = a[:, 1] + r * np.sin(theta)
        leave[..., 2] = a[:, 2]
        d = leave - rb
        d[..., 0] -= pose[:, 0:1]
        d[..., 1] -= pose[:, 1:2]
        free = np.sqrt(np.einsum("nik,nik->ni", d, d))
        wrap = np.mod(sense * (theta - robot.pulley_entry_rad), 2.0 * math.pi)
        return rb, d, r * wrap + free, d / free[..., None], free, leave, wrap
    d = robot.frame_points_mm - rb
    d[..., 0] -= pose[:, 0:1]
    d[..., 1] -= pose[:, 1:2]
    lengths = np.sqrt(np.einsum("nik,nik->ni", d, d))
    leave = np.broadcast_to(robot.frame_points_mm, d.shape)
    return rb, d, lengths, d / lengths[..., None], lengths, leave, None


def ref_structure(rb, unit):
    moment = rb[..., 0] * unit[..., 1] - rb[..., 1] * unit[..., 0]
    return np.stack([unit[..., 0], unit[..., 1], moment], axis=1)


def ref_accelerations(rb, d, lengths, unit, rates, pose_rate, pose_accel):
    yaw_rate = pose_rate[:, 2:3]
    yaw_accel = pose_accel[:, 2:3]
    d_dot = np.zeros_like(d)
    d_dot[..., 0] = -pose_rate[:, 0:1] + yaw_rate * rb[..., 1]
    d_dot[..., 1] = -pose_rate[:, 1:2] - yaw_rate * rb[..., 0]
    d_ddot = np.zeros_like(d)
    d_ddot[..., 0] = -pose_accel[:, 0:1] + yaw_accel * rb[..., 1] + yaw_rate**2 * rb[..., 0]
    d_ddot[..., 1] = -pose_accel[:, 1:2] - yaw_accel * rb[..., 0] + yaw_rate**2 * rb[..., 1]
    speed_sq = np.einsum("nik,nik->ni", d_dot, d_dot)
    return (speed_sq - rates**2) / lengths + np.einsum("nik,nik->ni", unit, d_ddot)


def ref_forward_kinematics(robot, lengths, tol_mm=1e-10, max_iter=50):
    pose = np.zeros((lengths.shape[0], 3))
    radius_mm = float(np.max(np.linalg.norm(robot.platform_points_mm[:, :2], axis=1)))
    for _ in range(max_iter):
        rb, _, current, unit, *_ = ref_geometry(robot, pose)
        jac = -ref_structure(rb, unit).transpose(0, 2, 1)
        normal = np.einsum("nki,nkj->nij", jac, jac)
        gradient = np.einsum("nki,nk->ni", jac, current - lengths)
        step = -np.linalg.solve(normal, gradient[..., None])[..., 0]
        pose += step
        size = np.maximum(np.abs(step[:, :2]).max(axis=1), np.abs(step[:, 2]) * radius_mm)
        if size.max() < tol_mm:
            break
    return pose, ref_geometry(robot, pose)[2] - lengths


def ref_tensions(structure, wrench, f_min, f_max, offsets):
    """(nominal, h, by_offset (k, n, 4), singular), the einsum formulation."""
    cols = [structure[:, :, j] for j in range(N)]

    def det3(x, y, z):
        return np.einsum("ni,ni->n", x, np.cross(y, z))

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
    rows = [gram[:, i, :] for i in range(3)]
    adjugate = np.stack(
        [np.cross(rows[1], rows[2]), np.cross(rows[2], rows[0]), np.cross(rows[0], rows[1])], axis=1
    )
    inverse = adjugate / det3(*rows)[:, None, None]
    pinv = structure.transpose(0, 2, 1) @ inverse
    mid = 0.5 * (f_min + f_max)
    nominal = mid + np.einsum("nij,nj->ni", pinv, wrench - mid * structure.sum(axis=2))
    by_offset = nominal + np.tensordot(offsets, pinv, axes=([1], [2]))
    return nominal, h, by_offset, singular


def ref_segment_distances(start, end):
    first = np.array([i for i, _ in itertools.combinations(range(N), 2)])
    second = np.array([j for _, j in itertools.combinations(range(N), 2)])
    p1, p2 = start[:, first], start[:, second]
    d1, d2 = end[:, first] - p1, end[:, second] - p2
    r = p1 - p2
    a = np.einsum("npk,npk->np", d1, d1)
    e = np.einsum("npk,npk->np", d2, d2)
    b = np.einsum("npk,npk->np", d1, d2)
    c = np.einsum("npk,npk->np", d1, r)
    f = np.einsum("npk,npk->np", d2, r)
    denom = a * e - b * b
    parallel = denom <= 1e-12 * a * e
    s = np.where(parallel, 0.0, np.clip((b * f - c * e) / np.where(parallel, 1.0, denom), 0, 1))
    t = (b * s + f) / e
    s = np.where(
        t < 0.0, np.clip(-c / a, 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / a, 0.0, 1.0), s)
    )
    t = np.clip(t, 0.0, 1.0)
    gap = r + s[..., None] * d1 - t[..., None] * d2
    return np.sqrt(np.einsum("npk,npk->np", gap, gap))


# ------------------------------------------------------------------------------- the inputs

ROBOTS = {
    "point": {},
    "pulleys": {"pulley_radius_mm": 25.0},
    "pulleys-stretch": {"pulley_radius_mm": 20.0, "cable_axial_stiffness_N": 2e5},
    "stretch": {"cable_axial_stiffness_N": 5e4},
    "tilted": {  # attachments above and below the frame points: cables not horizontal
        "platform_points_mm": [[250, -300, 90], [250, 300, 40], [-250, 300, 150], [-250, -300, 95]]
    },
}


def make_robot(name):
    data = copy.deepcopy(DATA)
    data.update(ROBOTS[name])
    return robot_from_dict(data, source=f"{name}.yaml")


def motion(n, seed, yaw=True, rest=False):
    """Poses, rates and accelerations: random in the workspace, the yaw zero (as the schedule
    has it: +0.0) or random; ``rest``: every rate and acceleration exactly zero."""
    rng = np.random.default_rng(seed)
    pose = np.column_stack([rng.uniform(-150, 150, (n, 2)), rng.uniform(-0.15, 0.15, n)])
    rate = np.column_stack([rng.normal(0, 50, (n, 2)), rng.normal(0, 0.2, n)])
    accel = np.column_stack([rng.normal(0, 200, (n, 2)), rng.normal(0, 0.5, n)])
    pose[:5, :2] = [[0, 0], [-0.0, 0.0], [0.0, -0.0], [150, 0], [0, -150]]  # home, axes, -0
    if not yaw:
        for array in (pose, rate, accel):
            array[:, 2] = 0.0
    if rest:
        rate[:] = accel[:] = 0.0
    rate[:3] = accel[:3] = 0.0  # a few samples at rest in every case
    return pose, rate, accel


CASES = [
    (name, seed, yaw, rest)
    for name in ROBOTS
    for seed, yaw, rest in ((1, True, False), (2, False, False), (3, False, True))
]


# -------------------------------------------------------------------------------- the tests


@pytest.mark.parametrize(("name", "seed", "yaw", "rest"), CASES)
def test_kinematics_equal_the_einsum_formulation(name, seed, yaw, rest):
    robot = make_robot(name)
    pose, rate, accel = motion(3000, seed, yaw, rest)
    rb, d, lengths, unit, free, leave, wrap = ref_geometry(robot, pose)
    g = kinematics.pose_geometry(robot, tuple(pose.T))  # cable-major: (4, n) or (4, 1)
    assert same_bits(g.lengths.T, lengths) and same_bits(g.free.T, free)
    for k in range(3):
        for new, old in ((g.rb, rb), (g.d, d), (g.unit, unit), (g.leave, leave)):
            assert same_bits(np.broadcast_to(new[k], lengths.T.shape).T, old[..., k])
    assert (g.wrap is None and wrap is None) or same_bits(g.wrap.T, wrap)
    structure = ref_structure(rb, unit)
    assert same_bits(kinematics.structure_matrix(robot, pose), structure)
    rates = -np.einsum("nji,nj->ni", structure, rate)
    assert same_bits(kinematics.cable_rates(robot, pose, rate), rates)
    accels = ref_accelerations(rb, d, free, unit, rates, rate, accel)
    assert same_bits(kinematics.cable_accelerations(robot, pose, rate, accel), accels)
    assert same_bits(kinematics.inverse_kinematics(robot, pose), lengths)


@pytest.mark.parametrize("name", ["point", "pulleys", "tilted"])
def test_forward_kinematics_equals_the_einsum_formulation(name):
    robot = make_robot(name)
    pose, _, _ = motion(5000, 5)
    lengths = kinematics.inverse_kinematics(robot, pose)
    lengths[::7, 1] += 0.5  # inconsistent lengths: residuals that are not zero
    found, residual = kinematics.forward_kinematics(robot, lengths)
    expected, expected_residual = ref_forward_kinematics(robot, lengths)
    assert same_bits(found, expected) and same_bits(residual, expected_residual)


def wrench_cases(n, seed):
    rng = np.random.default_rng(seed)
    wrench = np.column_stack([rng.uniform(-40, 40, (n, 2)), rng.uniform(-5e3, 5e3, n)])
    wrench[:4] = [[0.0, 0.0, 0.0], [-0.0, 0.0, -0.0], [10.0, 0.0, 0.0], [0.0, -5.0, 0.0]]
    return wrench


@pytest.mark.parametrize(("name", "seed", "yaw", "rest"), CASES)
def test_tensions_equal_the_einsum_formulation(name, seed, yaw, rest):
    robot = make_robot(name)
    pose, _, _ = motion(9000, seed, yaw, rest)  # three blocks of samples
    structure = kinematics.structure_matrix(robot, pose)
    # degenerate rows: a singular matrix (two equal columns and a zero moment row), zeros
    structure[5] = 0.0
    structure[6, :, 1] = structure[6, :, 0]
    structure[6, 2] = 0.0
    structure[7] = -0.0
    wrench = wrench_cases(len(pose), seed)
    centre = robot.wrench_box.mean(axis=1)
    offsets = centre - robot.wrench_corners
    dist = distribute_tensions(structure, wrench, (20.0, 600.0), wrench_offsets=offsets)
    nominal, h, by_offset, singular = ref_tensions(structure, wrench, 20.0, 600.0, offsets)
    assert singular[5] and singular[6] and singular[7]
    assert same_bits(dist.singular, singular)
    assert same_bits(dist.tensions_N, nominal) and same_bits(dist.null_space, h)
    assert same_bits(dist.corner_tensions_N, by_offset.transpose(1, 2, 0))
    assert same_bits(dist.worst_min_N, by_offset.min(axis=0))
    assert same_bits(dist.worst_max_N, by_offset.max(axis=0))
    one = distribute_tensions(structure, wrench, (20.0, 600.0))  # no offsets: one at zero
    assert same_bits(
        one.tensions_N, ref_tensions(structure, wrench, 20.0, 600.0, np.zeros((1, 3)))[0]
    )


def segment_cases(n, seed):
    """Random segments (n, 4, 3) with exact hits: parallel, collinear, crossing, touching."""
    rng = np.random.default_rng(seed)
    start = rng.uniform(-500, 500, (n, N, 3))
    end = start + rng.uniform(-400, 400, (n, N, 3))
    start[0], end[0] = (
        [[0, 0, 0], [0, 1, 0], [5, 0, 0], [0, 0, 3]],
        [[2, 0, 0]] * 2 + [[6, 0, 0]] * 2,
    )
    start[1], end[1] = [[0, 0, 0], [1, 0, 0], [0, 2, 0], [3, 3, 0]], [[1, 0, 0], [2, 0, 0]] * 2
    start[2, :, 2] = end[2, :, 2] = 0.0  # one plane
    start[3], end[3] = -start[3], -end[3]
    start[4] = 0.0  # one common start
    return start, end


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_segment_distances_equal_the_einsum_formulation(seed):
    start, end = segment_cases(5000, seed)
    assert same_bits(segment_distances(start, end), ref_segment_distances(start, end))
    # the schedule's case: fixed leaving points given once, a (4,) component per axis
    fixed = np.broadcast_to(start[7], start.shape)
    assert same_bits(
        segment_distances(fixed, end), ref_segment_distances(np.ascontiguousarray(fixed), end)
    )


@pytest.mark.parametrize("name", list(ROBOTS))
def test_schedule_equals_the_einsum_formulation(name):
    """compute_schedule on a zero-yaw path, as the stage runs it, against the reference."""
    robot = make_robot(name)
    pose, rate, accel = motion(9000, 9, yaw=False)  # three blocks of samples
    position, velocity, acceleration = (
        np.column_stack([-x[:, 0], -x[:, 1], np.linspace(-5, 0, len(x))])
        for x in (pose, rate, accel)
    )
    t_s = np.arange(len(pose)) / 1000.0
    schedule = compute_schedule(robot, t_s, position, velocity, acceleration)
    table = schedule.table
    # the reference, as compute_schedule computed it with einsum
    p, v, a = (
        np.column_stack([0.0 - x[:, 0], 0.0 - x[:, 1], np.zeros(len(x))])
        for x in (position, velocity, acceleration)
    )
    rb, d, lengths, unit, free, leave, wrap = ref_geometry(robot, p)
    structure = ref_structure(rb, unit)
    rates = -np.einsum("nji,nj->ni", structure, v)
    accels = ref_accelerations(rb, d, free, unit, rates, v, a)
    centre = robot.wrench_box.mean(axis=1)
    inertia = np.zeros((len(p), 3))
    inertia[:, :2] = robot.moving_mass_kg * a[:, :2] * 1e-3
    nominal, _, by_offset, _ = ref_tensions(
        structure,
        inertia - centre,
        robot.tension_min_N,
        robot.tension_max_N,
        centre - robot.wrench_corners,
    )
    attachment = rb.copy()
    attachment[..., :2] += p[:, None, :2]
    leave = np.ascontiguousarray(leave)
    clearance = ref_segment_distances(leave, attachment) - (robot.cable_diameter_mm or 0.0)
    for prefix, values in (("l", lengths), ("dl", rates), ("f", nominal), ("ddl", accels)):
        columns = [c for c in table.columns if c.startswith(prefix) and c[len(prefix)].isdigit()]
        assert same_bits(table[columns].to_numpy(), values), prefix
    assert same_bits(schedule.tension.corner_tensions_N, by_offset.transpose(1, 2, 0))
    assert same_bits(schedule.clearance_mm, clearance)
    assert (wrap is None and schedule.wrap_rad is None) or same_bits(schedule.wrap_rad, wrap)


def signed_zeros(shape, seed):
    """Random values with many exact zeros of either sign, and ones."""
    rng = np.random.default_rng(seed)
    values = rng.normal(0, 10, shape)
    pick = rng.integers(0, 5, shape)
    values[pick == 0] = 0.0
    values[pick == 1] = -0.0
    values[pick == 2] = np.sign(values[pick == 2])
    return values


@pytest.mark.parametrize("seed", [1, 2])
def test_sums_round_like_einsum(seed):
    """The helpers against np.einsum itself, on the layouts they replace it on."""
    u, v = signed_zeros((20000, 4, 3), seed), signed_zeros((20000, 4, 3), seed + 10)
    dot = kinematics.dot(tuple(u[..., k] for k in range(3)), tuple(v[..., k] for k in range(3)))
    assert same_bits(dot, np.einsum("nik,nik->ni", u, v))
    norm = kinematics.norm_sq(tuple(u[..., k] for k in range(3)))
    assert same_bits(norm, np.einsum("nik,nik->ni", u, u))
    a = signed_zeros((20000, 3, 4), seed + 20)
    rows = np.ascontiguousarray(a.transpose(1, 2, 0))  # component-major (3, 4, n)
    assert same_bits(
        kinematics.gram_matrix(rows).transpose(2, 0, 1), np.einsum("nik,njk->nij", a, a)
    )
    r = signed_zeros((20000, 4), seed + 30)
    gradient = kinematics._sum4((-rows * r.T).transpose(1, 0, 2)).T
    assert same_bits(gradient, np.einsum("nki,nk->ni", -a.transpose(0, 2, 1), r))
    v = signed_zeros((20000, 3), seed + 40)
    rates = kinematics.rates_from_rows(rows, tuple(v.T)).T
    assert same_bits(rates, -np.einsum("nji,nj->ni", a, v))
    cols = [tuple(a[:, i, j] for i in range(3)) for j in range(4)]
    det = tensions._column_det3(cols[0], cols[1], cols[2])
    x, y, z = (a[:, :, j] for j in range(3))
    assert same_bits(det, np.einsum("ni,ni->n", x, np.cross(y, z)))
    assert same_bits(np.stack(tensions._cross(tuple(y.T), tuple(z.T)), axis=1), np.cross(y, z))


@pytest.mark.parametrize(("block", "n"), [(1, 150), (37, 2500), (1000, 2500)])
def test_blocks_of_samples_change_no_bit(monkeypatch, block, n):
    """Schedules, tensions and forward kinematics come in blocks of samples: any block size
    (here down to one sample) gives the same bits as the default."""
    robot = make_robot("pulleys-stretch")
    pose, rate, accel = motion(n, 4, yaw=False)
    t_s = np.arange(len(pose)) / 1000.0
    path = [np.column_stack([-x[:, 0], -x[:, 1], np.zeros(len(x))]) for x in (pose, rate, accel)]
    wrench = wrench_cases(len(pose), 4)
    offsets = robot.wrench_box.mean(axis=1) - robot.wrench_corners

    def run():
        schedule = compute_schedule(robot, t_s, *path)
        structure = kinematics.structure_matrix(robot, pose)
        dist = distribute_tensions(structure, wrench, (20.0, 600.0), wrench_offsets=offsets)
        found = kinematics.forward_kinematics(robot, schedule.lengths_mm)
        return [
            schedule.table.to_numpy(),
            schedule.clearance_mm,
            schedule.wrap_rad,
            schedule.tension.corner_tensions_N,
            dist.tensions_N,
            dist.corner_tensions_N,
            dist.null_space,
            dist.feasible,
            *found,
        ]

    expected = run()
    monkeypatch.setattr(kinematics, "BLOCK", block)
    for new, old in zip(run(), expected, strict=True):
        assert same_bits(new, old)
