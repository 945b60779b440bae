"""Fuzzing the marker-file readers (CSV, TRC, C3D) with hypothesis.

Every property starts from a small valid file whose content is known and damages it: random
truncations, byte flips, shuffled or missing header lines, missing-value sentinels (NaN, 0 0 0,
9999999), mixed line endings and other encodings (UTF-8 with BOM, GB18030). The reader must then
either read the file correctly or raise :class:`InputError` with a one-line message naming the
file: never another exception, never a hang, and never an allocation driven by a header's claim
(a TRC or C3D header claiming 10^9 frames in a small file).

Examples are derandomised (the same on every run) and few enough to keep the file well under 40 s.
"""

from __future__ import annotations

import json
import math
import struct
import subprocess
import sys
import time
import tracemalloc
from contextlib import contextmanager
from pathlib import Path

import ezc3d
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fuzzing import fuzz_settings, hang_guard
from waistmodel.demo.writers import write_trial
from waistmodel.errors import InputError
from waistmodel.ingest.capture import Capture
from waistmodel.ingest.readers import read_capture

N_FRAMES = 12
REAL_C3D = Path(__file__).parent / "data" / "vicon_nexus_treadmill_80frames.c3d"
RATE_HZ = 100.0
LABELS = ("LASI", "RASI", "LPSI", "RPSI")
#: labels a Chinese lab's export may carry (left/right anterior/posterior iliac spine)
CJK_LABELS = ("左髂前上棘", "右髂前上棘", "左髂后上棘", "右髂后上棘")
FORMATS = ("csv", "trc", "c3d")
TEXT_FORMATS = ("csv", "trc")

FUZZ = fuzz_settings(120)


def known_points(n_frames: int = N_FRAMES, n_markers: int = len(LABELS)) -> np.ndarray:
    """Distinct, exactly printable coordinates (mm), none of them 0."""
    frame = np.arange(n_frames)[:, None, None]
    marker = np.arange(n_markers)[None, :, None]
    axis = np.arange(3)[None, None, :]
    return 100.0 * (marker + 1) + 0.25 * frame + 1000.0 * axis + 1.5


TIME_S = np.arange(N_FRAMES) / RATE_HZ
POINTS = known_points()


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


@pytest.fixture(scope="module")
def originals(folder) -> dict[str, bytes]:
    """The valid files' bytes, one per format, written by the package's own writer."""
    blobs = {}
    for fmt in FORMATS:
        path = write_trial(folder / f"original.{fmt}", TIME_S, list(LABELS), POINTS)
        blobs[fmt] = path.read_bytes()
    return blobs


def read_or_refuse(path: Path) -> Capture | None:
    """Read ``path``; None when refused with a proper InputError. Any other exception fails."""
    with hang_guard():
        try:
            capture = read_capture(path)
        except InputError as exc:
            message = str(exc)
            assert message and "\n" not in message and "\r" not in message, repr(message)
            assert str(path) in message, f"the message does not name the file: {message!r}"
            return None
    check_invariants(capture)
    return capture


def check_invariants(capture: Capture) -> None:
    """What every Capture promises, whatever the file held."""
    n, m = capture.n_frames, len(capture.labels)
    assert capture.points_mm.shape == (n, m, 3) and capture.points_mm.dtype == np.float64
    assert capture.time_s.shape == (n,)
    assert n >= 1 and m >= 1
    assert math.isfinite(capture.rate_hz) and capture.rate_hz > 0
    assert np.isfinite(capture.time_s).all()
    if n > 1:
        assert (np.diff(capture.time_s) > 0).all(), "time must increase"
    points = capture.points_mm
    # missing is NaN on all three coordinates together, never 0 0 0 and never a sentinel
    assert (np.isnan(points).any(axis=2) == np.isnan(points).all(axis=2)).all()
    assert not (points == 0.0).all(axis=2).any()
    assert not (np.abs(points) >= 9999999.0).any()
    assert capture.format in FORMATS


def write(folder: Path, fmt: str, blob: bytes, name: str = "case") -> Path:
    path = folder / f"{name}.{fmt}"
    path.write_bytes(blob)
    return path


