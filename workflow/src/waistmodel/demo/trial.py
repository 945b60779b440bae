"""One synthetic waist-twisting trial whose answer is known (:func:`simulate`).

SYNTHETIC DATA: a standing phase, a lead-in to the ellipse, then slow counter-clockwise
waist-twisting cycles with per-cycle variation of amplitude, period and centre, measurement noise,
four waist markers on a rigid pelvis that yaws and tilts a little, hip/knee/ankle markers, short
gaps in several markers, one long gap in a single waist marker and planted abnormal cycles (a
centre jump, a hurried short cycle). :mod:`waistmodel.demo.synth` makes the demo cohort of them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy.ndimage import gaussian_filter1d

from waistmodel.labels import CORNER_ROLES, CROSS_ROLES

__all__ = ["CONVENTIONS", "SubjectSpec", "role_list", "simulate"]

# role names of the pelvis stage (waistmodel.labels) -> the demo's label conventions
CONVENTIONS = {
    "gait": dict(zip(CORNER_ROLES, ("LASI", "RASI", "LPSI", "RPSI"), strict=True)),
    "qualisys": dict(zip(CORNER_ROLES, ("L_IAS", "R_IAS", "L_IPS", "R_IPS"), strict=True)),
    "cross": dict(
        zip(CROSS_ROLES, ("WaistFront", "WaistBack", "WaistLeft", "WaistRight"), strict=True)
    ),
    "mapped": dict(zip(CROSS_ROLES, ("W1", "W2", "W3", "W4"), strict=True)),
}
_LEG_LABELS = dict.fromkeys(
    ("gait", "cross", "mapped"), ("LGTR", "RGTR", "LKNE", "RKNE", "LANK", "RANK")
)
_LEG_LABELS["qualisys"] = ("L_FTC", "R_FTC", "L_FLE", "R_FLE", "L_FAL", "R_FAL")
# marker offsets in the pelvis body frame (x forward, y left, z up), mm
_OFFSETS = {
    "front_left": (110.0, 120.0, 0.0),
    "front_right": (110.0, -120.0, 0.0),
    "back_left": (-110.0, 45.0, 15.0),
    "back_right": (-110.0, -45.0, 15.0),
    "front": (140.0, 0.0, -10.0),
    "back": (-120.0, 0.0, 20.0),
    "left": (0.0, 160.0, -5.0),
    "right": (0.0, -160.0, -5.0),
}
_HIP_OFFSET = (0.0, 95.0, -70.0)  # greater trochanter below and lateral of the pelvis centre
_CYCLES = ("amplitude", "centre", "omega", "n_cycles", "cycle", "planted")  # truth a static lacks


@dataclass(frozen=True)
class SubjectSpec:
    """Everything that defines one synthetic volunteer's trial."""

    subject: str
    file_format: str  # "csv" | "trc" | "c3d"
    convention: str  # key of CONVENTIONS
    prefix: str | None
    rate_hz: float
    leg_length_mm: float
    amplitude_x_mm: float
    amplitude_y_mm: float
    period_s: float
    n_cycles: int
    standing_s: float
    vertical: str  # lab axis pointing up: "z" or "y"
    heading_rad: float  # the subject's facing direction in the lab
    jump_cycle: int | None  # 1-based cycle with a centre jump
    hurried_cycle: int | None  # 1-based cycle done in a fraction of the period
    long_gap_role: str
    sheet_leg_length: bool  # whether the cohort sheet gives H
    seed: int
    noise_mm: float = 0.3
    amplitude_cv: float = 0.10
    period_cv: float = 0.05
    centre_walk_mm: float = 1.5
    jump_mm: float = 25.0
    hurried_fraction: float = 0.5
    extra: dict = field(default_factory=dict)
    lead_in_s: float = 1.2  # 0 with standing_s = 0: the trial starts in motion, on the ellipse
    static: bool = False  # a static trial: standing only, for standing_s seconds
    sway_mm: float = 0.0  # slow postural sway: amplitude (mm) anterior-posterior (subject X)
    sway_hz: float = 0.05
    sway_phase_rad: float = 0.0
    sway_ml_fraction: float = 0.3  # its medio-lateral amplitude (subject Y), a fraction of sway_mm


def role_list(convention: str) -> tuple[str, ...]:
    return tuple(CONVENTIONS[convention])


