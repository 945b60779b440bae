"""The Motion-BIDS sheet reader: a cohort sheet from a Motion-BIDS dataset (:func:`bids_sheet`,
read with pybids).

Mapping (docs: Your cohort, "Motion-BIDS"): ``sub`` -> subject, ``ses`` -> session, ``run`` (or
``acq``, or both as ``acq-run``) -> trial; the twisting task's recordings are the rows, a standing
task's recording of the same subject, session and tracking system is the row's ``static``;
``participants.tsv`` ``leg_length_mm`` (units from ``participants.json``) is the leg length.
The recordings themselves are read by :mod:`waistmodel.ingest.bids`.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import pandas as pd

from waistmodel.cohort import SHEET_COLUMNS
from waistmodel.errors import InputError
from waistmodel.ingest.bids import inside_dataset as _inside
from waistmodel.ingest.bids import read_json
from waistmodel.ingest.textio import open_text_file, quoted, text_encoding

__all__ = ["STAND_TASK", "TWIST_TASK", "bids_sheet"]

TWIST_TASK, STAND_TASK = "twist", "stand"
_LENGTH_TO_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0}


def _layout(dataset: Path):
    try:
        from bids import BIDSLayout
    except ImportError as exc:  # pragma: no cover - pybids is a dependency
        raise InputError(f"bids-sheet needs pybids ({exc}); install the project again") from None
    try:
        return BIDSLayout(dataset, validate=False)
    except Exception as exc:  # pybids raises its own types for a folder that is no dataset
        reason = " ".join(str(exc).split())
        raise InputError(f"{dataset}: not a BIDS dataset ({reason})") from None


def _leg_lengths(dataset: Path) -> dict[str, str]:
    """{subject label: leg length in mm as text} from participants.tsv/json ('' when n/a)."""
    table_path = dataset / "participants.tsv"
    if not table_path.is_file():
        return {}
    _inside(table_path, dataset)
    source = open_text_file(table_path, "participants.tsv")
    encoding = text_encoding(table_path, source, "participants.tsv")
    try:
        table = pd.read_csv(
            io.BytesIO(source.read(0, source.size)),
            sep="\t",
            dtype=str,
            keep_default_na=False,
            encoding=encoding,
        )
    except (ValueError, pd.errors.ParserError) as exc:
        reason = quoted(" ".join(str(exc).split()), 120)
        raise InputError(f"{table_path}: not a readable TSV table ({reason})") from None
    if "participant_id" not in table or "leg_length_mm" not in table:
        return {}
    scale = 1.0
    described = dataset / "participants.json"
    if described.is_file():
        _inside(described, dataset)
        fields = read_json(described, "JSON sidecar")
        entry = fields.get("leg_length_mm") if isinstance(fields, dict) else None
        if entry is not None and not isinstance(entry, dict):
            raise InputError(f"{described}: leg_length_mm must be an object (with Units)")
        units = str((entry or {}).get("Units", "mm")).strip().lower()
        if units not in _LENGTH_TO_MM:
            raise InputError(
                f"{described}: leg_length_mm Units {quoted(units, 20)}; use mm, cm or m"
            )
        scale = _LENGTH_TO_MM[units]
    lengths = {}
    for participant, cell in zip(table["participant_id"], table["leg_length_mm"], strict=True):
        label = participant.removeprefix("sub-")
        cell = cell.strip()
        if cell in ("", "n/a"):
            lengths[label] = ""
            continue
        try:
            lengths[label] = repr(float(cell) * scale) if scale != 1.0 else cell
        except ValueError:
            raise InputError(
                f"{table_path}: leg_length_mm of {quoted(participant, 30)} is {quoted(cell)}, "
                "not a number or n/a"
            ) from None
    return lengths


def _key(file) -> tuple[str, str, str]:
    entities = file.get_entities()
    return (
        str(entities["subject"]),
        str(entities.get("session", "")),
        "-".join(str(entities[k]) for k in ("acquisition", "run") if k in entities),
    )


def _recordings(layout, task: str, tracksys: str | None):
    files = layout.get(suffix="motion", extension=".tsv", task=task)
    if tracksys is not None:
        files = [f for f in files if f.get_entities().get("tracksys") == tracksys]
    return sorted(files, key=lambda f: (_key(f), f.path))


def _sheet_cell(path: str, raw_root: Path) -> str:
    """The sheet's ``raw/...`` cell of a recording; one that leads outside ``raw/`` (a symlink)
    is refused, unread."""
    try:
        return str(Path("raw") / Path(path).resolve().relative_to(raw_root))
    except (ValueError, OSError, RuntimeError):
        raise InputError(
            f"{path}: leads outside {raw_root} (a symlink?); the cohort sheet's raw files must "
            "lie inside raw/: copy the file into the dataset"
        ) from None


def bids_sheet(
    dataset: str | os.PathLike,
    out: str | os.PathLike,
    *,
    task: str = TWIST_TASK,
    static_task: str | None = None,
    tracksys: str | None = None,
    raw_root: str | os.PathLike = "raw",
) -> dict:
    """Write a cohort sheet (the round-2 columns) for the Motion-BIDS ``dataset`` under ``raw/``.

    ``static_task`` defaults to ``stand`` when the dataset has that task. Refused (nothing
    written): a dataset outside ``raw_root``, no recording of ``task`` (or of a ``static_task``
    given), two tracking systems for one subject, session and run without ``tracksys``.
    """
    dataset = Path(dataset)
    root = Path(raw_root).resolve()
    if not dataset.is_dir():
        raise InputError(f"{dataset}: no such dataset folder; check the path")
    try:
        dataset.resolve().relative_to(root)
    except ValueError:
        raise InputError(
            f"{dataset}: the dataset is not inside {raw_root}/; move it there (the cohort "
            "sheet's raw files must lie inside raw/)"
        ) from None
    layout = _layout(dataset)
    tasks = sorted(layout.get_tasks())
    shown = ", ".join(tasks) or "none"
    for wanted, option in ((task, "--task"), (static_task, "--static-task")):
        if wanted is not None and wanted not in tasks:
            raise InputError(
                f"{dataset}: no recording of task {wanted!r}; the dataset's tasks: {shown} "
                f"(choose one with {option})"
            )
    if static_task is None and STAND_TASK in tasks and task != STAND_TASK:
        static_task = STAND_TASK
    rows_by_key: dict[tuple[str, str, str], list] = {}
    for file in _recordings(layout, task, tracksys):
        rows_by_key.setdefault(_key(file), []).append(file)
    if not rows_by_key:
        raise InputError(f"{dataset}: no recording of task {task!r} with tracksys {tracksys!r}")
    statics: dict[tuple[str, str, str], str] = {}
    if static_task is not None:
        for file in _recordings(layout, static_task, tracksys):
            subject, session, _ = _key(file)
            system = file.get_entities().get("tracksys", "")
            statics.setdefault((subject, session, system), file.path)
    lengths = _leg_lengths(dataset)
    rows = []
    for (subject, session, trial), files in rows_by_key.items():
        systems = sorted({str(f.get_entities().get("tracksys", "")) for f in files})
        if len(files) > 1:
            where = f"subject {subject}" + (f" session {session}" if session else "")
            where += f" run {trial}" if trial else ""
            raise InputError(
                f"{dataset}: {where} has {len(files)} recordings of task {task!r} "
                f"(tracking systems: {', '.join(systems)}); choose one with --tracksys"
            )
        static = statics.get((subject, session, systems[0]), "")
        rows.append(
            dict.fromkeys(SHEET_COLUMNS, "")
            | {
                "subject": subject,
                "session": session,
                "trial": trial,
                "raw": _sheet_cell(files[0].path, root),
                "static": _sheet_cell(static, root) if static else "",
                "leg_length_mm": lengths.get(subject, ""),
                "notes": f"Motion-BIDS task-{task} tracksys-{systems[0]}",
            }
        )
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(f".{out.name}.partial")
    pd.DataFrame(rows, columns=list(SHEET_COLUMNS)).to_csv(
        partial, sep="\t", index=False, lineterminator="\n"
    )
    os.replace(partial, out)
    return {
        "sheet": str(out),
        "rows": len(rows),
        "subjects": len({row["subject"] for row in rows}),
        "task": task,
        "static_task": static_task,
        "text": f"wrote {out}: {len(rows)} trial(s) of task {task!r} from {dataset}",
    }
