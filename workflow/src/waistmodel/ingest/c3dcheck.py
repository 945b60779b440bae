"""The checks a C3D file passes before ezc3d reads it: :func:`c3d_header` and
:func:`check_c3d_parameters`.

ezc3d trusts every length, count and type it reads: a damaged header or parameter record can make
it allocate without bound, loop, or crash the process. So the header block is decoded and its
frame count checked against the file size, and every parameter record is walked, before ezc3d
sees the file. A damaged file is refused as corrupt; a valid file ezc3d cannot read (MIPS number
format, analog offsets or scales missing) as unsupported; a file without marker points as no
marker data. What is valid but unusual (a group written twice) is accepted and named in the
notes the walk returns.
"""

from __future__ import annotations

import math
import re
import struct
from pathlib import Path
from typing import Any

from waistmodel.errors import InputError
from waistmodel.ingest.capture import looks_like_text

__all__ = ["c3d_frame_count", "c3d_header", "check_c3d_parameters"]


def c3d_float(data: bytes, processor: int) -> float:
    """A 4-byte C3D float in the file's number format (84 Intel, 85 DEC, 86 MIPS)."""
    if processor == 86:  # MIPS: big-endian IEEE
        return struct.unpack(">f", data)[0]
    if processor == 85:  # DEC: word-swapped, exponent biased by 2 more than IEEE
        return struct.unpack("<f", data[2:4] + data[0:2])[0] / 4.0
    return struct.unpack("<f", data)[0]


