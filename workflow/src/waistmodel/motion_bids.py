"""Cohorts as Motion-BIDS datasets: a cohort sheet from a dataset (:func:`bids_sheet`, read with
pybids) and the demo cohort written as one (:func:`write_bids_demo`).

Mapping (README "Motion-BIDS"): ``sub`` -> subject, ``ses`` -> session, ``run`` (or ``acq``, or
both as ``acq-run``) -> trial; the twisting task's recordings are the rows, a standing task's
recording of the same subject, session and tracking system is the row's ``static``;
``participants.tsv`` ``leg_length_mm`` (units from ``participants.json``) is the leg length.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from pathlib import Path

import pandas as pd

from waistmodel.errors import InputError

__all__ = ["bids_sheet", "write_bids_demo"]

_TRACKSYS = "optical"  # the demo's tracking system label
_TWIST, _STAND = "twist", "stand"
_LENGTH_TO_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0}
_BIDS_VERSION = "1.10.0"


# --- the sheet --------------------------------------------------------------------------------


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
    table = pd.read_csv(table_path, sep="\t", dtype=str, keep_default_na=False)
    if "participant_id" not in table or "leg_length_mm" not in table:
        return {}
    scale = 1.0
    described = dataset / "participants.json"
    if described.is_file():
        try:
            entry = json.loads(described.read_text(encoding="utf-8")).get("leg_length_mm") or {}
        except (json.JSONDecodeError, AttributeError):
            raise InputError(f"{described}: not a readable JSON object") from None
        units = str(entry.get("Units", "mm")).strip().lower()
        if units not in _LENGTH_TO_MM:
            raise InputError(f"{described}: leg_length_mm Units {units!r}; use mm, cm or m")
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
                f"{table_path}: leg_length_mm of {participant} is {cell!r}, not a number or n/a"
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
    return str(Path("raw") / Path(path).resolve().relative_to(raw_root))


def bids_sheet(
    dataset: str | os.PathLike,
    out: str | os.PathLike,
    *,
    task: str = _TWIST,
    static_task: str | None = None,
    tracksys: str | None = None,
    raw_root: str | os.PathLike = "raw",
) -> dict:
    """Write a cohort sheet (the round-2 columns) for the Motion-BIDS ``dataset`` under ``raw/``.

    ``static_task`` defaults to ``stand`` when the dataset has that task. Refused (nothing
    written): a dataset outside ``raw_root``, no recording of ``task`` (or of a ``static_task``
    given), two tracking systems for one subject, session and run without ``tracksys``.
    """
    from waistmodel.synth import ROUND2_COLUMNS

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
    if static_task is None and _STAND in tasks and task != _STAND:
        static_task = _STAND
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
            dict.fromkeys(ROUND2_COLUMNS, "")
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
    pd.DataFrame(rows, columns=list(ROUND2_COLUMNS)).to_csv(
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


# --- the demo cohort as a dataset ---------------------------------------------------------------


def _write_json(path: Path, obj: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")


def _demo_recordings(n_subjects: int, seed: int) -> list[dict]:
    """Every demo trial (today's and round 2) with its BIDS entities."""
    from waistmodel.synth import _ROUND2, demo_extras, demo_specs

    specs = demo_specs(n_subjects, seed)
    today = {spec.subject for spec in specs}
    plan = [(spec.subject, spec, "") for spec in specs] + demo_extras(specs, seed)
    recordings = []
    for stem, spec, frame_from in plan:
        # the round-2 cells of today's subjects and their extra trials (not the new subject's)
        cells = _ROUND2.get(stem, {}) if spec.subject in today else {}
        run = re.sub(r"\D", "", cells.get("trial", ""))
        entities = {"sub": spec.subject, "ses": cells.get("session", "")}
        entities |= {"task": _STAND if spec.static else _TWIST, "tracksys": _TRACKSYS}
        recordings.append(
            {"stem": stem, "spec": spec, "frame_from": frame_from, "run": run} | entities
        )
    return recordings


def _bids_name(rec: dict, suffix: str) -> str:
    parts = [f"sub-{rec['sub']}"] + ([f"ses-{rec['ses']}"] if rec["ses"] else [])
    parts += [f"task-{rec['task']}", f"tracksys-{rec['tracksys']}"]
    parts += [f"run-{rec['run']}"] if rec["run"] else []
    return "_".join([*parts, suffix])


def _folder(rec: dict) -> Path:
    return Path(f"sub-{rec['sub']}", *([f"ses-{rec['ses']}"] if rec["ses"] else []))


def _write_recording(out: Path, rec: dict, capture) -> Path:
    """motion.tsv, channels.tsv and the recording's motion.json (its rate and counts)."""
    folder = out / _folder(rec) / "motion"
    folder.mkdir(parents=True, exist_ok=True)
    labels = list(capture.labels)
    channels = pd.DataFrame(
        [
            {"name": f"{label}_{axis}", "component": axis, "type": "POS"}
            | {"tracked_point": label, "units": "mm"}
            for label in labels
            for axis in "xyz"
        ]
    )
    channels.to_csv(
        folder / _bids_name(rec, "channels.tsv"), sep="\t", index=False, lineterminator="\n"
    )
    # the values the native reader gives, written exactly (shortest round-trip text)
    table = pd.DataFrame(capture.points_mm.reshape(capture.n_frames, 3 * len(labels)))
    motion = folder / _bids_name(rec, "motion.tsv")
    table.to_csv(motion, sep="\t", header=False, index=False, na_rep="n/a", lineterminator="\n")
    _write_json(
        folder / _bids_name(rec, "motion.json"),
        {
            "SamplingFrequency": capture.rate_hz,
            "RecordingDuration": round(capture.n_frames / capture.rate_hz, 6),
            "MotionChannelCount": 3 * len(labels),
            "POSChannelCount": 3 * len(labels),
            "TrackedPointsCount": len(labels),
            "SubjectArtefactDescription": "n/a (synthetic)",
        },
    )
    return motion


def _top_level(out: Path, subjects: dict, n_subjects: int, seed: int) -> None:
    _write_json(
        out / "dataset_description.json",
        {
            "Name": "waistmodel SYNTHETIC demo cohort (waist twisting)",
            "BIDSVersion": _BIDS_VERSION,
            "DatasetType": "raw",
            "License": "CC0",
            "Authors": ["waistmodel synth (simulated volunteers; no person was measured)"],
            "GeneratedBy": [
                {
                    "Name": "waistmodel demo-cohort --bids",
                    "Description": (f"--subjects {n_subjects} --seed {seed}"),
                }
            ],
        },
    )
    (out / "README").write_text(
        "SYNTHETIC demo cohort of waistmodel: simulated waist-twisting volunteers, no person "
        "was measured.\n\ntask-twist: slow counter-clockwise waist twisting after standing "
        "still; task-stand: a static trial (standing still) giving the subject frame.\n"
        "derivatives/truth/ holds each trial's true parameters and pelvis centre.\n",
        encoding="utf-8",
    )
    for task, text in ((_TWIST, "waist twisting"), (_STAND, "standing still (static trial)")):
        _write_json(
            out / f"task-{task}_tracksys-{_TRACKSYS}_motion.json",
            {
                "TaskName": task,
                "TaskDescription": text,
                "TrackingSystemName": "simulated optical motion capture",
                "Manufacturer": "waistmodel synth",
                "MissingValues": "n/a",
            },
        )
    ids = sorted(subjects)
    pd.DataFrame(
        {"participant_id": [f"sub-{s}" for s in ids], "leg_length_mm": [subjects[s] for s in ids]}
    ).to_csv(out / "participants.tsv", sep="\t", index=False, lineterminator="\n")
    _write_json(
        out / "participants.json",
        {
            "leg_length_mm": {
                "Description": "leg length H (greater trochanter to ankle); n/a: measure it "
                "from the hip and ankle markers",
                "Units": "mm",
            }
        },
    )


def write_bids_demo(out_dir: str | os.PathLike, n_subjects: int = 20, seed: int = 2023) -> dict:
    """Write the demo cohort (today's trials and round 2) as a Motion-BIDS dataset.

    Each trial is simulated and written in its native format (as ``demo-cohort --out``), read
    back with its reader, and its values written exactly into ``*_motion.tsv``: the dataset gives
    the same models as the native files. Truth files go to ``derivatives/truth/``.
    """
    from waistmodel.ingest.readers import read_capture
    from waistmodel.synth import _write_subject_trial

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    truth_root = out / "derivatives" / "truth"
    recordings = _demo_recordings(n_subjects, seed)
    subjects: dict[str, str] = {}
    names: dict[str, str] = {}
    with tempfile.TemporaryDirectory() as scratch:
        for rec in recordings:
            spec = rec["spec"]
            more = {"trial_of": spec.subject} if rec["stem"] != spec.subject or spec.static else {}
            if rec["frame_from"]:
                more["static_trial"] = names[rec["frame_from"]]
            native = _write_subject_trial(Path(scratch), rec["stem"], spec, seed, **more)
            motion = _write_recording(out, rec, read_capture(native))
            names[rec["stem"]] = motion.name
            length = f"{spec.leg_length_mm:.1f}" if spec.sheet_leg_length else "n/a"
            subjects[spec.subject] = length
            truth_dir = truth_root / _folder(rec)
            truth_dir.mkdir(parents=True, exist_ok=True)
            truth = json.loads((Path(scratch) / f"{rec['stem']}.truth.json").read_text("utf-8"))
            truth |= {"file": motion.name, "native_file": native.name}
            _write_json(truth_dir / f"{rec['stem']}.truth.json", truth)
            shutil.move(Path(scratch) / f"{rec['stem']}.truth.parquet", truth_dir)
            native.unlink()
    _top_level(out, subjects, n_subjects, seed)
    _write_json(
        truth_root / "dataset_description.json",
        {
            "Name": "waistmodel demo cohort: the truth of each synthetic trial",
            "BIDSVersion": _BIDS_VERSION,
            "DatasetType": "derivative",
            "GeneratedBy": [{"Name": "waistmodel synth"}],
        },
    )
    return {
        "bids": str(out),
        "subjects": len(subjects),
        "recordings": len(recordings),
        "text": f"wrote {len(recordings)} SYNTHETIC recordings of {len(subjects)} volunteers as "
        f"a Motion-BIDS dataset in {out}",
    }
