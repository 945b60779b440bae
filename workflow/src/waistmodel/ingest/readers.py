"""Reading marker files (C3D, TRC, CSV) into one :class:`Capture`, and finding the waist markers.

Every reader gives points in millimetres in the lab frame, shape (n_frames, n_markers, 3), with
NaN wherever a marker is missing (never 0). Missing means: a C3D residual below zero, an empty or
non-finite cell, the 9999999.0 placeholder of live streams, or all three coordinates exactly 0.

Accepted forms
--------------
C3D
    Read with ezc3d. Only real markers are kept: labels listed in POINT:ANGLES, FORCES, MOMENTS,
    POWERS, MODELED_MARKERS (and any group named by POINT:TYPE_GROUPS) are dropped. POINT:UNITS
    ("mm", "cm" or "m", padding ignored) is required. ``first_frame`` is the header's 1-based
    frame number. The header's frame count is checked against the file size before reading.
TRC
    Motion Analysis Cortex, OpenSim, Nokov and Pose2Sim layouts: line 1 ``PathFileType``, lines
    2-3 header keys and values (``DataRate`` and ``Units`` are required; NumFrames and
    NumMarkers are ignored), line 4 the marker names, line 5 ``X1 Y1 Z1 ...``, which locates the
    coordinate columns (so an extra timestamp column is fine). Tab-separated data (whitespace
    also accepted), CRLF, trailing tabs, a UTF-8 BOM or GB18030 text. Times are the Time column's
    first value plus frame steps of 1/DataRate (the printed Time column is rounded).
CSV
    One row per frame, separated by commas, semicolons (decimal commas then allowed) or tabs.
    Coordinates in columns ``<marker>_x/_y/_z`` or ``<marker>.X/.Y/.Z``, optionally with a unit
    suffix (``LASI_x_mm``, ``LASI_x_m``, ``LASI_x_cm``). Units: the suffix, or a first line
    ``# units: m``; both absent means millimetres. Time in a column ``time``, ``time_s``,
    ``Time`` or ``t`` (seconds); without one, rows are frames at the rate given by ``rate_hz``
    (numbered by a ``frame`` column when there is one).
"""

from __future__ import annotations

import csv
import io
import math
import re
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from waistmodel.errors import InputError
from waistmodel.ingest.labels import find_leg_roles, find_waist_roles, shown_labels, strip_prefixes

__all__ = [
    "ACCEPTED_EXTENSIONS",
    "Capture",
    "find_leg_markers",
    "find_waist_markers",
    "inspect_file",
    "read_capture",
]

ACCEPTED_EXTENSIONS: tuple[str, ...] = (".c3d", ".trc", ".csv")

# unit names as files write them -> millimetres per unit
_UNIT_TO_MM = {
    "mm": 1.0,
    "millimeter": 1.0,
    "millimeters": 1.0,
    "millimetre": 1.0,
    "millimetres": 1.0,
    "cm": 10.0,
    "m": 1000.0,
    "meter": 1000.0,
    "meters": 1000.0,
    "metre": 1000.0,
    "metres": 1000.0,
}
_SENTINEL = 9999999.0  # Nokov's live stream marks a lost marker with this value
_RATE_TOLERANCE = 0.005  # a given rate may differ from the file's by 0.5 %
_C3D_DROP_GROUPS = ("ANGLES", "FORCES", "MOMENTS", "POWERS", "MODELED_MARKERS")


@dataclass(frozen=True, eq=False)
class Capture:
    """One marker capture, whatever its file format.

    Attributes
    ----------
    path : Path
        The file read.
    format : str
        ``"c3d"``, ``"trc"`` or ``"csv"``.
    rate_hz : float
        Frame rate.
    units : str
        The file's length unit as it states it (padding removed); ``points_mm`` is in mm always.
    labels : tuple of str
        Real markers only (no angles, forces or modelled markers), subject prefix removed.
    prefix : str or None
        The subject prefix removed from the labels (``"Sub07"`` of ``"Sub07:LASI"``).
    first_frame : int
        1-based frame number of the first row.
    time_s : ndarray, shape (n_frames,)
        Time of each frame in seconds, from 0 unless the file says otherwise.
    points_mm : ndarray, shape (n_frames, n_markers, 3)
        Lab-frame coordinates in mm, NaN where missing.
    """

    path: Path
    format: str
    rate_hz: float
    units: str
    labels: tuple[str, ...]
    prefix: str | None
    first_frame: int
    time_s: np.ndarray
    points_mm: np.ndarray

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.points_mm.shape[0])

    @property
    def duration_s(self) -> float:
        """Time from the first to the last frame."""
        return float(self.time_s[-1] - self.time_s[0]) if self.n_frames else 0.0

    def marker(self, label: str) -> np.ndarray:
        """Coordinates of one marker, shape (n_frames, 3) (a view, not a copy)."""
        try:
            index = self.labels.index(label)
        except ValueError:
            raise InputError(
                f"{self.path}: no marker {label!r}; its labels are: {shown_labels(self.labels)}"
            ) from None
        return self.points_mm[:, index, :]


# --------------------------------------------------------------------------- common helpers


def _check_rate_argument(rate_hz: float | None) -> float | None:
    if rate_hz is None:
        return None
    try:
        value = float(rate_hz)
    except (TypeError, ValueError):
        value = math.nan
    if not math.isfinite(value) or value <= 0:
        raise InputError(f"rate_hz must be a positive frame rate in Hz (e.g. 100), got {rate_hz!r}")
    return value


def _reconcile_rate(path: Path, file_rate: float | None, given: float | None, what: str) -> float:
    """The frame rate to use: the file's, checked against a given one; else the given one."""
    if file_rate is not None and math.isfinite(file_rate) and file_rate > 0:
        if given is not None and abs(given - file_rate) > _RATE_TOLERANCE * file_rate:
            raise InputError(
                f"{path}: the file's rate is {file_rate:g} Hz ({what}) but {given:g} Hz was "
                "given; drop the given rate (--rate or the sheet's rate_hz) or fix the file"
            )
        return float(file_rate)
    if given is not None:
        return given
    raise InputError(
        f"{path}: no frame rate ({what} missing or not positive); give it with --rate HZ "
        "or the sheet's rate_hz"
    )


