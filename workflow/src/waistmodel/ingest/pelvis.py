"""The pelvis algorithm (docs: Method, "Pelvis centre and subject frame"): gap filling, low-pass,
centroid, subject frame, H.

Pipeline of :func:`compute_pelvis`, given a capture and its four waist markers: fill short gaps by
cubic spline, rebuild one waist marker missing over a longer gap from the other three as a rigid
body, low-pass the four markers with a zero-lag Butterworth filter, take their centroid, find the
standing phase, build the subject frame from it (origin = mean standing centre, X = horizontal
back-to-front direction, Z up, Y = Z x X to the left) and measure the leg length H; or take the
frame and H from a static trial (:func:`static_frame`), and then the trial needs no standing phase.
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
import pyarrow as pa

from waistmodel.errors import InputError
from waistmodel.ingest.signals import fill_short_gaps, lowpass, nan_runs, rebuild_rigid
from waistmodel.labels import BACK_ROLES, FRONT_ROLES, waist_layout

__all__ = [
    "PelvisResult",
    "StaticFrame",
    "compute_pelvis",
    "horizontal_extent",
    "marker_span",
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
_UNIT_NAMES = {1.0: "millimetres", 10.0: "centimetres", 1000.0: "metres"}


def pelvis_centre(waist: np.ndarray) -> np.ndarray:
    """Centroid (n, 3) of the four waist markers (n, 4, 3); NaN wherever one of them is missing."""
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
    """Median over frames of the largest distance between two of the four waist markers (n, 4, 3).

    >>> square = np.array([[[0, 0, 0], [300, 0, 0], [0, 200, 0], [300, 200, 0]]], float)
    >>> round(marker_span(square), 3)
    360.555
    """
    pairs = [(a, b) for a in range(4) for b in range(a + 1, 4)]
    largest = np.stack([np.linalg.norm(waist[:, a] - waist[:, b], axis=1) for a, b in pairs])
    finite = largest.max(axis=0)[np.isfinite(largest.max(axis=0))]
    return float(np.median(finite)) if finite.size else float("nan")


def horizontal_extent(horizontal: np.ndarray) -> float:
    """Horizontal extent (mm) of a path (n, 2, NaN allowed): its largest width over directions
    2.5° apart (at most 0.03 % short of the largest distance between two of its points).

    >>> round(horizontal_extent(np.array([[0.0, 0.0], [600.0, 800.0]])))
    1000
    """
    angles = np.deg2rad(np.arange(0.0, 180.0, 2.5))
    along = horizontal @ np.stack([np.cos(angles), np.sin(angles)])
    return float(np.max(np.nanmax(along, axis=0) - np.nanmin(along, axis=0)))


def _check_units(span: float, units: str, name: object) -> None:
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
        f"{name}: the four waist markers span {shown} mm (median over frames of the largest "
        f"distance between two of them; file units {units!r}), implausible for an adult pelvis "
        f"(150-450 mm); {guess}check the file's units"
    )


def _up_axis(centre: np.ndarray, ankles: np.ndarray | None) -> np.ndarray:
    """Lab vertical (unit vector along a lab axis): from ankles to pelvis, else +Z."""
    if ankles is None:
        return np.array([0.0, 0.0, 1.0])
    direction = np.nanmean(centre - ankles, axis=0)
    axis = int(np.argmax(np.abs(direction)))
    up = np.zeros(3)
    up[axis] = np.sign(direction[axis])
    return up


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
        return pd.DataFrame(self.columns)


def _rebuild_long_gaps(waist, filled, rate: float, waist_roles: dict, max_rebuild_s: float, name):
    """Rebuild, in place, each waist marker's interior gap from the other three (rigid body).

    ``filled`` is updated; returns one record per rebuilt gap. Refuses gaps longer than
    ``max_rebuild_s`` and gaps during which another waist marker is missing too.
    """
    roles = list(waist_roles)
    n = waist.shape[0]
    missing = np.isnan(waist).any(axis=2)
    complete = np.flatnonzero(~missing.any(axis=1))
    rebuilt = []
    for m in range(4):
        for start, stop in nan_runs(missing[:, m]):
            if start == 0 or stop == n:
                continue  # trial ends are never extrapolated
            duration = (stop - start) / rate
            where = f"{waist_roles[roles[m]]!r} ({roles[m]}) from t = {start / rate:.2f} s"
            if duration > max_rebuild_s:
                raise InputError(
                    f"{name}: waist marker {where} is missing for {duration:.2f} s, longer than "
                    f"the fill limit max_rebuild_s = {max_rebuild_s:g} s; trim the trial or "
                    "raise the limit"
                )
            if np.delete(missing[start:stop], m, axis=1).any():
                raise InputError(
                    f"{name}: waist marker {where} is missing for {duration:.2f} s while another "
                    "waist marker is missing too; a rigid-body rebuild needs the other three"
                )
            # the marker's place on the pelvis is taken from the frames near the gap
            near = complete[np.abs(complete - (start + stop) / 2) <= max(2 * rate, stop - start)]
            near = near if near.size >= 3 else complete
            if near.size < 3:
                raise InputError(f"{name}: too few frames with all four waist markers to rebuild")
            rebuild_rigid(waist, m, np.arange(start, stop), near)
            filled[start:stop] = True
            rebuilt.append(
                {"marker": waist_roles[roles[m]], "start_s": start / rate, "duration_s": duration}
            )
    return rebuilt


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


def _waist_track(capture, waist_roles: dict[str, str], leg_roles: dict[str, str], settings):
    """The four waist markers filled, rebuilt and low-passed, their centroid, units checked, and
    the lab vertical (from the ankle markers to the pelvis, else +Z).

    Returns ``(waist (n, 4, 3), filled (n,), rebuilt gaps, centre (n, 3), valid (n,), up (3,))``.
    """
    rate = capture.rate_hz
    name = capture.path
    index = {label: i for i, label in enumerate(capture.labels)}
    waist = capture.points_mm[:, [index[waist_roles[r]] for r in waist_roles], :].astype(float)
    n = waist.shape[0]
    filled = np.zeros(n, dtype=bool)
    max_gap = round(settings["max_gap_s"] * rate)
    for m in range(4):
        waist[:, m], done = fill_short_gaps(waist[:, m], max_gap)
        filled |= done
    rebuilt = _rebuild_long_gaps(waist, filled, rate, waist_roles, settings["max_rebuild_s"], name)
    waist = lowpass(
        waist.reshape(n, 12), rate, settings["lowpass_hz"], settings["filter_order_total"]
    ).reshape(n, 4, 3)
    centre = pelvis_centre(waist)
    valid = ~np.isnan(centre).any(axis=1)
    if valid.sum() < 2 * rate:
        lost = np.isnan(waist).any(axis=2).mean(axis=0)  # per marker, after filling
        role = list(waist_roles)[int(np.argmax(lost))]
        raise InputError(
            f"{name}: fewer than 2 s with all four waist markers visible ({valid.sum() / rate:.2f}"
            f" s); {waist_roles[role]!r} ({role}) is missing in {100 * lost.max():.0f} % of the "
            "frames; check the labelling or map the waist markers with --markers"
        )
    # plausible for the units? judged from the size of the pelvis, whatever the motion
    _check_units(marker_span(waist), capture.units, name)
    ankles = None
    if {"left_ankle", "right_ankle"} <= set(leg_roles):
        ankles = np.nanmean(
            capture.points_mm[:, [index[leg_roles["left_ankle"]], index[leg_roles["right_ankle"]]]],
            axis=1,
        )
    up = _up_axis(centre[valid], None if ankles is None else ankles[valid])
    return waist, filled, rebuilt, centre, valid, up


def _standing_frame(waist, centre, stand: slice, waist_roles: dict[str, str], up: np.ndarray, name):
    """Origin (mean centre) and rotation of the subject frame over the standing frames that hold
    all four waist markers (a frame missing one is left out of every mean)."""
    roles, layout = list(waist_roles), waist_layout(waist_roles)
    seen = np.flatnonzero(~np.isnan(centre[stand]).any(axis=1)) + (stand.start or 0)
    front_roles, back_roles = FRONT_ROLES[layout], BACK_ROLES[layout]
    front = waist[seen][:, [roles.index(r) for r in front_roles]].mean(axis=(0, 1))
    back = waist[seen][:, [roles.index(r) for r in back_roles]].mean(axis=(0, 1))
    shown = "/".join(waist_roles[r] for r in front_roles + back_roles)
    origin = centre[seen].mean(axis=0)
    return origin, subject_frame(origin, front - back, up, f"{name} ({shown})")


@dataclass(frozen=True)
class StaticFrame:
    """The subject frame and leg length measured on a static (standing-only) trial."""

    origin_mm: np.ndarray  # (3,) lab frame: the mean pelvis centre while standing
    rotation: np.ndarray  # (3, 3) rows X, Y, Z of the subject frame in the lab
    up_lab: np.ndarray  # (3,) the lab vertical
    standing_s: float  # how long the static trial stands (its frames with all four markers)
    leg_length_mm: float | None  # mean hip-ankle distance, None without those markers


def static_frame(
    capture, waist_roles: dict[str, str], leg_roles: dict[str, str], settings: dict
) -> StaticFrame:
    """Measure the subject frame and H on a static trial; refuse one in which the pelvis moves.

    The whole trial must stay within ``standing_radius_mm`` of where the pelvis starts (the
    standing circle of :func:`standing_phase`); the same gap filling, filter and units check as
    :func:`compute_pelvis` apply.
    """
    rate = capture.rate_hz
    name = capture.path
    waist, _, _, centre, valid, up = _waist_track(capture, waist_roles, leg_roles, settings)
    first, last = (int(i) for i in np.flatnonzero(valid)[[0, -1]])
    horizontal = centre[first : last + 1] @ np.stack([np.roll(up, 1), np.roll(up, 2)]).T
    radius = settings["standing_radius_mm"]
    n_stand = standing_phase(horizontal, rate, radius)
    if n_stand < horizontal.shape[0]:
        start = np.nanmedian(horizontal[: max(1, int(0.5 * rate))], axis=0)
        far = float(np.nanmax(np.linalg.norm(horizontal - start, axis=1)))
        raise InputError(
            f"{name}: not a static trial: the pelvis leaves the standing circle "
            f"(standing_radius_mm = {radius:g} mm about where it starts) at t = "
            f"{capture.time_s[first + n_stand]:.2f} s and moves up to {far:.0f} mm away; record "
            "the subject standing still, or raise standing_radius_mm"
        )
    stand = slice(first, last + 1)
    origin, rotation = _standing_frame(waist, centre, stand, waist_roles, up, name)
    return StaticFrame(
        origin_mm=origin,
        rotation=rotation,
        up_lab=up,
        standing_s=int(valid[stand].sum()) / rate,
        leg_length_mm=_measured_leg_length(capture, leg_roles, stand),
    )


def compute_pelvis(
    capture,
    waist_roles: dict[str, str],
    leg_roles: dict[str, str],
    leg_length_mm: float | None,
    settings: dict,
    frame: StaticFrame | None = None,
) -> PelvisResult:
    """Run the pelvis stage on a capture (see :mod:`waistmodel.ingest.capture`).

    Without ``frame`` the subject frame and H come from the trial's own standing phase; with a
    :class:`StaticFrame` (:func:`static_frame`) they come from the static trial, the trial needs
    no standing phase and its ``standing`` column is all False.
    """
    rate = capture.rate_hz
    name = capture.path
    waist, filled, rebuilt, centre, valid, up = _waist_track(
        capture, waist_roles, leg_roles, settings
    )
    n = waist.shape[0]

    # vertical, standing phase and the subject frame
    up = up if frame is None else frame.up_lab
    first_valid = int(np.argmax(valid))
    horizontal = centre[first_valid:] @ np.stack([np.roll(up, 1), np.roll(up, 2)]).T
    extent = horizontal_extent(horizontal)
    if extent > MAX_TRAVEL_MM:
        raise InputError(
            f"{name}: the pelvis centre travels {extent:.0f} mm horizontally (more than "
            f"{MAX_TRAVEL_MM:.0f} mm): walking or stepping, not twisting in place; record the "
            "waist-twisting trial with the feet kept in one place"
        )
    standing = np.zeros(n, dtype=bool)
    if frame is None:
        n_stand = standing_phase(horizontal, rate, settings["standing_radius_mm"])
        if n_stand < settings["min_standing_s"] * rate:
            raise InputError(
                f"{name}: no standing phase at the start ({n_stand / rate:.2f} s still, need "
                f"{settings['min_standing_s']:g} s within {settings['standing_radius_mm']:g} mm); "
                "the subject frame is built from it: record standing first, or give a static trial"
            )
        stand = slice(first_valid, first_valid + n_stand)
        origin, rotation = _standing_frame(waist, centre, stand, waist_roles, up, name)
        standing[stand] = valid[stand]  # frames missing a waist marker do not stand
        standing_s = int(standing.sum()) / rate
    else:
        origin, rotation, standing_s = frame.origin_mm, frame.rotation, frame.standing_s
    local = (centre - origin) @ rotation.T

    if leg_length_mm is not None:
        if not leg_length_mm > 0:
            raise InputError(f"{name}: leg_length_mm must be positive, got {leg_length_mm}")
        source = "sheet"
    elif frame is None:
        leg_length_mm = _measured_leg_length(capture, leg_roles, stand)
        source = None if leg_length_mm is None else "markers"
    else:
        leg_length_mm = frame.leg_length_mm
        source = None if leg_length_mm is None else "static markers"

    frames = capture.first_frame + np.arange(n)
    columns = {
        "frame": frames.astype(np.int64),
        "time_s": capture.time_s,
        "x_mm": centre[:, 0],
        "y_mm": centre[:, 1],
        "z_mm": centre[:, 2],
        "filled": filled,
        "X_mm": local[:, 0],
        "Y_mm": local[:, 1],
        "Z_mm": local[:, 2],
        "standing": standing,
    }
    meta = {
        "rate_hz": rate,
        "n_frames": n,
        "units_found": capture.units,
        "waist_markers": dict(waist_roles),
        "leg_markers": dict(leg_roles),
        "leg_length_mm": leg_length_mm,
        "leg_length_source": source,
        "filled_samples": int(filled.sum()),
        "rebuilt_gaps": rebuilt,
        "standing_s": standing_s,
        "subject_frame": {"origin_mm": origin, "rotation": rotation, "up_lab": up},
        "settings": settings,
    }
    return PelvisResult(columns, meta, waist)


def markers_table(capture) -> pa.Table:
    """Long table of every marker: frame, time_s, marker, x_mm, y_mm, z_mm (lab, NaN missing).

    Built directly as an Arrow table (the marker column dictionary-encoded): it is the largest
    output of the stage and goes straight to Parquet.
    """
    n, m, _ = capture.points_mm.shape
    flat = capture.points_mm.reshape(n * m, 3)
    names, seen = [], {}
    for label in capture.labels:  # a repeated label (not a waist marker) gets a suffix
        seen[label] = seen.get(label, 0) + 1
        names.append(label if seen[label] == 1 else f"{label} ({seen[label]})")
    codes = pa.array(np.tile(np.arange(m, dtype=np.int32), n))
    return pa.table(
        {
            "frame": np.repeat(capture.first_frame + np.arange(n, dtype=np.int64), m),
            "time_s": np.repeat(capture.time_s, m),
            "marker": pa.DictionaryArray.from_arrays(codes, pa.array(names, pa.string())),
            "x_mm": flat[:, 0],
            "y_mm": flat[:, 1],
            "z_mm": flat[:, 2],
        }
    )
