"""waistmodel track fails closed (issue 28, "the robot loop"): every recorded sample is judged,
gaps are measured against the nominal period before anything is aligned, a log with two sources
for one joint is refused, and damaged logs and bags end in one line with exit status 2, never a
traceback or a hang. The bad logs are made from a SIMULATED run (waistmodel.demo.robot_run)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from backports import zstd
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from helpers import ROBOT, short_schedule
from waistmodel.cables.robotfile import load_robot
from waistmodel.cli import main
from waistmodel.demo.robot_run import RunSpec, write_run
from waistmodel.track.compare import verdict
from waistmodel.track.readers import read_schedule

ROOT = Path(__file__).resolve().parents[1]
JOINTS = ["cable1", "cable2", "cable3", "cable4"]
STATE = "sensor_msgs/msg/JointState"


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> dict:
    root = tmp_path_factory.mktemp("closed")
    schedule = short_schedule(root / "cables.csv")
    spec = RunSpec(seed=11, log_lead_s=0.9, trial_lead_s=1.1)
    files = write_run(root / "run", schedule, ROBOT, spec, "csv")
    return {"root": root, "schedule": schedule, "files": files, "log": pd.read_csv(files["log"])}


def _track(run: dict, log, out: Path, *more: str) -> int:
    command = ["track", str(run["schedule"]), "--robot", str(ROBOT), "--log", str(log)]
    return main([*command, "--out", str(out), *more])


def _judged(run, tmp_path, log) -> dict:
    """Track ``log`` (exit 0) and return its execution.json."""
    out = tmp_path / "judged"
    assert _track(run, log, out) == 0
    return json.loads((out / "execution.json").read_text())


def _refused(run, tmp_path, capsys, log, *more: str) -> str:
    out = tmp_path / "refused"
    code = _track(run, log, out, *more)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err and "internal error" not in err
    assert not out.exists()
    return err


def _not_passed(run, tmp_path, capsys, log) -> str:
    """A log that must never pass: refused in one line, or judged ``fail``."""
    out = tmp_path / "np"
    code = _track(run, log, out)
    err = capsys.readouterr().err.strip()
    if code == 2:
        assert len(err.splitlines()) == 1 and "internal error" not in err
        return err
    assert code == 0
    execution = json.loads((out / "execution.json").read_text())
    assert execution["verdict"] == "fail", execution["cables"]
    return "fail"


def _csv(tmp_path: Path, name: str, log: pd.DataFrame) -> Path:
    path = tmp_path / name
    log.to_csv(path, index=False)
    return path


def _counts_per_mm() -> float:
    robot = load_robot(ROBOT)
    per_turn = math.hypot(2 * math.pi * robot.drum_radius_mm, robot.groove_pitch_mm)
    return robot.encoder_counts_per_rev * robot.gear_ratio / per_turn


def _bag(path: Path, messages, publishers: int = 1) -> Path:
    """A JointState bag of ``messages`` (stamp ns, names, positions, connection index), written
    with rosbags; ``publishers`` connections on /joint_states (two differ in their QoS)."""
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    store = get_typestore(Stores.ROS2_HUMBLE)
    types = store.types
    state, header, stamp = (
        types[STATE],
        types["std_msgs/msg/Header"],
        types["builtin_interfaces/msg/Time"],
    )
    never = QosTime(0, 0)
    qos = [
        Qos(QosHistory.KEEP_LAST, depth, QosReliability.RELIABLE, QosDurability.VOLATILE,
            never, never, QosLiveliness.AUTOMATIC, never, False)
        for depth in range(1, publishers + 1)
    ]  # fmt: skip
    empty = np.zeros(0)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = [
            writer.add_connection("/joint_states", STATE, typestore=store, offered_qos_profiles=[q])
            for q in qos
        ]
        for ns, names, position, k in messages:
            message = state(
                header=header(stamp=stamp(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=""),
                name=list(names),
                position=np.ascontiguousarray(position, dtype=float),
                velocity=empty,
                effort=empty,
            )
            writer.write(connections[k], ns, store.serialize_cdr(message, STATE))
    return path


def _drum_messages(run) -> list:
    """The run's log as bag messages: (stamp ns, names, drum angles rad, connection 0)."""
    robot = load_robot(ROBOT)
    log = run["log"]
    per_rev = robot.encoder_counts_per_rev * robot.gear_ratio
    drum = 2 * math.pi * log[[f"enc{i}" for i in range(1, 5)]].to_numpy() / per_rev
    ns = 1_700_000_000_000_000_000 + np.rint((log["t_s"] - log["t_s"][0]) * 1e9).astype(np.int64)
    return [(int(t), JOINTS, d, 0) for t, d in zip(ns, drum, strict=True)]


