"""The ingest stage, ``waistmodel ingest``: :func:`run_ingest` reads a marker file and writes
``markers.parquet`` and ``pelvis.parquet``.

It chains the reader (:func:`~waistmodel.ingest.readers.read_capture`), the waist and leg marker
lookup and the pelvis algorithm (:func:`~waistmodel.ingest.pelvis.compute_pelvis`), and adds what
only the stage knows: the output folder and file names, the provenance record and the one-line
text of the command. It is the only module of :mod:`waistmodel.ingest` that writes files.
"""

from __future__ import annotations

import os
from pathlib import Path

from waistmodel.ingest.pelvis import compute_pelvis, markers_table

__all__ = ["run_ingest"]


def run_ingest(
    file: str | os.PathLike,
    out_dir: str | os.PathLike,
    subject: str | None = None,
    mapping: dict[str, str] | None = None,
    rate_hz: float | None = None,
    leg_length_mm: float | None = None,
    settings: dict | None = None,
) -> dict:
    """``waistmodel ingest``: write ``markers.parquet`` and ``pelvis.parquet`` into ``out_dir``."""
    from waistmodel.ingest.readers import find_leg_markers, find_waist_markers, read_capture
    from waistmodel.outputs import OutputSet, file_name, provenance
    from waistmodel.settings import stage_settings

    settings = stage_settings("ingest", settings)
    capture = read_capture(file, rate_hz=rate_hz)
    waist_roles = find_waist_markers(capture, mapping)
    leg_roles = find_leg_markers(capture.labels)
    result = compute_pelvis(capture, waist_roles, leg_roles, leg_length_mm, settings)
    subject = subject or Path(file).stem
    record = provenance({"raw": file}, settings)
    meta = result.meta | {
        "subject": subject,
        "source": {
            "path": str(file),
            "sha256": record["inputs"]["raw"]["sha256"],
            "format": capture.format,
        },
        "prefix": capture.prefix,
        "provenance": record,
    }
    with OutputSet(out_dir) as files:
        files.parquet(file_name("markers"), markers_table(capture), metadata={"subject": subject})
        files.parquet(file_name("pelvis"), result.table, metadata=meta)
    text = (
        f"{subject}: {capture.format} {capture.rate_hz:g} Hz, {meta['n_frames']} frames; waist "
        f"markers {', '.join(f'{k}={v}' for k, v in waist_roles.items())}; {meta['filled_samples']}"
        f" frames filled; standing {meta['standing_s']:.2f} s; H = "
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
        "leg_length_mm": meta["leg_length_mm"],
        "leg_length_source": meta["leg_length_source"],
        "files_in": {"raw": file},
        "files_out": {
            "markers": Path(out_dir) / file_name("markers"),
            "pelvis": Path(out_dir) / file_name("pelvis"),
        },
        "text": text,
    }
