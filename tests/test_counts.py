"""Counts that add up: every page and file counts cycles (not cycle-axis rows) the same way, each
rejected cycle once under its primary reason; and the model stage's messages name the raw file."""

from __future__ import annotations

import html as html_text
import json
import re

import pandas as pd
import pytest

from cohort_pages import demo_sheet, run_units
from waistmodel.cli import main
from waistmodel.model.cycles import (
    REASON_BY_HAND,
    count_words,
    cycle_decisions,
    primary_reason,
    rejection_counts,
)
from waistmodel.model.features import REASON_EXCLUDED
from waistmodel.outputs import read_parquet

ORDER = ["excluded in the cohort sheet", "incomplete cycle", "excessive fitting residual"]


def recount(cycles: pd.DataFrame) -> tuple[int, int, dict[str, int]]:
    """Kept, found and rejected-by-reason cycles of a cycles.csv table, counted here from its
    rows (each axis' own reason where ``kept_on_axis`` is false; the first in the method's order,
    centre drift last)."""
    cycles = cycles.assign(reason=cycles["reason"].fillna(""))

    def rank(reason: str) -> int:
        return ORDER.index(reason) if reason in ORDER else len(ORDER)

    kept, found, counts = 0, 0, {}
    for _, rows in cycles.groupby(["trial", "cycle"]):
        found += 1
        if rows["kept"].all():
            kept += 1
            continue
        own = set(rows.loc[~rows["kept_on_axis"], "reason"])
        first = sorted(own, key=rank)[0]
        counts[first] = counts.get(first, 0) + 1
    return kept, found, dict(sorted(counts.items(), key=lambda item: rank(item[0])))


def visible(page: str) -> str:
    """A page's text without tags, entities decoded, whitespace collapsed."""
    return re.sub(r"\s+", " ", html_text.unescape(re.sub(r"<[^>]+>", " ", page)))


# ------------------------------------------------------------------ the counting itself
def table(rows: list[tuple]) -> pd.DataFrame:
    """cycles.csv rows ``(cycle, axis, kept, reason, kept_on_axis)`` of trial 1."""
    frame = pd.DataFrame(rows, columns=["cycle", "axis", "kept", "reason", "kept_on_axis"])
    return frame.assign(trial="1")


def test_a_cycle_rejected_on_both_axes_is_counted_once_under_its_first_reason():
    cycles = table(
        [
            (1, "x", True, None, True),
            (1, "y", True, None, True),
            (2, "x", False, "excessive fitting residual", False),
            (2, "y", False, ">3σ", False),  # both axes rejected cycle 2, for two reasons
            (3, "x", False, ">3σ", False),
            (3, "y", False, "rejected on x: >3σ", True),
            (4, "x", False, "incomplete cycle", False),
            (4, "y", False, "incomplete cycle", False),
            (5, "x", False, REASON_EXCLUDED, False),
            (5, "y", False, REASON_EXCLUDED, False),
        ]
    )
    decisions = cycle_decisions(cycles)
    assert list(decisions["cycle"]) == [1, 2, 3, 4, 5]
    assert list(decisions["reason"]) == [
        None,
        "excessive fitting residual",
        ">3σ",
        "incomplete cycle",
        REASON_EXCLUDED,
    ]
    assert decisions.loc[1, "by_axis"] == {"x": "excessive fitting residual", "y": ">3σ"}
    assert decisions.loc[2, "by_axis"] == {"x": ">3σ"}  # "rejected on x" is not y's own reason
    counts = rejection_counts(decisions)
    assert list(counts) == [
        REASON_EXCLUDED,
        "incomplete cycle",
        "excessive fitting residual",
        ">3σ",
    ]
    assert sum(counts.values()) == 5 - 1
    assert counts == recount(cycles)[2]


def test_the_precedence_is_hand_then_the_judgments_in_order():
    assert REASON_BY_HAND == REASON_EXCLUDED
    assert primary_reason([">2.5σ", "excessive fitting residual"]) == "excessive fitting residual"
    assert primary_reason([">3σ", REASON_EXCLUDED, "incomplete cycle"]) == REASON_EXCLUDED
    assert count_words(11, 14, {"incomplete cycle": 2, ">3σ": 1}) == (
        "11 of 14 cycles kept; 3 rejected: 2 incomplete cycles, 1 >3σ"
    )


