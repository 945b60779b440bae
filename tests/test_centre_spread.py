"""The centre spread (method: postural sway and weight shifts) on cycle tables whose answer is
known by hand: the spread about the mean centre and the drift between the first and last thirds
of the kept cycles, the larger of the two, per trial, the worst trial reported."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from waistmodel.model.features import centre_spread


def _cycles(trial: str, centres: list[tuple[float, float]], kept: list[bool] | None = None):
    kept = kept or [True] * len(centres)
    rows = []
    for cycle, ((cx, cy), k) in enumerate(zip(centres, kept, strict=True), start=1):
        rows.append({"trial": trial, "cycle": cycle, "axis": "x", "a0": cx, "kept": k})
        rows.append({"trial": trial, "cycle": cycle, "axis": "y", "a0": cy, "kept": k})
    return pd.DataFrame(rows)


def test_four_cycles_drift_between_the_first_and_the_last_cycle():
    """With four kept cycles a third is one cycle: a shift of the last one by 12 mm drifts 12 mm
    (the spread about the mean is sqrt(27) mm)."""
    found = centre_spread(_cycles("1", [(0, 0), (0, 0), (0, 0), (12, 0)]), 60.0)
    assert found["drift_mm"] == pytest.approx(12.0)
    assert found["spread_mm"] == pytest.approx(math.sqrt(27.0))
    assert found["mm"] == pytest.approx(12.0) and found["fraction"] == pytest.approx(0.2)


def test_thirds_average_the_cycles_at_each_end():
    """Nine cycles: the first three and the last three are averaged."""
    centres = [(0, 0), (3, 0), (0, 0), (5, 5), (5, 5), (5, 5), (10, 0), (13, 0), (10, 0)]
    found = centre_spread(_cycles("1", centres), 100.0)
    assert found["drift_mm"] == pytest.approx(10.0)


def test_rejected_cycles_do_not_count_and_the_worst_trial_is_named():
    a = _cycles("a", [(0, 0), (1, 0), (0, 1), (30, 0)], kept=[True, True, True, False])
    b = _cycles("b", [(0, 0), (0, 0), (0, 0), (0, 8)])
    found = centre_spread(pd.concat([a, b], ignore_index=True), 40.0)
    assert found["trial"] == "b" and found["mm"] == pytest.approx(8.0)


def test_fewer_than_three_kept_cycles_give_no_spread():
    found = centre_spread(_cycles("1", [(0, 0), (9, 9)]), 50.0)
    assert found["mm"] is None and found["fraction"] is None
