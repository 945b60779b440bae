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

from waistmodel.errors import InputError
from waistmodel.ingest.capture import (
    Capture,
    finish_points,
    reconcile_rate,
    unit_scale,
)
from waistmodel.ingest.csvfile import CsvTable, read_numbers
from waistmodel.ingest.textio import (
    check_header_cells,
    line_table,
    open_text_file,
    quoted,
    text_encoding,
)
from waistmodel.labels import strip_prefixes

__all__ = [
    "applicable_sidecars",
    "entities_of",
    "inside_dataset",
    "read_bids_motion",
    "read_json",
]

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


def inside_dataset(path: Path, root: Path) -> None:
    """Refuse a file (a symlink, or one of its folders) that leads outside the dataset root."""
    try:
        path.resolve().relative_to(root.resolve())
    except (ValueError, OSError, RuntimeError):
        raise InputError(
            f"{path}: leads outside the dataset {root} (a symlink?); Motion-BIDS files are read "
            "only inside their dataset: copy the file into it"
        ) from None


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
    folder = path.absolute().parent
    root = _dataset_root(folder)
    inside_dataset(path, root)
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
                inside_dataset(candidate, root)
                here.append(candidate)
        if len(here) > 1:
            names = ", ".join(p.name for p in here)
            raise InputError(
                f"{path}: {len(here)} {suffix}{extension} sidecars apply at one level ({names} "
                f"in {level}); BIDS allows one per level: remove or rename the extra ones"
            )
        found += here
    return found


def read_json(path: Path, what: str) -> object:
    """The value a JSON file holds; an unreadable, undecodable, malformed or absurdly nested file
    is refused in one line naming it (the file's content is never quoted)."""
    source = open_text_file(path, what)
    encoding = text_encoding(path, source, what)
    try:
        return json.loads(source.read(0, source.size).decode(encoding))
    except json.JSONDecodeError as exc:
        raise InputError(
            f"{path}: not a readable {what}: {exc.msg} at line {exc.lineno}, column {exc.colno}"
        ) from None
    except RecursionError:
        raise InputError(
            f"{path}: not a readable {what}: its values are nested too deeply; a sidecar holds "
            "an object of fields"
        ) from None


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
        loaded = read_json(sidecar, "JSON sidecar")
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
    source = open_text_file(channels, "channels.tsv")
    text = source.read(0, source.size).decode(text_encoding(channels, source, "channels.tsv"))
    rows = list(csv.reader(io.StringIO(text), delimiter="\t"))
    rows = [row for row in rows if any(cell.strip() for cell in row)]
    header = [cell.strip().lower() for cell in rows[0]] if rows else []
    absent = [column for column in _CHANNEL_COLUMNS if column not in header]
    if absent:  # the first line is shown only short and escaped: the file may be anything
        raise InputError(
            f"{channels}: channels.tsv lacks the column(s) {', '.join(absent)} (first line: "
            f"{quoted(chr(9).join(rows[0]) if rows else '', 60)}); Motion-BIDS requires "
            f"{', '.join(_CHANNEL_COLUMNS)}"
        )
    check_header_cells(channels, [str(k) for k in range(len(rows))], "its rows")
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
            f"{path}: MissingValues {quoted(str(value))} in its motion.json is not n/a, NaN or "
            "a number"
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
        rate = float(value) if not isinstance(value, bool) else math.nan
    except (TypeError, ValueError, OverflowError):
        rate = math.nan
    if not math.isfinite(rate) or rate <= 0:
        raise InputError(
            f"{path}: SamplingFrequency {quoted(str(value))} ({names}) is not a positive rate in Hz"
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
                f"{source}: POS channel {quoted(channel['name'])} has component "
                f"{quoted(component)}; use x, y or z"
            )
        axis = _COMPONENTS.index(component)
        slots = columns.setdefault(point, [None, None, None])
        if slots[axis] is not None:
            raise InputError(
                f"{source}: tracked point {quoted(point)} has two POS channels for {component}"
            )
        slots[axis] = index
        where = f"units of channel {channel['name']} in {source.name}"
        scales.setdefault(point, [1.0, 1.0, 1.0])[axis] = unit_scale(path, channel["units"], where)
    if not columns:
        kinds = sorted({quoted(channel["type"], 12)[1:-1] for channel in channels}) or ["none"]
        raise InputError(
            f"{path}: no POS (position) channels in {source.name} (channel types: "
            f"{', '.join(kinds)}); marker positions are needed"
        )
    for point, slots in columns.items():
        if None in slots:
            have = [c for c, slot in zip(_COMPONENTS, slots, strict=True) if slot is not None]
            raise InputError(
                f"{source}: tracked point {quoted(point)} has POS channels for "
                f"{', '.join(have)} only; x, y and z are needed"
            )
    return columns, scales


def _read_samples(path: Path, channels, channels_path: Path, index: list[int], missing):
    """The ``index`` columns of the headerless ``*_motion.tsv`` (float64, exactly rounded, NaN
    where ``n/a`` or the MissingValues number), read in chunks."""
    source = open_text_file(path, "Motion-BIDS TSV")
    encoding = text_encoding(path, source, "Motion-BIDS TSV")
    lines = line_table(source, 0, "\t")
    counts = lines.separators + 1
    wrong = np.flatnonzero(lines.content & (counts != len(channels)))
    if not lines.content.any():
        raise InputError(f"{path}: no samples (blank file); export the recording again")
    if wrong.size:
        row = int(np.count_nonzero(lines.content[: wrong[0]])) + 1
        raise InputError(
            f"{path}: row {row} has {int(counts[wrong[0]])} columns but {channels_path.name} "
            f"lists {len(channels)} channels; the channels and the data do not match"
        )
    names = [channel["name"] for channel in channels]
    table = CsvTable(path, source, encoding, "\t", names, 0, 1, lines)
    values, _ = read_numbers(table, index)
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

    points_order = list(columns)
    index = [i for point in points_order for i in columns[point]]
    points = _read_samples(path, channels, channels_path, index, missing)
    points = points.reshape(points.shape[0], len(points_order), 3)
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
        time_s=np.arange(points.shape[0], dtype=np.float64) / rate,
        points_mm=np.ascontiguousarray(points),
    )
