"""Start-up cost: what each stage's process imports.

A cohort pays every stage's imports once per subject, so a stage command must not load a library
it does not use (issue: cohort throughput). Each stage runs here as the workflow runs it, in its
own interpreter on a demo subject, and reports the modules it loaded; no timing is asserted.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from waistmodel import synth

ROOT = Path(__file__).resolve().parents[1]

# what each stage's process must never import (scipy's heavy subpackages, the drawing stack)
HEAVY = ("scipy.signal", "scipy.interpolate", "scipy.stats", "scipy.optimize", "scipy.sparse")
FORBIDDEN = {
    "ingest": (*HEAVY, "matplotlib", "cv2"),
    "model": (*HEAVY, "matplotlib", "cv2"),
    "plan": (*HEAVY, "matplotlib", "cv2"),
    "cables": (*HEAVY, "matplotlib", "cv2"),
    "report": ("scipy",),
}

_DRIVER = """
import json, sys
from waistmodel import cli
status = cli.main(sys.argv[1:])
print(json.dumps({"status": status, "modules": sorted(sys.modules)}))
"""


def _run(work: Path, *argv: str) -> set[str]:
    result = subprocess.run(
        [sys.executable, "-c", _DRIVER, *argv], cwd=work, capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["status"] == 0, result.stderr
    return set(report["modules"])


@pytest.fixture(scope="module")
def loaded(tmp_path_factory) -> dict[str, set[str]]:
    """{stage: modules its process loaded} for one demo subject run through the five stages."""
    work = tmp_path_factory.mktemp("startup")
    synth.write_demo_cohort(work / "raw", n_subjects=1, seed=2023)
    shutil.copy(ROOT / "config" / "robot.yaml", work / "robot.yaml")
    out = work / "S01"
    return {
        "ingest": _run(work, "ingest", "raw/S01.c3d", "--out", "S01", "--subject", "S01"),
        "model": _run(work, "model", "S01", "--out", "S01"),
        "plan": _run(work, "plan", "--model", "S01/model.json", "--out", "S01/plan"),
        "cables": _run(
            work, "cables", "S01/plan", "--robot", "robot.yaml", "--out", "S01/cables.csv"
        ),
        "report": _run(work, "report", str(out), "--out", "S01/report.html"),
    }


@pytest.mark.parametrize("stage", sorted(FORBIDDEN))
def test_a_stage_loads_only_what_it_uses(loaded, stage):
    heavy = sorted(
        m for m in loaded[stage] for f in FORBIDDEN[stage] if m == f or m.startswith(f + ".")
    )
    assert not heavy, f"waistmodel {stage} imported {heavy[:5]}"


def test_the_check_sees_imports(loaded):
    """The driver does report lazy imports: the report draws with matplotlib, ingest reads C3D."""
    assert "matplotlib.figure" in loaded["report"]
    assert "ezc3d" in loaded["ingest"]