def _unit_scale(path: Path, units: str | None, where: str) -> float:
    if units is None or not units.strip():
        raise InputError(
            f"{path}: length units missing ({where}); state them in the file (mm, cm or m)"
        )
    scale = _UNIT_TO_MM.get(units.strip().lower())
    if scale is None:
        raise InputError(
            f"{path}: unknown length units {units.strip()!r} ({where}); use mm, cm or m"
        )
    return scale


def _finish_points(points: np.ndarray, scale: float, extra_missing: np.ndarray | None) -> None:
    """In place: scale to mm and set every missing marker sample (all 3 coordinates) to NaN."""
    magnitude = np.abs(points)
    # NaN and inf fail "< sentinel" too, so one comparison finds all three kinds of placeholder
    missing = ~(magnitude < _SENTINEL).all(axis=2)
    missing |= (magnitude == 0.0).all(axis=2)
    if extra_missing is not None:
        missing |= extra_missing
    if scale != 1.0:
        points *= scale
    points[missing] = np.nan


def _decode_text(path: Path, raw: bytes, kind: str) -> tuple[str, str]:
    """(text, encoding): UTF-8 (with or without BOM), else GB18030."""
    if b"\x00" in raw[:4096]:
        hint = "; it looks like a C3D file" if len(raw) > 1 and raw[1] == 0x50 else ""
        raise InputError(
            f"{path}: not a {kind} file: it holds binary data{hint}; check the file's extension"
        )
    if raw.startswith(b"\xef\xbb\xbf"):
        return raw[3:].decode("utf-8", errors="replace"), "utf-8-sig"
    try:
        return raw.decode("utf-8"), "utf-8"
    except UnicodeDecodeError:
        pass
    try:
        return raw.decode("gb18030"), "gb18030"
    except UnicodeDecodeError:
        raise InputError(
            f"{path}: not a {kind} file: its text is neither UTF-8 nor GB18030"
        ) from None


# --------------------------------------------------------------------------- C3D


def _c3d_float(data: bytes, processor: int) -> float:
    if processor == 86:  # MIPS: big-endian IEEE
        return struct.unpack(">f", data)[0]
    if processor == 85:  # DEC: word-swapped, exponent biased by 2 more than IEEE
        return struct.unpack("<f", data[2:4] + data[0:2])[0] / 4.0
    return struct.unpack("<f", data)[0]


def _c3d_header(path: Path, size: int) -> dict[str, Any]:
    """Decode the C3D header block and check the frames it claims fit in the file."""
    with open(path, "rb") as handle:
        head = handle.read(512)
        if len(head) < 512 or head[1] != 0x50 or head[0] < 2:
            hint = ""
            if head.lstrip(b"\xef\xbb\xbf").startswith(b"PathFileType"):
                hint = "; it looks like a TRC file"
            elif b"\x00" not in head:
                hint = "; it looks like a text file"
            raise InputError(
                f"{path}: not a C3D file: no C3D signature in its first 512 bytes{hint}; "
                "check the export or the file's extension"
            )
        handle.seek((head[0] - 1) * 512)
        param_head = handle.read(4)
    if len(param_head) < 4:
        raise InputError(f"{path}: truncated C3D file: its parameter section is missing")
    processor = param_head[3] if param_head[3] in (84, 85, 86) else 84
    endian = ">" if processor == 86 else "<"
    n_points, analog_per_frame, first, last = struct.unpack(endian + "HHHH", head[2:10])
    scale = _c3d_float(head[12:16], processor)
    (data_start,) = struct.unpack(endian + "H", head[16:18])
    value_bytes = 4 if scale < 0 else 2
    frame_bytes = (4 * n_points + analog_per_frame) * value_bytes
    header_frames = last - first + 1 if last >= first else 0
    data_offset = (max(data_start, 1) - 1) * 512
    available = max(size - data_offset, 0)
    if frame_bytes and header_frames * frame_bytes > available + 511:
        raise InputError(
            f"{path}: truncated or corrupt C3D file: its header claims {header_frames} frames "
            f"({header_frames * frame_bytes} bytes of data) but only {available} bytes follow "
            "the parameters; export the capture again"
        )
    return {
        "n_points": n_points,
        "analog_per_frame": analog_per_frame,
        "data_start": data_start,
        "header_frames": header_frames,
        "frame_bytes": frame_bytes,
        "available": available,
        "processor": processor,
        "param_start": (head[0] - 1) * 512,
        "rate_hz": _c3d_float(head[20:24], processor),
    }


_C3D_TYPE_BYTES = {-1: 1, 1: 1, 2: 2, 4: 4}  # parameter types: char, byte, int16, float
# parameters ezc3d itself interprets while reading, by the kind of value it expects: a damaged
# type or shape here crashes it (numbers: byte, int16 or float, scalars holding a value; text:
# char with dimensions)
_C3D_SCALARS = {
    "POINT": ("USED", "SCALE", "RATE", "DATA_START", "FRAMES"),
    "ANALOG": ("USED", "GEN_SCALE", "RATE"),
    "FORCE_PLATFORM": ("USED",),
    "ROTATION": ("USED", "DATA_START", "RATE", "RATIO"),
}
_C3D_ARRAYS = {
    "ANALOG": ("SCALE", "OFFSET", "BITS"),
    "FORCE_PLATFORM": ("TYPE", "ZERO", "CORNERS", "ORIGIN", "CHANNEL", "CAL_MATRIX"),
}
_C3D_TEXTS = {
    "POINT": ("LABELS", "DESCRIPTIONS", "UNITS"),
    "ANALOG": ("LABELS", "DESCRIPTIONS", "UNITS", "FORMAT"),
    "ROTATION": ("LABELS", "DESCRIPTIONS"),
}
_C3D_MAX_ROTATION_RATIO = 100  # ezc3d's time grows steeply with it (255 takes tens of seconds)
_C3D_READABLE_NAME = re.compile(r"[A-Z0-9_\-]{1,40}")  # names shown in messages as they are
_C3D_MAX_ANALOG_RATIO = 10_000  # analog samples per frame (real captures: 1 to ~100)


def _c3d_shown_name(name: str) -> str:
    """A parameter or group name as messages show it (a damaged one is not printed)."""
    return name if _C3D_READABLE_NAME.fullmatch(name) else "(unreadable name)"


