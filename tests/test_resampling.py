"""The scipy-free bootstrap (waistmodel.model.resampling) against SciPy, bit for bit."""

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy import special, stats

from waistmodel.model.resampling import ndtr, ndtri, paired_bootstrap_interval, quantile_linear
from waistmodel.model.uncertainty import _bootstrap, _means, mean_interval

SRC = Path(__file__).resolve().parents[1] / "workflow" / "src"


def same_bits(a, b) -> bool:
    """Equal values, NaNs in the same places and the same signs of zero."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return (
        a.shape == b.shape
        and np.array_equal(a, b, equal_nan=True)
        and np.array_equal(np.signbit(a) | np.isnan(a), np.signbit(b) | np.isnan(b))
    )


def scipy_interval(data, n_resamples, level, method, seed):
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        result = stats.bootstrap(
            data,
            _means,
            paired=True,
            vectorized=True,
            n_resamples=n_resamples,
            confidence_level=level,
            method=method,
            random_state=np.random.default_rng(seed),
        )
    return result.confidence_interval.low, result.confidence_interval.high


def ours(data, n_resamples, level, method, seed):
    with np.errstate(all="ignore"):
        return paired_bootstrap_interval(
            data, _means, n_resamples, level, method, np.random.default_rng(seed)
        )


def samples(seed: int, n: int, k: int) -> tuple[np.ndarray, ...]:
    """k paired samples of n cycles, on the scales of the model's quantities."""
    rng = np.random.default_rng(seed)
    scales = [(80.0, 6.0), (100.0, 7.0), (0.25, 0.01), (3.0, 4.0), (-5.0, 4.0)]
    common = rng.standard_normal(n)
    return tuple(
        mean + sd * (0.6 * common + 0.8 * rng.standard_normal(n)) for mean, sd in (scales * 2)[:k]
    )


CASES = [(seed, 5 + (7 * seed) % 36, (1, 2, 5)[seed % 3]) for seed in range(36)]


@pytest.mark.parametrize("method", ["BCa", "percentile"])
@pytest.mark.parametrize("level", [0.95, 0.9])
@pytest.mark.parametrize(("seed", "n", "k"), CASES)
def test_the_interval_is_scipys_bit_for_bit(seed, n, k, level, method):
    data = samples(seed, n, k)
    expected = scipy_interval(data, 9999, level, method, seed)
    got = ours(data, 9999, level, method, seed)
    assert same_bits(got[0], expected[0]) and same_bits(got[1], expected[1])
    assert np.all(np.isfinite(got[0])) and np.all(got[0] < got[1])


@pytest.mark.parametrize("n_resamples", [1, 2, 99, 1000, 1999])
@pytest.mark.parametrize("method", ["BCa", "percentile"])
def test_other_resample_counts_and_rounded_data_match_too(n_resamples, method):
    rng = np.random.default_rng(n_resamples)
    for n in (5, 6, 13, 40):
        # coarse values: many ties among the resampled means and with the sample's own mean
        data = (np.round(rng.normal(80, 6, n)), np.round(rng.normal(100, 7, n), 1))
        seed = int(rng.integers(2**63))
        expected = scipy_interval(data, n_resamples, 0.95, method, seed)
        got = ours(data, n_resamples, 0.95, method, seed)
        assert same_bits(got[0], expected[0]) and same_bits(got[1], expected[1])


def test_a_degenerate_sample_gives_nan_bca_and_the_same_percentile_fallback():
    x = np.random.default_rng(4).normal(80, 5, 12)
    data = (x, np.full(12, 0.25), x + 20.0)  # a constant ω, as in a perfectly steady twist
    for method in ("BCa", "percentile"):
        expected = scipy_interval(data, 9999, 0.95, method, 7)
        got = ours(data, 9999, 0.95, method, 7)
        assert same_bits(got[0], expected[0]) and same_bits(got[1], expected[1])
    low, high = ours(data, 9999, 0.95, "BCa", 7)
    assert np.isnan(low[1]) and np.isnan(high[1])
    (low, high), method = _bootstrap(data, 7, 9999, 0.95)
    assert method == "percentile"
    expected = scipy_interval(data, 9999, 0.95, "percentile", 7)
    assert same_bits(low, expected[0]) and same_bits(high, expected[1])
    (lo, hi), method = mean_interval(np.full(8, 3.5), 1)
    assert method == "percentile" and lo == hi == 3.5


def test_nan_in_the_data_propagates_as_in_scipy():
    data = samples(9, 10, 2)
    data[1][3] = np.nan
    for method in ("BCa", "percentile"):
        expected = scipy_interval(data, 999, 0.95, method, 3)
        got = ours(data, 999, 0.95, method, 3)
        assert same_bits(got[0], expected[0]) and same_bits(got[1], expected[1])
        assert np.isnan(got[0][1]) and np.isfinite(got[0][0])


