"""Marker-file readers (C3D, TRC, CSV), waist/leg marker finding and ``waistmodel inspect``.

Synthetic files are written here (C3D with ezc3d, TRC and CSV as text) with known coordinates;
``tests/data`` holds small cuts of files written by other software (see its LICENSES.md).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import ezc3d
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from helpers import expect_error
from waistmodel.cli import main
from waistmodel.errors import InputError
from waistmodel.ingest.capture import Capture
from waistmodel.ingest.inspect import inspect_file
from waistmodel.ingest.readers import find_leg_markers, find_waist_markers, read_capture
from waistmodel.labels import normalise_label, split_prefix, strip_prefixes

DATA = Path(__file__).parent / "data"
CORNERS = ["LASI", "RASI", "LPSI", "RPSI"]
CROSS = ["WaistFront", "WaistBack", "WaistLeft", "WaistRight"]


def known_points(n_frames: int, n_markers: int) -> np.ndarray:
    """Coordinates with a unique, exactly representable value per (frame, marker, axis)."""
    frame = np.arange(n_frames)[:, None, None]
    marker = np.arange(n_markers)[None, :, None]
    axis = np.arange(3)[None, None, :]
    return 100.0 * (marker + 1) + 0.25 * frame + 1000.0 * axis + 1.0


# --------------------------------------------------------------------------- writers


def write_c3d(
    path: Path,
    labels,
    points: np.ndarray,
    *,
    rate_hz: float = 100.0,
    units: str = "mm",
    residuals: np.ndarray | None = None,
    first_frame: int | None = None,
    groups: dict[str, list[str]] | None = None,
) -> Path:
    """Write points (n_frames, n_markers, 3) with NaN where missing (residual -1) using ezc3d."""
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [rate_hz]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = list(labels)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = [units]
    for name, values in (groups or {}).items():
        c3d.add_parameter("POINT", name, values)
    n_frames, n_markers = points.shape[:2]
    data = np.ones((4, n_markers, n_frames))
    data[:3] = np.nan_to_num(points).transpose(2, 1, 0)
    c3d["data"]["points"] = data
    if residuals is None:
        residuals = np.where(np.isnan(points[..., 0]), -1.0, 0.5).T[None]
    c3d["data"]["meta_points"]["residuals"] = residuals
    if first_frame is not None:
        c3d["header"]["points"]["first_frame"] = first_frame
    c3d.write(str(path))
    return path


def patch_bytes(path: Path, old: bytes, new: bytes) -> None:
    blob = path.read_bytes()
    assert blob.count(old) == 1 and len(old) == len(new)
    path.write_bytes(blob.replace(old, new))


def trc_text(
    labels,
    points: np.ndarray,
    *,
    rate: str = "100.00",
    units: str = "mm",
    num_frames: str | None = None,
    num_markers: str | None = None,
    start_frame: int = 1,
    time_start: float = 0.0,
    time_format: str = "{:.3f}",
    extra_column: str | None = None,
    missing: str = "",
    trailing_tab: bool = False,
    blank_line: bool = True,
    pad: bool = False,
    newline: str = "\n",
    keys: tuple[str, ...] | None = None,
) -> str:
    """A TRC file's text in the Cortex layout; NaN samples written as ``missing`` cells."""
    n_frames, n_markers = points.shape[:2]
    keys = keys or (
        "DataRate",
        "CameraRate",
        "NumFrames",
        "NumMarkers",
        "Units",
        "OrigDataRate",
        "OrigDataStartFrame",
        "OrigNumFrames",
    )
    values = {
        "DataRate": rate,
        "CameraRate": rate,
        "NumFrames": num_frames if num_frames is not None else str(n_frames),
        "NumMarkers": num_markers if num_markers is not None else str(n_markers),
        "Units": units,
        "OrigDataRate": rate,
        "OrigDataStartFrame": str(start_frame),
        "OrigNumFrames": str(n_frames),
    }
    cell = (lambda v: f"  {v} ") if pad else (lambda v: v)
    lead = ["Frame#", "Time"] + ([extra_column] if extra_column else [])
    lines = [
        "PathFileType\t4\t(X/Y/Z)\ttrial.trc",
        "\t".join(keys),
        "\t".join(cell(values.get(k, "")) for k in keys),
        "\t".join(lead) + "\t" + "".join(f"{name}\t\t\t" for name in labels),
        "\t" * len(lead) + "".join(f"X{i}\tY{i}\tZ{i}\t" for i in range(1, n_markers + 1)),
    ]
    if blank_line:
        lines.append("")
    period = 1.0 / float(rate)
    for f in range(n_frames):
        cells = [str(start_frame + f), time_format.format(time_start + f * period)]
        if extra_column:
            cells.append(str(1_700_000_000_000 + 5 * f))
        for m in range(n_markers):
            xyz = points[f, m]
            cells += [missing] * 3 if np.isnan(xyz).any() else [f"{v:.5f}" for v in xyz]
        lines.append("\t".join(cells) + ("\t" if trailing_tab else ""))
    return newline.join(lines) + newline


