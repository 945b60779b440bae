"""An LSL MoCap stream's layout, read from its metadata: which channel is which marker's X, Y or Z,
in which unit, at which rate (docs: Live check, "The stream").

The MoCap convention: one channel per coordinate, ``desc/channels/channel`` with ``label``
(``R_IAS_X``), ``marker`` (``R_IAS``), ``type`` (``PositionX``/``PositionY``/``PositionZ``) and
``unit`` (``millimeters``, ``meters``). :func:`stream_layout` decides the layout from the channel
records (plain dicts, so it is tested without a network); :func:`channel_records` reads them from
a ``pylsl.StreamInfo``. Nothing in the metadata is evaluated; every problem is one line.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from waistmodel.errors import InputError
from waistmodel.labels import shown_labels

__all__ = [
    "MAX_RATE_HZ",
    "MIN_RATE_HZ",
    "StreamLayout",
    "channel_records",
    "check_rate",
    "stream_layout",
]

#: the frame rates the model can use: below, a cycle has too few samples for the fits and the
#: 6 Hz low-pass; above, no motion capture system records (a wrong nominal_srate)
MIN_RATE_HZ = 20.0
MAX_RATE_HZ = 10000.0
_UNITS_MM = {
    "millimeters": 1.0,
    "millimetres": 1.0,
    "millimeter": 1.0,
    "millimetre": 1.0,
    "mm": 1.0,
    "centimeters": 10.0,
    "centimetres": 10.0,
    "cm": 10.0,
    "meters": 1000.0,
    "metres": 1000.0,
    "meter": 1000.0,
    "metre": 1000.0,
    "m": 1000.0,
}
_AXIS_TYPE = re.compile(r"^position[ _]?([xyz])$", re.IGNORECASE)
_AXIS_SUFFIX = re.compile(r"^(.+?)[ _.:-]?([xyz])$", re.IGNORECASE)
_MAX_SHOWN = 60  # characters of an untrusted metadata value shown in a message


def _shown(value: str) -> str:
    text = " ".join(str(value).split())
    return repr(text if len(text) <= _MAX_SHOWN else text[:_MAX_SHOWN] + "…")


@dataclass(frozen=True)
class StreamLayout:
    """Where each marker's coordinates are in a sample, and what they mean.

    ``labels`` are the markers' names as the stream gives them (a vendor prefix included);
    ``columns`` is (n_markers, 3): the channel index of each marker's X, Y and Z;
    ``scale_mm`` (n_markers, 3) the millimetres per unit of each; ``rate_hz`` the nominal rate
    (0: irregular, the rate comes from the timestamps); ``units`` the units as named.
    """

    name: str
    labels: tuple[str, ...]
    columns: np.ndarray
    scale_mm: np.ndarray
    rate_hz: float
    units: str
    channel_count: int
    channel_format: str = "float32"
    ignored_channels: tuple[int, ...] = ()  # not positions (orientations, confidences): unread


def check_rate(rate_hz: float, source: str, how: str) -> float:
    """A rate the model can use, else one line saying why not (``how``: where it came from)."""
    if not (math.isfinite(rate_hz) and MIN_RATE_HZ <= rate_hz <= MAX_RATE_HZ):
        raise InputError(
            f"{source}: {how} {rate_hz:g} Hz is a rate the model cannot use (it needs "
            f"{MIN_RATE_HZ:g}-{MAX_RATE_HZ:g} Hz); set the streaming app's frame rate, or stream "
            "the raw marker positions"
        )
    return float(rate_hz)


def _axis_of(record: dict, index: int, source: str) -> tuple[str, str] | None:
    """The marker name and the axis (x, y or z) of one channel record; None for a channel that
    is not a position (a rigid body's orientation, a confidence, a frame counter)."""
    kind = str(record.get("type") or "").strip()
    label = str(record.get("label") or "").strip()
    match = _AXIS_TYPE.match(kind)
    suffix = _AXIS_SUFFIX.match(label)
    if match:
        axis = match.group(1).lower()
    elif kind.lower() in ("position", "") and suffix:  # the axis in the label (no type: too)
        axis = suffix.group(2).lower()
    elif kind.lower() in ("x", "y", "z"):  # the type names the axis alone
        axis = kind.lower()
    else:
        return None
    marker = str(record.get("marker") or "").strip()
    if not marker:
        if not suffix or suffix.group(2).lower() != axis:
            raise InputError(
                f"{source}: channel {index + 1} ({_shown(label or '?')}) names no marker (no "
                "'marker' field and no label ending in _X/_Y/_Z); add the marker names to the "
                "stream's channel metadata"
            )
        marker = suffix.group(1)
    return marker, axis


def _not_positions(records: Sequence[dict], source: str) -> InputError:
    first = records[0]
    kind = str(first.get("type") or "").strip()
    return InputError(
        f"{source}: channel 1 ({_shown(first.get('label') or '?')}) has type "
        f"{_shown(kind or '(none)')}, not a marker position, and so have all "
        f"{len(records)} channels; live reads MoCap streams of PositionX/PositionY/PositionZ "
        "channels: stream the markers' positions"
    )


def stream_layout(
    records: Sequence[dict], rate_hz: float, source: str, channel_format: str = "float32"
) -> StreamLayout:
    """The layout of a MoCap stream from its channel records (``label``, ``marker``, ``type``,
    ``unit`` per channel, in channel order). Channels that are not positions (a rigid body's
    orientation, a confidence) are left out, and listed in ``ignored_channels``.

    Raises
    ------
    InputError
        No channel metadata, no channel that is a position, a marker without all of X, Y, Z
        or with one twice, a unit missing or unknown, a rate the model cannot use.

    Examples
    --------
    >>> recs = [{"label": f"LASI_{a}", "type": f"Position{a}", "unit": "meters"} for a in "XYZ"]
    >>> layout = stream_layout(recs, 100.0, "stream 'mocap'")
    >>> layout.labels, layout.columns.tolist(), float(layout.scale_mm[0, 0])
    (('LASI',), [[0, 1, 2]], 1000.0)
    """
    if channel_format not in ("float32", "double64"):
        raise InputError(
            f"{source}: channel format {channel_format} is not floating point; marker positions "
            "stream as float32 or double64"
        )
    if not records:
        raise InputError(
            f"{source}: the stream has no channel metadata (desc/channels/channel with label, "
            "marker, type, unit); live needs it to find the waist markers"
        )
    slots: dict[str, list[int | None]] = {}
    scales: dict[str, list[float]] = {}
    units = set()
    ignored = []
    for index, record in enumerate(records):
        found = _axis_of(record, index, source)
        if found is None:
            ignored.append(index)
            continue
        marker, axis = found
        unit = str(record.get("unit") or "").strip()
        scale = _UNITS_MM.get(unit.lower())
        if scale is None:
            raise InputError(
                f"{source}: channel {index + 1} ({_shown(record.get('label') or marker)}) has "
                f"unit {_shown(unit or '(none)')}; give millimeters, centimeters or meters in "
                "the channel metadata"
            )
        units.add(unit)
        place = slots.setdefault(marker, [None, None, None])
        k = "xyz".index(axis)
        if place[k] is not None:
            raise InputError(
                f"{source}: marker {_shown(marker)} has two {axis.upper()} channels "
                f"({place[k] + 1} and {index + 1}); each marker needs one of each"
            )
        place[k] = index
        scales.setdefault(marker, [1.0, 1.0, 1.0])[k] = scale
    if not slots:
        raise _not_positions(records, source)
    partial = [m for m, place in slots.items() if None in place]
    if partial:
        raise InputError(
            f"{source}: marker(s) {shown_labels(partial)} lack an X, Y or Z channel; each "
            "marker needs all three"
        )
    if rate_hz != 0:
        check_rate(rate_hz, source, "nominal_srate")
    labels = tuple(slots)
    return StreamLayout(
        name=source,
        labels=labels,
        columns=np.array([slots[m] for m in labels], dtype=np.int64).reshape(len(labels), 3),
        scale_mm=np.array([scales[m] for m in labels], dtype=float).reshape(len(labels), 3),
        rate_hz=float(rate_hz),
        units=", ".join(sorted(units)),
        channel_count=len(records),
        channel_format=channel_format,
        ignored_channels=tuple(ignored),
    )


def channel_records(info: Any) -> list[dict]:
    """The ``desc/channels/channel`` records of a ``pylsl.StreamInfo`` (full info, as an inlet's
    ``info()`` gives it): one dict of ``label``, ``marker``, ``type``, ``unit`` per channel."""
    records = []
    channel = info.desc().child("channels").child("channel")
    while not channel.empty():
        records.append(
            {key: channel.child_value(key) for key in ("label", "marker", "type", "unit")}
        )
        channel = channel.next_sibling("channel")
    return records
