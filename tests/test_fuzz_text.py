"""Property-based tests of the text readers (CSV, Vicon Nexus CSV, TRC, Motion-BIDS).

Each property generates a valid file whose content is known (random markers, frames, rates,
separators, missing cells written as empty, NaN, inf or huge numbers, frames absent from the
file), then reads it as written, or damages it (byte flips, truncation, a huge or NaN rate, a
jump or a step back in the time column) and reads that. The reader must end in a capture whose
invariants hold (a finite rate within what capture systems record, time increasing, coordinates
finite or NaN on all three axes together, never a value claimed where the file had none) or in
an :class:`InputError` of one line naming the file: never another exception, never a hang.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fuzzing import fuzz_settings, hang_guard
from waistmodel.errors import InputError
from waistmodel.ingest.capture import MAX_RATE_HZ, MIN_RATE_HZ, Capture
from waistmodel.ingest.readers import read_capture

FUZZ = fuzz_settings(60)
#: text a missing cell may hold; every one of them must read as NaN on the whole sample
MISSING_TEXT = ("", "NaN", "nan", "inf", "-inf", "9999999", "1e400")
#: numbers a real cell may hold (they must read back exactly)
NUMBER = st.floats(-5000, 5000, allow_nan=False).map(lambda v: round(v, 3)).filter(bool)


def read_or_refuse(path: Path, rate_hz: float | None = None, named=None) -> Capture | None:
    """Read ``path``; None when refused with a one-line InputError naming it (or one of the
    files ``named``, its sidecars)."""
    with hang_guard():
        try:
            capture = read_capture(path, rate_hz=rate_hz)
        except InputError as exc:
            message = str(exc)
            assert message and "\n" not in message and "\r" not in message, repr(message)
            assert any(str(p) in message for p in (path, *(named or ()))), message
            return None
    check_invariants(capture)
    return capture


def check_invariants(capture: Capture) -> None:
    n, m = capture.n_frames, len(capture.labels)
    assert capture.points_mm.shape == (n, m, 3) and capture.points_mm.dtype == np.float64
    assert capture.time_s.shape == (n,) and n >= 1 and m >= 1
    assert MIN_RATE_HZ <= capture.rate_hz <= MAX_RATE_HZ
    assert np.isfinite(capture.time_s).all()
    if n > 1:
        assert (np.diff(capture.time_s) > 0).all()
    points = capture.points_mm
    assert (np.isnan(points).any(axis=2) == np.isnan(points).all(axis=2)).all()
    assert not np.isinf(points).any() and not (np.abs(points) >= 9999999.0).any()
    assert not (points == 0.0).all(axis=2).any()


@st.composite
def tables(draw, max_frames: int = 12):
    """(labels, points with NaN where missing, cell text, frame numbers with gaps, rate)."""
    n_markers = draw(st.integers(1, 4))
    n_frames = draw(st.integers(2, max_frames))
    labels = [f"M{k}" for k in range(n_markers)]
    values = draw(
        st.lists(NUMBER, min_size=n_frames * n_markers * 3, max_size=n_frames * n_markers * 3)
    )
    points = np.array(values, float).reshape(n_frames, n_markers, 3)
    cells = [[[f"{v:.3f}" for v in xyz] for xyz in frame] for frame in points]
    for _ in range(draw(st.integers(0, 3))):  # a missing sample, written some way
        f, k = draw(st.integers(0, n_frames - 1)), draw(st.integers(0, n_markers - 1))
        cells[f][k] = [draw(st.sampled_from(MISSING_TEXT)), *cells[f][k][1:]]
        points[f, k] = np.nan
    skips = draw(st.lists(st.integers(0, 3), min_size=n_frames - 1, max_size=n_frames - 1))
    # two steps in three are one frame, so that a time column still tells the rate
    skips = [skip if k % 3 == 2 else 0 for k, skip in enumerate(skips)]
    frames = np.concatenate(([1], 1 + np.cumsum(np.array(skips) + 1)))
    rate = draw(st.sampled_from([50.0, 100.0, 120.0, 250.0]))
    return labels, points, cells, frames, rate


def expected(points: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """The points at every frame from the first to the last, NaN where a frame is absent."""
    out = np.full((int(frames[-1] - frames[0]) + 1, *points.shape[1:]), np.nan)
    out[frames - frames[0]] = points
    return out


def csv_text(labels, cells, frames, rate, sep=",") -> str:
    header = ["time"] + [f"{m}_{a}" for m in labels for a in "xyz"]
    rows = [
        sep.join([repr(float(f - 1) / rate), *(c for xyz in frame for c in xyz)])
        for f, frame in zip(frames, cells, strict=True)
    ]
    return "\n".join([sep.join(header), *rows]) + "\n"


def trc_text(labels, cells, frames, rate, pad="\t") -> str:
    keys = pad.join(["DataRate", "CameraRate", "NumFrames", "NumMarkers", "Units"])
    values = pad.join([f"{rate:.2f}", f"{rate:.2f}", str(len(frames)), str(len(labels)), "mm"])
    head = [
        "PathFileType\t4\t(X/Y/Z)\tfuzz.trc",
        keys,
        values,
        "Frame#\tTime\t" + "".join(f"{m}\t\t\t" for m in labels),
        "\t\t" + "\t".join(f"X{i}\tY{i}\tZ{i}" for i in range(1, len(labels) + 1)),
        "",
    ]
    rows = [
        "\t".join([str(f), f"{(f - 1) / rate:.3f}", *(c for xyz in frame for c in xyz)])
        for f, frame in zip(frames, cells, strict=True)
    ]
    return "\n".join(head + rows) + "\n"


def nexus_text(labels, cells, frames, rate, devices_first=False) -> str:
    names = ",," + ",".join(f"Sub:{m},," for m in labels)[:-1]
    section = ["Trajectories", f"{rate:g}", names]
    section.append("Frame,Sub Frame," + ",".join(["X", "Y", "Z"] * len(labels)))
    section.append(",," + ",".join(["mm"] * 3 * len(labels)))
    section += [
        ",".join([str(f), "0", *(c for xyz in frame for c in xyz)])
        for f, frame in zip(frames, cells, strict=True)
    ]
    devices = ["Devices", "1000", ",,Force,,", "Frame,Sub Frame,Fx,Fy,Fz", ",,N,N,N", "1,0,1,2,3"]
    parts = [devices, section] if devices_first else [section, devices]
    return "\n\n".join("\n".join(part) for part in parts) + "\n"


def bids_dataset(root: Path, labels, cells, rate, sampling: object = None) -> Path:
    folder = root / "sub-01" / "motion"
    folder.mkdir(parents=True, exist_ok=True)
    (root / "dataset_description.json").write_text('{"Name": "f", "BIDSVersion": "1.10"}')
    stem = folder / "sub-01_task-twist"
    channels = ["name\tcomponent\ttype\ttracked_point\tunits"]
    channels += [f"{m}_{a}\t{a}\tPOS\t{m}\tmm" for m in labels for a in "xyz"]
    Path(f"{stem}_channels.tsv").write_text("\n".join(channels) + "\n")
    rows = ["\t".join("n/a" if c == "" else c for xyz in frame for c in xyz) for frame in cells]
    Path(f"{stem}_motion.tsv").write_text("\n".join(rows) + "\n")
    rate_value = rate if sampling is None else sampling
    Path(f"{stem}_motion.json").write_text(json.dumps({"SamplingFrequency": rate_value}))
    return Path(f"{stem}_motion.tsv")


def _write(folder: Path, name: str, text: str | bytes) -> Path:
    path = folder / name
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return path


@pytest.fixture
def folder(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fuzz_text")


def _damaged(data, blob: bytes) -> bytes:
    """Random byte flips, or a truncation."""
    blob = bytearray(blob)
    if data.draw(st.booleans(), label="truncate"):
        return bytes(blob[: data.draw(st.integers(0, len(blob) - 1), label="cut")])
    for _ in range(data.draw(st.integers(1, 5), label="n_flips")):
        blob[data.draw(st.integers(0, len(blob) - 1))] = data.draw(st.integers(0, 255))
    return bytes(blob)


# --------------------------------------------------------------------------- read as written


@FUZZ
@given(table=tables(), sep=st.sampled_from([",", ";", "\t"]))
def test_generated_csv_reads_exactly_with_absent_frames_as_nan(folder, table, sep):
    labels, points, cells, frames, rate = table
    capture = read_or_refuse(_write(folder, "g.csv", csv_text(labels, cells, frames, rate, sep)))
    assert capture is not None and capture.labels == tuple(labels)
    assert capture.rate_hz == pytest.approx(rate, rel=1e-6)
    np.testing.assert_array_equal(capture.points_mm, expected(points, frames))


@FUZZ
@given(table=tables(), pad=st.sampled_from(["\t", "\t\t\t", " ", "\t \t"]))
def test_generated_trc_reads_exactly_whatever_the_header_padding(folder, table, pad):
    labels, points, cells, frames, rate = table
    capture = read_or_refuse(_write(folder, "g.trc", trc_text(labels, cells, frames, rate, pad)))
    assert capture is not None and capture.labels == tuple(labels) and capture.rate_hz == rate
    np.testing.assert_array_equal(capture.points_mm, expected(points, frames))


@FUZZ
@given(table=tables(), devices_first=st.booleans())
def test_generated_nexus_csv_reads_its_trajectories_exactly(folder, table, devices_first):
    labels, points, cells, frames, rate = table
    text = nexus_text(labels, cells, frames, rate, devices_first)
    capture = read_or_refuse(_write(folder, "n.csv", text))
    assert capture is not None and capture.labels == tuple(labels) and capture.prefix == "Sub"
    np.testing.assert_array_equal(capture.points_mm, expected(points, frames))


@FUZZ
@given(table=tables())
def test_generated_motion_bids_reads_exactly(tmp_path_factory, table):
    labels, points, cells, _, rate = table
    path = bids_dataset(tmp_path_factory.mktemp("bids"), labels, cells, rate)
    capture = read_or_refuse(path)
    assert capture is not None and capture.labels == tuple(labels) and capture.rate_hz == rate
    np.testing.assert_array_equal(capture.points_mm, points)


# --------------------------------------------------------------------------- damaged


@FUZZ
@given(table=tables(), fmt=st.sampled_from(["csv", "trc", "nexus"]), data=st.data())
def test_damaged_text_files_read_or_are_refused(folder, table, fmt, data):
    labels, _, cells, frames, rate = table
    writers = {"csv": csv_text, "trc": trc_text, "nexus": nexus_text}
    blob = writers[fmt](labels, cells, frames, rate).encode()
    read_or_refuse(_write(folder, f"d.{'trc' if fmt == 'trc' else 'csv'}", _damaged(data, blob)))


@FUZZ
@given(table=tables(), which=st.sampled_from(["motion", "channels", "json"]), data=st.data())
def test_damaged_motion_bids_files_read_or_are_refused(tmp_path_factory, table, which, data):
    labels, _, cells, _, rate = table
    path = bids_dataset(tmp_path_factory.mktemp("bids"), labels, cells, rate)
    target = {
        "motion": path,
        "channels": path.with_name("sub-01_task-twist_channels.tsv"),
        "json": path.with_name("sub-01_task-twist_motion.json"),
    }[which]
    target.write_bytes(_damaged(data, target.read_bytes()))
    read_or_refuse(path, named=[target])


ABSURD_RATES = ["1e20", "1e308", "1e400", "nan", "-100", "0", "0.001", "1e5", "inf", "100000000"]


@FUZZ
@given(
    table=tables(), rate_text=st.sampled_from(ABSURD_RATES), fmt=st.sampled_from(["trc", "bids"])
)
def test_absurd_rates_are_refused_in_one_line(tmp_path_factory, table, rate_text, fmt):
    labels, _, cells, frames, rate = table
    folder = tmp_path_factory.mktemp("rates")
    if fmt == "trc":
        lines = trc_text(labels, cells, frames, rate).splitlines()
        lines[2] = "\t".join([rate_text, rate_text, "1", str(len(labels)), "mm"])
        path = _write(folder, "r.trc", "\n".join(lines) + "\n")
    else:
        value = float(rate_text) if rate_text not in ("nan",) else rate_text
        if isinstance(value, float) and not math.isfinite(value):
            value = rate_text
        path = bids_dataset(folder, labels, cells, rate, sampling=value)
    assert read_or_refuse(path) is None


@FUZZ
@given(table=tables(), jump_s=st.sampled_from([1e6, 1e12, 1e300, -0.5, 0.0]), data=st.data())
def test_time_jumps_and_steps_back_read_as_gaps_or_are_refused(folder, table, jump_s, data):
    labels, _, cells, frames, rate = table
    lines = csv_text(labels, cells, frames, rate).splitlines()
    row = data.draw(st.integers(2, len(lines) - 1), label="row")
    for k in range(row, len(lines)):  # every row from there on is late (or early) by jump_s
        first, rest = lines[k].split(",", 1)
        lines[k] = f"{float(first) + jump_s!r},{rest}"
    capture = read_or_refuse(_write(folder, "j.csv", "\n".join(lines) + "\n"))
    if capture is not None:  # only a jump short enough to be a gap can be read
        assert capture.n_frames <= 2 * len(frames) + 4 * len(frames)
        assert np.isnan(capture.points_mm).any() or jump_s == 0.0
