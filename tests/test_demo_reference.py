"""The demo cohort's models, plans, schedules and verdicts equal the recorded ones.

``tests/data/demo_reference.json`` was recorded from the workflow's results on the demo cohort
(``tests/demo_reference.py``). The workflow runs here up to every unit's cable schedule, in a copy
of the repository, and every recorded number must come back within 1e-9 relative (floating-point
results may move in their last bits between library versions; values at rounding level within
1e-9 absolute), every verdict and text exactly.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from demo_reference import summarise  # tests/demo_reference.py
from waistmodel.demo import synth

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "tests" / "data" / "demo_reference.json"
RTOL = 1e-9
ATOL = 1e-9
"""Below this, in the file's own unit (mm, N, s, rad), values are rounding: the forward
kinematics' residual (~1e-13 mm), a spline's feature-point error (~1e-14 mm), a coefficient that
is zero in exact arithmetic. Two equivalent formulations (np.einsum against sums written out,
scipy's spline solve against a hand-built one) round them differently; every value of meaningful
size is still held to 1e-9 of itself."""


def _close(got, want, scale: float) -> bool:
    if isinstance(want, bool) or not isinstance(want, int | float):
        return got == want
    if isinstance(got, bool) or not isinstance(got, int | float):
        return False
    if math.isnan(want) or math.isnan(got):
        return math.isnan(want) and math.isnan(got)
    return abs(got - want) <= max(RTOL * max(abs(want), scale), ATOL)


def _differences(got: dict, want: dict) -> list[str]:
    """Every value of ``want`` that ``got`` lacks or holds differently (tables: per column, the
    tolerance scaled by the column's largest magnitude, so a value near zero is not held to
    1e-9 of itself)."""
    problems = []
    for unit, expected in want.items():
        if unit not in got:
            problems.append(f"{unit}: no results")
            continue
        values = got[unit]["values"]
        for key, value in expected["values"].items():
            if key not in values or not _close(values[key], value, 0.0):
                problems.append(f"{unit} {key}: {values.get(key, 'missing')!r} != {value!r}")
        for name, table in expected["tables"].items():
            have = got[unit]["tables"].get(name)
            if have is None or have["n_rows"] != table["n_rows"]:
                rows = have and have["n_rows"]
                problems.append(f"{unit} {name}: rows {rows} != {table['n_rows']}")
                continue
            for column, cells in table["columns"].items():
                numbers = [abs(c) for c in cells if isinstance(c, int | float) and c == c]
                scale = max(numbers, default=0.0)
                mine = have["columns"].get(column)
                if mine is None or len(mine) != len(cells):
                    problems.append(f"{unit} {name} {column}: missing")
                    continue
                for i, (a, b) in enumerate(zip(mine, cells, strict=True)):
                    a = math.nan if a is None else a
                    b = math.nan if b is None else b
                    if not _close(a, b, scale):
                        problems.append(f"{unit} {name} {column}[{i}]: {a!r} != {b!r}")
    return problems


@pytest.fixture(scope="module")
def demo_results(tmp_path_factory) -> Path:
    work = tmp_path_factory.mktemp("demo_reference")
    shutil.copy(ROOT / "Snakefile", work)
    ignore = shutil.ignore_patterns("src", "__pycache__")
    shutil.copytree(ROOT / "workflow", work / "workflow", ignore=ignore)
    shutil.copytree(ROOT / "config", work / "config")
    synth.write_demo_cohort(work / "raw" / "demo")
    targets = [
        str(Path("results") / unit / "cables.json") for unit in json.loads(REFERENCE.read_text())
    ]
    env = dict(os.environ, PYTHONPATH=str(ROOT / "workflow" / "src"))
    done = subprocess.run(
        [sys.executable, "-m", "snakemake", "--profile", "workflow/profiles/local", "--cores",
         "2", *targets],
        cwd=work, env=env, capture_output=True, text=True, timeout=1200,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    return work / "results"


def test_demo_results_equal_the_recorded_ones(demo_results):
    want = json.loads(REFERENCE.read_text())
    problems = _differences(summarise(demo_results), want)
    assert not problems, f"{len(problems)} differences, first: " + "\n".join(problems[:20])


def test_the_comparison_sees_a_changed_value(demo_results):
    """The check itself: a value moved by 1e-8 relative, a changed verdict and a missing row are
    found."""
    want = json.loads(REFERENCE.read_text())
    got = json.loads(json.dumps(summarise(demo_results)))
    unit = next(iter(want))
    key = next(k for k, v in want[unit]["values"].items() if isinstance(v, float) and abs(v) >= 1)
    got[unit]["values"][key] *= 1 + 1e-8
    verdict = next(k for k in want[unit]["values"] if k.endswith("verdict"))
    got[unit]["values"][verdict] = "changed"
    got[unit]["tables"]["cables.csv"]["n_rows"] -= 1
    problems = "\n".join(_differences(got, want))
    assert key in problems and verdict in problems and "cables.csv: rows" in problems
