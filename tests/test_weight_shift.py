"""Weight shifts against slow sway: the centre-spread rule set from data (issue 28, item 2).

Trials are demo volunteers (``waistmodel.demo.synth``, no planted abnormal cycle) with the held-out
trials' smaller amplitude (a'x = 55 mm, a'y = 80 mm), a slow background sway of 10 mm at 0.03 Hz
and a weight shift of the pelvis centre: a smooth ramp of 9-16 mm over 2 s, anterior-posterior or
medio-lateral, near the middle of the twisting. The pelvis stage runs on the arrays, then the
model fits and :func:`~waistmodel.model.features.centre_spread` measures the worst trial.

Measured (docs/method.md, "Postural sway and weight shifts"): shifts of 12.5-16 mm give 0.16-0.44
of a' (every one above 0.15; the old rule 0.3 let about half through), 9 mm shifts 0.13-0.32 (16 of
20 above 0.15); slow sway of the same trials, 5 mm at 0.05 Hz and 10 mm at 0.03-0.05 Hz, stays at
0.07-0.15 (none above). The demo cohort: S03/post (15 mm sway at 0.04 Hz, 0.16) and S21 (20 mm at
0.03 Hz, 0.21) are warned now; every other demo trial stays below 0.14.
"""

import dataclasses
import html

import numpy as np
import pytest

from helpers import model_of, simulated_pelvis
from waistmodel.demo import synth
from waistmodel.model.features import centre_spread, fit_model
from waistmodel.model.stage import run_model
from waistmodel.outputs import OutputSet, read_json
from waistmodel.report.page import Page
from waistmodel.report.subject import _safety
from waistmodel.settings import DEFAULTS, stage_settings

LIMIT = DEFAULTS["model"]["max_centre_spread_fraction"]


def held_out_like(index: int, sway_mm: float, sway_hz: float, phase_rad: float):
    """A demo volunteer with the held-out trials' amplitudes and a slow sway."""
    return dataclasses.replace(
        synth.demo_specs(20)[index],
        jump_cycle=None,
        hurried_cycle=None,
        amplitude_x_mm=55.0,
        amplitude_y_mm=80.0,
        sway_mm=sway_mm,
        sway_hz=sway_hz,
        sway_phase_rad=phase_rad,
    )


def pelvis_of(spec):
    """The pelvis table of a simulated trial (the pelvis stage on its arrays, no files)."""
    return simulated_pelvis(spec)[1].table


def with_shift(table, total_mm: float, angle_rad: float, where: float, ramp_s: float = 2.0):
    """``table`` with the pelvis centre moved by ``total_mm`` (direction ``angle_rad`` from
    anterior towards left) in a smooth ramp of ``ramp_s`` starting at fraction ``where`` of the
    twisting, kept to the end (a weight shift)."""
    out = table.copy()
    t_s = out["time_s"].to_numpy(float)
    twisting = t_s[~out["standing"].to_numpy(bool)]
    start_s = twisting[0] + where * (twisting[-1] - twisting[0])
    u = np.clip((t_s - start_s) / ramp_s, 0.0, 1.0)
    ramp = u * u * (3 - 2 * u)
    out["X_mm"] = out["X_mm"] + total_mm * np.cos(angle_rad) * ramp
    out["Y_mm"] = out["Y_mm"] + total_mm * np.sin(angle_rad) * ramp
    return out


def fraction_of(table, rate_hz: float) -> float:
    cycles, params = fit_model(table, rate_hz, stage_settings("model"))
    amplitude = min(params["amplitude_x_mm"], params["amplitude_y_mm"])
    return centre_spread(cycles, amplitude)["fraction"]


SUBJECTS = range(5)
PHASES = (0.0, 2.0)


@pytest.fixture(scope="module")
def swaying_tables():
    """Per (subject, phase): the spec and pelvis of a trial with 10 mm sway at 0.03 Hz."""
    out = {}
    for index in SUBJECTS:
        for phase in PHASES:
            spec = held_out_like(index, 10.0, 0.03, phase)
            out[index, phase] = (spec, pelvis_of(spec))
    return out


