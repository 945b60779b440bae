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
    "MAX_RATE_HZ",
    "MIN_RATE_HZ",
    "Capture",
    "check_plausible_rate",
    "check_rate_argument",
    "decode_text",
    "finish_points",
    "frame_steps_from_times",
    "insert_absent_frames",
    "looks_like_text",
    "printed_resolution",
    "reconcile_rate",
    "refuse_binary",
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
#: the frame rates capture systems record at: optical systems run from about 10 Hz (video pose
#: estimation, low-rate IMU exports) to a few kHz (Vicon, Qualisys and OptiTrack cameras at
#: reduced resolution reach 2-10 kHz, NDI Optotrak 4.6 kHz); 1-10 000 Hz holds them all with room
MIN_RATE_HZ = 1.0
MAX_RATE_HZ = 10_000.0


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

    def __post_init__(self) -> None:
        # every reader (C3D, TRC, CSV, Motion-BIDS) builds one: the rate check lives here
        check_plausible_rate(self.rate_hz, self.path)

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


def check_plausible_rate(rate_hz: float, path: Path | None = None) -> float:
    """``rate_hz`` if it is a frame rate a capture system records at (finite, within
    :data:`MIN_RATE_HZ`-:data:`MAX_RATE_HZ`), else refused naming the file (``path``) or, for a
    given rate, the setting ``rate_hz``.

    >>> check_plausible_rate(100.0)
    100.0
    """
    if MIN_RATE_HZ <= rate_hz <= MAX_RATE_HZ:  # NaN fails both: refused
        return rate_hz
    if path is None:
        raise InputError(
            f"rate_hz must be a positive frame rate in Hz, {MIN_RATE_HZ:g} to {MAX_RATE_HZ:g} "
            f"(e.g. 100), got {rate_hz!r}"
        )
    raise InputError(
        f"{path}: frame rate {rate_hz:g} Hz is outside what capture systems record "
        f"({MIN_RATE_HZ:g}-{MAX_RATE_HZ:g} Hz); check the rate the file states (or the one "
        "given with --rate or the sheet's rate_hz)"
    )


def check_rate_argument(rate_hz: float | None) -> float | None:
    """A given frame rate as a float (None stays None); refused unless finite and within
    :data:`MIN_RATE_HZ`-:data:`MAX_RATE_HZ`."""
    if rate_hz is None:
        return None
    try:
        value = float(rate_hz)
    except (TypeError, ValueError, OverflowError):
        value = math.nan
    return check_plausible_rate(value)


def printed_resolution(time_s: np.ndarray) -> float:
    """The step (s) times are printed to: 10^-d for the fewest decimals d (0 to 9) that hold
    every value; 0 when they need more (full precision).

    >>> printed_resolution(np.array([0.0, 0.008, 0.017]))
    0.001
    """
    elapsed = time_s - time_s[0]  # printed to the same step as the times, and smaller
    for decimals in range(10):
        scaled = elapsed * 10.0**decimals
        if np.all(np.abs(scaled - np.round(scaled)) <= 1e-3):
            return 10.0**-decimals
    return 0.0


def frame_steps_from_times(time_s: np.ndarray, period_s: float, resolution_s: float) -> np.ndarray:
    """Frame index of each row (0 for the first) from its time: a step longer than 1.5 frame
    periods (plus the printed resolution) counts the frames it skips, a shorter one is one frame.

    >>> frame_steps_from_times(np.array([0.0, 0.01, 0.02, 0.05]), 0.01, 0.0).tolist()
    [0.0, 1.0, 2.0, 5.0]
    """
    steps = np.diff(time_s)
    long = steps > 1.5 * period_s + resolution_s
    counts = np.ones(steps.size, dtype=np.float64)
    counts[long] = np.round(steps[long] / period_s)
    return np.concatenate(([0.0], np.cumsum(counts)))


