"""Real files as they come: the quirks of exports from other labs' software, one test each.

Each file is written here the way the software in question writes it (C3D with ezc3d, then its
parameter records edited at the byte level where ezc3d cannot write the quirk; TRC and CSV as
text): a Vicon static trial with its PROCESSING group written twice, a C3D in MIPS number format,
a rotation-only C3D, analog offsets split over OFFSET and OFFSET2 or short of the channels, a
Kaydara TRC whose rows end in a tab and a space, a CSV whose time column is rounded to 3
decimals, semicolon CSVs with decimal commas (first data row empty, Excel's ``sep=;`` line),
a comma-separated CSV with decimal commas, the Vicon/CMU waist names LFWT/RFWT/LBWT/RBWT, a
standing trial whose waist marker is missing in its last frame, and binary garbage named .c3d.
The README's "Inputs" section lists each of them.
"""

from __future__ import annotations

import dataclasses
import json
import re
import struct
import subprocess
import sys
from pathlib import Path

import ezc3d
import numpy as np
import pyarrow.parquet as pq
import pytest

from c3dfiles import (
    Record,
    c3d_records,
    c3d_with_records,
    group_id,
    parameter_body,
    points_of,
    write_c3d,
)
from helpers import expect_error  # one-line InputError naming the file and words
from waistmodel.cli import main
from waistmodel.demo.writers import write_trial
from waistmodel.ingest.inspect import inspect_file
from waistmodel.ingest.readers import find_waist_markers, read_capture

CORNERS = ["LASI", "RASI", "LPSI", "RPSI"]
WAISTMODEL = Path(sys.executable).with_name("waistmodel")


# --------------------------------------------------------------------------- C3D quirks


def test_c3d_with_the_processing_group_written_twice_reads_as_the_original(tmp_path):
    """Vicon Nexus writes the PROCESSING group (subject measurements) twice in some Plug-in Gait
    static trials: ezc3d keeps the last copy; the markers are those of the file."""
    points = points_of(120, 4)
    original = write_c3d(
        tmp_path / "static.c3d",
        CORNERS,
        points,
        extra={("PROCESSING", "Bodymass"): [71.5], ("PROCESSING", "LLegLength"): [905.0]},
    )
    records = c3d_records(original.read_bytes())
    processing = group_id(records, "PROCESSING")
    copies = [dataclasses.replace(r) for r in records if abs(r.group_id) == processing]
    twice = tmp_path / "static_twice.c3d"
    twice.write_bytes(c3d_with_records(original.read_bytes(), records + copies))

    expected, capture = read_capture(original), read_capture(twice)
    assert (capture.rate_hz, capture.n_frames, capture.labels) == (100.0, 120, tuple(CORNERS))
    np.testing.assert_array_equal(capture.points_mm, expected.points_mm)
    assert expected.notes == () and len(capture.notes) == 1
    assert "PROCESSING" in capture.notes[0] and "twice" in capture.notes[0]
    result = inspect_file(twice)
    assert result["notes"] == list(capture.notes)
    assert "note:" in result["text"] and "PROCESSING" in result["text"]


def test_vicon_nexus_file_with_its_processing_group_repeated_reads_as_the_original(tmp_path):
    """The vendor's own parameter section (tests/data), PROCESSING repeated right after itself."""
    source = Path(__file__).parent / "data" / "vicon_nexus_treadmill_80frames.c3d"
    blob = source.read_bytes()
    records = c3d_records(blob)
    processing = group_id(records, "PROCESSING")
    where = max(i for i, r in enumerate(records) if abs(r.group_id) == processing) + 1
    copies = [dataclasses.replace(r) for r in records if abs(r.group_id) == processing]
    path = tmp_path / "static.c3d"
    path.write_bytes(c3d_with_records(blob, records[:where] + copies + records[where:]))
    expected, capture = read_capture(source), read_capture(path)
    assert (capture.rate_hz, capture.n_frames, capture.first_frame) == (100.0, 80, 45)
    assert capture.labels == expected.labels
    np.testing.assert_array_equal(capture.points_mm, expected.points_mm)
    assert ["PROCESSING" in note for note in capture.notes] == [True]