def csv_text(labels, points, *, time_s=None, sep=",", style="_x", unit_suffix="", frames=None):
    header, columns = [], []
    if frames is not None:
        header.append("frame")
        columns.append([str(f) for f in frames])
    if time_s is not None:
        header.append("time")
        columns.append([f"{t:.6f}" for t in time_s])
    for m, name in enumerate(labels):
        for a, axis in enumerate("xyz"):
            header.append(f"{name}.{axis.upper()}" if style == ".X" else f"{name}_{axis}")
            header[-1] += unit_suffix
            columns.append(["" if np.isnan(v) else repr(float(v)) for v in points[:, m, a]])
    rows = [sep.join(header)] + [sep.join(row) for row in zip(*columns, strict=True)]
    return "\n".join(rows) + "\n"


# --------------------------------------------------------------------------- C3D


def test_c3d_round_trip_labels_rate_units_frames(tmp_path):
    points = known_points(30, 5)
    labels = [*CORNERS, "LKNE"]
    path = write_c3d(tmp_path / "a.c3d", labels, points, rate_hz=150.0, first_frame=99)
    capture = read_capture(path)
    assert isinstance(capture, Capture)
    assert capture.format == "c3d" and capture.units == "mm" and capture.rate_hz == 150.0
    assert capture.labels == tuple(labels) and capture.prefix is None
    assert capture.first_frame == 100  # ezc3d's 0-based 99 is the file's 1-based 100
    assert capture.points_mm.shape == (30, 5, 3) and capture.points_mm.dtype == np.float64
    assert capture.points_mm.flags.c_contiguous
    np.testing.assert_allclose(capture.points_mm, points, rtol=1e-6)
    np.testing.assert_allclose(capture.time_s, np.arange(30) / 150.0)
    assert capture.duration_s == pytest.approx(30 / 150.0)  # frames / rate, as standing time


def test_c3d_negative_residual_is_missing_whatever_the_coordinates(tmp_path):
    points = known_points(10, 4)
    residuals = np.full((1, 4, 10), 0.5)
    residuals[0, 1, 3:6] = -1.0  # coordinates stay finite in the data, residual says invalid
    points[7, 2] = 0.0  # 0,0,0 with a valid residual: another reader's way of saying missing
    path = write_c3d(tmp_path / "a.c3d", CORNERS, points, residuals=residuals)
    capture = read_capture(path)
    assert np.isnan(capture.points_mm[3:6, 1]).all()
    assert np.isnan(capture.points_mm[7, 2]).all()
    assert (
        np.isfinite(capture.points_mm[:3, 1]).all() and np.isfinite(capture.points_mm[6, 1]).all()
    )
    assert (capture.points_mm[np.isfinite(capture.points_mm)] != 0).all()


@pytest.mark.parametrize(
    ("written", "patched", "scale", "raw"),
    [
        ("mmXX", b"mm\x00\x00", 1.0, "mm"),
        ("mmYY", b"mm  ", 1.0, "mm"),
        ("m", None, 1000.0, "m"),
        ("cm", None, 10.0, "cm"),
    ],
)
def test_c3d_units_padded_or_metres(tmp_path, written, patched, scale, raw):
    points = known_points(5, 4) / 1000.0
    path = write_c3d(tmp_path / "a.c3d", CORNERS, points, units=written)
    if patched is not None:
        patch_bytes(path, written.encode(), patched)
    capture = read_capture(path)
    assert capture.units == raw
    np.testing.assert_allclose(capture.points_mm, points * scale, rtol=1e-6)


@pytest.mark.parametrize(("units", "problem"), [("", "units missing"), ("inch", "unknown")])
def test_c3d_units_missing_or_unknown(tmp_path, units, problem):
    path = write_c3d(tmp_path / "a.c3d", CORNERS, known_points(5, 4), units=units)
    with expect_error(path, problem, "POINT:UNITS"):
        read_capture(path)


def test_c3d_drops_angles_forces_moments_powers_and_modelled_markers(tmp_path):
    labels = [
        "Sub07:LASIS",
        "Sub07:RASIS",
        "Sub07:LPSIS",
        "Sub07:RPSIS",
        "Sub07:LHipAngles",
        "Sub07:LGroundReactionForce",
        "Sub07:LKneeMoment",
        "Sub07:LHipPower",
        "Sub07:LASI",
        "Sub07:CentreOfMass",
        "*36",
    ]
    points = known_points(6, len(labels))
    points[:, 5] = np.nan  # force outputs missing, as Nexus writes them
    groups = {
        "ANGLES": ["Sub07:LHipAngles"],
        "FORCES": ["Sub07:LGroundReactionForce"],
        "MOMENTS": ["Sub07:LKneeMoment"],
        "POWERS": ["Sub07:LHipPower"],
        "MODELED_MARKERS": ["Sub07:LASI"],
        "COM": ["Sub07:CentreOfMass"],
        "TYPE_GROUPS": ["COM", "COM"],
    }
    path = write_c3d(tmp_path / "a.c3d", labels, points, groups=groups)
    capture = read_capture(path)
    assert capture.labels == ("LASIS", "RASIS", "LPSIS", "RPSIS", "*36")
    assert capture.prefix == "Sub07"
    np.testing.assert_allclose(capture.marker("*36"), points[:, 10], rtol=1e-6)
    # the modelled LASI is gone, so the real LASIS is the only front-left candidate
    assert find_waist_markers(capture)["front_left"] == "LASIS"


