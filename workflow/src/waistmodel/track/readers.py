"""Reading a recorded run: the cable schedule it ran (:func:`read_schedule`) and the controller's
log (:func:`read_log`) as paid-out cable lengths on the log's own clock.

Log forms
---------
CSV
    A time column ``t_s`` (seconds, increasing) and either ``enc1`` … ``enc4`` (motor encoder
    counts, zero at the home pose: the schedule's own ``enc`` columns) or ``lc1_mm`` … ``lc4_mm``
    (paid-out lengths, mm). With both, the encoder counts are read (they are the measurement).
    Rows with an empty or non-numeric cell are missing samples (a gap, if long); a cell that is
    a number but not finite (``inf``, a 400-digit integer) or a column named twice (letter case
    and padding aside) refuses the log.
ROS 2 bag
    A bag folder (``metadata.yaml`` beside an ``.mcap`` or ``.db3`` file; the file itself may be
    named) with ``sensor_msgs/msg/JointState`` messages naming the four cables' joints; their
    ``position`` is the drum angle in rad (the schedule's ``theta`` columns). Read by
    :mod:`waistmodel.track.rosbag`.

Every log's clock starts at its first sample: ``t_s`` minus its first value, or the messages'
header stamps (their receive time where a stamp is zero) minus the first. A logged length beyond
:data:`MAX_PAID_OUT_MM` from home is no length of the robot: the log is refused.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from waistmodel.cables.kinematics import N_CABLES
from waistmodel.cables.robot import Robot
from waistmodel.cables.tensions import home_paid_out
from waistmodel.errors import InputError

__all__ = [
    "RobotLog",
    "Schedule",
    "drum_to_paid_out",
    "read_log",
    "read_schedule",
]

MAX_PAID_OUT_MM = 100_000.0
"""A paid-out length further than this from zero (100 m) is no cable of the robot: a wrong column,
a wrong unit or a damaged value; the log is refused."""

_CABLES = range(1, N_CABLES + 1)
SCHEDULE_COLUMNS = (
    "t_s",
    *(f"l{i}_mm" for i in _CABLES),
    *(f"lc{i}_mm" for i in _CABLES),
    *(f"dl{i}_mm_s" for i in _CABLES),
    *(f"f{i}_N" for i in _CABLES),
    *(f"theta{i}_rad" for i in _CABLES),
    "platform_x_mm",
    "platform_y_mm",
)
"""The columns of ``cables.csv`` a run is checked against (the cables stage writes them)."""


@dataclass(frozen=True, eq=False)
class Schedule:
    """A cable schedule as written by ``waistmodel cables``: arrays (n,) or (n, 4)."""

    path: Path
    t_s: np.ndarray
    lengths_mm: np.ndarray  # l: geometric (stretched) lengths
    paid_out_mm: np.ndarray  # lc: what the drums pay out
    rates_mm_s: np.ndarray  # dl
    tensions_N: np.ndarray  # f
    drum_rad: np.ndarray  # theta
    platform_mm: np.ndarray  # (n, 2) commanded platform position, yaw 0

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])


@dataclass(frozen=True, eq=False)
class RobotLog:
    """A controller log: sample times from its first sample (s) and paid-out lengths (n, 4) mm.

    ``form`` says what was read: ``"csv enc"``, ``"csv lc_mm"`` or ``"ros2 bag"``; ``missing``:
    how many rows (messages) of the log gave no sample (an empty, non-numeric or NaN value).
    """

    path: Path
    form: str
    t_s: np.ndarray
    paid_out_mm: np.ndarray
    missing: int = 0

    def __post_init__(self) -> None:
        _check_plausible(self.path, self.paid_out_mm)


def read_schedule(path: str | os.PathLike) -> Schedule:
    """Read a cable schedule CSV (``cables.csv``), refusing one without the columns a run is
    checked against or with fewer than two increasing, finite rows."""

    path = Path(path)
    if path.exists() and not path.is_file():  # a FIFO is never opened: reading it could block
        raise InputError(f"{path}: not a regular file; give the cables.csv of the run")
    try:
        table = pd.read_csv(path, usecols=lambda c: c in SCHEDULE_COLUMNS, dtype=float)
    except FileNotFoundError:
        raise InputError(f"{path}: schedule not found; give the cables.csv of the run") from None
    except (OSError, ValueError, pd.errors.ParserError) as exc:
        detail = " ".join(str(exc).split())
        raise InputError(f"{path}: not a readable cable schedule CSV ({detail})") from None
    missing = [c for c in SCHEDULE_COLUMNS if c not in table.columns]
    if missing:
        raise InputError(
            f"{path}: not a cable schedule: no column(s) {', '.join(missing)}; give the "
            "cables.csv that `waistmodel cables` wrote"
        )
    values = table.to_numpy()
    if len(values) < 2 or not np.all(np.isfinite(values)):
        raise InputError(f"{path}: the schedule needs two or more rows of finite numbers")
    t_s = values[:, 0]
    if np.any(np.diff(t_s) <= 0):
        row = int(np.flatnonzero(np.diff(t_s) <= 0)[0]) + 2
        raise InputError(f"{path}: t_s does not increase at data row {row}")

    def block(prefix: str, suffix: str) -> np.ndarray:
        return table[[f"{prefix}{i}{suffix}" for i in _CABLES]].to_numpy()

    return Schedule(
        path=path,
        t_s=t_s - t_s[0],
        lengths_mm=block("l", "_mm"),
        paid_out_mm=block("lc", "_mm"),
        rates_mm_s=block("dl", "_mm_s"),
        tensions_N=block("f", "_N"),
        drum_rad=block("theta", "_rad"),
        platform_mm=table[["platform_x_mm", "platform_y_mm"]].to_numpy(),
    )


def drum_to_paid_out(robot: Robot, drum_rad: np.ndarray) -> np.ndarray:
    """Paid-out lengths (mm) from drum angles (rad): the inverse of
    :func:`waistmodel.cables.kinematics.drum_angles` from the robot's paid-out home lengths."""
    per_turn_mm = math.hypot(2.0 * math.pi * robot.drum_radius_mm, robot.groove_pitch_mm)
    return home_paid_out(robot) + np.asarray(drum_rad, dtype=float) * per_turn_mm / (2 * math.pi)


