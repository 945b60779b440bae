"""The C3D reader, :func:`read_c3d`: header block, a safety walk of the parameter section, ezc3d.

C3D files are read with ezc3d (imported only when a C3D is read). Only real markers are kept:
labels listed in POINT:ANGLES, FORCES, MOMENTS, POWERS, MODELED_MARKERS (and any group named by
POINT:TYPE_GROUPS) are dropped. POINT:UNITS ("mm", "cm" or "m", padding ignored) is required.
``first_frame`` is the header's 1-based frame number. The header's frame count is checked against
the file size, and every parameter record ezc3d would trust is checked, before ezc3d reads the
file: a damaged C3D is refused with an InputError rather than crashing or exhausting the process.
"""

from __future__ import annotations

import math
import re
import struct
from pathlib import Path
from typing import Any

import numpy as np

from waistmodel.errors import InputError
from waistmodel.ingest.capture import Capture, finish_points, reconcile_rate, unit_scale
from waistmodel.ingest.labels import strip_prefixes

__all__ = ["read_c3d"]

_C3D_DROP_GROUPS = ("ANGLES", "FORCES", "MOMENTS", "POWERS", "MODELED_MARKERS")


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


def read_c3d(path: Path, rate_hz: float | None, size: int) -> Capture:
    """Read a C3D file into a :class:`~waistmodel.ingest.capture.Capture` (markers only).

    Parameters
    ----------
    path
        The C3D file.
    rate_hz
        A given frame rate (already checked, see
        :func:`~waistmodel.ingest.capture.check_rate_argument`); it must agree with the
        header's frame rate within 0.5 %, and is used when the file states none.
    size
        The file's size in bytes (its frame counts are checked against it).

    Raises
    ------
    InputError
        For any bad input; the message is one line naming the file.

    Notes
    -----
    :func:`waistmodel.ingest.readers.read_capture` calls this after checking the path (it exists,
    is a file, is not empty) and the rate; use that unless the checks are done.
    """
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
    scale = unit_scale(path, units, "POINT:UNITS")

    file_rate = c3d.header().frameRate()
    if not (math.isfinite(file_rate) and file_rate > 0):
        file_rate = _c3d_float_parameter(parameters, "POINT", "RATE")
    rate = reconcile_rate(path, file_rate, rate_hz, "C3D header frame rate")

    residuals = c3d.get_point_residuals()[0]  # (n_points, n_frames)
    if len(keep) == n_points:
        xyz = np.ascontiguousarray(points[:3].transpose(2, 1, 0))
        invalid = (residuals < 0).T
    else:
        xyz = points[:3].transpose(2, 1, 0)[:, keep, :]  # fancy indexing: one copy
        if not xyz.flags.c_contiguous:
            xyz = np.ascontiguousarray(xyz)
        invalid = (residuals[keep] < 0).T
    finish_points(xyz, scale, invalid)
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
