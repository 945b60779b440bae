"""Property-based tests of what a coordinator writes by hand: the robot file, the config and the
cohort sheet. Any value in any key, any text in any cell, must end in a checked record whose
every number is finite, or in one InputError line: never another exception, never a NaN that
reaches a limit (budget: tests/fuzzing.py)."""

from __future__ import annotations

import copy
import dataclasses
import math
from pathlib import Path

import numpy as np
import yaml
from hypothesis import given
from hypothesis import strategies as st

from fuzzing import fuzz_settings
from waistmodel.cables.robotfile import robot_from_dict
from waistmodel.cohort import load_cohort
from waistmodel.errors import InputError
from waistmodel.settings import config_problems, stage_settings

ROOT = Path(__file__).resolve().parents[1]
ROBOT = yaml.safe_load((ROOT / "config" / "robot.yaml").read_text(encoding="utf-8"))
CONFIG = yaml.safe_load((ROOT / "config" / "config.yaml").read_text(encoding="utf-8"))

#: what a YAML value may be: numbers of every kind, text, booleans, null, lists, mappings
SCALARS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**400), max_value=10**400),
    st.text(max_size=12),
    st.booleans(),
    st.none(),
)
VALUES = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=4), max_leaves=8)


def _one_line(error: InputError) -> None:
    assert "\n" not in str(error) and str(error)


def _finite_numbers(record) -> None:
    """Every number of a checked record (nested in arrays, tuples, dicts) is finite."""
    if isinstance(record, dict):
        for value in record.values():
            _finite_numbers(value)
    elif isinstance(record, list | tuple):
        for value in record:
            _finite_numbers(value)
    elif isinstance(record, np.ndarray) and record.dtype.kind == "f":
        assert np.isfinite(record).all()
    elif isinstance(record, float):
        assert math.isfinite(record)


@fuzz_settings(80)
@given(st.sampled_from(sorted(ROBOT)), VALUES)
def test_fuzz_a_robot_file_value_is_checked_or_refused_in_one_line(key, value):
    data = copy.deepcopy(ROBOT)
    data[key] = value
    try:
        robot = robot_from_dict(data, "robot.yaml")
    except InputError as error:
        _one_line(error)
        return
    _finite_numbers({f.name: getattr(robot, f.name) for f in dataclasses.fields(robot)})


@fuzz_settings(80)
@given(
    st.sampled_from([(s, k) for s, v in CONFIG.items() if isinstance(v, dict) for k in v]),
    VALUES,
)
def test_fuzz_a_config_value_is_checked_or_refused_in_one_line(where, value):
    section, key = where
    config = copy.deepcopy(CONFIG)
    config[section][key] = value
    problems = config_problems(config)
    assert all(isinstance(p, str) and "\n" not in p for p in problems)
    try:
        settings = stage_settings(section, {key: value})
    except InputError as error:
        _one_line(error)
        assert problems, f"{section}.{key} = {value!r} refused by a command, not at start-up"
        return
    assert not problems, problems
    _finite_numbers(settings)


CELLS = st.text(
    alphabet=st.characters(blacklist_categories=("Cs",), blacklist_characters="\t\r\n"),
    max_size=70,
)


@fuzz_settings(60, deadline_s=5.0)
@given(st.lists(st.lists(CELLS, min_size=1, max_size=6), min_size=1, max_size=4))
def test_fuzz_a_sheet_row_is_read_or_refused_in_one_line(tmp_path_factory, rows):
    folder = tmp_path_factory.mktemp("sheet")
    (folder / "raw").mkdir()
    header = ["subject", "raw", "session", "rate_hz", "leg_length_mm", "notes"]
    lines = ["\t".join(header)] + ["\t".join(row) for row in rows]
    sheet = folder / "sheet.tsv"
    sheet.write_text("\n".join(lines) + "\n", encoding="utf-8")
    try:
        units = load_cohort(sheet, raw_root=folder / "raw", check_files=False)
    except InputError as error:
        _one_line(error)
        return
    for unit in units.values():
        _finite_numbers(dataclasses.asdict(unit) if dataclasses.is_dataclass(unit) else vars(unit))
