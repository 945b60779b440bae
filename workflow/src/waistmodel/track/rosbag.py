"""ROS 2 bags, read and written with the ``rosbags`` library: a controller's
``sensor_msgs/msg/JointState`` log (:func:`read_joint_states`, :func:`write_joint_states`) and a
schedule as one ``trajectory_msgs/msg/JointTrajectory`` (:func:`write_trajectory`,
:func:`read_trajectory`), what a ``ros2_control`` joint trajectory controller replays.

Messages are (de)serialised with the ROS 2 Humble type definitions that ``rosbags`` ships (the
bag's own definitions are used when it carries them). Bags are written in the MCAP storage format.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from waistmodel.errors import InputError

__all__ = ["read_joint_states", "read_trajectory", "write_joint_states", "write_trajectory"]

JOINT_STATE = "sensor_msgs/msg/JointState"
JOINT_TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"

MAX_METADATA_BYTES = 16 * 2**20
"""A bag's ``metadata.yaml`` larger than this (16 MiB) is refused unread."""

MAX_DECOMPRESSION_RATIO = 1000.0
"""A file-compressed bag (``compression_mode: file``) may inflate to at most this many times its
size (JointState logs compress about 5 to 50 times) ..."""

MAX_DECOMPRESSED_BYTES = 2 * 2**30
"""... and to at most 2 GiB in all (about four hours of a 1 kHz JointState log); beyond either, it
is refused before anything is decompressed to disk."""

MAX_MESSAGE_BYTES = 16 * 2**20
"""A message-compressed bag (``compression_mode: message``) whose JointState message would
inflate beyond this (16 MiB; one is well under a KiB) is refused before ``rosbags`` inflates it."""

_BAG_SUFFIXES = (".mcap", ".db3")


def _typestore():

    return get_typestore(Stores.ROS2_HUMBLE)


def _refuse(path: Path, problem: str):
    return InputError(
        f"{path}: not a readable ROS 2 bag ({problem}); give the bag's folder (metadata.yaml "
        "beside its .mcap or .db3 file)"
    )