def test_c3d_repeated_parameter_in_a_group_ezc3d_reads_is_refused_when_the_copies_differ(
    tmp_path,
):
    """A second POINT:RATE would silently win in ezc3d: two different copies are refused, two
    equal ones are not."""
    original = write_c3d(tmp_path / "a.c3d", CORNERS, points_of(30, 4), rate_hz=100.0)
    records = c3d_records(original.read_bytes())
    point = group_id(records, "POINT")
    rate = next(r for r in records if r.group_id == point and r.name == "RATE")
    same = tmp_path / "same.c3d"
    same.write_bytes(c3d_with_records(original.read_bytes(), [*records, dataclasses.replace(rate)]))
    assert read_capture(same).rate_hz == 100.0
    other = dataclasses.replace(rate, body=parameter_body(4, (), struct.pack("<f", 120.0)))
    differ = tmp_path / "differ.c3d"
    differ.write_bytes(c3d_with_records(original.read_bytes(), [*records, other]))
    with expect_error(differ, "corrupt", "POINT:RATE", "twice"):
        read_capture(differ)


def test_c3d_in_mips_number_format_is_unsupported_not_corrupt(tmp_path):
    path = write_c3d(tmp_path / "sgi.c3d", CORNERS, points_of(10, 4))
    blob = bytearray(path.read_bytes())
    blob[(blob[0] - 1) * 512 + 3] = 86  # the processor type: MIPS (SGI, big-endian)
    path.write_bytes(bytes(blob))
    with expect_error(path, "unsupported", "MIPS", "TRC or CSV") as info:
        read_capture(path)
    message = str(info.value).lower()
    assert "corrupt" not in message and "github" not in message and "issue" not in message


def test_rotation_only_c3d_is_unsupported_content_not_corrupt(tmp_path):
    """ezc3d's rotation extension: a file of segment rotations and no marker point."""
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [85.0]
    c3d["data"]["points"] = np.zeros((4, 0, 50))
    c3d["data"]["rotations"] = np.tile(np.eye(4)[:, :, None, None], (1, 1, 3, 50))
    path = tmp_path / "rotations.c3d"
    c3d.write(str(path))
    with expect_error(path, "no marker data", "3 rotations", "unsupported") as info:
        read_capture(path)
    assert "corrupt" not in str(info.value)


def _analog_c3d(path: Path, offsets: list[list[int]]) -> Path:
    """A C3D with 3 analog channels whose ANALOG:OFFSET values are split as ``offsets`` (OFFSET,
    OFFSET2, ...: how files with more than 255 channels continue a parameter)."""
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = CORNERS
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    c3d["parameters"]["ANALOG"]["RATE"]["value"] = [1000.0]
    c3d["parameters"]["ANALOG"]["LABELS"]["value"] = ["EMG1", "EMG2", "EMG3"]
    data = np.ones((4, 4, 20))
    data[:3] = points_of(20, 4).transpose(2, 1, 0)
    c3d["data"]["points"] = data
    c3d["data"]["analogs"] = np.zeros((1, 3, 200))
    c3d.write(str(path))
    records = c3d_records(path.read_bytes())
    analog = group_id(records, "ANALOG")
    kept = [r for r in records if not (r.group_id == analog and r.name == "OFFSET")]
    at = next(i for i, r in enumerate(kept) if r.group_id == analog and r.name == "SCALE") + 1
    for k, values in enumerate(offsets):
        body = parameter_body(2, (len(values),), struct.pack(f"<{len(values)}h", *values))
        name = "OFFSET" if k == 0 else f"OFFSET{k + 1}"
        kept.insert(at + k, Record(len(name), analog, name, body))
    path.write_bytes(c3d_with_records(path.read_bytes(), kept))
    return path


def test_c3d_analog_offsets_continued_in_offset2_are_read(tmp_path):
    path = _analog_c3d(tmp_path / "split.c3d", [[0, 0], [0]])
    capture = read_capture(path)
    assert capture.n_frames == 20 and capture.labels == tuple(CORNERS)
    np.testing.assert_allclose(capture.points_mm, points_of(20, 4), atol=1e-3)


