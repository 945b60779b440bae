"""A recorded run against its schedule (docs: Method, "Checking a recorded run"): the controller
log's paid-out lengths (:func:`compare_log`), the captured platform's pose
(:func:`compare_platform`), the forward-kinematics residual of the logged lengths
(:func:`fk_residual`) and the verdict (:func:`verdict`).

A recording that cannot be judged is refused with an :class:`~waistmodel.errors.InputError`
naming its file: no motion, no alignment that explains the motion (errors over half of it: another
robot's or another schedule's recording), not covering the whole schedule, or a gap longer than
``max_gap_periods`` sampling intervals (the robot's control period, or the file's typical interval
if that is longer) inside the schedule's span.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.signal import butter, sosfiltfilt

from waistmodel.cables.kinematics import forward_kinematics, inverse_kinematics
from waistmodel.cables.robot import Robot
from waistmodel.errors import InputError
from waistmodel.track.align import Alignment, align, longest_gap, sample_at
from waistmodel.track.platform import PlatformPoses
from waistmodel.track.readers import RobotLog, Schedule

__all__ = [
    "LogComparison",
    "PlatformComparison",
    "compare_log",
    "compare_platform",
    "fk_residual",
    "verdict",
]

MIN_MOTION_FRACTION = 0.1
"""A recording moving less than this fraction of the schedule's largest motion has no motion."""

MAX_UNEXPLAINED_FRACTION = 0.5
"""At the best offset the RMS difference must stay below this fraction of the motion's RMS."""


@dataclass(frozen=True, eq=False)
class LogComparison:
    """The log at the schedule's times: offset (s), logged paid-out lengths and their errors
    (n, 4) mm, and the alignment's RMS (mm)."""

    offset_s: float
    logged_mm: np.ndarray
    errors_mm: np.ndarray
    alignment_rms_mm: float


@dataclass(frozen=True, eq=False)
class PlatformComparison:
    """The captured platform at the schedule's times: offset (s), pose (n, 3), horizontal
    distance from the scheduled path (n,) mm, and the lengths the pose implies (n, 4) mm."""

    offset_s: float
    pose: np.ndarray
    distance_mm: np.ndarray
    implied_mm: np.ndarray


def _checked_alignment(
    path: Path,
    what: str,
    t_ref: np.ndarray,
    ref: np.ndarray,
    t_rec: np.ndarray,
    rec: np.ndarray,
    unit: str,
    sampling: tuple[float, float],
) -> Alignment:
    """Align, refusing a recording without motion, without an alignment, not covering the whole
    schedule or with a gap (module docstring); ``sampling``: control period and gap periods."""
    scheduled = float(np.ptp(ref, axis=0).max())
    recorded = float(np.ptp(rec, axis=0).max())
    if scheduled <= 1.0:
        raise InputError(
            f"{path}: the schedule moves {what} by {scheduled:.2f} {unit} at most: there is no "
            "motion to align the recording by"
        )
    if recorded < MIN_MOTION_FRACTION * scheduled:
        raise InputError(
            f"{path}: no motion: the {what} move by {recorded:.2f} {unit} at most in the "
            f"recording, the schedule moves them by up to {scheduled:.1f} {unit}; is this a "
            "recording of the run?"
        )
    found = align(t_ref, ref, t_rec, rec)
    motion_rms = float(np.sqrt(np.mean((ref - ref.mean(axis=0)) ** 2)))
    if found.rms > MAX_UNEXPLAINED_FRACTION * motion_rms:
        raise InputError(
            f"{path}: cannot be aligned to the schedule: at the best offset "
            f"({found.offset_s:.3f} s) the {what} still differ by {found.rms:.1f} {unit} RMS, "
            f"{found.rms / motion_rms:.0%} of the motion's {motion_rms:.1f}; a recording of "
            "another schedule or another robot?"
        )
    interval = float(np.median(np.diff(t_rec)))
    duration = float(t_ref[-1])
    start, end = found.offset_s, found.offset_s + duration
    if start < t_rec[0] - interval:  # a trial's first measured pose may follow its first frame
        raise InputError(
            f"{path}: the recording starts {t_rec[0] - start:.3f} s after the schedule's start; "
            "it must cover the whole schedule: start recording before the run"
        )
    if end > t_rec[-1] + interval:
        raise InputError(
            f"{path}: the recording stops early: at {t_rec[-1]:.3f} s of its clock, "
            f"{end - t_rec[-1]:.3f} s before the schedule's end (it covers schedule t = 0 to "
            f"{t_rec[-1] - start:.3f} of {duration:.3f} s); record the whole run"
        )
    control_period_s, periods = sampling
    limit = periods * max(control_period_s, interval)
    gap, at = longest_gap(t_rec, start, end)
    if gap > limit:
        raise InputError(
            f"{path}: a gap of {gap:.3f} s after {at:.3f} s of the recording's clock (schedule "
            f"t = {at - start:.3f} s); at most {limit:.3f} s are allowed (track.max_gap_periods "
            f"{periods:g} x {max(control_period_s, interval) * 1000:.3g} ms sampling)"
        )
    return found