def _c3d_check_parameters(path: Path, header: dict[str, Any], size: int) -> None:
    """Walk the C3D parameter records and refuse any that ezc3d could not read safely.

    ezc3d trusts every length, dimension and type it reads: a damaged record can make it
    allocate without bound, loop, or crash the process. So, before ezc3d sees the file: every
    record (name, offset to the next record, dimensions, data, description of at most 127
    characters) must lie inside the parameter section and end before the next record starts;
    the records must move forward; no group id or parameter may appear twice; the parameters
    ezc3d interprets must hold the kind of value it expects; and the point count and data start
    must agree with the header block's.
    """
    param_start = header["param_start"]
    with open(path, "rb") as handle:
        handle.seek(param_start)
        section = handle.read(4 + 255 * 512)
    n_blocks = section[2]
    end = min(n_blocks * 512, len(section), size - param_start)
    endian = ">" if section[3] == 86 else "<"
    position = 4
    groups: dict[int, str] = {}
    parameters: dict[tuple[int, str], tuple[int, bytes, bytes]] = {}  # kind, dims, data

    def refuse(problem: str, record: int | None = None) -> InputError:
        where = "" if record is None else f" (parameter record at byte {param_start + record})"
        return InputError(f"{path}: corrupt C3D file: {problem}{where}; export the capture again")

    while position + 2 <= end:
        name_length, record_id = struct.unpack("bb", section[position : position + 2])
        name_length = abs(name_length)  # negative: a locked record
        if name_length == 0 or record_id == 0:
            break  # the end of the parameter records
        offset_at = position + 2 + name_length
        if offset_at + 2 > end:
            raise refuse("a name runs past the parameter section", position)
        name = section[position + 2 : offset_at].decode("latin-1").strip().upper()
        shown = _c3d_shown_name(name)
        (offset,) = struct.unpack(endian + "H", section[offset_at : offset_at + 2])
        following = offset_at + offset if offset else end
        if (offset and following <= offset_at + 2) or following > end:
            raise refuse(f"{shown} points to its successor outside the section", position)
        cursor = offset_at + 2
        if record_id < 0:
            if -record_id in groups:
                other = _c3d_shown_name(groups[-record_id])
                raise refuse(f"groups {other} and {shown} share one id", position)
            groups[-record_id] = name
        else:  # a parameter: type, dimensions, data
            if cursor + 2 > following:
                raise refuse(f"parameter {shown} is cut short", position)
            kind = struct.unpack("b", section[cursor : cursor + 1])[0]
            n_dims = section[cursor + 1]
            # (ezc3d crashes on a text parameter without dimensions, a legal single character)
            if kind not in _C3D_TYPE_BYTES or n_dims > 7 or (kind == -1 and n_dims == 0):
                raise refuse(f"parameter {shown} has type {kind} and {n_dims} dimensions", position)
            dims = section[cursor + 2 : cursor + 2 + n_dims]
            data_at = cursor + 2 + n_dims
            cursor = data_at + _C3D_TYPE_BYTES[kind] * math.prod(dims)
            if (record_id, name) in parameters:
                raise refuse(f"parameter {shown} appears twice in one group", position)
            parameters[(record_id, name)] = (kind, bytes(dims), section[data_at:cursor])
        described = cursor + 1 + (section[cursor] if cursor < end else 0)
        if cursor + 1 > following or section[cursor] > 127 or described > following:
            raise refuse(f"{shown} holds more bytes than the space up to the next record", position)
        if not offset:
            break
        position = following

    found = {(groups.get(g, ""), name): value for (g, name), value in parameters.items()}
    missing = [n for n in ("USED", "FRAMES", "DATA_START", "LABELS") if ("POINT", n) not in found]
    if missing:
        raise refuse(f"the POINT group lacks {', '.join(missing)}")
    for table, scalar in ((_C3D_SCALARS, True), (_C3D_ARRAYS, False)):
        for group, names in table.items():
            for name in names:
                kind, dims, _ = found.get((group, name), (2, b"", b""))
                if kind == -1 or (scalar and 0 in dims):
                    raise refuse(f"{group}:{name} holds text or no value where numbers belong")
    for group, names in _C3D_TEXTS.items():
        for name in names:
            kind, dims, _ = found.get((group, name), (-1, b"\x01", b""))
            if kind != -1 or not dims:
                raise refuse(f"{group}:{name} is not a text parameter with dimensions")
    # rotations (an ezc3d extension): their count per frame drives a per-frame allocation
    kind, _, data = found.get(("ROTATION", "RATIO"), (2, b"", b"\x00\x00"))
    code = {1: "B", 2: "h", 4: "f"}[kind]  # text was refused above
    ratio = struct.unpack(endian + code, data[: struct.calcsize(code)])[0]
    if not 0 <= ratio <= _C3D_MAX_ROTATION_RATIO:
        raise refuse(f"ROTATION:RATIO is {ratio:g}, not a count of rotations per frame")

    def number(group: str, name: str) -> float | None:
        kind, _, data = found.get((group, name), (0, b"", b""))
        if kind == 1:
            return data[0]
        if kind == 2:
            return struct.unpack(endian + "H", data[:2])[0]
        return _c3d_float(data[:4], header["processor"]) if kind == 4 else None

    for name, key in (("USED", "n_points"), ("DATA_START", "data_start")):
        value = number("POINT", name)
        if value is not None and value != header[key]:
            raise refuse(f"POINT:{name} is {value:g} but the header block says {header[key]}")
    analog_used = number("ANALOG", "USED") or 0
    per_frame = header["analog_per_frame"]
    if analog_used and (per_frame < analog_used or per_frame % analog_used):
        raise refuse(
            f"ANALOG:USED is {analog_used:g} but the header block holds {per_frame} analog "
            "samples per frame"
        )
    for name in ("SCALE", "OFFSET") if analog_used else ():  # one of each per analog channel
        _, dims, _ = found.get(("ANALOG", name), (2, b"\x00", b""))
        if math.prod(dims) < analog_used:
            raise refuse(f"ANALOG:{name} holds fewer values than the {analog_used:g} channels")
    rotation_start = number("ROTATION", "DATA_START")
    if rotation_start is not None and (rotation_start - 1) * 512 > size:
        raise refuse(f"ROTATION:DATA_START {rotation_start:g} lies past the end of the file")
    # rates: analog samples and rotations come a whole (bounded) number of times per frame
    point_rate = number("POINT", "RATE")
    reference = header["rate_hz"] if point_rate is None else point_rate
    if point_rate is not None and not (math.isfinite(point_rate) and point_rate > 0):
        raise refuse(f"POINT:RATE is {point_rate:g}, not a frame rate")
    for group, most in (("ANALOG", _C3D_MAX_ANALOG_RATIO), ("ROTATION", _C3D_MAX_ROTATION_RATIO)):
        rate = number(group, "RATE")
        if rate is None or rate == 0:
            continue
        ratio = rate / reference if math.isfinite(reference) and reference > 0 else math.nan
        if not (math.isfinite(ratio) and 1 - 1e-6 <= ratio <= most):
            raise refuse(
                f"{group}:RATE {rate:g} Hz is not 1 to {most} times the frame rate {reference:g} Hz"
            )
    # every frame count the file states must fit in its size (ezc3d allocates by them)
    claims = {"POINT:FRAMES": number("POINT", "FRAMES") or 0}
    start, stop = (
        found.get(("TRIAL", "ACTUAL_START_FIELD")),
        found.get(("TRIAL", "ACTUAL_END_FIELD")),
    )
    if start and stop and start[0] == stop[0] == 2 and len(start[2]) >= 4 and len(stop[2]) >= 4:
        first, last = (struct.unpack(endian + "HH", field[2][:4]) for field in (start, stop))
        claims["TRIAL:ACTUAL_END_FIELD"] = (
            (last[0] + 65536 * last[1]) - (first[0] + 65536 * first[1]) + 1
        )
    for what, frames in claims.items():
        needed = frames * header["frame_bytes"]
        if not (math.isfinite(frames) and frames >= 0) or needed > header["available"] + 511:
            raise refuse(
                f"{what} claims {frames:g} frames but only {header['available']} bytes of data "
                "follow the parameters"
            )


