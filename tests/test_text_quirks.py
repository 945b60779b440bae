"""Text exports of other labs' software, each written here the way that software writes it: the
OpenSim TRC with a tab too many after ``Time``, NaN cells in any letter case, a last line of
tabs, a comma-separated TRC, OptiTrack Motive CSV, Qualisys QTM TSV, and an IMU CSV."""

from __future__ import annotations

import numpy as np
import pytest

from waistmodel.errors import InputError
from waistmodel.ingest.readers import read_capture

RATE_HZ = 60.0
NAMES = ("R.ASIS", "L.ASIS", "V.Sacral")


def _points(n_frames: int, n_markers: int) -> np.ndarray:
    frames = np.arange(n_frames)[:, None, None]
    markers = np.arange(n_markers)[None, :, None]
    axes = np.arange(3)[None, None, :]
    return 0.5 + 0.01 * frames + 0.1 * markers + 0.001 * axes  # metres, distinct everywhere


def _trc_head(names, n_frames, units="m", separator="\t", rate=RATE_HZ) -> list[str]:
    keys = ["DataRate", "CameraRate", "NumFrames", "NumMarkers", "Units", "OrigDataRate"]
    values = [f"{rate:.6f}", f"{rate:.6f}", str(n_frames), str(len(names)), units, f"{rate:.6f}"]
    return [
        separator.join(["PathFileType", "4", "(X/Y/Z)", "trial.trc"]),
        separator.join(keys),
        separator.join(values),
    ]


def opensim_extra_tab_trc(points: np.ndarray, names=NAMES, trailing_tab=False) -> str:
    """As OpenSim's older TRC writer does (``std_walking5_markers.trc``,
    ``subject01_synthetic_marker_data.trc``): an empty cell after ``Time`` on the names line
    and on the X1 Y1 Z1 line, each name followed by one empty cell, the rows without it."""
    n_frames = points.shape[0]
    lines = _trc_head(names, n_frames)
    lines.append("Frame#\tTime\t" + "".join(f"\t{name}\t" for name in names))
    lines.append("\t\t\t" + "\t".join(f"X{k}\tY{k}\tZ{k}" for k in range(1, len(names) + 1)))
    lines.append("")
    for f in range(n_frames):
        cells = [str(f + 1), f"{f / RATE_HZ:g}", *(f"{v:.5g}" for v in points[f].ravel())]
        lines.append("\t".join(cells) + ("\t" if trailing_tab else ""))
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("trailing_tab", [False, True])
def test_opensim_trc_with_a_tab_too_many_after_time_reads_unshifted(tmp_path, trailing_tab):
    points = _points(12, 3)
    path = tmp_path / "subject01_synthetic.trc"
    path.write_text(opensim_extra_tab_trc(points, trailing_tab=trailing_tab))
    capture = read_capture(path)
    assert capture.labels == NAMES
    assert capture.n_frames == 12 and capture.rate_hz == RATE_HZ
    np.testing.assert_allclose(capture.points_mm, points * 1000.0, rtol=1e-4)


def test_an_opensim_trc_whose_last_marker_is_empty_in_every_row_reads_unshifted(tmp_path):
    """Empty cells for a missing marker (as Cortex and Mokka write them) at the end of the rows of
    a names line with a tab too many: the rows end in a tab that is the last marker's."""
    points = _points(10, 3)
    text = opensim_extra_tab_trc(points).splitlines()
    rows = ["\t".join([*line.split("\t")[:-3], "", "", ""]) for line in text[6:]]
    path = tmp_path / "empty_last.trc"
    path.write_text("\n".join(text[:6] + rows) + "\n")
    capture = read_capture(path)
    assert capture.labels == NAMES
    np.testing.assert_allclose(capture.points_mm[:, :2], points[:, :2] * 1000.0, rtol=1e-4)
    assert np.isnan(capture.points_mm[:, 2]).all()