# --- every recorded sample is judged ------------------------------------------------------------


def test_the_reported_max_error_is_the_max_over_every_recorded_sample(run, tmp_path):
    log = run["log"].copy()
    execution = _judged(run, tmp_path, _csv(tmp_path, "honest.csv", log))
    schedule = read_schedule(run["schedule"])
    t = log["t_s"].to_numpy() - log["t_s"][0] - execution["log_offset_s"]
    inside = (t >= 0) & (t <= schedule.t_s[-1])
    robot = load_robot(ROBOT)
    from waistmodel.track.readers import drum_to_paid_out

    per_rev = robot.encoder_counts_per_rev * robot.gear_ratio
    drum = 2 * math.pi * log[[f"enc{i}" for i in range(1, 5)]].to_numpy() / per_rev
    logged = drum_to_paid_out(robot, drum)
    for i, cable in enumerate(execution["cables"]):
        error = logged[inside, i] - np.interp(t[inside], schedule.t_s, schedule.paid_out_mm[:, i])
        assert cable["max_abs_error_mm"] == pytest.approx(np.abs(error).max(), abs=1e-9)
        assert cable["rms_error_mm"] == pytest.approx(np.sqrt(np.mean(error**2)), abs=1e-9)
    assert execution["log"]["samples_judged"] == int(inside.sum())
    assert execution["log"]["samples_outside_schedule"] == int((~inside).sum())
    assert execution["log"]["samples_missing"] == 0
    assert execution["verdict"] == "pass"


def test_a_one_sample_spike_is_reported_whole(run, tmp_path):
    log = run["log"].copy()
    spike = 15.0
    for row in (3100, 5555, 7321):  # one sample each, inside the schedule's span
        log.loc[row, "enc3"] += round(spike * _counts_per_mm())
        execution = _judged(run, tmp_path, _csv(tmp_path, f"spike{row}.csv", log))
        assert execution["cables"][2]["max_abs_error_mm"] >= spike - 3.0  # the honest error < 3
        assert execution["verdict"] == "fail"
        log.loc[row, "enc3"] -= round(spike * _counts_per_mm())


def test_good_and_bad_rows_interleaved_never_pass(run, tmp_path, capsys):
    log = run["log"].copy()
    bad = log.copy()
    for i in range(1, 5):
        bad[f"enc{i}"] += round(100.0 * _counts_per_mm())
    bad["t_s"] += 0.0005  # between the good rows
    both = pd.concat([log, bad]).sort_values("t_s")
    _not_passed(run, tmp_path, capsys, _csv(tmp_path, "interleaved.csv", both))


def test_a_second_source_at_10_hz_in_one_connection_never_passes(run, tmp_path, capsys):
    messages = _drum_messages(run)
    zeros = [(t + 500_000, JOINTS, np.zeros(4), 0) for t, *_ in messages[::100]]
    bag = _bag(tmp_path / "zeros_bag", sorted(messages + zeros, key=lambda m: m[0]))
    assert _not_passed(run, tmp_path, capsys, bag)


# --- two sources for one joint are refused -------------------------------------------------------


def test_two_publishers_on_the_topic_are_refused(run, tmp_path, capsys):
    messages = _drum_messages(run)
    zeros = [(t + 500_000, JOINTS, np.zeros(4), 1) for t, *_ in messages[::100]]
    bag = _bag(tmp_path / "two_bag", messages + zeros, publishers=2)
    err = _refused(run, tmp_path, capsys, bag)
    assert "two_bag" in err and "two sources" in err and "2 connections" in err


def test_a_topic_recorded_from_two_publishers_is_refused(run, tmp_path, capsys):
    bag = _bag(tmp_path / "qos_bag", _drum_messages(run))
    metadata = yaml.safe_load((bag / "metadata.yaml").read_text())
    topic = metadata["rosbag2_bagfile_information"]["topics_with_message_count"][0]
    profiles = topic["topic_metadata"]["offered_qos_profiles"]
    profiles = yaml.safe_load(profiles) if isinstance(profiles, str) else profiles
    topic["topic_metadata"]["offered_qos_profiles"] = profiles * 2
    (bag / "metadata.yaml").write_text(yaml.safe_dump(metadata))
    err = _refused(run, tmp_path, capsys, bag)
    assert "two sources" in err and "recorded from 2 publishers" in err