def compare_log(
    schedule: Schedule, log: RobotLog, control_period_s: float, max_gap_periods: float
) -> LogComparison:
    """The log's paid-out lengths against the schedule's ``lc``: e(t) = l_log(t + τ) − lc(t)."""
    found = _checked_alignment(
        log.path,
        "cable lengths",
        schedule.t_s,
        schedule.paid_out_mm,
        log.t_s,
        log.paid_out_mm,
        "mm",
        (control_period_s, max_gap_periods),
    )
    times = np.clip(schedule.t_s + found.offset_s, log.t_s[0], log.t_s[-1])
    logged = sample_at(log.t_s, log.paid_out_mm, times)
    return LogComparison(found.offset_s, logged, logged - schedule.paid_out_mm, found.rms)


def compare_platform(
    schedule: Schedule,
    poses: PlatformPoses,
    path: Path,
    robot: Robot,
    control_period_s: float,
    max_gap_periods: float,
    lowpass_hz: float | None = None,
) -> PlatformComparison:
    """The captured platform path against the schedule's (x, y; yaw scheduled 0), and the cable
    lengths its poses imply (inverse kinematics). ``lowpass_hz``: the pose is filtered first
    (zero-lag Butterworth, 4th order in total, over the frames where it is measured, the short
    gaps between them bridged linearly)."""
    valid = poses.valid
    if valid.sum() < 2:
        raise InputError(f"{path}: the platform's pose is never measured (three markers)")
    t_rec, pose = poses.t_s[valid], poses.pose[valid]
    pose = np.column_stack([pose[:, :2], np.unwrap(pose[:, 2])])
    if lowpass_hz is not None:
        pose = _lowpass(t_rec, pose, lowpass_hz)
    found = _checked_alignment(
        path,
        "platform position",
        schedule.t_s,
        schedule.platform_mm,
        t_rec,
        pose[:, :2],
        "mm",
        (control_period_s, max_gap_periods),
    )
    times = np.clip(schedule.t_s + found.offset_s, t_rec[0], t_rec[-1])
    measured = sample_at(t_rec, pose, times)
    distance = np.hypot(*(measured[:, :2] - schedule.platform_mm).T)
    return PlatformComparison(
        found.offset_s, measured, distance, inverse_kinematics(robot, measured)
    )


def _lowpass(t_s: np.ndarray, values: np.ndarray, cutoff_hz: float) -> np.ndarray:
    """Zero-lag Butterworth low-pass (order 2, forward and backward) of samples at times ``t_s``
    (their typical rate; the filter is skipped when the cut-off is not below half of it)."""

    rate_hz = 1.0 / float(np.median(np.diff(t_s)))
    if cutoff_hz >= 0.5 * rate_hz or len(t_s) < 16:
        return values
    grid = t_s[0] + np.arange(round((t_s[-1] - t_s[0]) * rate_hz) + 1) / rate_hz
    regular = np.column_stack([np.interp(grid, t_s, v) for v in values.T])
    smooth = sosfiltfilt(butter(2, cutoff_hz, fs=rate_hz, output="sos"), regular, axis=0)
    return np.column_stack([np.interp(t_s, grid, v) for v in smooth.T])


def fk_residual(robot: Robot, schedule: Schedule, paid_out_mm: np.ndarray) -> np.ndarray:
    """Forward-kinematics residual (n, 4) mm of logged paid-out lengths: how far the four lengths
    are from fitting any pose (slack or a slipping drum). Elastic cables: the geometric length
    is the paid-out length stretched by the scheduled tension."""
    lengths = paid_out_mm
    if robot.cable_axial_stiffness_N is not None:
        lengths = paid_out_mm * (1.0 + schedule.tensions_N / robot.cable_axial_stiffness_N)
    start = np.column_stack([schedule.platform_mm, np.zeros(len(lengths))])
    _, residual = forward_kinematics(robot, lengths, initial_pose=start)
    return residual


def verdict(
    cable_max_mm: list[float], platform_max_mm: float | None, settings: dict
) -> tuple[str, list[str]]:
    """``("pass" | "fail", reasons)`` against ``track.max_cable_error_mm`` and
    ``track.max_platform_error_mm``."""
    reasons = [
        f"cable {i} length error {value:.2f} mm exceeds track.max_cable_error_mm "
        f"{settings['max_cable_error_mm']:g}"
        for i, value in enumerate(cable_max_mm, start=1)
        if value > settings["max_cable_error_mm"]
    ]
    if platform_max_mm is not None and platform_max_mm > settings["max_platform_error_mm"]:
        reasons.append(
            f"platform position error {platform_max_mm:.2f} mm exceeds "
            f"track.max_platform_error_mm {settings['max_platform_error_mm']:g}"
        )
    return ("fail" if reasons else "pass"), reasons