def test_duplicated_separators_in_the_names_line_do_not_shift_the_markers(tmp_path):
    points = _points(8, 3) * 1000
    lines = _trc_head(NAMES, 8, "mm")
    lines.append("Frame#\tTime\t\t\t" + "\t\t".join(NAMES) + "\t\t\t\t")
    lines.append("\t\t" + "\t".join(f"X{k}\tY{k}\tZ{k}" for k in (1, 2, 3)))
    for f in range(8):
        lines.append("\t".join([str(f + 1), f"{f / RATE_HZ:.4f}", *map(str, points[f].ravel())]))
    path = tmp_path / "names.trc"
    path.write_text("\n".join(lines) + "\n")
    capture = read_capture(path)
    assert capture.labels == NAMES
    np.testing.assert_allclose(capture.points_mm, points)


def test_a_row_cut_short_in_an_opensim_trc_is_still_refused(tmp_path):
    text = opensim_extra_tab_trc(_points(12, 3)).splitlines()
    text[9] = "\t".join(text[9].split("\t")[:-2])  # the fourth row loses two cells
    path = tmp_path / "cut.trc"
    path.write_text("\n".join(text) + "\n")
    with pytest.raises(InputError, match=r"row 10 has 9 cells but the header names 11"):
        read_capture(path)


@pytest.mark.parametrize("word", ["NaN", "nan", "Nan", "NAN", "naN", "-nan", "-1.#IND", "1.#QNAN"])
def test_nan_in_any_letter_case_is_a_missing_value_in_a_trc(tmp_path, word):
    points = _points(10, 3)
    text = opensim_extra_tab_trc(points).splitlines()
    cells = text[8].split("\t")  # the third row: marker 2 written as NaN (OpenSim's exampleFormat)
    cells[5:8] = [word] * 3
    text[8] = "\t".join(cells)
    path = tmp_path / "nans.trc"
    path.write_text("\n".join(text) + "\n")
    capture = read_capture(path)
    assert np.isnan(capture.points_mm[2, 1]).all()
    assert np.isfinite(np.delete(capture.points_mm.reshape(-1, 3), 2 * 3 + 1, axis=0)).all()


def test_nan_in_any_letter_case_is_a_missing_value_in_a_csv(tmp_path):
    path = tmp_path / "nans.csv"
    rows = ["time,LASI_x,LASI_y,LASI_z"] + [f"{k / 100:.2f},1,2,3" for k in range(5)]
    rows[3] = "0.02,Nan,NAN,naN"
    path.write_text("\n".join(rows) + "\n")
    capture = read_capture(path)
    assert np.isnan(capture.points_mm[2, 0]).all() and capture.n_frames == 5


def test_a_word_that_is_no_number_is_still_refused_in_a_trc(tmp_path):
    text = opensim_extra_tab_trc(_points(10, 3)).splitlines()
    text[8] = text[8].replace(text[8].split("\t")[4], "nanx", 1)
    path = tmp_path / "word.trc"
    path.write_text("\n".join(text) + "\n")
    with pytest.raises(InputError, match=r"row 9, column 5: 'nanx' is not a number"):
        read_capture(path)


@pytest.mark.parametrize("last", ["\t\t", "\t\t\t\t\t  ", "   "])
def test_a_last_line_of_tabs_or_blanks_is_no_frame(tmp_path, last):
    """Motion Analysis's ``init100.trc``: 120 frames and a last line of two tabs."""
    points = _points(120, 3) * 1000
    lines = _trc_head(NAMES, 120, "mm", rate=120.0)
    lines.append("Frame#\tTime\t" + "".join(f"{name}\t\t\t" for name in NAMES))
    lines.append("\t\t" + "\t".join(f"X{k}\tY{k}\tZ{k}" for k in (1, 2, 3)))
    lines.append("")
    for f in range(120):
        cells = [str(101 + f), f"{f / 120:.3f}", *(f"{v:.5f}" for v in points[f].ravel())]
        lines.append("\t".join(cells))
    path = tmp_path / "init100.trc"
    path.write_text("\n".join(lines) + "\n" + last + "\n")
    capture = read_capture(path)
    assert capture.n_frames == 120 and capture.first_frame == 101
    assert np.isfinite(capture.points_mm).all()


