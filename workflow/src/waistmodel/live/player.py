"""``waistmodel demo-stream``: play a marker file as an LSL MoCap stream, with the channel
metadata a vendor's LSL app gives (label, marker, type PositionX/Y/Z, unit), in real time or
``speed`` times faster; for demonstrations, tests and benchmarks."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from waistmodel.errors import InputError
from waistmodel.ingest.capture import Capture

__all__ = ["make_outlet", "play"]

_UNIT_WORDS = {"mm": ("millimeters", 1.0), "m": ("meters", 0.001)}


def make_outlet(
    name: str,
    labels: list[str],
    rate_hz: float,
    unit: str = "mm",
    source_id: str | None = None,
    chunk: int = 0,
) -> Any:
    """An LSL outlet of type MoCap with one float32 channel per coordinate and vendor-style
    metadata (``desc/channels/channel``: label ``NAME_X``, marker, type, unit)."""
    import pylsl

    word = _UNIT_WORDS[unit][0]
    info = pylsl.StreamInfo(
        name, "MoCap", 3 * len(labels), rate_hz, pylsl.cf_float32, source_id or f"wm-{name}"
    )
    desc = info.desc()
    desc.append_child("acquisition").append_child_value("manufacturer", "waistmodel demo-stream")
    channels = desc.append_child("channels")
    for label in labels:
        for axis in "XYZ":
            channel = channels.append_child("channel")
            channel.append_child_value("label", f"{label}_{axis}")
            channel.append_child_value("marker", label)
            channel.append_child_value("type", f"Position{axis}")
            channel.append_child_value("unit", word)
    return pylsl.StreamOutlet(info, chunk)


def play(
    capture: Capture,
    name: str = "waistmodel-demo",
    speed: float = 1.0,
    *,
    irregular: bool = False,
    unit: str = "mm",
    clock_start_s: float = 5000.0,
    stop_after_s: float | None = None,
    from_s: float = 0.0,
    wait_s: float = 60.0,
    linger_s: float = 1.0,
    source_id: str | None = None,
    outlet: Any = None,
    labels: list[str] | None = None,
) -> dict:
    """Play ``capture`` as a MoCap stream ``name``; returns what was sent.

    Timestamps are the stream's own clock, ``clock_start_s`` plus the capture's time (not
    scaled by ``speed``: a consumer measures the true rate from them). ``irregular``: nominal rate
    0; ``unit``: "mm" or "m"; ``stop_after_s``: stop part-way (capture time), as a lost stream
    does; ``from_s``: start there (capture time), as an outlet that comes back does;
    ``wait_s``: how long to wait for a consumer before playing; ``linger_s``: how long the outlet
    stays open after the last sample (so that a consumer receives it).
    """
    if not (np.isfinite(speed) and speed > 0):
        raise InputError(f"--speed must be a positive factor, got {speed!r}")
    if unit not in _UNIT_WORDS:
        raise InputError(f"unit must be mm or m, got {unit!r}")
    shown = labels or [
        f"{capture.prefix}:{label}" if capture.prefix else label for label in capture.labels
    ]
    if outlet is None:
        rate = 0.0 if irregular else capture.rate_hz
        outlet = make_outlet(name, shown, rate, unit, source_id)
    if wait_s and not outlet.wait_for_consumers(wait_s):
        raise InputError(f"stream {name!r}: no consumer connected within {wait_s:g} s")
    data = (capture.points_mm * _UNIT_WORDS[unit][1]).reshape(capture.n_frames, -1)
    data = data.astype(np.float32)
    times = capture.time_s - capture.time_s[0]
    last = capture.n_frames if stop_after_s is None else int(np.searchsorted(times, stop_after_s))
    first = int(np.searchsorted(times, from_s))
    start = time.perf_counter()
    sent = first
    while sent < last:
        played_s = from_s + (time.perf_counter() - start) * speed
        due = int(np.searchsorted(times, played_s, "right"))
        due = min(due, last)
        if due > sent:  # one chunk, each sample with its own timestamp
            outlet.push_chunk(data[sent:due], (clock_start_s + times[sent:due]).tolist())
        sent = due
        time.sleep(0.005)
    time.sleep(linger_s)
    return {"stream": name, "samples": sent - first, "seconds": time.perf_counter() - start}
