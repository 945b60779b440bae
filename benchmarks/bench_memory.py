"""Memory benchmark: peak resident memory of reading and ingesting a large CSV, over its size.

Writes a CSV of a long 1000 Hz capture (time and 8 markers, coordinates in mm to 3 decimals, the
four waist markers circling as in waist twisting) of about ``WAISTMODEL_BENCH_MB`` megabytes
(default 200; ``WAISTMODEL_BENCH_MB=780`` is the 2-hour capture of issue 28), then runs, each in
a fresh Python process,

* ``import`` only (the interpreter with numpy, pandas and the package: the baseline),
* ``read_capture(file)`` (the CSV reader), and
* ``waistmodel ingest file --out dir`` (the whole stage: reader, pelvis, Parquet files),

and prints each one's peak RSS (``ru_maxrss`` of the child, read with
``resource.getrusage(RUSAGE_CHILDREN)`` after it ends), that peak over the file size, and the
peak above the baseline over the file size. The target: the reader and the whole ingest each
peak at most 3 x the file above the baseline (216 MB: read 2.1 x, ingest 2.8 x; the ingest was
5.1 x before the pelvis stage, the vertical and markers.parquet stopped copying whole arrays).

    WAISTMODEL_BENCH_MB=200 .venv/bin/python benchmarks/bench_memory.py
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

RATE_HZ = 1000.0
MARKERS = ("LASI", "RASI", "LPSI", "RPSI", "LTHI", "RTHI", "LKNE", "RKNE")
OFFSETS_MM = np.array(
    [
        [110, 120, 0],
        [110, -120, 0],
        [-110, 45, 15],
        [-110, -45, 15],
        [40, 150, -300],
        [40, -150, -300],
        [50, 100, -500],
        [50, -100, -500],
    ],
    float,
)
BLOCK_ROWS = 100_000

CHILDREN = {
    "baseline": "import waistmodel.ingest.readers, waistmodel.cli",
    "read": "from waistmodel.ingest.readers import read_capture; read_capture(sys.argv[1])",
    "ingest": (
        "from waistmodel.cli import main; "
        "sys.exit(main(['ingest', sys.argv[1], '--out', sys.argv[2]]))"
    ),
}


def write_csv(path: Path, megabytes: float) -> Path:
    """A CSV of about ``megabytes`` MB: time and 8 markers at 1000 Hz, twisting after 3 s."""
    header = "time," + ",".join(f"{m}_{a}" for m in MARKERS for a in "xyz") + "\n"
    target = megabytes * 1e6
    with path.open("w") as out:
        out.write(header)
        start = 0
        while out.tell() < target:
            t = np.arange(start, start + BLOCK_ROWS) / RATE_HZ
            twisting = np.clip(t - 3.0, 0.0, None)
            phase = 2 * np.pi * twisting / 4.0
            centre = np.stack(
                [80 * np.sin(phase), 100 * (1 - np.cos(phase)), 950.0 + 0 * t], axis=1
            )
            points = (centre[:, None, :] + OFFSETS_MM[None]).reshape(len(t), -1)
            block = np.column_stack([t, points])
            np.savetxt(out, block, fmt=["%.3f"] + ["%.3f"] * points.shape[1], delimiter=",")
            start += BLOCK_ROWS
    return path


def peak_rss_bytes(what: str, *args: str) -> tuple[int, int]:
    """(peak RSS in bytes, exit status) of a fresh Python process running ``CHILDREN[what]``.

    RUSAGE_CHILDREN holds the largest peak of all children that ended so far, so the children
    run in increasing order of their expected peak (baseline, read, ingest)."""
    code = f"import sys\n{CHILDREN[what]}"
    done = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True)
    if done.returncode not in (0, 2):
        sys.stderr.write(done.stderr)
        raise SystemExit(f"{what} failed with status {done.returncode}")
    if done.returncode == 2:
        sys.stderr.write(f"{what}: {done.stderr.strip()}\n")
    kilobytes = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss  # kB on Linux
    return kilobytes * 1024, done.returncode


def main() -> None:
    megabytes = float(os.environ.get("WAISTMODEL_BENCH_MB", "200"))
    with tempfile.TemporaryDirectory() as folder:
        path = write_csv(Path(folder) / "long.csv", megabytes)
        size = path.stat().st_size
        n_rows = sum(1 for _ in path.open()) - 1
        print(
            f"memory: {path.name} {size / 1e6:.0f} MB, {n_rows:,} rows "
            f"({n_rows / RATE_HZ / 60:.1f} min at {RATE_HZ:g} Hz), {len(MARKERS)} markers"
        )
        baseline = 0
        for what in CHILDREN:
            peak, status = peak_rss_bytes(what, str(path), str(Path(folder) / "out"))
            if what == "baseline":
                baseline = peak
            above = (peak - baseline) / size
            print(
                f"  {what:9s} peak {peak / 1e6:7.0f} MB = {peak / size:4.2f} x file"
                f" ({above:4.2f} x file above the baseline)" + ("" if status == 0 else " [refused]")
            )


if __name__ == "__main__":
    main()