def test_a_comma_separated_trc_reads_its_data_rate(tmp_path):
    """As pyomeca's ``tests/data/markers.trc``: every line comma-separated and padded with
    commas to the width of the widest, a line of commas before the rows."""
    points = _points(20, 3) * 1000
    width = 2 + 3 * 3 + 4
    pad = lambda cells: ",".join(cells + [""] * (width - len(cells)))  # noqa: E731
    lines = [pad(line.split("\t")) for line in _trc_head(NAMES, 652, "mm", rate=100.0)]
    lines.append(pad(["Frame#", "Time", *(c for n in NAMES for c in (n, "", ""))]))
    lines.append(pad(["", "", *(f"{a}{k}" for k in (1, 2, 3) for a in "XYZ")]))
    lines.append("," * (width - 1))
    for f in range(20):
        lines.append(
            ",".join([str(f + 1), f"{f / 100:g}", *(f"{v:.4f}" for v in points[f].ravel())])
        )
    path = tmp_path / "markers.trc"
    path.write_text("\n".join(lines) + "\n")
    capture = read_capture(path)
    assert capture.rate_hz == 100.0 and capture.units == "mm"
    assert capture.labels == NAMES and capture.n_frames == 20
    np.testing.assert_allclose(capture.points_mm, points, atol=1e-4)


def test_a_time_column_that_disagrees_with_the_data_rate_is_refused(tmp_path):
    """opensim-core's ``std_walking5_markers.trc``: DataRate 250 Hz, rows 0.04 s apart."""
    text = opensim_extra_tab_trc(_points(12, 3)).splitlines()
    rows = [line.split("\t") for line in text[6:]]
    for k, cells in enumerate(rows):
        cells[1] = f"{0.04 * k:g}"
    path = tmp_path / "std_walking5.trc"
    path.write_text("\n".join(text[:6] + ["\t".join(c) for c in rows]) + "\n")
    with pytest.raises(InputError, match=r"Time column steps 0.04 s .* DataRate says 60 Hz"):
        read_capture(path)


# --------------------------------------------------------------------------- Motive CSV


def motive_csv(units="Meters", rate="120.000000", with_marker=True, frames=(0, 1, 2, 3)) -> str:
    """An OptiTrack Motive 2.x CSV export (format version 1.23): a rigid body ``Pelvis``
    (rotation, pivot position, mean marker error), its rigid body markers (with marker quality),
    and the labelled markers (``Marker``)."""
    settings = (
        "Format Version,1.23,Take Name,Take 2024-05-02 10.15.00 AM,Take Notes,,"
        f"Capture Frame Rate,{rate},Export Frame Rate,{rate},Capture Start Time,"
        "2024-05-02 10.15.00.123 AM,Capture Start Frame,1000,Total Frames in Take,4,"
        f"Total Exported Frames,4,Rotation Type,Quaternion,Length Units,{units},"
        "Coordinate Space,Global"
    )
    names = ["LASI", "RASI", "SACR"]
    types, labels, ids, kinds, axes = ["Rigid Body"] * 8, ["Pelvis"] * 8, ["1"] * 8, [], []
    kinds += ["Rotation"] * 4 + ["Position"] * 3 + ["Mean Marker Error"]
    axes += ["X", "Y", "Z", "W", "X", "Y", "Z", ""]
    for k, name in enumerate(names):
        types += ["Rigid Body Marker"] * 4
        labels += [f"Pelvis:{name}"] * 4
        ids += [f"1:{k + 1}"] * 4
        kinds += ["Position"] * 3 + ["Marker Quality"]
        axes += ["X", "Y", "Z", ""]
    if with_marker:
        for k, name in enumerate(names[:2]):
            types += ["Marker"] * 3
            labels += [f"Pelvis:{name}"] * 3
            ids += [f"{k + 10}"] * 3
            kinds += ["Position"] * 3
            axes += ["X", "Y", "Z"]
    lines = [settings, ""]
    lines += [",".join(["", title, *row]) for title, row in (("Type", types), ("Name", labels))]
    lines += [",".join(["", "ID", *ids]), ",".join(["", "", *kinds])]
    lines.append(",".join(["Frame", "Time (Seconds)", *axes]))
    for f in frames:
        body = [0, 0, 0, 1, 0.1, 0.9, 0.2, 0.0002]
        solved = [v for k in range(3) for v in (0.1 * k, 0.9, 0.3 + 0.01 * f, 1)]
        measured = [v for k in range(2) for v in (0.1 * k + 0.001, 0.9, 0.3 + 0.01 * f)]
        cells = [str(f), f"{f / float(rate):.6f}", *map(str, body + solved)]
        if with_marker:
            cells += [str(v) for v in measured] if f != 1 else [""] * 6
        lines.append(",".join(cells))
    return "\n".join(lines) + "\n"