def test_c3d_more_than_255_labels(tmp_path):
    labels = [f"M{i}" for i in range(300)]
    points = known_points(3, 300)
    capture = read_capture(write_c3d(tmp_path / "a.c3d", labels, points))
    assert capture.labels == tuple(labels)
    np.testing.assert_allclose(capture.marker("M299"), points[:, 299], rtol=1e-6)


def test_c3d_without_points_is_no_marker_data(tmp_path):
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c3d["parameters"]["ANALOG"]["RATE"]["value"] = [1000.0]
    c3d["parameters"]["ANALOG"]["LABELS"]["value"] = ["AccX", "AccY"]
    c3d["data"]["analogs"] = np.zeros((1, 2, 500))
    del c3d["data"]["rotations"]  # ezc3d cannot write rotations without point frames
    path = tmp_path / "imu.c3d"
    c3d.write(str(path))
    with expect_error(path, "no marker data"):
        read_capture(path)


def test_c3d_with_only_model_outputs_is_no_marker_data(tmp_path):
    path = write_c3d(
        tmp_path / "a.c3d", ["LHipAngles"], known_points(4, 1), groups={"ANGLES": ["LHipAngles"]}
    )
    with expect_error(path, "no marker data"):
        read_capture(path)


def test_c3d_truncated_is_refused(tmp_path):
    path = write_c3d(tmp_path / "a.c3d", CORNERS, known_points(400, 4))
    blob = path.read_bytes()
    path.write_bytes(blob[: len(blob) * 2 // 3])
    with expect_error(path, "truncated", "400 frames"):
        read_capture(path)
    path.write_bytes(blob[:700])
    with expect_error(path, "truncated"):
        read_capture(path)


def test_c3d_header_frame_word_disagreeing_with_point_frames_reads_point_frames(tmp_path):
    """The header's last-frame word is a stale 16-bit copy: POINT:FRAMES decides (C3D spec,
    ezc3d); more frames claimed than the data hold is a truncated file (tests/test_c3d_frames)."""
    path = write_c3d(tmp_path / "a.c3d", CORNERS, known_points(10, 4))
    blob = bytearray(path.read_bytes())
    blob[8:10] = (65000).to_bytes(2, "little")  # header word 5: last frame
    path.write_bytes(bytes(blob))
    capture = read_capture(path)
    assert capture.n_frames == 10
    assert any("POINT:FRAMES decides" in note for note in capture.notes)


def test_c3d_corrupt_or_wrong_format(tmp_path):
    junk = tmp_path / "junk.c3d"
    junk.write_bytes(bytes(range(256)) * 8)
    with expect_error(junk, "not a C3D"):
        read_capture(junk)
    trc = tmp_path / "text.c3d"
    trc.write_text(trc_text(CORNERS, known_points(3, 4)))
    with expect_error(trc, "not a C3D", "TRC"):
        read_capture(trc)


def test_c3d_parameter_section_corrupt(tmp_path):
    path = write_c3d(tmp_path / "a.c3d", CORNERS, known_points(10, 4))
    blob = bytearray(path.read_bytes())
    blob[512 + 4 : 512 + 64] = b"\x7f" * 60  # garble the parameter records
    path.write_bytes(bytes(blob))
    with pytest.raises(InputError) as info:
        read_capture(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_c3d_rate_given_must_agree(tmp_path):
    path = write_c3d(tmp_path / "a.c3d", CORNERS, known_points(5, 4), rate_hz=100.0)
    assert read_capture(path, rate_hz=100.0).rate_hz == 100.0
    with expect_error(path, "100 Hz", "120 Hz"):
        read_capture(path, rate_hz=120.0)


# --------------------------------------------------------------------------- TRC


def test_trc_cortex_layout_empty_cells_crlf_trailing_tabs_padding(tmp_path):
    points = known_points(12, 4)
    points[4:7, 2] = np.nan
    text = trc_text(
        CORNERS,
        points,
        num_frames="   999",
        num_markers="  77",
        trailing_tab=True,
        pad=True,
        newline="\r\n",
    )
    path = tmp_path / "cortex.trc"
    path.write_bytes(text.encode())
    capture = read_capture(path)
    assert capture.format == "trc" and capture.units == "mm" and capture.rate_hz == 100.0
    assert capture.labels == tuple(CORNERS) and capture.n_frames == 12  # not NumFrames 999
    assert np.isnan(capture.points_mm[4:7, 2]).all()
    mask = np.isnan(points)
    np.testing.assert_allclose(capture.points_mm[~mask], points[~mask])


def test_trc_opensim_zeros_and_metres(tmp_path):
    points = known_points(8, 4) / 1000.0
    points[2, 0] = np.nan
    text = trc_text(CORNERS, points, units="m", missing="0", blank_line=False)
    path = tmp_path / "opensim.trc"
    path.write_text(text)
    capture = read_capture(path)
    assert capture.units == "m"
    assert np.isnan(capture.points_mm[2, 0]).all()
    np.testing.assert_allclose(capture.points_mm[3], points[3] * 1000.0, rtol=1e-9)


def test_trc_nokov_timestamp_column_sentinel_and_gb18030(tmp_path):
    names = ["腰前", "腰后", "腰左", "腰右"]
    points = known_points(6, 4)
    points[1, 3] = np.nan
    text = trc_text(names, points, extra_column="TimeStamp", missing="9999999.000000")
    path = tmp_path / "nokov.trc"
    path.write_bytes(text.encode("gb18030"))
    capture = read_capture(path)
    assert capture.labels == tuple(names)
    assert np.isnan(capture.points_mm[1, 3]).all()
    np.testing.assert_allclose(capture.points_mm[0], points[0])
    mapping = dict(zip(["front", "back", "left", "right"], names, strict=True))
    assert find_waist_markers(capture, mapping) == mapping


def test_trc_utf8_bom_and_pose2sim_layout(tmp_path):
    labels = ["Hip", "RHip", "LHip", "Neck"]
    points = known_points(5, 4) / 1000.0
    keys = ("DataRate", "CameraRate", "NumFrames", "NumMarkers", "Units")
    text = trc_text(labels, points, rate="30", units="m", keys=keys, blank_line=False)
    path = tmp_path / "pose2sim.trc"
    path.write_bytes(b"\xef\xbb\xbf" + text.encode())
    capture = read_capture(path)
    assert capture.labels == tuple(labels) and capture.rate_hz == 30.0
    np.testing.assert_allclose(capture.points_mm, points * 1000.0, rtol=1e-9)


def test_trc_rate_from_datarate_not_the_rounded_time_column(tmp_path):
    points = known_points(300, 4)
    path = tmp_path / "150.trc"
    path.write_text(trc_text(CORNERS, points, rate="150.00", time_format="{:.3f}"))
    capture = read_capture(path)
    assert capture.rate_hz == 150.0
    np.testing.assert_allclose(np.diff(capture.time_s), 1 / 150.0, rtol=1e-12)
    naive = 1.0 / np.median(np.diff(np.round(np.arange(300) / 150.0, 3)))
    assert abs(naive - 150.0) > 5  # what reading the Time column would have given


@pytest.mark.parametrize("start", [1 / 100.0, -0.5])
def test_trc_time_starts_where_the_file_says(tmp_path, start):
    path = tmp_path / "t.trc"
    path.write_text(trc_text(CORNERS, known_points(4, 4), time_start=start, start_frame=185))
    capture = read_capture(path)
    assert capture.first_frame == 185
    np.testing.assert_allclose(capture.time_s, start + np.arange(4) / 100.0, atol=1e-9)


def test_trc_whitespace_separated_rows(tmp_path):
    points = known_points(4, 4)
    lines = trc_text(CORNERS, points).splitlines()
    lines[6:] = [" ".join(line.split("\t")) for line in lines[6:]]
    path = tmp_path / "spaces.trc"
    path.write_text("\n".join(lines) + "\n")
    np.testing.assert_allclose(read_capture(path).points_mm, points)
    lines[8] = " ".join(lines[8].split()[:9])
    path.write_text("\n".join(lines) + "\n")
    with expect_error(path, "row 9", "9 cells"):
        read_capture(path)


def test_trc_rows_with_and_without_trailing_tab(tmp_path):
    points = known_points(5, 4)
    lines = trc_text(CORNERS, points).splitlines()
    lines[8] += "\t\t"  # one row longer than the first
    path = tmp_path / "ragged.trc"
    path.write_text("\n".join(lines) + "\n")
    np.testing.assert_allclose(read_capture(path).points_mm, points)


def test_trc_header_incomplete(tmp_path):
    path = tmp_path / "h.trc"
    path.write_text("PathFileType\t4\t(X/Y/Z)\tx.trc\nDataRate\tUnits\n100\tmm\n")
    with expect_error(path, "header incomplete", "found 3"):
        read_capture(path)


def test_trc_names_without_empty_cells(tmp_path):
    text = trc_text(CORNERS, known_points(3, 4)).splitlines()
    text[3] = "Frame#\tTime\t" + "\t".join(CORNERS)
    path = tmp_path / "compact.trc"
    path.write_text("\n".join(text) + "\n")
    assert read_capture(path).labels == tuple(CORNERS)


def test_trc_short_row_names_the_row(tmp_path):
    lines = trc_text(CORNERS, known_points(10, 4)).splitlines()
    lines[9] = "\t".join(lines[9].split("\t")[:7])  # data row 4 (file line 10) cut short
    path = tmp_path / "short.trc"
    path.write_text("\n".join(lines) + "\n")
    with expect_error(path, "row 10", "7 cells", "14"):
        read_capture(path)


def test_trc_non_numeric_cell_names_row_and_column(tmp_path):
    lines = trc_text(CORNERS, known_points(5, 4)).splitlines()
    cells = lines[8].split("\t")
    cells[4] = "abc"
    lines[8] = "\t".join(cells)
    path = tmp_path / "bad.trc"
    path.write_text("\n".join(lines) + "\n")
    with expect_error(path, "row 9", "column 5", "abc"):
        read_capture(path)


@pytest.mark.parametrize(
    ("change", "words"),
    [
        (("mm", "furlong"), ("unknown", "furlong")),
        (("\tmm\t", "\t\t"), ("units missing",)),
        (("100.00\t100.00", "abc\tabc"), ("no frame rate", "DataRate")),
    ],
)
def test_trc_header_problems(tmp_path, change, words):
    text = trc_text(CORNERS, known_points(3, 4))
    lines = text.split("\n")
    lines[2] = lines[2].replace(*change, 1)
    path = tmp_path / "h.trc"
    path.write_text("\n".join(lines))
    with expect_error(path, *words):
        read_capture(path)


def test_trc_rate_missing_but_given(tmp_path):
    lines = trc_text(CORNERS, known_points(3, 4)).split("\n")
    lines[2] = lines[2].replace("100.00", "", 1)
    path = tmp_path / "h.trc"
    path.write_text("\n".join(lines))
    assert read_capture(path, rate_hz=100.0).rate_hz == 100.0


def test_trc_wrong_format_and_empty(tmp_path):
    csv = tmp_path / "a.trc"
    csv.write_text(csv_text(CORNERS, known_points(3, 4), time_s=np.arange(3) / 100))
    with expect_error(csv, "not a TRC", "CSV"):
        read_capture(csv)
    blank = tmp_path / "blank.trc"
    blank.write_text("\n\n  \n")
    with expect_error(blank, "empty"):
        read_capture(blank)
    binary = tmp_path / "bin.trc"
    write_c3d(tmp_path / "x.c3d", CORNERS, known_points(3, 4))
    binary.write_bytes((tmp_path / "x.c3d").read_bytes())
    with expect_error(binary, "not a TRC", "C3D"):
        read_capture(binary)
    header_only = tmp_path / "header.trc"
    header_only.write_text("\n".join(trc_text(CORNERS, known_points(1, 4)).split("\n")[:6]))
    with expect_error(header_only, "no data rows"):
        read_capture(header_only)


# --------------------------------------------------------------------------- CSV


@pytest.mark.parametrize(("sep", "style"), [(",", "_x"), (";", ".X"), ("\t", "_x"), ("\t", ".X")])
def test_csv_layouts(tmp_path, sep, style):
    points = known_points(20, 4)
    points[5, 1] = np.nan
    time_s = np.arange(20) / 50.0
    path = tmp_path / "a.csv"
    path.write_text(csv_text(CORNERS, points, time_s=time_s, sep=sep, style=style))
    capture = read_capture(path)
    assert capture.format == "csv" and capture.units == "mm"
    assert capture.labels == tuple(CORNERS) and capture.rate_hz == pytest.approx(50.0)
    np.testing.assert_allclose(capture.time_s, time_s)
    assert np.isnan(capture.points_mm[5, 1]).all()
    mask = np.isnan(points)
    np.testing.assert_allclose(capture.points_mm[~mask], points[~mask])


def test_csv_rate_from_rounded_times(tmp_path):
    time_s = np.round(np.arange(2000) / 120.0, 6)  # printed with 6 decimals
    path = tmp_path / "r.csv"
    path.write_text(csv_text(CORNERS, known_points(2000, 4), time_s=time_s))
    capture = read_capture(path)
    assert capture.rate_hz == 120.0
    np.testing.assert_array_equal(capture.time_s, time_s)  # the file's own times


def test_csv_decimal_comma_with_semicolons(tmp_path):
    path = tmp_path / "eu.csv"
    path.write_text("Time;LASI_x;LASI_y;LASI_z\n0,00;1,5;2,5;3,5\n0,01;1,25;;\n")
    capture = read_capture(path)
    np.testing.assert_allclose(capture.points_mm[0, 0], [1.5, 2.5, 3.5])
    assert np.isnan(capture.points_mm[1, 0]).all() and capture.rate_hz == pytest.approx(100.0)


def test_csv_units_by_comment_or_suffix(tmp_path):
    points = known_points(4, 4) / 1000.0
    time_s = np.arange(4) / 100.0
    commented = tmp_path / "m.csv"
    commented.write_text("# units: m\n" + csv_text(CORNERS, points, time_s=time_s))
    suffixed = tmp_path / "suffix.csv"
    suffixed.write_text(csv_text(CORNERS, points, time_s=time_s, unit_suffix="_m"))
    for path in (commented, suffixed):
        capture = read_capture(path)
        assert capture.units == "m" and capture.labels == tuple(CORNERS)
        np.testing.assert_allclose(capture.points_mm, points * 1000.0, rtol=1e-9)
    plain = tmp_path / "mm.csv"
    plain.write_text(csv_text(CORNERS, points, time_s=time_s))
    assert read_capture(plain).units == "mm"  # the default


def test_csv_unit_problems(tmp_path):
    points, time_s = known_points(3, 4), np.arange(3) / 100.0
    unknown = tmp_path / "inch.csv"
    unknown.write_text("# units: inch\n" + csv_text(CORNERS, points, time_s=time_s))
    with expect_error(unknown, "unknown", "inch"):
        read_capture(unknown)
    clash = tmp_path / "clash.csv"
    clash.write_text("# units: m\n" + csv_text(CORNERS, points, time_s=time_s, unit_suffix="_mm"))
    with expect_error(clash, "contradicts"):
        read_capture(clash)
    mixed = tmp_path / "mixed.csv"
    mixed.write_text("time,A_x_mm,A_y_mm,A_z_m\n0,1,2,3\n0.01,1,2,3\n")
    with expect_error(mixed, "mix units"):
        read_capture(mixed)


def test_csv_frame_column_and_rate(tmp_path):
    points = known_points(6, 4)
    path = tmp_path / "frames.csv"
    path.write_text(csv_text(CORNERS, points, frames=range(41, 47)))
    with expect_error(path, "no time column", "--rate"):
        read_capture(path)
    capture = read_capture(path, rate_hz=200.0)
    assert capture.first_frame == 41 and capture.rate_hz == 200.0
    np.testing.assert_allclose(capture.time_s, np.arange(6) / 200.0)


def test_csv_zeros_are_missing_and_rate_must_agree(tmp_path):
    points = known_points(5, 4)
    points[2, 3] = 0.0
    path = tmp_path / "z.csv"
    path.write_text(csv_text(CORNERS, points, time_s=np.arange(5) / 100.0))
    capture = read_capture(path)
    assert np.isnan(capture.points_mm[2, 3]).all()
    with expect_error(path, "100 Hz", "250 Hz"):
        read_capture(path, rate_hz=250.0)


def test_csv_bad_content(tmp_path):
    incomplete = tmp_path / "xy.csv"
    incomplete.write_text("time,LASI_x,LASI_y\n0,1,2\n")
    with expect_error(incomplete, "LASI", "needs x, y and z"):
        read_capture(incomplete)
    no_markers = tmp_path / "none.csv"
    no_markers.write_text("time,speed\n0,1\n")
    with expect_error(no_markers, "no marker data"):
        read_capture(no_markers)
    text = tmp_path / "text.csv"
    text.write_text("time,LASI_x,LASI_y,LASI_z\n0,1,2,3\n0.01,1,oops,3\n")
    with expect_error(text, "row 3", "oops"):
        read_capture(text)
    backwards = tmp_path / "back.csv"
    backwards.write_text("time,LASI_x,LASI_y,LASI_z\n0.02,1,2,3\n0.01,1,2,3\n")
    with expect_error(backwards, "time does not increase"):
        read_capture(backwards)
    trc = tmp_path / "trc.csv"
    trc.write_text(trc_text(CORNERS, known_points(3, 4)))
    with expect_error(trc, "not a CSV", "TRC"):
        read_capture(trc)
    header_only = tmp_path / "header.csv"
    header_only.write_text("time,LASI_x,LASI_y,LASI_z\n")
    with expect_error(header_only, "no data rows"):
        read_capture(header_only)


@settings(max_examples=25, deadline=None)
@given(
    st.integers(min_value=1, max_value=6),
    st.integers(min_value=2, max_value=25),
    st.integers(min_value=0, max_value=2**31),
)
def test_csv_round_trip_property(n_markers, n_frames, seed):
    import tempfile

    rng = np.random.default_rng(seed)
    points = rng.uniform(-2000, 2000, (n_frames, n_markers, 3))
    points[rng.random((n_frames, n_markers)) < 0.2] = np.nan
    labels = [f"M{m}" for m in range(n_markers)]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "p.csv"
        path.write_text(csv_text(labels, points, time_s=np.arange(n_frames) / 100.0))
        capture = read_capture(path)
    np.testing.assert_array_equal(np.isnan(capture.points_mm), np.isnan(points))
    mask = np.isfinite(points)
    np.testing.assert_allclose(capture.points_mm[mask], points[mask], rtol=1e-12)


# --------------------------------------------------------------------------- any format


def test_unknown_extension_missing_empty_and_bad_rate(tmp_path):
    other = tmp_path / "trial.xlsx"
    other.write_text("x")
    with expect_error(other, "unknown extension", ".c3d", ".trc", ".csv"):
        read_capture(other)
    with expect_error(tmp_path / "nope.c3d", "not found"):
        read_capture(tmp_path / "nope.c3d")
    for name in ("e.c3d", "e.trc", "e.csv"):
        empty = tmp_path / name
        empty.write_bytes(b"")
        with expect_error(empty, "empty file"):
            read_capture(empty)
    with expect_error(tmp_path, "not a file"):
        read_capture(tmp_path)
    with expect_error(None, "rate_hz", "positive"):
        read_capture(tmp_path / "x.csv", rate_hz=-5)


def test_upper_case_extension(tmp_path):
    path = write_c3d(tmp_path / "a.c3d", CORNERS, known_points(3, 4))
    upper = path.rename(tmp_path / "A.C3D")
    assert read_capture(upper).labels == tuple(CORNERS)


# --------------------------------------------------------------------------- labels


def test_label_helpers():
    assert split_prefix("Sub07:LASI") == ("Sub07", "LASI")
    assert split_prefix(":LASI") == (None, ":LASI")
    assert normalise_label("Sub01:l asis") == normalise_label("L.ASIS") == "LASIS"
    assert strip_prefixes(["A:x", "B:y"]) == (("A:x", "B:y"), None)  # two subjects: kept whole
    exact = ["LASI", "LASI", "RASI", "LPSI", "RPSI"]  # the same label twice in a file
    with expect_error("markers", "'LASI' and 'LASI'"):
        find_waist_markers(exact)


@pytest.mark.parametrize(
    "labels",
    [
        ["LASI", "RASI", "LPSI", "RPSI"],
        ["LASIS", "RASIS", "LPSIS", "RPSIS"],
        ["L_IAS", "R_IAS", "L_IPS", "R_IPS"],
        ["l asis", "r asis", "l psis", "r psis"],
        ["L.ASIS", "R-ASIS", "lpsi", "RPSI"],
    ],
)
def test_corner_aliases(labels):
    found = find_waist_markers([*labels, "*36", "LKNE"])
    assert list(found) == ["front_left", "front_right", "back_left", "back_right"]
    assert list(found.values()) == labels


@pytest.mark.parametrize(
    "labels",
    [
        ["FRONT", "BACK", "LEFT", "RIGHT"],
        ["WaistFront", "WaistBack", "WaistLeft", "WaistRight"],
        ["waist_front", "waist_back", "waist_left", "waist_right"],
        ["FrontWaist", "BackWaist", "LeftWaist", "RightWaist"],
        ["WAISTF", "WAISTB", "WAISTL", "WAISTR"],
    ],
)
def test_cross_aliases(labels):
    found = find_waist_markers(labels)
    assert found == dict(zip(["front", "back", "left", "right"], labels, strict=True))


def test_cross_layout_wins_when_both_are_complete():
    assert "front" in find_waist_markers([*CORNERS, *CROSS])


def test_explicit_mapping_wins_and_completes_by_alias():
    labels = ["LASI", "RASI", "LPSI", "RPSI", "PelvisL"]
    assert find_waist_markers(labels, {"front_left": "PelvisL"})["front_left"] == "PelvisL"
    full = {"front": "LASI", "back": "RPSI", "left": "PelvisL", "right": "RASI"}
    assert find_waist_markers(labels, full) == full
    # a prefixed mapping label finds the prefix-free label of the capture
    assert find_waist_markers(CORNERS, {"front_left": "Sub09:LASI"})["front_left"] == "LASI"


def test_mapping_errors():
    with expect_error("trial.c3d", "'LTHI'", "not in the file", "LASI, RASI"):
        find_waist_markers(CORNERS, {"front_left": "LTHI"}, source="trial.c3d")
    with expect_error("markers", "unknown waist role", "middle"):
        find_waist_markers(CORNERS, {"middle": "LASI"})
    with expect_error("markers", "mixes"):
        find_waist_markers(CORNERS, {"front": "LASI", "back_left": "LPSI"})
    with expect_error("markers", "two waist roles"):
        find_waist_markers(CORNERS, {"front_left": "LASI", "front_right": "LASI"})


def test_no_waist_markers_lists_labels_and_how_to_map():
    with expect_error("markers", "no waist markers found", "LTHI, RTHI", "--markers", "sheet"):
        find_waist_markers(["LTHI", "RTHI", "*1"])
    with expect_error("markers", "incomplete", "missing back_right (RPSI/RPSIS/R_IPS)"):
        find_waist_markers(["LASI", "RASI", "LPSI"])
    with expect_error("markers", "missing left (LEFT/WAIST_LEFT/WAISTL)"):
        find_waist_markers(["FRONT", "BACK", "RIGHT"])


def test_duplicates_are_refused_and_unlabelled_never_match(tmp_path):
    labels = ["Sub01:LASI", "LASI", "Sub01:RASI", "Sub01:LPSI", "Sub01:RPSI"]
    path = write_c3d(tmp_path / "dup.c3d", labels, known_points(3, 5))
    capture = read_capture(path)
    assert capture.prefix is None  # stripping would have made two labels 'LASI'
    with expect_error(path, "'Sub01:LASI' and 'LASI'", "front_left", "--markers"):
        find_waist_markers(capture)
    with expect_error("markers", "'LASIS' and 'L_IAS'"):
        find_waist_markers(["LASIS", "L_IAS", "RASI", "LPSI", "RPSI"])
    with expect_error("markers", "no waist markers found"):
        find_waist_markers(["*LASI", "*RASI", "*LPSI", "*RPSI", "Unlabeled 3"])


def test_leg_markers():
    labels = ["LGTR", "R_FTC", "LKNE", "RKNEE", "L_FAL", "RLMAL", "LTOE", "LHIP"]
    found = find_leg_markers(labels)
    assert "left_hip" not in found  # LGTR and LHIP: ambiguous, left out
    assert found == {
        "right_hip": "R_FTC",
        "left_knee": "LKNE",
        "right_knee": "RKNEE",
        "left_ankle": "L_FAL",
        "right_ankle": "RLMAL",
    }
    assert find_leg_markers(["LASI"]) == {}


def test_find_waist_markers_checks_its_argument():
    with expect_error(None, "capture_or_labels"):
        find_waist_markers("LASI")


# --------------------------------------------------------------------------- inspect


def test_inspect_contract_and_missing_fraction(tmp_path):
    points = known_points(40, 5)
    points[:10, 1] = np.nan  # RASI missing for a quarter of the trial
    labels = ["Sub03:LASI", "Sub03:RASI", "Sub03:LPSI", "Sub03:RPSI", "Sub03:LKNE"]
    path = write_c3d(tmp_path / "a.c3d", labels, points, rate_hz=100.0)
    result = inspect_file(path)
    for key in ("format", "rate_hz", "n_frames", "units", "labels", "waist_markers", "text"):
        assert key in result
    assert result["format"] == "c3d" and result["n_frames"] == 40 and result["units"] == "mm"
    assert result["labels"] == ["LASI", "RASI", "LPSI", "RPSI", "LKNE"]
    assert result["prefix"] == "Sub03" and result["first_frame"] == 1
    assert result["waist_markers"]["front_right"] == "RASI"
    assert result["missing_fraction"]["front_right"] == pytest.approx(0.25)
    assert result["missing_fraction"]["front_left"] == 0.0
    assert result["leg_markers"] == {"left_knee": "LKNE"}
    assert result["duration_s"] == pytest.approx(0.40)  # 40 frames at 100 Hz
    assert "front_right=RASI (25.0% missing)" in result["text"]


def test_inspect_reports_no_waist_markers_without_failing(tmp_path):
    path = write_c3d(tmp_path / "a.c3d", ["A", "B"], known_points(3, 2))
    result = inspect_file(path)
    assert result["waist_markers"] is None and result["missing_fraction"] is None
    assert "A, B" in result["waist_note"] and "none found" in result["text"]
    with expect_error(path, "'X'", "not in the file"):
        inspect_file(path, mapping={"front": "X"})
    mapping = {"front": "A", "back": "B", "left": "A", "right": "B"}
    with expect_error(path, "two waist roles"):
        inspect_file(path, mapping=mapping)


def test_cli_inspect_json_and_errors(tmp_path, capsys):
    path = write_c3d(tmp_path / "a.c3d", CORNERS, known_points(5, 4))
    assert main(["inspect", str(path), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["waist_markers"]["back_left"] == "LPSI" and "text" not in printed
    assert main(["inspect", str(path)]) == 0
    assert "waist markers (corners)" in capsys.readouterr().out
    bad = tmp_path / "bad.trc"
    bad.write_text("hello\n")
    assert main(["inspect", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(bad) in err and "not a TRC" in err
    assert main(["inspect", str(path), "--markers", "front=LASI,back=NOPE"]) == 2
    assert "NOPE" in capsys.readouterr().err


# --------------------------------------------------------------------------- real files


def test_real_vicon_nexus_c3d():
    """A Vicon Nexus 2.14 export (gaitalytics test data, cut to 80 frames; see LICENSES.md)."""
    path = DATA / "vicon_nexus_treadmill_80frames.c3d"
    capture = read_capture(path)
    assert capture.rate_hz == 100.0 and capture.units == "mm"
    assert capture.n_frames == 80 and capture.first_frame == 45  # TRIAL:ACTUAL_START_FIELD 45
    assert len(capture.labels) == 62  # 124 points less 62 angles/forces/moments/powers/models
    for dropped in ("LHipAngles", "LGroundReactionForce", "LHipPower", "LASI", "RPSI"):
        assert dropped not in capture.labels
    assert find_waist_markers(capture) == {
        "front_left": "LASIS",
        "front_right": "RASIS",
        "back_left": "LPSIS",
        "back_right": "RPSIS",
    }
    np.testing.assert_allclose(
        capture.marker("LASIS")[0], [127.12242889, -150.80792236, 975.59661865], atol=1e-6
    )
    # the file's NaN samples (residual -1) belong to the dropped force outputs only
    assert np.isfinite(capture.points_mm).all()
    raw = ezc3d.c3d(str(path))
    assert np.isnan(raw["data"]["points"][:3]).any()


def test_real_motion_analysis_cortex_trc():
    """A Motion Analysis Cortex export (OpenSim JAM example data, 6 rows; see LICENSES.md)."""
    path = DATA / "motion_analysis_cortex_overground_6frames.trc"
    capture = read_capture(path)
    assert capture.rate_hz == 200.0 and capture.units == "mm"
    assert capture.n_frames == 6  # the header still says NumFrames 515
    assert len(capture.labels) == 40 and capture.labels[13] == "R.ASIS"
    np.testing.assert_allclose(capture.marker("R.ASIS")[0], [-1619.242, 906.837, -108.034])
    np.testing.assert_allclose(capture.marker("L.MT5")[5], [-1610.580, 21.425, -366.322])
    np.testing.assert_allclose(capture.time_s, np.arange(6) * 0.005)
    assert np.isfinite(capture.points_mm).all()  # these rows have no missing samples
    assert find_waist_markers(capture) == {
        "front_left": "L.ASIS",
        "front_right": "R.ASIS",
        "back_left": "L.PSIS",
        "back_right": "R.PSIS",
    }
    assert find_leg_markers(capture)["right_ankle"] == "R.Ankle"


def test_real_files_inspect_text():
    for path in sorted(DATA.glob("*.c3d")) + sorted(DATA.glob("*.trc")):
        result = inspect_file(path)
        assert result["waist_layout"] == "corners" and math.isfinite(result["duration_s"])