def test_a_joint_named_twice_is_refused(run, tmp_path, capsys):
    messages = _drum_messages(run)
    t, _, drum, _ = messages[4000]
    messages[4000] = (t, [*JOINTS, "cable2"], np.append(drum, 0.0), 0)
    err = _refused(run, tmp_path, capsys, _bag(tmp_path / "twice_bag", messages))
    assert "names a joint twice" in err


def test_messages_naming_some_of_the_joints_are_refused(run, tmp_path, capsys):
    messages = _drum_messages(run)
    extra = [(messages[5000][0] + 300_000, ["cable1"], [0.0], 0)]
    err = _refused(run, tmp_path, capsys, _bag(tmp_path / "part_bag", messages + extra))
    assert "names only cable1" in err


def test_repeated_stamps_with_other_positions_are_refused(run, tmp_path, capsys):
    messages = _drum_messages(run)
    t, names, drum, _ = messages[6000]
    again = [*messages, (t, names, drum + 0.5, 0)]
    err = _refused(run, tmp_path, capsys, _bag(tmp_path / "dup_bag", again))
    assert "two messages at" in err and "different positions" in err
    same = [*messages, (t, names, drum, 0)]  # a message recorded twice counts once
    execution = _judged(run, tmp_path, _bag(tmp_path / "same_bag", same))
    assert execution["log"]["samples"] == len(messages)


def test_a_csv_time_given_twice_with_other_values_is_refused(run, tmp_path, capsys):
    log = run["log"].copy()
    twice = pd.concat([log.iloc[:3001], log.iloc[3000:3001].assign(enc2=7), log.iloc[3001:]])
    err = _refused(run, tmp_path, capsys, _csv(tmp_path, "twice.csv", twice))
    assert "data rows 3001 and 3002 give t_s" in err and "two sources for one sample" in err


def test_duplicate_csv_columns_are_refused(run, tmp_path, capsys):
    log = run["log"].copy()
    text = log.to_csv(index=False).replace("enc3", "enc1 ", 1)
    (tmp_path / "dup.csv").write_text(text)
    err = _refused(run, tmp_path, capsys, tmp_path / "dup.csv")
    assert "dup.csv" in err and "'enc1' (column 4) is named twice" in err
    text = log.to_csv(index=False).replace("enc4", "enc2", 1)
    (tmp_path / "same.csv").write_text(text)
    assert "named twice" in _refused(run, tmp_path, capsys, tmp_path / "same.csv")


# --- gaps against the nominal period, before the alignment grid ---------------------------------


def test_a_log_of_nan_rows_is_refused(run, tmp_path, capsys):
    log = run["log"].copy()
    blank = np.ones(len(log), bool)
    blank[::200] = False  # 99.5 % of the rows without a sample
    log.loc[blank, [f"enc{i}" for i in range(1, 5)]] = np.nan
    err = _refused(run, tmp_path, capsys, _csv(tmp_path, "nan.csv", log))
    assert "nan.csv" in err and "a gap of 0.200 s" in err and "1 ms nominal period" in err


def test_scattered_missing_rows_are_counted(run, tmp_path):
    log = run["log"].copy()
    log.loc[log.index[100::50], "enc2"] = np.nan
    execution = _judged(run, tmp_path, _csv(tmp_path, "holes.csv", log))
    missing = len(log.index[100::50])
    assert execution["log"]["samples_missing"] == missing
    judged = execution["log"]["samples_judged"] + execution["log"]["samples_outside_schedule"]
    assert judged == len(log) - missing == execution["log"]["samples"]
    assert execution["log"]["longest_gap_s"] == pytest.approx(0.002, abs=1e-6)


@pytest.mark.parametrize(
    ("case", "expected"),
    [("late", "a gap of 1000000.00"), ("us", "is t_s in seconds?"), ("ns", "t_s in seconds?")],
)
def test_a_stray_or_scaled_clock_is_refused_at_once(run, tmp_path, case, expected):
    log = run["log"].copy()
    if case == "late":
        log.loc[len(log) - 1, "t_s"] += 1e6
    else:
        log["t_s"] *= 1e6 if case == "us" else 1e9
    path = _csv(tmp_path, f"{case}.csv", log)
    command = [sys.executable, "-m", "waistmodel", "track", str(run["schedule"]), "--robot"]
    command += [str(ROBOT), "--log", str(path), "--out", str(tmp_path / "out")]
    started = time.monotonic()
    done = subprocess.run(command, capture_output=True, text=True, timeout=120, env=_env())
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    assert expected in done.stderr and time.monotonic() - started < 60


def test_an_out_of_range_gap_setting_is_refused(run, tmp_path, capsys):
    settings = json.dumps({"max_gap_periods": 1e12})
    err = _refused(run, tmp_path, capsys, run["files"]["log"], "--settings", settings)
    assert "max_gap_periods" in err and "too large" in err