def _c3d_strings(parameters: Any, group: str, name: str) -> list[str] | None:
    """A CHAR parameter of a C3D as a list of strings, padding (spaces, NULs) removed."""
    import ezc3d

    if not (group.isascii() and name.isascii()) or not parameters.isGroup(group):
        return None  # C3D names are ASCII; a damaged one is no parameter ezc3d can look up
    found = parameters.group(group)
    if not found.isParameter(name):
        return None
    parameter = found.parameter(name)
    if parameter.type() != ezc3d.ezc3d.CHAR:
        return None
    return [str(value).strip(" \x00\t") for value in parameter.valuesAsString()]


def _c3d_float_parameter(parameters: Any, group: str, name: str) -> float | None:
    import ezc3d

    if not parameters.isGroup(group) or not parameters.group(group).isParameter(name):
        return None
    parameter = parameters.group(group).parameter(name)
    if parameter.type() == ezc3d.ezc3d.FLOAT:
        values = parameter.valuesAsDouble()
    elif parameter.type() in (ezc3d.ezc3d.INT, ezc3d.ezc3d.BYTE):
        values = parameter.valuesAsInt()
    else:
        return None
    return float(values[0]) if len(values) else None


def _read_c3d(path: Path, rate_hz: float | None, size: int) -> Capture:
    import ezc3d

    header = _c3d_header(path, size)
    _c3d_check_parameters(path, header, size)
    try:
        c3d = ezc3d.ezc3d.c3d(str(path))
    except Exception as exc:  # ezc3d raises OSError/RuntimeError/IndexError on bad files
        raise InputError(
            f"{path}: not a readable C3D file ({exc}); it may be truncated or corrupt"
        ) from None
    points = c3d.get_points()  # (4, n_points, n_frames)
    n_points, n_frames = int(points.shape[1]), int(points.shape[2])
    if n_points == 0 or n_frames == 0:
        raise InputError(
            f"{path}: no marker data: the C3D holds {n_points} points over {n_frames} frames "
            "(an analog- or IMU-only capture?); export the marker trajectories"
        )
    if (
        n_frames < header["header_frames"]
        or n_frames * header["frame_bytes"] > header["available"] + 511
    ):
        raise InputError(
            f"{path}: truncated C3D file: its header claims {header['header_frames']} frames "
            f"but the data hold {n_frames}; export the capture again"
        )
    parameters = c3d.parameters()
    labels: list[str] = []
    for suffix in ("", *(str(i) for i in range(2, 100))):
        chunk = _c3d_strings(parameters, "POINT", f"LABELS{suffix}")
        if chunk is None:
            break
        labels.extend(chunk)
    labels = labels[:n_points] + [""] * (n_points - len(labels))
    labels = [label or f"*{i + 1}" for i, label in enumerate(labels)]

    drop: set[str] = set()
    type_groups = _c3d_strings(parameters, "POINT", "TYPE_GROUPS") or []
    for group in {*_C3D_DROP_GROUPS, *type_groups[0::2]}:
        drop.update(name for name in (_c3d_strings(parameters, "POINT", group) or []) if name)
    drop_bare = {name for name in drop if ":" not in name}
    keep = [
        i
        for i, label in enumerate(labels)
        if label not in drop and label.rpartition(":")[2].strip() not in drop_bare
    ]
    if not keep:
        raise InputError(
            f"{path}: no marker data: all {n_points} points are angles, forces, moments, powers "
            "or modelled markers; export the marker trajectories"
        )
    units = (_c3d_strings(parameters, "POINT", "UNITS") or [""])[0]
    scale = _unit_scale(path, units, "POINT:UNITS")

    file_rate = c3d.header().frameRate()
    if not (math.isfinite(file_rate) and file_rate > 0):
        file_rate = _c3d_float_parameter(parameters, "POINT", "RATE")
    rate = _reconcile_rate(path, file_rate, rate_hz, "C3D header frame rate")

    residuals = c3d.get_point_residuals()[0]  # (n_points, n_frames)
    if len(keep) == n_points:
        xyz = np.ascontiguousarray(points[:3].transpose(2, 1, 0))
        invalid = (residuals < 0).T
    else:
        xyz = points[:3].transpose(2, 1, 0)[:, keep, :]  # fancy indexing: one copy
        if not xyz.flags.c_contiguous:
            xyz = np.ascontiguousarray(xyz)
        invalid = (residuals[keep] < 0).T
    _finish_points(xyz, scale, invalid)
    kept_labels, prefix = strip_prefixes([labels[i] for i in keep])
    return Capture(
        path=path,
        format="c3d",
        rate_hz=rate,
        units=units,
        labels=kept_labels,
        prefix=prefix,
        first_frame=int(c3d.header().firstFrame()) + 1,
        time_s=np.arange(n_frames, dtype=np.float64) / rate,
        points_mm=xyz,
    )


