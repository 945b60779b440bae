"""The pelvis algorithm (docs: Method, "Pelvis centre and subject frame"): gap filling, low-pass,
centroid, subject frame, H.

Pipeline of :func:`compute_pelvis`, given a capture and its waist markers (four, or three with a
sacral marker): trim the frames before the first and after the last frame where every waist
marker is seen (never extrapolated), fill short gaps by cubic spline, rebuild one of four waist
markers missing over a longer gap from the other three as a rigid body (three markers: refused),
low-pass the markers with a zero-lag Butterworth filter, take the pelvis centre (the centroid of
four; with a sacral marker the midpoint of midASIS and the sacrum), decide the lab vertical
(:mod:`waistmodel.ingest.vertical`), find the standing phase, build the subject frame from it
(origin = mean standing centre, X = horizontal back-to-front direction, Z up, Y = Z x X to the
left) and measure the leg length H; or take the frame and H from a static trial
(:func:`static_frame`), and then the trial needs no standing phase.
:func:`markers_table` lays out every marker of the capture as one long table. The gap fill, the
rigid-body rebuild and the low-pass are :mod:`waistmodel.ingest.signals`.

This module is pure computation: it knows no paths, provenance or command line. The ingest
stage that reads the file and writes the results is :func:`waistmodel.ingest.stage.run_ingest`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import pandas as pd

from waistmodel.errors import InputError
from waistmodel.ingest.markertable import markers_batches, markers_table
from waistmodel.ingest.signals import (
    check_length,
    fill_short_gaps,
    lowpass,
    rebuild_long_gaps,
    trim_edges,
)
from waistmodel.ingest.vertical import Vertical, decide_up, up_label
from waistmodel.labels import BACK_ROLES, FRONT_ROLES, waist_layout

__all__ = [
    "PelvisResult",
    "StaticFrame",
    "compute_pelvis",
    "horizontal_extent",
    "marker_span",
    "markers_batches",
    "markers_table",
    "pelvis_centre",
    "standing_phase",
    "static_frame",
    "subject_frame",
]

#: plausible span of the four waist markers (mm): 150-450 mm on an adult, with a margin
WAIST_SPAN_MM = (100.0, 600.0)
#: a pelvis centre whose horizontal extent is larger than this (mm) is walking or stepping
MAX_TRAVEL_MM = 1000.0
_EXTENT_BLOCK_FRAMES = 1 << 13  # frames projected at a time by horizontal_extent
_COUNT_WORDS = {3: "three", 4: "four"}
_UNIT_NAMES = {1.0: "millimetres", 10.0: "centimetres", 1000.0: "metres"}


def pelvis_centre(waist: np.ndarray) -> np.ndarray:
    """Pelvis centre (n, 3) of the waist markers; NaN wherever one of them is missing.

    Four markers (n, 4, 3): their centroid. Three (n, 3, 3: LASI, RASI, sacrum, the order of
    :data:`~waistmodel.labels.SACRAL_ROLES`): the midpoint of midASIS and the sacral marker,
    the point the four corners' centroid gives when the sacral marker sits at the PSIS midpoint.

    >>> sacral = np.array([[[100.0, 120, 0], [100, -120, 0], [-100, 0, 30]]])
    >>> pelvis_centre(sacral).tolist()
    [[0.0, 0.0, 15.0]]
    """
    if waist.shape[1] == 3:
        return (waist[:, :2].mean(axis=1) + waist[:, 2]) / 2.0
    return waist.mean(axis=1)


def standing_phase(horizontal: np.ndarray, rate_hz: float, radius_mm: float) -> int:
    """Number of frames of the initial standing phase.

    Standing lasts while the horizontal pelvis centre (n, 2) stays within ``radius_mm`` of its
    median over the first half second.
    """
    head = horizontal[: max(1, int(0.5 * rate_hz))]
    start = np.nanmedian(head, axis=0)
    away = np.linalg.norm(horizontal - start, axis=1) > radius_mm
    return int(np.argmax(away)) if away.any() else horizontal.shape[0]


def marker_span(waist: np.ndarray) -> float:
    """Median over frames of the largest distance between two of the waist markers (n, k, 3).

    >>> square = np.array([[[0, 0, 0], [300, 0, 0], [0, 200, 0], [300, 200, 0]]], float)
    >>> round(marker_span(square), 3)
    360.555
    """
    k = waist.shape[1]
    pairs = [(a, b) for a in range(k) for b in range(a + 1, k)]
    # the largest pair distance of each frame, pair by pair (np.maximum keeps NaN as max does;
    # each distance squared in place, summed and rooted, as np.linalg.norm does)
    largest = np.full(waist.shape[0], -np.inf)
    for a, b in pairs:
        step = waist[:, a] - waist[:, b]
        step *= step
        np.maximum(largest, np.sqrt(step.sum(axis=1)), out=largest)
    finite = largest[np.isfinite(largest)]
    return float(np.median(finite)) if finite.size else float("nan")


def horizontal_extent(horizontal: np.ndarray) -> float:
    """Horizontal extent (mm) of a path (n, 2, NaN allowed): its largest width over directions
    2.5° apart (at most 0.03 % short of the largest distance between two of its points).

    >>> round(horizontal_extent(np.array([[0.0, 0.0], [600.0, 800.0]])))
    1000
    """
    angles = np.deg2rad(np.arange(0.0, 180.0, 2.5))
    directions = np.stack([np.cos(angles), np.sin(angles)])
    highest = np.full(angles.size, np.nan)
    lowest = np.full(angles.size, np.nan)
    # in blocks of frames: the projections of a long trial on all 72 directions at once would
    # take 72 numbers per frame (fmax/fmin skip NaN as nanmax/nanmin do)
    for start in range(0, horizontal.shape[0], _EXTENT_BLOCK_FRAMES):
        along = horizontal[start : start + _EXTENT_BLOCK_FRAMES] @ directions
        highest = np.fmax(highest, np.fmax.reduce(along, axis=0))
        lowest = np.fmin(lowest, np.fmin.reduce(along, axis=0))
    return float(np.max(highest - lowest))


def _check_units(span: float, units: str, name: object, count: int = 4) -> None:
    """Refuse a file whose waist-marker span is implausible for an adult in its stated units."""
    low, high = WAIST_SPAN_MM
    if low <= span <= high:
        return
    stated = {"mm": 1.0, "cm": 10.0, "m": 1000.0}.get(units.strip().lower())
    guess = "".join(  # the unit that would make the span plausible
        f"are {unit} read as {_UNIT_NAMES[stated]}? "
        for scale, unit in _UNIT_NAMES.items()
        if stated in _UNIT_NAMES and scale != stated and low <= span * scale / stated <= high
    )
    shown = f"{span:.3g}" if span < 1000 else f"{span:.0f}"
    raise InputError(
        f"{name}: the {_COUNT_WORDS.get(count, count)} waist markers span {shown} mm (median "
        f"over frames of the largest distance between two of them; file units {units!r}), "
        "implausible for an adult pelvis "
        f"(150-450 mm); {guess}check the file's units"
    )


def subject_frame(origin, forward: np.ndarray, up: np.ndarray, what: str = "waist") -> np.ndarray:
    """Rotation (3, 3) whose rows are the subject axes X (anterior), Y (left), Z (up) in the lab;
    ``what`` (the file and its markers) begins the message when front and back coincide."""
    forward = forward - np.dot(forward, up) * up
    norm = np.linalg.norm(forward)
    if not norm > 0:
        raise InputError(
            f"{what}: the front and back waist markers coincide horizontally while standing; "
            "cannot orient the subject frame; check which markers play these roles"
        )
    x_axis = forward / norm
    return np.stack([x_axis, np.cross(up, x_axis), up])


@dataclass(frozen=True)
class PelvisResult:
    """The pelvis stage's result: the columns of pelvis.parquet and its metadata."""

    columns: dict[str, np.ndarray]
    meta: dict
    waist_mm: np.ndarray  # (n_frames, 4, 3) filled and filtered waist markers, role order

    @functools.cached_property
    def table(self) -> pd.DataFrame:
        """:attr:`columns` as a pandas DataFrame."""
        return pd.DataFrame(self.columns, copy=False)  # the columns' arrays, not a copy