def assert_same_as_original(capture: Capture, frames: int | None = None) -> None:
    """The capture holds the original labels, rate and the first ``frames`` frames exactly."""
    assert capture.labels == LABELS
    assert capture.rate_hz == pytest.approx(RATE_HZ, rel=1e-6)
    frames = N_FRAMES if frames is None else frames
    assert capture.n_frames == frames
    np.testing.assert_allclose(capture.points_mm, POINTS[:frames], rtol=1e-6)
    np.testing.assert_allclose(capture.time_s, TIME_S[:frames], atol=1e-6)


# --------------------------------------------------------------------------- the valid files


@pytest.mark.parametrize("fmt", FORMATS)
def test_the_undamaged_files_read_exactly(folder, originals, fmt):
    assert_same_as_original(read_or_refuse(write(folder, fmt, originals[fmt])))


# --------------------------------------------------------------------------- truncation


def c3d_data_end(blob: bytes) -> int:
    """Byte offset where a (little-endian) C3D's last frame of point and analog data ends."""
    n_points, analog_per_frame, first, last = struct.unpack("<HHHH", blob[2:10])
    (scale,) = struct.unpack("<f", blob[12:16])
    (data_start,) = struct.unpack("<H", blob[16:18])
    frame_bytes = (4 * n_points + analog_per_frame) * (4 if scale < 0 else 2)
    return (data_start - 1) * 512 + (last - first + 1) * frame_bytes


@pytest.mark.parametrize("fmt", FORMATS)
@FUZZ
@given(data=st.data())
def test_truncated_files_read_their_complete_rows_or_are_refused(folder, originals, fmt, data):
    blob = originals[fmt]
    cut = data.draw(st.integers(0, len(blob) - 1), label="cut")
    capture = read_or_refuse(write(folder, fmt, blob[:cut]))
    if capture is None:
        return
    if fmt == "c3d":  # binary: only a cut in the padding after the last frame loses nothing
        assert cut >= c3d_data_end(blob), f"a C3D cut at byte {cut} inside its data was read"
        assert_same_as_original(capture)
        return
    assert capture.labels == LABELS and capture.n_frames <= N_FRAMES
    # a row with fewer cells than the header is refused, so every row read is whole and exact,
    # except that a cut inside the very last number cannot be told from a shorter number (the
    # limit of any text format): the last marker of the last row may be wrong or missing
    n = capture.n_frames
    np.testing.assert_allclose(capture.points_mm[: n - 1], POINTS[: n - 1], rtol=1e-6)
    np.testing.assert_allclose(capture.points_mm[n - 1, :-1], POINTS[n - 1, :-1], rtol=1e-6)
    last = capture.points_mm[n - 1, -1]
    assert np.isnan(last).all() or np.allclose(last[:2], POINTS[n - 1, -1, :2], rtol=1e-6)


# --------------------------------------------------------------------------- byte flips


@pytest.mark.parametrize("fmt", FORMATS)
@FUZZ
@given(data=st.data())
def test_flipped_bytes_read_or_are_refused(folder, originals, fmt, data):
    blob = bytearray(originals[fmt])
    # C3D: aim half of the flips at the header and parameter blocks, where the structure lives
    limit = min(len(blob), 1536) if fmt == "c3d" and data.draw(st.booleans()) else len(blob)
    flips = data.draw(
        st.lists(st.tuples(st.integers(0, limit - 1), st.integers(0, 255)), min_size=1, max_size=6),
        label="flips",
    )
    for position, value in flips:
        blob[position] = value
    read_or_refuse(write(folder, fmt, bytes(blob)))


@FUZZ
@given(data=st.data())
def test_flipped_bytes_in_a_real_c3d_read_or_are_refused(folder, data):
    """The Vicon Nexus file of tests/data: analog channels, force plates, model outputs."""
    blob = bytearray(REAL_C3D.read_bytes())
    parameters_end = (blob[0] - 1 + blob[(blob[0] - 1) * 512 + 2]) * 512
    limit = parameters_end if data.draw(st.booleans()) else len(blob)
    flips = data.draw(
        st.lists(st.tuples(st.integers(0, limit - 1), st.integers(0, 255)), min_size=1, max_size=6),
        label="flips",
    )
    for position, value in flips:
        blob[position] = value
    read_or_refuse(write(folder, "c3d", bytes(blob), name="real"))


