"""Vicon Nexus CSV exports (issue 29.2): the Trajectories section is read, whatever the order of
the sections, with subject prefixes, empty cells for gaps, Windows line endings and a trailing
comma on every line, each written here the way Nexus writes it."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import expect_error  # one-line InputError naming the file and words
from waistmodel.cli import main
from waistmodel.ingest.inspect import inspect_file
from waistmodel.ingest.readers import find_waist_markers, read_capture

MARKERS = ("LASI", "RASI", "LPSI", "RPSI", "LTHI")
RATE_HZ = 100
N_FRAMES = 40


def _points(n: int = N_FRAMES) -> np.ndarray:
    t = np.arange(n) / RATE_HZ
    offsets = np.array(
        [[110, 120, 0], [110, -120, 0], [-110, 45, 15], [-110, -45, 15], [60, 150, -400]], float
    )
    centre = np.stack([40 * np.cos(t), 60 * np.sin(t), 1000 + 0 * t], axis=1)
    return np.round(centre[:, None, :] + offsets[None], 5)


def _section(title, rate, names, axes, units, rows, trail):
    end = "," if trail else ""
    lines = [title + end, f"{rate}" + end]
    lines.append(",," + ",".join(f"{name},," for name in names)[:-1] + end)
    lines.append("Frame,Sub Frame," + ",".join(axes) + end)
    lines.append(",," + ",".join(units) + end)
    lines += [",".join(row) + end for row in rows]
    return lines


def _trajectories(points, prefix, trail, gaps=(), frames=None):
    names = [f"{prefix}{m}" for m in MARKERS]
    rows = []
    frames = range(1, len(points) + 1) if frames is None else frames
    for f, frame in zip(frames, points, strict=True):
        cells = [str(f), "0"]
        for m, xyz in enumerate(frame):
            missing = (f, MARKERS[m]) in gaps
            cells += ["", "", ""] if missing else [f"{v:.5f}" for v in xyz]
        rows.append(cells)
    axes = ["X", "Y", "Z"] * len(MARKERS)
    return _section("Trajectories", RATE_HZ, names, axes, ["mm"] * len(axes), rows, trail)


def _devices(trail):
    rows = [[str(f), str(s), "1.5", "-2.25", "700"] for f in range(1, 4) for s in range(10)]
    names = ["Imported AMTI OR6 Series Force Plate #1 - Force"]
    return _section("Devices", 1000, names, ["Fx", "Fy", "Fz"], ["N"] * 3, rows, trail)


def _model_outputs(trail):
    rows = [[str(f), "0", "10.5", "2.5", "-3"] for f in range(1, N_FRAMES + 1)]
    names = ["Sub01:LHipAngles"]
    return _section("Model Outputs", RATE_HZ, names, ["X", "Y", "Z"], ["deg"] * 3, rows, trail)


def write_nexus(
    path,
    *,
    order=("trajectories",),
    prefix="Sub01:",
    crlf=False,
    trail=False,
    gaps=(),
    points=None,
    frames=None,
):
    """A Nexus CSV export with the given sections in ``order``, a blank line between them."""
    points = _points() if points is None else points
    makers = {
        "trajectories": lambda: _trajectories(points, prefix, trail, gaps, frames),
        "devices": lambda: _devices(trail),
        "model outputs": lambda: _model_outputs(trail),
    }
    lines = []
    for k, name in enumerate(order):
        lines += ([""] if k else []) + makers[name]()
    newline = "\r\n" if crlf else "\n"
    path.write_bytes((newline.join(lines) + newline).encode())
    return path


@pytest.mark.parametrize(
    "order",
    [
        ("trajectories",),
        ("devices", "trajectories"),
        ("trajectories", "model outputs"),
        ("devices", "model outputs", "trajectories"),
    ],
)
@pytest.mark.parametrize("crlf", [False, True])
@pytest.mark.parametrize("trail", [False, True])
def test_the_trajectories_section_is_read_exactly(tmp_path, order, crlf, trail):
    path = write_nexus(tmp_path / "trial.csv", order=order, crlf=crlf, trail=trail)
    capture = read_capture(path)
    assert capture.labels == MARKERS and capture.prefix == "Sub01"
    assert capture.rate_hz == RATE_HZ and capture.units == "mm" and capture.first_frame == 1
    assert capture.n_frames == N_FRAMES
    np.testing.assert_array_equal(capture.points_mm, _points())
    np.testing.assert_allclose(capture.time_s, np.arange(N_FRAMES) / RATE_HZ)
    assert find_waist_markers(capture)["front_left"] == "LASI"


def test_empty_cells_are_missing_samples(tmp_path):
    gaps = {(5, "RASI"), (6, "RASI"), (N_FRAMES, "LTHI")}
    capture = read_capture(write_nexus(tmp_path / "gaps.csv", gaps=gaps, trail=True))
    assert np.isnan(capture.points_mm[4:6, 1]).all() and np.isnan(capture.points_mm[-1, 4]).all()
    assert np.isfinite(capture.points_mm[:4]).all() and np.isfinite(capture.points_mm[6:, :4]).all()


def test_without_a_subject_prefix_and_starting_at_a_later_frame(tmp_path):
    path = write_nexus(tmp_path / "t.csv", prefix="", frames=range(101, 101 + N_FRAMES))
    capture = read_capture(path)
    assert capture.labels == MARKERS and capture.prefix is None and capture.first_frame == 101


def test_a_jump_in_the_frame_numbers_is_frames_absent(tmp_path):
    frames = [f for f in range(1, N_FRAMES + 4) if f not in (11, 12, 13)]
    path = write_nexus(tmp_path / "jump.csv", frames=frames, points=_points()[: len(frames)])
    capture = read_capture(path)
    assert capture.n_frames == N_FRAMES + 3 and np.isnan(capture.points_mm[10:13]).all()
    assert any("3 frame(s) absent" in note for note in capture.notes)


def test_inspect_says_it_is_a_nexus_export(tmp_path):
    found = inspect_file(write_nexus(tmp_path / "t.csv", order=("devices", "trajectories")))
    assert found["format"] == "csv" and found["rate_hz"] == RATE_HZ
    assert any("Vicon Nexus" in note for note in found.get("notes", []))


def test_cli_inspect_reads_a_nexus_export(tmp_path, capsys):
    n = 600
    path = write_nexus(tmp_path / "long.csv", points=_points(n), order=("devices", "trajectories"))
    assert main(["inspect", str(path)]) == 0
    assert "LASI" in capsys.readouterr().out


def test_a_rate_given_must_agree_with_the_section_rate(tmp_path):
    path = write_nexus(tmp_path / "t.csv")
    assert read_capture(path, rate_hz=100).rate_hz == 100
    with expect_error(path, "100 Hz", "250 Hz was given"):
        read_capture(path, rate_hz=250)


def test_no_trajectories_section_names_the_sections(tmp_path):
    path = write_nexus(tmp_path / "dev.csv", order=("devices", "model outputs"))
    with expect_error(path, "without a Trajectories section", "Devices, Model Outputs"):
        read_capture(path)


def test_a_cut_short_row_names_the_row(tmp_path):
    path = write_nexus(tmp_path / "cut.csv", order=("trajectories", "devices"))
    lines = path.read_text().splitlines()
    lines[9] = ",".join(lines[9].split(",")[:7])
    path.write_text("\n".join(lines) + "\n")
    with expect_error(path, "row 10 has 7 cells", "cut short"):
        read_capture(path)


def test_a_bad_rate_line_or_header_is_one_line(tmp_path):
    path = write_nexus(tmp_path / "rate.csv")
    lines = path.read_text().splitlines()
    path.write_text("\n".join([lines[0], "fast", *lines[2:]]) + "\n")
    with expect_error(path, "line 2", "'fast' is not the Trajectories section's rate"):
        read_capture(path)
    path.write_text("\n".join([*lines[:3], "Frame,X,Y,Z", *lines[4:]]) + "\n")
    with expect_error(path, "line 4", "Frame, Sub Frame"):
        read_capture(path)
    path.write_text("\n".join(lines[:2]) + "\n")
    with expect_error(path, "ends before its rows"):
        read_capture(path)
