"""The run's provenance records the installed version of every dependency the package declares."""

from __future__ import annotations

import tomllib
from importlib.metadata import version
from pathlib import Path

from packaging.requirements import Requirement

from waistmodel.provenance import dependency_versions

ROOT = Path(__file__).resolve().parents[1]


def test_every_declared_dependency_is_recorded_with_its_installed_version():
    declared = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    names = {Requirement(text).name for text in declared["project"]["dependencies"]}
    recorded = dependency_versions()
    assert set(recorded) == names  # run-time dependencies only: no test or docs tool
    for name in names:
        assert recorded[name] == version(name)
    assert {"pybids", "rosbags", "snakemake-executor-plugin-slurm"} <= set(recorded)