def _measured_leg_length(capture, leg_roles: dict[str, str], stand: slice) -> float | None:
    """Mean hip-ankle marker distance while standing, left and right averaged; None if absent."""
    index = {label: i for i, label in enumerate(capture.labels)}
    lengths = [
        np.nanmean(
            np.linalg.norm(
                capture.points_mm[stand, index[leg_roles[f"{side}_hip"]]]
                - capture.points_mm[stand, index[leg_roles[f"{side}_ankle"]]],
                axis=1,
            )
        )
        for side in ("left", "right")
        if f"{side}_hip" in leg_roles and f"{side}_ankle" in leg_roles
    ]
    finite = [value for value in lengths if np.isfinite(value)]
    return float(np.mean(finite)) if finite else None


@dataclass(frozen=True)
class _Track:
    """The waist markers of the kept frames (``trim``), filled, rebuilt and low-passed."""

    waist: np.ndarray  # (n_kept, k, 3)
    filled: np.ndarray  # (n_kept,)
    rebuilt: list
    centre: np.ndarray  # (n_kept, 3)
    trim: dict  # see waistmodel.ingest.signals.trim_edges

    @property
    def kept(self) -> slice:
        """The kept frames of the capture."""
        return slice(self.trim["first"], self.trim["stop"])


def _waist_track(capture, waist_roles: dict[str, str], settings: dict) -> _Track:
    """The waist markers trimmed to the frames where all are seen, filled, rebuilt and
    low-passed, their pelvis centre, and the units checked."""
    rate = capture.rate_hz
    name = capture.path
    check_length(capture, settings)
    index = {label: i for i, label in enumerate(capture.labels)}
    # the waist markers' own array, C-ordered (one copy; float64 already)
    columns = [index[waist_roles[r]] for r in waist_roles]
    waist = np.take(capture.points_mm, columns, axis=1).astype(np.float64, copy=False)
    trim = trim_edges(waist, waist_roles, rate, name)
    waist = waist[trim["first"] : trim["stop"]]
    n, k = waist.shape[:2]
    filled = np.zeros(n, dtype=bool)
    max_gap = round(settings["max_gap_s"] * rate)
    for m in range(k):
        waist[:, m], done = fill_short_gaps(waist[:, m], max_gap)
        filled |= done
    rebuilt = rebuild_long_gaps(waist, filled, rate, waist_roles, settings, name, trim["first"])
    waist = lowpass(  # in place, on the waist markers' own array (a view when C-ordered)
        waist.reshape(n, 3 * k),
        rate,
        settings["lowpass_hz"],
        settings["filter_order_total"],
        copy=False,
    ).reshape(n, k, 3)
    centre = pelvis_centre(waist)
    # plausible for the units? judged from the size of the pelvis, whatever the motion
    _check_units(marker_span(waist), capture.units, name, k)
    return _Track(waist, filled, rebuilt, centre, trim)