@FUZZ
@given(
    word=st.sampled_from([1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]),
    value=st.integers(0, 65535),
)
def test_c3d_header_words_of_any_value_read_or_are_refused(folder, originals, word, value):
    """Each 16-bit word of the C3D header block (point count, frames, scale, data start, rate)."""
    blob = bytearray(originals["c3d"])
    blob[2 * (word - 1) : 2 * word] = struct.pack("<H", value)
    capture = read_or_refuse(write(folder, "c3d", bytes(blob)))
    if capture is not None:
        assert capture.n_frames <= N_FRAMES * 2  # never more frames than the file can hold


# --------------------------------------------------------------------------- header lines


def _split_lines(blob: bytes) -> tuple[list[bytes], bytes]:
    newline = b"\r\n" if b"\r\n" in blob else b"\n"
    lines = blob.split(newline)
    return lines, newline


@pytest.mark.parametrize("fmt", TEXT_FORMATS)
@FUZZ
@given(data=st.data())
def test_shuffled_or_missing_header_lines_read_correctly_or_are_refused(
    folder, originals, fmt, data
):
    lines, newline = _split_lines(originals[fmt])
    n_header = 6 if fmt == "trc" else 1  # TRC: 5 lines and a blank one; CSV: the column row
    head = lines[: n_header + 1]  # with the first data row, which a damaged header may swallow
    action = data.draw(st.sampled_from(["shuffle", "drop", "duplicate"]), label="action")
    if action == "shuffle":
        head = data.draw(st.permutations(head), label="order")
    elif action == "drop":
        del head[data.draw(st.integers(0, len(head) - 1), label="dropped")]
    else:
        index = data.draw(st.integers(0, len(head) - 1), label="duplicated")
        head.insert(index, head[index])
    blob = newline.join(head + lines[n_header + 1 :])
    capture = read_or_refuse(write(folder, fmt, blob))
    if capture is not None:  # read: then it is the original, or the original less a data row
        assert capture.labels == LABELS
        assert capture.rate_hz == pytest.approx(RATE_HZ, rel=1e-6)
        np.testing.assert_allclose(capture.points_mm[-(N_FRAMES - 1) :], POINTS[1:], rtol=1e-6)


# --------------------------------------------------------------------------- sentinels

#: text written for a missing sample, and whether one cell alone marks the whole sample missing
SENTINELS = {
    "": True,
    "NaN": True,
    "nan": True,
    "9999999": True,
    "9999999.0": True,
    "-9999999.000000": True,
    "inf": True,
    "0": False,  # a single 0 is a real coordinate; 0 0 0 is OpenSim's missing marker
    "0.00000": False,
}


def _text_with_cells(fmt: str, cells: dict[tuple[int, int, int], str], *, crlf: bool) -> bytes:
    """The original CSV or TRC with the given (frame, marker, axis) cells replaced."""
    rows = []
    for f in range(N_FRAMES):
        values = []
        for m in range(len(LABELS)):
            for a in range(3):
                values.append(cells.get((f, m, a), f"{POINTS[f, m, a]:.5f}"))
        rows.append(values)
    newline = "\r\n" if crlf else "\n"
    if fmt == "csv":
        header = ["time"] + [f"{lab}_{axis}" for lab in LABELS for axis in "xyz"]
        body = [",".join([f"{TIME_S[f]:.6f}", *rows[f]]) for f in range(N_FRAMES)]
        return (newline.join([",".join(header), *body]) + newline).encode()
    head = [
        "PathFileType\t4\t(X/Y/Z)\tcase.trc",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame"
        "\tOrigNumFrames",
        f"{RATE_HZ:.2f}\t{RATE_HZ:.2f}\t{N_FRAMES}\t{len(LABELS)}\tmm\t{RATE_HZ:.2f}\t1\t{N_FRAMES}",
        "Frame#\tTime\t" + "".join(f"{lab}\t\t\t" for lab in LABELS),
        "\t\t" + "\t".join(f"X{i}\tY{i}\tZ{i}" for i in range(1, len(LABELS) + 1)),
        "",
    ]
    body = ["\t".join([str(f + 1), f"{TIME_S[f]:.3f}", *rows[f]]) for f in range(N_FRAMES)]
    return (newline.join(head + body) + newline).encode()


# up to 8 distinct (frame, marker) samples of the small test trial
SAMPLES = st.lists(
    st.tuples(st.integers(0, N_FRAMES - 1), st.integers(0, len(LABELS) - 1)),
    min_size=1,
    max_size=8,
    unique=True,
)


