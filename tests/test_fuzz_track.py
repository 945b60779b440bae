"""Fuzzing the robot loop's readers with hypothesis: the controller log as CSV, the log as a ROS 2
bag and the platform trial, each mutated from a SIMULATED honest run (waistmodel.demo.robot_run)
and run through ``waistmodel track``'s stage (:func:`waistmodel.track.stage.run_track`).

Every example must end either in a result that holds the invariants (execution.json strict JSON,
every figure finite, the sample counts adding up, and never ``pass`` when a sample inside the
schedule's span was moved beyond the tolerance, or when the recording has a gap longer than the
limit) or in one :class:`InputError` line naming the file: never another exception, never a hang.
The budget is :func:`fuzzing.fuzz_settings` (``make fuzz`` runs 50 times as many examples).
"""

from __future__ import annotations

import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import event, given
from hypothesis import strategies as st
from hypothesis.control import currently_in_test_context

from fuzzing import fuzz_settings, hang_guard
from helpers import ROBOT, short_schedule
from waistmodel.cables.robotfile import load_robot
from waistmodel.demo.robot_run import RunSpec, write_run
from waistmodel.errors import InputError
from waistmodel.settings import stage_settings
from waistmodel.track.rosbag import write_joint_states
from waistmodel.track.stage import run_track

JOINTS = ["cable1", "cable2", "cable3", "cable4"]
LEAD_S, TAIL_S = 0.4, 0.3
DURATION_S = 3.0
HONEST_MAX_MM = 4.0  # the honest run's errors stay below this
BAD_CELLS = ("", "nan", "NaN", "inf", "-inf", "1e400", "9" * 400, "abc", "0x1F", "1,5", "--1")


@pytest.fixture(scope="module", autouse=True)
def no_figure():
    """The figure is drawn from the judged series, not read: skip its rendering (two thirds of
    a small run's time) so that the budget goes to inputs."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr("waistmodel.track.stage.png_bytes", lambda figure: b"")
        yield


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> dict:
    root = tmp_path_factory.mktemp("fuzz_track")
    schedule = short_schedule(root / "cables.csv", duration_s=DURATION_S, rate_hz=100.0)
    spec = RunSpec(seed=5, log_lead_s=LEAD_S, log_tail_s=TAIL_S, trial_lead_s=0.5, trial_tail_s=0.4)
    files = write_run(root / "run", schedule, ROBOT, spec, "csv")
    robot = load_robot(ROBOT)
    settings = stage_settings("track")
    return {
        "root": root,
        "schedule": schedule,
        "files": files,
        "log": pd.read_csv(files["log"]),
        "trial": pd.read_csv(files["trial"]),
        "settings": settings,
        "mm_per_rad": math.hypot(2 * math.pi * robot.drum_radius_mm, robot.groove_pitch_mm)
        / (2 * math.pi),
        "counts_per_mm": robot.encoder_counts_per_rev
        * robot.gear_ratio
        / math.hypot(2 * math.pi * robot.drum_radius_mm, robot.groove_pitch_mm),
    }


def _strict(text: str) -> dict:
    """execution.json, refusing NaN and infinities (not JSON)."""

    def constant(name: str):
        raise AssertionError(f"execution.json holds {name}")

    return json.loads(text, parse_constant=constant)


def _figures(execution: dict):
    yield execution["log_offset_s"]
    for cable in execution["cables"]:
        yield cable["max_abs_error_mm"]
        yield cable["rms_error_mm"]
    yield execution["fk_residual_max_mm"]
    platform = execution["platform"]
    if platform:
        yield from (platform["trial_offset_s"], platform["max_error_mm"], platform["rms_error_mm"])


def _event(text: str) -> None:
    """Count an outcome in hypothesis' statistics (``--hypothesis-show-statistics``)."""
    if currently_in_test_context():
        event(text)


def judge(run: dict, log: Path, out: Path, trial: Path | None = None) -> dict | None:
    """``track`` on ``log`` (and ``trial``): execution.json, or None when refused in one line."""
    if out.exists():
        shutil.rmtree(out)
    with hang_guard(seconds=30.0):
        try:
            run_track(run["schedule"], ROBOT, log, out, run["settings"], trial)
        except InputError as exc:
            message = str(exc)
            assert message and "\n" not in message and "\r" not in message, repr(message)
            assert log.name in message or (trial is not None and trial.name in message), message
            assert not out.exists()
            _event("refused: " + message.split(": ", 2)[-1][:40])
            return None
    execution = _strict((out / "execution.json").read_text())
    assert all(math.isfinite(value) for value in _figures(execution))
    series = pd.read_parquet(out / "execution.parquet")
    assert np.isfinite(series.to_numpy()).all()
    for section in (execution["log"], execution["platform"] or {}):
        if section:
            assert section["samples_judged"] >= 2 and section["samples_missing"] >= 0
            assert (
                section["longest_gap_s"]
                <= run["settings"]["max_gap_periods"] * section["nominal_period_s"] + 1e-9
            )
    assert (
        execution["log"]["samples_judged"] + execution["log"]["samples_outside_schedule"]
        == (execution["log"]["samples"])
    )
    assert execution["verdict"] in ("pass", "fail")
    _event(f"judged: {execution['verdict']}")
    return execution