def _check_plausible(path: Path, paid_out_mm: np.ndarray) -> None:
    """Refuse lengths that are no lengths of the robot (:data:`MAX_PAID_OUT_MM`)."""
    beyond = ~(np.abs(paid_out_mm) <= MAX_PAID_OUT_MM)
    if beyond.any():
        sample, cable = (int(k) for k in np.argwhere(beyond)[0])
        raise InputError(
            f"{path}: sample {sample + 1} gives cable {cable + 1} a paid-out length of "
            f"{paid_out_mm[sample, cable]:.4g} mm (beyond {MAX_PAID_OUT_MM:g} mm): no length of "
            "the robot; a wrong column, a wrong unit or a damaged value"
        )


def _counts_to_drum(robot: Robot, counts: np.ndarray) -> np.ndarray:
    """Drum angles (rad) from motor encoder counts (the inverse of ``encoder_counts``)."""
    return 2.0 * math.pi * counts / (robot.encoder_counts_per_rev * robot.gear_ratio)


def read_log(
    path: str | os.PathLike,
    robot: Robot,
    joint_names: list[str],
    topic: str,
) -> RobotLog:
    """Read a controller log (module docstring) as paid-out lengths on its own clock.

    Parameters
    ----------
    path
        A CSV file, or a ROS 2 bag (its folder, or the ``.mcap`` / ``.db3`` file in it).
    robot
        Converts encoder counts and drum angles to lengths (drum, groove, gear, encoder, home).
    joint_names
        The bag's joint names of cables 1-4.
    topic
        The JointState topic of a bag (its only JointState topic is used when this one is absent).
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: log not found; check the path")
    if path.is_dir() or path.suffix.lower() in (".mcap", ".db3"):
        from waistmodel.track.rosbag import read_joint_states

        t_s, drum, missing = read_joint_states(path, joint_names, topic)
        return RobotLog(path, "ros2 bag", t_s, drum_to_paid_out(robot, drum), missing)
    if not path.is_file():  # a FIFO or a device is never opened: reading it could block
        raise InputError(f"{path}: not a regular file; give the log file itself")
    if path.suffix.lower() != ".csv":
        raise InputError(
            f"{path}: unknown log form {path.suffix or '(no extension)'!r}; give a CSV (t_s, "
            "enc1..enc4 or lc1_mm..lc4_mm) or a ROS 2 bag folder"
        )
    return _read_csv_log(path, robot)


def _header(path: Path) -> list[str]:
    """The log's column names as written (stripped), refusing one named twice."""
    try:
        first = pd.read_csv(
            path, comment="#", header=None, nrows=1, dtype=str, skipinitialspace=True
        )
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        detail = " ".join(str(exc).split())
        raise InputError(f"{path}: not a readable CSV log ({detail})") from None
    names = [str(c).strip() for c in first.iloc[0].tolist()] if len(first) else []
    seen: set[str] = set()
    for k, name in enumerate(names):
        key = name.casefold()
        if key in seen:
            raise InputError(
                f"{path}: column {name!r} (column {k + 1}) is named twice in the header; two "
                "sources for one signal: keep one"
            )
        seen.add(key)
    return names


