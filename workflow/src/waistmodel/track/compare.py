"""A recorded run against its schedule (docs: Method, "Checking a recorded run"): the controller
log's paid-out lengths (:func:`compare_log`), the captured platform's pose
(:func:`compare_platform`), the forward-kinematics residual of the logged lengths
(:func:`fk_residual`) and the verdict (:func:`verdict`).

Every recorded sample inside the schedule's span is judged: its difference from the schedule
interpolated at its time (after the offset); the maximum and RMS errors are over those samples.
Before anything is aligned, the recording's sampling is checked (:func:`check_sampling`, linear in
its length): no interval between consecutive samples longer than ``max_gap_periods`` nominal
periods (the robot's control period for a log, the trial's frame period for a trial; rows without
a sample, frames without a pose, count as missing) and long enough to cover the schedule.

A recording that cannot be judged is refused with an :class:`~waistmodel.errors.InputError`
naming its file: a gap, too short, no motion, no alignment that explains the motion (errors over
half of it: another robot's or another schedule's recording), or not covering the whole schedule
at its offset.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.signal import butter, sosfiltfilt

from waistmodel.cables.kinematics import forward_kinematics, inverse_kinematics
from waistmodel.cables.robot import Robot
from waistmodel.errors import InputError
from waistmodel.track.align import Alignment, align, judged_samples, longest_gap, sample_at
from waistmodel.track.platform import PlatformPoses
from waistmodel.track.readers import RobotLog, Schedule

__all__ = [
    "Judgement",
    "LogComparison",
    "PlatformComparison",
    "Sampling",
    "check_sampling",
    "compare_log",
    "compare_platform",
    "fk_residual",
    "verdict",
]

MIN_MOTION_FRACTION = 0.1
"""A recording moving less than this fraction of the schedule's largest motion has no motion."""

MAX_UNEXPLAINED_FRACTION = 0.5
"""At the best offset the RMS difference must stay below this fraction of the motion's RMS."""

UNIT_HINT_FACTOR = 100.0
"""A median step this many nominal periods long or more suggests t_s in another unit."""


@dataclass(frozen=True)
class Sampling:
    """How a recording should be sampled: its nominal period (s: the robot's control period for
    a log, the frame period for a trial) and the longest gap allowed, in nominal periods."""

    nominal_period_s: float
    max_gap_periods: float

    @property
    def max_gap_s(self) -> float:
        return self.max_gap_periods * self.nominal_period_s


@dataclass(frozen=True, eq=False)
class Judgement:
    """Every recorded sample inside the schedule's span against the schedule at its time:
    how many were judged, how many rows of the recording had no sample (``missing``), how many
    samples lie before the schedule's start or after its end (``outside``, not judged), the
    longest interval between samples (s), and per channel the max |error| and the RMS error."""

    judged: int
    missing: int
    outside: int
    longest_gap_s: float
    max_abs: np.ndarray
    rms: np.ndarray

    def summary(self) -> dict:
        """The counts as execution.json states them."""
        return {
            "samples_judged": self.judged,
            "samples_missing": self.missing,
            "samples_outside_schedule": self.outside,
            "longest_gap_s": self.longest_gap_s,
        }


@dataclass(frozen=True, eq=False)
class LogComparison:
    """The log against the schedule: offset (s), the logged paid-out lengths at the schedule's
    times and their errors (n, 4) mm (the figure's series), the alignment's RMS (mm) and the
    judgement of every logged sample (the verdict's figures, mm)."""

    offset_s: float
    logged_mm: np.ndarray
    errors_mm: np.ndarray
    alignment_rms_mm: float
    judgement: Judgement


@dataclass(frozen=True, eq=False)
class PlatformComparison:
    """The captured platform at the schedule's times: offset (s), pose (n, 3), horizontal
    distance from the scheduled path (n,) mm, the lengths the pose implies (n, 4) mm, and the
    judgement of every frame with a pose (its distance from the path, mm)."""

    offset_s: float
    pose: np.ndarray
    distance_mm: np.ndarray
    implied_mm: np.ndarray
    judgement: Judgement