def test_c3d_analog_offsets_short_of_the_channels_are_unsupported_not_corrupt(tmp_path):
    path = _analog_c3d(tmp_path / "short.c3d", [[0]])
    with expect_error(path, "unsupported", "ANALOG:OFFSET", "1 value", "3 analog channels"):
        read_capture(path)


@pytest.mark.parametrize(
    ("group", "name", "body"),
    [
        ("ANALOG", "OFFSET", parameter_body(4, (3,), struct.pack("<3f", 0.0, 0.0, 0.0))),
        ("POINT", "RATE", parameter_body(2, (), struct.pack("<h", 100))),
    ],
)
def test_c3d_parameter_in_another_number_type_is_unsupported_not_corrupt(
    tmp_path, group, name, body
):
    """Analog offsets written as floats, a frame rate as an integer: valid C3D, but ezc3d reads
    each parameter as one number type only."""
    path = _analog_c3d(tmp_path / "typed.c3d", [[0, 0, 0]])
    records = c3d_records(path.read_bytes())
    owner = group_id(records, group)
    for record in records:
        if record.group_id == owner and record.name == name:
            record.body = body
    path.write_bytes(c3d_with_records(path.read_bytes(), records))
    with expect_error(path, "unsupported C3D variant", name, "TRC or CSV") as info:
        read_capture(path)
    assert "corrupt" not in str(info.value)


def test_ezc3d_requests_to_open_an_issue_are_not_passed_on(tmp_path):
    """What ezc3d raises for a variant it lacks, as a user would see it."""
    from waistmodel.ingest.c3d import _ezc3d_refusal

    path = tmp_path / "a.c3d"
    said = "Type 5 is not supported yet, please open an Issue on github for support"
    message = str(_ezc3d_refusal(path, RuntimeError(said)))
    assert message.startswith(f"{path}: unsupported C3D variant") and "Type 5" in message
    assert "github" not in message.lower() and "issue" not in message.lower()
    assert "corrupt" in str(_ezc3d_refusal(path, OSError("Bad c3d formatting")))


def test_binary_garbage_named_c3d_is_not_called_a_text_file(tmp_path):
    garbage = tmp_path / "garbage.c3d"
    garbage.write_bytes(np.random.default_rng(3).integers(1, 256, 4096, dtype=np.uint8).tobytes())
    with expect_error(garbage, "not a C3D file", "binary") as info:
        read_capture(garbage)
    assert "text" not in str(info.value)
    text = tmp_path / "notes.c3d"
    text.write_text("subject,trial\nS01,1\n" * 40)
    with expect_error(text, "not a C3D file", "text file"):
        read_capture(text)
    for name in ("garbage.csv", "garbage.trc"):
        renamed = tmp_path / name
        renamed.write_bytes(garbage.read_bytes())
        with expect_error(renamed, "binary data"):
            read_capture(renamed)


# --------------------------------------------------------------------------- TRC


def kaydara_trc(points: np.ndarray, labels, rate: float = 120.0) -> str:
    """A TRC as Kaydara MotionBuilder writes it: CRLF rows ending in a tab and a space, a missing
    sample written as cells holding a space."""
    n, m = points.shape[:2]
    lines = [
        "PathFileType\t4\t(X/Y/Z)\ttake.trc\t ",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame"
        "\tOrigNumFrames\t ",
        f"{rate:.2f}\t{rate:.2f}\t{n}\t{m}\tmm\t{rate:.2f}\t1\t{n}\t ",
        "Frame#\tTime\t" + "".join(f"{label}\t\t\t" for label in labels) + " ",
        "\t\t" + "".join(f"X{i}\tY{i}\tZ{i}\t" for i in range(1, m + 1)) + " ",
        "",
    ]
    for f in range(n):
        cells = [str(f + 1), f"{f / rate:.5f}"]
        for k in range(m):
            cells += [" "] * 3 if np.isnan(points[f, k, 0]) else [f"{v:.5f}" for v in points[f, k]]
        lines.append("\t".join(cells) + "\t ")
    return "\r\n".join(lines) + "\r\n"


