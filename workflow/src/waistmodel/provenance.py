"""Provenance: where every result came from, and whether it is still current.

:func:`sha256_file`, :func:`provenance` (the record every JSON output carries: package version,
inputs and their sha256, settings and digest) and :func:`run_provenance` (a whole run's record,
``results/provenance.json``); and the stage records: what each attempt of a stage read, wrote and
decided.

Every stage command the workflow runs writes a record of its latest attempt (``--record FILE``,
``results/logs/{unit}/{stage}.record.json``), success or failure::

    {"stage": "model", "subject": "S01", "ok": true, "reason": null, "finished": "...",
     "arguments": {...}, "settings_digest": "...", "settings": {...},
     "inputs": {"pelvis": {"path": "...", "sha256": "..."}},
     "outputs": {"cycles": {"path": "...", "sha256": "..."}, "model": {...}}}

:func:`subject_state` walks a subject's chain with them: a result counts as current only when every
stage's latest attempt succeeded, every file it recorded still has the recorded sha256 (so each
stage's inputs are exactly what the stage before it wrote, back to the raw file), and the
arguments and settings it ran with are those the cohort sheet and config ask for now. Anything
else is ``failed`` or ``stale``, with the stage and a one-line reason; never ``complete``.
"""

from __future__ import annotations

import datetime
import hashlib
import json
import os
import platform
import shutil
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, requires, version
from pathlib import Path
from typing import Any

import yaml
from packaging.requirements import Requirement

from waistmodel import __version__
from waistmodel.cohort import sheet_arguments
from waistmodel.outputs import (
    STAGE_OUTPUTS,
    STAGES,
    OutputSet,
    in_folder,
    result_path,
    to_jsonable,
)
from waistmodel.settings import settings_digest, stage_settings

__all__ = [
    "SubjectState",
    "dependency_versions",
    "expected_runs",
    "lineage_problem",
    "provenance",
    "prune_unit",
    "read_record",
    "remove_results",
    "run_provenance",
    "sha256_file",
    "subject_state",
    "write_record",
]


def sha256_file(path: str | os.PathLike) -> str:
    """SHA-256 hex digest of a file's bytes."""
    with open(path, "rb") as handle:
        digest = hashlib.file_digest(handle, "sha256")
    return digest.hexdigest()


def dependency_versions() -> dict[str, str | None]:
    """The installed version of every run-time dependency the package declares (its metadata's
    requirements without an extra), or None for one that is not installed."""
    declared = [Requirement(text) for text in requires("waistmodel") or []]
    versions: dict[str, str | None] = {}
    for name in (r.name for r in declared if r.marker is None or r.marker.evaluate({"extra": ""})):
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            versions[name] = None
    return versions


def provenance(
    inputs: dict[str, str | os.PathLike], settings: dict[str, Any] | None = None
) -> dict:
    """Provenance record: package version, each input's path and sha256, settings and digest."""

    record: dict[str, Any] = {
        "package": "waistmodel",
        "package_version": __version__,
        "inputs": {
            name: {"path": str(path), "sha256": sha256_file(path)} for name, path in inputs.items()
        },
    }
    if settings is not None:
        record["settings"] = settings
        record["config_digest"] = settings_digest(settings)
    return record


def run_provenance(
    config_path: str | os.PathLike,
    run_config: dict | None,
    sheet_path: str | os.PathLike,
    raw_files: list[str | os.PathLike],
    command_line: str,
) -> dict:
    """The provenance record of a whole workflow run (``results/provenance.json``).

    Config (``run_config``: what the run used, command-line overrides included; else the file as
    read) and its digest,
    the robot file's sha256, the cohort sheet's digest, every raw input's sha256, the
    package's and its dependencies' versions, the command line and a UTC timestamp (``created``,
    the only field that differs between two runs on the same inputs).
    """
    config = run_config or yaml.safe_load(Path(config_path).read_text(encoding="utf-8"))
    versions = dependency_versions()
    return {
        "package": "waistmodel",
        "package_version": __version__,
        "python": platform.python_version(),
        "dependencies": versions,
        "command_line": command_line,
        "config": {"path": str(config_path), "digest": settings_digest(config), "values": config},
        "cohort_sheet": {"path": str(sheet_path), "sha256": sha256_file(sheet_path)},
        "robot": {"path": config.get("robot"), "sha256": sha256_file(config["robot"])}
        if Path(str(config.get("robot"))).is_file()
        else None,
        "inputs": {str(p): sha256_file(p) for p in raw_files if Path(p).is_file()},
        "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
    }


