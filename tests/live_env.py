"""Keep Lab Streaming Layer on this machine: import this module before anything imports pylsl.

It points ``LSLAPICFG`` at ``tests/lsl_loopback.cfg`` (discovery over 127.0.0.1 only, machine
scope, no IPv6), for this process and every subprocess it starts, and gives the helpers the live
tests and the benchmark share: a synthetic trial as a Capture and a stream played in a thread.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

CONFIG = Path(__file__).resolve().parent / "lsl_loopback.cfg"
os.environ["LSLAPICFG"] = str(CONFIG)

import dataclasses  # noqa: E402

import numpy as np  # noqa: E402

from waistmodel.demo import synth  # noqa: E402
from waistmodel.ingest.capture import Capture  # noqa: E402


def synthetic_capture(
    rate_hz: float = 100.0,
    n_cycles: int = 14,
    extra_markers: int = 0,
    prefix: str | None = None,
    seed: int = 7,
    **changes,
) -> Capture:
    """A SIMULATED waist-twisting trial (the demo's simulator: standing, then twisting; leg
    markers for H), with ``extra_markers`` more markers riding on the pelvis."""
    base = synth.demo_specs(1)[0]
    spec = dataclasses.replace(
        base,
        rate_hz=rate_hz,
        n_cycles=n_cycles,
        seed=seed,
        jump_cycle=changes.pop("jump_cycle", None),
        hurried_cycle=changes.pop("hurried_cycle", None),
        **changes,
    )
    trial = synth.simulate(spec)
    points = trial["points_mm"]
    labels = list(trial["labels"])
    if extra_markers:
        rng = np.random.default_rng(seed)
        offsets = rng.uniform(-200, 200, size=(extra_markers, 3))
        centre = np.nanmean(points[:, :4], axis=1)
        extra = centre[:, None, :] + offsets[None]
        points = np.concatenate([points, extra], axis=1)
        labels += [f"EXTRA{k:02d}" for k in range(extra_markers)]
    return Capture(
        path=Path("synthetic.c3d"),
        format="c3d",
        rate_hz=rate_hz,
        units="mm",
        labels=tuple(labels),
        prefix=prefix,
        first_frame=1,
        time_s=trial["time_s"],
        points_mm=points,
    )


def play_in_thread(capture: Capture, name: str, speed: float, **options) -> threading.Thread:
    """Play ``capture`` as stream ``name`` in a daemon thread (waits for a consumer first)."""
    from waistmodel.live.player import play

    thread = threading.Thread(target=play, args=(capture, name, speed), kwargs=options, daemon=True)
    thread.start()
    return thread