def test_a_trial_without_the_pose_in_most_frames_is_refused(run, tmp_path, capsys):
    from waistmodel.demo.writers import write_trial
    from waistmodel.ingest.readers import read_capture

    capture = read_capture(run["files"]["trial"])
    points = capture.points_mm.copy()
    hidden = np.ones(capture.n_frames, bool)
    hidden[::20] = False  # the platform's markers seen in one frame of 20
    points[hidden, :5] = np.nan
    trial = tmp_path / "sparse_trial.csv"
    write_trial(trial, capture.time_s, capture.labels, points)
    err = _refused(run, tmp_path, capsys, run["files"]["log"], "--platform-trial", str(trial))
    assert "sparse_trial.csv" in err and "a gap of 0.200 s" in err and "10 ms nominal" in err


def test_a_nan_figure_or_tolerance_fails_the_verdict():
    limits = {"max_cable_error_mm": 10.0, "max_platform_error_mm": 10.0}
    assert verdict([1.0, 2.0, 3.0, 4.0], 2.0, limits) == ("pass", [])
    assert verdict([1.0, float("nan"), 3.0, 4.0], None, limits)[0] == "fail"
    assert verdict([1.0, 2.0, 3.0, 4.0], float("nan"), limits)[0] == "fail"
    nan_limit = dict(limits, max_cable_error_mm=float("nan"))
    assert verdict([1.0, 2.0, 3.0, 4.0], None, nan_limit)[0] == "fail"
    assert verdict([], None, limits)[0] == "fail"


# --- damaged files: one line, never a hang --------------------------------------------------------


def _env() -> dict:
    return dict(os.environ, PYTHONPATH=str(ROOT / "workflow" / "src"))


def _run_cli(run, log: Path, tmp_path: Path, timeout_s: float = 60) -> subprocess.CompletedProcess:
    """``waistmodel track`` in a child process (a hang is a failure, not a stuck suite)."""
    command = [sys.executable, "-m", "waistmodel", "track", str(run["schedule"]), "--robot"]
    command += [str(ROBOT), "--log", str(log), "--out", str(tmp_path / "cli_out")]
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout_s, env=_env())


def _one_line(done: subprocess.CompletedProcess, *words: str) -> None:
    err = done.stderr.strip()
    assert done.returncode == 2, err
    assert len(err.splitlines()) == 1 and "internal error" not in err, err
    for word in words:
        assert word in err, err


@pytest.fixture
def bag(run, tmp_path) -> Path:
    """A copy of the run's bag to damage."""
    import shutil

    return Path(shutil.copytree(run["files"]["bag"], tmp_path / "damaged_bag"))


def test_a_bag_with_garbage_payloads_is_one_line(run, tmp_path, bag):
    storage = bag / "log_bag.mcap"
    data = bytearray(storage.read_bytes())
    rng = np.random.default_rng(3)
    for start in range(4000, len(data) - 4000, 9973):
        data[start : start + 200] = rng.integers(0, 256, 200, dtype=np.uint8).tobytes()
    storage.write_bytes(bytes(data))
    _one_line(_run_cli(run, bag, tmp_path), "damaged_bag")