def write_record(
    path: str | os.PathLike,
    stage: str,
    *,
    ok: bool,
    reason: str | None = None,
    subject: str | None = None,
    arguments: dict[str, Any] | None = None,
    settings: dict[str, Any] | None = None,
    inputs: dict[str, str | os.PathLike] | None = None,
    outputs: dict[str, str | os.PathLike] | None = None,
) -> None:
    """Write the record of one attempt of ``stage`` (replacing the previous attempt's)."""

    def files(named: dict[str, str | os.PathLike] | None) -> dict[str, dict[str, str]]:
        return {
            name: {"path": str(p), "sha256": sha256_file(p)}
            for name, p in (named or {}).items()
            if Path(p).is_file()
        }

    record = {
        "stage": stage,
        "subject": subject,
        "ok": ok,
        "reason": reason,
        "finished": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "arguments": arguments or {},
        "settings_digest": settings_digest(settings) if settings is not None else None,
        "settings": settings,
        "inputs": files(inputs) if ok else {},
        "outputs": files(outputs) if ok else {},
    }
    path = Path(path)
    with OutputSet(path.parent) as out:
        out.json(path.name, to_jsonable(record))


def read_record(path: str | os.PathLike) -> dict | None:
    """A stage record, or None when there is none (or it cannot be read)."""
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None


@dataclass
class SubjectState:
    """Where a unit's chain stands: ``complete``, ``failed`` or ``stale`` (at ``stage``, in the
    folder ``where``: the unit's, or a trial's for ingest)."""

    status: str
    stage: str | None = None
    reason: str = ""
    records: dict[str, dict] = field(default_factory=dict)
    where: str | None = None

    @property
    def current(self) -> bool:
        return self.status == "complete"


def expected_runs(unit: Any, config: dict[str, Any]) -> dict[str, dict[str, dict[str, Any]]]:
    """What each step must have run with for the sheet's ``unit`` (a
    :class:`waistmodel.cohort.Unit`) and the run's effective ``config``: ``{stage: {folder:
    {"arguments": {...}, "settings_digest": ...}}}`` (ingest: one folder per trial; arguments:
    the sheet's and config's values as the command line parsed them)."""
    arguments = sheet_arguments(unit)
    arguments["cables"] = {"robot": str(config.get("robot"))} if config.get("robot") else {}
    expected: dict[str, dict[str, dict[str, Any]]] = {}
    for stage in STAGES:
        digest = None
        if stage in config and stage != "report":
            digest = settings_digest(stage_settings(stage, config[stage]))
        per_folder = arguments["ingest"] if stage == "ingest" else {unit.id: arguments.get(stage)}
        expected[stage] = {
            folder: {"arguments": values or {}, "settings_digest": digest}
            for folder, values in per_folder.items()
        }
    return expected


def _shown(value: Any) -> str:
    return "empty" if value in (None, "", {}) else json.dumps(value, ensure_ascii=False)


def _steps(unit_id: str, stages: tuple[str, ...], ingest_dirs: list[str] | None):
    for stage in stages:
        for folder in (ingest_dirs or [unit_id]) if stage == "ingest" else [unit_id]:
            yield stage, folder


def subject_state(
    results: str | os.PathLike,
    unit_id: str,
    expected: dict[str, dict[str, dict[str, Any]]] | None = None,
    stages: tuple[str, ...] = STAGES,
    ingest_dirs: list[str] | None = None,
) -> SubjectState:
    """Check the chain of ``stages`` of the unit ``unit_id`` (see the module docstring); its
    trials' ingest outputs are in ``ingest_dirs`` (default: the unit's own folder).

    ``expected`` (from :func:`expected_runs`) adds the check against the current sheet and
    config; without it only the files are checked (each stage's inputs are what the stage before
    wrote, the raw file is the one ingest read).
    """
    hashes: dict[str, str | None] = {}

    def current_sha(path: str) -> str | None:
        if path not in hashes:
            hashes[path] = sha256_file(path) if Path(path).is_file() else None
        return hashes[path]

    records: dict[str, dict] = {}
    for stage, folder in _steps(unit_id, stages, ingest_dirs):
        name = stage if folder == unit_id else f"{stage} of {folder}"

        def state(status: str, why: str) -> SubjectState:
            return SubjectState(status, stage, f"{name}: {why}", records, folder)  # noqa: B023

        record = read_record(result_path("record", results, unit=folder, stage=stage))
        written = [result_path(key, results, unit=folder) for key in STAGE_OUTPUTS[stage]]
        if record is None:
            if any(Path(p).exists() for p in written):
                return state("stale", "no record of the run that wrote its results")
            return state("failed", "not run (the run stopped before this stage)")
        records[name] = record
        if not record.get("ok"):
            return state("failed", str(record.get("reason")))
        for kind in ("outputs", "inputs"):
            for item in (record.get(kind) or {}).values():
                now = current_sha(item["path"])
                if now is None and kind == "outputs":
                    return state(
                        "failed", f"not run since its results went ({item['path']} is missing)"
                    )
                if now is None:
                    return state("stale", f"{item['path']} is gone")
                if now != item["sha256"]:
                    return state("stale", f"{item['path']} changed after {stage} ran")
        want = ((expected or {}).get(stage) or {}).get(folder)
        if want is None:
            continue
        ran_with = record.get("arguments") or {}
        for key, value in want.get("arguments", {}).items():
            if ran_with.get(key) != value and not (
                ran_with.get(key) in (None, "") and value in (None, "")
            ):
                return state(
                    "stale",
                    f"ran with {key} {_shown(ran_with.get(key))}, the sheet or config now gives "
                    f"{_shown(value)}",
                )
        digest = want.get("settings_digest")
        if digest is not None and record.get("settings_digest") != digest:
            return state("stale", f"the config's {stage} settings changed since it ran")
    return SubjectState("complete", None, "", records)