def _inside(run: dict, row: int) -> bool:
    """Whether data row ``row`` of the honest log lies well inside the schedule's span."""
    t = run["log"]["t_s"].iloc[row] - run["log"]["t_s"].iloc[0]
    return LEAD_S + 0.2 < t < LEAD_S + DURATION_S - 0.2


_ROWS = st.integers(0, 10**9)


@st.composite
def csv_mutations(draw) -> list[tuple]:
    kinds = st.sampled_from(  # the kinds that keep a log judgeable come more often
        [
            *("cell", "shift", "shift", "shift", "drop", "duplicate", "swap"),
            *("stray", "scale", "header", "truncate"),
        ]
    )
    return draw(st.lists(st.tuples(kinds, _ROWS, _ROWS, st.floats(-200, 200)), max_size=4))


def _mutate_csv(run: dict, mutations, data) -> tuple[str, bool]:
    """The honest log's text after ``mutations``, and whether a sample well inside the span was
    moved by more than the tolerance (then the run must never pass)."""
    header = list(run["log"].columns)
    rows = [[repr(float(t)), *map(str, counts)] for t, *counts in run["log"].itertuples(False)]
    honest = list(range(len(rows)))  # each row's row in the honest log
    shifted, cut = [], None  # (row's cells, column, shifted value, its t_s)
    for kind, a, b, amount in mutations:
        n = len(rows)
        row, other, column = a % n, b % n, 1 + b % 4
        if kind == "cell":
            rows[row][data.draw(st.integers(0, 4))] = data.draw(st.sampled_from(BAD_CELLS))
        elif kind == "shift" and re.fullmatch(r"-?[0-9]+", rows[row][column]):
            rows[row][column] = str(int(rows[row][column]) + round(amount * run["counts_per_mm"]))
            big = abs(amount) > run["settings"]["max_cable_error_mm"] + HONEST_MAX_MM
            if big and _inside(run, honest[row]):
                shifted.append((rows[row], column, rows[row][column], rows[row][0]))
        elif kind == "drop":
            del rows[row : row + 1 + b % 500], honest[row : row + 1 + b % 500]
        elif kind == "duplicate":
            rows.insert(row, list(rows[row]))
            honest.insert(row, honest[row])
        elif kind == "swap":
            rows[row], rows[other] = rows[other], rows[row]
            honest[row], honest[other] = honest[other], honest[row]
        elif kind == "stray" and _number(rows[row][0]):
            rows[row][0] = repr(float(rows[row][0]) + 10 ** (b % 10))
        elif kind == "scale":
            for cells in rows:
                cells[0] = repr(float(cells[0]) * 1e6) if _number(cells[0]) else cells[0]
        elif kind == "header":
            header[1 + a % 4] = data.draw(st.sampled_from(["enc1 ", "enc2", "t_s", "ENC3", "x"]))
        elif kind == "truncate":
            cut = a
        if not rows:
            break
    text = "\n".join(",".join(cells) for cells in [header, *rows]) + "\n"
    present = {id(cells) for cells in rows}
    moved = cut is None and any(  # a moved sample still in the log as it was moved
        id(cells) in present and cells[column] == value and cells[0] == t
        for cells, column, value, t in shifted
    )
    if cut is not None:
        text = text[: cut % max(len(text), 1)]
    return text, moved


def _number(value) -> bool:
    try:
        return math.isfinite(float(value))
    except (TypeError, ValueError):
        return False


@fuzz_settings(25, deadline_s=30.0)
@given(mutations=csv_mutations(), data=st.data())
def test_mutated_csv_logs_are_judged_or_refused(run, tmp_path_factory, mutations, data):
    folder = tmp_path_factory.mktemp("csv")
    text, moved = _mutate_csv(run, mutations, data)
    (folder / "log.csv").write_text(text)
    execution = judge(run, folder / "log.csv", folder / "out")
    if execution is not None and moved:
        assert execution["verdict"] == "fail", execution["cables"]


@st.composite
def bag_mutations(draw) -> list[tuple]:
    kinds = st.sampled_from(
        [
            *("zeros", "nan", "drop", "shift", "shift", "shift", "repeat"),
            *("stamp", "late", "bytes", "cut"),
        ]
    )
    return draw(st.lists(st.tuples(kinds, _ROWS, _ROWS, st.floats(-3, 3)), max_size=3))


def _drum(run: dict) -> tuple[np.ndarray, np.ndarray]:
    robot = load_robot(ROBOT)
    log = run["log"]
    per_rev = robot.encoder_counts_per_rev * robot.gear_ratio
    drum = 2 * math.pi * np.array(log[[f"enc{i}" for i in range(1, 5)]], float) / per_rev
    return np.array(log["t_s"] - log["t_s"].iloc[0], float), drum