def test_kaydara_trc_cells_of_spaces_are_missing_values(tmp_path):
    points = points_of(240, 5)
    points[10:14, 2] = np.nan  # LPSI lost for four frames
    points[-1, 4] = np.nan  # the last marker, last frame: the row ends in spaces
    path = tmp_path / "take.trc"
    path.write_bytes(kaydara_trc(points, [*CORNERS, "LKNE"]).encode())
    capture = read_capture(path)
    assert (capture.rate_hz, capture.n_frames, capture.units) == (120.0, 240, "mm")
    assert capture.labels == (*CORNERS, "LKNE")
    np.testing.assert_array_equal(np.isnan(capture.points_mm), np.isnan(points))
    known = ~np.isnan(points)
    np.testing.assert_allclose(capture.points_mm[known], points[known])


def test_trc_cell_that_is_not_a_number_is_named_by_row_and_column(tmp_path):
    points = points_of(50, 4)
    lines = kaydara_trc(points, CORNERS).split("\r\n")
    row = 6 + 20  # the 21st data row: line 27 of the file
    cells = lines[row].split("\t")
    cells[5] = "12,5.0"
    lines[row] = "\t".join(cells)
    path = tmp_path / "bad.trc"
    path.write_bytes("\r\n".join(lines).encode())
    with expect_error(path, "row 27", "column 6", "'12,5.0' is not a number"):
        read_capture(path)


# --------------------------------------------------------------------------- CSV


def rounded_clock_csv(path: Path, rate: float, decimals: int, n: int) -> Path:
    points = points_of(n, 4)
    header = "time," + ",".join(f"{m}_x,{m}_y,{m}_z" for m in CORNERS)
    rows = [
        f"{f / rate:.{decimals}f}," + ",".join(f"{v:.5f}" for v in points[f].ravel())
        for f in range(n)
    ]
    path.write_text("\n".join([header, *rows]) + "\n")
    return path


@pytest.mark.parametrize(
    ("rate", "decimals", "n"),
    [(120.0, 3, 2400), (120.0, 3, 37), (148.0, 3, 1500), (59.94, 3, 900), (240.0, 3, 1000)],
)
def test_csv_rate_from_a_rounded_time_column_is_the_true_rate(tmp_path, rate, decimals, n):
    """3 decimals at 120 Hz print steps of 0.008 and 0.009 s: the rate is (frames - 1) / span."""
    path = rounded_clock_csv(tmp_path / "clock.csv", rate, decimals, n)
    capture = read_capture(path)
    assert capture.rate_hz == pytest.approx(rate, abs=1e-9)
    assert capture.n_frames == n
    result = inspect_file(path)
    assert result["rate_hz"] == pytest.approx(rate, abs=1e-9)
    assert result["duration_s"] == pytest.approx(n / rate)


def test_rate_given_wins_over_a_rounded_clock_within_its_rounding(tmp_path):
    """37 frames at 120 Hz printed to 1 ms: the span (0.300 s) is known to 1 ms, so the rate to
    0.4 Hz; a given rate within that is the better figure, one beyond 0.5 % contradicts."""
    path = rounded_clock_csv(tmp_path / "short.csv", 120.0, 3, 37)
    assert read_capture(path, rate_hz=120.0).rate_hz == 120.0
    assert read_capture(path, rate_hz=119.8).rate_hz == 119.8
    with expect_error(path, "120 Hz", "125 Hz was given"):
        read_capture(path, rate_hz=125.0)
    long = rounded_clock_csv(tmp_path / "long.csv", 120.0, 3, 2400)
    assert read_capture(long, rate_hz=120.0).rate_hz == 120.0
    assert read_capture(long, rate_hz=119.8).rate_hz == 120.0  # beyond the rounding: the file's
    with expect_error(long, "120 Hz", "121 Hz was given"):
        read_capture(long, rate_hz=121.0)


def test_semicolon_csv_with_decimal_commas_and_an_empty_first_row(tmp_path):
    path = tmp_path / "eu.csv"
    path.write_text(
        "Time;LASI_x;LASI_y;LASI_z;RASI_x;RASI_y;RASI_z\n"
        "0;;;;;;\n"
        "0,01;-336,02405;12,5;1000;1;2;3\n"
        "0,02;-336,5;12,75;1000,25;1;2;3,5\n"
    )
    capture = read_capture(path)
    assert np.isnan(capture.points_mm[0]).all() and capture.rate_hz == pytest.approx(100.0)
    np.testing.assert_allclose(capture.points_mm[1, 0], [-336.02405, 12.5, 1000.0])
    np.testing.assert_allclose(capture.points_mm[2, :, 2], [1000.25, 3.5])
    assert any("decimal commas" in note for note in capture.notes)


