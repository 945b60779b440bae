"""The demo cohort written as a Motion-BIDS dataset (``waistmodel demo-cohort --bids DIR``,
:func:`write_bids_demo`): the same SIMULATED volunteers as :mod:`waistmodel.demo.synth`, each
trial as a ``*_motion.tsv`` with its ``*_channels.tsv`` and ``*_motion.json``, and the dataset's
top-level files, so that the official BIDS validator passes it.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from pathlib import Path

import pandas as pd

from waistmodel.bids_sheet import STAND_TASK, TWIST_TASK
from waistmodel.demo.synth import ROUND2_CELLS, demo_extras, demo_specs, write_subject_trial
from waistmodel.ingest.readers import read_capture

__all__ = ["write_bids_demo"]

_TRACKSYS = "optical"  # the demo's tracking system label
_BIDS_VERSION = "1.10.0"


def _write_json(path: Path, obj: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")


def _demo_recordings(n_subjects: int, seed: int) -> list[dict]:
    """Every demo trial (today's and round 2) with its BIDS entities."""

    specs = demo_specs(n_subjects, seed)
    today = {spec.subject for spec in specs}
    plan = [(spec.subject, spec, "") for spec in specs] + demo_extras(specs, seed)
    recordings = []
    for stem, spec, frame_from in plan:
        # the round-2 cells of today's subjects and their extra trials (not the new subject's)
        cells = ROUND2_CELLS.get(stem, {}) if spec.subject in today else {}
        run = re.sub(r"\D", "", cells.get("trial", ""))
        entities = {"sub": spec.subject, "ses": cells.get("session", "")}
        entities |= {"task": STAND_TASK if spec.static else TWIST_TASK, "tracksys": _TRACKSYS}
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
    for task, text in (
        (TWIST_TASK, "waist twisting"),
        (STAND_TASK, "standing still (static trial)"),
    ):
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
            native = write_subject_trial(Path(scratch), rec["stem"], spec, seed, **more)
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