@pytest.mark.parametrize("fmt", TEXT_FORMATS)
@FUZZ
@given(data=st.data())
def test_missing_value_sentinels_read_as_nan(folder, fmt, data):
    samples = data.draw(SAMPLES, label="samples")
    cells: dict[tuple[int, int, int], str] = {}
    expected = POINTS.copy()
    for frame, marker in samples:
        sentinel = data.draw(st.sampled_from(sorted(SENTINELS)), label="sentinel")
        whole = data.draw(st.booleans(), label="all three cells") or not SENTINELS[sentinel]
        axes = range(3) if whole else [data.draw(st.integers(0, 2), label="axis")]
        for axis in axes:
            cells[(frame, marker, axis)] = sentinel
        expected[frame, marker] = np.nan
    crlf = data.draw(st.booleans(), label="crlf")
    capture = read_capture(write(folder, fmt, _text_with_cells(fmt, cells, crlf=crlf)))
    check_invariants(capture)
    assert capture.labels == LABELS and capture.n_frames == N_FRAMES
    np.testing.assert_array_equal(np.isnan(capture.points_mm), np.isnan(expected))
    np.testing.assert_allclose(capture.points_mm, expected, rtol=1e-6)


def _c3d_with(folder: Path, points: np.ndarray, residuals: np.ndarray) -> Path:
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [RATE_HZ]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = list(LABELS)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    data = np.ones((4, len(LABELS), N_FRAMES))
    data[:3] = points.transpose(2, 1, 0)
    c3d["data"]["points"] = data
    c3d["data"]["meta_points"]["residuals"] = residuals
    path = folder / "sentinel.c3d"
    c3d.write(str(path))
    return path


@FUZZ
@given(data=st.data())
def test_c3d_missing_samples_read_as_nan(folder, data):
    """A negative residual, NaN, 0 0 0 or 9999999 in a C3D sample: that sample is missing."""
    samples = data.draw(SAMPLES, label="samples")
    points = POINTS.copy()
    residuals = np.full((1, len(LABELS), N_FRAMES), 0.5)
    expected = POINTS.copy()
    for frame, marker in samples:
        kind = data.draw(st.sampled_from(["residual", "nan", "zeros", "sentinel"]), label="kind")
        if kind == "residual":
            residuals[0, marker, frame] = -1.0
        elif kind == "nan":
            points[frame, marker, data.draw(st.integers(0, 2))] = np.nan
        elif kind == "zeros":
            points[frame, marker] = 0.0
        else:
            points[frame, marker, data.draw(st.integers(0, 2))] = 9999999.0
        expected[frame, marker] = np.nan
    capture = read_capture(_c3d_with(folder, points, residuals))
    check_invariants(capture)
    np.testing.assert_array_equal(np.isnan(capture.points_mm), np.isnan(expected))
    np.testing.assert_allclose(capture.points_mm, expected, rtol=1e-6)


# --------------------------------------------------------------------------- endings, encodings


@pytest.mark.parametrize("fmt", TEXT_FORMATS)
@FUZZ
@given(data=st.data())
def test_mixed_line_endings_and_encodings_read_correctly(folder, fmt, data):
    labels = data.draw(st.sampled_from([LABELS, CJK_LABELS, ("Sub01:LASI", *LABELS[1:])]))
    encoding = data.draw(st.sampled_from(["utf-8", "utf-8-sig", "gb18030"]), label="encoding")
    path = write_trial(folder / f"endings.{fmt}", TIME_S, list(labels), POINTS)
    text = path.read_bytes().decode("utf-8")
    lines = text.replace("\r\n", "\n").split("\n")
    endings = data.draw(
        st.lists(st.sampled_from(["\n", "\r\n", "\r"]), min_size=len(lines), max_size=len(lines)),
        label="endings",
    )
    trailing = data.draw(st.sampled_from(["", "\t", " "]), label="trailing") if fmt == "trc" else ""
    pairs = zip(lines, endings, strict=True)
    mixed = "".join(line + (trailing if line else "") + end for line, end in pairs)
    path.write_bytes(mixed.encode(encoding))
    with hang_guard():
        capture = read_capture(path)
    check_invariants(capture)
    expected_labels = LABELS if labels[0].startswith("Sub01") else labels
    assert capture.labels == expected_labels
    assert capture.n_frames == N_FRAMES
    np.testing.assert_allclose(capture.points_mm, POINTS, rtol=1e-6)
    assert capture.rate_hz == pytest.approx(RATE_HZ, rel=1e-6)


