"""C3D frame counts as the C3D specification and ezc3d have them (issue 29.4).

POINT:FRAMES decides over the header block's 16-bit last-frame word; a file that ends exactly
with its last whole frame reads the frames present (NDI Optotrak writes its planned count in
both words and stops early); more than 65535 frames come as a float POINT:FRAMES (which ezc3d
refuses: unsupported) or behind a 16-bit 65535 (which ezc3d cuts at 65535 frames: refused
rather than read short); POINT:FRAMES 0 or missing
and POINT:DATA_START 0 leave the header's word. Each file is written by ezc3d, then edited at
the byte level the way the writer in question leaves it, and the result compared with ezc3d's
own reading.
"""

from __future__ import annotations

import struct
from pathlib import Path

import ezc3d
import numpy as np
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
from helpers import expect_error
from waistmodel.ingest.readers import read_capture

CORNERS = ["LASI", "RASI", "LPSI", "RPSI"]


def _header_words(blob: bytes) -> tuple[int, int, int]:
    """(first frame word, last frame word, data start word) of an Intel C3D header block."""
    first, last = struct.unpack("<HH", blob[6:10])
    (start,) = struct.unpack("<H", blob[16:18])
    return first, last, start


def _set_header_frames(blob: bytearray, first: int, last: int) -> None:
    blob[6:10] = struct.pack("<HH", first, last)


def _replace(records: list[Record], group: str, name: str, body: bytes | None) -> list[Record]:
    """``records`` with ``group:name`` given a new body (None: removed; absent: added)."""
    gid = group_id(records, group)
    kept = [r for r in records if not (r.group_id == gid and r.name == name)]
    if body is None:
        return kept
    at = max(i for i, r in enumerate(kept) if r.group_id in (gid, -gid)) + 1
    return [*kept[:at], Record(len(name), gid, name, body), *kept[at:]]


def _without_group(records: list[Record], group: str) -> list[Record]:
    gid = group_id(records, group)
    return [r for r in records if r.group_id not in (gid, -gid)]


def _int16(value: int) -> bytes:
    return parameter_body(2, (), struct.pack("<H", value))


def _float(value: float) -> bytes:
    return parameter_body(4, (), struct.pack("<f", value))


def _ezc3d_frames(path: Path) -> int:
    return int(ezc3d.c3d(str(path))["data"]["points"].shape[2])


def test_optotrak_file_claiming_more_frames_than_it_holds_reads_the_frames_present(tmp_path):
    """NDI Optotrak: header and POINT:FRAMES both say 1149, the file ends after 29 whole frames
    (not on a block boundary): the 29 frames are read, as ezc3d reads them, with a note."""
    points = points_of(29, 4)
    path = write_c3d(tmp_path / "optotrak.c3d", CORNERS, points, rate_hz=30.0)
    records = _without_group(c3d_records(path.read_bytes()), "ROTATION")  # NDI writes none
    records = _replace(records, "POINT", "FRAMES", _int16(1149))
    blob = bytearray(c3d_with_records(path.read_bytes(), records))
    _set_header_frames(blob, 1, 1149)
    data_start = (_header_words(blob)[2] - 1) * 512
    path.write_bytes(bytes(blob[: data_start + 29 * 4 * 16]))  # float data, no padding
    assert path.stat().st_size % 512 != 0
    capture = read_capture(path)
    assert capture.n_frames == _ezc3d_frames(path) == 29
    assert capture.first_frame == 1
    np.testing.assert_allclose(capture.points_mm, points, atol=1e-3)
    assert any("claims 1149 frames but the data hold 29 whole frames" in n for n in capture.notes)


@pytest.mark.parametrize("header_last", [5, 400, 65535])
def test_point_frames_decides_over_the_header_last_frame_word(tmp_path, header_last):
    points = points_of(40, 4)
    path = write_c3d(tmp_path / "a.c3d", CORNERS, points)
    blob = bytearray(path.read_bytes())
    _set_header_frames(blob, 1, header_last)
    path.write_bytes(bytes(blob))
    capture = read_capture(path)
    assert capture.n_frames == _ezc3d_frames(path) == 40
    np.testing.assert_allclose(capture.points_mm, points, atol=1e-3)
    assert any("POINT:FRAMES decides" in note for note in capture.notes)


def test_header_counting_from_frame_zero_reads_as_ezc3d(tmp_path):
    """Some writers count frames from 0 in the header: first 0, last n-1 (ezc3d: n frames)."""
    points = points_of(12, 4)
    path = write_c3d(tmp_path / "a.c3d", CORNERS, points)
    records = _replace(c3d_records(path.read_bytes()), "POINT", "FRAMES", None)
    blob = bytearray(c3d_with_records(path.read_bytes(), records))
    _set_header_frames(blob, 0, 11)
    path.write_bytes(bytes(blob))
    capture = read_capture(path)
    assert capture.n_frames == _ezc3d_frames(path) == 12


@pytest.mark.parametrize("frames", ["zero", "missing"])
def test_point_frames_zero_or_missing_leaves_the_header_count(tmp_path, frames):
    """Kistler files leave POINT:FRAMES 0; ezc3d then uses the header's last-frame word."""
    points = points_of(30, 4)
    path = write_c3d(tmp_path / "a.c3d", CORNERS, points)
    body = _int16(0) if frames == "zero" else None
    records = _replace(c3d_records(path.read_bytes()), "POINT", "FRAMES", body)
    path.write_bytes(c3d_with_records(path.read_bytes(), records))
    capture = read_capture(path)
    assert capture.n_frames == _ezc3d_frames(path) == 30
    np.testing.assert_allclose(capture.points_mm, points, atol=1e-3)


