"""Ingest benchmark: ``waistmodel ingest`` of a 60 s, 100 Hz, 40-marker C3D against a bare read.

Writes the C3D with ezc3d into a temporary folder (standard gait labels, the four pelvis markers
circling as in a waist-twisting trial after 3 s of standing, short gaps in two of them and longer
ones elsewhere), then times in-process, after a warm-up, the median of RUNS runs of

* ``waistmodel.cli.main(["ingest", file, "--out", dir])`` (the whole stage), and
* ``ezc3d.c3d(file)`` (the bare read the target compares with: ingest <= 1.5 x bare),

and, to say what costs what, the parts of the stage: ``read_capture``, the pelvis computation,
the long markers table, and writing the two Parquet files.

    .venv/bin/python benchmarks/bench_ingest.py
"""

from __future__ import annotations

import contextlib
import io
import statistics
import sys
import tempfile
import time
from pathlib import Path

import ezc3d
import numpy as np

RUNS = 7
RATE_HZ = 100.0
DURATION_S = 60.0
LABELS = [
    "LFHD", "RFHD", "LBHD", "RBHD", "C7", "T10", "CLAV", "STRN", "RBAK", "LSHO",
    "LELB", "LWRA", "LWRB", "LFIN", "RSHO", "RELB", "RWRA", "RWRB", "RFIN", "LASI",
    "RASI", "LPSI", "RPSI", "LTHI", "LKNE", "LTIB", "LANK", "LHEE", "LTOE", "RTHI",
    "RKNE", "RTIB", "RANK", "RHEE", "RTOE", "LGTR", "RGTR", "LUPA", "RUPA", "LFRM",
]  # fmt: skip


def write_trial(path: Path, seed: int = 7) -> Path:
    """A 40-marker C3D: pelvis markers circling (after standing), others jittering, some gaps."""
    rng = np.random.default_rng(seed)
    n = int(DURATION_S * RATE_HZ)
    t = np.arange(n) / RATE_HZ
    twisting = np.clip(t - 3.0, 0.0, None)
    phase = 2 * np.pi * twisting / 4.0
    ramp = np.clip(twisting / 2.0, 0.0, 1.0)
    centre = np.stack(
        [80.0 * ramp * np.sin(phase), 100.0 * ramp * (1 - np.cos(phase)), 950.0 + 0 * t], axis=1
    )
    base = rng.uniform([-200, -250, 50], [200, 250, 1700], (len(LABELS), 3))
    pelvis = {
        "LASI": (60, 120, 0),
        "RASI": (60, -120, 0),
        "LPSI": (-90, 50, 20),
        "RPSI": (-90, -50, 20),
    }
    points = base[None] + rng.normal(0.0, 0.5, (n, len(LABELS), 3))
    for label, offset in pelvis.items():
        points[:, LABELS.index(label)] = centre + np.asarray(offset, float)
    points[1000:1006, LABELS.index("LASI")] = np.nan  # short waist gaps, filled by spline
    points[2500:2508, LABELS.index("RPSI")] = np.nan
    for label in ("LWRA", "RFIN", "LTOE"):
        start = int(rng.integers(0, n - 300))
        points[start : start + 250, LABELS.index(label)] = np.nan
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [RATE_HZ]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = LABELS
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    data = np.ones((4, len(LABELS), n))
    data[:3] = np.nan_to_num(points).transpose(2, 1, 0)
    c3d["data"]["points"] = data
    c3d["data"]["meta_points"]["residuals"] = np.where(np.isnan(points[..., 0]), -1.0, 0.8).T[None]
    c3d.write(str(path))
    return path


def median_time(function, runs: int = RUNS) -> float:
    function()  # warm-up
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> int:
    from waistmodel.cli import main as cli_main
    from waistmodel.ingest.readers import find_leg_markers, find_waist_markers, read_capture

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        trial = write_trial(folder / "trial.c3d")
        out = folder / "out"

        def ingest() -> None:
            with contextlib.redirect_stdout(io.StringIO()):
                status = cli_main(["ingest", str(trial), "--out", str(out)])
            if status != 0:
                raise SystemExit(f"ingest failed with status {status}")

        # interleaved pairs, so both see the same machine load; the minimum is the least disturbed
        ingest()
        bare_times, ingest_times = [], []
        for _ in range(3 * RUNS):
            start = time.perf_counter()
            ezc3d.c3d(str(trial))
            bare_times.append(time.perf_counter() - start)
            start = time.perf_counter()
            ingest()
            ingest_times.append(time.perf_counter() - start)
        bare_s, ingest_s = statistics.median(bare_times), statistics.median(ingest_times)
        read_s = median_time(lambda: read_capture(trial))
        print(
            f"file: {trial.stat().st_size / 1e6:.2f} MB, {len(LABELS)} markers, "
            f"{int(DURATION_S * RATE_HZ)} frames; {3 * RUNS} interleaved runs after a warm-up"
        )
        print(
            f"bare ezc3d.c3d(file):        min {1000 * min(bare_times):6.1f} ms, "
            f"median {1000 * bare_s:6.1f} ms"
        )
        print(
            f"waistmodel ingest (in-proc): min {1000 * min(ingest_times):6.1f} ms, "
            f"median {1000 * ingest_s:6.1f} ms"
        )
        print(
            f"ratio ingest / bare read:    min {min(ingest_times) / min(bare_times):.2f}, "
            f"median {ingest_s / bare_s:.2f}  (target <= 1.5)"
        )
        print(
            f"  read_capture:             {1000 * read_s:8.1f} ms "
            f"({read_s / bare_s:.2f} x bare read)"
        )
        try:
            from waistmodel.ingest.pelvis import compute_pelvis, markers_table
            from waistmodel.outputs import OutputSet
            from waistmodel.settings import stage_settings
        except ImportError as exc:  # the pelvis stage's internals are the lead's; report only
            print(f"  (no breakdown of the pelvis stage: {exc})")
            return 0
        capture = read_capture(trial)
        waist = find_waist_markers(capture)
        legs = find_leg_markers(capture.labels)
        settings = stage_settings("ingest")
        pelvis_s = median_time(lambda: compute_pelvis(capture, waist, legs, None, settings))
        table_s = median_time(lambda: markers_table(capture))
        result = compute_pelvis(capture, waist, legs, None, settings)
        markers = markers_table(capture)

        def write() -> None:
            with OutputSet(folder / "w") as files:
                files.parquet("markers.parquet", markers, metadata={"subject": "x"})
                files.parquet("pelvis.parquet", result.table, metadata={"subject": "x"})

        write_s = median_time(write)
        print(f"  compute_pelvis:           {1000 * pelvis_s:8.1f} ms")
        print(f"  markers_table:            {1000 * table_s:8.1f} ms")
        print(f"  write both Parquet files: {1000 * write_s:8.1f} ms")
        rest = ingest_s - read_s - pelvis_s - table_s - write_s
        print(f"  rest (provenance sha256, CLI): {1000 * rest:5.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
