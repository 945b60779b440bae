"""``waistmodel inspect``: :func:`inspect_file` describes a marker file and the waist markers found.

It reads the file (:func:`~waistmodel.ingest.readers.read_capture`), looks up the waist and leg
markers and reports how much of each waist marker is missing, as the ``inspect`` JSON contract
plus a human-readable text. It writes nothing.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from waistmodel.errors import InputError
from waistmodel.ingest.body import leg_marker_problems, repeated_labels
from waistmodel.ingest.capture import Capture
from waistmodel.ingest.readers import find_leg_markers, find_waist_markers, read_capture
from waistmodel.ingest.vertical import decide_up, parse_up
from waistmodel.labels import shown_labels, waist_layout

__all__ = ["inspect_file"]


def _missing_fraction(capture: Capture, label: str) -> float:
    if capture.n_frames == 0:
        return 1.0
    return float(np.isnan(capture.marker(label)[:, 0]).mean())


def inspect_file(
    path: str | Path,
    mapping: Mapping[str, str] | None = None,
    rate_hz: float | None = None,
    up: str | None = None,
) -> dict:
    """Describe a marker file: format, rate, frames, units, labels and the waist markers found.

    Returns the ``inspect`` JSON contract (``format``, ``rate_hz``, ``n_frames``, ``units``,
    ``labels``, ``waist_markers``) plus ``path``, ``prefix``, ``first_frame``, ``duration_s``,
    ``waist_layout``, ``waist_note``, ``leg_markers``, ``leg_note`` (why leg roles were not
    found: a label given twice, two labels for one role, none; null when all six were),
    ``repeated_labels`` (labels given more than once, with their counts), ``missing_fraction``
    (per waist role),
    ``notes`` (what the reader accepted that is unusual, e.g. a C3D group written twice) and a
    human-readable ``text``. Finding no waist markers is reported (``waist_markers`` null,
    ``waist_note`` says why), not raised; a wrong explicit mapping is an InputError. Also
    ``pelvis_layout`` (``corners``, ``sacral``, ``cross`` or null), ``up_lab`` (``"+y"``, or null
    when the data do not decide: ``up_note`` says why) and ``up_source`` (how it was found).
    """
    up = None if up is None else parse_up(up)
    capture = read_capture(path, rate_hz=rate_hz)
    note = None
    try:
        waist = find_waist_markers(capture, mapping)
    except InputError as exc:
        if mapping:
            raise
        waist, note = None, str(exc)
    legs = find_leg_markers(capture)
    leg_problems = leg_marker_problems(capture.labels)
    repeated = repeated_labels(capture.labels)
    layout = None
    missing = None
    vertical, up_note = None, None
    if waist is not None:
        layout = waist_layout(waist)
        missing = {role: _missing_fraction(capture, label) for role, label in waist.items()}
        try:
            vertical = decide_up(capture, waist, legs, up)
        except InputError as exc:
            up_note = str(exc)
    result: dict[str, Any] = {
        "path": str(capture.path),
        "format": capture.format,
        "rate_hz": capture.rate_hz,
        "n_frames": capture.n_frames,
        "units": capture.units,
        "labels": list(capture.labels),
        "waist_markers": waist,
        "waist_layout": layout,
        "pelvis_layout": layout,
        "up_lab": None if vertical is None else vertical.lab,
        "up_source": None if vertical is None else vertical.source,
        "up_note": up_note,
        "waist_note": note,
        "prefix": capture.prefix,
        "first_frame": capture.first_frame,
        "duration_s": capture.duration_s,
        "leg_markers": legs,
        "leg_note": "; ".join(leg_problems) or None,
        "repeated_labels": repeated,
        "missing_fraction": missing,
        "notes": list(capture.notes),
    }
    lines = [
        f"file:          {capture.path}",
        f"format:        {capture.format.upper()}, {capture.rate_hz:g} Hz, {capture.n_frames} "
        f"frames ({capture.duration_s:.2f} s) from frame {capture.first_frame}, "
        f"units {capture.units}",
        f"markers ({len(capture.labels)}): {', '.join(capture.labels)}",
    ]
    if capture.prefix:
        lines.append(f"subject prefix: {capture.prefix} (removed from the labels)")
    if waist is not None and missing is not None:
        lines.append(
            f"waist markers ({layout}): "
            + ", ".join(
                f"{role}={label} ({100 * missing[role]:.1f}% missing)"
                for role, label in waist.items()
            )
        )
    else:
        lines.append(f"waist markers: none found. {note}")
    if repeated:
        lines.append(
            "repeated labels: "
            + ", ".join(f"{shown_labels([label])} ({n} times)" for label, n in repeated.items())
        )
    found_legs = ", ".join(f"{role}={label}" for role, label in legs.items()) or "none found"
    lines.append(
        f"leg markers:   {found_legs}" + (f" ({'; '.join(leg_problems)})" if leg_problems else "")
    )
    if vertical is not None:
        lines.append(f"up (lab):      {vertical.lab} ({vertical.source})")
    elif up_note is not None:
        lines.append(f"up (lab):      not decided. {up_note}")
    lines += [f"note:          {note}" for note in capture.notes]
    result["text"] = "\n".join(lines)
    return result