def c3d_header(path: Path, size: int) -> dict[str, Any]:
    """Decode the C3D header block and check that its parameter section lies in the file.

    The header's frame count (last frame word - first frame word + 1) is returned as
    ``header_frames``; whether the data hold it is decided with the parameters
    (:func:`check_c3d_parameters`), as POINT:FRAMES, where it is set, overrides it.
    """
    with open(path, "rb") as handle:
        head = handle.read(512)
        if len(head) < 512 or head[1] != 0x50 or head[0] < 2:
            hint = "; it holds other binary data (another kind of file, or damaged)"
            if head.lstrip(b"\xef\xbb\xbf").startswith(b"PathFileType"):
                hint = "; it looks like a TRC file"
            elif looks_like_text(head):
                hint = "; it looks like a text file"
            raise InputError(
                f"{path}: not a C3D file: no C3D signature in its first 512 bytes{hint}; "
                "check the export or the file's extension"
            )
        handle.seek((head[0] - 1) * 512)
        param_head = handle.read(4)
    if len(param_head) < 4:
        raise InputError(f"{path}: truncated C3D file: its parameter section is missing")
    if param_head[3] == 86:
        raise InputError(
            f"{path}: unsupported C3D variant: MIPS (big-endian) number format; ezc3d, the C3D "
            "reader used here, reads Intel and DEC files only; save the file again in Intel "
            "format (e.g. with Mokka or the capture software) or export the markers as TRC or CSV"
        )
    processor = param_head[3] if param_head[3] in (84, 85) else 84
    endian = ">" if processor == 86 else "<"
    n_points, analog_per_frame, first, last = struct.unpack(endian + "HHHH", head[2:10])
    scale = c3d_float(head[12:16], processor)
    (data_start,) = struct.unpack(endian + "H", head[16:18])
    value_bytes = 4 if scale < 0 else 2
    frame_bytes = (4 * n_points + analog_per_frame) * value_bytes
    # as ezc3d: a first frame of 0 (some writers count from 0) makes the last 0-based as well
    header_frames = last - first + 1 if last >= first else 0
    data_offset = (max(data_start, 1) - 1) * 512
    available = max(size - data_offset, 0)
    param_start = (head[0] - 1) * 512
    if param_start + param_head[2] * 512 > size:
        raise InputError(
            f"{path}: truncated or corrupt C3D file: its parameter section ({param_head[2]} "
            f"blocks of 512 bytes from byte {param_start}) runs past the end of the file "
            f"({size} bytes); export the capture again"
        )
    return {
        "n_points": n_points,
        "analog_per_frame": analog_per_frame,
        "data_start": data_start,
        "header_frames": header_frames,
        "frame_bytes": frame_bytes,
        "available": available,
        "processor": processor,
        "param_start": param_start,
        "size": size,
        "rate_hz": c3d_float(head[20:24], processor),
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
# the groups ezc3d interprets while reading and those read here: two differing copies of one of
# their parameters (ezc3d keeps the last), or two of them under one id, would mislead it
_C3D_READ_GROUPS = frozenset({"POINT", "ANALOG", "FORCE_PLATFORM", "ROTATION", "SHADOW", "TRIAL"})
_UNSUPPORTED_HELP = (
    "save the file again with the capture software (or Mokka) or export the markers as TRC or CSV"
)


def _c3d_shown_name(name: str) -> str:
    """A parameter or group name as messages show it (a damaged one is not printed)."""
    return name if _C3D_READABLE_NAME.fullmatch(name) else "(unreadable name)"


def _walk_records(path: Path, header: dict[str, Any], size: int, refuse) -> tuple[dict, list]:
    """Walk the parameter records; return ({(group, name): (kind, dims, data)}, notes).

    Every record (name, offset to the next record, dimensions, data, description of at most 127
    characters) must lie inside the parameter section and end before the next record starts, and
    the records must move forward. A group record repeated under its id and name, and repeated
    parameters, are accepted as ezc3d reads them (the last copy wins) unless they would mislead
    it in a group it interprets (:data:`_C3D_READ_GROUPS`).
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
    repeated_groups: set[str] = set()
    parameters: dict[tuple[int, str], tuple[int, bytes, bytes]] = {}  # kind, dims, data
    repeats: dict[tuple[int, str], bool] = {}  # repeated parameter -> its copies differ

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
            other = groups.get(-record_id)
            if other == name:
                repeated_groups.add(name)  # the same group written again
            elif other is not None and {other, name} & _C3D_READ_GROUPS:
                raise refuse(f"groups {_c3d_shown_name(other)} and {shown} share one id", position)
            elif other is None and name in _C3D_READ_GROUPS and name in groups.values():
                raise refuse(f"group {shown} appears twice under different ids", position)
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
            value = (kind, bytes(dims), section[data_at:cursor])
            key = (record_id, name)
            if key in parameters:
                repeats[key] = repeats.get(key, False) or parameters[key] != value
            parameters[key] = value  # as ezc3d: the last copy wins
        described = cursor + 1 + (section[cursor] if cursor < end else 0)
        if cursor + 1 > following or section[cursor] > 127 or described > following:
            raise refuse(f"{shown} holds more bytes than the space up to the next record", position)
        if not offset:
            break
        position = following

    notes = []
    differing = {groups.get(g, "?"): name for (g, name), differ in repeats.items() if differ}
    for group, name in differing.items():
        if group in _C3D_READ_GROUPS:
            shown = f"{_c3d_shown_name(group)}:{_c3d_shown_name(name)}"
            raise refuse(f"parameter {shown} appears twice with different values")
    by_group: dict[str, list[str]] = {}
    for group_id, name in repeats:
        by_group.setdefault(groups.get(group_id, "?"), []).append(name)
    for group in sorted(repeated_groups | set(by_group)):
        names = by_group.get(group, [])
        what = "written twice" if group in repeated_groups else "with repeated parameters"
        notes.append(
            f"C3D parameter group {_c3d_shown_name(group)} {what} ({len(names)} parameter(s) "
            "repeated; the last copy is the one kept)"
        )
    found = {(groups.get(g, ""), name): value for (g, name), value in parameters.items()}
    return found, notes


def _analog_values(found: dict, name: str) -> int:
    """How many values ANALOG:<name> holds with its continuations <name>2, <name>3, ...
    (ezc3d joins them, as it does for more than 255 channels)."""
    total, suffix = 0, ""
    while ("ANALOG", name + suffix) in found:
        kind, dims, _ = found[("ANALOG", name + suffix)]
        if kind == -1:
            break
        total += math.prod(dims)
        suffix = str(int(suffix or 1) + 1)
    return total


class _Parameters:
    """The parameter records found by :func:`_walk_records`, read as numbers where they are."""

    def __init__(self, found: dict, processor: int) -> None:
        self.found = found
        self.processor = processor
        self.endian = ">" if processor == 86 else "<"

    def kind(self, group: str, name: str) -> int | None:
        record = self.found.get((group, name))
        return None if record is None else record[0]

    def number(self, group: str, name: str) -> float | None:
        """The first value of a numeric parameter (int16 read unsigned); None if absent."""
        kind, _, data = self.found.get((group, name), (0, b"", b""))
        if kind == -1 or not data:
            return None
        if kind == 1:
            return data[0]
        if kind == 2:
            return struct.unpack(self.endian + "H", data[:2])[0] if len(data) >= 2 else None
        return c3d_float(data[:4], self.processor) if len(data) >= 4 else None


def _refuse_without_points(path: Path, header: dict[str, Any], found: _Parameters) -> None:
    """A file without marker points (rotations or analog channels only) is no marker data."""
    if header["n_points"] or found.number("POINT", "USED"):
        return
    others = [
        f"{count:g} {what}"
        for count, what in (
            (found.number("ROTATION", "USED") or 0, "rotations"),
            (found.number("ANALOG", "USED") or 0, "analog channels"),
        )
        if count
    ]
    held = f", only {' and '.join(others)}" if others else ""
    raise InputError(
        f"{path}: no marker data: the C3D holds no marker points{held} (unsupported here: "
        "waistmodel reads marker trajectories); export the marker trajectories"
    )


def _check_kinds(found: _Parameters, refuse) -> None:
    """The parameters ezc3d interprets hold the kind of value it expects.

    POINT:USED and LABELS must be present (ezc3d would take a missing USED as no points);
    POINT:FRAMES and DATA_START may be missing, as ezc3d then uses the header block's.
    """
    missing = [n for n in ("USED", "LABELS") if ("POINT", n) not in found.found]
    if missing:
        raise refuse(f"the POINT group lacks {', '.join(missing)}")
    for table, scalar in ((_C3D_SCALARS, True), (_C3D_ARRAYS, False)):
        for group, names in table.items():
            for name in names:
                kind, dims, _ = found.found.get((group, name), (2, b"", b""))
                if kind == -1 or (scalar and 0 in dims):
                    raise refuse(f"{group}:{name} holds text or no value where numbers belong")
    for group, names in _C3D_TEXTS.items():
        for name in names:
            kind, dims, _ = found.found.get((group, name), (-1, b"\x01", b""))
            if kind != -1 or not dims:
                raise refuse(f"{group}:{name} is not a text parameter with dimensions")
    # rotations (an ezc3d extension): their count per frame drives a per-frame allocation
    ratio = found.number("ROTATION", "RATIO") or 0
    if not 0 <= ratio <= _C3D_MAX_ROTATION_RATIO:
        raise refuse(f"ROTATION:RATIO is {ratio:g}, not a count of rotations per frame")


def _check_header_agreement(
    path: Path, header: dict[str, Any], size: int, found: _Parameters, refuse
) -> None:
    """Point count, data start and analog layout agree with the header block's."""
    used = found.number("POINT", "USED")
    if used is not None and used != header["n_points"]:
        raise refuse(f"POINT:USED is {used:g} but the header block says {header['n_points']}")
    start = found.number("POINT", "DATA_START")  # 0: not set (ezc3d reads the header's)
    if start and start != header["data_start"]:
        raise refuse(
            f"POINT:DATA_START is {start:g} but the header block says {header['data_start']}"
        )
    analog_used = found.number("ANALOG", "USED") or 0
    per_frame = header["analog_per_frame"]
    if analog_used and (per_frame < analog_used or per_frame % analog_used):
        raise refuse(
            f"ANALOG:USED is {analog_used:g} but the header block holds {per_frame} analog "
            "samples per frame"
        )
    for name in ("SCALE", "OFFSET") if analog_used else ():  # one of each per analog channel
        held = _analog_values(found.found, name)
        shadow = held == 0 and any(group == "SHADOW" for group, _ in found.found)
        if held < analog_used and not shadow:  # (ezc3d fills them for Shadow files)
            raise InputError(
                f"{path}: unsupported C3D variant: ANALOG:{name} holds {held} value(s) for the "
                f"{analog_used:g} analog channels of ANALOG:USED, and ezc3d, the C3D reader "
                f"used here, needs one per channel; {_UNSUPPORTED_HELP}"
            )
    rotation_start = found.number("ROTATION", "DATA_START")
    if rotation_start is not None and (rotation_start - 1) * 512 > size:
        raise refuse(f"ROTATION:DATA_START {rotation_start:g} lies past the end of the file")


def _check_rates(header: dict[str, Any], found: _Parameters, refuse) -> None:
    """Analog samples and rotations come a whole (bounded) number of times per frame."""
    point_rate = found.number("POINT", "RATE")
    reference = header["rate_hz"] if point_rate is None else point_rate
    if point_rate is not None and not (math.isfinite(point_rate) and point_rate > 0):
        raise refuse(f"POINT:RATE is {point_rate:g}, not a frame rate")
    for group, most in (("ANALOG", _C3D_MAX_ANALOG_RATIO), ("ROTATION", _C3D_MAX_ROTATION_RATIO)):
        rate = found.number(group, "RATE")
        if rate is None or rate == 0:
            continue
        ratio = rate / reference if math.isfinite(reference) and reference > 0 else math.nan
        if not (math.isfinite(ratio) and 1 - 1e-6 <= ratio <= most):
            raise refuse(
                f"{group}:RATE {rate:g} Hz is not 1 to {most} times the frame rate {reference:g} Hz"
            )


def _trial_frames(found: _Parameters) -> int | None:
    """The frame count of TRIAL:ACTUAL_START_FIELD/ACTUAL_END_FIELD (two int16 words each, low
    word first: the extension for more than 65535 frames); None without both."""
    start, stop = (found.found.get(("TRIAL", f"ACTUAL_{end}_FIELD")) for end in ("START", "END"))
    if not (start and stop and start[0] == stop[0] == 2 and len(start[2]) >= 4 <= len(stop[2])):
        return None
    first, last = (struct.unpack(found.endian + "HH", field[2][:4]) for field in (start, stop))
    return (last[0] + 65536 * last[1]) - (first[0] + 65536 * first[1]) + 1


def _frames_present(header: dict[str, Any]) -> tuple[int, bool]:
    """How many whole frames the data section holds, and whether the file ends exactly with
    the last of them off a 512-byte block boundary: the shape of a writer that stopped there
    (NDI Optotrak), not of a copy cut short (which ends mid-frame or on a block boundary)."""
    frame_bytes = header["frame_bytes"]
    if not frame_bytes:
        return 0, False
    present, tail_bytes = divmod(header["available"], frame_bytes)
    return present, tail_bytes == 0 and header["size"] % 512 != 0


def c3d_frame_count(header: dict[str, Any], found: _Parameters) -> tuple[float, str]:
    """How many frames the file says it holds, and which of its words says so.

    As the C3D specification and ezc3d have it, POINT:FRAMES decides where it is set (not 0):
    the header block's last-frame word is a 16-bit copy that some writers leave stale (NDI
    Optotrak) or cap at 65535. POINT:FRAMES is an int16 read unsigned (up to 65535, as ezc3d
    reads it), or a float (truncated, as ezc3d does) for longer trials; 0 or missing leaves
    the header's count (Kistler files, as ezc3d). The header block's count is the last-frame
    word minus the first plus one (a first frame of 0: both 0-based, as ezc3d).
    """
    frames = found.number("POINT", "FRAMES")
    if frames is None or frames == 0:
        return header["header_frames"], "the header block"
    if not math.isfinite(frames):
        return frames, "POINT:FRAMES"  # refused by the caller
    return int(frames), "POINT:FRAMES"


def _refuse_capped_frames(
    path: Path, header: dict[str, Any], found: _Parameters, trial: int | None, present: int
) -> None:
    """More than 65535 frames behind an int16 POINT:FRAMES of 65535 (-1: ezc3d's own writing
    of longer trials, or Vicon's with TRIAL:ACTUAL_*_FIELD) are unsupported: ezc3d reads the
    first 65535 frames only, and a trial cut short is no result."""
    if found.kind("POINT", "FRAMES") != 2 or found.number("POINT", "FRAMES") != 65535:
        return
    padding_frames = 511 // header["frame_bytes"] if header["frame_bytes"] else 0
    held = max(trial or 0, present - padding_frames)
    if held > 65535:
        raise InputError(
            f"{path}: unsupported C3D variant: the file holds {held} frames but its 16-bit "
            "POINT:FRAMES says 65535, and ezc3d, the C3D reader used here, reads only the first "
            f"65535 of them; save it again with POINT:FRAMES as a float (or in parts), or "
            "export the markers as TRC or CSV"
        )


def _check_frames(
    path: Path, header: dict[str, Any], found: _Parameters, refuse, notes: list[str]
) -> int:
    """The frames the file claims (:func:`c3d_frame_count`, and TRIAL:ACTUAL_*_FIELD) fit in
    its data; returns the frame count to read.

    A claim beyond the data is a truncated file, unless the file ends exactly with a whole
    frame off a block boundary (:func:`_frames_present`): then, as ezc3d does, the frames
    present are read, with a note (NDI Optotrak files claim more frames than they hold).
    """
    frames, source = c3d_frame_count(header, found)
    claims = {source: frames}
    trial = _trial_frames(found)
    if trial is not None:
        claims.setdefault("TRIAL:ACTUAL_END_FIELD", trial)
    present, clean_end = _frames_present(header)
    for what, claimed in claims.items():
        if not (math.isfinite(claimed) and claimed >= 0):
            raise refuse(f"{what} holds {claimed:g}, not a frame count")
        if claimed <= present:
            continue
        if not (clean_end and present >= 1):
            raise InputError(
                f"{path}: truncated or corrupt C3D file: {what} claims {claimed:g} frames "
                f"({int(claimed) * header['frame_bytes']} bytes of data) but only "
                f"{header['available']} bytes follow the parameters; export the capture again"
            )
        if what == source:
            notes.append(
                f"C3D {what} claims {claimed:g} frames but the data hold {present} whole frames "
                "and end there: those are read, as ezc3d reads them"
            )
            frames = present
    _refuse_capped_frames(path, header, found, trial, present)
    if source != "the header block" and claims[source] != header["header_frames"]:
        notes.append(
            f"C3D header block says {header['header_frames']} frames, {source} "
            f"{claims[source]:g}: {source} decides (the C3D specification, and ezc3d)"
        )
    return int(frames)


def check_c3d_parameters(path: Path, header: dict[str, Any], size: int) -> list[str]:
    """Walk the C3D parameter records and refuse any that ezc3d could not read safely.

    ezc3d trusts every length, dimension and type it reads: a damaged record can make it
    allocate without bound, loop, or crash the process. So, before ezc3d sees the file, the
    records must be sound (see :func:`_walk_records`), the file must hold marker points, the
    parameters ezc3d interprets must hold the kind of value it expects, the point count and
    data start must agree with the header block's, and the frames the file claims
    (:func:`c3d_frame_count`, stored in ``header["frames"]``) must fit in its data. Returns
    notes on what was accepted though unusual (a group written twice).
    """
    param_start = header["param_start"]

    def refuse(problem: str, record: int | None = None) -> InputError:
        where = "" if record is None else f" (parameter record at byte {param_start + record})"
        return InputError(f"{path}: corrupt C3D file: {problem}{where}; export the capture again")

    records, notes = _walk_records(path, header, size, refuse)
    found = _Parameters(records, header["processor"])
    _refuse_without_points(path, header, found)
    _check_kinds(found, refuse)
    header["frames"] = _check_frames(path, header, found, refuse, notes)
    _check_header_agreement(path, header, size, found, refuse)
    _check_rates(header, found, refuse)
    return notes