def test_a_motive_csv_reads_its_markers_in_mm_at_its_export_rate(tmp_path):
    path = tmp_path / "Take 2024-05-02 10.15.00 AM.csv"
    path.write_text(motive_csv())
    capture = read_capture(path)
    # the labelled markers win over the rigid body's solved ones; SACR only as a body marker
    assert capture.labels == ("LASI", "RASI", "SACR") and capture.prefix == "Pelvis"
    assert capture.rate_hz == 120.0 and capture.units == "Meters" and capture.first_frame == 1
    np.testing.assert_allclose(capture.points_mm[0, 0], [1.0, 900.0, 300.0])
    np.testing.assert_allclose(capture.points_mm[3, 2], [200.0, 900.0, 330.0])
    assert np.isnan(capture.points_mm[1, :2]).all()  # not seen in frame 1
    assert np.isfinite(capture.points_mm[1, 2]).all()
    assert "Motive" in capture.notes[0]


def test_a_motive_csv_in_millimetres_with_a_frame_absent(tmp_path):
    path = tmp_path / "take.csv"
    path.write_text(motive_csv(units="Millimeters", rate="100.000000", frames=(5, 6, 8)))
    capture = read_capture(path)
    assert capture.n_frames == 4 and capture.first_frame == 6 and capture.rate_hz == 100.0
    np.testing.assert_allclose(capture.points_mm[0, 2], [0.2, 0.9, 0.35])
    assert np.isnan(capture.points_mm[2]).all()
    with pytest.raises(InputError, match="the file's rate is 100 Hz"):
        read_capture(path, rate_hz=120.0)


def test_a_motive_csv_of_rigid_bodies_only_says_so(tmp_path):
    text = motive_csv(with_marker=False).splitlines()
    keep = 2 + 8  # Frame, Time and the rigid body's own columns
    path = tmp_path / "bodies.csv"
    path.write_text(
        "\n".join(t if k < 2 else ",".join(t.split(",")[:keep]) for k, t in enumerate(text)) + "\n"
    )
    with pytest.raises(
        InputError, match=r"no marker positions in this Motive CSV export .*'Rigid Body'"
    ):
        read_capture(path)


def test_a_motive_csv_with_unknown_units_is_refused(tmp_path):
    path = tmp_path / "take.csv"
    path.write_text(motive_csv(units="Furlongs"))
    with pytest.raises(InputError, match=r"unknown length units 'Furlongs' \(Length Units"):
        read_capture(path)


# --------------------------------------------------------------------------- QTM TSV


def qtm_tsv(points_mm: np.ndarray, names, columns_line=True, data="3D") -> str:
    """A Qualisys Track Manager 3D TSV export (QTM 2.x: a column names line; 1.x without)."""
    n_frames = points_mm.shape[0]
    lines = [
        f"NO_OF_FRAMES\t{n_frames}",
        "NO_OF_CAMERAS\t8",
        f"NO_OF_MARKERS\t{len(names)}",
        "FREQUENCY\t100",
        "NO_OF_ANALOG\t0",
        "ANALOG_FREQUENCY\t0",
        "DESCRIPTION\t--",
        "TIME_STAMP\t2022-06-03, 10:47:36.627\t94247.45402301",
        f"DATA_INCLUDED\t{data}",
        "MARKER_NAMES\t" + "\t".join(names) + "\t",
        "TRAJECTORY_TYPES\t" + "\t".join(["Measured"] * len(names)),
    ]
    if columns_line:
        lines.append("Frame\tTime\t" + "\t".join(f"{n} {a}" for n in names for a in "XYZ") + "\t")
    for f in range(n_frames):
        values = ["0.000" if np.isnan(v) else f"{v:.3f}" for v in points_mm[f].ravel()]
        lead = [str(f + 1), f"{f / 100:.5f}"] if columns_line else []
        lines.append("\t".join(lead + values) + "\t")
    return "\r\n".join(lines) + "\r\n"