def _standing_frame(waist, centre, stand: slice, waist_roles: dict[str, str], up: np.ndarray, name):
    """Origin (mean centre) and rotation of the subject frame over the standing frames that hold
    every waist marker (a frame missing one is left out of every mean)."""
    roles, layout = list(waist_roles), waist_layout(waist_roles)
    seen = np.flatnonzero(~np.isnan(centre[stand]).any(axis=1)) + (stand.start or 0)
    front_roles, back_roles = FRONT_ROLES[layout], BACK_ROLES[layout]
    front = waist[seen][:, [roles.index(r) for r in front_roles]].mean(axis=(0, 1))
    back = waist[seen][:, [roles.index(r) for r in back_roles]].mean(axis=(0, 1))
    shown = "/".join(waist_roles[r] for r in front_roles + back_roles)
    origin = centre[seen].mean(axis=0)
    return origin, subject_frame(origin, front - back, up, f"{name} ({shown})")


def _horizontal(centre: np.ndarray, up: np.ndarray) -> np.ndarray:
    """The two lab coordinates across the vertical axis ``up`` (n, 2)."""
    return centre @ np.stack([np.roll(up, 1), np.roll(up, 2)]).T


@dataclass(frozen=True)
class StaticFrame:
    """The subject frame and leg length measured on a static (standing-only) trial."""

    origin_mm: np.ndarray  # (3,) lab frame: the mean pelvis centre while standing
    rotation: np.ndarray  # (3, 3) rows X, Y, Z of the subject frame in the lab
    up_lab: np.ndarray  # (3,) the lab vertical
    standing_s: float  # how long the static trial stands (its frames with every waist marker)
    leg_length_mm: float | None  # mean hip-ankle distance, None without those markers
    up_source: str = ""  # how the static trial's vertical was found


