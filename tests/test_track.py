"""waistmodel track and export-ros2 on SIMULATED runs whose truth is known: the offsets are
recovered, the errors are the truth's, a platform trial in a rotated lab frame is registered,
CSV and bag logs of one run agree, the export reads back as the schedule, and bad recordings
are refused with one line."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from helpers import ROBOT, short_schedule
from waistmodel.cables.robotfile import load_robot
from waistmodel.cables.tensions import home_paid_out
from waistmodel.cli import main
from waistmodel.demo.robot_run import RunSpec, truth_figures, write_run
from waistmodel.errors import InputError
from waistmodel.track.align import align
from waistmodel.track.readers import read_schedule
from waistmodel.track.rosbag import read_trajectory

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> dict:
    root = tmp_path_factory.mktemp("track")
    schedule = short_schedule(root / "cables.csv")
    spec = RunSpec(seed=7, log_lead_s=0.731, trial_lead_s=1.217, lab_yaw_deg=-120.0)
    files = write_run(root / "run", schedule, ROBOT, spec, "c3d")
    out = root / "out"
    code = main(
        [
            "track",
            str(schedule),
            "--robot",
            str(ROBOT),
            "--log",
            files["log"],
            "--platform-trial",
            files["trial"],
            "--out",
            str(out),
        ]
    )
    assert code == 0
    return {
        "root": root,
        "schedule": schedule,
        "files": files,
        "spec": spec,
        "truth": json.loads(Path(files["truth"]).read_text()),
        "execution": json.loads((out / "execution.json").read_text()),
        "out": out,
    }


def _track(run: dict, log: str | Path, out: Path, *more: str) -> int:
    command = ["track", str(run["schedule"]), "--robot", str(ROBOT), "--log", str(log)]
    return main([*command, "--out", str(out), *more])


def test_the_log_offset_is_recovered(run):
    # the truth's offset: the schedule's start in the log plus the drives' low-frequency delay
    assert run["truth"]["log_offset_s"] == pytest.approx(0.731 + 0.028)
    assert run["execution"]["log_offset_s"] == pytest.approx(run["truth"]["log_offset_s"], abs=3e-3)


def test_cable_errors_are_the_truths_at_the_reported_offset(run):
    execution = run["execution"]
    truth = truth_figures(
        run["files"]["truth_log"].rsplit("/", 1)[0],
        read_schedule(run["schedule"]),
        execution["log_offset_s"],
    )
    for ours, true in zip(execution["cables"], truth["cables"], strict=True):
        assert ours["cable"] == true["cable"]
        assert ours["max_abs_error_mm"] == pytest.approx(true["max_abs_error_mm"], abs=0.03)
        assert ours["rms_error_mm"] == pytest.approx(true["rms_error_mm"], abs=0.01)
    assert max(c["max_abs_error_mm"] for c in truth["cables"]) > 0.3  # there is an error to find
    assert execution["verdict"] == "pass" and execution["verdict_reasons"] == []


def test_a_platform_trial_in_a_rotated_lab_frame_is_registered(run):
    platform = run["execution"]["platform"]
    truth = run["truth"]
    assert platform["trial_offset_s"] == pytest.approx(truth["trial_offset_s"], abs=0.01)
    assert platform["registration_rms_mm"] < 1.0
    figures = truth_figures(
        Path(run["files"]["truth"]).parent,
        read_schedule(run["schedule"]),
        run["execution"]["log_offset_s"],
        platform["trial_offset_s"],
    )["platform"]
    assert platform["max_error_mm"] == pytest.approx(figures["max_error_mm"], abs=0.3)
    assert platform["rms_error_mm"] == pytest.approx(figures["rms_error_mm"], abs=0.1)
    assert platform["max_yaw_rad"] == pytest.approx(figures["max_yaw_rad"], abs=2e-3)
    series = pd.read_parquet(run["out"] / "execution.parquet")
    assert {"measured_x_mm", "implied1_mm", "error4_mm", "fk_residual1_mm"} <= set(series.columns)
    assert (run["out"] / "execution.png").stat().st_size > 20_000


def test_csv_and_bag_logs_of_one_run_give_the_same_figures(run, tmp_path):
    assert _track(run, run["files"]["bag"], tmp_path / "bag") == 0
    bag = json.loads((tmp_path / "bag" / "execution.json").read_text())
    assert bag["log"]["form"] == "ros2 bag" and run["execution"]["log"]["form"] == "csv enc"
    assert bag["log_offset_s"] == pytest.approx(run["execution"]["log_offset_s"], abs=1e-6)
    for a, b in zip(bag["cables"], run["execution"]["cables"], strict=True):
        assert a["max_abs_error_mm"] == pytest.approx(b["max_abs_error_mm"], abs=1e-6)
        assert a["rms_error_mm"] == pytest.approx(b["rms_error_mm"], abs=1e-6)


def test_a_log_of_paid_out_lengths_reads_as_the_encoders(run, tmp_path):
    robot = load_robot(ROBOT)
    log = pd.read_csv(run["files"]["log"])
    per_mm = robot.encoder_counts_per_rev * robot.gear_ratio
    per_turn = math.hypot(2 * math.pi * robot.drum_radius_mm, robot.groove_pitch_mm)
    lengths = {"t_s": log["t_s"]} | {
        f"lc{i}_mm": home_paid_out(robot)[i - 1] + log[f"enc{i}"] / per_mm * per_turn
        for i in range(1, 5)
    }
    pd.DataFrame(lengths).to_csv(tmp_path / "lc.csv", index=False, float_format="%.6f")
    assert _track(run, tmp_path / "lc.csv", tmp_path / "lc") == 0
    lc = json.loads((tmp_path / "lc" / "execution.json").read_text())
    assert lc["log"]["form"] == "csv lc_mm"
    assert lc["log_offset_s"] == pytest.approx(run["execution"]["log_offset_s"], abs=1e-4)
    for a, b in zip(lc["cables"], run["execution"]["cables"], strict=True):
        assert a["max_abs_error_mm"] == pytest.approx(b["max_abs_error_mm"], abs=1e-3)


def test_the_export_reads_back_as_the_schedule(run, tmp_path):
    bag = tmp_path / "schedule_bag"
    assert main(["export-ros2", str(run["schedule"]), "--out", str(bag)]) == 0
    (trajectory,) = read_trajectory(bag)["trajectories"]
    schedule = pd.read_csv(run["schedule"])
    assert trajectory["topic"] == "/joint_trajectory_controller/joint_trajectory"
    assert trajectory["joint_names"] == ["cable1", "cable2", "cable3", "cable4"]
    theta = schedule[[f"theta{i}_rad" for i in range(1, 5)]].to_numpy()
    np.testing.assert_array_equal(trajectory["positions"], theta)
    np.testing.assert_allclose(trajectory["t_s"], schedule["t_s"], atol=1e-9)
    rates = np.gradient(theta, schedule["t_s"].to_numpy(), axis=0)
    np.testing.assert_allclose(trajectory["velocities"], rates, atol=2e-3 * np.abs(rates).max())
    assert main(["export-ros2", str(run["schedule"]), "--out", str(bag)]) == 2  # never overwrites


def _refused(run, tmp_path, capsys, log=None, trial=None) -> str:
    more = ["--platform-trial", str(trial)] if trial else []
    out = tmp_path / "refused"
    code = _track(run, log or run["files"]["log"], out, *more)
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and not out.exists()
    return err


def test_a_log_that_stops_early_is_refused(run, tmp_path, capsys):
    log = pd.read_csv(run["files"]["log"])
    log.iloc[: int(len(log) * 0.8)].to_csv(tmp_path / "short.csv", index=False)
    err = _refused(run, tmp_path, capsys, tmp_path / "short.csv")
    assert "short.csv" in err and "stops early" in err


def test_a_log_with_a_gap_is_refused(run, tmp_path, capsys):
    log = pd.read_csv(run["files"]["log"])
    middle = len(log) // 2
    log.drop(index=range(middle, middle + 200)).to_csv(tmp_path / "gap.csv", index=False)
    err = _refused(run, tmp_path, capsys, tmp_path / "gap.csv")
    assert "gap.csv" in err and "a gap of 0.201 s" in err


def test_a_log_without_motion_is_refused(run, tmp_path, capsys):
    log = pd.read_csv(run["files"]["log"])
    for i in range(1, 5):
        log[f"enc{i}"] = 3
    log.to_csv(tmp_path / "still.csv", index=False)
    assert "no motion" in _refused(run, tmp_path, capsys, tmp_path / "still.csv")


def test_another_robots_log_cannot_be_aligned(run, tmp_path, capsys):
    log = pd.read_csv(run["files"]["log"])
    for i in range(1, 5):  # encoders of another drive train (three times the counts per mm)
        log[f"enc{i}"] = 3 * log[f"enc{i}"]
    log.to_csv(tmp_path / "other.csv", index=False)
    assert "cannot be aligned" in _refused(run, tmp_path, capsys, tmp_path / "other.csv")


def test_a_bag_without_the_joints_is_refused(run, tmp_path, capsys):
    settings = json.dumps({"joint_names": ["m1", "m2", "m3", "m4"]})
    code = _track(run, run["files"]["bag"], tmp_path / "x", "--settings", settings)
    err = capsys.readouterr().err
    assert code == 2 and "m1, m2, m3, m4" in err and "names found: cable1" in err


def test_a_trial_that_stops_early_is_refused(run, tmp_path, capsys):
    from waistmodel.demo.writers import write_trial
    from waistmodel.ingest.readers import read_capture

    capture = read_capture(run["files"]["trial"])
    keep = slice(0, int(capture.n_frames * 0.7))
    short = tmp_path / "short_trial.csv"
    write_trial(short, capture.time_s[keep], capture.labels, capture.points_mm[keep])
    err = _refused(run, tmp_path, capsys, trial=short)
    assert "short_trial.csv" in err and "stops early" in err


def test_a_trial_without_the_frame_markers_is_refused(run, tmp_path, capsys):
    from waistmodel.demo.writers import write_trial
    from waistmodel.ingest.readers import read_capture

    capture = read_capture(run["files"]["trial"])
    labels = [label.replace("FRM", "XYZ") for label in capture.labels]
    trial = tmp_path / "unlabelled.csv"
    write_trial(trial, capture.time_s, labels, capture.points_mm)
    err = _refused(run, tmp_path, capsys, trial=trial)
    assert "0 of the robot file's frame_markers_mm found" in err and "FRM_BR" in err


def test_align_recovers_a_known_shift_below_one_sample():
    t = np.arange(0, 20, 0.01)
    reference = np.column_stack([np.sin(0.7 * t) * 40, np.cos(0.3 * t) * 25])
    recorded_t = np.arange(0, 25, 0.001)
    recorded = np.column_stack(
        [np.sin(0.7 * (recorded_t - 2.3456)) * 40, np.cos(0.3 * (recorded_t - 2.3456)) * 25]
    )
    assert align(t, reference, recorded_t, recorded).offset_s == pytest.approx(2.3456, abs=1e-4)


def test_collinear_markers_are_refused_in_the_robot_file(tmp_path):
    import yaml

    data = yaml.safe_load(ROBOT.read_text())
    data["frame_markers_mm"] = {"A": [0, 0, 0], "B": [100, 0, 0], "C": [200, 0, 0]}
    (tmp_path / "robot.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(InputError, match="frame_markers_mm: the markers lie in a line"):
        load_robot(tmp_path / "robot.yaml")


def test_the_runs_sheet_is_checked_against_the_cohort(tmp_path):
    from waistmodel.cohort import Unit
    from waistmodel.track.runs import load_runs

    raw = tmp_path / "raw"
    raw.mkdir()
    (raw / "log.csv").write_text("t_s,enc1,enc2,enc3,enc4\n")
    sheet = tmp_path / "runs.tsv"
    sheet.write_text(
        "subject\tsession\trun\tlog\nS01\t\tr1\tlog.csv\nS09\t\tr1\tlog.csv\nS01\t\tr1\tlog.csv\n"
    )
    with pytest.raises(InputError) as error:
        load_runs(sheet, {"S01": Unit("S01", "S01", None)}, raw)
    assert "line 3: 'S09' is not a unit" in str(error.value)
    assert "line 4: duplicate run 'r1' of S01" in str(error.value)
    sheet.write_text("subject\trun\tlog\tnotes\nS01\tr1\tlog.csv\tfirst\n")
    runs = load_runs(sheet, {"S01": Unit("S01", "S01", None)}, raw)
    assert runs["S01"][0].log == str(raw / "log.csv") and runs["S01"][0].notes == "first"


def test_the_paper_s_section_4_2_run(tmp_path):
    """The §4.2 case: a' = 93 mm, T = 56 s (H 1100 mm), its schedule run on the simulated robot
    with its CSV log and a platform trial in a Z-up lab frame."""
    plan_dir = tmp_path / "plan"
    assert main(
        ["plan", "--ax", "93", "--ay", "93", "--leg-length", "1100", "--duration", "56",
         "--out", str(plan_dir)]
    ) == 0  # fmt: skip
    schedule = tmp_path / "cables.csv"
    assert main(["cables", str(plan_dir), "--robot", str(ROBOT), "--out", str(schedule)]) == 0
    spec = dataclasses.replace(RunSpec(), lab_y_up=False, lab_yaw_deg=200.0)
    files = write_run(tmp_path / "run", schedule, ROBOT, spec, "trc")
    out = tmp_path / "out"
    command = ["track", str(schedule), "--robot", str(ROBOT), "--log", files["log"]]
    assert main([*command, "--platform-trial", files["trial"], "--out", str(out)]) == 0
    execution = json.loads((out / "execution.json").read_text())
    truth = json.loads(Path(files["truth"]).read_text())
    assert execution["duration_s"] == pytest.approx(56.0)
    assert execution["log_offset_s"] == pytest.approx(truth["log_offset_s"], abs=3e-3)
    figures = truth_figures(
        tmp_path / "run",
        read_schedule(schedule),
        execution["log_offset_s"],
        execution["platform"]["trial_offset_s"],
    )
    for ours, true in zip(execution["cables"], figures["cables"], strict=True):
        assert ours["max_abs_error_mm"] == pytest.approx(true["max_abs_error_mm"], abs=0.03)
    assert execution["platform"]["max_error_mm"] == pytest.approx(
        figures["platform"]["max_error_mm"], abs=0.3
    )


def test_a_log_that_starts_after_the_schedule_is_refused(run, tmp_path, capsys):
    log = pd.read_csv(run["files"]["log"])
    log.iloc[1500:].to_csv(tmp_path / "late.csv", index=False)  # from 1.5 s: 0.74 s into the run
    err = _refused(run, tmp_path, capsys, tmp_path / "late.csv")
    assert "late.csv" in err and "starts 0.7" in err and "after the schedule's start" in err


def test_the_platform_pose_low_pass_keeps_the_motion_and_removes_marker_noise():
    """The zero-lag low-pass of the platform trial's pose at its own rate (cut-off 6 Hz, order 2
    forward and backward: a gain of 0.988 at 2 Hz, 0.002 at 30 Hz): a 2 Hz motion of 10 mm
    passes within 0.3 mm, 1 mm of 30 Hz jitter is gone, irregular sample times included."""
    from waistmodel.track.compare import _lowpass

    rng = np.random.default_rng(3)
    t = np.sort(np.arange(0, 6, 0.01) + rng.uniform(-0.002, 0.002, 600))
    motion = np.column_stack([10 * np.sin(2 * np.pi * 2 * t), 5 * np.cos(2 * np.pi * 2 * t)])
    jitter = np.column_stack([np.sin(2 * np.pi * 30 * t), np.cos(2 * np.pi * 30 * t)])
    smooth = _lowpass(t, motion + jitter, 6.0)
    middle = slice(100, 500)  # away from the ends' transients
    assert np.abs(smooth[middle] - motion[middle]).max() < 0.3
    np.testing.assert_allclose(np.ptp(smooth[middle, 0]), 20.0, rtol=0.02)
