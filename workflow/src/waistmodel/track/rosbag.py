"""ROS 2 bags, read and written with the ``rosbags`` library: a controller's
``sensor_msgs/msg/JointState`` log (:func:`read_joint_states`, :func:`write_joint_states`) and a
schedule as one ``trajectory_msgs/msg/JointTrajectory`` (:func:`write_trajectory`,
:func:`read_trajectory`), what a ``ros2_control`` joint trajectory controller replays.

Messages are (de)serialised with the ROS 2 Humble type definitions that ``rosbags`` ships (the
bag's own definitions are used when it carries them). Bags are written in the MCAP storage format.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.rosbag2 import ReaderError, StoragePlugin, Writer
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_typestore

from waistmodel.errors import InputError

__all__ = ["read_joint_states", "read_trajectory", "write_joint_states", "write_trajectory"]

JOINT_STATE = "sensor_msgs/msg/JointState"
JOINT_TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"


def _typestore():

    return get_typestore(Stores.ROS2_HUMBLE)


def _open_reader(path: Path):
    """An opened ``AnyReader`` of the bag at ``path`` (its folder or its storage file)."""

    reader = AnyReader([path], default_typestore=_typestore())
    try:
        reader.open()
    except (AnyReaderError, ReaderError, FileNotFoundError, OSError, ValueError) as exc:
        detail = " ".join(str(exc).split())
        raise InputError(
            f"{path}: not a readable ROS 2 bag ({detail}); give the bag's folder (metadata.yaml "
            "beside its .mcap or .db3 file)"
        ) from None
    return reader


def _stamp_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def read_joint_states(
    path: str | os.PathLike, joint_names: list[str], topic: str
) -> tuple[np.ndarray, np.ndarray]:
    """The positions (n, 4) of ``joint_names`` and their times (s, from the first sample) in the
    bag's JointState messages on ``topic`` (or on its only JointState topic).

    A message's time is its header stamp, or its receive time where the stamp is zero; messages
    are put in time order, and repeated times keep the first message. Messages that do not name
    all four joints are skipped.
    """
    path = Path(path)

    reader = _open_reader(path)
    try:
        states = [c for c in reader.connections if c.msgtype == JOINT_STATE]
        chosen = [c for c in states if c.topic == topic]
        if not chosen and len({c.topic for c in states}) == 1:
            chosen = states
        if not chosen:
            found = sorted({f"{c.topic} ({c.msgtype})" for c in reader.connections}) or ["none"]
            raise InputError(
                f"{path}: no {JOINT_STATE} messages on {topic}; the bag's topics: "
                f"{', '.join(found)}; set track.joint_states_topic"
            )
        times, rows, names_seen = [], [], set()
        for connection, received_ns, raw in reader.messages(connections=chosen):
            try:
                message = reader.deserialize(raw, connection.msgtype)
            except (SerdeError, ValueError, KeyError, IndexError) as exc:
                raise InputError(
                    f"{path}: a {JOINT_STATE} message cannot be read ({exc}); the bag is damaged"
                ) from None
            names = list(message.name)
            names_seen.update(names)
            if not all(name in names for name in joint_names):
                continue
            position = np.asarray(message.position, dtype=float)
            if position.size != len(names):
                continue
            stamp = _stamp_ns(message.header.stamp)
            times.append(stamp if stamp > 0 else int(received_ns))
            rows.append([position[names.index(name)] for name in joint_names])
    finally:
        reader.close()
    if len(rows) < 2:
        raise InputError(
            f"{path}: fewer than two {JOINT_STATE} messages name the joints "
            f"{', '.join(joint_names)} (names found: {', '.join(sorted(names_seen)) or 'none'}); "
            "set track.joint_names to the robot's joints, or this is another robot's bag"
        )
    ns = np.asarray(times, dtype=np.int64)
    order = np.argsort(ns, kind="stable")
    ns, drum = ns[order], np.asarray(rows, dtype=float)[order]
    keep = np.concatenate([[True], np.diff(ns) > 0])
    ns, drum = ns[keep], drum[keep]
    finite = np.all(np.isfinite(drum), axis=1)
    ns, drum = ns[finite], drum[finite]
    if len(ns) < 2:
        raise InputError(f"{path}: fewer than two JointState messages with finite positions")
    return (ns - ns[0]) / 1e9, drum


def _new_writer(path: Path):

    return Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)


def write_joint_states(
    path: str | os.PathLike,
    t_s: np.ndarray,
    drum_rad: np.ndarray,
    joint_names: list[str],
    topic: str = "/joint_states",
    start_ns: int = 1_700_000_000_000_000_000,
) -> None:
    """Write a JointState log (MCAP bag folder ``path``, which must not exist): one message per
    sample, stamped ``start_ns + t_s``; position = drum angles (rad)."""
    store = _typestore()
    types = store.types
    state, header, time = (
        types[JOINT_STATE],
        types["std_msgs/msg/Header"],
        types["builtin_interfaces/msg/Time"],
    )
    empty = np.zeros(0)
    stamps = start_ns + np.rint(np.asarray(t_s, dtype=float) * 1e9).astype(np.int64)
    with _new_writer(Path(path)) as writer:
        connection = writer.add_connection(topic, JOINT_STATE, typestore=store)
        for ns, position in zip(stamps.tolist(), np.asarray(drum_rad, dtype=float), strict=True):
            message = state(
                header=header(stamp=time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=""),
                name=list(joint_names),
                position=position.copy(),
                velocity=empty,
                effort=empty,
            )
            writer.write(connection, ns, store.serialize_cdr(message, JOINT_STATE))


def write_trajectory(
    path: str | os.PathLike,
    t_s: np.ndarray,
    positions: np.ndarray,
    velocities: np.ndarray,
    joint_names: list[str],
    topic: str,
) -> None:
    """Write one JointTrajectory (MCAP bag folder ``path``, which must not exist): a point per
    sample with its positions, velocities and ``time_from_start`` = ``t_s``; header stamp zero
    (start on receipt), bag time zero."""
    store = _typestore()
    types = store.types
    trajectory = types[JOINT_TRAJECTORY]
    point = types["trajectory_msgs/msg/JointTrajectoryPoint"]
    duration, header, time = (
        types["builtin_interfaces/msg/Duration"],
        types["std_msgs/msg/Header"],
        types["builtin_interfaces/msg/Time"],
    )
    empty = np.zeros(0)
    nanoseconds = np.rint(np.asarray(t_s, dtype=float) * 1e9).astype(np.int64).tolist()
    points = [
        point(
            positions=p.copy(),
            velocities=v.copy(),
            accelerations=empty,
            effort=empty,
            time_from_start=duration(sec=ns // 10**9, nanosec=ns % 10**9),
        )
        for ns, p, v in zip(
            nanoseconds, np.asarray(positions, float), np.asarray(velocities, float), strict=True
        )
    ]
    message = trajectory(
        header=header(stamp=time(sec=0, nanosec=0), frame_id=""),
        joint_names=list(joint_names),
        points=points,
    )
    with _new_writer(Path(path)) as writer:
        connection = writer.add_connection(topic, JOINT_TRAJECTORY, typestore=store)
        writer.write(connection, 0, store.serialize_cdr(message, JOINT_TRAJECTORY))


def read_trajectory(path: str | os.PathLike) -> dict:
    """The bag's JointTrajectory messages, each as ``{topic, joint_names, t_s (n,), positions
    (n, k), velocities (n, k)}`` (the form :func:`write_trajectory` writes)."""
    path = Path(path)
    reader = _open_reader(path)
    found = []
    try:
        chosen = [c for c in reader.connections if c.msgtype == JOINT_TRAJECTORY]
        for connection, _, raw in reader.messages(connections=chosen):
            message = reader.deserialize(raw, connection.msgtype)
            found.append(
                {
                    "topic": connection.topic,
                    "joint_names": list(message.joint_names),
                    "t_s": np.array(
                        [_stamp_ns(p.time_from_start) / 1e9 for p in message.points], float
                    ),
                    "positions": np.array([p.positions for p in message.points], float),
                    "velocities": np.array([p.velocities for p in message.points], float),
                }
            )
    finally:
        reader.close()
    return {"trajectories": found}
