"""Benchmark: the live check's update latency and CPU share on loopback LSL streams.

Plays SIMULATED 2-minute waist-twisting trials (the demo's simulator; extra markers riding on the
pelvis up to 40) with ``waistmodel demo-stream`` in a separate process, and runs the live check
(``waistmodel.live.run_live``, page included) in this one. Prints the update latency (a sample's
arrival at the inlet to the status that reflects it) p50/p95 at 100 Hz and 1,000 Hz with 4 and
with 40 markers, played faster than real time (the harder case: more samples per update), and
the CPU share (this process, liblsl's threads included) at 100 Hz x 40 markers played in real
time over the whole 2-minute trial. Targets on a 2-core machine: p95 <= 0.2 s at 1,000 Hz x 40
markers, <= 0.5 of a core at 100 Hz x 40 markers.

LSL stays on the machine: tests/live_env.py sets LSLAPICFG to tests/lsl_loopback.cfg before pylsl
is imported, and the player subprocess inherits it.

Run: ``.venv/bin/python benchmarks/bench_live.py`` (``--quick``: 30-second trials)
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import live_env
from waistmodel.demo.writers import write_trial
from waistmodel.live import run_live

TRIAL_CYCLES = 31  # about 2 minutes: standing, lead-in and 31 revolutions of about 3.7 s
CASES = ((100.0, 4, 10.0), (100.0, 40, 10.0), (1000.0, 4, 4.0), (1000.0, 40, 4.0))


def _cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def run_case(rate_hz: float, markers: int, speed: float, cycles: int, scratch: Path) -> dict:
    """Play one trial and check it live; the run's latency, CPU and length."""
    capture = live_env.synthetic_capture(
        rate_hz=rate_hz, n_cycles=cycles, extra_markers=markers - 10 if markers > 10 else 0
    )
    labels, points = list(capture.labels), capture.points_mm
    if markers < len(labels):  # the four waist markers only
        labels, points = labels[:markers], points[:, :markers]
    tag = f"{int(rate_hz)}hz-{markers}m-{os.getpid()}"
    trial = write_trial(scratch / f"{tag}.csv", capture.time_s, labels, points)  # C3D: 65535 frames
    name = f"wm-bench-{tag}-{speed:g}"
    command = [sys.executable, "-m", "waistmodel", "demo-stream", str(trial)]
    player = subprocess.Popen(
        [*command, "--name", name, "--speed", str(speed)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    settings = {"min_cycles": 5}
    # a precision no trial reaches: the whole trial plays (then the stream ends: stream_lost)
    cpu, wall = _cpu_s(), time.perf_counter()
    result = run_live(
        name,
        "BENCH",
        scratch / name,
        precision=0.0001,
        page=scratch / name / "live.html",
        model_settings=settings,
        show=False,
    )
    cpu, wall = _cpu_s() - cpu, time.perf_counter() - wall
    player.wait(60)
    return {
        "latency": result["latency"],
        "cpu_s": cpu,
        "wall_s": wall,
        "trial_s": capture.n_frames / rate_hz,
        "stop": result["stop_reason"],
    }


def main() -> None:
    quick = "--quick" in sys.argv
    cycles = 7 if quick else TRIAL_CYCLES
    print(
        f"live check on loopback LSL streams ({'30-second' if quick else '2-minute'} SIMULATED "
        f"trials; {os.cpu_count()} cores, shared with whatever else runs)"
    )
    with tempfile.TemporaryDirectory() as scratch:
        for rate_hz, markers, speed in CASES:
            run = run_case(rate_hz, markers, speed, cycles, Path(scratch))
            lat = run["latency"]
            print(
                f"{rate_hz:6.0f} Hz x {markers:2d} markers, played {speed:g}x: latency p50 "
                f"{lat['p50_s'] * 1000:6.1f} ms, p95 {lat['p95_s'] * 1000:6.1f} ms, max "
                f"{lat['max_s'] * 1000:6.1f} ms over {lat['samples']} samples"
                + (" (target p95 <= 200 ms)" if (rate_hz, markers) == (1000.0, 40) else "")
            )
        run = run_case(100.0, 40, 1.0, cycles, Path(scratch))
        share = run["cpu_s"] / run["wall_s"]
        lat = run["latency"]
        print(
            f"   100 Hz x 40 markers in real time over {run['trial_s']:.0f} s of trial: CPU "
            f"{run['cpu_s']:.1f} s in {run['wall_s']:.1f} s = {share:.2f} of a core (target <= "
            f"0.5); latency p50 {lat['p50_s'] * 1000:.1f} ms, p95 {lat['p95_s'] * 1000:.1f} ms"
        )


if __name__ == "__main__":
    main()