def test_the_generator_is_advanced_as_scipy_advances_it():
    data = samples(2, 17, 3)
    ours_rng, scipy_rng = np.random.default_rng(5), np.random.default_rng(5)
    with np.errstate(all="ignore"):
        paired_bootstrap_interval(data, _means, 999, 0.95, "BCa", ours_rng)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        stats.bootstrap(data, _means, paired=True, n_resamples=999, random_state=scipy_rng)
    assert ours_rng.bit_generator.state == scipy_rng.bit_generator.state


def test_mean_interval_and_bootstrap_match_scipy_for_one_sample():
    for seed in range(10):
        values = np.random.default_rng(seed).gamma(2.0, 3.0, 5 + 3 * seed)
        (lo, hi), method = mean_interval(values, seed)
        expected = scipy_interval((values,), 9999, 0.95, "BCa", seed)
        assert method == "BCa" and (lo, hi) == (float(expected[0][0]), float(expected[1][0]))


def test_bad_arguments_are_refused():
    x = np.arange(5.0)
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="two or more"):
        paired_bootstrap_interval((x[:1],), _means, 99, 0.95, "BCa", rng)
    with pytest.raises(ValueError, match="same length"):
        paired_bootstrap_interval((x, x[:4]), _means, 99, 0.95, "BCa", rng)
    with pytest.raises(ValueError, match="method"):
        paired_bootstrap_interval((x,), _means, 99, 0.95, "basic", rng)
    with pytest.raises(ValueError, match="n_resamples"):
        paired_bootstrap_interval((x,), _means, 0, 0.95, "BCa", rng)


def test_ndtri_is_scipys_on_every_bias_correction_value_and_elsewhere():
    for resamples in (9999, 1999, 999, 1000):
        p = np.arange(2 * resamples + 1).astype(float) / (2 * resamples)
        assert same_bits(ndtri(p), special.ndtri(p))
    rng = np.random.default_rng(0)
    for p in (
        rng.random(20000),
        np.exp(-700 * rng.random(5000)),  # the far tails, both branches of z = sqrt(-2 log y)
        1 - np.exp(-36 * rng.random(5000)),
        np.array([0.0, 1.0, 0.025, 0.05, 0.005, 0.5, 0.13533528323661269189, 5e-324]),
        np.array([(1 - level) / 2 for level in (0.8, 0.9, 0.95, 0.99)]),
    ):
        assert same_bits(ndtri(p), special.ndtri(p))
    assert np.isnan(ndtri(np.array([-0.1, 1.1, np.nan]))).all()


def test_ndtr_is_scipys_across_its_branches():
    rng = np.random.default_rng(1)
    root2 = np.sqrt(2.0)
    edges = [root2, 8 * root2, 37.5, 38.6, 1e300, np.inf, 0.0, 5e-324]
    edges = np.array([e for x in edges for e in (x, -x, np.nextafter(x, 0), np.nextafter(x, 99))])
    for x in (
        rng.normal(0, 3, 20000),
        rng.uniform(-1.5, 1.5, 20000),  # erf near |x| = sqrt 2, where erf hands over to erfc
        rng.uniform(-40, 40, 20000),  # erfc's two approximations and its underflow
        edges,
    ):
        assert same_bits(ndtr(x), special.ndtr(x))
    assert np.isnan(ndtr(np.array([np.nan]))).all()


def test_quantile_linear_is_scipys():
    rng = np.random.default_rng(2)
    x = rng.normal(size=(4, 999))
    x[2, :500] = x[2, 0]  # ties
    for p in (
        np.array([0.025, 0.975]),
        rng.random((4, 2)),
        np.array([[0.0, 1.0], [1e-9, 1 - 1e-9], [0.5, 0.5], [0.3, 0.9]]),
        np.array([[np.nan, 0.5], [-0.1, 1.2], [0.2, 0.4], [0.6, 0.7]]),
    ):
        assert same_bits(quantile_linear(x, p), stats.quantile(x, p, axis=-1))
    x[1, 7] = np.nan
    p = np.array([0.1, 0.8])
    assert same_bits(quantile_linear(x, p), stats.quantile(x, p, axis=-1))


def test_the_model_stage_does_not_import_scipy():
    code = (
        "import sys, numpy as np, pandas as pd\n"
        "import waistmodel.model.stage\n"
        "from waistmodel.model.uncertainty import bootstrap_intervals, QUANTITIES\n"
        "rng = np.random.default_rng(0)\n"
        "values = pd.DataFrame({q: rng.normal(50, 5, 9) for q in QUANTITIES})\n"
        "assert bootstrap_intervals(values, 1, n_resamples=99)['ci95'] is not None\n"
        "assert not [m for m in sys.modules if m == 'scipy' or m.startswith('scipy.')]\n"
    )
    env = dict(os.environ, PYTHONPATH=str(SRC))
    subprocess.run([sys.executable, "-c", code], check=True, env=env)