def test_point_data_start_zero_leaves_the_header_data_start(tmp_path):
    """Files whose POINT:DATA_START is 0 (unset): ezc3d reads from the header's word 9."""
    points = points_of(25, 4)
    path = write_c3d(tmp_path / "a.c3d", CORNERS, points)
    records = _replace(c3d_records(path.read_bytes()), "POINT", "DATA_START", _int16(0))
    blob = bytearray(c3d_with_records(path.read_bytes(), records))
    path.write_bytes(bytes(blob))
    assert _header_words(blob)[2] > 1
    capture = read_capture(path)
    assert capture.n_frames == _ezc3d_frames(path) == 25
    np.testing.assert_allclose(capture.points_mm, points, atol=1e-3)


def test_more_frames_claimed_than_held_on_a_block_boundary_is_truncated(tmp_path):
    """A copy cut short on a block boundary is not the Optotrak shape: refused."""
    path = write_c3d(tmp_path / "a.c3d", ["LASI"], points_of(400, 1))  # 16-byte frames
    blob = path.read_bytes()
    path.write_bytes(blob[: len(blob) - 2048])
    with expect_error(path, "truncated or corrupt", "POINT:FRAMES claims 400 frames"):
        read_capture(path)


@pytest.fixture(scope="module")
def long_trial(tmp_path_factory) -> tuple[Path, np.ndarray]:
    """70 000 frames of one marker as ezc3d writes them: header last frame and POINT:FRAMES
    both 65535 (-1 as int16)."""
    points = points_of(70_000, 1)
    path = write_c3d(tmp_path_factory.mktemp("long") / "long.c3d", ["LASI"], points)
    records = c3d_records(path.read_bytes())
    frames = next(r for r in records if r.name == "FRAMES" and r.group_id == 1)
    assert frames.body[2:4] == b"\xff\xff" and _header_words(path.read_bytes())[1] == 65535
    return path, points


def test_more_than_65535_frames_in_a_float_point_frames_are_refused_as_ezc3d_does(
    tmp_path, long_trial
):
    """A float POINT:FRAMES (the C3D specification's way past 65535 frames) fits the data, but
    ezc3d, the reader used here, refuses a FRAMES that is not an integer: unsupported, named."""
    source, _ = long_trial
    records = _replace(c3d_records(source.read_bytes()), "POINT", "FRAMES", _float(70_000.0))
    path = tmp_path / "float.c3d"
    path.write_bytes(c3d_with_records(source.read_bytes(), records))
    with pytest.raises(Exception, match="FRAMES parameter is not an INT"):
        ezc3d.c3d(str(path))
    with expect_error(path, "unsupported C3D variant", "FRAMES", "TRC or CSV"):
        read_capture(path)


def test_float_point_frames_beyond_the_data_is_truncated(tmp_path, long_trial):
    source, _ = long_trial
    records = _replace(c3d_records(source.read_bytes()), "POINT", "FRAMES", _float(80_000.0))
    path = tmp_path / "float.c3d"
    path.write_bytes(c3d_with_records(source.read_bytes(), records))
    with expect_error(path, "truncated or corrupt", "POINT:FRAMES claims 80000 frames"):
        read_capture(path)


@pytest.mark.parametrize("trial_fields", [False, True])
def test_more_than_65535_frames_behind_a_16_bit_point_frames_are_refused(
    tmp_path, long_trial, trial_fields
):
    """ezc3d reads the first 65535 frames only (its own -1, or Vicon's two-word TRIAL fields):
    refused as unsupported rather than cut short."""
    source, _ = long_trial
    assert _ezc3d_frames(source) == 65535  # what ezc3d makes of it
    records = c3d_records(source.read_bytes())
    if trial_fields:
        records.append(Record(-5, -9, "TRIAL", b"\x00"))
        for name, value in (("ACTUAL_START_FIELD", 1), ("ACTUAL_END_FIELD", 70_000)):
            words = struct.pack("<HH", value & 0xFFFF, value >> 16)
            records.append(Record(len(name), 9, name, parameter_body(2, (2,), words)))
    path = tmp_path / "capped.c3d"
    path.write_bytes(c3d_with_records(source.read_bytes(), records))
    held = "70000 frames" if trial_fields else "frames but its 16-bit POINT:FRAMES says 65535"
    with expect_error(path, "unsupported C3D variant", held, "TRC or CSV"):
        read_capture(path)


def test_two_word_trial_fields_beyond_the_data_are_truncated(tmp_path):
    path = write_c3d(tmp_path / "a.c3d", CORNERS, points_of(50, 4))
    records = c3d_records(path.read_bytes())
    records.append(Record(-5, -9, "TRIAL", b"\x00"))
    for name, value in (("ACTUAL_START_FIELD", 1), ("ACTUAL_END_FIELD", 70_050)):
        words = struct.pack("<HH", value & 0xFFFF, value >> 16)
        records.append(Record(len(name), 9, name, parameter_body(2, (2,), words)))
    path.write_bytes(c3d_with_records(path.read_bytes(), records))
    with expect_error(path, "truncated or corrupt", "TRIAL:ACTUAL_END_FIELD claims 70050"):
        read_capture(path)
