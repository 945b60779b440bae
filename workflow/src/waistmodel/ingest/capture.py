"""The :class:`Capture` record every marker-file reader returns, and the helpers the readers share.

Every reader (:mod:`~waistmodel.ingest.c3d`, :mod:`~waistmodel.ingest.trc`,
:mod:`~waistmodel.ingest.csvfile`) gives points in millimetres in the lab frame, shape
(n_frames, n_markers, 3), with NaN wherever a marker is missing (never 0). Missing means: a C3D
residual below zero, an empty or non-finite cell, the 9999999.0 placeholder of live streams, or
all three coordinates exactly 0.

The shared helpers check a given frame rate (:func:`check_rate_argument`), reconcile it with the
file's (:func:`reconcile_rate`), turn a unit name into millimetres (:func:`unit_scale`), scale
points and mark missing samples (:func:`finish_points`), tell text from binary data
(:func:`looks_like_text`) and decode a text file (:func:`decode_text`). Each raises
:class:`~waistmodel.errors.InputError` with a one-line message naming the file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from waistmodel.errors import InputError
from waistmodel.labels import shown_labels

__all__ = [
    "Capture",
    "check_rate_argument",
    "decode_text",
    "finish_points",
    "looks_like_text",
    "reconcile_rate",
    "unit_scale",
]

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
    notes : tuple of str
        What the reader accepted that a user may want to know (a quirk of the file, such as a
        C3D parameter group written twice or a rounded time column); ``inspect`` shows them.
    up_hint : str or None
        The axis the file says is shown upwards, as it writes it (a C3D's POINT:Y_SCREEN, e.g.
        ``"+Z"``); a cross-check of the vertical (:mod:`waistmodel.ingest.vertical`).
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
    notes: tuple[str, ...] = ()
    up_hint: str | None = None

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.points_mm.shape[0])

    @property
    def duration_s(self) -> float:
        """The time the frames cover: frames / rate (counted as the standing time is)."""
        return self.n_frames / self.rate_hz

    def marker(self, label: str) -> np.ndarray:
        """Coordinates of one marker, shape (n_frames, 3) (a view, not a copy)."""
        try:
            index = self.labels.index(label)
        except ValueError:
            raise InputError(
                f"{self.path}: no marker {label!r}; its labels are: {shown_labels(self.labels)}"
            ) from None
        return self.points_mm[:, index, :]


def check_rate_argument(rate_hz: float | None) -> float | None:
    """A given frame rate as a float (None stays None); refused unless finite and positive."""
    if rate_hz is None:
        return None
    try:
        value = float(rate_hz)
    except (TypeError, ValueError):
        value = math.nan
    if not math.isfinite(value) or value <= 0:
        raise InputError(f"rate_hz must be a positive frame rate in Hz (e.g. 100), got {rate_hz!r}")
    return value


def reconcile_rate(
    path: Path,
    file_rate: float | None,
    given: float | None,
    what: str,
    *,
    resolution_hz: float = 0.0,
) -> float:
    """The frame rate to use: the file's, checked against a given one; else the given one.

    Parameters
    ----------
    path
        The file, for messages.
    file_rate
        The rate the file states (None, non-finite or not positive: it states none).
    given
        The rate given by the user (already checked by :func:`check_rate_argument`).
    what
        Where the file states its rate, for messages (``"DataRate on header line 3"``).
    resolution_hz
        How far the file's rate may be from the true one because the file states it coarsely
        (a rate measured on a rounded time column). A given rate within it wins: the file
        cannot tell the two apart. A given rate further away must still agree within 0.5 %
        (or the resolution, if larger), and the file's rate is then used.
    """
    if file_rate is not None and math.isfinite(file_rate) and file_rate > 0:
        if given is not None and abs(given - file_rate) <= resolution_hz:
            return given
        tolerance = max(_RATE_TOLERANCE * file_rate, resolution_hz)
        if given is not None and abs(given - file_rate) > tolerance:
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


def unit_scale(path: Path, units: str | None, where: str) -> float:
    """Millimetres per unit of a length unit named by the file (mm, cm or m; padding ignored).

    ``where`` says where the file names it, for messages (``"POINT:UNITS"``).
    """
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


def finish_points(points: np.ndarray, scale: float, extra_missing: np.ndarray | None) -> None:
    """In place: scale to mm and set every missing marker sample (all 3 coordinates) to NaN.

    ``points`` is (n_frames, n_markers, 3); ``extra_missing`` (n_frames, n_markers) marks samples
    the file itself declares missing (a C3D's negative residuals).
    """
    magnitude = np.abs(points)
    # NaN and inf fail "< sentinel" too, so one comparison finds all three kinds of placeholder
    missing = ~(magnitude < _SENTINEL).all(axis=2)
    missing |= (magnitude == 0.0).all(axis=2)
    if extra_missing is not None:
        missing |= extra_missing
    if scale != 1.0:
        points *= scale
    points[missing] = np.nan


# bytes that never occur in a text export: C0 controls other than tab, LF, VT, FF, CR and
# the DOS end-of-file mark (Ctrl-Z), and DEL
_BINARY_BYTES = bytes(sorted(set(range(32)) - {9, 10, 11, 12, 13, 26})) + b"\x7f"


def _binary(head: bytes) -> bool:
    """NUL bytes, or more than 1 % control bytes: binary data, not text."""
    controls = len(head) - len(head.translate(None, _BINARY_BYTES))
    return b"\x00" in head or controls > 0.01 * len(head)


def looks_like_text(head: bytes) -> bool:
    """Whether the first bytes of a file are text: no NUL, at most 1 % other control bytes, and
    valid UTF-8 or GB18030 (a character cut at the end is allowed).

    >>> looks_like_text(b"PathFileType\\t4\\n"), looks_like_text(bytes(range(1, 256)))
    (True, False)
    """
    if _binary(head):
        return False
    body = head[3:] if head.startswith(b"\xef\xbb\xbf") else head
    for encoding in ("utf-8", "gb18030"):
        for cut in range(4):  # the head may end inside a multi-byte character
            try:
                body[: len(body) - cut].decode(encoding)
                return True
            except UnicodeDecodeError:
                continue
    return False


def decode_text(path: Path, raw: bytes, kind: str) -> tuple[str, str]:
    """(text, encoding) of a text file's bytes: UTF-8 (with or without BOM), else GB18030.

    ``kind`` names the expected format in messages (``"TRC"``, ``"CSV"``); binary data (a NUL
    byte, or more than 1 % other control bytes, in the first 4096 bytes) is refused.
    """
    if _binary(raw[:4096]):
        hint = "; it looks like a C3D file" if len(raw) > 1 and raw[1] == 0x50 else ""
        raise InputError(
            f"{path}: not a {kind} file: it holds binary data, not text{hint}; check the file "
            "and its extension"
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