def remove_results(
    results: str | os.PathLike, unit_id: str, from_stage: str, where: str | None = None
) -> list[str]:
    """Remove what ``from_stage`` wrote in ``where`` (default: the unit's folder) and what every
    later stage wrote for the unit (they no longer follow from the inputs), with the later
    stages' records, logs and timings (an old ``cables.log`` saying "verdict: pass" must not
    read as current); return the removed paths. The failed step's record and log (its reason)
    stay; its timing goes (it is an earlier attempt's), and so does its log when it has no
    record (it never ran in this chain: the log is an earlier run's)."""
    removed = []
    for stage in STAGES[STAGES.index(from_stage) :]:
        folder = (where or unit_id) if stage == from_stage else unit_id
        paths = [result_path(key, results, unit=folder) for key in STAGE_OUTPUTS[stage]]
        paths.append(result_path("benchmark", results, unit=folder, stage=stage))
        record = result_path("record", results, unit=folder, stage=stage)
        if stage != from_stage:
            paths.append(record)
        if stage != from_stage or read_record(record) is None:
            paths.append(result_path("log", results, unit=folder, stage=stage))
        for path in map(Path, paths):
            if path.is_file():
                path.unlink()
                removed.append(str(path))
    plan_dir = Path(result_path("plan_dir", results, unit=unit_id))
    if plan_dir.is_dir() and not any(plan_dir.iterdir()):
        plan_dir.rmdir()
    return removed


def prune_unit(results: str | os.PathLike, unit: Any) -> list[str]:
    """Remove from the folders of the sheet's ``unit`` (a :class:`waistmodel.cohort.Unit`) what
    its current rows do not make: the trial folders (results, logs, timings) of trials no longer
    in the sheet, ``trials/`` itself for a unit of one trial, and the unit's own ingest outputs
    for a unit of several trials (those are in ``trials/``); return the removed paths. A unit's
    folder then never shows another row's trial, e.g. another person's, after the sheet changed.
    """

    removed = []
    current = set(unit.ingest_dirs)
    for base in (Path(results), Path(results) / "logs", Path(results) / "benchmarks"):
        trials = base / unit.id / "trials"
        if trials.is_dir():
            for child in sorted(trials.iterdir()):
                if f"{unit.id}/trials/{child.name}" not in current:
                    shutil.rmtree(child) if child.is_dir() else child.unlink()
                    removed.append(str(child))
            if not any(trials.iterdir()):
                trials.rmdir()
    if unit.id not in current:  # a unit of several trials: its ingest outputs are in trials/
        paths = [result_path(key, results, unit=unit.id) for key in STAGE_OUTPUTS["ingest"]]
        paths += [
            result_path(kind, results, unit=unit.id, stage="ingest")
            for kind in ("log", "record", "benchmark")
        ]
        for path in map(Path, paths):
            if path.is_file():
                path.unlink()
                removed.append(str(path))
    return removed


def lineage_problem(unit_dir: str | os.PathLike, data: dict) -> str | None:
    """Whether a unit's loaded results belong together, from the provenance each carries: every
    trial's pelvis.parquet names its raw file's sha256, model.json the pelvis tables', plan.json
    the model's, cables.json the plan's and the robot file's. Returns the first break, or None.

    ``data``: the loaded results (``trials``: a list of ``{"pelvis_path", "pelvis_meta"}``,
    ``model``, ``plan``, ``cables_summary``).
    """
    unit_dir = Path(unit_dir)
    for trial in data["trials"]:
        source = trial["pelvis_meta"].get("source") or {}
        raw = source.get("path")
        if not raw or not Path(raw).is_file():
            return f"the raw file {raw} that ingest read is not there"
        if sha256_file(raw) != source.get("sha256"):
            return f"{raw} changed after ingest read it"
    model_inputs = (data["model"].get("provenance") or {}).get("inputs") or {}
    recorded = {item["sha256"] for name, item in model_inputs.items() if name.startswith("pelvis")}
    for trial in data["trials"]:  # compared by content: the paths may be written differently
        if sha256_file(trial["pelvis_path"]) not in recorded:
            return (
                f"{in_folder('model', unit_dir)} was computed from another {trial['pelvis_path']}"
            )
    links = (("plan", data["plan"], "model"), ("cables_summary", data["cables_summary"], "plan"))
    for key, record, upstream in links:
        recorded = ((record.get("provenance") or {}).get("inputs") or {}).get(upstream) or {}
        path = in_folder(upstream, unit_dir)
        if recorded.get("sha256") != sha256_file(path):
            return f"{in_folder(key, unit_dir)} was computed from another {path}"
    robot = ((data["cables_summary"].get("provenance") or {}).get("inputs") or {}).get("robot")
    if robot and Path(robot["path"]).is_file() and sha256_file(robot["path"]) != robot["sha256"]:
        return f"{robot['path']} changed after the cable schedule was computed"
    return None