def static_frame(
    capture,
    waist_roles: dict[str, str],
    leg_roles: dict[str, str],
    settings: dict,
    up: str | None = None,
) -> StaticFrame:
    """Measure the subject frame and H on a static trial; refuse one in which the pelvis moves.

    The whole trial must stay within ``standing_radius_mm`` of where the pelvis starts (the
    standing circle of :func:`standing_phase`); the same gap filling, filter and units check as
    :func:`compute_pelvis` apply, and the vertical is decided the same way (``up``: given).
    """
    rate = capture.rate_hz
    name = capture.path
    track = _waist_track(capture, waist_roles, settings)
    vertical = decide_up(capture, waist_roles, leg_roles, up)
    horizontal = _horizontal(track.centre, vertical.up)
    radius = settings["standing_radius_mm"]
    n_stand = standing_phase(horizontal, rate, radius)
    if n_stand < horizontal.shape[0]:
        start = np.nanmedian(horizontal[: max(1, int(0.5 * rate))], axis=0)
        far = float(np.nanmax(np.linalg.norm(horizontal - start, axis=1)))
        raise InputError(
            f"{name}: not a static trial: the pelvis leaves the standing circle "
            f"(standing_radius_mm = {radius:g} mm about where it starts) at t = "
            f"{capture.time_s[track.trim['first'] + n_stand]:.2f} s and moves up to {far:.0f} mm "
            "away; record the subject standing still, or raise standing_radius_mm"
        )
    stand = slice(0, horizontal.shape[0])
    origin, rotation = _standing_frame(
        track.waist, track.centre, stand, waist_roles, vertical.up, name
    )
    return StaticFrame(
        origin_mm=origin,
        rotation=rotation,
        up_lab=vertical.up,
        standing_s=horizontal.shape[0] / rate,
        leg_length_mm=_measured_leg_length(capture, leg_roles, track.kept),
        up_source=vertical.source,
    )


def _own_frame(track: _Track, waist_roles: dict, up: np.ndarray, settings: dict, rate, name):
    """The subject frame from the trial's own standing phase: (origin, rotation, standing mask,
    the standing slice of the kept frames)."""
    horizontal = _horizontal(track.centre, up)
    n_stand = standing_phase(horizontal, rate, settings["standing_radius_mm"])
    if n_stand < settings["min_standing_s"] * rate:
        raise InputError(
            f"{name}: no standing phase at the start ({n_stand / rate:.2f} s still, need "
            f"{settings['min_standing_s']:g} s within {settings['standing_radius_mm']:g} mm); "
            "the subject frame is built from it: record standing first, or give a static trial"
        )
    stand = slice(0, n_stand)
    origin, rotation = _standing_frame(track.waist, track.centre, stand, waist_roles, up, name)
    standing = np.zeros(track.centre.shape[0], dtype=bool)
    standing[stand] = True
    return origin, rotation, standing, stand


def _leg_length(capture, leg_roles, given, frame, stand, name) -> tuple[float | None, str | None]:
    """H and where it comes from: the sheet, the standing markers, or the static trial's."""
    if given is not None:
        if not given > 0:
            raise InputError(f"{name}: leg_length_mm must be positive, got {given}")
        return given, "sheet"
    if frame is None:
        measured = _measured_leg_length(capture, leg_roles, stand)
        return measured, None if measured is None else "markers"
    return frame.leg_length_mm, None if frame.leg_length_mm is None else "static markers"


