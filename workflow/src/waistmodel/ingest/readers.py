"""Reading a marker file of any accepted form, :func:`read_capture`, and finding its waist and leg
markers (:func:`find_waist_markers`, :func:`find_leg_markers`).

:func:`read_capture` checks the path and the given rate, then hands the file by its extension to
the reader of its format; every reader returns a :class:`~waistmodel.ingest.capture.Capture`
(points in mm, lab frame, NaN where missing; see :mod:`waistmodel.ingest.capture`).

Accepted forms
--------------
C3D
    Read with ezc3d, real markers only, POINT:UNITS required (:mod:`waistmodel.ingest.c3d`).
TRC
    Cortex, OpenSim, Nokov, Pose2Sim and Kaydara layouts; ``DataRate`` and ``Units`` required
    (:mod:`waistmodel.ingest.trc`).
CSV
    One row per frame, columns ``<marker>_x/_y/_z`` or ``<marker>.X/.Y/.Z``, a time column or a
    given rate (:mod:`waistmodel.ingest.csvfile`); or a Vicon Nexus CSV export, read from its
    Trajectories section (:mod:`waistmodel.ingest.nexus`); or an OptiTrack Motive CSV export,
    its marker positions (:mod:`waistmodel.ingest.motive`).
QTM TSV
    A Qualisys Track Manager 3D export (first line ``NO_OF_FRAMES``; :mod:`waistmodel.ingest.qtm`).

Whatever the format, a capture's rate lies within 1-10 000 Hz, frames absent from a file (a jump
in its time or frame column) are NaN rows, and the text formats are scanned from the disk in
blocks (:mod:`waistmodel.ingest.textio`), every check linear in the file's size.
Motion-BIDS
    A ``*_motion.tsv`` with the sidecars that apply to it (:mod:`waistmodel.ingest.bids`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from waistmodel.errors import InputError
from waistmodel.ingest.bids import read_bids_motion
from waistmodel.ingest.c3d import read_c3d
from waistmodel.ingest.capture import Capture, check_rate_argument
from waistmodel.ingest.csvfile import read_csv
from waistmodel.ingest.qtm import is_qtm_export, read_qtm_tsv
from waistmodel.ingest.trc import read_trc
from waistmodel.labels import find_leg_roles, find_waist_roles

__all__ = [
    "ACCEPTED_EXTENSIONS",
    "find_leg_markers",
    "find_waist_markers",
    "read_capture",
]

ACCEPTED_EXTENSIONS: tuple[str, ...] = (".c3d", ".trc", ".csv")


def read_capture(path: str | Path, *, rate_hz: float | None = None) -> Capture:
    """Read a C3D, TRC, CSV or Motion-BIDS marker file (chosen by its name) into a :class:`Capture`.

    Parameters
    ----------
    path
        The marker file: ``.c3d``, ``.trc`` or ``.csv`` (any letter case), or a Motion-BIDS
        ``*_motion.tsv``.
    rate_hz
        Frame rate for a CSV without a time column (1-10 000 Hz). For a file that states its
        rate, a given rate must agree with it (within 0.5 %; within the rounding of a CSV's time
        column, the given rate is used).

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
    rate_hz = check_rate_argument(rate_hz)
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: file not found; check the path")
    if not path.is_file():
        raise InputError(
            f"{path}: not a file; give a marker file (.c3d, .trc, .csv or a *_motion.tsv)"
        )
    extension = path.suffix.lower()
    bids = path.name.lower().endswith("_motion.tsv")  # Motion-BIDS, sidecars beside or above
    qtm = extension == ".tsv" and not bids and is_qtm_export(path)
    if extension not in ACCEPTED_EXTENSIONS and not bids and not qtm:
        tsv = "; a .tsv is read when it is a Motion-BIDS *_motion.tsv or a QTM 3D export (first "
        tsv += "line NO_OF_FRAMES)" if extension == ".tsv" else ""
        raise InputError(
            f"{path}: unknown extension {path.suffix or '(none)'!r}; accepted: "
            f"{', '.join(ACCEPTED_EXTENSIONS)}, Motion-BIDS *_motion.tsv and QTM .tsv{tsv}"
        )
    size = path.stat().st_size
    if size == 0:
        raise InputError(f"{path}: empty file (0 bytes); export the capture again")
    if bids:
        return read_bids_motion(path, rate_hz)
    if qtm:
        return read_qtm_tsv(path, rate_hz)
    if extension == ".c3d":
        return read_c3d(path, rate_hz, size)
    if extension == ".trc":
        return read_trc(path, rate_hz)
    return read_csv(path, rate_hz)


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
    An explicit ``mapping`` wins over name aliases; see
    :func:`waistmodel.labels.find_waist_roles`.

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