def _smoothstep(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def _rotation(yaw: np.ndarray, roll: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotation matrices R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cy, sy = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    out = np.empty((yaw.size, 3, 3))
    out[:, 0, 0] = cy * cp
    out[:, 0, 1] = cy * sp * sr - sy * cr
    out[:, 0, 2] = cy * sp * cr + sy * sr
    out[:, 1, 0] = sy * cp
    out[:, 1, 1] = sy * sp * sr + cy * cr
    out[:, 1, 2] = sy * sp * cr - cy * sr
    out[:, 2, 0] = -sp
    out[:, 2, 1] = cp * sr
    out[:, 2, 2] = cp * cr
    return out


def simulate(spec: SubjectSpec) -> dict:
    """Simulate one trial; return markers (subject-independent lab frame, mm) and the truth.

    Returns a dict with ``time_s`` (n,), ``labels`` (list), ``points_mm`` (n, m, 3, NaN in gaps),
    ``centre_mm`` (n, 3, the true lab-frame centroid of the four waist markers), ``true_points_mm``
    (noiseless markers without gaps) and ``truth``.
    """
    rng = np.random.default_rng(spec.seed)
    cycles = _cycle_parameters(spec, rng)
    time_s = np.arange(int(np.floor(cycles.total_s * spec.rate_hz)) + 1) * (1.0 / spec.rate_hz)
    path = _pelvis_path(spec, cycles, time_s)
    labels, roles, points, centre_subject = _body_points(spec, path, time_s)
    points_lab, centre_lab = _to_lab(spec, points, centre_subject)
    observed = points_lab + spec.noise_mm * rng.standard_normal(points_lab.shape)
    gaps = _plant_gaps(spec, rng, observed, labels, roles)
    waist_markers = dict(zip(roles, labels[: len(roles)], strict=True))
    return {
        "time_s": time_s,
        "labels": labels,
        "points_mm": observed,
        "centre_mm": centre_lab,
        "true_points_mm": points_lab,
        "truth": _truth(spec, cycles, waist_markers, gaps),
    }


class _Cycles(NamedTuple):
    """The per-cycle parameters of a trial (subject frame, relative to the standing centre)."""

    amp_x: np.ndarray
    amp_y: np.ndarray
    periods: np.ndarray
    centre: np.ndarray  # (n_cycles, 2)
    starts: np.ndarray  # cycle k spans [starts[k], starts[k + 1]] (s)
    total_s: float


def _cycle_parameters(spec: SubjectSpec, rng: np.random.Generator) -> _Cycles:
    """Each cycle's amplitudes, period and centre (a random walk), with the planted jump and
    hurried cycle; when each starts and how long the trial lasts."""
    n_cycles = spec.n_cycles
    amp_x = spec.amplitude_x_mm * (1 + spec.amplitude_cv * rng.standard_normal(n_cycles))
    amp_y = spec.amplitude_y_mm * (1 + spec.amplitude_cv * rng.standard_normal(n_cycles))
    periods = spec.period_s * (1 + spec.period_cv * rng.standard_normal(n_cycles))
    centre = np.cumsum(spec.centre_walk_mm * rng.standard_normal((n_cycles, 2)), axis=0)
    centre += rng.uniform(-6.0, 6.0, size=2)
    if spec.jump_cycle is not None:
        centre[spec.jump_cycle - 1, 0] += spec.jump_mm
    if spec.hurried_cycle is not None:
        periods[spec.hurried_cycle - 1] *= spec.hurried_fraction
    tail_s = 0.4 * spec.period_s  # the trial stops part-way through one more revolution
    starts = spec.standing_s + spec.lead_in_s + np.concatenate([[0.0], np.cumsum(periods)])
    total_s = spec.standing_s if spec.static else starts[-1] + tail_s  # static: standing only
    return _Cycles(amp_x, amp_y, periods, centre, starts, total_s)


class _Path(NamedTuple):
    """The pelvis centre's path in the subject frame and the twist phase."""

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    theta: np.ndarray  # twist phase (rad) within the current revolution
    still: np.ndarray  # standing or in the lead-in: no twist


def _pelvis_path(spec: SubjectSpec, cycles: _Cycles, time_s: np.ndarray) -> _Path:
    """Standing, a smooth lead-in, then the revolutions with parameters blended over each cycle
    boundary, smoothed like human motion, with postural and slow sway; z on the leg sphere."""
    n_cycles, starts, periods = spec.n_cycles, cycles.starts, cycles.periods
    # phase in revolutions: piecewise linear in time, cycle k spans [starts[k], starts[k+1]]
    all_periods = np.append(periods, periods[-1])
    knots_t = np.append(starts, starts[-1] + all_periods[-1])
    revolutions = np.interp(time_s, knots_t, np.arange(knots_t.size), left=np.nan, right=np.nan)
    moving = time_s >= starts[0]
    revolutions = np.where(moving, revolutions, 0.0)
    # parameters blend smoothly over +-8 % of a revolution around each cycle boundary
    cycle_index = np.clip(np.floor(revolutions).astype(int), 0, n_cycles - 1)
    frac = revolutions - np.floor(revolutions)

    def blended(values: np.ndarray) -> np.ndarray:
        values = np.append(values, values[-1:], axis=0)
        here = values[cycle_index]
        nxt = values[np.minimum(cycle_index + 1, n_cycles)]
        prev = values[np.maximum(cycle_index - 1, 0)]
        w_next = _smoothstep((frac - 0.92) / 0.16)
        w_prev = 1 - _smoothstep((frac + 0.08) / 0.16)
        w_prev = np.where(cycle_index == 0, 0.0, w_prev)
        if values.ndim == 2:
            w_next, w_prev = w_next[:, None], w_prev[:, None]
        return here * (1 - w_next - w_prev) + nxt * w_next + prev * w_prev

    ax, ay = blended(cycles.amp_x), blended(cycles.amp_y)
    cxy = blended(cycles.centre)
    theta = 2 * np.pi * frac
    x = cxy[:, 0] + ax * np.cos(theta)
    y = cxy[:, 1] + ay * np.sin(theta)
    # standing at the origin, then a smooth lead-in to the first cycle's start (theta = 0)
    lead = _smoothstep((time_s - spec.standing_s) / max(spec.lead_in_s, 1e-9))  # 0 s: no lead-in
    in_lead = time_s < starts[0]
    x = np.where(in_lead, lead * (cycles.centre[0, 0] + cycles.amp_x[0]), x)
    y = np.where(in_lead, lead * cycles.centre[0, 1], y)
    # human motion has no kinks: smooth the path over ~40 ms (amplitudes change by < 0.3 %)
    x = gaussian_filter1d(x, sigma=0.04 * spec.rate_hz, mode="nearest")
    y = gaussian_filter1d(y, sigma=0.04 * spec.rate_hz, mode="nearest")
    x = x + 0.4 * np.sin(2 * np.pi * 0.3 * time_s)  # a little postural sway
    if spec.sway_mm:  # slow sway, mostly anterior-posterior: a slow ellipse about the stance
        phase = 2 * np.pi * spec.sway_hz * time_s + spec.sway_phase_rad
        x = x + spec.sway_mm * np.sin(phase)
        y = y + spec.sway_ml_fraction * spec.sway_mm * np.cos(phase)
    H = spec.leg_length_mm
    z = np.sqrt(H**2 - x**2 - y**2) - H
    return _Path(x, y, z, theta, in_lead | ~moving)


def _body_points(
    spec: SubjectSpec, path: _Path, time_s: np.ndarray
) -> tuple[list[str], list[str], np.ndarray, np.ndarray]:
    """The waist and leg markers in the subject frame (mm) following the pelvis with its
    attitude; returns the labels (waist first), the waist roles, the points (n, m, 3) and the
    pelvis centre (n, 3)."""
    x, y, H = path.x, path.y, spec.leg_length_mm
    # pelvis attitude: yaw follows the twist a little, tilt towards the direction of the lean
    twist = np.where(path.still, 0.0, path.theta)
    yaw = np.deg2rad(6.0) * np.sin(twist) + np.deg2rad(1.0) * np.sin(2 * np.pi * 0.11 * time_s)
    roll = np.arcsin(np.clip(y / H, -1, 1)) * 0.8
    pitch = -np.arcsin(np.clip(x / H, -1, 1)) * 0.8
    rot = _rotation(yaw, roll, pitch)

    # ankles fixed on the floor; the standing pelvis centre is H + hip drop + ankle height up
    ankle_height = 80.0
    hip_drop = -_HIP_OFFSET[2]
    pelvis_height = ankle_height + H + hip_drop
    centre_subject = np.column_stack([x, y, path.z + pelvis_height])

    roles = role_list(spec.convention)
    waist_labels = [CONVENTIONS[spec.convention][r] for r in roles]
    leg_labels = list(_LEG_LABELS[spec.convention])
    offsets = np.array([_OFFSETS[r] for r in roles])
    offsets -= offsets.mean(axis=0)  # so the centroid of the four is the pelvis centre
    hip_offsets = np.array([_HIP_OFFSET, (_HIP_OFFSET[0], -_HIP_OFFSET[1], _HIP_OFFSET[2])])
    body = np.vstack([offsets, hip_offsets])
    moving_pts = centre_subject[:, None, :] + np.einsum("nij,mj->nmi", rot, body)
    ankles = np.array([[0.0, _HIP_OFFSET[1], ankle_height], [0.0, -_HIP_OFFSET[1], ankle_height]])
    hips = moving_pts[:, 4:6]
    knees = 0.5 * (hips + ankles[None]) + np.array([35.0, 0.0, 0.0])
    points = np.concatenate(
        [moving_pts[:, :4], hips, knees, np.broadcast_to(ankles, (time_s.size, 2, 3))], axis=1
    )
    # leg labels are ordered L/R hip, L/R knee, L/R ankle
    return waist_labels + leg_labels, roles, points, centre_subject


def _to_lab(
    spec: SubjectSpec, points: np.ndarray, centre_subject: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Subject frame -> lab frame (heading, lab origin, vertical axis): the points and the
    centre."""
    c, s = np.cos(spec.heading_rad), np.sin(spec.heading_rad)
    to_lab = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    lab_origin = np.array([420.0, -310.0, 0.0])
    if spec.vertical == "y":  # lab (x, y, z) = (subject-plane x, up, -subject-plane y)
        to_lab = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]) @ to_lab
        lab_origin = np.array([420.0, 0.0, 310.0])
    return points @ to_lab.T + lab_origin, centre_subject @ to_lab.T + lab_origin


def _plant_gaps(
    spec: SubjectSpec,
    rng: np.random.Generator,
    observed: np.ndarray,
    labels: list[str],
    roles: list[str],
) -> list[dict]:
    """Short gaps in several markers and one long one in a single waist marker, set to NaN in
    ``observed`` in place; returns them (the long one last)."""
    n = observed.shape[0]
    gaps = []
    for marker in rng.choice(len(labels), size=5, replace=False):
        length = int(rng.integers(2, max(3, int(0.08 * spec.rate_hz))))
        start = int(rng.integers(int(0.1 * n), int(0.9 * n)))
        observed[start : start + length, marker] = np.nan
        gaps.append({"marker": labels[marker], "start_frame": start, "frames": length})
    long_marker = roles.index(spec.long_gap_role)
    length = int(rng.uniform(0.6, 1.4) * spec.rate_hz)
    start = int(rng.integers(int(0.3 * n), int(0.7 * n)))
    observed[start : start + length, long_marker] = np.nan
    gaps.append({"marker": labels[long_marker], "start_frame": start, "frames": length})
    return gaps


def _truth(spec: SubjectSpec, cycles: _Cycles, waist_markers: dict, gaps: list[dict]) -> dict:
    """What the model should find: the means over the clean cycles, the planted abnormal
    cycles, the gaps and what a static or swaying trial is."""
    n_cycles, starts, periods = spec.n_cycles, cycles.starts, cycles.periods
    amp_x, amp_y, centre = cycles.amp_x, cycles.amp_y, cycles.centre
    clean = [k for k in range(1, n_cycles + 1) if k not in (spec.jump_cycle, spec.hurried_cycle)]
    idx = np.array(clean) - 1
    planted = []
    if spec.jump_cycle is not None:
        planted.append({"cycle": spec.jump_cycle, "kind": "centre jump", "reason": ">3σ"})
    if spec.hurried_cycle is not None:
        planted.append({"cycle": spec.hurried_cycle, "kind": "truncated", "reason": "incomplete"})
    for item in planted:
        k = item["cycle"] - 1
        item["start_s"], item["end_s"] = float(starts[k]), float(starts[k + 1])
    truth = {
        "subject": spec.subject,
        "synthetic": True,
        "leg_length_mm": spec.leg_length_mm,
        "amplitude_x_mm": float(amp_x[idx].mean()),
        "amplitude_y_mm": float(amp_y[idx].mean()),
        "centre_x_mm": float(centre[idx, 0].mean()),
        "centre_y_mm": float(centre[idx, 1].mean()),
        "omega_hz": float(np.mean(1.0 / periods[idx])),
        "omega_rad_per_sample": float(np.mean(2 * np.pi / (periods[idx] * spec.rate_hz))),
        "rate_hz": spec.rate_hz,
        "n_cycles": n_cycles,
        "cycle_starts_s": starts[:-1].tolist(),
        "cycle_ends_s": starts[1:].tolist(),
        "cycle_amplitude_x_mm": amp_x.tolist(),
        "cycle_amplitude_y_mm": amp_y.tolist(),
        "cycle_centre_mm": centre.tolist(),
        "planted_abnormal": planted,
        "standing_s": spec.standing_s,
        "vertical_axis": spec.vertical,
        "heading_rad": spec.heading_rad,
        "waist_markers": waist_markers,
        "gaps": gaps,
        "long_gap": gaps[-1],
    }
    if spec.static:  # no cycles: what a static trial is
        truth = {k: v for k, v in truth.items() if not k.startswith(_CYCLES)} | {"static": True}
    elif not spec.standing_s:
        truth |= {"starts_in_motion": True, "lead_in_s": spec.lead_in_s}
    if spec.sway_mm:  # x += ap_mm sin(2 pi hz t + phase_rad), y += ml_mm cos(...)
        ml_mm = spec.sway_ml_fraction * spec.sway_mm
        sway_truth = (spec.sway_mm, ml_mm, spec.sway_hz, spec.sway_phase_rad)
        truth["sway"] = dict(zip(("ap_mm", "ml_mm", "hz", "phase_rad"), sway_truth, strict=True))
    return truth
