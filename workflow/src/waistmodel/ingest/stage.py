"""The ingest stage, ``waistmodel ingest``: :func:`run_ingest` reads a marker file and writes
``markers.parquet`` and ``pelvis.parquet``.

It chains the reader (:func:`~waistmodel.ingest.readers.read_capture`), the waist and leg marker
lookup and the pelvis algorithm (:func:`~waistmodel.ingest.pelvis.compute_pelvis`), and adds what
only the stage knows: the output folder and file names, the provenance record and the one-line
text of the command. It is the only module of :mod:`waistmodel.ingest` that writes files.

With ``static`` (``--static FILE``) the subject frame and H come from that static trial, read with
the same reader, markers and rate (:func:`~waistmodel.ingest.pelvis.static_frame`); the twisting
trial then needs no standing phase, and ``pelvis.parquet`` records ``frame_source``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from waistmodel.errors import InputError
from waistmodel.ingest.bids import applicable_sidecars
from waistmodel.ingest.body import body_measures
from waistmodel.ingest.pelvis import StaticFrame, compute_pelvis, markers_batches, static_frame
from waistmodel.ingest.readers import find_leg_markers, find_waist_markers, read_capture
from waistmodel.ingest.vertical import parse_up
from waistmodel.outputs import OutputSet, file_name
from waistmodel.provenance import provenance
from waistmodel.settings import stage_settings

__all__ = ["check_pelvis_table", "run_ingest", "sidecars_of"]

#: the coordinate columns of pelvis.parquet, never missing
COORDINATE_COLUMNS = ("x_mm", "y_mm", "z_mm", "X_mm", "Y_mm", "Z_mm")


def check_pelvis_table(table: pd.DataFrame, source: str | os.PathLike) -> None:
    """Refuse (fail closed: nothing is written) a pelvis table with a missing or non-finite
    coordinate: the model stage must never see NaN. The pelvis stage trims the trial's edges and
    fills or refuses every gap, so this never fires on its own result."""
    for column in COORDINATE_COLUMNS:
        values = table[column].to_numpy(dtype=float)
        bad = ~np.isfinite(values)
        if bad.any():
            row = int(np.argmax(bad))
            raise InputError(
                f"{source}: the pelvis centre is missing at row {row} (column {column}, frame "
                f"{table['frame'].iloc[row]}); nothing was written; a waist marker is missing "
                "there: trim the trial or map the waist markers with --markers"
            )


def sidecars_of(file: str | os.PathLike) -> list[Path]:
    """The files a recording's values also come from: a Motion-BIDS ``*_motion.tsv``'s
    ``*_motion.json`` and ``*_channels.tsv`` sidecars (inherited ones too); none for the rest. The
    stage record hashes them and the workflow takes them as inputs, so an edited sidecar re-runs
    ingest."""
    path = Path(file)
    if not path.name.endswith("_motion.tsv"):
        return []
    return applicable_sidecars(path, "motion", ".json") + applicable_sidecars(
        path, "channels", ".tsv"
    )


def run_ingest(
    file: str | os.PathLike,
    out_dir: str | os.PathLike,
    subject: str | None = None,
    mapping: dict[str, str] | None = None,
    rate_hz: float | None = None,
    leg_length_mm: float | None = None,
    settings: dict | None = None,
    static: str | os.PathLike | None = None,
    up: str | None = None,
) -> dict:
    """``waistmodel ingest``: write ``markers.parquet`` and ``pelvis.parquet`` into ``out_dir``.

    ``static``: a static trial of the subject (standing only) that gives the subject frame and H.
    ``up``: the lab's up axis (``"+z"``, ``"+y"``, ``"-y"``, ...; ``--up`` or the sheet's ``up``),
    for a file whose vertical the data do not decide; the same for its static trial.
    """
    settings = stage_settings("ingest", settings)
    up = None if up is None else parse_up(up)
    capture = read_capture(file, rate_hz=rate_hz)
    waist_roles = find_waist_markers(capture, mapping)
    leg_roles = find_leg_markers(capture.labels)
    frame = None if static is None else _static_frame(static, mapping, rate_hz, settings, up)
    result = compute_pelvis(capture, waist_roles, leg_roles, leg_length_mm, settings, frame, up)
    check_pelvis_table(result.table, file)
    subject = subject or Path(file).stem
    inputs = {"raw": file} if static is None else {"raw": file, "static": static}
    inputs |= {f"sidecar_{k}": path for k, path in enumerate(sidecars_of(file))}
    record = provenance(inputs, settings)
    meta = result.meta | {
        "subject": subject,
        "source": {
            "path": str(file),
            "sha256": record["inputs"]["raw"]["sha256"],
            "format": capture.format,
        },
        "prefix": capture.prefix,
        "body": body_measures(
            result.waist_mm, waist_roles, capture.points_mm, capture.labels, leg_roles
        ),
        "provenance": record,
    }
    if static is not None:
        meta["frame_source"] = {
            "path": str(static),
            "sha256": record["inputs"]["static"]["sha256"],
            "standing_s": meta["standing_s"],
        }
    pelvis_table = result.table
    del result  # its filtered waist markers are done with: free them before the writes
    with OutputSet(out_dir) as files:
        files.parquet(file_name("markers"), markers_batches(capture), metadata={"subject": subject})
        files.parquet(file_name("pelvis"), pelvis_table, metadata=meta)
    text = (
        f"{subject}: {capture.format} {capture.rate_hz:g} Hz, {meta['n_frames']} frames; waist "
        f"markers {', '.join(f'{k}={v}' for k, v in waist_roles.items())}; {meta['filled_samples']}"
        f" frames filled; {_trim_text(meta['trimmed'])}pelvis {meta['pelvis_layout']}, up "
        f"{meta['up_lab']} ({meta['up_source']}); "
        + (
            f"standing {meta['standing_s']:.2f} s"
            if static is None
            else f"subject frame from static trial {static} (standing {meta['standing_s']:.2f} s)"
        )
        + "; H = "
        + (
            f"{meta['leg_length_mm']:.1f} mm ({meta['leg_length_source']})"
            if meta["leg_length_mm"]
            else "unknown"
        )
        + f" -> {out_dir}"
    )
    return {
        "subject": subject,
        "out": str(out_dir),
        "rate_hz": capture.rate_hz,
        "n_frames": meta["n_frames"],
        "waist_markers": waist_roles,
        "filled_samples": meta["filled_samples"],
        "rebuilt_gaps": meta["rebuilt_gaps"],
        "trimmed": meta["trimmed"],
        "pelvis_layout": meta["pelvis_layout"],
        "up_lab": meta["up_lab"],
        "up_source": meta["up_source"],
        "leg_length_mm": meta["leg_length_mm"],
        "leg_length_source": meta["leg_length_source"],
        "files_in": inputs,
        "files_out": {
            "markers": Path(out_dir) / file_name("markers"),
            "pelvis": Path(out_dir) / file_name("pelvis"),
        },
        "text": text,
    }


def _trim_text(trimmed: dict) -> str:
    """``"trimmed 12 frames (0.12 s) at the start, 0 at the end; "``, or nothing when none."""
    if not trimmed["start_frames"] and not trimmed["end_frames"]:
        return ""
    return (
        f"trimmed {trimmed['start_frames']} frames ({trimmed['start_s']:.2f} s) at the start and "
        f"{trimmed['end_frames']} ({trimmed['end_s']:.2f} s) at the end, where a waist marker is "
        "missing; "
    )


def _static_frame(static, mapping, rate_hz, settings: dict, up: str | None) -> StaticFrame:
    """The subject frame measured on the static trial; its problems are named as the static's."""
    try:
        capture = read_capture(static, rate_hz=rate_hz)
        waist_roles = find_waist_markers(capture, mapping)
        legs = find_leg_markers(capture.labels)
        return static_frame(capture, waist_roles, legs, settings, up)
    except InputError as exc:
        message = str(exc)
        if not message.startswith(str(static)):
            message = f"{static}: {message}"
        raise InputError(f"static trial {message}") from None