def test_a_truncated_bag_is_one_line(run, tmp_path, bag):
    storage = bag / "log_bag.mcap"
    storage.write_bytes(storage.read_bytes()[: storage.stat().st_size // 2])
    _one_line(_run_cli(run, bag, tmp_path), "damaged_bag")


def test_a_bag_without_metadata_is_one_line(run, tmp_path, bag):
    (bag / "metadata.yaml").unlink()
    _one_line(_run_cli(run, bag, tmp_path), "damaged_bag", "no metadata.yaml")


@pytest.mark.parametrize("where", ["storage", "metadata", "log"])
def test_a_fifo_is_never_opened(run, tmp_path, bag, where):
    if where == "storage":
        (bag / "log_bag.mcap").unlink()
        os.mkfifo(bag / "log_bag.mcap")
        log = bag
    elif where == "metadata":
        (bag / "metadata.yaml").unlink()
        os.mkfifo(bag / "metadata.yaml")
        log = bag
    else:
        log = tmp_path / "fifo.csv"
        os.mkfifo(log)
    _one_line(_run_cli(run, log, tmp_path, timeout_s=30), "not a regular file")


def test_a_fifo_schedule_is_never_opened(run, tmp_path):
    schedule = tmp_path / "cables.csv"
    os.mkfifo(schedule)
    command = [sys.executable, "-m", "waistmodel", "track", str(schedule), "--robot", str(ROBOT)]
    command += ["--log", run["files"]["log"], "--out", str(tmp_path / "out")]
    done = subprocess.run(command, capture_output=True, text=True, timeout=30, env=_env())
    _one_line(done, "cables.csv", "not a regular file")


def test_a_huge_integer_in_a_log_is_one_line(run, tmp_path, capsys):
    text = run["log"].to_csv(index=False).splitlines()
    cells = text[2000].split(",")
    cells[2] = "9" * 400
    text[2000] = ",".join(cells)
    (tmp_path / "big.csv").write_text("\n".join(text) + "\n")
    err = _refused(run, tmp_path, capsys, tmp_path / "big.csv")
    assert "big.csv: data row 2000, column enc2" in err and "not a finite number" in err


def test_a_length_no_robot_has_is_one_line(run, tmp_path, capsys):
    log = run["log"].copy()
    log["enc1"] = log["enc1"].astype(float)
    log.loc[3000, "enc1"] = 1e300
    err = _refused(run, tmp_path, capsys, _csv(tmp_path, "huge.csv", log))
    assert "cable 1 a paid-out length of" in err and "no length of the robot" in err


def _file_compressed(path: Path, storage: bytes) -> Path:
    """A bag folder whose metadata says compression_mode file (zstd) around ``storage``."""
    path.mkdir()
    (path / "log.mcap.zstd").write_bytes(storage)
    info = {
        "version": 9,
        "storage_identifier": "mcap",
        "relative_file_paths": ["log.mcap.zstd"],
        "duration": {"nanoseconds": 1},
        "starting_time": {"nanoseconds_since_epoch": 0},
        "message_count": 1,
        "topics_with_message_count": [],
        "compression_format": "zstd",
        "compression_mode": "FILE",
        "files": [],
    }
    (path / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}))
    return path


def test_a_decompression_bomb_is_refused_before_it_inflates(run, tmp_path):
    compressor = zstd.ZstdCompressor(level=19)
    block = bytes(2**24)
    bomb = b"".join(compressor.compress(block) for _ in range(64)) + compressor.flush()
    assert len(bomb) < 200_000  # 1 GiB of zeros
    bag = _file_compressed(tmp_path / "bomb_bag", bomb)
    before = _tmp_bytes()
    done = _run_cli(run, bag, tmp_path)
    _one_line(done, "bomb_bag", "inflates beyond")
    assert _tmp_bytes() - before < 2**27  # nothing near the inflated size was written


def _tmp_bytes() -> int:
    import shutil
    import tempfile

    return shutil.disk_usage(tempfile.gettempdir()).used


def test_an_honest_file_compressed_bag_is_read(run, tmp_path):
    store = get_typestore(Stores.ROS2_HUMBLE)
    path = tmp_path / "zstd_bag"
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.FILE, CompressionFormat.ZSTD)
    with writer:
        connection = writer.add_connection("/joint_states", STATE, typestore=store)
        plain = _bag(tmp_path / "plain_bag", _drum_messages(run))
        with AnyReader([plain], default_typestore=store) as reader:
            for _, ns, raw in reader.messages():
                writer.write(connection, ns, raw)
    execution = _judged(run, tmp_path, path)
    assert execution["verdict"] == "pass" and execution["log"]["form"] == "ros2 bag"


def test_a_message_compressed_bomb_is_refused_before_it_inflates(run, tmp_path):
    store = get_typestore(Stores.ROS2_HUMBLE)
    path = tmp_path / "message_bomb_bag"
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.MESSAGE, CompressionFormat.ZSTD)
    with writer:
        connection = writer.add_connection("/joint_states", STATE, typestore=store)
        writer.write(connection, 1, bytes(2**26))  # 64 MiB of zeros, a few KiB compressed
    assert sum(f.stat().st_size for f in path.iterdir()) < 2**20
    _one_line(_run_cli(run, path, tmp_path), "message_bomb_bag", "inflates beyond 16 MiB")


def test_an_honest_message_compressed_bag_is_read(run, tmp_path):
    store = get_typestore(Stores.ROS2_HUMBLE)
    path = tmp_path / "message_bag"
    plain = _bag(tmp_path / "plain_bag", _drum_messages(run))
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.MESSAGE, CompressionFormat.ZSTD)
    with writer, AnyReader([plain], default_typestore=store) as reader:
        connection = writer.add_connection("/joint_states", STATE, typestore=store)
        for _, ns, raw in reader.messages():
            writer.write(connection, ns, raw)
    execution = _judged(run, tmp_path, path)
    assert execution["verdict"] == "pass" and execution["log"]["form"] == "ros2 bag"
