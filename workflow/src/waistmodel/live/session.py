"""The live check's loop (``waistmodel live``): resolve the stream, record, update the model and
the status, stop, keep what came (docs: Live check).

It stops when the model is precise enough (``precise``), at ``max_duration_s``
(``max_duration``), on Ctrl-C (``interrupted``) or when no sample has come for
:data:`LOST_AFTER_S` seconds (``stream_lost``; an outlet that comes back sooner, with the same
source, is picked up again by liblsl's recovery). Whatever the reason, the recording is written as
Motion-BIDS under the output folder, with ``live.json`` and the cohort sheet row to paste.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from waistmodel.errors import InputError
from waistmodel.ingest.readers import find_leg_markers
from waistmodel.labels import find_waist_roles
from waistmodel.live.model import LiveModel, unit_problem
from waistmodel.live.recorder import Recording, bids_paths
from waistmodel.live.status import status_line, status_record, write_page
from waistmodel.live.stream import StreamLayout, channel_records, stream_layout

__all__ = ["LOST_AFTER_S", "Latency", "open_stream", "record_live"]

LOST_AFTER_S = 5.0  # no sample for this long: the stream is lost
RESOLVE_TIMEOUT_S = 10.0
_MIN_UPDATE_S = 0.1  # updates at most this often
_STATUS_EVERY_S = 1.0
_PAGE_EVERY_S = 0.25  # the page reloads once a second: written four times as often


@dataclass
class Latency:
    """Sample arrival (pulled from the inlet) to the status that reflects it, per sample."""

    pending: list[tuple[float, int]] = field(default_factory=list)
    done: list[np.ndarray] = field(default_factory=list)

    def arrived(self, count: int) -> None:
        self.pending.append((time.perf_counter(), count))

    def reflected(self) -> None:
        now = time.perf_counter()
        if self.pending:
            waits = np.array([now - t for t, _ in self.pending])
            self.done.append(np.repeat(waits, [n for _, n in self.pending]))
            self.pending = []

    def summary(self) -> dict:
        every = np.concatenate(self.done) if self.done else np.zeros(0)
        if not every.size:
            return {"p50_s": None, "p95_s": None, "samples": 0}
        return {
            "p50_s": float(np.percentile(every, 50)),
            "p95_s": float(np.percentile(every, 95)),
            "max_s": float(every.max()),
            "samples": int(every.size),
        }


def open_stream(name: str, timeout_s: float = RESOLVE_TIMEOUT_S) -> tuple[Any, StreamLayout, dict]:
    """Resolve the stream ``name``, open an inlet (recovering) and read its layout; returns the
    ``pylsl.StreamInlet``, the layout and what identifies the stream (name, source, host)."""
    import pylsl

    found = pylsl.resolve_byprop("name", name, 1, timeout_s)
    if not found:
        raise InputError(
            f"stream {name!r}: no Lab Streaming Layer stream of that name within {timeout_s:g} s; "
            "start the capture system's LSL app (or waistmodel demo-stream), check the name and "
            "that LSLAPICFG gives a scope that reaches it"
        )
    source = f"stream {name!r}"
    inlet = pylsl.StreamInlet(found[0], max_buflen=60, max_chunklen=0, recover=True)
    info = inlet.info(timeout_s)
    kind = info.type()
    if kind.lower() != "mocap":
        raise InputError(
            f"{source}: type {kind!r}, not MoCap; give the name of the motion capture stream"
        )
    formats = {pylsl.cf_float32: "float32", pylsl.cf_double64: "double64"}
    records = channel_records(info)
    if records and len(records) != info.channel_count():
        raise InputError(
            f"{source}: its metadata describes {len(records)} channels but it has "
            f"{info.channel_count()}; fix the streaming app's channel metadata"
        )
    layout = stream_layout(
        records, info.nominal_srate(), source, formats.get(info.channel_format(), "other")
    )
    return inlet, layout, {"name": name, "source_id": info.source_id(), "hostname": info.hostname()}


def _pull(inlet, buffer: np.ndarray, recording: Recording, latency: Latency) -> int:
    """Move what the inlet holds into the recording; the number of samples."""
    from pylsl.util import LostError

    try:
        _, stamps = inlet.pull_chunk(
            timeout=0.02, max_samples=buffer.shape[0], dest_obj=buffer, min_samples=1
        )
    except LostError:
        return -1
    count = len(stamps)
    if count:
        latency.arrived(count)
        recording.add(buffer[:count], np.asarray(stamps))
    return count


class _Screen:
    """The terminal status line (rewritten in place on a terminal, one line a second else)."""

    def __init__(self):
        self.tty = sys.stdout.isatty()
        self.last = -np.inf

    def show(self, line: str, force: bool = False) -> None:
        now = time.perf_counter()
        if self.tty:
            sys.stdout.write("\r\x1b[2K" + line[:200])
        elif force or now - self.last >= _STATUS_EVERY_S:
            sys.stdout.write(line + "\n")
        else:
            return
        self.last = now
        sys.stdout.flush()

    def end(self) -> None:
        if self.tty:
            sys.stdout.write("\n")
            sys.stdout.flush()


def _roles(layout: StreamLayout, recording: Recording, mapping):
    waist = find_waist_roles(list(recording.labels), mapping, source=layout.name)
    return waist, find_leg_markers(list(recording.labels))


def record_live(
    inlet: Any,
    layout: StreamLayout,
    model: LiveModel,
    *,
    max_duration_s: float | None,
    page: Path | None,
    show: bool = True,
) -> dict:
    """Record and model until a stop; returns the stop, the recording, the last state and the
    latency (the caller keeps what came)."""
    recording = Recording(layout)
    dtype = np.float64 if layout.channel_format == "double64" else np.float32
    buffer = np.zeros((4096, layout.channel_count), dtype=dtype)
    latency, screen = Latency(), _Screen() if show else None
    start = time.perf_counter()
    last_data = start
    last_update = last_status = last_page = -np.inf
    busy_s, state, stop, note = 0.0, {"stage": "waiting", "reason": "no sample yet"}, None, ""
    units_checked = False
    try:
        while stop is None:
            count = _pull(inlet, buffer, recording, latency)
            now = time.perf_counter()
            if count > 0:
                last_data, note = now, ""
            elif now - last_data > 1.0:
                note = f"no sample for {now - last_data:.0f} s"
            if count < 0 or now - last_data > LOST_AFTER_S:
                stop = "stream_lost"
            elif max_duration_s is not None and now - start >= max_duration_s:
                stop = "max_duration"
            due = now - last_update >= max(_MIN_UPDATE_S, busy_s)
            if (latency.pending and due) or now - last_status >= _STATUS_EVERY_S or stop:
                capture = recording.capture()
                if capture is not None:
                    if not units_checked and recording.duration_s >= 2.0:
                        problem = unit_problem(capture, model.waist_roles)
                        if problem:
                            raise InputError(f"{layout.name}: {problem}")
                        units_checked = True
                    state = model.update(capture, exact=False)
                    if state.get("enough") and not state.get("exact"):
                        state = model.update(capture, exact=True)  # a stop is decided exactly
                busy_s = time.perf_counter() - now
                last_update = last_status = time.perf_counter()
                record = status_record(state, now - start, recording.samples, layout.name, note)
                if page is not None and now - last_page >= _PAGE_EVERY_S:
                    write_page(page, record, state.get("path"), final=False)
                    last_page = now
                latency.reflected()
                if screen:
                    screen.show(status_line(state, now - start, note))
                if state.get("enough"):
                    stop = "precise"
    except KeyboardInterrupt:
        stop = "interrupted"
    if screen:
        screen.end()
    return {
        "stop_reason": stop,
        "elapsed_s": time.perf_counter() - start,
        "recording": recording,
        "state": state,
        "latency": latency.summary(),
        "note": note,
    }


def check_out_dir(out: Path, subject: str) -> None:
    """Refuse an output folder that already holds this subject's live recording."""
    motion = bids_paths(out, subject)["motion"]
    if motion.exists() or (out / "live.json").exists():
        raise InputError(
            f"{out}: already holds a live recording ({motion.name} or live.json); give a new "
            "--out folder so that nothing recorded is overwritten"
        )


def roles_of(
    layout: StreamLayout, mapping: dict[str, str] | None
) -> tuple[dict[str, str], dict[str, str]]:
    """The waist roles (as files: :func:`~waistmodel.labels.find_waist_roles`) and leg markers
    of a stream, found on its prefix-stripped labels."""
    return _roles(layout, Recording(layout), mapping)