@pytest.mark.parametrize("columns_line", [True, False])
def test_a_qtm_tsv_reads_its_marker_names_frequency_and_mm(tmp_path, columns_line):
    names = ["L_IAS", "R_IAS", "L_IPS", "R_IPS"]
    points = _points(30, 4) * 1000
    points[4, 2] = np.nan  # QTM writes 0.000 0.000 0.000 for a marker not seen
    path = tmp_path / "twist_0001.tsv"
    path.write_text(qtm_tsv(points, names, columns_line), newline="")
    capture = read_capture(path)
    assert capture.labels == tuple(names) and capture.rate_hz == 100.0
    assert capture.n_frames == 30 and capture.format == "tsv"
    np.testing.assert_allclose(capture.points_mm, points, atol=1e-3)


def test_a_qtm_tsv_of_6d_data_is_refused(tmp_path):
    path = tmp_path / "bodies.tsv"
    path.write_text(qtm_tsv(_points(5, 1) * 1000, ["Body"], data="6D"))
    with pytest.raises(InputError, match=r"QTM TSV export of '6D' data, not 3D"):
        read_capture(path)


def test_a_tsv_that_is_neither_bids_nor_qtm_says_what_is_read(tmp_path):
    path = tmp_path / "table.tsv"
    path.write_text("time\tLASI_x\n0\t1\n")
    with pytest.raises(InputError, match=r"unknown extension '.tsv'.*QTM 3D export"):
        read_capture(path)


# --------------------------------------------------------------------------- IMU CSV


def test_an_imu_csv_says_it_holds_no_marker_positions_and_what_to_do(tmp_path):
    """As APDM's Format=7 export writes one: sensor ids and names, then the channel names."""
    sensors = [
        [str(5718 + k), "", "", name] + [""] * 10 for k, name in enumerate(["Lumbar", "Chest"])
    ]
    channel = ["Accelerometer", "", "", "Gyroscope", "", "", "Magnetometer", "", "", "Barometer"]
    channel += ["Orientation", "", "", ""]
    axes = ["X", "Y", "Z"] * 3 + ["", "S", "X", "Y", "Z"]
    lines = [
        ",".join(["Format=7", *sensors[0], *sensors[1]]),
        ",".join(["Time", *channel, *channel]),
        ",".join(["", *axes, *axes]),
        "1550879504438281," + ",".join(["0.1"] * 28),
    ]
    path = tmp_path / "apdm.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError) as caught:
        read_capture(path)
    message = str(caught.value)
    assert "no marker positions (an IMU export? columns of acceleration, angular rate" in message
    assert message.endswith(
        "export them from the motion capture system (C3D, TRC, or a CSV of "
        "<marker>_x/_y/_z columns)"
    )
    assert "\n" not in message


def test_a_csv_without_coordinate_columns_names_its_columns_and_what_to_do(tmp_path):
    path = tmp_path / "table.csv"
    path.write_text(
        "time," + ",".join(f"c{k}" for k in range(40)) + "\n0," + ",".join("1" * 40) + "\n"
    )
    with pytest.raises(InputError) as caught:
        read_capture(path)
    message = str(caught.value)
    assert "none of its 41 columns ('time', 'c0', 'c1', 'c2', 'c3', 'c4', …)" in message
    assert message.endswith("name the coordinate columns so, or export C3D or TRC")


# --------------------------------------------------------------------------- memory


