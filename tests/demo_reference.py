"""The demo cohort's results as numbers: models, cycles, plans, schedules and verdicts.

``summarise(results)`` walks a results folder written by the workflow on the demo cohort and
returns, per unit, every number and verdict of model.json, cycles.csv, plan.json, cables.json and
a regular sample of the rows of pelvis.parquet, trajectory.parquet, grid.parquet and cables.csv.
``tests/data/demo_reference.json`` holds that summary for the demo cohort as the workflow wrote
it before the stages called scipy and pandas directly, re-recorded on purpose when a result was
meant to change (each time in a commit of its own saying what changed, every other value
equal); ``tests/test_demo_reference.py`` checks that today's results still equal it.
Re-record (only on purpose, when a result is meant to change) with
``python tests/demo_reference.py RESULTS_DIR tests/data/demo_reference.json``.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pandas as pd

# rows kept of each table: every n-th row, first and last included
ROW_STEPS = {
    "pelvis.parquet": 600,
    "plan/trajectory.parquet": 500,
    "plan/grid.parquet": 509,
    "cables.csv": 5000,
}
JSON_FILES = ("model.json", "plan/plan.json", "cables.json")
SKIPPED_KEYS = {"provenance", "inputs", "created", "package_version", "config_sha256"}


def _leaves(value, prefix: str, out: dict) -> None:
    """Every number, string, bool and null of a JSON value, keyed by its path."""
    if isinstance(value, dict):
        for key, item in value.items():
            if key not in SKIPPED_KEYS:
                _leaves(item, f"{prefix}.{key}", out)
    elif isinstance(value, list):
        for i, item in enumerate(value):
            _leaves(item, f"{prefix}[{i}]", out)
    else:
        out[prefix] = value


def _table(path: Path, step: int) -> dict:
    frame = pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path)
    rows = sorted({*range(0, len(frame), step), len(frame) - 1})
    sample = frame.iloc[rows]
    return {
        "n_rows": len(frame),
        "columns": {str(c): [_plain(v) for v in sample[c].tolist()] for c in sample.columns},
    }


def _plain(value):
    if isinstance(value, float) and math.isnan(value):
        return None
    return value


def summarise(results: str | Path) -> dict:
    """Per unit folder (a folder holding model.json), its numbers and verdicts."""
    results = Path(results)
    units = {}
    for model in sorted(results.rglob("model.json")):
        unit = model.parent
        leaves: dict = {}
        for name in JSON_FILES:
            if (unit / name).exists():
                _leaves(json.loads((unit / name).read_text()), name, leaves)
        cycles = pd.read_csv(unit / "cycles.csv")
        tables = {"cycles.csv": _table(unit / "cycles.csv", 1)} if len(cycles) else {}
        for name, step in ROW_STEPS.items():
            for path in [unit / name, *sorted(unit.glob(f"trials/*/{name}"))]:
                if path.exists():
                    tables[str(path.relative_to(unit))] = _table(path, step)
        units[str(unit.relative_to(results))] = {"values": leaves, "tables": tables}
    return units


if __name__ == "__main__":
    Path(sys.argv[2]).write_text(json.dumps(summarise(sys.argv[1]), indent=0, sort_keys=True))
