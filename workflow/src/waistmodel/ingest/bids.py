"""The Motion-BIDS reader, :func:`read_bids_motion`.

A Motion-BIDS recording (BIDS 1.9+, ``sub-*/[ses-*/]motion/``) is a ``*_motion.tsv`` without a
header whose columns are the rows of the ``*_channels.tsv`` that applies to it, described by the
``*_motion.json`` that applies to it. Both sidecars follow the BIDS inheritance principle: from
the dataset root (the folder holding ``dataset_description.json``, else the folder above
``sub-*``) down to the recording's folder, a sidecar applies when its entities are a subset of
the recording's (same values) and its suffix matches; a JSON sidecar at a lower level overrides
the keys of a higher one, a channels.tsv at a lower level replaces a higher one, and two that
apply at one level are ambiguous (refused).

Used: ``SamplingFrequency`` (required), ``MissingValues`` (``n/a``, ``NaN`` or a number; ``n/a``
cells are always missing), the channels' ``name, component, type, tracked_point, units``
(mm, cm or m per channel). Only ``POS`` channels are read, by ``tracked_point`` and ``component``
(x, y, z); other channel types are ignored. The tracked points are the marker labels.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd

from waistmodel.errors import InputError
from waistmodel.ingest.capture import (
    Capture,
    decode_text,
    finish_points,
    reconcile_rate,
    unit_scale,
)
from waistmodel.labels import strip_prefixes

__all__ = ["applicable_sidecars", "entities_of", "read_bids_motion"]

_ENTITY = re.compile(r"^(?P<key>[a-zA-Z]+)-(?P<value>[a-zA-Z0-9]+)$")
_CHANNEL_COLUMNS = ("name", "component", "type", "tracked_point", "units")
_COMPONENTS = ("x", "y", "z")


def entities_of(name: str) -> tuple[dict[str, str], str]:
    """({key: value}, suffix) of a BIDS file name (extension removed).

    >>> entities_of("sub-01_ses-pre_task-twist_tracksys-opt_run-2_motion.tsv")
    ({'sub': '01', 'ses': 'pre', 'task': 'twist', 'tracksys': 'opt', 'run': '2'}, 'motion')
    >>> entities_of("task-twist_motion.json")
    ({'task': 'twist'}, 'motion')
    """
    stem = name.split(".", 1)[0]
    parts = stem.split("_")
    entities: dict[str, str] = {}
    for part in parts[:-1]:
        match = _ENTITY.match(part)
        if match:
            entities[match.group("key")] = match.group("value")
    return entities, parts[-1]


def _dataset_root(folder: Path) -> Path:
    """The folder holding dataset_description.json above ``folder``; else the one above sub-*."""
    for candidate in (folder, *folder.parents):
        if (candidate / "dataset_description.json").is_file():
            return candidate
    for candidate in (folder, *folder.parents):
        if candidate.name.startswith("sub-"):
            return candidate.parent
    return folder


def applicable_sidecars(path: Path, suffix: str, extension: str) -> list[Path]:
    """The ``*_<suffix><extension>`` sidecars that apply to the recording ``path``, from the
    dataset root down to its folder (BIDS inheritance principle); refused when two apply at one
    level."""
    entities, _ = entities_of(path.name)
    folder = path.resolve().parent
    root = _dataset_root(folder)
    levels = [folder, *folder.parents]
    levels = list(reversed(levels[: levels.index(root) + 1])) if root in levels else [folder]
    found = []
    for level in levels:
        here = []
        for candidate in sorted(level.glob(f"*_{suffix}{extension}")):
            theirs, their_suffix = entities_of(candidate.name)
            if their_suffix != suffix or not candidate.is_file():
                continue
            if all(entities.get(key) == value for key, value in theirs.items()):
                here.append(candidate)
        if len(here) > 1:
            names = ", ".join(p.name for p in here)
            raise InputError(
                f"{path}: {len(here)} {suffix}{extension} sidecars apply at one level ({names} "
                f"in {level}); BIDS allows one per level: remove or rename the extra ones"
            )
        found += here
    return found


def _read_metadata(path: Path) -> tuple[dict, list[Path]]:
    """The merged ``*_motion.json`` metadata of a recording (lower levels override)."""
    sidecars = applicable_sidecars(path, "motion", ".json")
    if not sidecars:
        raise InputError(
            f"{path}: no *_motion.json sidecar applies to it (looked beside it and up to the "
            "dataset root); a Motion-BIDS recording needs one with SamplingFrequency"
        )
    metadata: dict = {}
    for sidecar in sidecars:
        try:
            loaded = json.loads(sidecar.read_text(encoding="utf-8-sig"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            reason = " ".join(str(exc).split())
            raise InputError(f"{sidecar}: not a readable JSON sidecar ({reason})") from None
        if not isinstance(loaded, dict):
            raise InputError(f"{sidecar}: a JSON sidecar must hold an object of fields")
        metadata.update(loaded)
    return metadata, sidecars


def _read_channels(path: Path) -> tuple[list[dict[str, str]], Path]:
    """The rows of the ``*_channels.tsv`` that applies (the lowest level's)."""
    sidecars = applicable_sidecars(path, "channels", ".tsv")
    if not sidecars:
        raise InputError(
            f"{path}: no *_channels.tsv sidecar applies to it (looked beside it and up to the "
            "dataset root); a Motion-BIDS recording needs one naming its columns"
        )
    channels = sidecars[-1]
    text, _ = decode_text(channels, channels.read_bytes(), "channels.tsv")
    rows = list(csv.reader(io.StringIO(text), delimiter="\t"))
    rows = [row for row in rows if any(cell.strip() for cell in row)]
    header = [cell.strip().lower() for cell in rows[0]] if rows else []
    absent = [column for column in _CHANNEL_COLUMNS if column not in header]
    if absent:
        raise InputError(
            f"{channels}: channels.tsv lacks the column(s) {', '.join(absent)} (header: "
            f"{', '.join(header) or 'none'}); Motion-BIDS requires {', '.join(_CHANNEL_COLUMNS)}"
        )
    table = []
    for number, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise InputError(
                f"{channels}: line {number} has {len(row)} cells but the header names "
                f"{len(header)}; fix the channels.tsv"
            )
        table.append({key: cell.strip() for key, cell in zip(header, row, strict=True)})
    return table, channels


def _missing_value(path: Path, metadata: dict) -> float | str | None:
    """MissingValues: None (only n/a), "nan" or a number."""
    value = metadata.get("MissingValues")
    if value is None or (isinstance(value, str) and value.strip().lower() in ("n/a", "")):
        return None
    if isinstance(value, str) and value.strip().lower() == "nan":
        return "nan"
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputError(
            f"{path}: MissingValues {value!r} in its motion.json is not n/a, NaN or a number"
        ) from None
    return "nan" if math.isnan(number) else number


def _sampling_frequency(path: Path, metadata: dict, sidecars: list[Path]) -> float:
    value = metadata.get("SamplingFrequency")
    names = ", ".join(p.name for p in sidecars)
    if value is None:
        raise InputError(
            f"{path}: SamplingFrequency missing from its motion.json sidecar(s) ({names}); "
            "Motion-BIDS requires it: add the nominal rate in Hz"
        )
    try:
        rate = float(value)
    except (TypeError, ValueError):
        rate = math.nan
    if not math.isfinite(rate) or rate <= 0:
        raise InputError(
            f"{path}: SamplingFrequency {value!r} ({names}) is not a positive rate in Hz"
        )
    return rate


def _pos_columns(path: Path, channels: list[dict[str, str]], source: Path):
    """{tracked point: [column of x, y, z]} and {tracked point: [mm per unit of x, y, z]}."""
    columns: dict[str, list[int | None]] = {}
    scales: dict[str, list[float]] = {}
    for index, channel in enumerate(channels):
        if channel["type"].upper() != "POS":
            continue
        component = channel["component"].lower()
        point = channel["tracked_point"]
        if component not in _COMPONENTS:
            raise InputError(
                f"{source}: POS channel {channel['name']!r} has component {component!r}; "
                "use x, y or z"
            )
        axis = _COMPONENTS.index(component)
        slots = columns.setdefault(point, [None, None, None])
        if slots[axis] is not None:
            raise InputError(
                f"{source}: tracked point {point!r} has two POS channels for {component}"
            )
        slots[axis] = index
        where = f"units of channel {channel['name']} in {source.name}"
        scales.setdefault(point, [1.0, 1.0, 1.0])[axis] = unit_scale(path, channel["units"], where)
    if not columns:
        kinds = sorted({channel["type"] for channel in channels}) or ["none"]
        raise InputError(
            f"{path}: no POS (position) channels in {source.name} (channel types: "
            f"{', '.join(kinds)}); marker positions are needed"
        )
    for point, slots in columns.items():
        if None in slots:
            have = [c for c, slot in zip(_COMPONENTS, slots, strict=True) if slot is not None]
            raise InputError(
                f"{source}: tracked point {point!r} has POS channels for {', '.join(have)} "
                "only; x, y and z are needed"
            )
    return columns, scales


def _parse_values(path: Path, cells: np.ndarray, missing: float | str | None, names) -> np.ndarray:
    """Strings -> float64 (exactly rounded), NaN where missing."""
    gone = np.char.lower(np.char.strip(cells.astype(str))) == "n/a"
    cells = np.where(gone, "nan", cells)
    try:
        values = cells.astype(np.float64)
    except ValueError:
        for (row, column), cell in np.ndenumerate(cells):
            try:
                float(cell)
            except ValueError:
                raise InputError(
                    f"{path}: row {row + 1}, column {column + 1} ({names[column]}): {cell!r} is "
                    "not a number (nor n/a); fix the file"
                ) from None
        raise
    if isinstance(missing, float):
        values[values == missing] = np.nan
    return values


def read_bids_motion(path: Path, rate_hz: float | None) -> Capture:
    """Read a Motion-BIDS ``*_motion.tsv`` with its sidecars into a :class:`Capture`.

    ``rate_hz`` (already checked) must agree with ``SamplingFrequency`` within 0.5 %.

    Raises
    ------
    InputError
        Sidecars missing or ambiguous, a column count not matching the channels, no POS
        channels, SamplingFrequency missing, unknown units, a cell that is not a number.
    """

    channels, channels_path = _read_channels(path)
    metadata, json_paths = _read_metadata(path)
    rate = _sampling_frequency(path, metadata, json_paths)
    rate = reconcile_rate(path, rate, rate_hz, "SamplingFrequency in its motion.json")
    missing = _missing_value(path, metadata)
    columns, scales = _pos_columns(path, channels, channels_path)

    text, _ = decode_text(path, path.read_bytes(), "Motion-BIDS TSV")
    lines = [line for line in text.splitlines() if line.strip()]
    if not lines:
        raise InputError(f"{path}: no samples (blank file); export the recording again")
    for number, line in enumerate(lines, start=1):
        if line.count("\t") + 1 != len(channels):
            raise InputError(
                f"{path}: row {number} has {line.count(chr(9)) + 1} columns but "
                f"{channels_path.name} lists {len(channels)} channels; the channels and the "
                "data do not match"
            )
    table = pd.read_csv(
        io.StringIO("\n".join(lines)),
        sep="\t",
        header=None,
        dtype=str,
        keep_default_na=False,
        na_filter=False,
    ).to_numpy()
    points_order = list(columns)
    index = [i for point in points_order for i in columns[point]]
    names = [channels[i]["name"] for i in index]
    values = _parse_values(path, table[:, index], missing, names)
    points = values.reshape(len(lines), len(points_order), 3)
    points *= np.array([scales[point] for point in points_order])[None]
    finish_points(points, 1.0, None)
    labels, prefix = strip_prefixes(points_order)
    units = sorted({channels[i]["units"] for i in index})
    return Capture(
        path=path,
        format="bids",
        rate_hz=float(rate),
        units=units[0] if len(units) == 1 else ", ".join(units),
        labels=labels,
        prefix=prefix,
        first_frame=1,
        time_s=np.arange(len(lines), dtype=np.float64) / rate,
        points_mm=np.ascontiguousarray(points),
    )
