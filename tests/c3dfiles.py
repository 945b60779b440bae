"""C3D files made for the tests: written by ezc3d, then their parameter records read and edited at
the byte level where ezc3d cannot write a quirk of another lab's software."""

from __future__ import annotations

import dataclasses
import math
import struct
from pathlib import Path

import ezc3d
import numpy as np


def points_of(n_frames: int, n_markers: int, seed: int = 7) -> np.ndarray:
    """Distinct coordinates (mm) with 5 decimals, none 0: exact in text and in float32 to 1e-3."""
    rng = np.random.default_rng(seed)
    return np.round(rng.uniform(100.0, 900.0, (n_frames, n_markers, 3)), 5)


# --------------------------------------------------------------------------- C3D records


def write_c3d(path: Path, labels, points: np.ndarray, rate_hz: float = 100.0, extra=None) -> Path:
    """An Intel C3D written by ezc3d: points (n, m, 3) in mm; ``extra``: {(group, name): values}."""
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [rate_hz]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = list(labels)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    for (group, name), values in (extra or {}).items():
        c3d.add_parameter(group, name, values)
    data = np.ones((4, points.shape[1], points.shape[0]))
    data[:3] = points.transpose(2, 1, 0)
    c3d["data"]["points"] = data
    c3d.write(str(path))
    return path


@dataclasses.dataclass
class Record:
    """One record of a C3D parameter section: a group (``group_id`` < 0) or a parameter."""

    name_length: int  # negative: locked
    group_id: int
    name: str
    body: bytes  # everything after the offset word: type, dimensions, data, description


def c3d_records(blob: bytes) -> list[Record]:
    """The parameter records of an Intel C3D, in file order."""
    position = (blob[0] - 1) * 512 + 4
    records = []
    while True:
        name_length, group_id = struct.unpack("bb", blob[position : position + 2])
        if name_length == 0:
            return records
        at = position + 2 + abs(name_length)
        (offset,) = struct.unpack("<H", blob[at : at + 2])
        name = blob[position + 2 : at].decode("ascii")
        end = at + offset
        if not offset:  # the last record: its body ends with its description
            end = at + 2
            if group_id > 0:
                kind, n_dims = struct.unpack("bB", blob[end : end + 2])
                end += 2 + n_dims + abs(kind) * math.prod(blob[end + 2 : end + 2 + n_dims])
            end += 1 + blob[end]
        records.append(Record(name_length, group_id, name, blob[at + 2 : end]))
        if not offset:
            return records
        position = end


def parameter_body(kind: int, dims: tuple[int, ...], data: bytes) -> bytes:
    """The body of a parameter record (no description)."""
    return struct.pack("bB", kind, len(dims)) + bytes(dims) + data + b"\x00"


def c3d_with_records(blob: bytes, records: list[Record]) -> bytes:
    """``blob`` with its parameter section replaced by ``records``, the data moved after them
    (header word 9, POINT:DATA_START and ROTATION:DATA_START follow)."""
    start_block = blob[0]
    size = 4 + sum(2 + abs(r.name_length) + 2 + len(r.body) for r in records) + 2
    blocks = -(-size // 512)
    (old_start,) = struct.unpack("<H", blob[16:18])
    shift = start_block + blocks - old_start
    groups = {-r.group_id: r.name for r in records if r.group_id < 0}
    section = bytearray([1, 0x50, blocks, 84])
    for index, record in enumerate(records):
        body = bytearray(record.body)
        if record.name == "DATA_START" and groups.get(record.group_id) in ("POINT", "ROTATION"):
            at = 2 + body[1]
            (value,) = struct.unpack("<H", body[at : at + 2])
            body[at : at + 2] = struct.pack("<H", value + shift)
        last = index == len(records) - 1
        section += struct.pack("bb", record.name_length, record.group_id) + record.name.encode()
        section += struct.pack("<H", 0 if last else len(body) + 2) + body
    section += bytes(blocks * 512 - len(section))
    head = bytearray(blob[: (start_block - 1) * 512])
    head[16:18] = struct.pack("<H", old_start + shift)
    return bytes(head) + bytes(section) + blob[(old_start - 1) * 512 :]


def group_id(records: list[Record], name: str) -> int:
    return next(-r.group_id for r in records if r.group_id < 0 and r.name == name)