def shift_fractions(swaying_tables, total_mm: float) -> list[float]:
    return [
        fraction_of(with_shift(table, total_mm, angle, 0.45 if phase == 0 else 0.55), spec.rate_hz)
        for (_index, phase), (spec, table) in swaying_tables.items()
        for angle in (0.0, np.pi / 2)
    ]


@pytest.mark.parametrize("total_mm", [12.5, 16.0])
def test_weight_shifts_of_12_to_16_mm_are_all_warned(swaying_tables, total_mm):
    fractions = shift_fractions(swaying_tables, total_mm)
    assert len(fractions) == 20 and min(fractions) > LIMIT
    # the rule before (0.3) let a third to a half of these through silently
    assert sum(f <= 0.3 for f in fractions) >= 6


def test_most_9_mm_shifts_are_warned(swaying_tables):
    fractions = shift_fractions(swaying_tables, 9.0)
    assert sum(f > LIMIT for f in fractions) >= 15
    assert sum(f > 0.3 for f in fractions) <= 2  # the old rule missed nearly all


@pytest.mark.parametrize(("sway_mm", "sway_hz"), [(5.0, 0.05), (10.0, 0.03), (10.0, 0.05)])
def test_slow_sway_alone_is_not_warned(swaying_tables, sway_mm, sway_hz):
    for index in SUBJECTS:
        for phase in PHASES:
            if (sway_mm, sway_hz) == (10.0, 0.03):
                spec, table = swaying_tables[index, phase]
            else:
                spec = held_out_like(index, sway_mm, sway_hz, phase)
                table = pelvis_of(spec)
            assert fraction_of(table, spec.rate_hz) < LIMIT, (index, phase)


def test_the_rule_sits_between_the_sway_and_the_shifts():
    assert 0.1 < LIMIT < 0.17  # the held-out: sway 0.09 of a', shifts 0.17-0.30


@pytest.mark.parametrize("index", [0, 3, 6])
def test_demo_volunteers_without_big_sway_stay_below_the_rule(index):
    spec = synth.demo_specs(20)[index]  # as the demo makes them, planted cycles included
    _truth, cycles, params = model_of(spec)
    amplitude = min(params["amplitude_x_mm"], params["amplitude_y_mm"])
    assert centre_spread(cycles, amplitude)["fraction"] < LIMIT


def test_the_warning_reaches_model_json_and_the_verdict_box(tmp_path, swaying_tables):
    spec, table = swaying_tables[0, 0.0]
    shifted = with_shift(table, 14.0, np.pi / 2, 0.45)
    pelvis = shifted.assign(x_mm=shifted["X_mm"], y_mm=shifted["Y_mm"])
    folder = tmp_path / "unit"
    with OutputSet(folder) as files:
        files.parquet(
            "pelvis.parquet",
            pelvis,
            metadata={"subject": "T01", "rate_hz": spec.rate_hz, "leg_length_mm": 950.0},
        )
    run_model(folder, None, None)
    model = read_json(folder / "model.json")
    assert model["centre_spread"]["fraction"] > LIMIT
    assert len(model["warnings"]) == 1
    assert f"max_centre_spread_fraction = {LIMIT:g}" in model["warnings"][0]
    page = Page("T01")
    data = {
        "model": model,
        "cables_summary": {
            "verdict": "pass",
            "geometry_status": "measured",
            "warnings": [],
            "robust_verdict": {"verdict": "pass"},
            "limits": {},
        },
        "plan": {"optimum": {}, "constraints": {}},
    }
    _safety(page, data)
    box = html.unescape(page.html())
    assert "MODEL WARNING: " + model["warnings"][0] in box
    # amber like an uncertain model; the cable verdict itself is unchanged
    assert '<div class="verdict uncertain">MODEL WARNING — cable schedule PASS: every limit' in box
    quiet = {**data, "model": {**model, "warnings": []}}
    page = Page("T01")
    _safety(page, quiet)
    assert "MODEL WARNING" not in page.html()
    assert '<div class="verdict ok">PASS: every limit' in html.unescape(page.html())
    failed = {**data, "cables_summary": {**data["cables_summary"], "verdict": "fail"}}
    page = Page("T01")
    _safety(page, failed)
    assert '<div class="verdict fail">FAIL' in html.unescape(page.html())