def check_sampling(
    path: Path, t_s: np.ndarray, duration_s: float, sampling: Sampling
) -> tuple[float, float]:
    """Refuse a recording (times ``t_s`` of its samples, s) whose clock does not increase, that
    has a gap longer than ``sampling.max_gap_s`` anywhere or that is shorter than the schedule
    (``duration_s``); linear in its length, before anything is aligned. Returns the longest gap
    and the time it starts."""
    limit = sampling.max_gap_s
    steps = np.diff(t_s)
    if t_s.size < 2 or not np.all(np.isfinite(t_s)) or not np.all(steps > 0):
        raise InputError(f"{path}: the recording's times are not finite and increasing")
    gap, at = longest_gap(t_s)
    if not gap <= limit:
        median_s = float(np.median(steps))
        hint = (
            f"; its median step is {median_s:.4g} s, {median_s / sampling.nominal_period_s:.3g} "
            "nominal periods: is t_s in seconds?"
            if median_s >= UNIT_HINT_FACTOR * sampling.nominal_period_s
            else ": record again, or raise track.max_gap_periods if it is sampled that sparsely"
        )
        raise InputError(
            f"{path}: a gap of {gap:.3f} s after {at:.3f} s of the recording's clock; at most "
            f"{limit:.3f} s are allowed (track.max_gap_periods {sampling.max_gap_periods:g} x "
            f"{sampling.nominal_period_s * 1000:.3g} ms nominal period; rows without a sample "
            f"count as missing){hint}"
        )
    length_s = float(t_s[-1] - t_s[0])
    if not length_s >= duration_s - sampling.nominal_period_s:
        raise InputError(
            f"{path}: the recording stops early: it lasts {length_s:.3f} s, the schedule "
            f"{duration_s:.3f} s; record the whole run"
        )
    return gap, at


def _check_motion(path: Path, what: str, ref: np.ndarray, rec: np.ndarray, unit: str) -> None:
    """Refuse a schedule or a recording without motion."""
    scheduled = float(np.ptp(ref, axis=0).max())
    recorded = float(np.ptp(rec, axis=0).max())
    if not scheduled > 1.0:
        raise InputError(
            f"{path}: the schedule moves {what} by {scheduled:.2f} {unit} at most: there is no "
            "motion to align the recording by"
        )
    if not recorded >= MIN_MOTION_FRACTION * scheduled:
        raise InputError(
            f"{path}: no motion: the {what} move by {recorded:.2f} {unit} at most in the "
            f"recording, the schedule moves them by up to {scheduled:.1f} {unit}; is this a "
            "recording of the run?"
        )


def _check_coverage(path: Path, t_ref, t_rec, offset_s: float, period_s: float) -> None:
    """Refuse a recording that does not cover the schedule's span at its offset."""
    duration = float(t_ref[-1])
    start, end = offset_s, offset_s + duration
    if not start >= t_rec[0] - period_s:  # a trial's first measured pose may follow its first frame
        raise InputError(
            f"{path}: the recording starts {t_rec[0] - start:.3f} s after the schedule's start; "
            "it must cover the whole schedule: start recording before the run"
        )
    if not end <= t_rec[-1] + period_s:
        raise InputError(
            f"{path}: the recording stops early: at {t_rec[-1]:.3f} s of its clock, "
            f"{end - t_rec[-1]:.3f} s before the schedule's end (it covers schedule t = 0 to "
            f"{t_rec[-1] - start:.3f} of {duration:.3f} s); record the whole run"
        )


def _judged(
    path: Path,
    what: str,
    schedule: tuple[np.ndarray, np.ndarray],
    recording: tuple[np.ndarray, np.ndarray, int],
    unit: str,
    sampling: Sampling,
    distance: bool = False,
) -> tuple[Alignment, Judgement]:
    """Check the sampling, align, refuse a recording without motion, without an alignment or
    not covering the whole schedule (module docstring), and judge every recorded sample inside
    the span. ``recording``: times, values and the count of rows without a sample;
    ``distance``: judge the samples' Euclidean distance from the schedule (one channel)."""
    (t_ref, ref), (t_rec, rec, missing) = schedule, recording
    gap, _ = check_sampling(path, t_rec, float(t_ref[-1]), sampling)
    _check_motion(path, what, ref, rec, unit)
    found = align(t_ref, ref, t_rec, rec)
    motion_rms = float(np.sqrt(np.mean((ref - ref.mean(axis=0)) ** 2)))
    if not found.rms <= MAX_UNEXPLAINED_FRACTION * motion_rms:
        raise InputError(
            f"{path}: cannot be aligned to the schedule: at the best offset "
            f"({found.offset_s:.3f} s) the {what} still differ by {found.rms:.1f} {unit} RMS, "
            f"{found.rms / motion_rms:.0%} of the motion's {motion_rms:.1f}; a recording of "
            "another schedule or another robot?"
        )
    _check_coverage(path, t_ref, t_rec, found.offset_s, sampling.nominal_period_s)
    inside, errors = judged_samples(t_ref, ref, t_rec, rec, found.offset_s)
    if distance:
        errors = np.hypot.reduce(errors, axis=1)[:, None]
    if not (inside.sum() >= 2 and np.all(np.isfinite(errors))):
        raise InputError(f"{path}: fewer than two finite samples inside the schedule's span")
    judgement = Judgement(
        judged=int(inside.sum()),
        missing=int(missing),
        outside=int(inside.size - inside.sum()),
        longest_gap_s=gap,
        max_abs=np.max(np.abs(errors), axis=0),
        rms=np.sqrt(np.mean(errors**2, axis=0)),
    )
    return found, judgement


