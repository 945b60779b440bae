"""SIMULATED robot runs: what the four-cable robot's controller would log, and what a motion-capture
system would record of its platform, when it runs a cable schedule. Nothing here was measured.

The simulated robot (:class:`RunSpec`) differs from the robot file a little, as a real one does:
its frame exit points and platform attachments are off by a few millimetres, its drum radii by a
few tenths of a percent, and its cables stretch (E·A finite). Its drives follow the commanded drum
angles with a transport delay and a first-order lag, and yield to changes of the cable tension (a
finite servo stiffness: a few millimetres over the schedule's tension range); the encoders count
whole counts on the motor shaft, with reading noise. The platform settles where the true geometry
puts it for the lengths the drums paid out (stretched by the scheduled tensions; a least-squares
pose, Gauss–Newton). The capture sees the platform's and the frame's markers (at the robot file's
positions, unless ``marker_placement_mm`` says otherwise) in a lab frame rotated and translated
from the robot's (Y up by default), with noise
and a short occlusion of one platform marker.

:func:`simulate_run` returns everything as arrays; :func:`write_run` writes a run's files: the
controller log as CSV (``log.csv``: ``t_s`` on the controller's clock, ``enc1`` … ``enc4``) and the
same log as a ROS 2 bag (``log_bag/``, JointState, drum angles in rad), the platform trial
(``platform.c3d``, or ``.trc`` / ``.csv``), and the truth (``truth.json``, ``truth_log.csv``,
``truth_trial.csv``). :func:`truth_figures` computes the truth's errors at any offsets, to judge
``waistmodel track`` at the offsets it reports.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.signal import lfilter
from scipy.spatial.transform import Rotation

from waistmodel.cables.kinematics import N_CABLES, forward_kinematics
from waistmodel.cables.robot import Robot
from waistmodel.cables.robotfile import load_robot
from waistmodel.cables.stage import run_cables
from waistmodel.cables.tensions import home_paid_out
from waistmodel.demo.writers import write_trial
from waistmodel.errors import InputError
from waistmodel.ingest.stage import run_ingest
from waistmodel.model.stage import run_model
from waistmodel.plan.stage import run_plan
from waistmodel.settings import stage_settings
from waistmodel.track.readers import Schedule, drum_to_paid_out, read_schedule
from waistmodel.track.rosbag import write_joint_states

__all__ = ["DEMO_RUNS", "RunSpec", "simulate_run", "truth_figures", "write_demo_runs", "write_run"]


@dataclass(frozen=True)
class RunSpec:
    """How a SIMULATED run differs from the schedule and the robot file (units s, mm, rad)."""

    seed: int = 24
    log_lead_s: float = 1.5  # the log starts this long before the schedule's t = 0
    log_tail_s: float = 1.0  # and ends this long after its end
    log_clock_start_s: float = 12.5  # the controller's clock at the log's first sample
    motor_delay_s: float = 0.008  # transport delay of the drives
    motor_lag_s: float = 0.02  # first-order time constant of the drives
    servo_compliance_mm_per_N: float = 0.06  # the drives yield to tension changes (servo stiffness)
    encoder_noise_counts: float = 0.6  # SD of the encoder reading noise (counts)
    frame_point_error_mm: float = 3.0  # SD of the true a_i about the robot file's
    platform_point_error_mm: float = 2.0  # SD of the true b_i
    drum_radius_error: float = 0.003  # SD of the drums' relative radius error
    cable_axial_stiffness_N: float | None = 2.0e5  # the true cables' E·A (None: rigid)
    trial_rate_hz: float = 100.0
    trial_lead_s: float = 2.0  # the trial starts this long before the schedule's t = 0
    trial_tail_s: float = 1.5
    marker_noise_mm: float = 0.3
    marker_placement_mm: float = 0.0  # SD of the markers' placement about the robot file's
    lab_yaw_deg: float = 35.0  # the lab frame turned about the robot's vertical ...
    lab_y_up: bool = True  # ... and its Y axis up (Z up when False)
    lab_translation_mm: tuple[float, float, float] = (1850.0, 920.0, -640.0)

    @property
    def effective_lag_s(self) -> float:
        """The drives' delay at low frequencies: transport delay plus the lag's time constant
        (what an offset estimate absorbs)."""
        return self.motor_delay_s + self.motor_lag_s


def _lab_rotation(spec: RunSpec) -> np.ndarray:
    """Rotation robot = R · lab (the lab's own axes as seen from the robot)."""

    turns = [("z", spec.lab_yaw_deg)] + ([("x", 90.0)] if spec.lab_y_up else [])
    rotation = Rotation.identity()
    for axis, degrees in turns:
        rotation = rotation * Rotation.from_euler(axis, degrees, degrees=True)
    return rotation.as_matrix()


def _true_robot(robot: Robot, spec: RunSpec, rng: np.random.Generator) -> tuple[Robot, np.ndarray]:
    """The simulated robot's true geometry and its drums' true length per turn (4,) mm."""
    true = dataclasses.replace(
        robot,
        frame_points_mm=robot.frame_points_mm
        + rng.normal(0.0, spec.frame_point_error_mm, (N_CABLES, 3)) * [1, 1, 0],
        platform_points_mm=robot.platform_points_mm
        + rng.normal(0.0, spec.platform_point_error_mm, (N_CABLES, 3)) * [1, 1, 0],
        cable_axial_stiffness_N=spec.cable_axial_stiffness_N,
    )
    radius = robot.drum_radius_mm * (1.0 + rng.normal(0.0, spec.drum_radius_error, N_CABLES))
    return true, np.hypot(2.0 * math.pi * radius, robot.groove_pitch_mm)


def _drives(
    schedule: Schedule, robot: Robot, spec: RunSpec, t_s: np.ndarray, dt_s: float
) -> np.ndarray:
    """Drum angles (n, 4) the drives reach at schedule times ``t_s`` (a regular grid of step
    ``dt_s``): the command, held before the start and after the end, delayed and lagged, and
    yielding to the change of the cable's tension from its value at the start."""

    command = np.column_stack(
        [np.interp(t_s - spec.motor_delay_s, schedule.t_s, c) for c in schedule.drum_rad.T]
    )
    alpha = math.exp(-dt_s / spec.motor_lag_s) if spec.motor_lag_s > 0 else 0.0
    lagged = lfilter([1.0 - alpha], [1.0, -alpha], command, axis=0, zi=alpha * command[:1])[0]
    tension = np.column_stack([np.interp(t_s, schedule.t_s, f) for f in schedule.tensions_N.T])
    per_turn_mm = math.hypot(2.0 * math.pi * robot.drum_radius_mm, robot.groove_pitch_mm)
    yielded_mm = spec.servo_compliance_mm_per_N * (tension - schedule.tensions_N[0])
    return lagged + 2.0 * math.pi * yielded_mm / per_turn_mm


def simulate_run(schedule: Schedule, robot: Robot, spec: RunSpec = RunSpec()) -> dict:
    """Simulate one run of ``schedule`` on a robot near ``robot`` (module docstring).

    Returns a dict: ``log`` (``t_s`` on the log's clock from its first sample, ``enc`` counts
    (n, 4), ``drum_rad`` the angles the counts give), ``trial`` (``time_s``, ``labels``,
    ``points_mm`` in the lab frame), ``truth`` (the noise-free drum angles as lengths on the
    log's clock, the true platform pose on the trial's clock, the offsets and the settings).
    """
    rng = np.random.default_rng(spec.seed)
    dt = 1.0 / robot.control_rate_hz
    duration = schedule.duration_s
    t_log = np.arange(round((spec.log_lead_s + duration + spec.log_tail_s) / dt) + 1) * dt
    drum = _drives(schedule, robot, spec, t_log - spec.log_lead_s, dt)
    turns = robot.gear_ratio * drum / (2.0 * math.pi) * robot.encoder_counts_per_rev
    noise = rng.normal(0.0, spec.encoder_noise_counts, drum.shape)
    enc = np.rint(turns + noise).astype(np.int64)
    measured = 2.0 * math.pi * enc / (robot.encoder_counts_per_rev * robot.gear_ratio)

    true_robot, per_turn = _true_robot(robot, spec, rng)
    frame_t = (
        np.arange(
            round((spec.trial_lead_s + duration + spec.trial_tail_s) * spec.trial_rate_hz) + 1
        )
        / spec.trial_rate_hz
    )
    at_schedule = frame_t - spec.trial_lead_s
    drum_then = np.column_stack(
        [np.interp(at_schedule, t_log - spec.log_lead_s, d) for d in drum.T]
    )
    paid_out = home_paid_out(true_robot) + drum_then * per_turn / (2.0 * math.pi)
    tension = np.column_stack(
        [np.interp(at_schedule, schedule.t_s, f) for f in schedule.tensions_N.T]
    )
    stretched = paid_out
    if true_robot.cable_axial_stiffness_N is not None:
        stretched = paid_out * (1.0 + tension / true_robot.cable_axial_stiffness_N)
    start = np.column_stack(
        [np.interp(at_schedule, schedule.t_s, p) for p in schedule.platform_mm.T]
        + [np.zeros(frame_t.size)]
    )
    pose, _ = forward_kinematics(true_robot, stretched, initial_pose=start)

    labels, points = _markers(robot, spec, rng, pose)
    return {
        "log": {"t_s": t_log, "enc": enc, "drum_rad": measured},
        "trial": {"time_s": frame_t, "labels": labels, "points_mm": points},
        "truth": {
            "log_t_s": t_log,
            "log_paid_out_mm": drum_to_paid_out(robot, drum),
            "trial_t_s": frame_t,
            "trial_pose": pose,
            "log_offset_s": spec.log_lead_s + spec.effective_lag_s,
            "trial_offset_s": spec.trial_lead_s + spec.effective_lag_s,
            "schedule_start_in_log_s": spec.log_lead_s,
            "schedule_start_in_trial_s": spec.trial_lead_s,
            "true_frame_points_mm": true_robot.frame_points_mm,
            "true_platform_points_mm": true_robot.platform_points_mm,
            "true_length_per_turn_mm": per_turn,
        },
    }


def _markers(
    robot: Robot, spec: RunSpec, rng: np.random.Generator, pose: np.ndarray
) -> tuple[list[str], np.ndarray]:
    """Platform and frame markers in the lab frame (n, k, 3), noise and one occlusion."""
    if len(robot.platform_markers_mm) < 3 or len(robot.frame_markers_mm) < 3:
        raise InputError(
            f"{robot.source}: a simulated platform trial needs platform_markers_mm and "
            "frame_markers_mm (three or more each); add them or use --trial-format none"
        )
    body = np.array(list(robot.platform_markers_mm.values()))
    body = body + rng.normal(0.0, spec.marker_placement_mm, body.shape)
    frame = np.array(list(robot.frame_markers_mm.values()))
    frame = frame + rng.normal(0.0, spec.marker_placement_mm, frame.shape)
    cos, sin = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    on_platform = np.stack(
        [
            pose[:, None, 0] + cos[:, None] * body[:, 0] - sin[:, None] * body[:, 1],
            pose[:, None, 1] + sin[:, None] * body[:, 0] + cos[:, None] * body[:, 1],
            np.broadcast_to(body[:, 2], (len(pose), len(body))),
        ],
        axis=-1,
    )
    robot_points = np.concatenate(
        [on_platform, np.broadcast_to(frame, (len(pose), *frame.shape))], axis=1
    )
    rotation = _lab_rotation(spec)
    lab = (robot_points - np.asarray(spec.lab_translation_mm)) @ rotation  # Rᵀ (p − t)
    lab = lab + rng.normal(0.0, spec.marker_noise_mm, lab.shape)
    hidden = slice(len(pose) // 3, len(pose) // 3 + int(0.5 * spec.trial_rate_hz))
    lab[hidden, 0] = np.nan  # one platform marker occluded for half a second
    labels = [*robot.platform_markers_mm, *robot.frame_markers_mm]
    return labels, lab


def write_run(
    out_dir: str | os.PathLike,
    schedule_path: str | os.PathLike,
    robot_path: str | os.PathLike,
    spec: RunSpec = RunSpec(),
    trial_format: str | None = "c3d",
    joint_names: tuple[str, ...] = ("cable1", "cable2", "cable3", "cable4"),
) -> dict:
    """Simulate a run of the schedule and write its files into ``out_dir`` (module docstring);
    ``trial_format`` None writes no platform trial. Returns the paths written."""

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    schedule, robot = read_schedule(schedule_path), load_robot(robot_path)
    run = simulate_run(schedule, robot, spec)
    log, truth = run["log"], run["truth"]
    paths = {"log": out / "log.csv", "bag": out / "log_bag"}
    columns = {"t_s": np.round(spec.log_clock_start_s + log["t_s"], 6)}
    columns |= {f"enc{i + 1}": log["enc"][:, i] for i in range(N_CABLES)}
    _write_csv(paths["log"], columns)
    if paths["bag"].exists():
        shutil.rmtree(paths["bag"])
    write_joint_states(paths["bag"], log["t_s"], log["drum_rad"], list(joint_names))
    if trial_format is not None:
        trial = run["trial"]
        paths["trial"] = out / f"platform.{trial_format}"
        write_trial(paths["trial"], trial["time_s"], trial["labels"], trial["points_mm"])
    paths["truth_log"] = out / "truth_log.csv"
    _write_csv(
        paths["truth_log"],
        {"t_s": truth["log_t_s"]}
        | {f"lc{i + 1}_mm": truth["log_paid_out_mm"][:, i] for i in range(N_CABLES)},
    )
    paths["truth_trial"] = out / "truth_trial.csv"
    _write_csv(
        paths["truth_trial"],
        dict(
            zip(
                ("t_s", "x_mm", "y_mm", "yaw_rad"),
                [truth["trial_t_s"], *truth["trial_pose"].T],
                strict=True,
            )
        ),
    )
    figures = truth_figures(out, schedule, truth["log_offset_s"], truth["trial_offset_s"])
    record = {
        "SIMULATED": "a simulated robot run (waistmodel.demo.robot_run); nothing was measured",
        "schedule": str(schedule_path),
        "robot": str(robot_path),
        "spec": dataclasses.asdict(spec),
        **{key: truth[key] for key in _OFFSETS},
        "true_frame_points_mm": truth["true_frame_points_mm"].tolist(),
        "true_platform_points_mm": truth["true_platform_points_mm"].tolist(),
        "true_length_per_turn_mm": truth["true_length_per_turn_mm"].tolist(),
        "at_true_offsets": figures,
        "files": {k: p.name for k, p in paths.items()},
    }
    paths["truth"] = out / "truth.json"
    paths["truth"].write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    return {key: str(path) for key, path in paths.items()}


_OFFSETS = (
    "log_offset_s",
    "trial_offset_s",
    "schedule_start_in_log_s",
    "schedule_start_in_trial_s",
)


def _write_csv(path: Path, columns: dict[str, np.ndarray]) -> None:

    pd.DataFrame(columns).to_csv(path, index=False, lineterminator="\n", float_format="%.9g")


def _inside_span(t_s: np.ndarray, offset_s: float, schedule: Schedule) -> np.ndarray:
    """Which samples at ``t_s`` lie inside the schedule's span at ``offset_s``."""
    at = np.asarray(t_s, dtype=float) - offset_s
    return (at >= schedule.t_s[0]) & (at <= schedule.t_s[-1])


def truth_figures(
    run_dir: str | os.PathLike,
    schedule: Schedule,
    log_offset_s: float,
    trial_offset_s: float | None = None,
) -> dict:
    """The truth's figures at the given offsets (the ones ``waistmodel track`` reports), judged as
    ``track`` judges a recording: at every sample of the truth inside the schedule's span, against
    the schedule interpolated at its time. Per cable the max |error| and RMS error of the
    noise-free log against the schedule's ``lc``; the platform's max and RMS horizontal distance
    from its scheduled path, and max |yaw|."""

    run_dir = Path(run_dir)
    log = pd.read_csv(run_dir / "truth_log.csv")
    inside = _inside_span(log["t_s"], log_offset_s, schedule)
    at = log["t_s"].to_numpy(float)[inside] - log_offset_s
    cables = []
    for i in range(N_CABLES):
        scheduled = np.interp(at, schedule.t_s, schedule.paid_out_mm[:, i])
        error = log[f"lc{i + 1}_mm"].to_numpy(float)[inside] - scheduled
        cables.append(
            {
                "cable": i + 1,
                "max_abs_error_mm": float(np.max(np.abs(error))),
                "rms_error_mm": float(np.sqrt(np.mean(error**2))),
            }
        )
    result: dict = {"log_offset_s": log_offset_s, "cables": cables}
    if trial_offset_s is not None and (run_dir / "truth_trial.csv").is_file():
        trial = pd.read_csv(run_dir / "truth_trial.csv")
        inside = _inside_span(trial["t_s"], trial_offset_s, schedule)
        at = trial["t_s"].to_numpy(float)[inside] - trial_offset_s
        x, y, yaw = (trial[c].to_numpy(float)[inside] for c in ("x_mm", "y_mm", "yaw_rad"))
        path = [np.interp(at, schedule.t_s, p) for p in schedule.platform_mm.T]
        distance = np.hypot(x - path[0], y - path[1])
        result["platform"] = {
            "trial_offset_s": trial_offset_s,
            "max_error_mm": float(distance.max()),
            "rms_error_mm": float(np.sqrt(np.mean(distance**2))),
            "max_yaw_rad": float(np.max(np.abs(yaw))),
        }
    return result


DEMO_RUNS = (
    # (unit, its demo marker file, run label, log form the sheet names, platform trial format)
    ("S01", "S01.c3d", "r1", "log.csv", "c3d"),
    ("S03/pre", "S03.csv", "r1", "log_bag", "csv"),
)
"""The demo cohort's SIMULATED runs (:func:`write_demo_runs`)."""


def _demo_schedule(raw: Path, unit: str, work: Path, robot_path: Path) -> Path:
    """The schedule the workflow computes for a demo unit of one trial and no sheet options,
    from the package's default settings (config/config.yaml repeats them)."""

    subject, _, session = unit.partition("/")
    folder = work / unit
    run_ingest(raw, folder, subject=subject, settings=stage_settings("ingest"))
    run_model([folder], settings=stage_settings("model"), session=session or None)
    run_plan(None, None, None, folder / "model.json", folder / "plan", stage_settings("plan"))
    run_cables(folder / "plan", robot_path, folder / "cables.csv", stage_settings("cables"))
    return folder / "cables.csv"


def write_demo_runs(out_dir: str | os.PathLike, robot_path: str | os.PathLike) -> dict:
    """SIMULATED runs of the demo units in :data:`DEMO_RUNS` (their marker files already in
    ``out_dir``, as :func:`waistmodel.demo.synth.write_demo_cohort` writes them): each unit's
    schedule is computed as the workflow computes it, a run simulated on it and written to
    ``out_dir/runs/<unit>_<run>/``; the runs sheet ``out_dir/runs.tsv`` lists them."""

    out, robot_path = Path(out_dir), Path(robot_path)
    rows = []
    with tempfile.TemporaryDirectory(prefix="demo-runs-") as work:
        for k, (unit, raw, run, log, trial_format) in enumerate(DEMO_RUNS):
            schedule = _demo_schedule(out / raw, unit, Path(work), robot_path)
            folder = out / "runs" / f"{unit.replace('/', '_')}_{run}"
            spec = dataclasses.replace(RunSpec(), seed=RunSpec().seed + k, lab_y_up=k % 2 == 0)
            written = write_run(folder, schedule, robot_path, spec, trial_format)
            subject, _, session = unit.partition("/")
            rows.append(
                {
                    "subject": subject,
                    "session": session,
                    "run": run,
                    "log": str(folder / log),
                    "platform_trial": written.get("trial", ""),
                    "notes": f"SIMULATED robot run ({'ROS 2 bag' if 'bag' in log else 'CSV'} log)",
                }
            )
    sheet = out / "runs.tsv"
    pd.DataFrame(rows).to_csv(sheet, sep="\t", index=False, lineterminator="\n")
    return {"runs": len(rows), "runs_sheet": str(sheet)}