def _numbers(path: Path, table: pd.DataFrame, columns: list[str]) -> np.ndarray:
    """The columns as floats: NaN where a cell is empty or not a number (a missing sample);
    a number that is not finite refuses the log (row and column named)."""
    out = np.empty((len(table), len(columns)))
    for k, column in enumerate(columns):
        cells = table[column]
        if cells.dtype.kind not in "iufb":
            cells = pd.to_numeric(cells.astype(str), errors="coerce")
        out[:, k] = cells.to_numpy(float)
    infinite = np.isinf(out)
    if infinite.any():
        row, k = (int(i) for i in np.argwhere(infinite)[0])
        raise InputError(
            f"{path}: data row {row + 1}, column {columns[k]}: "
            f"{str(table[columns[k]].iloc[row])[:40]!r} is not a finite number; repair the log"
        )
    return out


def _read_csv_log(path: Path, robot: Robot) -> RobotLog:

    names = _header(path)
    try:
        table = pd.read_csv(path, comment="#", skipinitialspace=True, low_memory=False)
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        detail = " ".join(str(exc).split())
        raise InputError(f"{path}: not a readable CSV log ({detail})") from None
    if len(names) != len(table.columns):
        raise InputError(f"{path}: the header does not match the columns; repair the log")
    table.columns = names
    enc = [f"enc{i}" for i in _CABLES]
    lc = [f"lc{i}_mm" for i in _CABLES]
    if "t_s" not in table.columns:
        raise InputError(
            f"{path}: no t_s column; a log needs t_s (seconds) and enc1..enc4 or lc1_mm..lc4_mm"
        )
    columns = enc if all(c in table.columns for c in enc) else lc
    missing = [c for c in columns if c not in table.columns]
    if missing:
        raise InputError(
            f"{path}: no column(s) {', '.join(missing)}; a log needs enc1..enc4 (encoder counts) "
            "or lc1_mm..lc4_mm (paid-out lengths) beside t_s"
        )
    values = _numbers(path, table, ["t_s", *columns])
    rows = np.flatnonzero(np.all(np.isfinite(values), axis=1))  # a row with a bad cell: no sample
    values = values[rows]
    if len(values) < 2:
        raise InputError(f"{path}: fewer than two complete rows of t_s and {columns[0]}..")
    steps = np.diff(values[:, 0])
    if not np.all(steps > 0):
        at = int(np.flatnonzero(~(steps > 0))[0])
        if steps[at] == 0 and not np.array_equal(values[at], values[at + 1]):
            raise InputError(
                f"{path}: data rows {rows[at] + 1} and {rows[at + 1] + 1} give t_s "
                f"{values[at, 0]:g} twice with different values: two sources for one sample; "
                "keep the controller's own rows"
            )
        raise InputError(
            f"{path}: t_s does not increase at data row {rows[at + 1] + 1} (t_s "
            f"{values[at + 1, 0]:g} after {values[at, 0]:g}); sort the log or remove repeated rows"
        )
    t_s = values[:, 0] - values[0, 0]
    absent = int(len(table) - len(rows))
    if columns is enc:
        drum = _counts_to_drum(robot, values[:, 1:])
        return RobotLog(path, "csv enc", t_s, drum_to_paid_out(robot, drum), absent)
    return RobotLog(path, "csv lc_mm", t_s, values[:, 1:], absent)