# ------------------------------------------------------------------ the demo's units, every page
@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    root = tmp_path_factory.mktemp("counts")
    sheet = demo_sheet(root, ("S01", "S03", "S08"))
    lines = run_units(sheet, root / "results")
    return root / "results", lines


UNITS = ["S01", "S08", "S03/pre", "S03/post"]


@pytest.mark.parametrize("unit", UNITS)
def test_every_file_counts_the_same_cycles_and_they_add_up(demo, unit):
    results, lines = demo
    cycles = pd.read_csv(results / unit / "cycles.csv", dtype={"trial": str})
    model = json.loads((results / unit / "model.json").read_text())
    kept, found, counts = recount(cycles)
    assert (model["cycles_kept"], model["cycles_total"], model["cycles_rejected"]) == (
        kept,
        found,
        counts,
    )
    assert sum(model["cycles_rejected"].values()) == found - kept
    assert len(model["rejected"]) == found - kept
    assert {(r["trial"], r["cycle"]) for r in model["rejected"]} == set(
        cycles.loc[~cycles["kept"], ["trial", "cycle"]].itertuples(index=False, name=None)
    )
    words = count_words(kept, found, counts)
    assert f": {words}; a'x" in lines[unit]  # the model log line
    report = visible((results / unit / "report.html").read_text(encoding="utf-8"))
    assert f"Model: {words};" in report  # the verdict box
    assert f"{words}. A cycle is one revolution" in report  # the cycles section
    assert "complete cycles kept" not in report


def test_the_demo_subjects_of_the_issue_add_up(demo):
    """S01 and S08 were "12 of 14 (2 incomplete, 1 >3σ)" and "11 of 14 (4 incomplete, 1 >3σ)":
    their cycle-axis rows do not add up, their cycles do."""
    results, lines = demo
    for unit in ("S01", "S08"):
        cycles = pd.read_csv(results / unit / "cycles.csv", dtype={"trial": str})
        axis_rows = int((~cycles["kept_on_axis"]).sum())
        model = json.loads((results / unit / "model.json").read_text())
        rejected = model["cycles_total"] - model["cycles_kept"]
        assert axis_rows > rejected  # counting rows would say more than there are
        assert f"{rejected} rejected: " in lines[unit]


def test_summary_and_progress_pages_show_the_same_counts(demo):
    results, _ = demo
    summary = pd.read_csv(results / "cohort/summary.csv", keep_default_na=False, dtype=str)
    page = visible((results / "cohort/summary.html").read_text(encoding="utf-8"))
    progress = visible((results / "S03/progress.html").read_text(encoding="utf-8"))
    for unit in UNITS:
        model = json.loads((results / unit / "model.json").read_text())
        subject, _, session = unit.partition("/")
        row = summary[(summary["subject"] == subject) & (summary["session"] == session)].iloc[0]
        reasons = count_words(0, 0, model["cycles_rejected"]).partition(" rejected: ")[2]
        assert (int(row["cycles_kept"]), int(row["cycles_total"])) == (
            model["cycles_kept"],
            model["cycles_total"],
        )
        assert row["cycles_rejected"] == reasons
        cell = f"{model['cycles_kept']} of {model['cycles_total']} ({reasons})"
        assert cell in page
        if session:
            assert cell in progress


def test_model_messages_name_the_raw_file(capfd, demo):
    """A model-stage refusal names the trial's raw file first (and the pelvis table read)."""
    results, _ = demo
    pelvis = results / "S01" / "pelvis.parquet"
    source = read_parquet(pelvis)[1]["source"]["path"]
    assert source.endswith("demo/S01.c3d")
    out = results.parent / "refused"
    status = main(["model", str(results / "S01"), "--out", str(out), "--settings",
                   '{"min_cycles": 50}'])  # fmt: skip
    err = capfd.readouterr().err.strip()
    assert status == 2 and len(err.splitlines()) == 1
    assert err.startswith(f"waistmodel model: error: {source} (ingested into {pelvis}): ")
    assert "need at least min_cycles = 50" in err and not out.exists()