def _moved_samples(run: dict, t_s: np.ndarray, drum: np.ndarray) -> bool:
    """Whether a finite sample well inside the span is further from the honest log (read at its
    time) than the tolerance and the honest error allow."""
    honest_t, honest = _drum(run)
    start = run["log"]["t_s"].iloc[0] - run["log"]["t_s"].iloc[0]
    inside = (t_s > start + LEAD_S + 0.2) & (t_s < start + LEAD_S + DURATION_S - 0.2)
    expected = np.column_stack([np.interp(t_s, honest_t, d) for d in honest.T])
    deviation_mm = np.abs(drum - expected) * run["mm_per_rad"]
    limit = run["settings"]["max_cable_error_mm"] + HONEST_MAX_MM + 1.0
    return bool(np.any(inside[:, None] & np.isfinite(drum) & (deviation_mm > limit)))


@fuzz_settings(15, deadline_s=30.0)
@given(mutations=bag_mutations())
def test_mutated_bags_are_judged_or_refused(run, tmp_path_factory, mutations):
    folder = tmp_path_factory.mktemp("bag")
    t_s, drum = _drum(run)
    damage = []
    for kind, a, b, amount in mutations:
        n = len(t_s)
        row = a % n
        if kind == "zeros":  # another source: zeros at 10 Hz between the samples
            t_s = np.concatenate([t_s, t_s[::100] + 0.0005])
            drum = np.concatenate([drum, np.zeros_like(drum[::100])])
        elif kind == "nan":
            drum[row : row + 1 + b % 300] = np.nan
        elif kind == "drop":
            keep = np.ones(n, bool)
            keep[row : row + 1 + b % 300] = False
            t_s, drum = t_s[keep], drum[keep]
        elif kind == "shift":  # a drum turned by 'amount' rad (about 30 mm per rad)
            drum[row, b % 4] += amount
        elif kind == "repeat":
            t_s, drum = np.insert(t_s, row, t_s[row]), np.insert(drum, row, drum[row] + amount, 0)
        elif kind == "stamp":
            t_s = np.insert(t_s, row, t_s[row] + 1e-4)
            drum = np.insert(drum, row, drum[row] * 0, 0)
        elif kind == "late":
            t_s[row] += 10 ** (b % 7)
        else:
            damage.append((kind, a, b))
    moved = not damage and _moved_samples(run, t_s, drum)  # damaged bytes may erase samples
    bag = folder / "log_bag"
    order = np.argsort(t_s, kind="stable")
    write_joint_states(bag, t_s[order], drum[order], JOINTS)
    storage = bag / "log_bag.mcap"
    blob = bytearray(storage.read_bytes())
    for kind, a, b in damage:
        if kind == "bytes":
            start = a % max(len(blob), 1)
            blob[start : start + 1 + b % 64] = bytes((x * 131 + 7) % 256 for x in range(1 + b % 64))
        else:
            blob = blob[: a % max(len(blob), 1)]
    storage.write_bytes(bytes(blob))
    execution = judge(run, bag, folder / "out")
    if execution is not None and moved:
        assert execution["verdict"] == "fail", execution["cables"]


@st.composite
def trial_mutations(draw) -> list[tuple]:
    kinds = st.sampled_from(["cell", "hide", "drop", "stray", "truncate", "shift"])
    return draw(st.lists(st.tuples(kinds, _ROWS, _ROWS, st.floats(-500, 500)), max_size=3))


@fuzz_settings(15, deadline_s=30.0)
@given(mutations=trial_mutations(), data=st.data())
def test_mutated_platform_trials_are_judged_or_refused(run, tmp_path_factory, mutations, data):
    folder = tmp_path_factory.mktemp("trial")
    trial = run["trial"].astype(object)
    cut = None
    for kind, a, b, amount in mutations:
        n = len(trial)
        row, column = a % n, b % trial.shape[1]
        if kind == "cell":
            trial.iat[row, column] = data.draw(st.sampled_from(BAD_CELLS))
        elif kind == "hide":  # frames where the platform's markers are not seen
            trial.iloc[row : row + 1 + b % 200, 1:16] = ""
        elif kind == "drop":
            trial = trial.drop(index=trial.index[row : row + 1 + b % 200])
        elif kind == "stray":
            trial.iat[row, 0] = 10 ** (b % 8)
        elif kind == "shift":
            trial.iloc[row, 1:16] = [
                float(v) + amount if _number(v) else v for v in trial.iloc[row, 1:16]
            ]
        else:
            cut = a
    text = trial.to_csv(index=False)
    if cut is not None:
        text = text[: cut % max(len(text), 1)]
    path = folder / "platform.csv"
    path.write_text(text)
    judge(run, Path(run["files"]["log"]), folder / "out", trial=path)


def test_the_honest_run_passes(run, tmp_path):
    execution = judge(run, Path(run["files"]["log"]), tmp_path / "out", Path(run["files"]["trial"]))
    assert execution is not None and execution["verdict"] == "pass"
    assert max(c["max_abs_error_mm"] for c in execution["cables"]) < HONEST_MAX_MM