def test_excel_sep_line_names_the_separator(tmp_path):
    path = tmp_path / "excel.csv"
    path.write_bytes(
        "\ufeffsep=;\nTime;LASI_x;LASI_y;LASI_z\n0;1,5;2,5;3,5\n0,01;1,25;2;3\n".encode()
    )
    capture = read_capture(path)
    assert capture.labels == ("LASI",) and capture.rate_hz == pytest.approx(100.0)
    np.testing.assert_allclose(capture.points_mm[:, 0], [[1.5, 2.5, 3.5], [1.25, 2.0, 3.0]])


def test_utf16_csv_as_excel_saves_unicode_text(tmp_path):
    path = tmp_path / "unicode.csv"
    path.write_bytes("Time\tLASI_x\tLASI_y\tLASI_z\n0\t1,5\t2\t3\n0,01\t4\t5\t6\n".encode("utf-16"))
    capture = read_capture(path)
    np.testing.assert_allclose(capture.points_mm[:, 0], [[1.5, 2.0, 3.0], [4.0, 5.0, 6.0]])


def test_comma_separated_csv_with_decimal_commas_says_so(tmp_path):
    path = tmp_path / "commas.csv"
    path.write_text("time,LASI_x,LASI_y,LASI_z\n0,00,1,5,2,5,3,5\n0,01,1,25,2,5,3,5\n")
    with expect_error(path, "row 2", "decimal commas", "semicolons") as info:
        read_capture(path)
    assert "does not increase" not in str(info.value)
    quoted = tmp_path / "quoted.csv"  # quoted cells: the decimal commas are unambiguous
    quoted.write_text('time,LASI_x,LASI_y,LASI_z\n"0,00","1,5","2,5",3\n"0,01","1,25","2,5",4\n')
    capture = read_capture(quoted)
    np.testing.assert_allclose(capture.points_mm[:, 0], [[1.5, 2.5, 3.0], [1.25, 2.5, 4.0]])


def test_csv_rows_ending_in_a_separator_keep_their_columns(tmp_path):
    """An empty cell after the last column is no row label: every value stays in its column."""
    path = tmp_path / "trailing.csv"
    path.write_text("time,LASI_x,LASI_y,LASI_z\n0,1,2,3,\n0.01,4,5,6,\n0.02,7,8,9,\n")
    capture = read_capture(path)
    np.testing.assert_array_equal(capture.time_s, [0.0, 0.01, 0.02])
    np.testing.assert_array_equal(capture.points_mm[:, 0], [[1, 2, 3], [4, 5, 6], [7, 8, 9]])
    extra = tmp_path / "extra.csv"
    extra.write_text("time;LASI_x;LASI_y;LASI_z\n0;1;2;3;4\n")
    with expect_error(extra, "row 2 has 5 cells but the header names 4"):
        read_capture(extra)


# --------------------------------------------------------------------------- names, standing


def test_vicon_cmu_waist_names_are_the_corner_markers():
    labels = ["Sub:LFWT", "Sub:RFWT", "Sub:LBWT", "Sub:RBWT", "Sub:LKNE"]
    assert find_waist_markers(labels) == {
        "front_left": "Sub:LFWT",
        "front_right": "Sub:RFWT",
        "back_left": "Sub:LBWT",
        "back_right": "Sub:RBWT",
    }


#: body-frame offsets (mm) of LASI, RASI, LPSI, RPSI about the pelvis centre
WAIST_OFFSETS = np.array(
    [[110.0, 120.0, -7.5], [110.0, -120.0, -7.5], [-110.0, 45.0, 7.5], [-110.0, -45.0, 7.5]]
)


def standing_points(rate_hz: float, seconds: float) -> np.ndarray:
    """A subject standing still (2 mm of sway), the four waist markers (n, 4, 3), no gap."""
    t = np.arange(round(seconds * rate_hz)) / rate_hz
    centre = np.stack([2.0 * np.sin(0.7 * t), 1.5 * np.cos(0.4 * t), 1000.0 + 0 * t], axis=1)
    return centre[:, None, :] + WAIST_OFFSETS[None]


