"""The C3D reader, :func:`read_c3d`: header block, a safety walk of the parameter section, ezc3d.

C3D files are read with ezc3d (imported only when a C3D is read). Only real markers are kept:
labels listed in POINT:ANGLES, FORCES, MOMENTS, POWERS, MODELED_MARKERS (and any group named by
POINT:TYPE_GROUPS) are dropped. POINT:UNITS ("mm", "cm" or "m", padding ignored) is required.
``first_frame`` is the header's 1-based frame number. The frame count is POINT:FRAMES where it
is set (the C3D specification and ezc3d: the header's 16-bit last-frame word may be stale or
capped), the header's otherwise; it is checked against the file size, and every parameter
record ezc3d would trust is checked, before ezc3d reads the file
(:mod:`waistmodel.ingest.c3dcheck`): a damaged C3D is refused with an InputError rather than
crashing or exhausting the process, and a valid one ezc3d cannot read is refused as unsupported.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from waistmodel.errors import InputError
from waistmodel.ingest.c3dcheck import c3d_header, check_c3d_parameters
from waistmodel.ingest.capture import Capture, finish_points, reconcile_rate, unit_scale
from waistmodel.labels import strip_prefixes

__all__ = ["read_c3d"]

_C3D_DROP_GROUPS = ("ANGLES", "FORCES", "MOMENTS", "POWERS", "MODELED_MARKERS")
# what ezc3d says of a file it does not support (a variant it lacks, or a parameter stored in
# another number type than it expects: ANALOG:OFFSET as floats, POINT:RATE as integers), and
# its request to report it (not passed on)
_UNSUPPORTED = re.compile(
    r"not (yet )?(supported|implemented)|parameter is not an? (INT|FLOAT)\b", re.IGNORECASE
)
_REPORT_REQUEST = re.compile(r"[,;.]?\s*(please )?(open|report)\b.*$", re.IGNORECASE)


def _ezc3d_refusal(path: Path, exc: Exception) -> InputError:
    """The one-line message for a file ezc3d could not read (its own reporting requests cut)."""
    said = " ".join(str(exc).split())
    said = _REPORT_REQUEST.sub("", said).strip() or type(exc).__name__
    if _UNSUPPORTED.search(said):
        return InputError(
            f"{path}: unsupported C3D variant (ezc3d, the C3D reader used here: {said}); save "
            "the file again with the capture software (or Mokka) or export the markers as TRC "
            "or CSV"
        )
    return InputError(f"{path}: not a readable C3D file ({said}); it may be truncated or corrupt")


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


def _point_labels(parameters: Any, n_points: int) -> tuple[list[str], list[int]]:
    """The labels of the C3D's points (POINT:LABELS, LABELS2, ...; ``*n`` where none) and the
    indices of those that are markers (not in POINT:ANGLES etc. or a POINT:TYPE_GROUPS group)."""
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
    return labels, keep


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

    header = c3d_header(path, size)
    notes = check_c3d_parameters(path, header, size)
    try:
        c3d = ezc3d.ezc3d.c3d(str(path))
    except Exception as exc:  # ezc3d raises OSError/RuntimeError/IndexError on bad files
        raise _ezc3d_refusal(path, exc) from None
    points = c3d.get_points()  # (4, n_points, n_frames)
    n_points, n_frames = int(points.shape[1]), int(points.shape[2])
    if n_points == 0 or n_frames == 0:
        raise InputError(
            f"{path}: no marker data: the C3D holds {n_points} points over {n_frames} frames "
            "(an analog- or IMU-only capture?); export the marker trajectories"
        )
    if n_frames < header["frames"] or n_frames * header["frame_bytes"] > header["available"] + 511:
        raise InputError(
            f"{path}: truncated C3D file: it claims {header['frames']} frames but the data "
            f"hold {n_frames}; export the capture again"
        )
    parameters = c3d.parameters()
    labels, keep = _point_labels(parameters, n_points)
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
        notes=tuple(notes),
        up_hint=(_c3d_strings(parameters, "POINT", "Y_SCREEN") or [None])[0] or None,
    )