# --------------------------------------------------------------------------- header claims


@contextmanager
def bounded(seconds: float = 2.0, megabytes: float = 64.0):
    """The body must end within ``seconds`` and allocate at most ``megabytes`` (Python, numpy)."""
    tracemalloc.start()
    start = time.perf_counter()
    try:
        with hang_guard(10 * seconds):
            yield
    finally:
        elapsed = time.perf_counter() - start
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    assert elapsed < seconds, f"took {elapsed:.2f} s"
    assert peak < megabytes * 2**20, f"allocated {peak / 2**20:.0f} MiB"


@FUZZ
@given(
    num_frames=st.one_of(st.integers(0, 10**12), st.sampled_from(["1e9", "-1", "x", ""])),
    num_markers=st.one_of(st.integers(0, 10**9), st.sampled_from(["1e9", "-5", "x"])),
)
def test_trc_header_counts_never_drive_the_reading(folder, num_frames, num_markers):
    """NumFrames and NumMarkers are not trusted: the rows are read by their real number."""
    blob = _text_with_cells("trc", {}, crlf=True).decode()
    lines = blob.split("\r\n")
    values = lines[2].split("\t")
    values[2], values[3] = str(num_frames), str(num_markers)
    lines[2] = "\t".join(values)
    path = write(folder, "trc", "\r\n".join(lines).encode(), name="claims")
    with bounded():
        capture = read_capture(path)
    assert_same_as_original(capture)


def test_trc_claiming_a_billion_frames_reads_its_real_rows_quickly(folder):
    blob = _text_with_cells("trc", {}, crlf=False).decode()
    blob = blob.replace(f"\t{N_FRAMES}\t{len(LABELS)}\t", "\t1000000000\t1000000000\t", 1)
    assert "1000000000" in blob
    with bounded(seconds=1.0, megabytes=16):
        capture = read_capture(write(folder, "trc", blob.encode(), name="billion"))
    assert_same_as_original(capture)


