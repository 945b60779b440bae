"""Hostile and broken text input (issue 28): the CSV, TRC and Motion-BIDS readers end in a valid
capture or in one line naming the file, quickly, whatever the file holds.

Huge headers, absurd frame rates, frames absent from the file (a jump in the time or frame
column), symlinks leading out of a Motion-BIDS dataset, deeply nested JSON, undecodable bytes,
a stray quote in a header, and TRC headers padded with runs of tabs (Cortex).
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import expect_error  # one-line InputError naming the file and words
from waistmodel.cli import main
from waistmodel.demo import synth
from waistmodel.demo.writers import write_trial
from waistmodel.errors import InputError
from waistmodel.ingest.capture import MAX_RATE_HZ, MIN_RATE_HZ
from waistmodel.ingest.readers import read_capture
from waistmodel.ingest.trc import header_values

WAIST = ("LASI", "RASI", "LPSI", "RPSI")


def _points(n: int) -> np.ndarray:
    """Four waist markers (mm) turning slowly, a pelvis 240 mm wide."""
    t = np.arange(n) / 100.0
    offsets = np.array([[110, 120, 0], [110, -120, 0], [-110, 45, 15], [-110, -45, 15]], float)
    centre = np.stack([40 * np.cos(t), 60 * np.sin(t), 1000 + 0 * t], axis=1)
    return centre[:, None, :] + offsets[None]


def _csv(path: Path, time_s: np.ndarray, points: np.ndarray, time_format: str = ".6f") -> Path:
    header = ["time"] + [f"{m}_{a}" for m in WAIST for a in "xyz"]
    rows = [
        ",".join([f"{t:{time_format}}", *(f"{v:.4f}" for v in p.ravel())])
        for t, p in zip(time_s, points, strict=True)
    ]
    path.write_text("\n".join([",".join(header), *rows]) + "\n")
    return path


def _trc(path: Path, frames, points, rate: float = 100.0, keys=None, values=None) -> Path:
    keys = keys or "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits"
    values = values or f"{rate:.2f}\t{rate:.2f}\t{len(frames)}\t4\tmm"
    head = [
        f"PathFileType\t4\t(X/Y/Z)\t{path.name}",
        keys,
        values,
        "Frame#\tTime\t" + "".join(f"{m}\t\t\t" for m in WAIST),
        "\t\t" + "\t".join(f"X{i}\tY{i}\tZ{i}" for i in range(1, 5)),
        "",
    ]
    body = [
        "\t".join([str(f), f"{(f - 1) / rate:.3f}", *(f"{v:.4f}" for v in p.ravel())])
        for f, p in zip(frames, points, strict=True)
    ]
    path.write_text("\n".join(head + body) + "\n")
    return path


# --------------------------------------------------------------------------- 28.5: linear checks


def test_a_million_column_header_is_refused_within_seconds(tmp_path):
    path = tmp_path / "wide.csv"
    columns = ["time"] + [f"M{i}_{a}" for i in range(333_333) for a in "xyz"]
    path.write_text(",".join(columns) + "\n" + ",".join(["0"] + ["1.5"] * 999_999) + "\n")
    started = time.perf_counter()
    with expect_error(path, "1,000,000 columns", "more than"):
        read_capture(path)
    assert time.perf_counter() - started < 5.0  # measured: 0.6 s (before: > 300 s)


def test_a_header_of_thirty_thousand_columns_is_read_within_seconds(tmp_path):
    path = tmp_path / "wide.csv"
    n = 29_997
    columns = ["time"] + [f"M{i}_{a}" for i in range(n // 3) for a in "xyz"]
    rows = [",".join([f"{k / 100:.2f}"] + [f"{k + 1}.5"] * n) for k in range(3)]
    path.write_text("\n".join([",".join(columns), *rows]) + "\n")
    started = time.perf_counter()
    capture = read_capture(path)
    assert time.perf_counter() - started < 10.0  # measured: 1.8 s
    assert capture.points_mm.shape == (3, n // 3, 3) and capture.points_mm[2, -1, 2] == 3.5


def test_a_repeated_column_is_named_once(tmp_path):
    path = tmp_path / "twice.csv"
    path.write_text("time,A_x,A_y,A_z,A_x,A_x\n0,1,2,3,4,5\n")
    with expect_error(path, "'A_x' appear more than once"):
        read_capture(path)


# --------------------------------------------------------------------------- 28.6: rates


@pytest.mark.parametrize("rate", ["1e20", "1e5", "1e9", "0.001", "20000"])
def test_a_trc_rate_outside_capture_systems_is_one_line(tmp_path, rate):
    path = _trc(tmp_path / "fast.trc", range(1, 11), _points(10))
    text = path.read_text().splitlines()
    text[2] = f"{rate}\t{rate}\t10\t4\tmm"
    path.write_text("\n".join(text) + "\n")
    with expect_error(path, f"frame rate {float(rate):g} Hz", "outside what capture systems"):
        read_capture(path)


def test_rates_inside_the_range_read(tmp_path):
    for rate in (MIN_RATE_HZ, 2000.0, MAX_RATE_HZ):
        path = _trc(tmp_path / f"r{rate:g}.trc", range(1, 11), _points(10), rate=rate)
        assert read_capture(path).rate_hz == rate


def test_a_csv_time_column_in_nanoseconds_steps_is_an_implausible_rate(tmp_path):
    path = _csv(tmp_path / "ns.csv", np.arange(20) * 1e-9, _points(20), ".12g")
    with expect_error(path, "frame rate 1e+09 Hz", "outside"):
        read_capture(path)


def test_a_c3d_point_rate_of_1e12_is_one_line(tmp_path):
    path = write_trial(tmp_path / "fast.c3d", np.arange(10) / 1e12, list(WAIST), _points(10))
    with expect_error(path, "frame rate 1e+12 Hz", "outside"):
        read_capture(path)


def test_a_bids_sampling_frequency_of_1e308_is_one_line(tmp_path):
    path = _bids(tmp_path, {"SamplingFrequency": 1e308})
    with expect_error(path, "frame rate 1e+308 Hz", "outside"):
        read_capture(path)


@pytest.mark.parametrize("rate", [1e6, 0.001, float("nan")])
def test_a_given_rate_outside_the_range_is_refused(tmp_path, rate):
    path = _csv(tmp_path / "ok.csv", np.arange(20) / 100, _points(20))
    with expect_error(None, "rate_hz must be a positive frame rate", "10000"):
        read_capture(path, rate_hz=rate)


# --------------------------------------------------------------------------- 28.7: absent frames


def test_a_short_time_jump_becomes_missing_samples(tmp_path):
    time_s = np.delete(np.arange(100) / 100, [40, 41, 42])
    points = np.delete(_points(100), [40, 41, 42], axis=0)
    capture = read_capture(_csv(tmp_path / "jump.csv", time_s, points))
    assert capture.n_frames == 100 and capture.rate_hz == 100.0
    assert np.isnan(capture.points_mm[40:43]).all()
    np.testing.assert_allclose(capture.points_mm[43:], _points(100)[43:], atol=1e-4)
    np.testing.assert_allclose(capture.time_s, np.arange(100) / 100, atol=1e-9)
    assert any("3 frame(s) absent" in note and "t = 0.40 s" in note for note in capture.notes)


def test_a_trc_with_rows_deleted_has_the_frames_absent(tmp_path):
    frames = [f for f in range(1, 601) if not 201 <= f <= 400]
    points = _points(600)[[f - 1 for f in frames]]
    capture = read_capture(_trc(tmp_path / "cut.trc", frames, points))
    assert capture.n_frames == 600 and np.isnan(capture.points_mm[200:400]).all()
    assert capture.time_s[-1] == pytest.approx(5.99)


def test_a_time_jump_of_a_million_seconds_is_refused_before_allocating(tmp_path):
    time_s = np.arange(200) / 100
    time_s[100:] += 1e6
    path = _csv(tmp_path / "far.csv", time_s, _points(200))
    with expect_error(path, "frame(s) absent", "t = 1.00 s", "more frames than the 200"):
        read_capture(path)


def test_a_jump_in_the_frame_column_without_time_is_a_gap_too(tmp_path):
    path = tmp_path / "frames.csv"
    rows = [
        f"{f}," + ",".join(f"{v:.3f}" for v in p.ravel())
        for f, p in zip([1, 2, 3, 7, 8], _points(5), strict=True)
    ]
    header = "frame," + ",".join(f"{m}_{a}" for m in WAIST for a in "xyz")
    path.write_text("\n".join([header, *rows]) + "\n")
    capture = read_capture(path, rate_hz=100)
    assert capture.n_frames == 8 and np.isnan(capture.points_mm[3:6]).all()


@pytest.mark.parametrize("fmt", ["csv", "trc"])
def test_time_or_frames_going_back_is_one_line(tmp_path, fmt):
    if fmt == "csv":
        time_s = np.arange(20) / 100
        time_s[10] = 0.05
        path = _csv(tmp_path / "back.csv", time_s, _points(20))
        words = ("row 12", "time does not increase")
    else:
        frames = list(range(1, 21))
        frames[10] = 5
        path = _trc(tmp_path / "back.trc", frames, _points(20))
        words = ("row 17", "Frame# does not increase")
    with expect_error(path, *words):
        read_capture(path)


def test_deleted_rows_are_judged_by_the_fill_limit_in_ingest(tmp_path, capsys):
    spec = dataclasses.replace(synth.demo_specs(1)[0], file_format="trc")
    trial = synth.simulate(spec)
    n, rate = trial["time_s"].size, 1 / np.median(np.diff(trial["time_s"]))
    keep = np.r_[0:1000, 1000 + round(15.8 * rate) : n]
    path = write_trial(
        tmp_path / "cut.trc", trial["time_s"][keep], trial["labels"], trial["points_mm"][keep]
    )
    assert main(["ingest", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err
    assert "missing for 15.80 s" in err and "max_rebuild_s" in err


# --------------------------------------------------------------------------- 28.4: symlinks


def _bids(root: Path, fields: dict | None = None) -> Path:
    folder = root / "ds" / "sub-01" / "motion"
    folder.mkdir(parents=True)
    (root / "ds" / "dataset_description.json").write_text('{"Name": "t", "BIDSVersion": "1.10"}')
    name = "sub-01_task-twist_tracksys-opt"
    rows = ["name\tcomponent\ttype\ttracked_point\tunits"]
    rows += [f"{m}_{a}\t{a}\tPOS\t{m}\tmm" for m in WAIST for a in "xyz"]
    (folder / f"{name}_channels.tsv").write_text("\n".join(rows) + "\n")
    values = _points(50).reshape(50, 12)
    (folder / f"{name}_motion.tsv").write_text(
        "\n".join("\t".join(f"{v:.3f}" for v in row) for row in values) + "\n"
    )
    metadata = {"SamplingFrequency": 100, "TaskName": "twist"} | (fields or {})
    (folder / f"{name}_motion.json").write_text(json.dumps(metadata))
    return folder / f"{name}_motion.tsv"


def test_the_bids_helper_dataset_reads(tmp_path):
    capture = read_capture(_bids(tmp_path))
    assert capture.labels == WAIST and capture.n_frames == 50


@pytest.mark.parametrize("sidecar", ["channels.tsv", "motion.json"])
def test_a_sidecar_symlinked_outside_the_dataset_is_refused_unread(tmp_path, sidecar):
    path = _bids(tmp_path)
    secret = tmp_path / "secret.txt"
    secret.write_text("root:x:0:0:root:/root:/bin/bash\n")
    target = next(path.parent.glob(f"*_{sidecar}"))
    target.unlink()
    target.symlink_to(secret)
    with expect_error(target, "leads outside the dataset", "copy the file into it") as info:
        read_capture(path)
    assert "root:x" not in str(info.value)


def test_the_recording_itself_symlinked_outside_is_refused(tmp_path):
    path = _bids(tmp_path)
    elsewhere = tmp_path / "elsewhere.tsv"
    elsewhere.write_bytes(path.read_bytes())
    path.unlink()
    path.symlink_to(elsewhere)
    with expect_error(path, "leads outside the dataset"):
        read_capture(path)


def test_a_symlink_inside_the_dataset_is_followed(tmp_path):
    path = _bids(tmp_path)
    channels = next(path.parent.glob("*_channels.tsv"))
    kept = path.parents[2] / "channels_master.tsv"
    kept.write_bytes(channels.read_bytes())
    channels.unlink()
    channels.symlink_to(kept)
    assert read_capture(path).labels == WAIST


def test_a_channels_tsv_that_is_some_other_file_is_quoted_short_and_escaped(tmp_path):
    path = _bids(tmp_path)
    channels = next(path.parent.glob("*_channels.tsv"))
    channels.write_text("\x1b[31mroot:x:0:0:" + "A" * 200 + "\nsecond line\n")
    with expect_error(channels, "lacks the column(s)") as info:
        read_capture(path)
    message = str(info.value)
    assert "\x1b" not in message and "A" * 61 not in message and "second line" not in message


# --------------------------------------------------------------------------- 28.9: one line


def test_a_deeply_nested_sidecar_is_one_line(tmp_path):
    path = _bids(tmp_path)
    sidecar = next(path.parent.glob("*_motion.json"))
    sidecar.write_text("[" * 100_000 + "]" * 100_000)
    with expect_error(sidecar, "nested too deeply"):
        read_capture(path)


@pytest.mark.parametrize("fmt", ["csv", "trc", "channels", "json"])
def test_invalid_utf8_is_one_line_naming_the_line(tmp_path, fmt):
    if fmt == "csv":
        path = target = _csv(tmp_path / "bad.csv", np.arange(20) / 100, _points(20))
        line = 5
    elif fmt == "trc":
        path = target = _trc(tmp_path / "bad.trc", range(1, 21), _points(20))
        line = 4
    else:
        path = _bids(tmp_path)
        target = next(path.parent.glob("*_channels.tsv" if fmt == "channels" else "*.json"))
        line = 3 if fmt == "channels" else 1
    lines = target.read_bytes().split(b"\n")
    lines[line - 1] = lines[line - 1][:3] + b"\xff\xfe\x80\x81" + lines[line - 1][3:]
    target.write_bytes(b"\n".join(lines))
    with expect_error(target, f"line {line}", "not UTF-8"):
        read_capture(path)


def test_a_quote_in_a_csv_header_is_an_unclosed_quote_not_decimal_commas(tmp_path):
    path = _csv(tmp_path / "quote.csv", np.arange(20) / 100, _points(20))
    text = path.read_text()
    path.write_text('"' + text)
    with expect_error(path, "header row holds an unclosed quote") as info:
        read_capture(path)
    assert "decimal" not in str(info.value)


def test_a_quote_in_a_data_row_names_the_row(tmp_path):
    path = _csv(tmp_path / "quote.csv", np.arange(20) / 100, _points(20))
    lines = path.read_text().splitlines()
    lines[6] = lines[6].replace(",", ',"', 1)
    path.write_text("\n".join(lines) + "\n")
    with expect_error(path, "row 7 holds an unclosed quote"):
        read_capture(path)


def test_a_non_number_cell_is_shown_short_and_escaped(tmp_path):
    path = _csv(tmp_path / "cell.csv", np.arange(20) / 100, _points(20))
    lines = path.read_text().splitlines()
    cells = lines[3].split(",")
    cells[2] = "\x1b[2J" + "x" * 100
    lines[3] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    with expect_error(path, "row 4", "LASI_y", "is not a number") as info:
        read_capture(path)
    assert "\x1b" not in str(info.value) and "x" * 41 not in str(info.value)


# --------------------------------------------------------------------------- 29.5: Cortex TRC


def test_cortex_header_values_after_runs_of_tabs_are_matched_by_name(tmp_path):
    keys = (
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame"
        "\tOrigNumFrames"
    )
    values = "60.00\t\t60.00\t\t\t238\t\t32\t\tmm\t60.00\t\t1\t\t\t238"
    path = _trc(
        tmp_path / "cortex.trc", range(1, 31), _points(30), rate=60.0, keys=keys, values=values
    )
    capture = read_capture(path)
    assert capture.rate_hz == 60.0 and capture.units == "mm" and capture.n_frames == 30


def test_header_values_padded_with_spaces_or_tabs_in_both_lines():
    meta = header_values(Path("t.trc"), "DataRate\t\t\tUnits\t\t", "  120.00 \t\t m \t")
    assert meta == {"datarate": "120.00", "units": "m"}


def test_header_values_one_short_is_refused():
    with pytest.raises(InputError, match="3 values for the 4 keys"):
        header_values(Path("t.trc"), "DataRate CameraRate NumFrames Units", "100 100 mm")


def test_header_values_with_an_empty_value_in_its_tab_column_read():
    meta = header_values(Path("t.trc"), "DataRate\tCameraRate\tUnits", "100\t\tmm")
    assert meta == {"datarate": "100", "camerarate": "", "units": "mm"}


def test_a_coarse_trc_time_column_makes_no_false_gaps(tmp_path):
    """240 Hz with Time printed to 2 decimals (steps of 0.00 and 0.01 s) and no Frame#: no frame
    is absent; rows deleted (0.5 s) are still found."""
    rate, n = 240.0, 480
    path = _trc(tmp_path / "coarse.trc", range(1, n + 1), _points(n), rate=rate)
    lines = path.read_text().splitlines()
    for k in range(6, len(lines)):
        cells = lines[k].split("\t")
        cells[0], cells[1] = "", f"{float(cells[1]):.2f}"
        lines[k] = "\t".join(cells)
    path.write_text("\n".join(lines) + "\n")
    assert read_capture(path).n_frames == n
    del lines[6 + 100 : 6 + 220]
    path.write_text("\n".join(lines) + "\n")
    capture = read_capture(path)
    assert abs(capture.n_frames - n) <= 3 and np.isnan(capture.points_mm[102:218]).all()


def _bids_under_raw(tmp_path: Path) -> tuple[Path, Path]:
    """A one-recording dataset at raw/ds (the helper's layout moved under raw/)."""
    path = _bids(tmp_path / "raw")
    return path.parents[2], tmp_path / "raw"


def test_bids_sheet_refuses_a_recording_symlinked_outside_raw(tmp_path):
    from waistmodel.bids_sheet import bids_sheet

    dataset, raw = _bids_under_raw(tmp_path)
    path = next(dataset.rglob("*_motion.tsv"))
    elsewhere = tmp_path / "elsewhere_motion.tsv"
    elsewhere.write_bytes(path.read_bytes())
    path.unlink()
    path.symlink_to(elsewhere)
    with expect_error(path.name, "leads outside", "copy the file into the dataset"):
        bids_sheet(dataset, tmp_path / "sheet.tsv", raw_root=raw)
    assert not (tmp_path / "sheet.tsv").exists()


def test_bids_sheet_participants_with_undecodable_bytes_is_one_line(tmp_path):
    from waistmodel.bids_sheet import bids_sheet

    dataset, raw = _bids_under_raw(tmp_path)
    (dataset / "participants.tsv").write_bytes(b"participant_id\tleg_length_mm\nsub-01\t9\xff\n")
    with expect_error(dataset / "participants.tsv", "line 2", "not UTF-8"):
        bids_sheet(dataset, tmp_path / "sheet.tsv", raw_root=raw)