def compare_log(schedule: Schedule, log: RobotLog, sampling: Sampling) -> LogComparison:
    """The log's paid-out lengths against the schedule's ``lc``: e(t_k) = l_log(t_k) − lc(t_k − τ)
    at every logged sample t_k inside the span; the log read at the schedule's times for the
    figure."""
    found, judgement = _judged(
        log.path,
        "cable lengths",
        (schedule.t_s, schedule.paid_out_mm),
        (log.t_s, log.paid_out_mm, log.missing),
        "mm",
        sampling,
    )
    times = np.clip(schedule.t_s + found.offset_s, log.t_s[0], log.t_s[-1])
    logged = sample_at(log.t_s, log.paid_out_mm, times)
    errors = logged - schedule.paid_out_mm
    return LogComparison(found.offset_s, logged, errors, found.rms, judgement)


def compare_platform(
    schedule: Schedule,
    poses: PlatformPoses,
    path: Path,
    robot: Robot,
    sampling: Sampling,
    lowpass_hz: float | None = None,
) -> PlatformComparison:
    """The captured platform path against the schedule's (x, y; yaw scheduled 0), and the cable
    lengths its poses imply (inverse kinematics). Frames without a pose are missing samples.
    ``lowpass_hz``: the pose is filtered first (zero-lag Butterworth, 4th order in total, over
    the frames where it is measured, the short gaps between them bridged linearly)."""
    valid = poses.valid
    if valid.sum() < 2:
        raise InputError(f"{path}: the platform's pose is never measured (three markers)")
    t_rec, pose = poses.t_s[valid], poses.pose[valid]
    check_sampling(path, t_rec, schedule.duration_s, sampling)
    pose = np.column_stack([pose[:, :2], np.unwrap(pose[:, 2])])
    if lowpass_hz is not None:
        pose = _lowpass(t_rec, pose, lowpass_hz)
    found, judgement = _judged(
        path,
        "platform position",
        (schedule.t_s, schedule.platform_mm),
        (t_rec, pose[:, :2], int(valid.size - valid.sum())),
        "mm",
        sampling,
        distance=True,
    )
    times = np.clip(schedule.t_s + found.offset_s, t_rec[0], t_rec[-1])
    measured = sample_at(t_rec, pose, times)
    distance = np.hypot(*(measured[:, :2] - schedule.platform_mm).T)
    implied = inverse_kinematics(robot, measured)
    return PlatformComparison(found.offset_s, measured, distance, implied, judgement)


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
    ``track.max_platform_error_mm``. Fails closed: a figure or a tolerance that is NaN (or no
    cable figure at all) fails, since each check passes only when ``value <= tolerance`` holds."""
    cable_limit, platform_limit = settings["max_cable_error_mm"], settings["max_platform_error_mm"]
    reasons = [
        f"cable {i} length error {value:.2f} mm exceeds track.max_cable_error_mm {cable_limit:g}"
        for i, value in enumerate(cable_max_mm, start=1)
        if not value <= cable_limit
    ]
    if not cable_max_mm:
        reasons.append("no cable was judged")
    if platform_max_mm is not None and not platform_max_mm <= platform_limit:
        reasons.append(
            f"platform position error {platform_max_mm:.2f} mm exceeds "
            f"track.max_platform_error_mm {platform_limit:g}"
        )
    return ("fail" if reasons else "pass"), reasons