def _c3d_claiming(folder: Path, originals, *, last_frame: int, trial_end: int | None) -> Path:
    """The small C3D with its header's last frame (and TRIAL:ACTUAL_END_FIELD) set as given."""
    path = folder / "claims.c3d"
    path.write_bytes(originals["c3d"])
    if trial_end is not None:  # the C3D convention for more than 65535 frames
        c3d = ezc3d.c3d(str(path))
        c3d.add_parameter("TRIAL", "ACTUAL_START_FIELD", [1, 0])
        c3d.add_parameter("TRIAL", "ACTUAL_END_FIELD", [trial_end % 65536, trial_end // 65536])
        c3d.add_parameter("POINT", "LONG_FRAMES", [float(trial_end)])
        c3d.write(str(path))
    blob = bytearray(path.read_bytes())
    blob[8:10] = struct.pack("<H", last_frame)
    path.write_bytes(bytes(blob))
    return path


@pytest.mark.parametrize(
    ("last_frame", "trial_end"),
    [(65535, None), (65535, 10**9), (N_FRAMES, 10**9), (40000, None)],
)
def test_c3d_claiming_a_billion_frames_is_refused_or_read_by_its_size(
    folder, originals, last_frame, trial_end
):
    path = _c3d_claiming(folder, originals, last_frame=last_frame, trial_end=trial_end)
    with bounded(seconds=1.0, megabytes=16):
        capture = read_or_refuse(path)
    if capture is not None:
        assert capture.n_frames == N_FRAMES


@FUZZ
@given(
    last_frame=st.integers(0, 65535),
    trial_end=st.one_of(st.none(), st.integers(0, 2**32 - 1)),
)
def test_c3d_frame_claims_of_any_size_are_refused_or_read_by_the_file(
    folder, originals, last_frame, trial_end
):
    path = _c3d_claiming(folder, originals, last_frame=last_frame, trial_end=trial_end)
    with bounded():
        capture = read_or_refuse(path)
    if capture is not None:
        assert capture.n_frames <= N_FRAMES


# --------------------------------------------------------------------------- found by fuzzing


def _at(blob: bytearray, name: bytes, offset: int, expected: int | None = None, nth: int = 0):
    """Index ``offset`` bytes after the ``nth`` occurrence of ``name`` in the parameter section."""
    start = 512
    for _ in range(nth + 1):
        start = blob.index(name, start) + 1
    index = start - 1 + offset
    assert expected is None or blob[index] == expected, (name, blob[index])
    return index


def _set(blob, name, offset, value, expected=None, nth=0):
    blob[_at(blob, name, offset, expected, nth)] = value


#: damage that crashed ezc3d (segmentation fault), made it allocate gigabytes or stall for tens of
#: seconds before the reader checked the parameter section itself (name: (base, damage))
EZC3D_KILLERS = {
    "group description longer than its record": ("small", [(b"POINT", 7, 0xFF, 0)]),
    "POINT:USED turned into text": ("small", [(b"USED", 6, 0xFF, 2)]),
    "POINT:USED with no value": ("small", [(b"USED", 7, 2, 0)]),
    "POINT:LABELS without dimensions": ("small", [(b"LABELS", 9, 0, 2)]),
    "a text parameter without dimensions": ("small", [(b"VERSION", 10, 0, 1)]),
    "ROTATION:RATIO of -256": ("small", [(b"RATIO", 10, 0xFF, 0)]),
    "POINT:USED 254 and ROTATION:DATA_START past the end": (
        "small",
        [(b"USED", 8, 254, 4), (b"DATA_START", 15, 0xF0, 0, 1)],
    ),
    "group name one byte longer": ("small", [(b"POINT", -2, 6, 5)]),
    "negative POINT:RATE, ROTATION:RATIO renamed": (
        "small",
        [(b"RATE", 11, 0x80, 0x42), (b"RATIO", 1, 3, ord("A"))],
    ),
    "ANALOG:RATE of 2e9 Hz": ("small", [(b"RATE", 11, 0x4F, 0, 1)]),
    "ANALOG:SCALE moved into the POINT group": ("small", [(b"SCALE", -1, 1, 2, 2)]),
}
#: a file ezc3d would crash on that is valid otherwise: refused as unsupported, not as corrupt
UNSUPPORTED = {
    "ANALOG:OFFSET renamed in a capture with analog channels": (
        "real",
        [(b"OFFSET", 5, 0x80, ord("T"))],
    ),
}
#: damage that raised another exception than InputError (a TypeError inside ezc3d's bindings);
#: the file itself is fine otherwise, so it must now read
OTHER_ERRORS = {
    "a TYPE_GROUPS name holding a non-ASCII byte": ("real", [(b"TYPE_GROUPS", 26, 0xFF, 0x20)]),
}

_CHILD = """
import json, resource, sys, time
resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))  # a regression must not swap the box
from waistmodel.errors import InputError
from waistmodel.ingest.readers import read_capture
results = {}
for name, path in json.loads(sys.argv[1]).items():
    start = time.perf_counter()
    try:
        read_capture(path)
        outcome = "read"
    except InputError as exc:
        outcome = "InputError: " + str(exc)
    except Exception as exc:
        outcome = "OTHER " + type(exc).__name__ + ": " + str(exc)
    results[name] = [outcome, time.perf_counter() - start]
    print(json.dumps({name: results[name]}), flush=True)
"""


def test_c3d_damage_that_crashed_ezc3d_is_refused_quickly(folder, originals):
    """Each case once crashed or stalled the process; read in a child so a crash cannot take the
    test run with it."""
    paths = {}
    for index, (name, (base, changes)) in enumerate(
        (EZC3D_KILLERS | UNSUPPORTED | OTHER_ERRORS).items()
    ):
        blob = bytearray(originals["c3d"] if base == "small" else REAL_C3D.read_bytes())
        for change in changes:
            _set(blob, *change)
        path = folder / f"killer{index}.c3d"
        path.write_bytes(bytes(blob))
        paths[name] = str(path)
    child = subprocess.run(
        [sys.executable, "-c", _CHILD, json.dumps(paths)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    done = [json.loads(line) for line in child.stdout.splitlines()]
    results = {k: v for item in done for k, v in item.items()}
    crashed = [name for name in paths if name not in results]
    assert child.returncode == 0, f"the reader died (status {child.returncode}) on {crashed[:1]}"
    for name, (outcome, seconds) in results.items():
        if name in OTHER_ERRORS:
            assert outcome == "read", (name, outcome)
        elif name in UNSUPPORTED:
            assert outcome.startswith("InputError: ") and "unsupported C3D" in outcome, outcome
        else:
            assert outcome.startswith("InputError: ") and "corrupt C3D" in outcome, (name, outcome)
        assert seconds < 1.0, (name, seconds)