def insert_absent_frames(
    path: Path, frames: np.ndarray, points: np.ndarray, rate_hz: float, where: str
) -> tuple[np.ndarray, np.ndarray, str | None]:
    """Rows spread over the frames they were recorded at, absent frames made missing samples.

    A jump in a file's time or frame-number column is frames absent from the file: they become
    NaN rows, so that they are judged exactly as a gap of missing samples is (filled up to
    ``max_gap_s``, rebuilt or refused by ``max_rebuild_s``). More frames absent than present is
    refused here, before anything that large is allocated.

    Parameters
    ----------
    path
        The file, for messages.
    frames
        Frame index of each row from the first (0, ..., strictly increasing integers).
    points
        (n_rows, n_markers, 3) in mm.
    rate_hz
        Frame rate, for the times in messages.
    where
        The column the frames come from (``"time column"``), for messages.

    Returns
    -------
    points, present, note
        The points at every frame, the index of each row among them, and a note for
        ``inspect`` (None when no frame is absent).
    """
    frames = np.asarray(frames, dtype=np.float64)
    n_rows = frames.size
    total = frames[-1] + 1 if n_rows else 0.0
    if total == n_rows:
        return points, np.arange(n_rows), None
    gaps = np.diff(frames) - 1
    longest = int(np.argmax(gaps))
    absent, frames_absent = float(gaps[longest]), float(total - n_rows)
    described = (
        f"{where}: {frames_absent:.0f} frame(s) absent from the file; the longest gap, from "
        f"t = {(frames[longest] + 1) / rate_hz:.2f} s, is {absent:.0f} frame(s) "
        f"({absent / rate_hz:.2f} s)"
    )
    if not frames_absent <= n_rows:  # NaN or inf is refused too
        raise InputError(
            f"{path}: {described}, more frames than the {n_rows} it holds; a gap that long is "
            "never filled: trim the trial at the jump or export it again"
        )
    present = frames.astype(np.int64)
    spread = np.full((int(total), *points.shape[1:]), np.nan, dtype=points.dtype)
    spread[present] = points
    return spread, present, f"{described}: read as missing samples"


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
        check_plausible_rate(file_rate, path)  # before anything is counted in frames of it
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
        shown = units.strip()[:20] + ("…" if len(units.strip()) > 20 else "")
        raise InputError(f"{path}: unknown length units {shown!r} ({where}); use mm, cm or m")
    return scale


def finish_points(points: np.ndarray, scale: float, extra_missing: np.ndarray | None) -> None:
    """In place: scale to mm and set every missing marker sample (all 3 coordinates) to NaN.

    ``points`` is (n_frames, n_markers, 3); ``extra_missing`` (n_frames, n_markers) marks samples
    the file itself declares missing (a C3D's negative residuals). Done in blocks of frames, so
    that the temporary arrays stay small whatever the capture's length.
    """
    block = max(1, (8 << 20) // max(1, points[0].size if points.shape[0] else 1))
    for start in range(0, points.shape[0], block):
        part = points[start : start + block]
        magnitude = np.abs(part)
        # NaN and inf fail "< sentinel" too, so one comparison finds all three kinds of placeholder
        missing = ~(magnitude < _SENTINEL).all(axis=2)
        missing |= (magnitude == 0.0).all(axis=2)
        if extra_missing is not None:
            missing |= extra_missing[start : start + block]
        if scale != 1.0:
            part *= scale
        part[missing] = np.nan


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


def refuse_binary(path: Path, raw: bytes, kind: str) -> None:
    """Refuse binary data (a NUL byte, or more than 1 % other control bytes, in the first 4096
    bytes) as not a ``kind`` file, saying when it looks like a C3D."""
    if _binary(raw[:4096]):
        hint = "; it looks like a C3D file" if len(raw) > 1 and raw[1] == 0x50 else ""
        raise InputError(
            f"{path}: not a {kind} file: it holds binary data, not text{hint}; check the file "
            "and its extension"
        )


def decode_text(path: Path, raw: bytes, kind: str) -> tuple[str, str]:
    """(text, encoding) of a text file's bytes: UTF-8 (with or without BOM), else GB18030.

    ``kind`` names the expected format in messages (``"TRC"``, ``"CSV"``); binary data (a NUL
    byte, or more than 1 % other control bytes, in the first 4096 bytes) is refused.
    """
    refuse_binary(path, raw, kind)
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
