"""The corpus: real capture files of other labs (tests/data/real, origins in its SOURCES.md).

Every file is in :data:`CORPUS`, the table of what it is and what must come of it. Each file
that reads must read as an independent reader reads it: ezc3d for C3D, the raw text parsed
here for TRC (tab- or comma-separated) and for the Trajectories section of a Vicon Nexus CSV
(frames, rate, units, labels, first frame number, the first and last frames' coordinates).
Each refusal is asserted to the exact line. The table also records the waist markers the
labels hold (four corners, the sacral three-marker pelvis, none) and the vertical the file's
own header or anatomy gives; ``inspect --json`` must report them as ``pelvis_layout``
and ``up_lab``. Nothing is skipped: every row states its real outcome.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from pathlib import Path

import ezc3d
import numpy as np
import pytest

from c3dfiles import write_c3d
from helpers import cli, refused
from waistmodel.errors import InputError
from waistmodel.ingest.inspect import inspect_file
from waistmodel.ingest.readers import read_capture
from waistmodel.ingest.vertical import decide_up

REAL = Path(__file__).parent / "data" / "real"
CORNERS = {"front_left": "LASI", "front_right": "RASI", "back_left": "LPSI", "back_right": "RPSI"}
OK = "ok"


@dataclasses.dataclass(frozen=True)
class Expected:
    """What a corpus file is and what must come of it.

    ``read``: None when it reads, else the exact refusal (``{path}`` stands for the file).
    ``pelvis``: the waist markers its labels hold, ``"corners"``, ``"sacral"`` or None.
    ``waist``: the waist roles inspect finds today (None: none found). ``up``: the vertical
    (``"+z"``/``"+y"``) from its header (C3D POINT:X_SCREEN/Y_SCREEN) or, without one, from
    its anatomy (head and shoulder markers above the feet); None where neither says.
    ``ingest``: OK, or the exact refusal (None for a file refused on reading).
    ``prefix``: the subject prefix shared by the labels (removed and recorded).
    ``waist_note``: why no waist markers were found, when not :data:`_NONE_FOUND`.
    """

    system: str
    pelvis: str | None
    up: str | None
    waist: dict[str, str] | None = None
    read: str | None = None
    ingest: str | None = OK
    prefix: str | None = None
    waist_note: str | None = None


_NONE_FOUND = (
    "{path}: no waist markers found (looked for LASI, RASI, LPSI, RPSI or SACR, or FRONT, BACK, "
    "LEFT, RIGHT and their aliases); labels in the file: {labels}; map them with --markers "
    "front=..,back=..,left=..,right=.. (or front_left=..,front_right=..,back_left=..,"
    "back_right=.., or front_left=..,front_right=..,sacrum=..) or the sheet's markers column"
)
_WALKING = (
    "{{path}}: the pelvis centre travels {mm} mm horizontally (more than 1000 mm): walking or "
    "stepping, not twisting in place; record the waist-twisting trial with the feet kept in one "
    "place"
)
_SHORT = (
    "{{path}}: the trial is too short: {frames} frames ({seconds} s at {rate} Hz); the pelvis "
    "stage needs at least 2 s with every waist marker (the standing window alone is "
    "min_standing_s = 0.5 s, and its start is judged over 0.5 s); record a longer trial"
)
_TWO_SUBJECTS = (
    "{path}: labels 'Derrick:LASI' and 'Viktor:LASI' all match the waist role front_left; keep "
    "one, or map it explicitly with --markers front_left=LABEL"
)
_OPENSIM_SACRAL = {"front_left": "L.ASIS", "front_right": "R.ASIS", "sacrum": "V.Sacral"}

CORPUS: dict[str, Expected] = {
    "vicon_nexus_1.8.5_static_pycgm.c3d": Expected(
        "Vicon Nexus 1.8.5 C3D (Plug-in Gait static; angles in POINT)", "corners", "+z", CORNERS
    ),
    "vicon_nexus_1.8.2_walking_opensim.c3d": Expected(
        "Vicon Nexus 1.8.2 C3D (walking, waist markers often occluded)",
        "corners",
        "+z",
        CORNERS,
        # walking: the pelvis moves least sideways (y), the legs and trunk say +z
        ingest="{path}: fewer than 2 s with every waist marker seen (1.88 s from the first to "
        "the last frame with all of them); waist marker 'RASI' (front_right) is missing in 42 % "
        "of the frames (from the start to t = 1.17 s and over the last 0.17 s); check the "
        "labelling or map the waist markers with --markers",
    ),
    # QTM writes Y_SCREEN -Z; its markers have the head 1.4 m above the feet along +z
    "qtm_static_5frames_cgm2.c3d": Expected(
        "Qualisys QTM C3D (CGM2 static, 5 frames)",
        "corners",
        "+z",
        CORNERS,
        ingest=_SHORT.format(frames=5, seconds="0.05", rate=100),
    ),
    "qtm_gait_cgm2.c3d": Expected(
        "Qualisys QTM C3D (CGM2 gait)",
        "corners",
        "+z",
        CORNERS,
        ingest=_WALKING.format(mm=3873),
    ),
    "qtm_static_processed_cgm2.c3d": Expected(
        "Qualisys QTM C3D (CGM2 static, processed)", "corners", "+z", CORNERS
    ),
    # biomechZoo's sample study (Apache-2.0): a Vicon Nexus 1.7 static on Plug-in Gait's
    # three-marker pelvis (LASI, RASI, SACR); 0.51 s: too short (a right refusal)
    "biomechzoo_vicon_static_hc002d02.c3d": Expected(
        "Vicon Nexus 1.7.1 C3D (Plug-in Gait static, sacral pelvis SACR, frames from 50)",
        "sacral",
        "+z",
        {"front_left": "LASI", "front_right": "RASI", "sacrum": "SACR"},
        ingest=_SHORT.format(frames=51, seconds="0.51", rate=100),
    ),
    # the sacral three-marker pelvis read; 10 frames of walking: too short (a right refusal)
    "opensim_gait10dof18musc_walk_crlf.trc": Expected(
        "OpenSim TRC (CRLF line ends)",
        "sacral",
        "+y",
        _OPENSIM_SACRAL,
        ingest=_SHORT.format(frames=10, seconds="0.17", rate=60),
    ),
    "motion_analysis_cortex_overground_17.trc": Expected(
        "Motion Analysis Cortex TRC (space-padded header values, Y up)",
        "corners",
        "+y",
        {
            "front_left": "L.ASIS",
            "front_right": "R.ASIS",
            "back_left": "L.PSIS",
            "back_right": "R.PSIS",
        },
        ingest=_WALKING.format(mm=3395),
    ),
    # the sacral pelvis again; 1.22 s of walking: too short (a right refusal)
    "opensim_walk_free_01.trc": Expected(
        "OpenSim TRC (frames from 185)",
        "sacral",
        "+y",
        _OPENSIM_SACRAL,
        ingest=_SHORT.format(frames=73, seconds="1.22", rate=60),
    ),
    "mokka_walking5_blanks.trc": Expected(
        "Mokka TRC from a Vicon C3D (empty cells for missing markers)",
        "corners",
        "+z",
        CORNERS,
        ingest=_SHORT.format(frames=464, seconds="1.86", rate=250),
    ),
    "opensim_eformat_metres.trc": Expected(
        "OpenSim TRC (e-format, metres, arm markers only)",
        None,
        None,
        ingest=_NONE_FOUND,
    ),
    "apdm_imu_format7.csv": Expected(
        "APDM IMU CSV (no marker trajectories)",
        None,
        None,
        read="{path}: no marker positions (an IMU export? columns of acceleration, angular "
        "rate, magnetic field, orientation): the waist model needs marker trajectories; export "
        "them from the motion capture system (C3D, TRC, or a CSV of <marker>_x/_y/_z columns)",
        ingest=None,
    ),
    # OpenCap's augmented markers r.ASIS_study, L.ASIS_study, ... are found by their tokens
    "opencap_walk.trc": Expected(
        "OpenCap TRC (video-based, metres, Y up)",
        "corners",
        "+y",
        {
            "front_left": "L.ASIS_study",
            "front_right": "r.ASIS_study",
            "back_left": "L.PSIS_study",
            "back_right": "r.PSIS_study",
        },
        ingest=_WALKING.format(mm=5417),
    ),
    # a standing trial on the sacral pelvis, Y up, without leg markers by name (R.Knee.Lat and
    # R.Knee.Med are two knee markers a side): read and ingested
    "opensim_scale_subject01_static_sacral.trc": Expected(
        "OpenSim TRC (Scale's subject01 static, 5 s, sacral pelvis, Y up)",
        "sacral",
        "+y",
        _OPENSIM_SACRAL,
    ),
    # kineticstoolkit's own captures (Apache-2.0): OptiTrack Motive, metres, a subject prefix;
    # a serve steps forward
    "optitrack_motive_2.2_tennis_serve.c3d": Expected(
        "OptiTrack Motive 2.2 C3D (metres, subject prefix, Z up)",
        "corners",
        "+z",
        CORNERS,
        ingest=_WALKING.format(mm=1174),
        prefix="Derrick",
    ),
    # two subjects in one file: every marker twice under two prefixes, not guessed (mapped:
    # test_two_subjects_map_one_of_them)
    "ezc3d_two_subjects_tennis_serve.c3d": Expected(
        "C3D written by ezc3d (two subjects, Derrick: and Viktor:, frames from 52)",
        None,
        None,
        ingest=_TWO_SUBJECTS,
        waist_note=_TWO_SUBJECTS,
    ),
    "ezc3d_from_optotrak_wheelchair_static.c3d": Expected(
        "C3D written by ezc3d from an NDI Optotrak capture (69.9 Hz, metres, no pelvis markers)",
        None,
        None,
        ingest=_NONE_FOUND,
    ),
    # Motion Analysis software (OpenSim Scale's init100): a last line of two tabs is no frame
    "opensim_scale_init100_cortex.trc": Expected(
        "Motion Analysis TRC (a last line of tabs, frames from 101, Z up, sacral pelvis)",
        "sacral",
        "+z",
        _OPENSIM_SACRAL,
        ingest=_SHORT.format(frames=120, seconds="1.00", rate=120),
    ),
    "opensim_example_format.trc": Expected(
        "OpenSim TRC (the format example: metres, 'Nan' cells, markers 1-3 only)",
        None,
        None,
        ingest=_NONE_FOUND,
    ),
    # missing values spelt NaN, NAN, Nan, naN, nan; no header vertical, no named leg or trunk
    # markers: the pelvis plane and its height above the lowest markers say +y
    "opensim_nans_of_different_cases.trc": Expected(
        "OpenSim TRC (NaN in five letter cases, a squat, 250 Hz)",
        "corners",
        "+y",
        {
            "front_left": "lASIS",
            "front_right": "rASIS",
            "back_left": "lPSIS",
            "back_right": "rPSIS",
        },
        ingest=_SHORT.format(frames=5, seconds="0.02", rate=250),
    ),
    # an extra tab after Time on the names line (futureMarkerPreviewData.trc is the same bytes)
    "opensim_ik_subject01_synthetic.trc": Expected(
        "OpenSim TRC (IK's synthetic subject01 walk: a tab too many after Time, Y up)",
        "sacral",
        "+y",
        _OPENSIM_SACRAL,
        ingest=_SHORT.format(frames=73, seconds="1.22", rate=60),
    ),
    # Cortex header values after runs of tabs, paired with their keys by name
    "opensim_moco_markers_walk_cortex.trc": Expected(
        "Motion Analysis Cortex TRC (Moco's example3DWalking: values after runs of tabs, Y up)",
        "corners",
        "+y",
        {
            "front_left": "L.ASIS",
            "front_right": "R.ASIS",
            "back_left": "L.PSIS",
            "back_right": "R.PSIS",
        },
        ingest=_WALKING.format(mm=2974),
    ),
    # comma-separated (pyomeca writes it so), a line of commas before the data, NumFrames 652 in
    # the header over 93 rows: the rows are read
    "pyomeca_markers_comma.trc": Expected(
        "pyomeca TRC (comma-separated, upper-body study, Z up)",
        "corners",
        "+z",
        {
            "front_left": "ASISl",
            "front_right": "ASISr",
            "back_left": "PSISl",
            "back_right": "PSISr",
        },
        ingest=_SHORT.format(frames=93, seconds="0.93", rate=100),
    ),
    # a running trial: 'NaN' padded with spaces, a line of tabs between the header and the data
    "opensim_nans_with_spaces.trc": Expected(
        "OpenSim TRC (a run: space-padded NaN cells, a line of tabs before the data, Y up)",
        "corners",
        "+y",
        CORNERS,
        ingest="{path}: no standing phase at the start (0.42 s still, need 0.5 s within 15 mm); "
        "the subject frame is built from it: record standing first, or give a static trial",
    ),
    # the file contradicts itself: Time steps 0.04 s (its last step 0.008 s) under DataRate 250
    "opensim_std_walking5_markers.trc": Expected(
        "OpenSim TRC (a tab too many after Time; a Time column at 25 Hz under DataRate 250)",
        None,
        None,
        read="{path}: the Time column steps 0.04 s from row to row (25 Hz) but DataRate says "
        "250 Hz; fix DataRate on header line 3 (or give the rate with --rate) or the Time column",
        ingest=None,
    ),
    # a shoulder study (bone-pin markers): frames numbered from 0, no blank line before the data,
    # 1991 rows under NumFrames 3514 (the rows are read)
    "opensim_ik_abdbonepin.trc": Expected(
        "OpenSim TRC (IK's bone-pin shoulder trial: frames from 0, no pelvis markers)",
        None,
        None,
        ingest=_NONE_FOUND,
    ),
    # Moco's marker-tracking walk: sacral pelvis, walking from the first frame
    "opensim_moco_marker_tracking_10dof.trc": Expected(
        "OpenSim TRC (Moco's subject01 walk: space-padded NumFrames, sacral pelvis, Y up)",
        "sacral",
        "+y",
        _OPENSIM_SACRAL,
        ingest="{path}: no standing phase at the start (0.00 s still, need 0.5 s within 15 mm); "
        "the subject frame is built from it: record standing first, or give a static trial",
    ),
    # Pose2Sim (markerless, BSD-3-Clause): its triangulated keypoints (hips as joint centres, no
    # pelvis landmarks) and the same trial after its marker augmenter (OpenCap's *_study names)
    "pose2sim_balancing_keypoints.trc": Expected(
        "Pose2Sim TRC (triangulated keypoints RHip, LHip, ...: no pelvis landmarks)",
        None,
        None,
        ingest=_NONE_FOUND,
    ),
    "pose2sim_balancing_augmented.trc": Expected(
        "Pose2Sim TRC after its marker augmenter (Cortex-style header, metres, Y up)",
        "corners",
        "+y",
        {
            "front_left": "L.ASIS_study",
            "front_right": "r.ASIS_study",
            "back_left": "L.PSIS_study",
            "back_right": "r.PSIS_study",
        },
        ingest=_SHORT.format(frames=100, seconds="1.67", rate=60),
    ),
    # the rows of that Nexus export with its five header lines cut off: no names, no rate
    "pyomeca_markers_without_header.csv": Expected(
        "CSV of bare rows (pyomeca's Nexus export without its header lines)",
        None,
        None,
        read="{path}: no marker data: none of its 155 columns ('1', '0', '44.1628', '-276.862', "
        "'675.697', '32.5723', …) is named <marker>_x/_y/_z or <marker>.X/.Y/.Z; name the "
        "coordinate columns so, or export C3D or TRC",
        ingest=None,
    ),
    # the Trajectories section; two subjects (a box 'boite:' and 'Daphnee:'): labels kept whole,
    # the waist markers are only Daphnee's
    "vicon_nexus_csv_pyomeca_markers.csv": Expected(
        "Vicon Nexus CSV export (Trajectories, two subject prefixes, CRLF, Z up)",
        "corners",
        "+z",
        {
            "front_left": "Daphnee:ASISl",
            "front_right": "Daphnee:ASISr",
            "back_left": "Daphnee:PSISl",
            "back_right": "Daphnee:PSISr",
        },
    ),
}
C3D_FILES = [name for name, row in CORPUS.items() if name.endswith(".c3d") and not row.read]
TRC_FILES = [name for name, row in CORPUS.items() if name.endswith(".trc") and not row.read]
NEXUS_CSV_FILES = [name for name in CORPUS if name.startswith("vicon_nexus_csv")]
READ_FILES = [name for name, row in CORPUS.items() if not row.read]
REFUSED_ON_READING = [name for name, row in CORPUS.items() if row.read]
INGESTED = [name for name, row in CORPUS.items() if not row.read and row.ingest is not None]


# --------------------------------------------------------------------------- independent readers


@dataclasses.dataclass
class Reading:
    frames: int
    rate_hz: float
    units: str
    labels: list[str]
    first_frame: int
    first_mm: np.ndarray  # (m, 3), NaN where missing
    last_mm: np.ndarray


_C3D_NOT_MARKERS = ("ANGLES", "FORCES", "MOMENTS", "POWERS", "MODELED_MARKERS")
_SCALE_TO_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0}


def _ezc3d_reading(path: Path) -> Reading:
    """The file as ezc3d reads it: real markers only (the POINT type groups left out)."""
    c3d = ezc3d.c3d(str(path))
    point = c3d["parameters"]["POINT"]
    labels = [str(label).strip() for label in point["LABELS"]["value"]]
    groups = set(_C3D_NOT_MARKERS) | set(point.get("TYPE_GROUPS", {}).get("value", [])[0::2])
    not_markers = {
        str(name).strip() for group in groups for name in point.get(group, {}).get("value", [])
    }
    keep = [i for i, label in enumerate(labels) if label not in not_markers]
    units = str(point["UNITS"]["value"][0]).strip(" \x00")
    xyz = c3d["data"]["points"][:3, keep, :] * _SCALE_TO_MM[units]
    missing = c3d["data"]["meta_points"]["residuals"][0, keep, :] < 0
    xyz[:, missing] = np.nan
    return Reading(
        frames=xyz.shape[2],
        rate_hz=float(c3d["header"]["points"]["frame_rate"]),
        units=units,
        labels=[labels[i] for i in keep],
        first_frame=int(c3d["header"]["points"]["first_frame"]) + 1,
        first_mm=xyz[:, :, 0].T,
        last_mm=xyz[:, :, -1].T,
    )


def _cells(line: str, sep: str = "\t") -> list[str]:
    return [cell.strip() for cell in line.split(sep)]


def _number(cell: str) -> float:
    return math.nan if cell.strip().lower() in ("", "nan") else float(cell)


def _trc_reading(path: Path) -> Reading:
    """A TRC read from its raw text: header keys and values paired by name, marker names from
    line 4 (each over three columns), the data rows after line 5 (lines of empty cells skipped).
    The cells are split on tabs, or on commas where the first line has no tab."""
    lines = path.read_text(encoding="utf-8-sig").splitlines()
    sep = "\t" if "\t" in lines[0] else ","
    keys = [cell for cell in _cells(lines[1], sep) if cell]
    values = [cell for cell in _cells(lines[2], sep) if cell]
    header = dict(zip(keys, values, strict=True))
    labels = [cell for cell in _cells(lines[3], sep)[2:] if cell]
    rows = [cells for line in lines[5:] if any(cells := _cells(line, sep))]
    scale = _SCALE_TO_MM[header["Units"]]

    def coordinates(row: list[str]) -> np.ndarray:
        numbers = [_number(cell) for cell in row[2 : 2 + 3 * len(labels)]]
        numbers += [math.nan] * (3 * len(labels) - len(numbers))
        return np.array(numbers).reshape(len(labels), 3) * scale

    return Reading(
        frames=len(rows),
        rate_hz=float(header["DataRate"]),
        units=header["Units"],
        labels=labels,
        first_frame=int(rows[0][0]),
        first_mm=coordinates(rows[0]),
        last_mm=coordinates(rows[-1]),
    )


def _nexus_csv_reading(path: Path) -> Reading:
    """A Vicon Nexus CSV read from its raw text: the ``Trajectories`` title, the rate line, the
    marker names (each over three columns from the third), ``Frame,Sub Frame,X,Y,Z,...``, the
    units line, then the rows up to the first blank line (the section's end)."""
    lines = path.read_text(encoding="utf-8-sig").splitlines()
    assert _cells(lines[0], ",")[0] == "Trajectories"
    names = _cells(lines[2], ",")
    labels = [cell for cell in names[2:] if cell]
    assert [names.index(label) for label in labels] == list(range(2, 2 + 3 * len(labels), 3))
    assert _cells(lines[3], ",")[:5] == ["Frame", "Sub Frame", "X", "Y", "Z"]
    (units,) = {cell for cell in _cells(lines[4], ",") if cell}
    end = next((i for i, line in enumerate(lines[5:], 5) if not any(_cells(line, ","))), None)
    rows = [_cells(line, ",") for line in lines[5:end]]
    scale = _SCALE_TO_MM[units]

    def coordinates(row: list[str]) -> np.ndarray:
        numbers = [_number(cell) for cell in row[2 : 2 + 3 * len(labels)]]
        numbers += [math.nan] * (3 * len(labels) - len(numbers))
        return np.array(numbers).reshape(len(labels), 3) * scale

    return Reading(
        frames=len(rows),
        rate_hz=float(_cells(lines[1], ",")[0]),
        units=units,
        labels=labels,
        first_frame=int(rows[0][0]),
        first_mm=coordinates(rows[0]),
        last_mm=coordinates(rows[-1]),
    )


def _reading(path: Path) -> Reading:
    if path.suffix == ".c3d":
        return _ezc3d_reading(path)
    return _nexus_csv_reading(path) if path.suffix == ".csv" else _trc_reading(path)


def _message(template: str, path: Path) -> str:
    labels = ", ".join(_reading(path).labels) if "{labels}" in template else ""
    return template.format(path=path, labels=labels)


# --------------------------------------------------------------------------- the table


def test_the_table_holds_every_file_of_the_corpus_and_sources_names_each():
    files = {p.name for p in REAL.iterdir() if p.name not in ("SOURCES.md", ".gitattributes")}
    assert files == set(CORPUS)
    sources = (REAL / "SOURCES.md").read_text(encoding="utf-8")
    for name in CORPUS:
        assert f"| `{name}` |" in sources, f"{name} has no row in SOURCES.md"
        row = next(line for line in sources.splitlines() if line.startswith(f"| `{name}` |"))
        digest = hashlib.sha256((REAL / name).read_bytes()).hexdigest()
        assert row.endswith(f"| `{digest}` |"), f"{name}: its sha256 is not SOURCES.md's"
    for path in REAL.iterdir():
        assert path.stat().st_size < 1_000_000, f"{path.name} is over 1 MB"


@pytest.mark.parametrize("name", C3D_FILES)
def test_c3d_reads_as_ezc3d_reads_it(name):
    path = REAL / name
    capture, truth = read_capture(path), _ezc3d_reading(path)
    assert (capture.format, capture.n_frames, capture.rate_hz) == (
        "c3d",
        truth.frames,
        truth.rate_hz,
    )
    prefix = CORPUS[name].prefix
    assert (capture.units, capture.first_frame, capture.prefix) == (
        truth.units,
        truth.first_frame,
        prefix,
    )
    shared = f"{prefix}:" if prefix else ""
    assert all(label.startswith(shared) for label in truth.labels)
    assert list(capture.labels) == [label[len(shared) :] for label in truth.labels]
    np.testing.assert_allclose(capture.points_mm[0], truth.first_mm, rtol=0, atol=1e-6)
    np.testing.assert_allclose(capture.points_mm[-1], truth.last_mm, rtol=0, atol=1e-6)


def _reads_as_its_text_says(path: Path, file_format: str, truth) -> None:
    """The reader's capture of ``path`` equals the raw text's reading ``truth``."""
    capture = read_capture(path)
    assert (capture.format, capture.n_frames, capture.rate_hz) == (
        file_format,
        truth.frames,
        truth.rate_hz,
    )
    assert (capture.units, capture.first_frame) == (truth.units, truth.first_frame)
    assert list(capture.labels) == truth.labels
    np.testing.assert_allclose(capture.points_mm[0], truth.first_mm, rtol=0, atol=1e-6)
    np.testing.assert_allclose(capture.points_mm[-1], truth.last_mm, rtol=0, atol=1e-6)


@pytest.mark.parametrize("name", TRC_FILES)
def test_trc_reads_as_its_text_says(name):
    _reads_as_its_text_says(REAL / name, "trc", _trc_reading(REAL / name))


@pytest.mark.parametrize("name", NEXUS_CSV_FILES)
def test_nexus_csv_reads_as_its_text_says(name):
    _reads_as_its_text_says(REAL / name, "csv", _nexus_csv_reading(REAL / name))


@pytest.mark.parametrize("name", REFUSED_ON_READING)
def test_refusals_on_reading_are_the_exact_line(capfd, name):
    path = REAL / name
    expected = _message(CORPUS[name].read, path)
    with pytest.raises(InputError) as caught:
        read_capture(path)
    assert str(caught.value) == expected
    line = refused(capfd, ["inspect", path], names=(path,), inputs=(path,))
    assert line == f"waistmodel inspect: error: {expected}"


@pytest.mark.parametrize("name", READ_FILES)
def test_waist_markers_found_or_the_exact_reason(name):
    """The corner and sacral layouts are found by their labels; files without waist markers say
    why."""
    path, row = REAL / name, CORPUS[name]
    result = inspect_file(path)
    assert result["waist_markers"] == row.waist
    if row.waist is None:
        assert result["waist_note"] == _message(row.waist_note or _NONE_FOUND, path)
    else:
        assert result["waist_layout"] == row.pelvis and result["waist_note"] is None


def test_opencap_waist_markers_map_by_name():
    path = REAL / "opencap_walk.trc"
    mapping = {
        "front_left": "L.ASIS_study",
        "front_right": "r.ASIS_study",
        "back_left": "L.PSIS_study",
        "back_right": "r.PSIS_study",
    }
    result = inspect_file(path, mapping=mapping)
    assert result["waist_markers"] == mapping and result["waist_layout"] == "corners"
    assert result["missing_fraction"] == dict.fromkeys(mapping, 0.0)


def test_two_subjects_map_one_of_them():
    """The advice of the two-subject refusal works: mapping one player's corners reads them,
    and that player's legs and trunk give the vertical."""
    path = REAL / "ezc3d_two_subjects_tennis_serve.c3d"
    mapping = {role: f"Derrick:{label}" for role, label in CORNERS.items()}
    result = inspect_file(path, mapping=mapping)
    assert result["waist_markers"] == mapping and result["pelvis_layout"] == "corners"
    assert result["prefix"] is None  # two prefixes: the labels are kept whole
    assert result["up_lab"] == "+z" and "pelvis markers' plane" in result["up_source"]


def _inspect_json(capfd, path: Path) -> dict:
    status, out, err, _ = cli(capfd, ["inspect", path, "--json"])
    assert status == 0, err
    return json.loads(out)


@pytest.mark.parametrize("name", READ_FILES)
def test_pelvis_layout(capfd, name):
    report = _inspect_json(capfd, REAL / name)
    assert report["pelvis_layout"] == CORPUS[name].pelvis


@pytest.mark.parametrize("name", [n for n in READ_FILES if CORPUS[n].up])
def test_vertical(capfd, name):
    report = _inspect_json(capfd, REAL / name)
    assert report["up_lab"] == CORPUS[name].up, report["up_note"]
    assert report["up_source"] and report["up_note"] is None


def test_walking_moves_least_sideways_and_that_is_not_counted():
    """Vicon's walking trial: the pelvis centre moves least along y (sideways), the plane, the
    ankles and the trunk all say +z. Least motion is no witness for walking, so it cannot veto
    the anatomy: with the waist markers alone, the plane and the pelvis height decide."""
    path = REAL / "vicon_nexus_1.8.2_walking_opensim.c3d"
    report = inspect_file(path)
    assert report["up_lab"] == "+z"
    assert report["up_source"] == (
        "pelvis markers' plane; leg markers below; trunk/head markers above; C3D POINT:Y_SCREEN"
    )
    capture = read_capture(path)
    waist = [capture.labels.index(label) for label in CORNERS.values()]
    alone = dataclasses.replace(
        capture,
        labels=tuple(capture.labels[i] for i in waist),
        points_mm=capture.points_mm[:, waist],
        up_hint=None,
    )
    found = decide_up(alone, dict(CORNERS), {})
    assert (found.lab, found.source) == ("+z", "pelvis markers' plane; pelvis height 1048 mm")


@pytest.mark.parametrize("name", INGESTED)
def test_ingest_outcome(capfd, tmp_path, name):
    path, row = REAL / name, CORPUS[name]
    out = tmp_path / "out"
    if row.ingest == OK:
        status, _, err, _ = cli(capfd, ["ingest", path, "--out", out])
        assert status == 0, err
        assert (out / "pelvis.parquet").is_file()
    else:
        line = refused(
            capfd, ["ingest", path, "--out", out], names=(path,), out=out, inputs=(path,)
        )
        assert line == f"waistmodel ingest: error: {_message(row.ingest, path)}"


def test_every_row_states_its_outcome():
    """No row waits for later work: each file that reads has its ingest outcome, and each file
    without waist markers is one whose vertical nothing decides."""
    for name, row in CORPUS.items():
        assert (row.ingest is None) == bool(row.read), name
        assert (row.waist is None) == (row.pelvis is None), name


# --------------------------------------------------------------------------- repeated labels


def test_repeated_leg_labels_are_named_by_inspect(tmp_path):
    """RANK/RKNE/LANK/LKNE twice in one file (a marker set applied twice): the leg roles are
    left out, and inspect says which label is given twice instead of a bare "none found"."""
    labels = [*CORNERS.values(), "LKNE", "RKNE", "LANK", "RANK", "LKNE", "RKNE", "LANK", "RANK"]
    rng = np.random.default_rng(3)
    path = write_c3d(tmp_path / "twice.c3d", labels, rng.uniform(100, 900, (20, len(labels), 3)))
    result = inspect_file(path)
    assert result["leg_markers"] == {}
    assert result["repeated_labels"] == {"LKNE": 2, "RKNE": 2, "LANK": 2, "RANK": 2}
    for role, label in (("left_knee", "LKNE"), ("right_ankle", "RANK")):
        assert f"{role}: '{label}' is given 2 times in the file" in result["leg_note"]
    assert "leg markers:   none found (" in result["text"]
    assert "repeated labels: LKNE (2 times), RKNE (2 times)" in result["text"]


def test_two_labels_for_one_leg_role_and_missing_roles_are_named(tmp_path):
    labels = [*CORNERS.values(), "LKNE", "L_KNEE", "RKNE", "LANK", "RANK"]
    rng = np.random.default_rng(4)
    path = write_c3d(tmp_path / "two.c3d", labels, rng.uniform(100, 900, (20, len(labels), 3)))
    result = inspect_file(path)
    assert result["leg_markers"] == {
        "right_knee": "RKNE",
        "left_ankle": "LANK",
        "right_ankle": "RANK",
    }
    assert "left_knee: labels LKNE, L_KNEE all match it" in result["leg_note"]
    assert "no label for left_hip (LFTC/LGT/LGTR/LHIP/LTROC)" in result["leg_note"]
    assert result["repeated_labels"] == {}
