"""The recording of a live check: samples placed on frames as they arrive, the
:class:`~waistmodel.ingest.capture.Capture` the model reads, and the Motion-BIDS files it is kept
as (readable by ``waistmodel ingest``).

Frames: with a nominal rate each sample is the next frame, and a timestamp step of more than
:data:`GAP_FRAMES` frames (and 0.1 s) leaves the missed frames empty (NaN: a gap, as in a file);
with ``nominal_srate`` 0 the rate is measured on the first :data:`RATE_WINDOW_S` seconds of
timestamps (median step) and each sample goes to the frame nearest its time. A clock that starts
anywhere is fine: frames count from the first sample. Storage grows by doubling, so adding a
sample costs the same whatever the trial's length.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from waistmodel.bids_sheet import TWIST_TASK
from waistmodel.errors import InputError
from waistmodel.ingest.capture import Capture, finish_points
from waistmodel.labels import strip_prefixes
from waistmodel.live.stream import StreamLayout, check_rate

__all__ = ["GAP_FRAMES", "RATE_WINDOW_S", "Recording", "bids_paths"]

GAP_FRAMES = 3  # a timestamp step longer than this many frames (and 0.1 s) is a gap
RATE_WINDOW_S = 2.0  # irregular streams: the rate is measured on this many seconds
_TRACKSYS = "lsl"


def _rounded_rate(step_s: float) -> float:
    """1 / step, taken as the nearest whole rate when within 0.5 % of it."""
    rate = 1.0 / step_s
    whole = round(rate)
    return float(whole) if whole > 0 and abs(rate - whole) <= 0.005 * whole else rate


def bids_paths(out: Path, subject: str) -> dict[str, Path]:
    """Where a live recording of ``subject`` goes under ``out`` (Motion-BIDS names)."""
    label = "".join(ch for ch in subject if ch.isalnum()) or "live"
    folder = out / f"sub-{label}" / "motion"
    stem = f"sub-{label}_task-{TWIST_TASK}_tracksys-{_TRACKSYS}"
    return {
        "motion": folder / f"{stem}_motion.tsv",
        "channels": folder / f"{stem}_channels.tsv",
        "json": folder / f"{stem}_motion.json",
        "dataset": out / "dataset_description.json",
    }


class Recording:
    """The samples received so far, on frames (see the module's docstring)."""

    def __init__(self, layout: StreamLayout):
        self.layout = layout
        self.rate_hz = layout.rate_hz or None
        self.labels, self.prefix = strip_prefixes(layout.labels)
        self._points = np.full((1024, len(layout.labels), 3), np.nan)
        self.n_frames = 0
        self.samples = 0
        self.gaps: list[dict] = []
        self._t0: float | None = None
        self._last_t: float | None = None
        self._held: list[tuple[np.ndarray, np.ndarray]] = []  # irregular: until the rate is known

    def _grow(self, frames: int) -> None:
        if frames > self._points.shape[0]:
            size = max(frames, 2 * self._points.shape[0])
            grown = np.full((size, *self._points.shape[1:]), np.nan)
            grown[: self.n_frames] = self._points[: self.n_frames]
            self._points = grown

    def _positions(self, values: np.ndarray) -> np.ndarray:
        """(k, channels) stream values -> (k, markers, 3) mm, placeholders NaN (as the readers)."""
        points = values[:, self.layout.columns].astype(np.float64) * self.layout.scale_mm
        finish_points(points, 1.0, None)
        return points

    def add(self, values: np.ndarray, stamps_s: np.ndarray) -> int:
        """Add a chunk (k, channels) with its timestamps (k,); returns the samples added."""
        values = np.asarray(values, dtype=np.float64).reshape(len(stamps_s), -1)
        stamps = np.asarray(stamps_s, dtype=np.float64)
        if not stamps.size:
            return 0
        self.samples += stamps.size
        if self.rate_hz is None:
            self._held.append((values, stamps))
            every = np.concatenate([s for _, s in self._held])
            if every[-1] - every[0] >= RATE_WINDOW_S:
                self._measure_rate()
            return stamps.size
        self._place(values, stamps)
        return stamps.size

    def finish(self) -> None:
        """At the stop: place the samples still held for measuring an irregular stream's rate
        (the rate from what came; nothing when it cannot be measured)."""
        if self.rate_hz is None and sum(len(s) for _, s in self._held) >= 2:
            try:
                self._measure_rate()
            except InputError:
                pass

    def _measure_rate(self) -> None:
        """Irregular stream: the rate from the held timestamps; place the held samples."""
        every = np.concatenate([s for _, s in self._held])
        steps = np.diff(every)
        steps = steps[np.isfinite(steps) & (steps > 0)]
        if not steps.size:
            raise InputError(
                f"{self.layout.name}: nominal_srate is 0 and the timestamps do not advance; "
                "the rate cannot be measured: set the streaming app's frame rate"
            )
        rate = _rounded_rate(float(np.median(steps)))
        self.rate_hz = check_rate(rate, self.layout.name, "the timestamps give a rate of")
        held, self._held = self._held, []
        for chunk, times in held:
            self._place(chunk, times)

    def _frames_of(self, stamps: np.ndarray) -> np.ndarray:
        """Frame numbers of a chunk's samples (see the module's docstring)."""
        rate = self.rate_hz
        if self._t0 is None:
            self._t0 = float(stamps[0])
        if self.layout.rate_hz == 0:  # irregular: the nearest frame to each time
            if self._last_t is not None and stamps[0] < self._last_t - 0.5 / rate:
                self._t0 = float(stamps[0]) - self.n_frames / rate  # the clock went back
            frames = np.rint((stamps - self._t0) * rate).astype(np.int64)
            return np.maximum(frames, 0)
        previous = self._last_t if self._last_t is not None else stamps[0] - 1.0 / rate
        steps = np.diff(np.concatenate([[previous], stamps]))
        gap = (steps > GAP_FRAMES / rate) & (steps > 0.1)
        extra = np.where(gap, np.rint(steps * rate).astype(np.int64) - 1, 0)
        for k in np.flatnonzero(gap):
            self.gaps.append({"after_s": float(previous - self._t0), "missing_s": float(steps[k])})
        return self.n_frames + np.arange(stamps.size) + np.cumsum(extra)

    def _place(self, values: np.ndarray, stamps: np.ndarray) -> None:
        frames = self._frames_of(stamps)
        self._last_t = float(stamps[-1])
        top = int(frames.max()) + 1
        self._grow(top)
        self._points[frames] = self._positions(values)
        self.n_frames = max(self.n_frames, top)

    @property
    def duration_s(self) -> float:
        """The time the frames cover (0 before the rate is known)."""
        return self.n_frames / self.rate_hz if self.rate_hz else 0.0

    def capture(self) -> Capture | None:
        """The frames so far as a Capture (a view; None before the rate is known): the same
        values, labels, rate and frame numbers as reading the saved Motion-BIDS gives."""
        if not self.rate_hz or not self.n_frames:
            return None
        return Capture(
            path=Path(f"stream {self.layout.name}"),
            format="bids",
            rate_hz=float(self.rate_hz),
            units="mm",
            labels=self.labels,
            prefix=self.prefix,
            first_frame=1,
            time_s=np.arange(self.n_frames, dtype=np.float64) / self.rate_hz,
            points_mm=self._points[: self.n_frames],
        )

    def save(self, out: Path, subject: str, notes: dict) -> dict[str, Path]:
        """Write the frames as Motion-BIDS under ``out`` (values exact: shortest round-trip
        text, mm, ``n/a`` where missing); returns the paths written."""
        paths = bids_paths(out, subject)
        paths["motion"].parent.mkdir(parents=True, exist_ok=True)
        names = list(self.layout.labels)  # the stream's names; ingest strips a prefix as here
        channels = pd.DataFrame(
            [
                {"name": f"{name}_{axis}", "component": axis, "type": "POS"}
                | {"tracked_point": name, "units": "mm"}
                for name in names
                for axis in "xyz"
            ]
        )
        channels.to_csv(paths["channels"], sep="\t", index=False, lineterminator="\n")
        table = pd.DataFrame(self._points[: self.n_frames].reshape(self.n_frames, 3 * len(names)))
        table.to_csv(
            paths["motion"], sep="\t", header=False, index=False, na_rep="n/a", lineterminator="\n"
        )
        rate = float(self.rate_hz or 0.0)
        sidecar = {
            "TaskName": TWIST_TASK,
            "SamplingFrequency": rate,
            "RecordingDuration": round(self.duration_s, 6),
            "MotionChannelCount": 3 * len(names),
            "POSChannelCount": 3 * len(names),
            "TrackedPointsCount": len(names),
            "TrackingSystemName": f"Lab Streaming Layer stream {self.layout.name}",
            "MissingValues": "n/a",
            "SubjectArtefactDescription": "n/a",
        } | notes
        paths["json"].write_text(json.dumps(sidecar, indent=2) + "\n", encoding="utf-8")
        if not paths["dataset"].exists():
            description = {
                "Name": "waistmodel live check recordings",
                "BIDSVersion": "1.10.0",
                "DatasetType": "raw",
                "GeneratedBy": [{"Name": "waistmodel live"}],
            }
            paths["dataset"].write_text(json.dumps(description, indent=2) + "\n", "utf-8")
        return paths