def test_standing_trial_with_a_waist_marker_missing_in_its_last_frame(capfd, tmp_path):
    """The frame missing LPSI is left out of the standing pose: the subject frame is the one of
    the trial without that frame, and the standing time counts the frames that stand."""
    points = standing_points(50.0, 6.0)
    times = np.arange(points.shape[0]) / 50.0
    gap = points.copy()
    gap[-1, 2] = np.nan
    cut = write_trial(tmp_path / "cut.c3d", times[:-1], CORNERS, points[:-1])
    path = write_trial(tmp_path / "stand.c3d", times, CORNERS, gap)
    assert main(["ingest", str(cut), "--out", str(tmp_path / "cut")]) == 0
    capfd.readouterr()
    assert main(["ingest", str(path), "--out", str(tmp_path / "gap")]) == 0
    out = capfd.readouterr().out
    meta = {
        name: json.loads(pq.read_schema(tmp_path / name / "pelvis.parquet").metadata[b"waistmodel"])
        for name in ("cut", "gap")
    }
    assert meta["gap"]["subject_frame"] == meta["cut"]["subject_frame"]
    assert meta["gap"]["standing_s"] == meta["cut"]["standing_s"]
    standing = pq.read_table(tmp_path / "gap" / "pelvis.parquet")["standing"].to_numpy()
    assert standing.all() and standing.size == points.shape[0] - 1  # the last frame is trimmed
    assert f"standing {(points.shape[0] - 1) / 50.0:.2f} s" in out


def test_front_and_back_markers_that_coincide_are_named_with_the_file(tmp_path):
    from waistmodel.ingest.stage import run_ingest

    points = standing_points(50.0, 4.0)
    points[:, 2:] = points[:, :2] + [0.0, 0.0, 30.0]  # back markers 30 mm above the front ones
    path = write_trial(tmp_path / "same.csv", np.arange(200) / 50.0, CORNERS, points)
    with expect_error(path, "LASI", "LPSI", "coincide"):
        run_ingest(path, tmp_path / "out", up="+z")  # without --up: the vertical is asked for
    assert not (tmp_path / "out").exists()


def test_a_waist_marker_missing_throughout_is_named_with_the_file(tmp_path):
    from waistmodel.ingest.stage import run_ingest

    points = standing_points(50.0, 4.0)
    points[40:, 3] = np.nan  # RPSI lost after 0.8 s, never found again
    path = write_trial(tmp_path / "lost.trc", np.arange(200) / 50.0, CORNERS, points)
    with expect_error(path, "fewer than 2 s", "'RPSI' (back_right)", "80 %"):
        run_ingest(path, tmp_path / "out")


def test_inspect_duration_counts_frames_as_ingest_counts_standing(capfd, tmp_path):
    points = standing_points(100.0, 5.0)
    path = write_trial(tmp_path / "static.trc", np.arange(500) / 100.0, CORNERS, points)
    duration = inspect_file(path)["duration_s"]
    assert duration == pytest.approx(5.0)
    capfd.readouterr()
    assert main(["ingest", str(path), "--out", str(tmp_path / "out")]) == 0
    standing = float(re.search(r"standing (\d+\.\d+) s", capfd.readouterr().out).group(1))
    assert standing == pytest.approx(duration, abs=0.005)


# --------------------------------------------------------------------------- the command line


def test_inspect_into_a_closed_pipe_ends_quietly():
    """``waistmodel inspect FILE | head``: the reader leaves before the text is written."""
    data = Path(__file__).parent / "data" / "vicon_nexus_treadmill_80frames.c3d"
    process = subprocess.Popen(
        [str(WAISTMODEL), "inspect", str(data)], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    process.stdout.close()
    stderr = process.stderr.read().decode()
    assert process.wait(timeout=60) == 0
    assert stderr == "", stderr


def test_inspect_help_names_every_format(capsys):
    with pytest.raises(SystemExit):
        main(["inspect", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for name in ("C3D", "TRC", "CSV", "Motion-BIDS", "_motion.tsv"):
        assert name in text, name
