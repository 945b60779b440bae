"""What the package asks of scipy, held as behaviour: the gap fill, the low-pass, the bootstrap
fallback, the plan's spline records and the refinement of a sampled maximum."""

import numpy as np
import pytest

from waistmodel.errors import InputError
from waistmodel.ingest import signals
from waistmodel.model.uncertainty import _bootstrap, mean_interval
from waistmodel.plan.bspline import quintic_bspline, via_times
from waistmodel.plan.evaluate import _refined_max
from waistmodel.plan.planfile import plan_spline, spline_record
from waistmodel.waistpath import ReferencePath


def test_gap_fill_reproduces_a_cubic_exactly():
    """A not-a-knot cubic spline through samples of one cubic is that cubic."""
    t = np.arange(120, dtype=float)
    cubic = np.column_stack([1e-4 * t**3 - 0.02 * t**2 + t, -3e-5 * t**3 + 5.0, 2 * t])
    holey = cubic.copy()
    holey[[7, 8, 9, 60, 61]] = np.nan
    filled, mask = signals.fill_short_gaps(holey, max_gap_frames=5)
    assert np.allclose(filled, cubic, rtol=0, atol=1e-9)
    assert mask.sum() == 5 and mask[[7, 8, 9, 60, 61]].all()


def test_a_gap_longer_than_the_limit_is_left_missing():
    values = np.column_stack([np.sin(np.arange(100) / 10)] * 3)
    values[40:60] = np.nan
    filled, mask = signals.fill_short_gaps(values, max_gap_frames=10)
    assert np.isnan(filled[40:60]).all() and not mask.any()


@pytest.mark.parametrize("rate", [60.0, 100.0, 120.0])
def test_lowpass_attenuates_above_the_cutoff_and_keeps_missing_ends(rate):
    t = np.arange(0, 30, 1 / rate)
    fast = np.sin(2 * np.pi * 18 * t)[:, None]
    out = signals.lowpass(fast, rate, 6.0, 4)[:, 0]
    inner = slice(int(rate), -int(rate))
    # a 2nd-order Butterworth run twice: |H|^2 at 3 x the cut-off is 1 / (1 + 3^4)
    assert np.abs(out[inner]).max() < 1.2 / (1 + 3**4)
    ends = np.column_stack([np.cos(t)] * 3)
    ends[:5] = np.nan
    ends[-3:] = np.nan
    smooth = signals.lowpass(ends, rate, 6.0, 4)
    assert np.isnan(smooth[:5]).all() and np.isnan(smooth[-3:]).all()
    assert np.abs(smooth[5:-3] - ends[5:-3]).max() < 1e-2  # a 0.16 Hz cosine, ends included
    with pytest.raises(InputError, match="half the frame rate"):
        signals.lowpass(fast, rate, rate, 4)


def test_a_constant_quantity_falls_back_to_the_percentile_interval():
    """BCa is degenerate when a resampled statistic never varies: the percentile method is used
    and recorded, and a constant's interval is that constant."""
    x = np.random.default_rng(4).normal(80, 5, 12)
    (low, high), method = _bootstrap((x, np.full(12, 0.25)), 7, 999, 0.95)
    assert method == "percentile"
    assert low[1] == high[1] == 0.25 and low[0] < x.mean() < high[0]
    (low, high), method = _bootstrap((x,), 7, 999, 0.95)
    assert method == "BCa" and low[0] < x.mean() < high[0]
    (lo, hi), method = mean_interval(np.full(8, 3.5), 1)
    assert method == "percentile" and lo == hi == 3.5


def test_a_plan_spline_rebuilt_from_its_record_is_the_same_curve():
    points = ReferencePath(78.0, 102.5, 1100.0, 40.0).feature_points
    spline = quintic_bspline(points, 0.32, 0.8, 40.0)
    plan = {"duration_s": 40.0, "spline": spline_record(spline)}
    rebuilt = plan_spline(plan)
    t = np.linspace(0.0, 40.0, 1001)
    for nu in range(4):
        assert np.allclose(rebuilt(t, nu), spline(t, nu), rtol=1e-12, atol=1e-12)
    assert np.allclose(rebuilt(40.0 * via_times(0.8)), points, atol=1e-9)


def test_a_sampled_maximum_is_refined_between_its_neighbours():
    t = np.linspace(0.0, 1.0, 11)  # the peak at 0.537 falls between samples

    def bump(x):
        return 2.0 - (np.asarray(x) - 0.537) ** 2

    assert bump(t).max() < 2.0 - 1e-4
    assert _refined_max(bump, t) == pytest.approx(2.0, abs=1e-12)
