"""The track stage (``waistmodel track``): a recorded run against its cable schedule, written all or
nothing as ``execution.json``, ``execution.parquet`` and ``execution.png``; and
``waistmodel export-ros2``: a schedule as a ROS 2 bag.

The only module of :mod:`waistmodel.track` that knows paths, provenance and the command line's
text; the computations are in :mod:`~waistmodel.track.readers`, :mod:`~waistmodel.track.align`,
:mod:`~waistmodel.track.platform`, :mod:`~waistmodel.track.compare` and
:mod:`~waistmodel.track.rosbag`.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from waistmodel.cables.kinematics import N_CABLES
from waistmodel.cables.robotfile import load_robot
from waistmodel.errors import InputError
from waistmodel.figures import png_bytes
from waistmodel.ingest.readers import read_capture
from waistmodel.outputs import OutputSet
from waistmodel.provenance import provenance
from waistmodel.track.compare import (
    Sampling,
    compare_log,
    compare_platform,
    fk_residual,
    verdict,
)
from waistmodel.track.figure import execution_figure
from waistmodel.track.platform import platform_poses, register_lab
from waistmodel.track.readers import read_log, read_schedule
from waistmodel.track.runs import EXECUTION_FILES

__all__ = ["run_export_ros2", "run_track"]

TOLERANCE_STATUS = (
    "assumed: the default tolerances (10 mm per cable, 10 mm platform) stand until a real "
    "robot's figures replace them"
)


def _stats(errors: np.ndarray) -> tuple[float, float]:
    return float(np.max(np.abs(errors))), float(np.sqrt(np.mean(errors**2)))


def _input_files(name: str, path: Path) -> dict[str, Path]:
    """A named input for provenance: a file, or each file of a bag folder."""
    if path.is_dir():
        return {f"{name}:{p.name}": p for p in sorted(path.iterdir()) if p.is_file()}
    return {name: path}


def _joint_names(settings: dict) -> list[str]:
    names = list(settings["joint_names"])
    if len(set(names)) != len(names):
        raise InputError(f"track.joint_names {names}: the four joints need four different names")
    return names


MAX_GAP_PERIODS_BOUND = 10_000.0
"""``track.max_gap_periods`` above this is refused: a gap limit that long judges nothing."""


def _gap_periods(settings: dict) -> float:
    """``track.max_gap_periods``, finite and in [1, :data:`MAX_GAP_PERIODS_BOUND`]."""
    periods = float(settings["max_gap_periods"])
    if not 1.0 <= periods <= MAX_GAP_PERIODS_BOUND:
        raise InputError(
            f"track.max_gap_periods {periods:g}: must be a number from 1 to "
            f"{MAX_GAP_PERIODS_BOUND:g} (nominal sampling periods a recording may skip)"
        )
    return periods


def run_track(
    schedule_path: str | os.PathLike,
    robot_path: str | os.PathLike,
    log_path: str | os.PathLike,
    out_dir: str | os.PathLike,
    settings: dict,
    platform_trial: str | os.PathLike | None = None,
) -> dict:
    """``waistmodel track``: check the run recorded in ``log_path`` (and ``platform_trial``)
    against the schedule; write DIR/execution.json, .parquet and .png (all or nothing)."""

    schedule_path, log_path, out_dir = Path(schedule_path), Path(log_path), Path(out_dir)
    robot = load_robot(robot_path)
    schedule = read_schedule(schedule_path)
    gap_periods = _gap_periods(settings)
    log = read_log(log_path, robot, _joint_names(settings), settings["joint_states_topic"])
    logged = compare_log(schedule, log, Sampling(1.0 / robot.control_rate_hz, gap_periods))
    residual = fk_residual(robot, schedule, logged.logged_mm)

    series: dict[str, np.ndarray] = {"t_s": schedule.t_s}
    cables = []
    for i in range(N_CABLES):
        series[f"lc{i + 1}_mm"] = schedule.paid_out_mm[:, i]
        series[f"log{i + 1}_mm"] = logged.logged_mm[:, i]
        series[f"error{i + 1}_mm"] = logged.errors_mm[:, i]
        series[f"fk_residual{i + 1}_mm"] = residual[:, i]
        peak, rms = float(logged.judgement.max_abs[i]), float(logged.judgement.rms[i])
        cables.append({"cable": i + 1, "max_abs_error_mm": peak, "rms_error_mm": rms})
    inputs = {
        "schedule": schedule_path,
        "robot": Path(robot_path),
        **_input_files("log", log_path),
    }
    platform = None
    if platform_trial is not None:
        platform, more = _platform(
            schedule,
            robot,
            Path(platform_trial),
            gap_periods,
            settings["platform_lowpass_hz"],
        )
        series.update(more)
        inputs.update(_input_files("platform_trial", Path(platform_trial)))
    result, reasons = verdict(
        [c["max_abs_error_mm"] for c in cables],
        None if platform is None else platform["max_error_mm"],
        settings,
    )
    summary = {
        "schedule": str(schedule_path),
        "log": {
            "path": str(log_path),
            "form": log.form,
            "samples": int(log.t_s.size),
            "duration_s": float(log.t_s[-1]),
            "median_interval_s": float(np.median(np.diff(log.t_s))),
            "nominal_period_s": 1.0 / robot.control_rate_hz,
            **logged.judgement.summary(),
        },
        "log_offset_s": logged.offset_s,
        "duration_s": schedule.duration_s,
        "n_samples": int(schedule.t_s.size),
        "cables": cables,
        "fk_residual_max_mm": float(np.max(np.abs(residual))),
        "fk_residual_rms_mm": float(np.sqrt(np.mean(residual**2))),
        "platform": platform,
        "verdict": result,
        "verdict_reasons": reasons,
        "tolerances": {
            "max_cable_error_mm": settings["max_cable_error_mm"],
            "max_platform_error_mm": settings["max_platform_error_mm"],
            "status": TOLERANCE_STATUS,
        },
        "outputs": dict(EXECUTION_FILES),
        "provenance": provenance(inputs=inputs, settings=dict(settings)),
    }
    fig = execution_figure(series, f"{schedule_path} run by {log_path.name}")
    with OutputSet(out_dir) as files:
        files.json(EXECUTION_FILES["execution"], summary)
        files.parquet(EXECUTION_FILES["execution_series"], series, metadata={"log": summary["log"]})
        files.path(EXECUTION_FILES["execution_figure"]).write_bytes(png_bytes(fig))
    text = _text(summary, log_path, schedule_path)
    return {
        **summary,
        "files_in": inputs,
        "files_out": {key: out_dir / name for key, name in EXECUTION_FILES.items()},
        "text": text + f"\n  -> {out_dir}",
    }


def _text(summary: dict, log_path: Path, schedule_path: Path) -> str:
    """What ``track`` prints: offsets, the judged samples' errors and the verdict."""
    cables, platform, log = summary["cables"], summary["platform"], summary["log"]
    text = (
        f"track: {log_path} ({log['form']}) against {schedule_path}: the schedule's t = 0 at "
        f"{summary['log_offset_s']:.4f} s of the log; {log['samples_judged']} samples judged "
        f"({log['samples_missing']} missing)\n  cable errors max "
        + ", ".join(f"{c['max_abs_error_mm']:.2f}" for c in cables)
        + " mm (RMS "
        + ", ".join(f"{c['rms_error_mm']:.2f}" for c in cables)
        + f"); forward-kinematics residual ≤ {summary['fk_residual_max_mm']:.2f} mm"
    )
    if platform is not None:
        text += (
            f"\n  platform (t = 0 at {platform['trial_offset_s']:.4f} s of the trial): error "
            f"max {platform['max_error_mm']:.2f} mm, RMS {platform['rms_error_mm']:.2f} mm, "
            f"|yaw| ≤ {platform['max_yaw_rad']:.4f} rad"
        )
    reasons = summary["verdict_reasons"]
    return text + f"\n  verdict: {summary['verdict']}" + "".join(f"\n  {r}" for r in reasons)