def _regular(path: Path, what: Path) -> int:
    """The size of ``what``, refusing anything but a regular file (a FIFO is never opened)."""
    try:
        info = what.stat()
    except OSError as exc:
        raise _refuse(path, f"{what.name}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(info.st_mode):
        raise _refuse(path, f"{what.name} is not a regular file")
    return info.st_size


def _metadata(path: Path) -> dict:
    """The bag folder's ``metadata.yaml`` as data (a safe load), checked to be a regular file of
    a sane size."""
    import yaml

    file = path / "metadata.yaml"
    if not file.exists():
        raise _refuse(path, "no metadata.yaml in the folder")
    if _regular(path, file) > MAX_METADATA_BYTES:
        raise _refuse(path, f"metadata.yaml is larger than {MAX_METADATA_BYTES // 2**20} MiB")
    try:
        data = yaml.safe_load(file.read_bytes())
    except (yaml.YAMLError, ValueError, RecursionError) as exc:
        detail = " ".join(str(exc).split())[:200]
        raise _refuse(path, f"metadata.yaml is not YAML: {detail}") from None
    info = data.get("rosbag2_bagfile_information") if isinstance(data, dict) else None
    if not isinstance(info, dict):
        raise _refuse(path, "metadata.yaml has no rosbag2_bagfile_information")
    return info


def _check_inflation(path: Path, file: Path, size: int) -> None:
    """Refuse a zstd-compressed storage file that would inflate beyond the bounds
    (:data:`MAX_DECOMPRESSION_RATIO`, :data:`MAX_DECOMPRESSED_BYTES`), counting its bytes as it is
    decompressed in memory, a MiB at a time; nothing is written."""
    from rosbags.rosbag2.reader import zstd

    bound = min(MAX_DECOMPRESSED_BYTES, max(MAX_DECOMPRESSION_RATIO * size, 2**20))
    total = 0
    try:
        with file.open("rb") as raw, zstd.open(raw, "rb") as inflated:
            while total <= bound and (chunk := inflated.read(2**20)):
                total += len(chunk)
    except (OSError, EOFError, ValueError, zstd.ZstdError) as exc:
        raise _refuse(path, f"{file.name} is not zstd data: {exc}") from None
    if total > bound:
        raise InputError(
            f"{path}: {file.name} inflates beyond {bound / 2**20:.0f} MiB from "
            f"{size / 2**10:.0f} KiB (a bag may inflate {MAX_DECOMPRESSION_RATIO:g} times, to "
            f"{MAX_DECOMPRESSED_BYTES // 2**30} GiB at most): a damaged or hostile bag; refused "
            "before anything was decompressed to disk"
        )


def _check_message_inflation(path: Path, file: Path, storage_id: str) -> None:
    """Refuse a message-compressed storage file whose JointState messages would inflate beyond
    :data:`MAX_MESSAGE_BYTES` each: each is decompressed in memory up to that bound first."""
    from rosbags.rosbag2.reader import zstd
    from rosbags.rosbag2.storage_mcap import McapReader
    from rosbags.rosbag2.storage_sqlite3 import Sqlite3Reader

    plugin = {"mcap": McapReader, "sqlite3": Sqlite3Reader}.get(storage_id)
    if plugin is None:  # rosbags refuses the storage plugin itself
        return
    largest = 0
    try:
        storage = plugin(file)
        storage.open()
        try:
            states = [c for c in storage.connections if c.msgtype == JOINT_STATE]
            for _, _, data in storage.messages(states) if states else ():
                inflated = zstd.ZstdDecompressor().decompress(data, MAX_MESSAGE_BYTES + 1)
                largest = max(largest, len(inflated))
                if largest > MAX_MESSAGE_BYTES:
                    break
        finally:
            storage.close()
    except MemoryError:
        raise
    except Exception as exc:  # rosbags parses untrusted bytes: whatever it raises, the bag is bad
        raise _refuse(path, f"{type(exc).__name__}: {' '.join(str(exc).split())[:200]}") from None
    if largest > MAX_MESSAGE_BYTES:
        raise InputError(
            f"{path}: a {JOINT_STATE} message of {file.name} inflates beyond "
            f"{MAX_MESSAGE_BYTES // 2**20} MiB: a damaged or hostile bag; refused before it was "
            "decompressed"
        )


def _check_bag(path: Path) -> None:
    """Before ``rosbags`` opens anything: the bag is a folder or a storage file; the folder's
    metadata and every storage file it lists are regular files; a compressed bag stays within
    the inflation bounds (the whole file, or each JointState message)."""
    try:
        mode = path.stat().st_mode
    except OSError as exc:
        raise _refuse(path, exc.strerror or str(exc)) from None
    if not stat.S_ISDIR(mode):
        if not stat.S_ISREG(mode) or path.suffix.lower() not in _BAG_SUFFIXES:
            raise _refuse(path, "not a folder, an .mcap or a .db3 file")
        return
    info = _metadata(path)
    files = info.get("relative_file_paths")
    if not isinstance(files, list) or not files:
        raise _refuse(path, "metadata.yaml lists no storage files (relative_file_paths)")
    mode = str(info.get("compression_mode") or "").lower()
    for name in files:
        file = path / Path(str(name)).name
        if not file.exists():
            raise _refuse(path, f"its storage file {file.name} is missing")
        size = _regular(path, file)
        if mode == "file":
            _check_inflation(path, file, size)
        elif mode == "message":
            _check_message_inflation(path, file, str(info.get("storage_identifier")))


def _open_reader(path: Path):
    """An opened ``AnyReader`` of the bag at ``path`` (its folder or its storage file), after
    :func:`_check_bag`."""

    _check_bag(path)
    try:
        reader = AnyReader([path], default_typestore=_typestore())
        reader.open()
    except MemoryError:
        raise
    except Exception as exc:  # rosbags parses untrusted bytes: whatever it raises, the bag is bad
        raise _refuse(path, f"{type(exc).__name__}: {' '.join(str(exc).split())[:200]}") from None
    return reader


def _stamp_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _two_sources(path: Path, topic: str, why: str) -> InputError:
    return InputError(
        f"{path}: two sources for the joints on {topic} ({why}); a run is judged on one "
        "controller's log: record the controller's JointState alone"
    )


def _connections(path: Path, reader, topic: str) -> list:
    """The JointState connection on ``topic`` (or on the bag's only JointState topic), refusing
    a bag where that topic has two connections or was recorded from two publishers."""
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
    if len(chosen) > 1:
        raise _two_sources(path, chosen[0].topic, f"{len(chosen)} connections")
    publishers = len(getattr(chosen[0].ext, "offered_qos_profiles", None) or [])
    if publishers > 1:
        raise _two_sources(path, chosen[0].topic, f"recorded from {publishers} publishers")
    return chosen


def _positions(path: Path, topic: str, message, joint_names: list[str]) -> list[float] | bool:
    """The four joints' positions in one message; False for a message naming none of them (not
    theirs), True for one naming them without positions (a missing sample). Refuses a message
    naming a joint twice, naming only some of the four (another source of them) or whose
    positions do not match its names."""
    names = [str(name) for name in message.name]
    ours = [name for name in names if name in joint_names]
    if not ours:
        return False
    if len(set(names)) != len(names):
        raise _two_sources(path, topic, "a message names a joint twice")
    if len(ours) != len(joint_names):
        raise _two_sources(path, topic, f"a message names only {', '.join(ours)}")
    position = np.asarray(message.position, dtype=float)
    if position.size == 0:
        return True
    if position.size != len(names):
        raise InputError(
            f"{path}: a {JOINT_STATE} message has {position.size} positions for {len(names)} "
            "names; the bag is damaged"
        )
    return [float(position[names.index(name)]) for name in joint_names]


def _messages(path: Path, joint_names: list[str], topic: str) -> tuple[list, list, int, set]:
    """Times (ns), positions and the count of messages without a usable sample, and the joint
    names seen, of the bag's JointState messages."""
    reader = _open_reader(path)
    times, rows, absent, names_seen = [], [], 0, set()
    try:
        chosen = _connections(path, reader, topic)
        for connection, received_ns, raw in reader.messages(connections=chosen):
            message = reader.deserialize(raw, connection.msgtype)
            names_seen.update(str(name) for name in message.name)
            row = _positions(path, connection.topic, message, joint_names)
            if isinstance(row, bool):
                absent += row
                continue
            stamp = _stamp_ns(message.header.stamp)
            times.append(stamp if stamp > 0 else int(received_ns))
            rows.append(row)
    except (InputError, MemoryError):
        raise
    except Exception as exc:  # rosbags parses untrusted bytes: whatever it raises, the bag is bad
        detail = f"{type(exc).__name__}: {' '.join(str(exc).split())[:200]}"
        raise InputError(
            f"{path}: a {JOINT_STATE} message cannot be read ({detail}); the bag is damaged"
        ) from None
    finally:
        try:
            reader.close()
        except Exception:  # closing a damaged bag may fail again: it is refused already
            pass
    return times, rows, absent, names_seen


def read_joint_states(
    path: str | os.PathLike, joint_names: list[str], topic: str
) -> tuple[np.ndarray, np.ndarray, int]:
    """The positions (n, 4) of ``joint_names`` and their times (s, from the first sample) in the
    bag's JointState messages on ``topic`` (or on its only JointState topic), and how many
    messages gave no sample (no positions, or a non-finite one).

    A message's time is its header stamp, or its receive time where the stamp is zero; messages
    are put in time order; a message repeated (same time, same positions) counts once. Refused:
    two sources of the joints (two connections or publishers on the topic, a joint named twice
    in a message, messages naming only some of the four, two messages at one time with
    different positions) and a damaged bag, in one line.
    """
    path = Path(path)
    times, rows, absent, names_seen = _messages(path, joint_names, topic)
    if len(rows) < 2:
        raise InputError(
            f"{path}: fewer than two {JOINT_STATE} messages name the joints "
            f"{', '.join(joint_names)} (names found: {', '.join(sorted(names_seen)) or 'none'}); "
            "set track.joint_names to the robot's joints, or this is another robot's bag"
        )
    ns = np.asarray(times, dtype=np.int64)
    order = np.argsort(ns, kind="stable")
    ns, drum = ns[order], np.asarray(rows, dtype=float)[order]
    repeated = np.flatnonzero(np.diff(ns) == 0)
    differ = ~np.all((drum[repeated] == drum[repeated + 1]), axis=1)
    if differ.any():
        at = int(repeated[np.argmax(differ)])
        raise _two_sources(
            path, topic, f"two messages at {(ns[at] - ns[0]) / 1e9:.6f} s with different positions"
        )
    keep = np.concatenate([[True], np.diff(ns) > 0])
    ns, drum = ns[keep], drum[keep]
    finite = np.all(np.isfinite(drum), axis=1)
    absent += int((~finite).sum())
    ns, drum = ns[finite], drum[finite]
    if len(ns) < 2:
        raise InputError(f"{path}: fewer than two JointState messages with finite positions")
    return (ns - ns[0]) / 1e9, drum, absent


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
