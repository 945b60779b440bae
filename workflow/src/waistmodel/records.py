"""Stage records: what each attempt of a stage read, wrote and decided, and whether it is current.

Every stage command the workflow runs writes a record of its latest attempt (``--record FILE``,
``results/logs/{subject}/{stage}.record.json``), success or failure::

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
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from waistmodel.outputs import (
    STAGE_OUTPUTS,
    STAGES,
    OutputSet,
    result_path,
    sha256_file,
    to_jsonable,
)

__all__ = [
    "SubjectState",
    "expected_runs",
    "lineage_problem",
    "read_record",
    "remove_results",
    "subject_state",
    "write_record",
]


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
    from waistmodel.settings import settings_digest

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
    """Where a subject's chain stands: ``complete``, ``failed`` or ``stale`` (at ``stage``)."""

    status: str
    stage: str | None = None
    reason: str = ""
    records: dict[str, dict] = field(default_factory=dict)

    @property
    def current(self) -> bool:
        return self.status == "complete"


def expected_runs(row: dict[str, Any], config: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """What each stage must have run with for the sheet row ``row`` and the effective ``config``:
    ``{stage: {"arguments": {...}, "settings_digest": ...}}`` (arguments: the sheet's and config's
    values as the command line parsed them)."""
    from waistmodel.cohort import sheet_arguments
    from waistmodel.settings import settings_digest, stage_settings

    arguments = sheet_arguments(row)
    arguments["cables"] = {"robot": str(config.get("robot"))} if config.get("robot") else {}
    expected: dict[str, dict[str, Any]] = {}
    for stage in STAGES:
        entry: dict[str, Any] = {"arguments": arguments.get(stage, {})}
        if stage in config and stage != "report":
            entry["settings_digest"] = settings_digest(stage_settings(stage, config[stage]))
        expected[stage] = entry
    return expected


def _shown(value: Any) -> str:
    return "empty" if value in (None, "", {}) else json.dumps(value, ensure_ascii=False)


def subject_state(
    results: str | os.PathLike,
    subject: str,
    expected: dict[str, dict[str, Any]] | None = None,
    stages: tuple[str, ...] = STAGES,
) -> SubjectState:
    """Check ``subject``'s chain of ``stages`` (see the module docstring).

    ``expected`` (from :func:`expected_runs`) adds the check against the current sheet row and
    config; without it only the files are checked (each stage's inputs are what the stage before
    wrote, the raw file is the one ingest read).
    """
    hashes: dict[str, str | None] = {}

    def current_sha(path: str) -> str | None:
        if path not in hashes:
            hashes[path] = sha256_file(path) if Path(path).is_file() else None
        return hashes[path]

    records: dict[str, dict] = {}
    for stage in stages:
        record = read_record(result_path("record", results, subject=subject, stage=stage))
        written = [
            result_path(key, results, subject=subject) for key in STAGE_OUTPUTS.get(stage, ())
        ]
        if record is None:
            if any(Path(p).exists() for p in written):
                return SubjectState(
                    "stale", stage, f"{stage}: no record of the run that wrote its results", records
                )
            return SubjectState(
                "failed", stage, f"{stage}: not run (the run stopped before this stage)", records
            )
        records[stage] = record
        if not record.get("ok"):
            return SubjectState("failed", stage, f"{stage}: {record.get('reason')}", records)
        for kind in ("outputs", "inputs"):
            for item in (record.get(kind) or {}).values():
                now = current_sha(item["path"])
                if now is None and kind == "outputs":
                    why = f"{stage}: not run since its results went ({item['path']} is missing)"
                    return SubjectState("failed", stage, why, records)
                if now is None:
                    why = f"{item['path']} is gone"
                elif now != item["sha256"]:
                    why = f"{item['path']} changed after {stage} ran"
                else:
                    continue
                return SubjectState("stale", stage, f"{stage}: {why}", records)
        want = (expected or {}).get(stage)
        if want is None:
            continue
        ran_with = record.get("arguments") or {}
        for name, value in want.get("arguments", {}).items():
            if ran_with.get(name) != value and not (
                ran_with.get(name) in (None, "") and value in (None, "")
            ):
                return SubjectState(
                    "stale",
                    stage,
                    f"{stage}: ran with {name} {_shown(ran_with.get(name))}, the sheet or config "
                    f"now gives {_shown(value)}",
                    records,
                )
        digest = want.get("settings_digest")
        if digest is not None and record.get("settings_digest") != digest:
            return SubjectState(
                "stale",
                stage,
                f"{stage}: the config's {stage} settings changed since it ran",
                records,
            )
    return SubjectState("complete", None, "", records)


def remove_results(results: str | os.PathLike, subject: str, from_stage: str) -> list[str]:
    """Remove what ``from_stage`` and every later stage wrote for ``subject`` (they no longer
    follow from the inputs) and the later stages' records; return the removed paths. The
    failed stage's record (its reason) and every log stay."""
    removed = []
    later = STAGES[STAGES.index(from_stage) :]
    for stage in later:
        paths = [result_path(key, results, subject=subject) for key in STAGE_OUTPUTS[stage]]
        if stage != from_stage:
            paths.append(result_path("record", results, subject=subject, stage=stage))
        for path in map(Path, paths):
            if path.is_file():
                path.unlink()
                removed.append(str(path))
    plan_dir = Path(result_path("plan_dir", results, subject=subject))
    if plan_dir.is_dir() and not any(plan_dir.iterdir()):
        plan_dir.rmdir()
    return removed


def lineage_problem(subject_dir: str | os.PathLike, data: dict) -> str | None:
    """Whether a subject's loaded results belong together, from the provenance each carries:
    pelvis.parquet names the raw file's sha256, model.json the pelvis table's, plan.json the
    model's, cables.json the plan's and the robot file's. Returns the first break, or None.

    ``data``: the loaded results (``pelvis_meta``, ``model``, ``plan``, ``cables_summary``).
    """
    subject_dir = Path(subject_dir)
    results, subject = subject_dir.parent, subject_dir.name
    source = data["pelvis_meta"].get("source") or {}
    raw = source.get("path")
    if not raw or not Path(raw).is_file():
        return f"the raw file {raw} that ingest read is not there"
    if sha256_file(raw) != source.get("sha256"):
        return f"{raw} changed after ingest read it"
    links = (
        ("model", data["model"], "pelvis"),
        ("plan", data["plan"], "model"),
        ("cables_summary", data["cables_summary"], "plan"),
    )
    for key, record, upstream in links:
        recorded = ((record.get("provenance") or {}).get("inputs") or {}).get(upstream) or {}
        path = result_path(upstream, results, subject=subject)
        if recorded.get("sha256") != sha256_file(path):
            return f"{result_path(key, results, subject=subject)} was computed from another {path}"
    robot = ((data["cables_summary"].get("provenance") or {}).get("inputs") or {}).get("robot")
    if robot and Path(robot["path"]).is_file() and sha256_file(robot["path"]) != robot["sha256"]:
        return f"{robot['path']} changed after the cable schedule was computed"
    return None