def _platform(schedule, robot, trial: Path, gap_periods: float, lowpass_hz):
    """The platform section of execution.json and its series, from a marker trial (sampled at
    its own frame rate: frames without a pose are missing)."""

    capture = read_capture(trial)
    if not 0.0 < capture.rate_hz < float("inf"):
        raise InputError(f"{trial}: frame rate {capture.rate_hz!r} Hz is not a usable rate")
    lab = register_lab(capture, robot.frame_markers_mm)
    poses = platform_poses(capture, lab, robot.platform_markers_mm)
    sampling = Sampling(1.0 / capture.rate_hz, gap_periods)
    found = compare_platform(schedule, poses, trial, robot, sampling, lowpass_hz)
    implied_errors = found.implied_mm - schedule.lengths_mm
    peak, rms = float(found.judgement.max_abs[0]), float(found.judgement.rms[0])
    section = {
        "path": str(trial),
        "trial_offset_s": found.offset_s,
        "max_error_mm": peak,
        "rms_error_mm": rms,
        "max_yaw_rad": float(np.max(np.abs(found.pose[:, 2]))),
        "registration_rms_mm": lab.rms_mm,
        "frame_markers": list(lab.labels),
        "frames": int(capture.n_frames),
        "frames_with_pose": int(poses.valid.sum()),
        "nominal_period_s": sampling.nominal_period_s,
        **found.judgement.summary(),
        "implied_lengths": [
            {"cable": i + 1, "max_abs_error_mm": peak_i, "rms_error_mm": rms_i}
            for i, (peak_i, rms_i) in enumerate(map(_stats, implied_errors.T))
        ],
    }
    series = {
        "platform_x_mm": schedule.platform_mm[:, 0],
        "platform_y_mm": schedule.platform_mm[:, 1],
        "measured_x_mm": found.pose[:, 0],
        "measured_y_mm": found.pose[:, 1],
        "measured_yaw_rad": found.pose[:, 2],
        "platform_error_mm": found.distance_mm,
    }
    for i in range(N_CABLES):
        series[f"implied{i + 1}_mm"] = found.implied_mm[:, i]
        series[f"implied_error{i + 1}_mm"] = implied_errors[:, i]
    return section, series


