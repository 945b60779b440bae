"""Slow postural sway against the model: what it costs a'x and a'y, and how many cycles it keeps.

Each case simulates a demo volunteer (``waistmodel.demo.synth``, no planted abnormal cycle) with a
slow sway of the pelvis, mostly anterior-posterior, runs the pelvis stage on the arrays (no files)
and fits the model (:func:`waistmodel.model.features.fit_model`). The cost of the sway is the
model's error against the truth of the cycles it kept (the true per-cycle amplitudes vary by
~10 %, so which cycles are kept moves the mean by itself, sway or not).

Measured over seven demo volunteers and four sway phases each: on the kept cycles the error
stays under 1 % and at least 80 % of the complete cycles are kept while the sway's peak speed
2π·sway_mm·sway_hz is at most ~4 mm/s (30 mm at 0.02 Hz, 20 mm at 0.03 Hz, 10 mm at 0.05 Hz).
Against the truth file's means (all clean cycles) the worst of those was 1.7 %, from which
cycles were kept, not from the fits. A faster sway drifts the pelvis by a large part of a'
within one cycle, which a first-order Fourier fit cannot tell from the twist: 20 mm at
0.05-0.1 Hz rejects most cycles and costs up to 5-20 %. Not every sway below 0.1 Hz is slow
enough.
"""

import dataclasses

import numpy as np
import pytest

from helpers import model_of
from waistmodel.demo import synth
from waistmodel.model.features import centre_spread
from waistmodel.model.quality import model_quality
from waistmodel.model.uncertainty import bootstrap_intervals, kept_cycle_values
from waistmodel.settings import stage_settings


def kept_truth(truth, cycles, rate_hz):
    """The true mean amplitudes (x, y) over the cycles the model kept (matched by overlap)."""
    x_rows = cycles[(cycles["axis"] == "x") & cycles["kept"]]
    start_s = (x_rows["start_frame"].to_numpy() - 1) / rate_hz
    end_s = (x_rows["end_frame"].to_numpy() - 1) / rate_hz
    starts, ends = np.array(truth["cycle_starts_s"]), np.array(truth["cycle_ends_s"])
    matched = [
        int(np.argmax(np.minimum(b, ends) - np.maximum(a, starts)))
        for a, b in zip(start_s, end_s, strict=True)
    ]
    return (
        float(np.mean(np.array(truth["cycle_amplitude_x_mm"])[matched])),
        float(np.mean(np.array(truth["cycle_amplitude_y_mm"])[matched])),
    )


def swaying(index, sway_mm, sway_hz, phase_rad):
    spec = synth.demo_specs(20)[index]
    return dataclasses.replace(
        spec,
        jump_cycle=None,
        hurried_cycle=None,
        sway_mm=sway_mm,
        sway_hz=sway_hz,
        sway_phase_rad=phase_rad,
    )


CASES = [
    (index, sway_mm, sway_hz, phase)
    for index in (0, 3)
    for sway_mm, sway_hz in ((30.0, 0.02), (20.0, 0.03), (10.0, 0.05))
    for phase in (0.0, 2.0)
]


@pytest.mark.parametrize(("index", "sway_mm", "sway_hz", "phase"), CASES)
def test_slow_sway_costs_under_one_percent_and_keeps_most_cycles(index, sway_mm, sway_hz, phase):
    spec = swaying(index, sway_mm, sway_hz, phase)
    truth, cycles, params = model_of(spec)
    assert truth["sway"]["ap_mm"] == sway_mm and truth["sway"]["hz"] == sway_hz
    true_x, true_y = kept_truth(truth, cycles, spec.rate_hz)
    assert params["amplitude_x_mm"] == pytest.approx(true_x, rel=0.01)
    assert params["amplitude_y_mm"] == pytest.approx(true_y, rel=0.01)
    # and against the truth file's own means (all clean cycles), which the kept set moves too
    assert params["amplitude_x_mm"] == pytest.approx(truth["amplitude_x_mm"], rel=0.01)
    assert params["amplitude_y_mm"] == pytest.approx(truth["amplitude_y_mm"], rel=0.01)
    assert params["cycles_kept"] >= 0.8 * params["cycles_complete"]


def test_no_sway_is_todays_trial():
    spec = synth.demo_specs(20)[0]
    plain = synth.simulate(spec)
    zero = synth.simulate(dataclasses.replace(spec, sway_mm=0.0, sway_hz=0.08))
    assert np.array_equal(plain["points_mm"], zero["points_mm"], equal_nan=True)
    assert "sway" not in plain["truth"]


@pytest.mark.parametrize(
    ("index", "sway_mm", "sway_hz", "phase"),
    [(0, 30.0, 0.08, 0.0), (3, 30.0, 0.08, 2.0), (0, 20.0, 0.1, 0.0), (0, 20.0, 0.05, 0.0)],
)
def test_a_sway_beyond_what_the_fit_absorbs_is_never_silent(index, sway_mm, sway_hz, phase):
    """A faster sway drifts the pelvis by a large part of a' within one cycle, which a
    first-order Fourier fit cannot tell from the twist: a' comes out 2-10 % off. The model must
    then say so: uncertain (most cycles rejected) or warned (the twist centre moves more than
    max_centre_spread_fraction of a'), never a clean model."""
    truth, cycles, params = model_of(swaying(index, sway_mm, sway_hz, phase))
    settings = stage_settings("model")
    error = max(
        abs(params[f"amplitude_{axis}_mm"] / truth[f"amplitude_{axis}_mm"] - 1) for axis in "xy"
    )
    assert error > 0.01  # the case is one the fit does not absorb
    quality = model_quality(params, bootstrap_intervals(kept_cycle_values(cycles), 1), settings)
    spread = centre_spread(cycles, min(params["amplitude_x_mm"], params["amplitude_y_mm"]))
    warned = (
        spread["fraction"] is not None
        and spread["fraction"] > settings["max_centre_spread_fraction"]
    )
    assert quality["uncertain"] or warned, (quality, spread)