def compute_pelvis(
    capture,
    waist_roles: dict[str, str],
    leg_roles: dict[str, str],
    leg_length_mm: float | None,
    settings: dict,
    frame: StaticFrame | None = None,
    up: str | None = None,
) -> PelvisResult:
    """Run the pelvis stage on a capture (see :mod:`waistmodel.ingest.capture`).

    Without ``frame`` the subject frame and H come from the trial's own standing phase; with a
    :class:`StaticFrame` (:func:`static_frame`) they come from the static trial, the trial needs
    no standing phase and its ``standing`` column is all False. ``up`` (``"+y"``): the lab
    vertical given (``--up``), else decided from the data (:func:`~waistmodel.ingest.vertical.
    decide_up`; with a static trial, the static trial's). Frames before the first and after the
    last frame with every waist marker are dropped (``meta["trimmed"]``).
    """
    rate = capture.rate_hz
    name = capture.path
    track = _waist_track(capture, waist_roles, settings)
    if frame is None:
        vertical = decide_up(capture, waist_roles, leg_roles, up)
    else:
        vertical = Vertical(
            frame.up_lab, up_label(frame.up_lab), f"static trial: {frame.up_source}"
        )
    extent = horizontal_extent(_horizontal(track.centre, vertical.up))
    if extent > MAX_TRAVEL_MM:
        raise InputError(
            f"{name}: the pelvis centre travels {extent:.0f} mm horizontally (more than "
            f"{MAX_TRAVEL_MM:.0f} mm): walking or stepping, not twisting in place; record the "
            "waist-twisting trial with the feet kept in one place"
        )
    stand = None
    if frame is None:
        origin, rotation, standing, stand = _own_frame(
            track, waist_roles, vertical.up, settings, rate, name
        )
        standing_s = int(standing.sum()) / rate
        stand = slice(track.kept.start + stand.start, track.kept.start + stand.stop)
    else:
        standing = np.zeros(track.centre.shape[0], dtype=bool)
        origin, rotation, standing_s = frame.origin_mm, frame.rotation, frame.standing_s
    leg_length_mm, source = _leg_length(capture, leg_roles, leg_length_mm, frame, stand, name)
    return PelvisResult(
        _columns(capture, track, origin, rotation, standing),
        _meta(capture, track, waist_roles, leg_roles, vertical, settings)
        | {
            "leg_length_mm": leg_length_mm,
            "leg_length_source": source,
            "standing_s": standing_s,
            "subject_frame": {"origin_mm": origin, "rotation": rotation, "up_lab": vertical.up},
        },
        track.waist,
    )


def _columns(capture, track: _Track, origin, rotation, standing) -> dict[str, np.ndarray]:
    """The columns of pelvis.parquet, over the kept frames."""
    centre = track.centre
    local = (centre - origin) @ rotation.T
    frames = capture.first_frame + track.trim["first"] + np.arange(centre.shape[0])
    return {
        "frame": frames.astype(np.int64),
        "time_s": capture.time_s[track.kept],
        "x_mm": centre[:, 0],
        "y_mm": centre[:, 1],
        "z_mm": centre[:, 2],
        "filled": track.filled,
        "X_mm": local[:, 0],
        "Y_mm": local[:, 1],
        "Z_mm": local[:, 2],
        "standing": standing,
    }


def _meta(capture, track: _Track, waist_roles, leg_roles, vertical: Vertical, settings) -> dict:
    """pelvis.parquet's metadata that the markers, the trim and the vertical give."""
    trim = {k: v for k, v in track.trim.items() if k not in ("first", "stop")}
    return {
        "rate_hz": capture.rate_hz,
        "n_frames": int(track.centre.shape[0]),
        "units_found": capture.units,
        "waist_markers": dict(waist_roles),
        "pelvis_layout": waist_layout(waist_roles),
        "leg_markers": dict(leg_roles),
        "filled_samples": int(track.filled.sum()),
        "rebuilt_gaps": track.rebuilt,
        "trimmed": trim | {"frames_in_file": capture.n_frames},
        "up_lab": vertical.lab,
        "up_source": vertical.source,
        "settings": settings,
    }