def test_the_pelvis_stage_low_passes_the_waist_markers_it_picks_out_of_the_capture(tmp_path):
    """The waist markers are taken out of a capture of more markers (the copy the pelvis stage
    filters in place, one column at a time): the result is the zero-lag Butterworth of each
    coordinate, as scipy gives it for the whole array."""
    from scipy.signal import butter, sosfiltfilt

    from waistmodel.ingest.pelvis import compute_pelvis
    from waistmodel.ingest.readers import find_leg_markers, find_waist_markers
    from waistmodel.ingest.stage import stage_settings

    rate, n = 100.0, 800
    t = np.arange(n) / rate
    names = ["LTHI", "LASI", "RKNE", "RASI", "LPSI", "RPSI"]
    offsets = np.array([[40, 150, -300], [110, 120, 0], [50, -100, -500], [110, -120, 0]])
    offsets = np.vstack([offsets, [[-110, 45, 15], [-110, -45, 15]]])
    phase = 2 * np.pi * np.clip(t - 3.0, 0, None) / 3.0
    centre = np.stack([60 * np.sin(phase), 80 * (1 - np.cos(phase)), 950 + 0 * t], axis=1)
    wobble = 2.0 * np.sin(2 * np.pi * 20 * t)[:, None, None]  # removed by the 6 Hz filter
    points = centre[:, None, :] + offsets[None] + wobble
    header = "time," + ",".join(f"{m}_{a}" for m in names for a in "xyz")
    rows = [f"{t[f]:.2f}," + ",".join(f"{v:.6f}" for v in points[f].ravel()) for f in range(n)]
    path = tmp_path / "trial.csv"
    path.write_text("\n".join([header, *rows]) + "\n")
    capture = read_capture(path)
    settings = stage_settings("ingest", None)
    roles = find_waist_markers(capture)
    result = compute_pelvis(capture, roles, find_leg_markers(capture.labels), None, settings)
    order = [capture.labels.index(roles[r]) for r in roles]
    raw = capture.points_mm[:, order].reshape(n, -1)
    sos = butter(settings["filter_order_total"] // 2, settings["lowpass_hz"], fs=rate, output="sos")
    expected = sosfiltfilt(sos, raw, axis=0, padlen=min(3 * (2 * len(sos) + 1), n - 1))
    np.testing.assert_array_equal(result.waist_mm.reshape(n, -1), expected)
    assert not np.allclose(result.waist_mm.reshape(n, -1), raw, atol=0.5)


def test_a_trc_whose_coordinate_line_has_no_cells_under_frame_and_time(tmp_path):
    """A hand-made TRC (opensim-core's futureOrientationInverseKinematics.trc): one cell per
    marker on the names line, and the X1 Y1 Z1 line starting at once, without the two cells of
    Frame# and Time: the markers keep their names and their columns."""
    names = ("humerus", "ulna")
    points = _points(5, len(names))
    lines = _trc_head(names, 5)
    lines.append("Frame#\tTime\t" + "\t".join(names))
    lines.append("\t".join(f"X{k}\tY{k}\tZ{k}" for k in range(1, len(names) + 1)))
    lines.append("")
    for f in range(5):
        lines.append(
            "\t".join([str(f + 1), f"{f / RATE_HZ:g}", *(f"{v:.5g}" for v in points[f].ravel())])
        )
    path = tmp_path / "hand.trc"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    capture = read_capture(path)
    assert capture.labels == names
    np.testing.assert_allclose(capture.points_mm, points * 1000.0, rtol=1e-4)


def test_a_trc_whose_numframes_disagrees_with_its_rows_says_so(tmp_path):
    """The rows decide (pyomeca's markers.trc says 652 frames over 93 rows); the note says so."""
    text = opensim_extra_tab_trc(_points(6, len(NAMES)))
    path = tmp_path / "short.trc"
    path.write_text(text.replace("\t6\t3\t", "\t9\t3\t", 1), encoding="utf-8")
    capture = read_capture(path)
    assert capture.n_frames == 6
    assert any("NumFrames says 9; the file holds 6 rows" in note for note in capture.notes)