# --------------------------------------------------------------------------- TRC

_COORDINATE = re.compile(r"^([XYZ])(\d+)$", re.IGNORECASE)


def _split_cells(line: str) -> list[str]:
    return line.split("\t") if "\t" in line else line.split()


def _line_table(buffer: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per line of a byte buffer: (start, end, number of tab characters); CR/LF excluded."""
    newlines = np.flatnonzero(buffer == 10)
    ends = newlines
    if buffer.size and buffer[-1] != 10:
        ends = np.append(newlines, buffer.size)
    starts = np.concatenate(([0], newlines + 1))[: ends.size]
    tabs = np.flatnonzero(buffer == 9)
    tab_counts = np.bincount(np.searchsorted(ends, tabs), minlength=ends.size)[: ends.size]
    return starts, ends, tab_counts


def _first_bad_cell(path: Path, lines: Sequence[str], first_line_no: int, columns: Sequence[int]):
    """Raise the InputError naming the first data cell that is not a number."""
    for offset, line in enumerate(lines):
        cells = _split_cells(line.rstrip("\r\n"))
        for column in columns:
            cell = cells[column].strip() if column < len(cells) else ""
            if cell:
                try:
                    float(cell)
                except ValueError:
                    raise InputError(
                        f"{path}: row {first_line_no + offset}, column {column + 1}: {cell!r} "
                        "is not a number; fix or re-export the file"
                    ) from None
    raise InputError(f"{path}: data rows could not be read as numbers; re-export the file")


def _read_trc(path: Path, rate_hz: float | None) -> Capture:
    raw = path.read_bytes()
    if raw.count(b"\r") != raw.count(b"\r\n"):  # lone CR line ends (old Mac, mixed edits)
        raw = raw.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    cut = 0
    for _ in range(8):  # the header lines (and a blank one), cut at a line end
        found = raw.find(b"\n", cut)
        cut = len(raw) if found < 0 else found + 1
    text_head, encoding = _decode_text(path, raw[:cut], "TRC")
    if encoding == "utf-8-sig":
        raw = raw[3:]
        encoding = "utf-8"
    if not text_head.strip():
        raise InputError(f"{path}: empty file (only blank space); export the capture again")
    header_lines: list[str] = []
    position = 0
    while len(header_lines) < 5:
        end = raw.find(b"\n", position)
        if end < 0:
            end = len(raw)
        line = raw[position:end].decode(encoding, errors="replace")
        line = line.rstrip("\r")
        position = end + 1
        if len(header_lines) >= 3 and not line.strip():
            if position >= len(raw):
                break
            continue  # a blank line inside the header
        header_lines.append(line)
        if position >= len(raw):
            break
    if not header_lines[0].lstrip().lower().startswith("pathfiletype"):
        looks = "; it looks like a CSV file" if "," in header_lines[0] else ""
        raise InputError(
            f"{path}: not a TRC file: line 1 does not start with 'PathFileType'{looks}; "
            "check the export or the file's extension"
        )
    if len(header_lines) < 5:
        raise InputError(
            f"{path}: TRC header incomplete: expected 5 header lines (PathFileType, keys, "
            f"values, marker names, X1 Y1 Z1 ...), found {len(header_lines)}"
        )
    keys = [cell.strip() for cell in _split_cells(header_lines[1])]
    values = [cell.strip() for cell in _split_cells(header_lines[2])]
    meta = {key.lower(): value for key, value in zip(keys, values, strict=False) if key}
    try:
        file_rate = float(meta["datarate"]) if "datarate" in meta else None
    except ValueError:
        file_rate = None
    rate = _reconcile_rate(path, file_rate, rate_hz, "DataRate on header line 3")
    units = meta.get("units", "")
    scale = _unit_scale(path, units, "Units on header line 3")

    name_cells = header_lines[3].split("\t")
    coordinate_cells = [cell.strip() for cell in header_lines[4].split("\t")]
    x_columns = []
    for index, cell in enumerate(coordinate_cells):
        match = _COORDINATE.match(cell)
        if match and match.group(1).upper() == "X":
            following = [c.upper() for c in coordinate_cells[index + 1 : index + 3]]
            number = match.group(2)
            if following != [f"Y{number}", f"Z{number}"]:
                raise InputError(
                    f"{path}: header line 5: {cell} is not followed by Y{number} Z{number}; "
                    "fix the coordinate names"
                )
            x_columns.append(index)
    if not x_columns:
        raise InputError(
            f"{path}: no marker data: header line 5 names no X1 Y1 Z1 coordinate columns"
        )
    aligned = [name_cells[i].strip() if i < len(name_cells) else "" for i in x_columns]
    if all(aligned):
        names = aligned
    else:
        listed = [cell.strip() for cell in name_cells[x_columns[0] :] if cell.strip()]
        if len(listed) != len(x_columns):
            raise InputError(
                f"{path}: header line 4 names {len(listed)} markers but line 5 has "
                f"{len(x_columns)} X/Y/Z column groups; fix the header"
            )
        names = listed
    lowered = [cell.strip().lower() for cell in name_cells[: x_columns[0]]]
    frame_column = next((i for i, c in enumerate(lowered) if c.startswith("frame")), None)
    time_column = next((i for i, c in enumerate(lowered) if c == "time"), None)

    buffer = np.frombuffer(raw, dtype=np.uint8, offset=min(position, len(raw)))
    starts, ends, tab_counts = _line_table(buffer)
    content = np.isin(buffer, (9, 10, 13, 32), invert=True)  # not tab, LF, CR or space
    cumulative = np.concatenate(([0], np.cumsum(content, dtype=np.int64)))
    data_lines = np.flatnonzero((cumulative[ends] - cumulative[starts]) > 0)
    if data_lines.size == 0:
        raise InputError(f"{path}: no marker data: the TRC has a header but no data rows")
    # line numbers in the file of each data row (1-based)
    line_numbers = raw[:position].count(b"\n") + 1 + data_lines
    needed = x_columns[-1] + 3
    tab_separated = bool(tab_counts[data_lines[0]])
    if tab_separated:
        cells = tab_counts[data_lines] + 1
    else:  # whitespace-separated: count the runs of non-blank characters
        token_starts = content & ~np.concatenate(([False], content[:-1]))
        tokens = np.concatenate(([0], np.cumsum(token_starts, dtype=np.int64)))
        cells = (tokens[ends] - tokens[starts])[data_lines]
    short = np.flatnonzero(cells < needed)
    if short.size:
        row = int(short[0])
        raise InputError(
            f"{path}: row {int(line_numbers[row])} has {int(cells[row])} cells but the header "
            f"names {needed} ({len(names)} markers); the file is cut short or damaged"
        )
    usecols = sorted(
        {c for c in (frame_column, time_column) if c is not None}
        | {x + k for x in x_columns for k in range(3)}
    )
    handle = io.BytesIO(raw)
    handle.seek(position)
    try:
        frame = pd.read_csv(
            handle,
            sep="\t" if tab_separated else r"\s+",
            header=None,
            names=range(max(int(cells.max()), usecols[-1] + 1)),
            usecols=usecols,
            dtype=np.float64,
            engine="c",
            skip_blank_lines=True,
            encoding="latin-1",  # data rows are numbers; any byte decodes
        )
    except (ValueError, pd.errors.ParserError):
        text_lines = [
            raw[position + int(starts[i]) : position + int(ends[i])].decode("latin-1")
            for i in data_lines
        ]
        _first_bad_cell(path, text_lines, int(line_numbers[0]), usecols)
    table = frame.to_numpy(dtype=np.float64)
    position_of = {column: i for i, column in enumerate(usecols)}
    coordinate_positions = [position_of[x + k] for x in x_columns for k in range(3)]
    n_frames = table.shape[0]
    points = np.ascontiguousarray(table[:, coordinate_positions]).reshape(n_frames, len(names), 3)
    _finish_points(points, scale, None)

    frames = table[:, position_of[frame_column]] if frame_column is not None else None
    times = table[:, position_of[time_column]] if time_column is not None else None
    start_s = float(times[0]) if times is not None and math.isfinite(times[0]) else 0.0
    steps = np.arange(n_frames, dtype=np.float64)
    first_frame = 1
    if frames is not None and np.isfinite(frames).all():
        first_frame = round(float(frames[0]))
        if n_frames < 2 or (np.diff(frames) > 0).all():
            steps = frames - frames[0]
    labels, prefix = strip_prefixes(names)
    return Capture(
        path=path,
        format="trc",
        rate_hz=rate,
        units=units,
        labels=labels,
        prefix=prefix,
        first_frame=first_frame,
        time_s=start_s + steps / rate,
        points_mm=points,
    )


# --------------------------------------------------------------------------- CSV

_CSV_COORDINATE = re.compile(
    r"^(?P<marker>.+?)[._ ](?P<axis>[xyz])(?:[_ ]?[\[(]?(?P<unit>mm|cm|m)[\])]?)?$",
    re.IGNORECASE,
)
_CSV_UNITS_LINE = re.compile(r"^#\s*units?\s*[:=]\s*(?P<unit>\S+)", re.IGNORECASE)
_CSV_TIME = ("time", "time_s", "t")
_CSV_FRAME = ("frame", "frame#", "frames", "frame_number")


def _rate_from_times(time_s: np.ndarray) -> float | None:
    """Frame rate of increasing times: from their span when the steps are even (robust to the
    rounding of printed times), else from the median step; snapped to 0.001 Hz within 1 ppm."""
    if time_s.size < 2:
        return None
    steps = np.diff(time_s)
    median = float(np.median(steps))
    even = bool(np.all(np.abs(steps - median) <= 0.01 * median))
    rate = (time_s.size - 1) / float(time_s[-1] - time_s[0]) if even else 1.0 / median
    snapped = round(rate, 3)
    return snapped if abs(rate - snapped) <= 1e-6 * rate else rate


def _read_csv(path: Path, rate_hz: float | None) -> Capture:
    raw = path.read_bytes()
    text, _ = _decode_text(path, raw, "CSV")
    lines = text.splitlines()
    stated_units = None
    skip = 0
    while skip < len(lines) and (not lines[skip].strip() or lines[skip].lstrip().startswith("#")):
        match = _CSV_UNITS_LINE.match(lines[skip].strip())
        if match:
            stated_units = match.group("unit")
        skip += 1
    if skip >= len(lines):
        raise InputError(f"{path}: empty file (no header row); export the capture again")
    header = lines[skip]
    if header.lstrip().lower().startswith("pathfiletype"):
        raise InputError(
            f"{path}: not a CSV file: it looks like a TRC file (line 1 'PathFileType'); "
            "rename it to .trc"
        )
    separator = max((",", ";", "\t"), key=header.count)
    if header.count(separator) == 0:
        raise InputError(
            f"{path}: no marker data: the header row has one column; separate columns with "
            "commas, semicolons or tabs"
        )
    # the header row as a CSV reader reads it (quoted names may hold quotes or separators)
    columns = [cell.strip() for cell in next(csv.reader([header], delimiter=separator))]
    repeated = sorted({c for c in columns if c and columns.count(c) > 1})
    if repeated:
        raise InputError(
            f"{path}: column(s) {', '.join(repr(c) for c in repeated)} appear more than once in "
            "the header row; keep one of each"
        )
    for number, line in enumerate(lines[skip + 1 :], start=skip + 2):
        if line.count(separator) + 1 < len(columns) and line.strip():
            raise InputError(
                f"{path}: row {number} has {line.count(separator) + 1} cells but the header "
                f"names {len(columns)}; the file is cut short or damaged"
            )
    first_data = next((line for line in lines[skip + 1 :] if line.strip()), "")
    decimal = "," if separator != "," and re.search(r"\d,\d", first_data) else "."

    markers: dict[str, dict[str, str]] = {}
    units_seen: set[str | None] = set()
    for column in columns:
        match = _CSV_COORDINATE.match(column)
        if match:
            axes = markers.setdefault(match.group("marker"), {})
            axes[match.group("axis").lower()] = column
            units_seen.add(match.group("unit").lower() if match.group("unit") else None)
    if not markers:
        raise InputError(
            f"{path}: no marker data: no columns named <marker>_x/_y/_z or <marker>.X/.Y/.Z "
            f"among {', '.join(columns)}"
        )
    incomplete = {name: sorted(axes) for name, axes in markers.items() if len(axes) != 3}
    if incomplete:
        name, axes = next(iter(incomplete.items()))
        raise InputError(
            f"{path}: marker {name!r} has columns for {', '.join(axes)} only; every marker "
            "needs x, y and z"
        )
    suffix_units = units_seen - {None}
    if len(suffix_units) > 1 or (suffix_units and None in units_seen):
        found = ", ".join(sorted(unit or "none" for unit in units_seen))
        raise InputError(
            f"{path}: coordinate columns mix units ({found}); give every coordinate column "
            "the same unit suffix"
        )
    if suffix_units and stated_units and stated_units.lower() not in suffix_units:
        raise InputError(
            f"{path}: '# units: {stated_units}' contradicts the column suffix "
            f"_{next(iter(suffix_units))}; make them agree"
        )
    units = next(iter(suffix_units)) if suffix_units else (stated_units or "mm")
    scale = _unit_scale(path, units, "'# units:' line or column suffix")

    try:
        table = pd.read_csv(
            io.StringIO(text),
            sep=separator,
            skiprows=skip,
            header=0,
            decimal=decimal,
            engine="c",
            skip_blank_lines=True,
            skipinitialspace=True,
        )
    except (ValueError, pd.errors.ParserError) as exc:
        raise InputError(
            f"{path}: not a readable CSV table ({exc}); check the separators"
        ) from None
    if len(table.columns) != len(columns):
        raise InputError(
            f"{path}: the header row names {len(columns)} columns but the rows hold "
            f"{len(table.columns)}; check the separators"
        )
    table.columns = columns  # by position: the names exactly as the header row gives them
    if len(table) == 0:
        raise InputError(f"{path}: no marker data: the CSV has a header but no data rows")
    lower = {c.lower(): c for c in table.columns}
    time_name = next((lower[n] for n in _CSV_TIME if n in lower), None)
    frame_name = next((lower[n] for n in _CSV_FRAME if n in lower), None)
    ordered = [markers[name][axis] for name in markers for axis in "xyz"]
    needed = ordered + [c for c in (time_name, frame_name) if c is not None]
    for column in needed:
        if not pd.api.types.is_numeric_dtype(table[column]):
            converted = pd.to_numeric(table[column], errors="coerce")
            bad = (
                converted.isna()
                & table[column].notna()
                & (table[column].astype(str).str.strip() != "")
            )
            if bad.any():
                row = int(np.flatnonzero(bad.to_numpy())[0])
                raise InputError(
                    f"{path}: row {skip + 2 + row}, column {column!r}: "
                    f"{table[column].iloc[row]!r} is not a number; fix or re-export the file"
                )
            table[column] = converted
    n_frames = len(table)
    points = np.ascontiguousarray(table[ordered].to_numpy(dtype=np.float64)).reshape(
        n_frames, len(markers), 3
    )
    _finish_points(points, scale, None)

    first_frame = 1
    frames = table[frame_name].to_numpy(dtype=np.float64) if frame_name else None
    if frames is not None and np.isfinite(frames).all():
        first_frame = round(float(frames[0]))
    if time_name is not None:
        time_s = table[time_name].to_numpy(dtype=np.float64)
        if not np.isfinite(time_s).all():
            row = int(np.flatnonzero(~np.isfinite(time_s))[0])
            raise InputError(f"{path}: row {skip + 2 + row}: the time cell is empty or not finite")
        steps = np.diff(time_s)
        if steps.size and not (steps > 0).all():
            row = int(np.flatnonzero(steps <= 0)[0]) + 1
            raise InputError(
                f"{path}: row {skip + 2 + row}: time does not increase; sort or fix the rows"
            )
        file_rate = _rate_from_times(time_s)
        rate = _reconcile_rate(path, file_rate, rate_hz, f"from its {time_name!r} column")
    else:
        if rate_hz is None:
            raise InputError(
                f"{path}: no time column ({', '.join(_CSV_TIME)}) and no frame rate; add a time "
                "column in seconds or give the rate (--rate HZ or the sheet's rate_hz)"
            )
        rate = rate_hz
        if frames is not None and np.isfinite(frames).all() and (np.diff(frames) > 0).all():
            time_s = (frames - frames[0]) / rate
        else:
            time_s = np.arange(n_frames, dtype=np.float64) / rate
    labels, prefix = strip_prefixes(list(markers))
    return Capture(
        path=path,
        format="csv",
        rate_hz=float(rate),
        units=units,
        labels=labels,
        prefix=prefix,
        first_frame=first_frame,
        time_s=np.ascontiguousarray(time_s, dtype=np.float64),
        points_mm=points,
    )


# --------------------------------------------------------------------------- public API


def read_capture(path: str | Path, *, rate_hz: float | None = None) -> Capture:
    """Read a C3D, TRC or CSV marker file (chosen by extension) into a :class:`Capture`.

    Parameters
    ----------
    path
        The marker file: ``.c3d``, ``.trc`` or ``.csv`` (any letter case).
    rate_hz
        Frame rate for a CSV without a time column. For a file that states its rate, a given
        rate must agree with it (within 0.5 %).

    Raises
    ------
    InputError
        For any bad input: missing, empty, truncated or corrupt file, wrong format for the
        extension, unknown extension, missing or unknown units, no marker data, a CSV without
        time or rate. The message is one line naming the file.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "trial.csv"
    >>> _ = f.write_text("time,LASI_x,LASI_y,LASI_z\\n0,1,2,3\\n0.01,1,2,\\n")
    >>> capture = read_capture(f)
    >>> capture.rate_hz, capture.labels, capture.points_mm[1, 0].tolist()
    (100.0, ('LASI',), [nan, nan, nan])
    """
    rate_hz = _check_rate_argument(rate_hz)
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: file not found; check the path")
    if not path.is_file():
        raise InputError(f"{path}: not a file; give a marker file (.c3d, .trc or .csv)")
    extension = path.suffix.lower()
    if extension not in ACCEPTED_EXTENSIONS:
        raise InputError(
            f"{path}: unknown extension {path.suffix or '(none)'!r}; accepted: "
            f"{', '.join(ACCEPTED_EXTENSIONS)}"
        )
    size = path.stat().st_size
    if size == 0:
        raise InputError(f"{path}: empty file (0 bytes); export the capture again")
    if extension == ".c3d":
        return _read_c3d(path, rate_hz, size)
    if extension == ".trc":
        return _read_trc(path, rate_hz)
    return _read_csv(path, rate_hz)


def _labels_and_source(capture_or_labels: Capture | Sequence[str]) -> tuple[list[str], str]:
    if isinstance(capture_or_labels, Capture):
        return list(capture_or_labels.labels), str(capture_or_labels.path)
    if isinstance(capture_or_labels, str) or not isinstance(capture_or_labels, Sequence):
        raise InputError(
            "capture_or_labels must be a Capture or a sequence of marker labels, got "
            f"{type(capture_or_labels).__name__}"
        )
    return [str(label) for label in capture_or_labels], "markers"


def find_waist_markers(
    capture_or_labels: Capture | Sequence[str],
    mapping: Mapping[str, str] | None = None,
    *,
    source: str | None = None,
) -> dict[str, str]:
    """The labels of the four waist markers, {role: label}.

    Roles are ``front, back, left, right`` (the paper's cross layout) or ``front_left,
    front_right, back_left, back_right`` (LASI, RASI, LPSI, RPSI of the standard gait set).
    An explicit ``mapping`` wins over name aliases; see :func:`waistmodel.ingest.labels.find_waist_roles`.

    Parameters
    ----------
    capture_or_labels
        A :class:`Capture` or its labels.
    mapping
        Explicit {role: label}, e.g. from ``--markers`` or the cohort sheet.
    source
        File name for messages (default: the capture's path).

    Examples
    --------
    >>> find_waist_markers(["L_IAS", "R_IAS", "L_IPS", "R_IPS", "*36"])
    {'front_left': 'L_IAS', 'front_right': 'R_IAS', 'back_left': 'L_IPS', 'back_right': 'R_IPS'}
    >>> roles = {"front": "A", "back": "B", "left": "C", "right": "D"}
    >>> find_waist_markers(["A", "B", "C", "D"], roles) == roles
    True
    """
    labels, default_source = _labels_and_source(capture_or_labels)
    if mapping is not None and not isinstance(mapping, Mapping):
        raise InputError(f"mapping must be a dict of role -> label, got {type(mapping).__name__}")
    return find_waist_roles(labels, mapping, source=source or default_source)


def find_leg_markers(labels: Capture | Sequence[str]) -> dict[str, str]:
    """Hip, knee and ankle markers found by alias: {role: label} for the roles present.

    >>> find_leg_markers(["LGTR", "RGTR", "LKNE", "RKNE", "LANK", "RANK"])["right_ankle"]
    'RANK'
    """
    names, _ = _labels_and_source(labels)
    return find_leg_roles(names)


def _missing_fraction(capture: Capture, label: str) -> float:
    if capture.n_frames == 0:
        return 1.0
    return float(np.isnan(capture.marker(label)[:, 0]).mean())


def inspect_file(
    path: str | Path,
    mapping: Mapping[str, str] | None = None,
    rate_hz: float | None = None,
) -> dict:
    """Describe a marker file: format, rate, frames, units, labels and the waist markers found.

    Returns the ``inspect`` JSON contract (``format``, ``rate_hz``, ``n_frames``, ``units``,
    ``labels``, ``waist_markers``) plus ``path``, ``prefix``, ``first_frame``, ``duration_s``,
    ``waist_layout``, ``waist_note``, ``leg_markers``, ``missing_fraction`` (per waist role) and
    a human-readable ``text``. Finding no waist markers is reported (``waist_markers`` null,
    ``waist_note`` says why), not raised; a wrong explicit mapping is an InputError.
    """
    capture = read_capture(path, rate_hz=rate_hz)
    note = None
    try:
        waist = find_waist_markers(capture, mapping)
    except InputError as exc:
        if mapping:
            raise
        waist, note = None, str(exc)
    legs = find_leg_markers(capture)
    layout = None
    missing = None
    if waist is not None:
        layout = "cross" if "front" in waist else "corners"
        missing = {role: _missing_fraction(capture, label) for role, label in waist.items()}
    result: dict[str, Any] = {
        "path": str(capture.path),
        "format": capture.format,
        "rate_hz": capture.rate_hz,
        "n_frames": capture.n_frames,
        "units": capture.units,
        "labels": list(capture.labels),
        "waist_markers": waist,
        "waist_layout": layout,
        "waist_note": note,
        "prefix": capture.prefix,
        "first_frame": capture.first_frame,
        "duration_s": capture.duration_s,
        "leg_markers": legs,
        "missing_fraction": missing,
    }
    lines = [
        f"file:          {capture.path}",
        f"format:        {capture.format.upper()}, {capture.rate_hz:g} Hz, {capture.n_frames} "
        f"frames ({capture.duration_s:.2f} s) from frame {capture.first_frame}, "
        f"units {capture.units}",
        f"markers ({len(capture.labels)}): {', '.join(capture.labels)}",
    ]
    if capture.prefix:
        lines.append(f"subject prefix: {capture.prefix} (removed from the labels)")
    if waist is not None and missing is not None:
        lines.append(
            f"waist markers ({layout}): "
            + ", ".join(
                f"{role}={label} ({100 * missing[role]:.1f}% missing)"
                for role, label in waist.items()
            )
        )
    else:
        lines.append(f"waist markers: none found. {note}")
    lines.append(
        "leg markers:   "
        + (", ".join(f"{role}={label}" for role, label in legs.items()) or "none found")
    )
    result["text"] = "\n".join(lines)
    return result