def run_export_ros2(
    schedule_path: str | os.PathLike, out: str | os.PathLike, settings: dict
) -> dict:
    """``waistmodel export-ros2``: the schedule as one JointTrajectory in an MCAP bag at ``out``
    (a new folder; an existing one is refused)."""

    from waistmodel.track.rosbag import write_trajectory

    schedule_path, out = Path(schedule_path), Path(out)
    if out.exists():
        raise InputError(f"--out {out}: already exists; a bag is written into a new folder")
    schedule = read_schedule(schedule_path)
    names = _joint_names(settings)
    velocities = _drum_rates(schedule)
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".staging-", dir=out.parent))
    try:  # all or nothing: the bag is written beside its place and moved there whole
        write_trajectory(
            staging / out.name,
            schedule.t_s,
            schedule.drum_rad,
            velocities,
            names,
            settings["trajectory_topic"],
        )
        os.replace(staging / out.name, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return {
        "bag": str(out),
        "topic": settings["trajectory_topic"],
        "joint_names": names,
        "points": int(schedule.t_s.size),
        "duration_s": schedule.duration_s,
        "files_in": {"schedule": schedule_path},
        "files_out": {},
        "text": (
            f"export-ros2: {schedule.t_s.size} points over {schedule.duration_s:g} s, joints "
            f"{', '.join(names)}, on {settings['trajectory_topic']} -> {out}"
        ),
    }


def _drum_rates(schedule) -> np.ndarray:
    """Drum angular rates (rad/s): the cable rates ``dl`` in drum radians per mm, the slope of
    theta against lc over all four cables (theta is a linear function of lc, the same drum for
    every cable)."""
    lc = schedule.paid_out_mm - schedule.paid_out_mm.mean(axis=0)
    theta = schedule.drum_rad - schedule.drum_rad.mean(axis=0)
    spread = float(np.sum(lc**2))
    slope = float(np.sum(lc * theta)) / spread if spread > 0 else 0.0
    return slope * schedule.rates_mm_s
